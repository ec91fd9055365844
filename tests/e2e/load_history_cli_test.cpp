// The load-history aero source end to end (docs/load-history.md, the worked
// example): a run of the sample store in the analytic wing/pylon field, its
// aerodynamic loads written by `storesep loads` in several frames about a
// point away from the cg, replayed by `storesep run` with
// aero.source = "load_history", with both ejector directions. The replay must
// reproduce the original run to integration accuracy (issue 21: 1e-4 ft,
// 1e-3 deg over 1 s); a wrong frame or moment point must show as a deviation
// far beyond that; bad tables exit 2 naming file, row and column.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/core.h>

#include <filesystem>
#include <string>

#include "storesep/core/record.hpp"
#include "storesep/core/record_compare.hpp"
#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace storesep {
namespace {

using ::testing::HasSubstr;
using testing::Storesep;

constexpr double kReplayTol_ft = 1e-4;   // issue 21's acceptance
constexpr double kReplayTol_deg = 1e-3;

std::string Deck(const std::string& name) { return std::string(STORESEP_DATA_DIR) + "/decks/" + name; }

class LoadHistoryCliTest : public testing::ScratchDirTest {
 protected:
  /// The original run: the sample store in the analytic field, the field
  /// sampled at every step and every step recorded (the table's knots).
  std::string RunOriginal(const std::string& direction) {
    const std::string over = Write("orig_" + direction + ".toml", fmt::format(R"(
[ejector]
direction = "{}"
[integration]
sampling = "continuous"
record_every_step = true
)", direction));
    const std::string out = Path("orig_" + direction + ".h5");
    const auto r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " +
                            Deck("wing_pylon_field.toml") + " " + over + " -o " + out);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return out;
  }

