#include "storesep/core/record.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace storesep::core {
namespace {

namespace fs = std::filesystem;

/// A fresh directory under /tmp for each test, removed afterwards.
class RecordTestDir : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path("/tmp") / ("storesep_" + std::string(info->test_suite_name()) + "_" +
                               info->name() + "_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }
  std::string File(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

using RecordHdf5Test = RecordTestDir;
using RecordCsvTest = RecordTestDir;

// A quiet NaN with a payload: only a lossless record gives these bits back.
const double kPayloadNaN = std::bit_cast<double>(std::uint64_t{0x7ff800000000beefULL});

/// Point k of a synthetic run: every column distinct, most values not exactly
/// representable in decimal, and some points holding the awkward doubles
/// (-0, subnormal, largest, infinities, a NaN payload).
TrajectoryPoint MakePoint(std::size_t k) {
  TrajectoryPoint p;
  for (std::size_t c = 0; c < kNumColumns; ++c) {
    p.values[c] = std::sin(0.1 * static_cast<double>(k) + static_cast<double>(c)) *
                  std::pow(10.0, static_cast<double>(c % 7) - 3.0);
  }
  p[Column::kT] = 0.01 * static_cast<double>(k);
  if (k % 5 == 2) {
    p[Column::kCm] = -0.0;
    p[Column::kCl] = std::numeric_limits<double>::denorm_min();
    p[Column::kCn] = std::numeric_limits<double>::max();
    p[Column::kFE1] = std::numeric_limits<double>::infinity();
    p[Column::kFE2] = -std::numeric_limits<double>::infinity();
    p[Column::kLanyard] = kPayloadNaN;
  }
  static constexpr std::string_view kLabels[] = {"model", "rig", "extension", "sixteen_bytes_ok"};
  p.source = kLabels[k % 4];
  return p;
}

RecordHeader MakeHeader() {
  RecordHeader h;
  h.title = "GBU-test store, left inboard pylon, M 0.85";
  h.deck_text =
      "[store]\nweight_lb = 2000.0\nname = \"Mk 84 \\u00e9 \xc3\xa9\"\n\n[flight]\nmach = 0.85\n";
  h.build_version = "0.1.0+test";
  h.aero_source = "closed-form free fall (no aerodynamics)";
  // Deliberately not alphabetical: the record keeps this order.
  h.integrator = {{"method", "adams_moulton"},
                  {"dt_s", "0.001"},
                  {"kint", "4"},
                  {"empty_setting", ""},
                  {"dt_data_s", "0.01"}};
  return h;
}

StateSnapshot MakeSnapshot() {
  StateSnapshot s;
  s.reals["state"] = {1.0, -0.0, 1e-300, kPayloadNaN, std::numeric_limits<double>::infinity()};
  s.reals["derivative_history"] = {0.1, 0.2, 0.30000000000000004};
  s.reals["empty_stack"] = {};
  s.integers["npass"] = 3;
  s.integers["negative"] = -42;
  s.integers["largest"] = std::numeric_limits<std::int64_t>::max();
  s.integers["smallest"] = std::numeric_limits<std::int64_t>::min();
  s.strings["method"] = "adams_moulton";
  s.strings["empty"] = "";
  s.strings["multiline"] = "line 1\nline 2\t\xc3\xa9";
  return s;
}

::testing::AssertionResult SameBits(double a, double b) {
  if (std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b)) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure()
         << a << " (0x" << std::hex << std::bit_cast<std::uint64_t>(a) << ") != " << b << " (0x"
         << std::bit_cast<std::uint64_t>(b) << ")";
}

::testing::AssertionResult SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) {
    return ::testing::AssertionFailure() << "sizes " << a.size() << " and " << b.size();
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (auto r = SameBits(a[i], b[i]); !r) return r << " at index " << i;
  }
  return ::testing::AssertionSuccess();
}

