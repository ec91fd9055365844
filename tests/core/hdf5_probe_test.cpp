// The readers' walk of an HDF5 file in a child process (issue 18): a file
// that crashes libhdf5, or whose metadata fails its checksum, is named as a
// damaged file; an intact one, or one that is not HDF5 at all, is left to
// the reader.
#include "storesep/core/hdf5_probe.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "storesep/core/hdf5_util.hpp"
#include "support/damaged_hdf5.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::core::hdf5 {
namespace {

using ::testing::HasSubstr;

class Hdf5Probe : public storesep::testing::ScratchDirTest {
 protected:
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  Checker check_{"t.h5", "test", [](const std::string& m) { throw std::runtime_error(m); }};
  QuietHdf5Errors quiet_;
};

/// How a plain read of the root's `format` attribute ends in a child
/// process: its wait status.
int PlainReadStatus(const std::string& path) {
  const pid_t child = fork();
  if (child == 0) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t attribute = H5Aopen(file, "format", H5P_DEFAULT);
    const hid_t type = H5Aget_type(attribute);
    char* text = nullptr;
    _exit(H5Aread(attribute, type, &text) < 0 ? 1 : 0);
  }
  int status = 0;
  waitpid(child, &status, 0);
  return status;
}

/// A checksummed file whose /g holds 40 links (dense storage: a fractal heap
/// and a v2 B-tree of names), creation order tracked, and a chunked dataset.
void WriteDenseFile(const std::string& path, const Checker& c) {
  const Handle fapl = ChecksummedFormatAccess(c);
  const Handle file = File(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), c, "f");
  const Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
  const Handle group = Group(H5Gcreate2(file.get(), "g", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), c, "g");
  const hsize_t n = 4, chunk = 2;
  const Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  H5Pset_chunk(dcpl.get(), 1, &chunk);
  const std::vector<double> values = {1, 2, 3, 4};
  for (int i = 0; i < 40; ++i) {
    const Handle space = Space(H5Screate_simple(1, &n, nullptr), c, "s");
    const Handle d = Dataset(H5Dcreate2(group.get(), ("column_" + std::to_string(i)).c_str(),
                                        H5T_NATIVE_DOUBLE, space.get(), H5P_DEFAULT, dcpl.get(),
                                        H5P_DEFAULT),
                             c, "d");
    H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
  }
  WriteStringAttribute(file.get(), "format", "test", c);
}

// The file crashes a plain read (the independent check: a signal, not an
// HDF5 error); the walk turns that into a damaged file.
TEST_F(Hdf5Probe, AFileThatCrashesTheLibraryIsNamedDamagedInsteadOfCrashing) {
  const std::string path = Path("heap.h5");
  ASSERT_TRUE(storesep::testing::WriteFileWithADamagedGlobalHeap(path));
  const int status = PlainReadStatus(path);
  ASSERT_TRUE(WIFSIGNALED(status)) << "a plain read no longer crashes: status " << status;
  const auto problem = Hdf5StructureProblem(path);
  ASSERT_TRUE(problem.has_value());
  EXPECT_THAT(*problem, HasSubstr("damaged HDF5 file (the HDF5 library failed reading it: signal"));
}

// One byte of the v2 B-tree leaf of /g's names changed, as in the fuzzer's
// record finding: HDF5's checksum catches it.
TEST_F(Hdf5Probe, MetadataFailingItsChecksumIsNamedWithHdf5sReason) {
  const std::string path = Path("dense.h5");
  WriteDenseFile(path, check_);
  EXPECT_EQ(Hdf5StructureProblem(path), std::nullopt);
  std::vector<char> bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string leaf = "BTLF";
  const auto at = std::search(bytes.begin(), bytes.end(), leaf.begin(), leaf.end());
  ASSERT_NE(at, bytes.end());
  at[20] = static_cast<char>(at[20] ^ 0x40);
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  const auto problem = Hdf5StructureProblem(path);
  ASSERT_TRUE(problem.has_value());
  EXPECT_THAT(*problem, HasSubstr("damaged HDF5 file (HDF5 says: "));
  EXPECT_THAT(*problem, HasSubstr("checksum"));
}

// The child killed at the time limit: the file is refused, and the
// refusal is not remembered as a clean walk.
TEST_F(Hdf5Probe, AWalkBeyondItsTimeLimitIsKilledAndTheFileRefused) {
  const std::string path = Path("dense.h5");
  WriteDenseFile(path, check_);
  const auto problem = Hdf5StructureProblem(path, 1e-9);
  ASSERT_TRUE(problem.has_value());
  EXPECT_THAT(*problem, HasSubstr("did not finish walking it in 1e-09 s"));
  EXPECT_EQ(Hdf5StructureProblem(path), std::nullopt);
}

TEST_F(Hdf5Probe, WhatIsNotHdf5IsLeftToTheReader) {
  std::ofstream(Path("text.h5")) << "not HDF5\n";
  EXPECT_EQ(Hdf5StructureProblem(Path("text.h5")), std::nullopt);
  EXPECT_EQ(Hdf5StructureProblem(Path("missing.h5")), std::nullopt);
}

}  // namespace
}  // namespace storesep::core::hdf5