  /// The replay deck: the same store and ejectors, the load history as the
  /// aero source; damping 0 (the table holds the damping the run applied).
  std::string ReplayDeck(const std::string& name, const std::string& direction,
                         const std::string& table, const std::string& declarations) {
    return Write(name, fmt::format(R"(
[store]
clp_per_rad = 0.0
cmq_per_rad = 0.0
cnr_per_rad = 0.0
[ejector]
direction = "{}"
[integration]
sampling = "continuous"
record_every_step = true
[aero]
source = "load_history"
[aero.load_history]
file = "{}"
{}
)", direction, table, declarations));
  }

  core::RecordComparison Replay(const std::string& deck, const std::string& original) {
    const std::string out = deck + ".h5";
    const auto r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " + deck + " -o " + out);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return core::CompareRecords(core::ReadTrajectoryRecord(original), core::ReadTrajectoryRecord(out));
  }
};

double MaxOf(const core::RecordComparison& c, std::initializer_list<const char*> columns) {
  double m = 0.0;
  for (const auto& d : c.columns) {
    for (const char* name : columns) {
      if (d.column == name) m = std::max(m, d.max_abs);
    }
  }
  return m;
}
double PositionDev(const core::RecordComparison& c) { return MaxOf(c, {"x_ft", "y_ft", "z_ft"}); }
double AttitudeDev(const core::RecordComparison& c) {
  return MaxOf(c, {"psi_deg", "theta_deg", "phi_deg"});
}

struct TableCase {
  const char* name;
  const char* loads_args;    // `storesep loads` options
  const char* declarations;  // [aero.load_history] keys
  const char* extension;
};

// Moment point 1.5 ft forward, 0.1 ft right, 0.2 ft up of the cg.
constexpr TableCase kTables[] = {
    {"body_coefficients", "--axes body --moment-point-ft 1.5 0.1 -0.2",
     "axes = \"body\"\nmoment_point_ft = [1.5, 0.1, -0.2]", ".csv"},
    {"body_loads", "--axes body --moment-point-ft 1.5 0.1 -0.2 --dimensional",
     "axes = \"body\"\nmoment_point_ft = [1.5, 0.1, -0.2]", ".csv"},
    {"flight_coefficients", "--axes flight --moment-point-ft 1.5 0.1 -0.2",
     "axes = \"flight\"\nmoment_point_ft = [1.5, 0.1, -0.2]", ".h5"},
    {"flight_loads", "--axes flight --moment-point-ft 1.5 0.1 -0.2 --dimensional",
     "axes = \"flight\"\nmoment_point_ft = [1.5, 0.1, -0.2]", ".csv"},
    {"pylon_loads", "--axes pylon --moment-point-ft 1.5 0.1 -0.2 --dimensional",
     "axes = \"pylon\"\nmoment_point_ft = [1.5, 0.1, -0.2]", ".h5"},
    {"rotated_loads",
     "--axes rotated --rotation-from-flight-deg 10 -5 30 --moment-point-ft 1.5 0.1 -0.2 --dimensional",
     "axes = \"rotated\"\nrotation_from_flight_deg = [10.0, -5.0, 30.0]\nmoment_point_ft = [1.5, 0.1, -0.2]",
     ".csv"},
};

TEST_F(LoadHistoryCliTest, ReplayReproducesTheOriginalRunInEveryFrameAndBothEjectorDirections) {
  for (const char* direction : {"body", "carriage"}) {
    const std::string original = RunOriginal(direction);
    for (const TableCase& t : kTables) {
      const std::string table = Path(fmt::format("{}_{}{}", direction, t.name, t.extension));
      const auto w = Storesep("loads " + original + " -o " + table + " " + t.loads_args);
      ASSERT_EQ(w.exit_code, 0) << w.output;
      const auto c = Replay(ReplayDeck(fmt::format("replay_{}_{}.toml", direction, t.name),
                                       direction, table, t.declarations),
                            original);
      EXPECT_GT(c.common_points, 1000u);
      EXPECT_NEAR(c.t_last_s, 1.0, 1e-9);
      EXPECT_LT(PositionDev(c), kReplayTol_ft) << direction << " " << t.name;
      EXPECT_LT(AttitudeDev(c), kReplayTol_deg) << direction << " " << t.name;
      RecordProperty(fmt::format("{}_{}", direction, t.name),
                     fmt::format("{:.2e} ft, {:.2e} deg", PositionDev(c), AttitudeDev(c)));
    }
  }
}

// The two ejector directions fly measurably different trajectories on the
// sample store (the body line tilts with the store's pitch).
TEST_F(LoadHistoryCliTest, TheEjectorDirectionsDifferOnTheSampleStore) {
  const auto c = core::CompareRecords(core::ReadTrajectoryRecord(RunOriginal("body")),
                                      core::ReadTrajectoryRecord(RunOriginal("carriage")));
  EXPECT_GT(MaxOf(c, {"x_ft"}), 100 * kReplayTol_ft);
  RecordProperty("body_vs_carriage", fmt::format("{:.4f} ft in x", MaxOf(c, {"x_ft"})));
}

// A flight-axis table read as a body-axis one, and moments about the point
// read as moments about the cg: deviations far beyond the replay's.
TEST_F(LoadHistoryCliTest, AWrongFrameOrMomentPointShowsAsADeviation) {
  const std::string original = RunOriginal("body");
  const std::string table = Path("flight.csv");
  ASSERT_EQ(Storesep("loads " + original + " -o " + table +
                     " --axes flight --moment-point-ft 1.5 0.1 -0.2 --dimensional")
                .exit_code,
            0);
  const auto wrong_frame = Replay(
      ReplayDeck("wrong_frame.toml", "body", table, "axes = \"body\"\nmoment_point_ft = [1.5, 0.1, -0.2]"),
      original);
  const auto wrong_point = Replay(
      ReplayDeck("wrong_point.toml", "body", table, "axes = \"flight\"\nmoment_point_ft = [0.0, 0.0, 0.0]"),
      original);
  EXPECT_GT(PositionDev(wrong_frame), 100 * kReplayTol_ft);
  EXPECT_GT(AttitudeDev(wrong_point), 100 * kReplayTol_deg);
  RecordProperty("wrong_frame", fmt::format("{:.3f} ft, {:.3f} deg", PositionDev(wrong_frame),
                                            AttitudeDev(wrong_frame)));
  RecordProperty("wrong_point", fmt::format("{:.3f} ft, {:.3f} deg", PositionDev(wrong_point),
                                            AttitudeDev(wrong_point)));
  // `compare` names the columns that deviate.
  const auto shown = Storesep("compare " + original + " " + Path("wrong_point.toml.h5"));
  EXPECT_EQ(shown.exit_code, 0) << shown.output;
  EXPECT_THAT(shown.output, HasSubstr("theta_deg"));
}

// Bad tables and declarations: exit 2, the message names file, row and column
// (or the deck key), and no record is written.
TEST_F(LoadHistoryCliTest, BadTablesAndDeclarationsExitTwoNamingTheCell) {
  const std::string header = "t_s,fx_lb,fy_lb,fz_lb,mx_ftlb,my_ftlb,mz_ftlb\n";
  const std::string ok_rows = "0,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n1.0,0,0,0,0,0,0\n";
  const std::string body = "axes = \"body\"\nmoment_point_ft = [0.0, 0.0, 0.0]";
  struct Bad {
    const char* name;
    std::string table;
    std::string declarations;
    std::string expected;
  };
  const Bad cases[] = {
      {"backwards", header + "0,0,0,0,0,0,0\n0.6,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n1,0,0,0,0,0,0\n", body,
       "row 3 (line 4), column 't_s': time runs backwards"},
      {"nan", header + "0,0,0,0,0,0,0\n0.5,0,0,nan,0,0,0\n1,0,0,0,0,0,0\n", body,
       "row 2 (line 3), column 'fz_lb': value is NaN"},
      {"text", header + "0,0,0,0,0,0,0\n0.5,0,abc,0,0,0,0\n1,0,0,0,0,0,0\n", body,
       "row 2 (line 3), column 'fy_lb': 'abc' is not a number"},
      {"missing_column", "t_s,fx_lb,fy_lb,fz_lb,mx_ftlb,my_ftlb\n0,0,0,0,0,0\n1,0,0,0,0,0\n", body,
       "column 'mz_ftlb': required column missing"},
      {"short", header + "0,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n", body,
       "row 2 (line 3), column 't_s': the table ends at t = 0.5 s"},
      {"no_axes", header + ok_rows, "moment_point_ft = [0.0, 0.0, 0.0]",
       "aero.load_history.axes: must declare the table's axes"},
      {"no_point", header + ok_rows, "axes = \"flight\"",
       "aero.load_history.moment_point_ft: must declare the point"},
      {"no_rotation", header + ok_rows, "axes = \"rotated\"\nmoment_point_ft = [0.0, 0.0, 0.0]",
       "aero.load_history.rotation_from_flight_deg: must give"},
  };
  for (const Bad& b : cases) {
    const std::string table = Write(std::string(b.name) + ".csv", b.table);
    const std::string deck = ReplayDeck(std::string(b.name) + ".toml", "body", table, b.declarations);
    const std::string out = Path(std::string(b.name) + ".h5");
    const auto r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " + deck + " -o " + out);
    EXPECT_EQ(r.exit_code, 2) << b.name << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(b.expected)) << b.name;
    if (std::string(b.name) != "no_axes" && std::string(b.name) != "no_point" &&
        std::string(b.name) != "no_rotation") {
      EXPECT_THAT(r.output, HasSubstr(table)) << b.name;  // the file is named
    }
    EXPECT_FALSE(std::filesystem::exists(out)) << b.name;
  }
}

// A run past the table's end with extrapolate = "hold": it runs, holds the
// last row and says from where.
TEST_F(LoadHistoryCliTest, HoldBeyondTheTableSaysWhereItHeld) {
  const std::string table = Write(
      "short.csv", "t_s,fx_lb,fy_lb,fz_lb,mx_ftlb,my_ftlb,mz_ftlb\n0,0,0,-100,0,0,0\n0.5,0,0,-100,0,0,0\n");
  const std::string deck = ReplayDeck("hold.toml", "body", table,
                                      "axes = \"body\"\nmoment_point_ft = [0.0, 0.0, 0.0]\n"
                                      "extrapolate = \"hold\"");
  const auto r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " + deck + " -o " + Path("hold.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("left its data from t = 0.5"));
  const core::TrajectoryRecord rec = core::ReadTrajectoryRecord(Path("hold.h5"));
  EXPECT_THAT(rec.header.aero_source, HasSubstr("held at the last row's from t = 0.5 s"));
}

