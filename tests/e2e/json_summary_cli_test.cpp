// The `--json` summaries of `run`, `captive` and `grid` (docs/cli.md, issue 18
// point 4): each parsed by nlohmann-json, its values checked against the
// record or grid set the same command wrote.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <fstream>
#include <iterator>
#include <string>

#include <nlohmann/json.hpp>

#include "storesep/core/record.hpp"
#include "storesep/core/trajectory_point.hpp"
#include "storesep/flowfield/grid_set.hpp"

#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;
using storesep::core::ReadTrajectoryRecord;
using storesep::core::TerminationKindName;
using storesep::core::TrajectoryRecord;
using storesep::testing::Storesep;

std::string Data(const std::string& rel) { return std::string(STORESEP_DATA_DIR) + "/" + rel; }

class JsonSummaryCli : public storesep::testing::ScratchDirTest {};

/// stdout's one line of JSON (stderr's progress and messages come before it).
Json ParseSummary(const std::string& output) {
  const auto at = output.rfind("\n{");
  return Json::parse(at == std::string::npos ? output : output.substr(at + 1));
}

/// The summary's termination and `last` are the record's termination and last row, exactly:
/// nlohmann writes a double in a form that reads back to the same bits.
::testing::AssertionResult SummaryMatchesRecord(const Json& j, const TrajectoryRecord& rec,
                                                const std::string& path) {
  const Json& t = j.at("termination");
  if (t.at("kind") != TerminationKindName(rec.termination.kind) ||
      t.at("reason") != rec.termination.reason || t.at("t_s") != rec.termination.t_s ||
      t.at("normal") != storesep::core::IsNormalTermination(rec.termination.kind)) {
    return ::testing::AssertionFailure() << "termination " << t.dump() << " vs the record's "
                                         << rec.termination.reason;
  }
  if (j.at("points") != rec.size()) {
    return ::testing::AssertionFailure() << j.at("points") << " points, the record has " << rec.size();
  }
  if (j.at("record") != path) return ::testing::AssertionFailure() << "record " << j.at("record");
  const Json& last = j.at("last");
  if (last.size() != storesep::core::kNumRequiredCsvColumns) {
    return ::testing::AssertionFailure() << "last has " << last.size() << " members";
  }
  for (std::size_t i = 0; i < storesep::core::kNumRequiredCsvColumns; ++i) {
    const std::string name(storesep::core::kColumns[i].name);
    const double want = rec.column(name).back();
    if (!last.at(name).is_number() || last.at(name).get<double>() != want) {
      return ::testing::AssertionFailure() << "last." << name << " = " << last.at(name)
                                           << ", the record's last row has " << want;
    }
  }
  return ::testing::AssertionSuccess();
}

/// The summary's rig figures are its /rig table's: the readings (rows with
/// `measured` set) and the rig time of the last row.
::testing::AssertionResult RigFiguresMatch(const Json& j, const storesep::core::AuxTable& rig) {
  double measured = 0.0;
  for (const double m : rig.column("measured")) measured += m;
  const double rig_time_s = rig.column("rig_time_s").back();
  if (j.at("rig_points") != measured || j.at("rig_time_s") != rig_time_s ||
      j.at("tunnel_minutes") != rig_time_s / 60.0) {
    return ::testing::AssertionFailure() << j.dump() << " against " << measured
                                         << " readings, rig time " << rig_time_s << " s";
  }
  return ::testing::AssertionSuccess();
}

/// Rows of a /rig table with the given event code (docs/rig.md).
std::size_t RowsWithEvent(const storesep::core::AuxTable& rig, double event) {
  std::size_t n = 0;
  for (const double e : rig.column("event")) n += e == event ? 1 : 0;
  return n;
}

TEST_F(JsonSummaryCli, RunsJsonIsTheRecordItWroteWithNullForTimesThatDidNotHappen) {
  const auto r = Storesep("run " + Data("decks/finned_store_2000lb.toml") + " -o " + Path("a.h5") +
                          " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json j = ParseSummary(r.output);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("a.h5"));
  EXPECT_TRUE(SummaryMatchesRecord(j, rec, Path("a.h5")));
  EXPECT_GT(j.at("passes").get<double>(), j.at("points").get<double>());
  // The 2000-lb store hangs on ejectors, no rail: no forward hook leaves a rail
  // (NaN inside, null here), and the closed-form field has no data to leave.
  EXPECT_TRUE(j.at("initial_release_s").is_null());
  EXPECT_TRUE(j.at("left_data_at_s").is_null());
}

TEST_F(JsonSummaryCli, ARunThatBecameNonFiniteIsStillJsonAndKeepsItsLastFinitePoint) {
  // C_N of 1e308: the first step's acceleration overflows.
  const std::string huge = Write("huge.toml", "[aero.closed_form]\nnormal0 = 1e308\n");
  const auto r = Storesep("run " + Data("decks/finned_store_2000lb.toml") + " " + huge + " -o " +
                          Path("n.h5") + " --json");
  ASSERT_EQ(r.exit_code, 1) << r.output;
  const Json j = ParseSummary(r.output);
  EXPECT_EQ(j.at("termination").at("kind"), "non_finite");
  EXPECT_EQ(j.at("termination").at("normal"), false);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("n.h5"));
  EXPECT_TRUE(SummaryMatchesRecord(j, rec, Path("n.h5")));
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("nan")));
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("inf,")));
}