/// Every column of points 0..n-1 of `record` holds exactly MakePoint(k).
::testing::AssertionResult HoldsPoints(const TrajectoryRecord& record, std::size_t n) {
  if (record.size() != n) {
    return ::testing::AssertionFailure() << record.size() << " points, expected " << n;
  }
  for (std::size_t k = 0; k < n; ++k) {
    const TrajectoryPoint expected = MakePoint(k);
    if (record.sources[k] != expected.source) {
      return ::testing::AssertionFailure() << "point " << k << " source '" << record.sources[k]
                                           << "', expected '" << expected.source << "'";
    }
    for (std::size_t c = 0; c < kNumColumns; ++c) {
      const std::string name(kColumns[c].name);
      const auto it = record.columns.find(name);
      if (it == record.columns.end()) return ::testing::AssertionFailure() << "no column " << name;
      if (it->second.size() != n) {
        return ::testing::AssertionFailure() << name << " has " << it->second.size() << " values";
      }
      if (auto r = SameBits(it->second[k], expected.values[c]); !r) {
        return r << " in column " << name << " at point " << k;
      }
    }
  }
  return ::testing::AssertionSuccess();
}

void WriteFinishedRecord(const std::string& path, std::size_t n, const Termination& termination) {
  auto writer = MakeHdf5RecordWriter(path, 0.0);
  writer->Begin(MakeHeader());
  for (std::size_t k = 0; k < n; ++k) writer->Append(MakePoint(k));
  writer->Finish(termination, MakeSnapshot());
}

#define EXPECT_THROW_MESSAGE(statement, exception, substring)                             \
  do {                                                                                    \
    try {                                                                                 \
      statement;                                                                          \
      ADD_FAILURE() << "expected " #exception " from " #statement;                        \
    } catch (const exception& e) {                                                        \
      EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)                 \
          << "message \"" << e.what() << "\" does not contain \"" << (substring) << "\""; \
    }                                                                                     \
  } while (false)

TEST(RecordTerminationTest, NamesAndNormality) {
  EXPECT_STREQ(TerminationKindName(TerminationKind::kEndTime), "end_time");
  EXPECT_STREQ(TerminationKindName(TerminationKind::kMissDistance), "miss_distance");
  EXPECT_STREQ(TerminationKindName(TerminationKind::kAttitudeBound), "attitude_bound");
  EXPECT_STREQ(TerminationKindName(TerminationKind::kNonFinite), "non_finite");
  EXPECT_STREQ(TerminationKindName(TerminationKind::kAborted), "aborted");
  EXPECT_TRUE(IsNormalTermination(TerminationKind::kEndTime));
  EXPECT_TRUE(IsNormalTermination(TerminationKind::kMissDistance));
  EXPECT_TRUE(IsNormalTermination(TerminationKind::kAttitudeBound));
  EXPECT_FALSE(IsNormalTermination(TerminationKind::kNonFinite));
  EXPECT_FALSE(IsNormalTermination(TerminationKind::kAborted));
}

TEST_F(RecordHdf5Test, RoundTripIsLossless) {
  const std::string path = File("run.h5");
  const Termination termination{TerminationKind::kAttitudeBound,
                                "pitch bound (45.0 deg) at t = 0.312 s", 0.312};
  constexpr std::size_t kPoints = 57;
  WriteFinishedRecord(path, kPoints, termination);

  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  const RecordHeader header = MakeHeader();
  EXPECT_EQ(record.header.title, header.title);
  EXPECT_EQ(record.header.deck_text, header.deck_text);
  EXPECT_EQ(record.header.build_version, header.build_version);
  EXPECT_EQ(record.header.aero_source, header.aero_source);
  EXPECT_EQ(record.header.integrator, header.integrator);  // same order too

  EXPECT_TRUE(record.finished);
  EXPECT_EQ(record.termination.kind, termination.kind);
  EXPECT_EQ(record.termination.reason, termination.reason);
  EXPECT_TRUE(SameBits(record.termination.t_s, termination.t_s));

  EXPECT_TRUE(HoldsPoints(record, kPoints));
  ASSERT_EQ(record.column_names.size(), kNumColumns);
  for (std::size_t c = 0; c < kNumColumns; ++c) {
    EXPECT_EQ(record.column_names[c], kColumns[c].name);  // kColumns order
    EXPECT_EQ(record.units.at(record.column_names[c]), kColumns[c].unit);
  }

  const StateSnapshot snapshot = MakeSnapshot();
  ASSERT_EQ(record.snapshot.reals.size(), snapshot.reals.size());
  for (const auto& [name, values] : snapshot.reals) {
    ASSERT_EQ(record.snapshot.reals.count(name), 1u) << name;
    EXPECT_TRUE(SameBits(record.snapshot.reals.at(name), values)) << name;
  }
  EXPECT_EQ(record.snapshot.integers, snapshot.integers);
  EXPECT_EQ(record.snapshot.strings, snapshot.strings);
}

