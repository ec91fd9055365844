#pragma once
// A file that crashes libhdf5 1.10.8 itself (SIGSEGV in H5HG_read, measured
// on Debian 12): the older format's variable-length string `format` at the
// root, with the length of its global-heap object made 2^47 - 1 bytes (the
// global heap has no checksum; docs/hardening.md). For the tests of the
// readers' child-process walk (core/hdf5_probe.hpp).
#include <hdf5.h>

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace storesep::testing {

/// Writes the file at `path`; false if the global heap was not where the
/// format puts it.
inline bool WriteFileWithADamagedGlobalHeap(const std::string& path) {
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  const hid_t space = H5Screate(H5S_SCALAR);
  const hid_t attribute = H5Acreate2(file, "format", type, space, H5P_DEFAULT, H5P_DEFAULT);
  const char* text = "storesep-trajectory";
  H5Awrite(attribute, type, &text);
  H5Aclose(attribute);
  H5Sclose(space);
  H5Tclose(type);
  H5Fclose(file);

  std::vector<char> bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string signature = "GCOL";
  const auto heap = std::search(bytes.begin(), bytes.end(), signature.begin(), signature.end());
  // Collection header 16 bytes, then object 1: index, reference count,
  // reserved (8 bytes), its size (8 bytes, little-endian).
  const std::size_t size_at = static_cast<std::size_t>(heap - bytes.begin()) + 16 + 8;
  if (heap == bytes.end() || size_at + 8 > bytes.size()) return false;
  const std::uint64_t huge = (std::uint64_t{1} << 47) - 1;
  for (int i = 0; i < 8; ++i) bytes[size_at + i] = static_cast<char>((huge >> (8 * i)) & 0xff);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return static_cast<bool>(out.flush());
}

}  // namespace storesep::testing