TEST_F(JsonSummaryCli, CaptivesJsonIsTheRecordAndRigTableItWrote) {
  const std::string vt = Data("rig/vt_finned_store.toml");
  const auto r = Storesep("captive " + Data("decks/finned_store_2000lb.toml") + " --rig sim:" + vt +
                          " -o " + Path("c.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json j = ParseSummary(r.output);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("c.h5"));
  EXPECT_TRUE(SummaryMatchesRecord(j, rec, Path("c.h5")));
  EXPECT_TRUE(RigFiguresMatch(j, rec.aux.at("rig")));
  EXPECT_EQ(j.at("repositions"), 0);
  EXPECT_EQ(j.at("prediction").at("mode"), "fixed");
  EXPECT_EQ(j.at("prediction").at("miss_share"), 0.0);
}

// The 1968 prediction's hits and misses: a miss is a /rig row of event 9,
// a hit an accepted trajectory reading after the first point's.
TEST_F(JsonSummaryCli, AnAdaptiveCaptivesJsonCountsItsHitsAndMissesAsItsRigTable) {
  constexpr double kTrajectoryPoint = 3.0, kPredictionMiss = 9.0;
  const auto r = Storesep("captive " + Data("decks/finned_store_2000lb.toml") + " --rig sim:" +
                          Data("rig/vt_finned_store.toml") + " --prediction adaptive -o " +
                          Path("a.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json j = ParseSummary(r.output);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("a.h5"));
  EXPECT_TRUE(SummaryMatchesRecord(j, rec, Path("a.h5")));
  const auto& rig = rec.aux.at("rig");
  EXPECT_TRUE(RigFiguresMatch(j, rig));
  const Json& p = j.at("prediction");
  EXPECT_EQ(p.at("mode"), "adaptive");
  const std::size_t misses = RowsWithEvent(rig, kPredictionMiss);
  const std::size_t hits = RowsWithEvent(rig, kTrajectoryPoint) - 1;
  EXPECT_GT(misses, 0u);
  EXPECT_EQ(p.at("misses"), misses);
  EXPECT_EQ(p.at("hits"), hits);
  EXPECT_EQ(p.at("miss_share"), static_cast<double>(misses) / static_cast<double>(hits + misses));
}

TEST_F(JsonSummaryCli, ACaptiveRunThatCannotReachItsRigIsJsonSayingSo) {
  const auto r = Storesep("captive " + Data("decks/finned_store_2000lb.toml") +
                          " --rig tcp://127.0.0.1:9 --setup " + Data("rig/vt_finned_store.toml") +
                          " -o " + Path("b.h5") + " --json");
  ASSERT_EQ(r.exit_code, 1) << r.output;
  const Json j = ParseSummary(r.output);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("b.h5"));
  EXPECT_EQ(j.at("termination").at("kind"), "aborted");
  EXPECT_EQ(j.at("termination").at("reason"), rec.termination.reason);
  EXPECT_EQ(j.at("points"), 0);
  EXPECT_EQ(j.at("record"), Path("b.h5"));
}

TEST_F(JsonSummaryCli, GridsJsonIsTheGridSetAndRigRecordItWrote) {
  const auto r = Storesep("grid " + Data("rig/grid_pylon.toml") + " --rig sim:" +
                          Data("rig/vt_finned_store.toml") + " -o " + Path("g.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json j = ParseSummary(r.output);
  const auto set = storesep::flowfield::ReadGridSet(Path("g.h5"));
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("g.rig.h5"));
  EXPECT_EQ(j.at("complete"), true);
  EXPECT_EQ(j.at("points"), set.points.size());
  EXPECT_EQ(j.at("output"), Path("g.h5"));
  EXPECT_EQ(j.at("record"), Path("g.rig.h5"));
  EXPECT_TRUE(RigFiguresMatch(j, rec.aux.at("rig")));
}

TEST_F(JsonSummaryCli, AGridCutShortByAFaultIsJsonWithItsReason) {
  std::string text;
  {
    std::ifstream in(Data("rig/vt_finned_store.toml"));
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::string rel = "config = \"../flowfield/virtual_tunnel.toml\"";
  text.replace(text.find(rel), rel.size(),
               "config = \"" + Data("flowfield/virtual_tunnel.toml") + "\"");
  const std::string vt = Write("vt.toml", text + "\n[virtual_tunnel.faults]\nestop_at_move = 5\n");
  const auto r = Storesep("grid " + Data("rig/grid_pylon.toml") + " --rig sim:" + vt + " -o " +
                          Path("p.h5") + " --json");
  ASSERT_EQ(r.exit_code, 1) << r.output;
  const Json j = ParseSummary(r.output);
  const TrajectoryRecord rec = ReadTrajectoryRecord(Path("p.rig.h5"));
  EXPECT_EQ(j.at("complete"), false);
  EXPECT_THAT(j.at("reason").get<std::string>(), HasSubstr("emergency stop"));
  EXPECT_THAT(rec.termination.reason, HasSubstr(j.at("reason").get<std::string>()));
}

}  // namespace
