// End-to-end tests of the storesep program: a run writes a readable record, and
// every class of bad input ends with exit code 2 and a message naming the file
// and the key, before anything is written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <string>

#include "storesep/core/record.hpp"
#include "storesep/core/record_compare.hpp"

#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using Result = storesep::testing::CliResult;
using storesep::testing::Storesep;

class CliTest : public storesep::testing::ScratchDirTest {
 protected:
  static std::string Deck(const std::string& name) {
    return std::string(STORESEP_DATA_DIR) + "/decks/" + name;
  }
};

TEST_F(CliTest, RunWritesARecordThatCompareAndShowRead) {
  const Result r = Storesep("run " + Deck("finned_store_2000lb.toml") + " -o " + Path("a.h5") +
                            " --csv " + Path("a.csv") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"kind\":\"end_time\""));
  const storesep::core::TrajectoryRecord rec = storesep::core::ReadTrajectoryRecord(Path("a.h5"));
  EXPECT_TRUE(rec.finished);
  EXPECT_NEAR(rec.column("t_s").back(), 1.0, 1e-12);
  EXPECT_THAT(rec.header.deck_text, HasSubstr("weight_lb"));
  EXPECT_FALSE(rec.snapshot.reals.empty());
  std::ifstream csv(Path("a.csv"));
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header.rfind("t_s,x_ft,y_ft,z_ft,psi_deg,theta_deg,phi_deg,u_fps,v_fps,w_fps,p_degps,"
                         "q_degps,r_degps,alpha_deg,beta_deg,CN,CY,CA,Cl,Cm,Cn,source",
                         0),
            0u);

  const Result same = Storesep("compare " + Path("a.h5") + " " + Path("a.h5") + " --json");
  ASSERT_EQ(same.exit_code, 0) << same.output;
  EXPECT_THAT(same.output, HasSubstr("\"max_abs\":0"));
  const Result show = Storesep("show " + Path("a.h5"));
  ASSERT_EQ(show.exit_code, 0) << show.output;
  EXPECT_THAT(show.output, HasSubstr("Table 1"));
}

