// Measures how a reader takes single-bit damage to a file's metadata
// (docs/hardening.md): every STRIDE-th byte of FILE that is not a dataset's
// raw data (the superblock, object headers, heaps, B-trees, chunk indexes)
// gets one bit flipped (bit = offset mod 8), and each damaged copy runs
// through the harness's LLVMFuzzerTestOneInput in a child process. A child
// killed by a signal (a crash, an escaping exception's abort, or SIGALRM
// after kHangSeconds: a hang) is counted and its offset printed. Not a
// test: the command behind the figures in docs/hardening.md.
//
//   storesep_bitflip_NAME FILE [STRIDE]
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

constexpr unsigned kHangSeconds = 20;

/// Marks the bytes of `file` holding datasets' raw data (contiguous storage
/// and chunks); what is left is metadata.
void MarkRawData(const char* path, std::vector<bool>* raw) {
  const hid_t file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file < 0) return;
  struct Visit {
    hid_t file;
    std::vector<bool>* raw;
  } visit{file, raw};
  auto mark = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    const auto* v = static_cast<Visit*>(data);
    const hid_t o = H5Oopen(v->file, name, H5P_DEFAULT);
    if (o < 0 || H5Iget_type(o) != H5I_DATASET) {
      if (o >= 0) H5Oclose(o);
      return 0;
    }
    auto range = [&](haddr_t at, hsize_t bytes) {
      for (hsize_t i = 0; i < bytes && at + i < v->raw->size(); ++i) (*v->raw)[at + i] = true;
    };
    const hid_t dcpl = H5Dget_create_plist(o);
    if (H5Pget_layout(dcpl) == H5D_CONTIGUOUS) {
      const haddr_t at = H5Dget_offset(o);
      if (at != HADDR_UNDEF) range(at, H5Dget_storage_size(o));
    } else if (H5Pget_layout(dcpl) == H5D_CHUNKED) {
      const hid_t space = H5Dget_space(o);
      hsize_t chunks = 0;
      H5Dget_num_chunks(o, space, &chunks);
      for (hsize_t i = 0; i < chunks; ++i) {
        hsize_t offset[8];
        unsigned mask = 0;
        haddr_t at = 0;
        hsize_t bytes = 0;
        if (H5Dget_chunk_info(o, space, i, offset, &mask, &at, &bytes) >= 0) range(at, bytes);
      }
      H5Sclose(space);
    }
    H5Pclose(dcpl);
    H5Oclose(o);
    return 0;
  };
  H5Lvisit(file, H5_INDEX_NAME, H5_ITER_INC, mark, &visit);
  H5Fclose(file);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s FILE [STRIDE]\n", argv[0]);
    return 2;
  }
  std::ifstream in(argv[1], std::ios::binary);
  const std::vector<std::uint8_t> original{std::istreambuf_iterator<char>(in), {}};
  const long stride = argc == 3 ? std::atol(argv[2]) : 1;
  if (original.empty() || stride < 1) {
    std::fprintf(stderr, "bitflip: %s is empty or the stride is not positive\n", argv[1]);
    return 2;
  }
  std::vector<bool> raw(original.size(), false);
  MarkRawData(argv[1], &raw);
  std::size_t metadata = 0;
  for (const bool r : raw) metadata += r ? 0 : 1;
  std::size_t flips = 0, crashed = 0, seen = 0;
  for (std::size_t at = 0; at < original.size(); ++at) {
    if (raw[at] || seen++ % static_cast<std::size_t>(stride) != 0) continue;
    std::vector<std::uint8_t> damaged = original;
    damaged[at] ^= static_cast<std::uint8_t>(1u << (at % 8));
    const pid_t child = fork();
    if (child < 0) {
      std::perror("bitflip: fork");
      return 2;
    }
    if (child == 0) {
      alarm(kHangSeconds);
      LLVMFuzzerTestOneInput(damaged.data(), damaged.size());
      _exit(0);
    }
    int status = 0;
    waitpid(child, &status, 0);
    ++flips;
    if (WIFSIGNALED(status) || (WIFEXITED(status) && WEXITSTATUS(status) != 0)) {
      ++crashed;
      std::printf("byte %zu: %s %d\n", at, WIFSIGNALED(status) ? "signal" : "exit",
                  WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status));
    }
  }
  std::printf("%s: %zu bytes, %zu of metadata, %zu flips, %zu crashed\n", argv[1], original.size(),
              metadata, flips, crashed);
  return 0;
}