// `compare` against a trajectory CSV in a stated frame: the record's own
// pylon-axis columns written as a CSV compare to zero deviation.
TEST_F(LoadHistoryCliTest, CompareReadsATrajectoryCsvInAStatedFrame) {
  const std::string original = RunOriginal("body");
  const core::TrajectoryRecord rec = core::ReadTrajectoryRecord(original);
  std::string csv = "# from another program\nt_s,x_ft,y_ft,z_ft,psi_deg,theta_deg,phi_deg\n";
  for (std::size_t i = 0; i < rec.size(); i += 10) {
    csv += fmt::format("{:.17g}", rec.column("t_s")[i]);
    for (const char* c : {"x_p_ft", "y_p_ft", "z_p_ft", "psi_p_deg", "theta_p_deg", "phi_p_deg"}) {
      csv += fmt::format(",{:.17g}", rec.column(c)[i]);
    }
    csv += "\n";
  }
  const std::string path = Write("traj.csv", csv);
  const auto pylon = Storesep("compare " + original + " " + path + " --csv-frame pylon --json");
  ASSERT_EQ(pylon.exit_code, 0) << pylon.output;
  EXPECT_THAT(pylon.output,
              HasSubstr("\"column\":\"theta_p_deg\",\"unit\":\"deg\",\"max_abs\":0.0,"));
  // A cell that is not a number is bad input, named by row, line and column.
  const std::string bad = Write("bad.csv", "t_s,x_ft\n0,0\n0.1,0\nx,0\n");
  const auto r = Storesep("compare " + original + " " + bad);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("row 3 (line 4), column 't_s': 'x' is not a number"));
}

}  // namespace
}  // namespace storesep