TEST_F(RecordHdf5Test, RunWithoutPointsRoundTrips) {
  const std::string path = File("empty.h5");
  auto writer = MakeHdf5RecordWriter(path);
  writer->Begin(RecordHeader{});
  writer->Finish(Termination{TerminationKind::kAborted, "rig fault before release", 0.0},
                 StateSnapshot{});
  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_TRUE(record.finished);
  EXPECT_EQ(record.size(), 0u);
  EXPECT_EQ(record.column("t_s").size(), 0u);
  EXPECT_EQ(record.termination.reason, "rig fault before release");
  EXPECT_TRUE(record.header.deck_text.empty());
  EXPECT_TRUE(record.header.integrator.empty());
}

TEST_F(RecordHdf5Test, ColumnLookupNamesTheMissingColumn) {
  const std::string path = File("run.h5");
  WriteFinishedRecord(path, 3, Termination{});
  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_EQ(record.column("theta_deg").size(), 3u);
  EXPECT_THROW_MESSAGE(record.column("no_such_deg"), std::out_of_range, "no_such_deg");
}

TEST_F(RecordHdf5Test, WriterDestroyedWithoutFinishLeavesAnUnfinishedRecord) {
  const std::string path = File("unfinished.h5");
  constexpr std::size_t kPoints = 23;
  {
    // A long flush interval: the destructor's close must still write everything.
    auto writer = MakeHdf5RecordWriter(path, 3600.0);
    writer->Begin(MakeHeader());
    for (std::size_t k = 0; k < kPoints; ++k) writer->Append(MakePoint(k));
  }
  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_FALSE(record.finished);
  EXPECT_TRUE(HoldsPoints(record, kPoints));
  EXPECT_EQ(record.header.title, MakeHeader().title);
  EXPECT_EQ(record.termination.kind, TerminationKind::kAborted);
  EXPECT_NE(record.termination.reason.find("not finished"), std::string::npos)
      << record.termination.reason;
  EXPECT_TRUE(SameBits(record.termination.t_s, MakePoint(kPoints - 1)[Column::kT]));
  EXPECT_TRUE(record.snapshot.reals.empty());
  EXPECT_TRUE(record.snapshot.integers.empty());
}

/// Runs a writer in a forked child: `points_before_signal` points, then one
/// byte on a pipe, then (if `keep_writing`) more points until killed, else an
/// idle wait. The parent SIGKILLs the child after the byte arrives and, if
/// `kill_delay` is nonzero, after that much more time.
void WriteInChildAndKill(const std::string& path, double flush_interval_s,
                         std::size_t points_before_signal, bool keep_writing,
                         std::chrono::milliseconds kill_delay) {
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0) << "fork failed";
  if (child == 0) {
    close(fds[0]);
    try {
      auto writer = MakeHdf5RecordWriter(path, flush_interval_s);
      writer->Begin(MakeHeader());
      std::size_t k = 0;
      for (; k < points_before_signal; ++k) writer->Append(MakePoint(k));
      const char byte = 'N';
      if (write(fds[1], &byte, 1) != 1) _exit(3);
      if (keep_writing) {
        for (;; ++k) writer->Append(MakePoint(k));
      }
      for (;;) pause();
    } catch (...) {
      _exit(2);  // no gtest in the child: the parent sees no byte or this code
    }
  }
  close(fds[1]);
  char byte = 0;
  const ssize_t got = read(fds[0], &byte, 1);
  close(fds[0]);
  if (got == 1) std::this_thread::sleep_for(kill_delay);
  kill(child, SIGKILL);
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_EQ(got, 1) << "the child failed before writing its points (exit status "
                    << (WIFEXITED(status) ? WEXITSTATUS(status) : -1) << ")";
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
}

