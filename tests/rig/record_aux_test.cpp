// The record's auxiliary tables (the /rig group): written row by row beside
// /points with the same SWMR and flush rules, read back, and kill-safe.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>

#include "storesep/core/record.hpp"
#include "storesep/rig/session.hpp"

namespace storesep::rig {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("storesep-rig-aux-" + name)).string();
}

core::RecordHeader Header() {
  core::RecordHeader h;
  h.title = "aux test";
  h.deck_text = "title = \"x\"\n";
  h.build_version = "test";
  h.aero_source = "rig";
  h.integrator = {{"method", "adams_moulton"}};
  h.aux_tables.push_back(RigTableSpec());
  return h;
}

std::vector<double> Row(double t) {
  RigRow r;
  r.t_s = t;
  r.commanded.pitch_deg = 10.0 * t;
  r.set.pitch_deg = 10.0 * t + 0.01;
  r.coefficients.CN = t;
  return r.ToValues();
}

TEST(RecordAux, RowsRoundTripWithUnits) {
  const std::string path = TempPath("roundtrip.h5");
  {
    auto w = core::MakeHdf5RecordWriter(path, 0.0);
    w->Begin(Header());
    for (int i = 0; i < 700; ++i) {  // more than one 512-row chunk
      w->AppendAux(0, Row(0.001 * i));
      core::TrajectoryPoint p;
      p[core::Column::kT] = 0.001 * i;
      p.source = "rig";
      if (i % 10 == 0) w->Append(p);
    }
    w->Finish({core::TerminationKind::kEndTime, "end", 0.699}, {});
  }
  const core::TrajectoryRecord rec = core::ReadTrajectoryRecord(path);
  ASSERT_EQ(rec.aux.count("rig"), 1u);
  const core::AuxTable& rig = rec.aux.at("rig");
  EXPECT_EQ(rig.rows, 700u);
  EXPECT_EQ(rig.column_names.size(), kRigTableColumns);
  EXPECT_EQ(rig.column_names.front(), "t_s");
  EXPECT_EQ(rig.units.at("cmd_pitch_deg"), "deg");
  EXPECT_DOUBLE_EQ(rig.column("cmd_pitch_deg")[699], 6.99);
  EXPECT_DOUBLE_EQ(rig.column("CN")[300], 0.3);
  EXPECT_TRUE(std::isnan(rig.column("CN_pred")[0]));
  EXPECT_THAT(rig.description, HasSubstr("one row per rig point"));
  EXPECT_EQ(rec.size(), 70u);
  EXPECT_THROW(rig.column("nope"), std::out_of_range);
}

TEST(RecordAux, WrongRowsAndNamesAreRefused) {
  const std::string path = TempPath("refused.h5");
  auto w = core::MakeHdf5RecordWriter(path, 0.0);
  core::RecordHeader h = Header();
  h.aux_tables.push_back({"points", "clash", {{"a", "1", ""}}});
  EXPECT_THROW(w->Begin(h), std::invalid_argument);
  auto w2 = core::MakeHdf5RecordWriter(TempPath("refused2.h5"), 0.0);
  w2->Begin(Header());
  EXPECT_THROW(w2->AppendAux(0, {1.0, 2.0}), std::invalid_argument);
  EXPECT_THROW(w2->AppendAux(1, Row(0.0)), std::invalid_argument);
}

TEST(RecordAux, AKilledWriterLeavesEveryFlushedRowReadable) {
  const std::string path = TempPath("killed.h5");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    auto w = core::MakeHdf5RecordWriter(path, 0.0);
    w->Begin(Header());
    for (int i = 0; i < 250; ++i) {
      w->AppendAux(0, Row(0.01 * i));
      core::TrajectoryPoint p;
      p[core::Column::kT] = 0.01 * i;
      p.source = "rig";
      w->Append(p);
    }
    raise(SIGKILL);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  const core::TrajectoryRecord rec = core::ReadTrajectoryRecord(path);
  EXPECT_FALSE(rec.finished);
  EXPECT_EQ(rec.size(), 250u);
  EXPECT_EQ(rec.aux.at("rig").rows, 250u);
  EXPECT_DOUBLE_EQ(rec.aux.at("rig").column("t_s").back(), 2.49);
}

}  // namespace
}  // namespace storesep::rig