TEST_F(CliTest, DeckPrintsStagingCalculations) {
  const Result r = Storesep("deck " + Deck("finned_store_2000lb.toml") + " " + Deck("dive_45.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("dive_deg = 45"));
  EXPECT_THAT(r.output, HasSubstr("62.16"));  // m = 2000 / 32.174 slug
}

// The value of one row of the staging printout ("  X_E1   0.59  ft  ..."), or
// NaN if the printout has no such row.
double StagingRow(const std::string& printout, const std::string& symbol) {
  std::smatch m;
  const std::regex row("\n  " + symbol + " +([-+0-9.eE]+) ");
  if (!std::regex_search(printout, m, row)) return std::nan("");
  return std::stod(m[1].str());
}

// The sample store is the public Eglin wing/pylon/finned-store (WPFS) case:
// its ejector stations, forces and stroke as that case defines them, in SI.
TEST_F(CliTest, DeckStagesTheEjectorsOfThePublicWingPylonFinnedStoreCase) {
  // Public Eglin WPFS case definition.
  constexpr double kCgFromNose_m = 1.417;
  constexpr double kForwardPistonFromNose_m = 1.2372;
  constexpr double kAftPistonFromNose_m = 1.7462;
  constexpr double kForwardForce_N = 10676.0;
  constexpr double kAftForce_N = 42703.0;
  constexpr double kStroke_m = 0.1006;
  constexpr double kMetresPerFoot = 0.3048;
  constexpr double kNewtonsPerPound = 4.448222;
  // The deck rounds the piston stations to 0.01 ft (each at most 0.005 ft
  // off); 0.006 ft adds the 0.001 ft by which its cg, 4.65 ft, differs from
  // 1.417 m (4.649 ft).
  constexpr double kStationRounding_ft = 0.006;
  constexpr double kForceRounding_lb = 1.0;     // forces given to whole pounds
  constexpr double kStrokeRounding_ft = 0.002;  // 0.33 ft for 0.1006 m (0.3301 ft)

  const Result r = Storesep("deck " + Deck("finned_store_2000lb.toml"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("EJECT = 2 (stroke)"));
  EXPECT_NEAR(StagingRow(r.output, "X_E1"),
              (kCgFromNose_m - kForwardPistonFromNose_m) / kMetresPerFoot, kStationRounding_ft)
      << r.output;
  EXPECT_NEAR(StagingRow(r.output, "X_E2"),
              -(kAftPistonFromNose_m - kCgFromNose_m) / kMetresPerFoot, kStationRounding_ft);
  EXPECT_NEAR(StagingRow(r.output, "F_E1,o"), kForwardForce_N / kNewtonsPerPound,
              kForceRounding_lb);
  EXPECT_NEAR(StagingRow(r.output, "F_E2,o"), kAftForce_N / kNewtonsPerPound, kForceRounding_lb);
  EXPECT_NEAR(StagingRow(r.output, "Z_E1"), kStroke_m / kMetresPerFoot, kStrokeRounding_ft);
  EXPECT_NEAR(StagingRow(r.output, "Z_E2"), kStroke_m / kMetresPerFoot, kStrokeRounding_ft);
}

// Each bad-input class: exit code 2, the file and the key named, no record written.
TEST_F(CliTest, BadInputClassesExitWithCode2NamingFileAndKey) {
  const std::string base = Deck("finned_store_2000lb.toml");
  struct Case {
    const char* name;
    const char* text;
    const char* key;
  };
  const Case cases[] = {
      {"unknown_key", "[store]\nweight_lbs = 2000.0\n", "store.weight_lbs"},
      {"wrong_type", "[store]\nweight_lb = \"heavy\"\n", "store.weight_lb"},
      {"negative_mass", "[store]\nweight_lb = -5.0\n", "store.weight_lb"},
      {"inertia_not_pd", "[store]\nixx_slugft2 = 1.0\niyy_slugft2 = 1.0\nizz_slugft2 = 1.0\n"
                         "ixy_slugft2 = 2.0\n", "store.ixx_slugft2"},
      {"nan_polynomial", "[ejector.forward]\npoly1_lb = [2400.0, nan, 0.0, 0.0, 0.0, 0.0]\n",
       "ejector.forward.poly1_lb"},
  };
  for (const Case& c : cases) {
    const std::string deck = Write(std::string(c.name) + ".toml", c.text);
    const Result r = Storesep("run " + base + " " + deck + " -o " + Path(std::string(c.name) + ".h5"));
    EXPECT_EQ(r.exit_code, 2) << c.name << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr(deck)) << c.name;
    EXPECT_THAT(r.output, HasSubstr(c.key)) << c.name;
    EXPECT_FALSE(fs::exists(Path(std::string(c.name) + ".h5"))) << c.name;
  }
  // A missing required key, in a deck that is complete otherwise.
  std::ifstream in(Deck("free_fall.toml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("weight_lb = 2000.0");
  ASSERT_NE(at, std::string::npos);
  text.erase(at, std::string("weight_lb = 2000.0").size());
  const std::string deck = Write("missing.toml", text);
  const Result r = Storesep("run " + deck + " -o " + Path("missing.h5"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("store.weight_lb"));
  EXPECT_THAT(r.output, HasSubstr(deck));
}

TEST_F(CliTest, UsageErrorsExitWithCode2) {
  EXPECT_EQ(Storesep("").exit_code, 2);
  EXPECT_EQ(Storesep("run").exit_code, 2);
  EXPECT_EQ(Storesep("frobnicate").exit_code, 2);
  EXPECT_EQ(Storesep("show " + Write("not.h5", "not hdf5")).exit_code, 2);
}

// The main job end to end (issue 8): free-air and grid tests on the built-in
// virtual tunnel, fit, a captive run cut short by the 4T vertical travel, its
// extension to 1 s, the reference in the true field, the figure. The summary
// must say what the records say, and the figure must show it.
TEST_F(CliTest, DemoRunsTheMainJobOnTheBuiltInVirtualTunnel) {
  const Result r = Storesep("demo --json --out " + Path("demo"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* f : {"free_air.h5", "grid.h5", "model.h5", "captive.h5", "extension.h5",
                        "extension_free_stream.h5", "reference.h5", "reference_from_handoff.h5",
                        "trajectory.svg", "inputs/rig/vt_demo.toml"}) {
    EXPECT_TRUE(fs::exists(Path("demo/") + f)) << f;
  }
  EXPECT_THAT(r.output, HasSubstr("\"reason\":\"vertical travel limit"));
  const storesep::core::TrajectoryRecord ext =
      storesep::core::ReadTrajectoryRecord(Path("demo/extension.h5"));
  const storesep::core::TrajectoryRecord cap =
      storesep::core::ReadTrajectoryRecord(Path("demo/captive.h5"));
  EXPECT_NEAR(ext.column("t_s").back(), 1.0, 1e-9);
  EXPECT_EQ(ext.sources.front(), "rig");
  EXPECT_EQ(ext.sources.back(), "extension");
  const nlohmann::json summary = nlohmann::json::parse(r.output);
  EXPECT_EQ(summary["captive"]["t_stop_s"].get<double>(), cap.column("t_s").back());
  std::ifstream svg(Path("demo/trajectory.svg"));
  const std::string figure((std::istreambuf_iterator<char>(svg)), std::istreambuf_iterator<char>());
  EXPECT_THAT(figure, HasSubstr("<polygon"));            // the band
  EXPECT_THAT(figure, HasSubstr("stroke-dasharray"));    // the extended segment
  EXPECT_THAT(figure, HasSubstr("extension: extension"));  // legend of extension.h5's dashed part
}

}  // namespace

namespace {

// A flow-field model whose grid file is malformed is bad input: exit code 2,
// the file, row and column named, nothing written (issue 5).
TEST_F(CliTest, MalformedGridFileIsBadInput) {
  const std::string free_air = std::string(STORESEP_DATA_DIR) + "/grids/finned_store_free_air.h5";
  const std::string grid = Write("bad_grid.csv",
                                 "x_ft,y_ft,z_ft,dpsi_deg,dtheta_deg,dphi_deg,alpha_deg,beta_deg,CN,CY,"
                                 "CA,Cl,Cm,Cn,mach,q_psf,run,ndx\n"
                                 "0,0,0,0,0,0,0,0,0.1,0,0.3,0,0.02,0,0.95,500,1,1\n"
                                 "0,0,0.5,0,0,0,0,0,abc,0,0.3,0,0.02,0,0.95,500,1,2\n");
  const std::string deck = Write("grid_deck.toml", "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\n"
                                                   "model = \"tabulated\"\nfree_stream = \"" +
                                                       free_air + "\"\ninterference_grid = \"" +
                                                       grid + "\"\n");
  const Result r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " + deck + " -o " +
                            Path("grid.h5"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("bad_grid.csv"));
  EXPECT_THAT(r.output, HasSubstr("CN"));
  EXPECT_FALSE(fs::exists(Path("grid.h5")));
}

// A run against the tabulated model that leaves the grid says so in its summary.
TEST_F(CliTest, RunAgainstAFlowFieldModelReportsLeavingTheGrid) {
  const Result r = Storesep("run " + Deck("finned_store_2000lb.toml") + " " +
                            Deck("wing_pylon_tabulated.toml") + " -o " + Path("tab.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"left_data_at_s\":"));
  EXPECT_THAT(r.output, ::testing::Not(HasSubstr("\"left_data_at_s\":null")));
}

}  // namespace