TEST_F(RecordHdf5Test, KilledRunKeepsEveryFlushedPoint) {
  const std::string path = File("killed.h5");
  constexpr std::size_t kPoints = 41;
  WriteInChildAndKill(path, 0.0, kPoints, false, std::chrono::milliseconds(0));
  if (::testing::Test::HasFatalFailure()) return;

  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_FALSE(record.finished);
  EXPECT_TRUE(HoldsPoints(record, kPoints));
  EXPECT_EQ(record.header.deck_text, MakeHeader().deck_text);
  EXPECT_EQ(record.header.integrator, MakeHeader().integrator);
  EXPECT_EQ(record.termination.kind, TerminationKind::kAborted);
}

TEST_F(RecordHdf5Test, KillDuringAWriteLeavesAConsistentPrefix) {
  // The kill lands in the middle of Append (extend, write, flush): the file
  // must still open and hold at least the points flushed before the signal,
  // each one whole and exact.
  const std::string path = File("killed_mid_write.h5");
  constexpr std::size_t kPoints = 10;
  WriteInChildAndKill(path, 0.0, kPoints, true, std::chrono::milliseconds(30));
  if (::testing::Test::HasFatalFailure()) return;

  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_FALSE(record.finished);
  EXPECT_GE(record.size(), kPoints);
  EXPECT_TRUE(HoldsPoints(record, record.size()));
}

TEST_F(RecordHdf5Test, KilledRunWithLongFlushIntervalIsStillReadable) {
  // Nothing is promised about points since the last flush (here: Begin), but
  // the file opens, and whatever points it has are whole and exact.
  const std::string path = File("killed_unflushed.h5");
  constexpr std::size_t kPoints = 30;
  WriteInChildAndKill(path, 3600.0, kPoints, false, std::chrono::milliseconds(0));
  if (::testing::Test::HasFatalFailure()) return;

  const TrajectoryRecord record = ReadTrajectoryRecord(path);
  EXPECT_FALSE(record.finished);
  EXPECT_LE(record.size(), kPoints);
  EXPECT_TRUE(HoldsPoints(record, record.size()));
  EXPECT_EQ(record.header.title, MakeHeader().title);
}

TEST_F(RecordHdf5Test, MissingFileIsNamed) {
  const std::string path = File("does_not_exist.h5");
  EXPECT_THROW_MESSAGE(ReadTrajectoryRecord(path), std::runtime_error, path + "': no such file");
}

TEST_F(RecordHdf5Test, NonHdf5FileIsNamed) {
  const std::string path = File("not_hdf5.h5");
  std::ofstream(path) << "t_s,x_ft\n0,0\n";
  EXPECT_THROW_MESSAGE(ReadTrajectoryRecord(path), std::runtime_error,
                       path + "': not an HDF5 file");
}

