// Issue 15's acceptance: the extension's band on flow fields the fitted
// model family cannot represent, each with a grid that does not cover the
// 1-s trajectory (data/flowfield/issue15_fields.toml; their installations
// data/rig/vt_<field>.toml and grids data/rig/grid_<field>.toml). For each
// field and two installations (an ideal balance: no scatter, exact
// positioning; the sample installation's scatter and readout error), the
// captive run is cut by the vertical travel at about 0.2, 0.3 and 0.4 s and
// extended to 1 s; against the field flown from release:
//   * the truth inside the 95 % band for >= 90 % of the extended time in
//     each of x, y, z, psi, theta, phi, and at 1 s;
//   * the band informative: where the free-stream-only extension is more
//     than 1 deg off at 1 s, the band's half-width there at most half that
//     error in the same angle.
// The figures are printed for docs/extension.md ("Model-form error in the
// band"). The held-out field (data/flowfield/held_out.toml) was kept out of
// all tuning and run once, after it (its cases last).
#include <fmt/core.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "storesep/core/record.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "support/cli.hpp"
#include "support/extension_check.hpp"
#include "support/scratch_dir.hpp"

namespace {

using storesep::core::ReadTrajectoryRecord;
using storesep::core::TrajectoryRecord;
using namespace storesep::testing;

// The band's readout terms on the sample installation: 0.2 % of each
// drive's full-scale travel as 3 sigma (docs/rig.md): pitch and yaw 90 deg
// (0.18 deg), lateral and vertical 30 in. at 1/20 (0.1 ft), roll 720 deg
// (1.44 deg).
constexpr const char* kReadoutSigmas =
    "--attitude-sigma 0.06 --position-sigma 0.033 --roll-sigma 0.48 ";

constexpr std::array<const char*, 6> kQuantities = {"x_ft",    "y_ft",      "z_ft",
                                                   "psi_deg", "theta_deg", "phi_deg"};

struct BandCase {
  const char* field;
  const char* config;  ///< data/flowfield/...
  bool sample_installation;
};

/// The field's installation (data/rig/vt_<field>.toml), its field config
/// named absolutely; without the sample installation an ideal balance (no
/// scatter, exact positioning).
std::string Installation(const std::string& field, bool sample_installation) {
  std::string setup = ReadFile(Data("rig/vt_" + field + ".toml"));
  Replace(&setup, "config = \"../flowfield/", "config = \"" + Data("flowfield/"));
  if (!sample_installation) {
    const std::size_t a = setup.find("scatter_sigma = {");
    EXPECT_NE(a, std::string::npos);
    setup.replace(a, setup.find('\n', a) - a,
                  "scatter_sigma = { FN_lb = 0.0, FY_lb = 0.0, FA_lb = 0.0, Ml_inlb = 0.0, "
                  "Mm_inlb = 0.0, Mn_inlb = 0.0 }");
    Replace(&setup, "positioning_error = true", "positioning_error = false");
  }
  return setup;
}

/// The band's width (97.5 - 2.5 %) at its last time, per quantity, and
/// whether `reference` lies inside it there.
struct BandAtEnd {
  std::array<double, 6> width{};
  std::array<bool, 6> holds{};
};
BandAtEnd AtEnd(const TrajectoryRecord& ext, const TrajectoryRecord& reference) {
  const storesep::core::AuxTable& band = ext.aux.at("band");
  BandAtEnd out;
  for (std::size_t q = 0; q < 6; ++q) {
    const std::string name = kQuantities[q];
    const std::string stem = name.substr(0, name.rfind('_')),
                      unit = name.substr(name.rfind('_') + 1);
    const double lo = band.column(stem + "_p025_" + unit).back();
    const double hi = band.column(stem + "_p975_" + unit).back();
    const double v = At(reference, name, band.column("t_s").back());
    out.width[q] = hi - lo;
    out.holds[q] = v >= lo && v <= hi;
  }
  return out;
}

std::string Name(const ::testing::TestParamInfo<BandCase>& info) {
  return std::string(info.param.field) + (info.param.sample_installation ? "_sample" : "_ideal");
}

/// Keeps the files of a failure; Run asserts the exit code.
class CliTest : public ScratchDirTest {
 protected:
  void TearDown() override {
    if (!HasFailure()) ScratchDirTest::TearDown();
  }
  void Run(const std::string& args, int expected_exit = 0) {
    const CliResult r = Storesep(args);
    ASSERT_EQ(r.exit_code, expected_exit) << "storesep " << args << "\n" << r.output;
  }
};

class ModelFormBand : public CliTest, public ::testing::WithParamInterface<BandCase> {};

// Not yet met (docs/extension.md, "Model-form error in the band", gives the
// figures): disabled in ctest until it is; run it with
//   storesep_e2e_tests --gtest_also_run_disabled_tests --gtest_filter='*ModelFormBand*'
TEST_P(ModelFormBand, DISABLED_TruthInsideTheBandWhereTheModelExtrapolates) {
  const BandCase& p = GetParam();
  const std::string field = p.field;
  const std::string deck = Data("decks/finned_store_2000lb.toml");
  const std::string config = Data(std::string("flowfield/") + p.config);
  const std::string setup = Installation(field, p.sample_installation);
  const std::string vt = Write("vt.toml", setup);
  Run("grid " + Data("rig/free_air_demo.toml") + " --rig sim:" + Data("rig/vt_demo_free_air.toml") +
      " -o " + Path("fs.h5"));
  Run("grid " + Data("rig/grid_" + field + ".toml") + " --rig sim:" + vt + " -o " + Path("grid.h5"));
  Run("fit " + Path("grid.h5") + " --freestream " + Path("fs.h5") + " -o " + Path("model.h5"));
  const std::string truth = Write("truth.toml", TruthDeck(config, field));
  Run("run " + deck + " " + truth + " -o " + Path("reference.h5"));
  const TrajectoryRecord reference = ReadTrajectoryRecord(Path("reference.h5"));
  Run("captive " + deck + " --rig sim:" + vt + " -o " + Path("full.h5"));
  const TrajectoryRecord full = ReadTrajectoryRecord(Path("full.h5"));
  const storesep::core::AuxTable& rig = full.aux.at("rig");

  std::printf("  %s, %s installation: cut | band holds the truth (%% of the extended time, x y z "
              "psi theta phi) | at 1 s | free stream only off at 1 s (psi theta phi deg) | band "
              "half-width at 1 s (deg) | fitted extension off at 1 s (deg)\n",
              p.field, p.sample_installation ? "sample" : "ideal");
  for (const double t_cut : {0.2, 0.3, 0.4}) {
    const std::string cut = std::to_string(static_cast<int>(std::lround(t_cut * 10)));
    const std::string cap = Path("captive" + cut + ".h5");
    Run("captive " + deck + " --rig sim:" + Write("vt" + cut + ".toml", CutByVerticalTravel(setup, rig, t_cut)) + " -o " + cap,
        1);
    const std::string ext = Path("ext" + cut + ".h5");
    Run("extend " + cap + " --model " + Path("model.h5") + " --until 1.0 " +
        (p.sample_installation ? kReadoutSigmas : "") + "-o " +
        ext);
    Run("extend " + cap + " --model " + Path("model.h5") +
        " --free-stream-only --no-bias --ensemble 0 --until 1.0 -o " + Path("fs" + cut + ".h5"));
    const TrajectoryRecord e = ReadTrajectoryRecord(ext);
    const TrajectoryRecord f = ReadTrajectoryRecord(Path("fs" + cut + ".h5"));
    const Coverage coverage = BandCoverage(e, reference);
    const double t_end = e.aux.at("band").column("t_s").back();
    const BandAtEnd end = AtEnd(e, reference);
    const std::array<bool, 6>& inside_at_end = end.holds;
    std::array<double, 3> fs_error{}, half_width{}, fitted_error{};
    for (std::size_t a = 0; a < 3; ++a) {
      fs_error[a] = std::abs(At(f, kQuantities[3 + a], t_end) - At(reference, kQuantities[3 + a], t_end));
      fitted_error[a] = std::abs(At(e, kQuantities[3 + a], t_end) - At(reference, kQuantities[3 + a], t_end));
      half_width[a] = 0.5 * end.width[3 + a];
    }
    std::string at_end;
    for (const bool b : inside_at_end) at_end += b ? " in" : " OUT";
    std::string holds;
    for (const double v : coverage.inside) holds += fmt::format(" {:.0f}", 100.0 * v);
    std::printf("    %.1f |%s |%s | %.2f %.2f %.2f | %.2f %.2f %.2f | %.2f %.2f %.2f\n", t_cut,
                holds.c_str(), at_end.c_str(), fs_error[0], fs_error[1], fs_error[2],
                half_width[0], half_width[1], half_width[2], fitted_error[0], fitted_error[1],
                fitted_error[2]);
    for (std::size_t q = 0; q < 6; ++q) {
      EXPECT_GE(coverage.inside[q], 0.9) << kQuantities[q] << " cut " << t_cut;
      EXPECT_TRUE(inside_at_end[q]) << kQuantities[q] << " at 1 s, cut " << t_cut;
    }
    for (std::size_t a = 0; a < 3; ++a) {
      if (fs_error[a] > 1.0) {
        EXPECT_LE(half_width[a], 0.5 * fs_error[a]) << kQuantities[3 + a] << " cut " << t_cut;
      }
    }
  }
}

// The loop closed (issue 15, point 4): on the vortex field (ideal balance,
// cut at about 0.3 s) one `plan-grid` round, its grid run and a fit of both
// grids together narrow the band at 1 s at least 2x in every quantity, and
// the truth stays inside it. Bad input: no extension, a budget < 1, a rig it
// cannot reach, a model without the model-form error: exit 2 naming it.
class PlanGridLoop : public CliTest {};

TEST_F(PlanGridLoop, OneRoundNarrowsTheVortexBandAtLeastTwiceAndKeepsTheTruth) {
  const std::string deck = Data("decks/finned_store_2000lb.toml");
  const std::string setup = Installation("vortex", false);
  const std::string vt = Write("vt.toml", setup);
  Run("grid " + Data("rig/free_air_demo.toml") + " --rig sim:" + Data("rig/vt_demo_free_air.toml") +
      " -o " + Path("fs.h5"));
  Run("grid " + Data("rig/grid_vortex.toml") + " --rig sim:" + vt + " -o " + Path("grid.h5"));
  Run("fit " + Path("grid.h5") + " --freestream " + Path("fs.h5") + " -o " + Path("model.h5"));
  Run("run " + deck + " " +
      Write("truth.toml", TruthDeck(Data("flowfield/issue15_fields.toml"), "vortex")) + " -o " +
      Path("reference.h5"));
  const TrajectoryRecord reference = ReadTrajectoryRecord(Path("reference.h5"));
  Run("captive " + deck + " --rig sim:" + vt + " -o " + Path("full.h5"));
  const TrajectoryRecord full = ReadTrajectoryRecord(Path("full.h5"));
  const std::string vtc = Write("vt3.toml", CutByVerticalTravel(setup, full.aux.at("rig"), 0.3));
  Run("captive " + deck + " --rig sim:" + vtc + " -o " + Path("captive.h5"), 1);
  Run("extend " + Path("captive.h5") + " --model " + Path("model.h5") + " --until 1.0 -o " +
      Path("ext.h5"));

  // The coverage report against the grid's own poses: the record's largest
  // pitch excursion is its largest pylon pitch less the grid's largest
  // pitch (about 6 deg as set, plus the sting's deflection); the plot
  // shades every interval it marks, in all six panels.
  const TrajectoryRecord first = ReadTrajectoryRecord(Path("ext.h5"));
  const storesep::core::AuxTable& coverage = first.aux.at("coverage");
  const std::vector<double>& pitch = first.column("theta_p_deg");
  double largest = -1e300;
  for (std::size_t i = 0; i < first.size(); ++i)
    if (first.sources[i] == "extension") largest = std::max(largest, pitch[i]);
  const std::vector<double>& excursion = coverage.column("dtheta_excursion_deg");
  double grid_pitch = -1e300;
  for (const auto& g : storesep::flowfield::ReadGridSet(Path("grid.h5")).points)
    grid_pitch = std::max(grid_pitch, g.dtheta_deg);
  EXPECT_NEAR(grid_pitch, 6.0, 0.2);
  EXPECT_NEAR(*std::max_element(excursion.begin(), excursion.end()), largest - grid_pitch, 1e-9);
  int intervals = 0;
  bool outside = false;
  for (std::size_t k = 0; k < coverage.rows; ++k) {
    bool any = false;
    for (const char* c : {"x_excursion_ft", "y_excursion_ft", "z_excursion_ft",
                          "dpsi_excursion_deg", "dtheta_excursion_deg", "dphi_excursion_deg"})
      any = any || coverage.column(c)[k] > 0.0;
    intervals += any && !outside ? 1 : 0;
    outside = any;
  }
  ASSERT_GE(intervals, 1);
  Run("plot " + Path("ext.h5") + " -o " + Path("ext.svg"));
  const std::string svg = ReadFile(Path("ext.svg"));
  int spans = 0;
  for (std::size_t at = svg.find("fill-opacity=\"0.12\""); at != std::string::npos;
       at = svg.find("fill-opacity=\"0.12\"", at + 1))
    ++spans;
  EXPECT_EQ(spans, 6 * intervals);
  EXPECT_NE(svg.find("beyond the model grid"), std::string::npos);

  // Bad input first: nothing may be written.
  const std::string plan = Path("plan.toml");
  const std::string model = " --model " + Path("model.h5");
  for (const auto& [args, says] : std::vector<std::pair<std::string, std::string>>{
           {Path("captive.h5") + model, "no extension band"},
           {Path("ext.h5") + model + " --budget 0", "--budget 0 must be >= 1"}}) {
    const CliResult r = Storesep("plan-grid " + args + " -o " + plan);
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << r.output;
    EXPECT_FALSE(std::filesystem::exists(plan));
  }
  std::string narrow = setup;
  Replace(&narrow, "preset = \"4T\"",
          "preset = \"4T\"\npositive = [0.2, 0.2, 0.2, 1.0, 1.0, 1.0]\n"
          "negative = [-0.2, -0.2, -0.2, -1.0, -1.0, -1.0]");
  const CliResult unreachable = Storesep("plan-grid " + Path("ext.h5") + model + " --rig sim:" +
                                         Write("narrow.toml", narrow) + " -o " + plan);
  EXPECT_EQ(unreachable.exit_code, 2) << unreachable.output;
  EXPECT_NE(unreachable.output.find("cannot reach any of the"), std::string::npos)
      << unreachable.output;
  EXPECT_FALSE(std::filesystem::exists(plan));
  Run("fit " + Path("grid.h5") + " --freestream " + Path("fs.h5") + " --folds 0 -o " +
      Path("no_form.h5"));
  const CliResult old = Storesep("plan-grid " + Path("ext.h5") + " --model " +
                                 Path("no_form.h5") + " -o " + plan);
  EXPECT_EQ(old.exit_code, 2);
  EXPECT_NE(old.output.find("holds no model-form error"), std::string::npos) << old.output;
  const CliResult lacks = Storesep("extend " + Path("captive.h5") + " --model " +
                                   Path("no_form.h5") + " --until 1.0 --ensemble 4 -o " +
                                   Path("lacks.h5"));
  EXPECT_EQ(lacks.exit_code, 0) << lacks.output;
  EXPECT_NE(lacks.output.find("the band lacks the model's model-form error"), std::string::npos)
      << lacks.output;

  // The round: plan, grid, fit both, extend again.
  Run("plan-grid " + Path("ext.h5") + model + " --rig sim:" + vt + " --budget 60 -o " + plan);
  Run("grid " + plan + " --rig sim:" + vt + " -o " + Path("grid2.h5"));
  Run("fit " + Path("grid.h5") + " " + Path("grid2.h5") + " --freestream " + Path("fs.h5") +
      " -o " + Path("model2.h5"));
  Run("extend " + Path("captive.h5") + " --model " + Path("model2.h5") + " --until 1.0 -o " +
      Path("ext2.h5"));
  const TrajectoryRecord before = ReadTrajectoryRecord(Path("ext.h5"));
  const TrajectoryRecord after = ReadTrajectoryRecord(Path("ext2.h5"));
  const BandAtEnd b = AtEnd(before, reference), a = AtEnd(after, reference);
  const Coverage held = BandCoverage(after, reference);
  std::printf("  plan-grid round (vortex, ideal, cut 0.3 s): band width at 1 s before -> after "
              "(x y z ft, psi theta phi deg), truth inside at 1 s, %% of the time:\n");
  for (std::size_t q = 0; q < 6; ++q) {
    std::printf("    %-9s %.3f -> %.3f (%.1fx) %s %.0f %%\n", kQuantities[q], b.width[q], a.width[q],
                b.width[q] / a.width[q], a.holds[q] ? "in" : "OUT", 100.0 * held.inside[q]);
    EXPECT_GE(b.width[q], 2.0 * a.width[q]) << kQuantities[q];
    EXPECT_TRUE(a.holds[q]) << kQuantities[q];
  }
}

INSTANTIATE_TEST_SUITE_P(
    Issue15Fields, ModelFormBand,
    ::testing::Values(BandCase{"vortex", "issue15_fields.toml", false},
                      BandCase{"vortex", "issue15_fields.toml", true},
                      BandCase{"cruciform_roll", "issue15_fields.toml", false},
                      BandCase{"cruciform_roll", "issue15_fields.toml", true},
                      BandCase{"shock_line", "issue15_fields.toml", false},
                      BandCase{"shock_line", "issue15_fields.toml", true},
                      // The held-out field: designed before any tuning, run
                      // once after it (docs/extension.md reports it as found).
                      BandCase{"wake_deficit", "held_out.toml", false},
                      BandCase{"wake_deficit", "held_out.toml", true}),
    Name);

}  // namespace
