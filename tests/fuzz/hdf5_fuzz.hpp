#pragma once
// What the HDF5 fuzz harnesses share (docs/hardening.md): the fuzzer's bytes
// as a file, since the readers take a path, and each reader with the error
// type that is its clean refusal. Any other exception escaping, a crash or a
// sanitizer report is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "storesep/core/record.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/sweep/result_file.hpp"

namespace storesep::fuzz {

/// A file of the process's own holding given bytes, removed when done: in
/// /dev/shm where there is one (no disk write per run), else the temp folder.
class BytesFile {
 public:
  BytesFile(const std::uint8_t* data, std::size_t size, const char* name) {
    const std::filesystem::path dir = std::filesystem::is_directory("/dev/shm")
                                          ? std::filesystem::path("/dev/shm")
                                          : std::filesystem::temp_directory_path();
    path_ = (dir / ("storesep-fuzz-" + std::to_string(getpid()) + "-" + name)).string();
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out.flush()) throw std::logic_error("fuzz harness: cannot write " + path_);
  }
  ~BytesFile() { std::remove(path_.c_str()); }
  BytesFile(const BytesFile&) = delete;
  BytesFile& operator=(const BytesFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// Runs `read(path)`; a `Refusal` escaping is the reader's clean refusal.
template <typename Refusal, typename Read>
void Refusing(const std::string& path, Read read) {
  try {
    (void)read(path);
  } catch (const Refusal&) {
  }
}

// The readers with their refusals: the record, model and sweep readers throw
// std::runtime_error, the grid reader its GridError.
inline void ReadRecord(const std::string& p) {
  Refusing<std::runtime_error>(p, core::ReadTrajectoryRecord);
}
inline void ReadGrid(const std::string& p) {
  Refusing<flowfield::GridError>(p, [](const std::string& q) { return flowfield::ReadGridHdf5(q); });
}
inline void ReadModel(const std::string& p) { Refusing<std::runtime_error>(p, fitting::ReadModelFile); }
inline void ReadSweepResult(const std::string& p) {
  Refusing<std::runtime_error>(p, sweep::ReadSweepFile);
}

/// The bytes as a file, read by `read`.
template <typename Read>
void ReadBytes(const std::uint8_t* data, std::size_t size, Read read) {
  const BytesFile file(data, size, "input.h5");
  read(file.path());
}

}  // namespace storesep::fuzz