TEST_F(RecordHdf5Test, Hdf5FileThatIsNotARecordIsNamed) {
  const std::string plain = File("plain.h5");
  const std::string other = File("other_format.h5");
  {
    const hid_t file = H5Fcreate(plain.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hid_t group = H5Gcreate2(file, "points", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(group, 0);
    H5Gclose(group);
    H5Fclose(file);
  }
  {
    const hid_t file = H5Fcreate(other.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, 9);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr = H5Acreate2(file, "format", type, space, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(attr, 0);
    ASSERT_GE(H5Awrite(attr, type, "grid-set\0"), 0);
    H5Aclose(attr);
    H5Sclose(space);
    H5Tclose(type);
    H5Fclose(file);
  }
  EXPECT_THROW_MESSAGE(ReadTrajectoryRecord(plain), std::runtime_error,
                       plain + "': an HDF5 file but not a storesep trajectory record");
  EXPECT_THROW_MESSAGE(ReadTrajectoryRecord(other), std::runtime_error,
                       other + "': not a storesep trajectory record (format = 'grid-set'");
}

TEST_F(RecordHdf5Test, UnwritablePathIsNamed) {
  const std::string path = File("no_such_dir/run.h5");
  EXPECT_THROW_MESSAGE(MakeHdf5RecordWriter(path), std::runtime_error,
                       path + "': creating the file failed");
}

TEST_F(RecordHdf5Test, BadSourceLabelsAndCallOrderAreRefused) {
  const std::string path = File("labels.h5");
  auto writer = MakeHdf5RecordWriter(path);
  EXPECT_THROW(writer->Append(MakePoint(0)), std::logic_error);
  writer->Begin(MakeHeader());
  EXPECT_THROW(writer->Begin(MakeHeader()), std::logic_error);
  TrajectoryPoint point = MakePoint(0);
  point.source = "seventeen_bytes_x";
  EXPECT_THROW_MESSAGE(writer->Append(point), std::invalid_argument, "seventeen_bytes_x");
  point.source = "";
  EXPECT_THROW(writer->Append(point), std::invalid_argument);
  writer->Append(MakePoint(0));
  writer->Finish(Termination{}, StateSnapshot{});
  EXPECT_THROW(writer->Finish(Termination{}, StateSnapshot{}), std::logic_error);
  EXPECT_THROW(writer->Append(MakePoint(1)), std::logic_error);
  EXPECT_TRUE(HoldsPoints(ReadTrajectoryRecord(path), 1));
}

TEST_F(RecordHdf5Test, DuplicateIntegratorKeyIsRefused) {
  auto writer = MakeHdf5RecordWriter(File("dup.h5"));
  RecordHeader header = MakeHeader();
  header.integrator.emplace_back("method", "rk4");
  EXPECT_THROW_MESSAGE(writer->Begin(header), std::invalid_argument,
                       "integrator setting 'method' appears twice");
}

TEST_F(RecordHdf5Test, NegativeFlushIntervalIsRefused) {
  EXPECT_THROW(MakeHdf5RecordWriter(File("x.h5"), -1.0), std::invalid_argument);
}

// --------------------------------------------------------------------------
// CSV export.

std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        fields.back() += ch;
      }
    } else if (ch == '"') {
      quoted = true;
    } else if (ch == ',') {
      fields.emplace_back();
    } else {
      fields.back() += ch;
    }
  }
  return fields;
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST_F(RecordCsvTest, HeaderStartsWithTheDesignColumnsThenTheRest) {
  const std::string path = File("run.csv");
  auto writer = MakeCsvRecordWriter(path);
  writer->Begin(MakeHeader());
  writer->Finish(Termination{}, StateSnapshot{});

  const std::vector<std::string> lines = ReadLines(path);
  ASSERT_EQ(lines.size(), 1u);
  const std::string design_columns =
      "t_s,x_ft,y_ft,z_ft,psi_deg,theta_deg,phi_deg,u_fps,v_fps,w_fps,p_degps,q_degps,r_degps,"
      "alpha_deg,beta_deg,CN,CY,CA,Cl,Cm,Cn,source";
  EXPECT_EQ(lines[0].substr(0, design_columns.size()), design_columns);

  std::vector<std::string> expected;
  for (std::size_t c = 0; c < kNumRequiredCsvColumns; ++c) expected.emplace_back(kColumns[c].name);
  expected.emplace_back("source");
  for (std::size_t c = kNumRequiredCsvColumns; c < kNumColumns; ++c) {
    expected.emplace_back(kColumns[c].name);
  }
  EXPECT_EQ(SplitCsvLine(lines[0]), expected);
}

