// libFuzzer harness (issue 18): one HDF5 reader on arbitrary bytes as a file,
// built once per reader (STORESEP_FUZZ_READER: ReadRecord, ReadGrid,
// ReadModel or ReadSweepResult of hdf5_fuzz.hpp; tests/CMakeLists.txt).
// storesep writes its files with checksummed metadata (docs/hardening.md), so
// most damage is refused by HDF5 itself; fuzz_h5_edit.cpp's edits reach
// storesep's own checks.
#include <cstddef>
#include <cstdint>

#include "hdf5_fuzz.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  storesep::fuzz::ReadBytes(data, size, storesep::fuzz::STORESEP_FUZZ_READER);
  return 0;
}
