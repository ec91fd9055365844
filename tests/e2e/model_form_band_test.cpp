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
// band"). The held-out field (data/flowfield/held_out.toml) is not here: it
// is run once, by hand, at the end (docs/extension.md says how it did).
#include <fmt/core.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include "storesep/core/record.hpp"
#include "support/cli.hpp"
#include "support/extension_check.hpp"
#include "support/scratch_dir.hpp"

namespace {

using storesep::core::ReadTrajectoryRecord;
using storesep::core::TrajectoryRecord;
using namespace storesep::testing;

constexpr std::array<const char*, 6> kQuantities = {"x_ft",    "y_ft",      "z_ft",
                                                   "psi_deg", "theta_deg", "phi_deg"};

struct BandCase {
  const char* field;
  const char* config;  ///< data/flowfield/...
  bool sample_installation;
};

std::string Name(const ::testing::TestParamInfo<BandCase>& info) {
  return std::string(info.param.field) + (info.param.sample_installation ? "_sample" : "_ideal");
}

class ModelFormBand : public ScratchDirTest, public ::testing::WithParamInterface<BandCase> {
 protected:
  void TearDown() override {
    if (!HasFailure()) ScratchDirTest::TearDown();
  }
  void Run(const std::string& args, int expected_exit = 0) {
    const CliResult r = Storesep(args);
    ASSERT_EQ(r.exit_code, expected_exit) << "storesep " << args << "\n" << r.output;
  }
};

// Not yet met (docs/extension.md, "Model-form error in the band", gives the
// figures): disabled in ctest until it is; run it with
//   storesep_e2e_tests --gtest_also_run_disabled_tests --gtest_filter='*ModelFormBand*'
TEST_P(ModelFormBand, DISABLED_TruthInsideTheBandWhereTheModelExtrapolates) {
  const BandCase& p = GetParam();
  const std::string field = p.field;
  const std::string deck = Data("decks/finned_store_2000lb.toml");
  const std::string config = Data(std::string("flowfield/") + p.config);
  std::string setup = ReadFile(Data("rig/vt_" + field + ".toml"));
  Replace(&setup, "config = \"../flowfield/", "config = \"" + Data("flowfield/"));
  if (!p.sample_installation) {
    // An ideal balance: no scatter, exact positioning.
    const std::size_t a = setup.find("scatter_sigma = {");
    ASSERT_NE(a, std::string::npos);
    setup.replace(a, setup.find('\n', a) - a,
                  "scatter_sigma = { FN_lb = 0.0, FY_lb = 0.0, FA_lb = 0.0, Ml_inlb = 0.0, "
                  "Mm_inlb = 0.0, Mn_inlb = 0.0 }");
    Replace(&setup, "positioning_error = true", "positioning_error = false");
  }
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
              "half-width at 1 s (deg)\n",
              p.field, p.sample_installation ? "sample" : "ideal");
  for (const double t_cut : {0.2, 0.3, 0.4}) {
    const std::string cut = std::to_string(static_cast<int>(std::lround(t_cut * 10)));
    const std::string cap = Path("captive" + cut + ".h5");
    Run("captive " + deck + " --rig sim:" + Write("vt" + cut + ".toml", CutByVerticalTravel(setup, rig, t_cut)) + " -o " + cap,
        1);
    const std::string ext = Path("ext" + cut + ".h5");
    Run("extend " + cap + " --model " + Path("model.h5") + " --until 1.0 " +
        (p.sample_installation ? "--attitude-sigma 0.06 --position-sigma 0.033 " : "") + "-o " +
        ext);
    Run("extend " + cap + " --model " + Path("model.h5") +
        " --free-stream-only --no-bias --ensemble 0 --until 1.0 -o " + Path("fs" + cut + ".h5"));
    const TrajectoryRecord e = ReadTrajectoryRecord(ext);
    const TrajectoryRecord f = ReadTrajectoryRecord(Path("fs" + cut + ".h5"));
    const Coverage coverage = BandCoverage(e, reference);
    const storesep::core::AuxTable& band = e.aux.at("band");
    const double t_end = band.column("t_s").back();
    std::array<bool, 6> inside_at_end{};
    std::array<double, 3> fs_error{}, half_width{};
    for (std::size_t q = 0; q < 6; ++q) {
      const std::string name = kQuantities[q];
      const std::string stem = name.substr(0, name.rfind('_')),
                        unit = name.substr(name.rfind('_') + 1);
      const double lo = band.column(stem + "_p025_" + unit).back();
      const double hi = band.column(stem + "_p975_" + unit).back();
      const double v = At(reference, name, t_end);
      inside_at_end[q] = v >= lo && v <= hi;
      if (q >= 3) {
        fs_error[q - 3] = std::abs(At(f, name, t_end) - v);
        half_width[q - 3] = 0.5 * (hi - lo);
      }
    }
    std::string at_end;
    for (const bool b : inside_at_end) at_end += b ? " in" : " OUT";
    std::string holds;
    for (const double v : coverage.inside) holds += fmt::format(" {:.0f}", 100.0 * v);
    std::printf("    %.1f |%s |%s | %.2f %.2f %.2f | %.2f %.2f %.2f\n", t_cut, holds.c_str(),
                at_end.c_str(), fs_error[0], fs_error[1], fs_error[2], half_width[0],
                half_width[1], half_width[2]);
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

INSTANTIATE_TEST_SUITE_P(
    Issue15Fields, ModelFormBand,
    ::testing::Values(BandCase{"vortex", "issue15_fields.toml", false},
                      BandCase{"vortex", "issue15_fields.toml", true},
                      BandCase{"cruciform_roll", "issue15_fields.toml", false},
                      BandCase{"cruciform_roll", "issue15_fields.toml", true},
                      BandCase{"shock_line", "issue15_fields.toml", false},
                      BandCase{"shock_line", "issue15_fields.toml", true}),
    Name);

}  // namespace