TEST_F(RecordCsvTest, ValuesParseBackExactly) {
  const std::string path = File("run.csv");
  constexpr std::size_t kPoints = 12;
  {
    auto writer = MakeCsvRecordWriter(path);
    writer->Begin(MakeHeader());
    for (std::size_t k = 0; k < kPoints; ++k) {
      writer->Append(MakePoint(k));
      // Each line is flushed as it is written: it is on disk already.
      EXPECT_EQ(ReadLines(path).size(), k + 2);
    }
    writer->Finish(Termination{}, StateSnapshot{});
  }
  const std::vector<std::string> lines = ReadLines(path);
  ASSERT_EQ(lines.size(), kPoints + 1);
  const std::vector<std::string> header = SplitCsvLine(lines[0]);
  for (std::size_t k = 0; k < kPoints; ++k) {
    const TrajectoryPoint expected = MakePoint(k);
    const std::vector<std::string> fields = SplitCsvLine(lines[k + 1]);
    ASSERT_EQ(fields.size(), header.size()) << "line " << k + 2;
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (header[i] == "source") {
        EXPECT_EQ(fields[i], expected.source);
        continue;
      }
      std::size_t c = 0;
      while (kColumns[c].name != header[i]) ++c;
      const double parsed = std::strtod(fields[i].c_str(), nullptr);
      if (std::isnan(expected.values[c])) {
        EXPECT_TRUE(std::isnan(parsed)) << header[i] << " = " << fields[i];  // payload not kept
      } else {
        EXPECT_TRUE(SameBits(parsed, expected.values[c])) << header[i] << " = " << fields[i];
      }
    }
  }
}

TEST_F(RecordCsvTest, LabelsWithCommasAreQuoted) {
  const std::string path = File("quoted.csv");
  auto writer = MakeCsvRecordWriter(path);
  writer->Begin(MakeHeader());
  TrajectoryPoint point = MakePoint(0);
  point.source = "rig \"A\", run 3";
  writer->Append(point);
  writer->Finish(Termination{}, StateSnapshot{});
  const std::vector<std::string> lines = ReadLines(path);
  ASSERT_EQ(lines.size(), 2u);
  const std::vector<std::string> fields = SplitCsvLine(lines[1]);
  ASSERT_EQ(fields.size(), kNumColumns + 1);
  EXPECT_EQ(fields[kNumRequiredCsvColumns], "rig \"A\", run 3");
}

TEST_F(RecordCsvTest, UnwritablePathIsNamed) {
  const std::string path = File("no_such_dir/run.csv");
  EXPECT_THROW_MESSAGE(MakeCsvRecordWriter(path), std::runtime_error, path);
}

// --------------------------------------------------------------------------
// MultiSink.

/// Counts calls; optionally fails in Finish.
class CountingSink final : public RecordSink {
 public:
  explicit CountingSink(bool fail_finish = false) : fail_finish_(fail_finish) {}
  void Begin(const RecordHeader&) override { ++begins; }
  void Append(const TrajectoryPoint&) override { ++appends; }
  void Finish(const Termination&, const StateSnapshot&) override {
    ++finishes;
    if (fail_finish_) throw std::runtime_error("disk full");
  }
  int begins = 0, appends = 0, finishes = 0;

 private:
  bool fail_finish_;
};

TEST(RecordMultiSinkTest, FeedsEverySinkAndFinishesAllEvenIfOneFails) {
  CountingSink first(/*fail_finish=*/true), second;
  MultiSink sinks;
  sinks.Add(&first);
  sinks.Add(&second);
  sinks.Begin(RecordHeader{});
  sinks.Append(MakePoint(0));
  sinks.Append(MakePoint(1));
  EXPECT_THROW_MESSAGE(sinks.Finish(Termination{}, StateSnapshot{}), std::runtime_error,
                       "disk full");
  for (const CountingSink* sink : {&first, &second}) {
    EXPECT_EQ(sink->begins, 1);
    EXPECT_EQ(sink->appends, 2);
    EXPECT_EQ(sink->finishes, 1);
  }
}

}  // namespace
}  // namespace storesep::core
