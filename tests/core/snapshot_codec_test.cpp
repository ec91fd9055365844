// The per-point snapshot encoding (snapshot_codec.hpp) and the record's
// /snapshots table: a snapshot comes back bit for bit, a torn or foreign
// encoding is refused, and ReadForResume cuts the record at the last
// complete snapshot.
#include "storesep/core/snapshot_codec.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstring>
#include <limits>

#include "storesep/core/record_resume.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::core {
namespace {

using ::testing::HasSubstr;

StateSnapshot Sample() {
  StateSnapshot s;
  s.reals["a"] = {1.0, -0.0, std::numeric_limits<double>::quiet_NaN(), 1e-310, 0.1};
  s.reals["empty"] = {};
  s.integers["n"] = -42;
  s.integers["big"] = std::numeric_limits<std::int64_t>::max();
  s.strings["method"] = "adams-moulton";
  s.strings["blank"] = "";
  return s;
}

TEST(SnapshotCodec, RoundTripsBitForBit) {
  const StateSnapshot s = Sample();
  const StateSnapshot back = DecodeSnapshot(EncodeSnapshot(s));
  ASSERT_EQ(back.reals.size(), s.reals.size());
  for (const auto& [name, values] : s.reals) {
    const auto& got = back.reals.at(name);
    ASSERT_EQ(got.size(), values.size()) << name;
    EXPECT_EQ(std::memcmp(got.data(), values.data(), values.size() * sizeof(double)), 0) << name;
  }
  EXPECT_EQ(back.integers, s.integers);
  EXPECT_EQ(back.strings, s.strings);
}

TEST(SnapshotCodec, RefusesEveryTruncation) {
  const std::vector<std::uint8_t> bytes = EncodeSnapshot(Sample());
  for (std::size_t n = 0; n < bytes.size(); ++n) {
    EXPECT_THROW(DecodeSnapshot(std::span(bytes.data(), n)), SnapshotFormatError) << n;
  }
}

TEST(SnapshotCodec, RefusesAnotherVersionNamingIt) {
  std::vector<std::uint8_t> bytes = EncodeSnapshot(Sample());
  bytes[4] = 7;  // the version word follows the 4-byte magic
  try {
    DecodeSnapshot(bytes);
    FAIL() << "decoded";
  } catch (const SnapshotFormatError& e) {
    EXPECT_THAT(e.what(), HasSubstr("version 7"));
  }
}

TEST(SnapshotCodec, ChecksumSeesAOneBitChange) {
  std::vector<std::uint8_t> bytes = EncodeSnapshot(Sample());
  const std::uint64_t before = SnapshotChecksum(bytes);
  bytes[bytes.size() / 2] ^= 1;
  EXPECT_NE(SnapshotChecksum(bytes), before);
}

class SnapshotTable : public storesep::testing::ScratchDirTest {};

/// A killed run: points 1..n, each with its snapshot (x = its index).
void WriteKilled(const std::string& path, int n) {
  const auto writer = MakeHdf5RecordWriter(path);
  RecordHeader header;
  header.deck_text = "title = \"t\"\n";
  header.aux_tables.push_back({"aux", "test table", {{"v", "1", "a value"}}});
  writer->Begin(header);
  for (int i = 0; i < n; ++i) {
    TrajectoryPoint p;
    p.values[0] = i;
    p.source = "model";
    writer->Append(p);
    writer->AppendAux(0, {10.0 * i});
    writer->AppendAux(0, {10.0 * i + 1});
    StateSnapshot s;
    s.reals["x"] = {static_cast<double>(i)};
    writer->AppendSnapshot(s);
  }
}  // not finished: closed as a kill would leave it, but readable

TEST_F(SnapshotTable, ResumesAtTheLastSnapshotWithTheTablesCutThere) {
  WriteKilled(Path("r.h5"), 5);
  const ResumableRecord r = ReadForResume(Path("r.h5"));
  EXPECT_EQ(r.points, 5u);
  EXPECT_EQ(r.snapshot.reals.at("x"), std::vector<double>{4.0});
  EXPECT_EQ(r.snapshot.integers.at(std::string(kSnapshotPointsKey)), 5);
  EXPECT_EQ(r.record.aux.at("aux").rows, 10u);
  EXPECT_EQ(r.snapshot_rows.size(), 5u);
}

TEST_F(SnapshotTable, ATornLastRowFallsBackToTheOneBefore) {
  WriteKilled(Path("r.h5"), 5);
  {
    // The last row's checksum, as a kill between the data and its check leaves it.
    const hid_t file = H5Fopen(Path("r.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hid_t d = H5Dopen2(file, "snapshots/checksum", H5P_DEFAULT);
    const hid_t space = H5Dget_space(d);
    const hsize_t at = 4, one = 1;
    H5Sselect_hyperslab(space, H5S_SELECT_SET, &at, nullptr, &one, nullptr);
    const hid_t mem = H5Screate_simple(1, &one, nullptr);
    const std::int64_t wrong = 12345;
    ASSERT_GE(H5Dwrite(d, H5T_NATIVE_INT64, mem, space, H5P_DEFAULT, &wrong), 0);
    H5Sclose(mem);
    H5Sclose(space);
    H5Dclose(d);
    H5Fclose(file);
  }
  const ResumableRecord r = ReadForResume(Path("r.h5"));
  EXPECT_EQ(r.points, 4u);
  EXPECT_EQ(r.snapshot.reals.at("x"), std::vector<double>{3.0});
  EXPECT_EQ(r.record.size(), 4u);
  EXPECT_EQ(r.record.aux.at("aux").rows, 8u);
}

TEST_F(SnapshotTable, AFinishedRecordHasNothingToResume) {
  {
    const auto writer = MakeHdf5RecordWriter(Path("f.h5"));
    writer->Begin(RecordHeader{});
    writer->Finish(Termination{}, StateSnapshot{});
  }
  EXPECT_THROW(ReadForResume(Path("f.h5")), NothingToResume);
}

TEST_F(SnapshotTable, AnotherDeckIsNamedLineByLine) {
  RecordHeader record, run;
  record.deck_text = "a = 1\nb = 2\n";
  run.deck_text = "a = 1\nb = 3\n";
  try {
    RequireSameRun("r.h5", record, run);
    FAIL() << "accepted";
  } catch (const ResumeError& e) {
    EXPECT_THAT(e.what(), HasSubstr("line 2: the record has 'b = 2', the decks given have 'b = 3'"));
  }
  run.deck_text = record.deck_text;
  record.integrator = {{"dt_s", "0.001"}};
  run.integrator = {{"dt_s", "0.002"}};
  EXPECT_THROW(RequireSameRun("r.h5", record, run), ResumeError);
}

}  // namespace
}  // namespace storesep::core
