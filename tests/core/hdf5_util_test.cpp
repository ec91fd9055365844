// The checked HDF5 layer every storesep file format reads and writes through
// (core/hdf5_util.hpp; issue 18 points 3 and the bit-flip crash).
#include "storesep/core/hdf5_util.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/scratch_dir.hpp"

namespace storesep::core::hdf5 {
namespace {

using ::testing::HasSubstr;

class Hdf5Util : public storesep::testing::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    path_ = (dir_ / "t.h5").string();
    const Handle fapl = ChecksummedFormatAccess(check_);
    file_ = File(H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), check_, "create");
  }
  void TearDown() override {
    file_ = Handle();
    ScratchDirTest::TearDown();
  }
  hid_t root() const { return file_.get(); }
  /// Writes `n` values of `type` from `values` as attribute `name` of the root.
  void RawAttribute(const char* name, hid_t type, hsize_t n, const void* values) {
    const Handle space = Space(H5Screate_simple(1, &n, nullptr), check_, "space");
    const Handle a = Attribute(
        H5Acreate2(root(), name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), check_, "attr");
    ASSERT_GE(H5Awrite(a.get(), type, values), 0);
  }

  std::string path_;
  Checker check_{"t.h5", "test", [](const std::string& m) { throw std::runtime_error(m); }};
  Handle file_;
  QuietHdf5Errors quiet_;
};

/// True if the attribute's type in the file is a variable-length string.
bool IsVariableString(hid_t object, const char* name) {
  const hid_t a = H5Aopen(object, name, H5P_DEFAULT);
  const hid_t t = H5Aget_type(a);
  const bool variable = H5Tis_variable_str(t) > 0;
  H5Tclose(t);
  H5Aclose(a);
  return variable;
}

// The writers make fixed-length strings only: a variable-length one lives in
// the global heap, which has no checksum (a damaged reference there crashed
// libhdf5 in H5HG_read).
TEST_F(Hdf5Util, StringsAreWrittenFixedLengthAndReadBackWhole) {
  WriteStringAttribute(root(), "text", "storesep-sweep", check_);
  WriteStringAttribute(root(), "empty", "", check_);
  EXPECT_FALSE(IsVariableString(root(), "text"));
  EXPECT_FALSE(IsVariableString(root(), "empty"));
  EXPECT_EQ(ReadStringAttribute(root(), "text", check_), "storesep-sweep");
  EXPECT_EQ(ReadStringAttribute(root(), "empty", check_), "");
  const std::vector<std::string> rows = {"a", "", "longer, with spaces  "};
  WriteStringDataset(root(), "rows", rows, false, H5P_DEFAULT, check_);
  WriteStringDataset(root(), "text", {"line 1\nline 2"}, true, H5P_DEFAULT, check_);
  EXPECT_EQ(ReadStringDataset(root(), "rows", check_), rows);
  EXPECT_EQ(ReadTextDataset(root(), "text", check_), "line 1\nline 2");
  EXPECT_THAT([&] { WriteStringAttribute(root(), "nul", std::string("a\0b", 3), check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("NUL")));
}

// Superblock version 3 is the 1.10 format's, with checksummed metadata (the
// HDF5 file format specification, "Disk Format: Level 0A").
TEST_F(Hdf5Util, FilesAreWrittenInTheChecksummedFormat) {
  H5F_info2_t info;
  ASSERT_GE(H5Fget_info2(root(), &info), 0);
  EXPECT_EQ(info.super.version, 3u);
}

// Files written before storesep wrote fixed-length strings still read.
TEST_F(Hdf5Util, VariableLengthStringsOfOlderFilesStillRead) {
  const Handle type = VariableStringType(check_);
  const Handle space = Space(H5Screate(H5S_SCALAR), check_, "space");
  const Handle a = Attribute(
      H5Acreate2(root(), "old", type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), check_, "a");
  const char* text = "written by h5py";
  ASSERT_GE(H5Awrite(a.get(), type.get(), &text), 0);
  EXPECT_EQ(ReadStringAttribute(root(), "old", check_), "written by h5py");
}

// H5Aread writes every element the attribute holds: two values read into one
// overran the caller's variable before.
TEST_F(Hdf5Util, ANumericAttributeHoldingTwoValuesIsRefused) {
  const std::array<std::int64_t, 2> two = {1, 2};
  RawAttribute("version", H5T_NATIVE_INT64, 2, two.data());
  EXPECT_THAT([&] { ReadAttribute<std::int64_t>(root(), "version", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("not a single value")));
  EXPECT_THAT([&] { ReadAttribute<double>(root(), "version", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("not a single value")));
}

TEST_F(Hdf5Util, WrongTypesAndMissingPartsAreRefusedByName) {
  const double half = 0.5;
  RawAttribute("real", H5T_NATIVE_DOUBLE, 1, &half);
  EXPECT_DOUBLE_EQ(ReadAttribute<double>(root(), "real", check_), 0.5);
  EXPECT_THAT([&] { ReadAttribute<std::int64_t>(root(), "real", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("not an integer")));
  EXPECT_THAT([&] { ReadAttribute<std::string>(root(), "real", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("not a string")));
  EXPECT_THAT([&] { ReadAttribute<double>(root(), "absent", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("attribute 'absent' is missing")));
  WriteStringDataset(root(), "words", {"x"}, false, H5P_DEFAULT, check_);
  EXPECT_THAT([&] { ReadNumericDataset<double>(root(), "words", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("not numeric (string data")));
}

TEST_F(Hdf5Util, ADatasetOfHigherRankThanExpectedIsRefused) {
  const std::array<hsize_t, 2> dims = {2, 3};
  const Handle space = Space(H5Screate_simple(2, dims.data(), nullptr), check_, "space");
  const Handle d = Dataset(H5Dcreate2(root(), "table", H5T_IEEE_F64LE, space.get(), H5P_DEFAULT,
                                      H5P_DEFAULT, H5P_DEFAULT),
                           check_, "d");
  EXPECT_THAT([&] { ReadNumericDataset<double>(root(), "table", check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("rank 2, at most 1 expected")));
  std::vector<hsize_t> got;
  EXPECT_EQ(ReadNumericDataset<double>(root(), "table", check_, 2, &got).size(), 6u);
  EXPECT_EQ(got, (std::vector<hsize_t>{2, 3}));
}

TEST_F(Hdf5Util, ValuesOutsideTheirRangeAreRefusedNamingTheElement) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NO_THROW(RequireWithin({1.0, -1e100}, "basis", 1e100, check_));
  EXPECT_THAT([&] { RequireWithin({1.0, nan}, "basis", 1e100, check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("'basis' element 1: nan")));
  EXPECT_THAT([&] { RequireWithin({1e300}, "basis", 1e100, check_); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("element 0: 1e+300")));
  EXPECT_EQ(RequireWhole(3.0, "count", 0, 10, check_), 3.0);
  for (const double bad : {nan, 2.5, -1.0, 11.0, std::numeric_limits<double>::infinity()}) {
    EXPECT_THAT([&] { RequireWhole(bad, "count", 0, 10, check_); },
                ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("'count'")))
        << bad;
  }
}

}  // namespace
}  // namespace storesep::core::hdf5
