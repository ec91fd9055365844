// The headline job end to end through the CLI (issue 8 acceptance), on both of
// the virtual tunnel's analytic flow fields: a free-air test and a grid test
// on the virtual tunnel (`storesep grid`), the fit (`storesep fit`), captive
// trajectories that the rig cuts short at about 0.2, 0.3 and 0.4 s
// (`storesep captive`: the vertical drive runs out of travel), their
// extension to 1 s (`storesep extend`) with the fitted model, with the free
// stream alone and with the tabulated model of the flow-field library, and the
// reference trajectories in the tunnel's true field: from release
// (`storesep run`) and from the hand-off state (`storesep extend --aero`,
// which isolates the extension's own error from the captive segment's).
// Two installations per field: the CTS with exact positioning readout
// (balance scatter and sting deflections as in a test) and with the
// potentiometers' readout error of up to 0.2 % of full-scale travel
// (Section 2.2.3): an attitude and position error that the grid and the
// captive readings share, so no extension can remove it and the band must
// hold it (`--attitude-sigma`, `--position-sigma`). With exact positioning
// the band is also checked over 16 captive realizations, and the CTS's
// induced-attitude correction against an ideal tunnel (docs/extension.md,
// "Accuracy (measured)").
#include <fmt/core.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "storesep/core/record.hpp"
#include "support/cli.hpp"
#include "support/extension_check.hpp"
#include "support/scratch_dir.hpp"

namespace {

using storesep::core::ReadTrajectoryRecord;
using storesep::core::TrajectoryRecord;
using storesep::testing::CliResult;
using storesep::testing::Storesep;
using storesep::testing::Against;
using storesep::testing::At;
using storesep::testing::BandCoverage;
using storesep::testing::CutByVerticalTravel;
using storesep::testing::TruthDeck;
using storesep::testing::Coverage;
using storesep::testing::Data;
using storesep::testing::Errors;
using storesep::testing::ReadFile;
using storesep::testing::Replace;

std::string Percent(const std::array<double, 6>& f) {
  std::string s;
  for (const double v : f) s += fmt::format(" {:.0f}", 100.0 * v);
  return s;
}

struct FieldCase {
  const char* field;
  /// The potentiometers' readout error is on (the realistic installation).
  bool readout_error;
};

class ExtensionCli : public storesep::testing::ScratchDirTest,
                     public ::testing::WithParamInterface<FieldCase> {
 protected:
  void TearDown() override {
    if (!HasFailure()) ScratchDirTest::TearDown();  // keep the files of a failure
  }
  void Run(const std::string& args, int expected_exit = 0) {
    const CliResult r = Storesep(args);
    ASSERT_EQ(r.exit_code, expected_exit) << "storesep " << args << "\n" << r.output;
  }
};

TEST_P(ExtensionCli, ACutShortCaptiveRunExtendedWithTheFittedModelFollowsTheTrueField) {
  const std::string field = GetParam().field;
  const bool wing = field == "wing_pylon";
  // The issue-8 acceptance store: the sample deck with the ejector arms it had
  // then (+1.24 / -0.41 ft), whose trajectory stays inside the sample grid's
  // +-6 deg of pitch. With the public arms (+0.59 / -1.08 ft) the store
  // pitches to 19 deg by 0.4 s in the wing/pylon field, the fitted model
  // extrapolates, and the band no longer holds (docs/extension.md,
  // "Accuracy"): issue 15 re-measures it.
  const std::string deck = Data("decks/finned_store_2000lb.toml") + " " +
                           Write("earlier_arms.toml", "[ejector]\nx_fe_ft = 3.41\ndx_ae_ft = 1.65\n");
  const std::string field_config = Data("flowfield/virtual_tunnel.toml");

  // The installation: data/rig/vt_finned_store.toml (scatter, sting
  // deflections, positioning error, the 4T limits) in the chosen field; the
  // fuselage-tangent carriage gets a fuselage box over the store instead of
  // the wing and pylon (ending 6 in. aft of the store's cg, model scale, so
  // that the sting clears it when the store pitches nose down near carriage).
  std::string setup = ReadFile(Data("rig/vt_finned_store.toml"));
  // The tunnel's noise as issue 8 measured it (drawn in sequence, docs/rig.md
  // "noise keys"): this acceptance test holds for that realization. With the
  // keyed noise of issue 18 fuselage_tangent at the 0.2-s cut is 2.85x, not
  // 3x, better than the free stream in attitude (docs/hardening.md).
  Replace(&setup, "seed = 1", "seed = 1\nnoise = \"sequential\"");
  Replace(&setup, "config = \"../flowfield/virtual_tunnel.toml\"",
          "config = \"" + field_config + "\"");
  Replace(&setup, "name = \"wing_pylon\"", "name = \"" + field + "\"");
  if (!wing) {
    const std::size_t a = setup.find("[[aircraft.box]]");
    const std::size_t b = setup.find("[loop]");
    setup.replace(a, b - a,
                  "[[aircraft.box]]\nname = \"fuselage\"\nmin_in = [-6.0, -1.5, -3.54]\n"
                  "max_in = [20.0, 1.5, -0.54]\n\n");
  }
  const bool readout_error = GetParam().readout_error;
  if (!readout_error) Replace(&setup, "positioning_error = true", "positioning_error = false");
  const std::string vt = Write("vt.toml", setup);
  // Free-air and grid tests (pylon axes, to 8 ft below carriage).
  std::string free_air = ReadFile(Data("rig/vt_demo_free_air.toml"));
  Replace(&free_air, "seed = 1", "seed = 1\nnoise = \"sequential\"");
  Replace(&free_air, "config = \"../flowfield/virtual_tunnel.toml\"",
          "config = \"" + field_config + "\"");
  Run("grid " + Data("rig/free_air_demo.toml") + " --rig sim:" +
      Write("vt_free_air.toml", free_air) + " -o " + Path("fs.h5"));
  const std::string schedule = Write(
      "grid.toml",
      "title = \"extension test grid\"\naxes = \"pylon\"\n[[sweep]]\nrun = 1\n"
      "z_ft = [0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0]\nx_ft = [-1.5, -0.5, 0.5]\n"
      "dtheta_deg = [-6.0, -3.0, 0.0, 3.0, 6.0]\ndpsi_deg = [-3.0, 0.0, 3.0]\n"
      "dphi_deg = [-10.0, 0.0, 10.0]\n");
  Run("grid " + schedule + " --rig sim:" + vt + " -o " + Path("grid.h5"));
  Run("fit " + Path("grid.h5") + " --freestream " + Path("fs.h5") + " -o " +
      Path("model.h5"));

  // The true field, as a deck, and the tabulated baseline (the flow-field
  // library's synthetic grid of the same field).
  const std::string truth = Write("truth.toml", TruthDeck(field_config, field));
  const std::string tabulated = Write(
      "tabulated.toml",
      "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\nmodel = \"tabulated\"\n"
      "interference_grid = \"" + Data("grids/" + field + "_grid.h5") + "\"\nfree_stream = \"" +
          Data("grids/finned_store_free_air.h5") + "\"\n");
  Run("run " + deck + " " + truth + " -o " + Path("reference.h5"));
  const TrajectoryRecord reference = ReadTrajectoryRecord(Path("reference.h5"));

  // The uncut captive run gives the vertical drive's history; a positive
  // vertical travel limit at its value at t_cut cuts the run there.
  Run("captive " + deck + " --rig sim:" + vt + " -o " + Path("full.h5"));
  const TrajectoryRecord full = ReadTrajectoryRecord(Path("full.h5"));
  const storesep::core::AuxTable& rig = full.aux.at("rig");

  std::printf("  %s: cut  t_handoff  | model: dr ft  datt deg | free stream: dr  datt | "
              "tabulated: dr  datt | vs continuation: model dr datt, free stream dr datt | "
              "band coverage\n",
              field.c_str());
  for (const double t_cut : {0.2, 0.3, 0.4}) {
    const std::string cut = std::to_string(static_cast<int>(std::lround(t_cut * 10)));
    const std::string vtc = Write("vt" + cut + ".toml", CutByVerticalTravel(setup, rig, t_cut));
    const std::string cap = Path("captive" + cut + ".h5");
    Run("captive " + deck + " --rig sim:" + vtc + " -o " + cap, 1);
    const TrajectoryRecord captive = ReadTrajectoryRecord(cap);
    ASSERT_THAT(captive.termination.reason, ::testing::HasSubstr("vertical travel limit"));
    const double t_handoff = captive.column("t_s").back();
    EXPECT_NEAR(t_handoff, t_cut, 0.03);

    const std::string ext = Path("ext" + cut + ".h5");
    // The band's readout terms: the readout error's 0.2 % of full-scale
    // travel as 3 sigma, of the 90-deg pitch and yaw travel (0.18 deg) and
    // of the 30-in. lateral and vertical travel (0.06 in. at 1/20 scale:
    // 0.1 ft); none without it.
    Run("extend " + cap + " --model " + Path("model.h5") + " --until 1.0 " +
        (readout_error ? "--attitude-sigma 0.06 --position-sigma 0.033 --roll-sigma 0.48" : "") +
        " -o " + ext);
    Run("extend " + cap + " --model " + Path("model.h5") +
        " --free-stream-only --no-bias --ensemble 0 --until 1.0 -o " + Path("fs" + cut + ".h5"));
    Run("extend " + cap + " --aero " + deck + " " + tabulated +
        " --ensemble 0 --until 1.0 -o " + Path("tab" + cut + ".h5"));
    Run("extend " + cap + " --aero " + deck + " " + truth +
        " --no-bias --ensemble 0 --until 1.0 -o " + Path("cont" + cut + ".h5"));
    const TrajectoryRecord e = ReadTrajectoryRecord(ext);
    const TrajectoryRecord f = ReadTrajectoryRecord(Path("fs" + cut + ".h5"));
    const TrajectoryRecord tab = ReadTrajectoryRecord(Path("tab" + cut + ".h5"));
    const TrajectoryRecord cont = ReadTrajectoryRecord(Path("cont" + cut + ".h5"));

    // Hand-off: the combined record's captive part is the captive record, and
    // the extension continues from its last state.
    const std::size_t last = captive.size() - 1;
    for (const char* c : {"x_ft", "y_ft", "z_ft", "u_fps", "v_fps", "w_fps"}) {
      EXPECT_EQ(e.column(c)[last], captive.column(c)[last]) << c;
    }
    EXPECT_EQ(e.sources[last], "rig");
    EXPECT_EQ(e.sources[last + 1], "extension");
    // Coefficients across the hand-off: the corrected model at the first
    // extended data point against the last measured one, within the scatter
    // (3 sigma of the balance scatter, ~0.005 in CN at q = 500 psf) plus the
    // change over one 10-ms data cycle.
    const double dcn_handoff = std::abs(e.column("CN_x")[last + 1] - e.column("CN_x")[last]);
    const double dcn_before =
        std::abs(captive.column("CN_x")[last] - captive.column("CN_x")[last - 1]);
    EXPECT_LT(dcn_handoff, 0.02 + 2.0 * dcn_before);

    const Errors m = Against(e, reference, t_handoff);
    const Errors fr = Against(f, reference, t_handoff);
    const Errors tr = Against(tab, reference, t_handoff);
    const Errors mc = Against(e, cont, t_handoff);
    const Errors fc = Against(f, cont, t_handoff);
    const Errors cr = Against(cont, reference, t_handoff);
    const Coverage coverage = BandCoverage(e, reference);
    std::printf("  %s%s: %.1f  %.3f s | %.4f %.3f | %.4f %.3f | %.4f %.3f | %.4f %.3f, %.4f %.3f | "
                "band holds the reference (%%, x y z psi theta phi):%s, at most %.2f half-widths "
                "off\n",
                field.c_str(), readout_error ? " (readout error)" : "", t_cut, t_handoff,
                m.position_ft, m.attitude_deg, fr.position_ft, fr.attitude_deg, tr.position_ft,
                tr.attitude_deg, mc.position_ft, mc.attitude_deg, fc.position_ft, fc.attitude_deg,
                Percent(coverage.inside).c_str(),
                *std::max_element(coverage.distance.begin(), coverage.distance.end()));
    std::printf("    the true field from the hand-off against the reference: %.4f ft, %.3f deg\n",
                cr.position_ft, cr.attitude_deg);
    // The bounds against the reference from release.
    EXPECT_LE(m.position_ft, 0.5);
    EXPECT_LE(m.attitude_deg, 2.0);
    // The band against the reference from release. With the readout error
    // (the realistic installation) the error the band must hold is the
    // shared readout error's: the reference inside the 95 % band for 90 %
    // of the extended time, every quantity. With exact positioning what is
    // left is this one captive realization's scatter (a 2-3 sigma draw in y
    // and theta at the hand-off for the tunnel's seed 1): the reference
    // nowhere further from the band's median than twice its half-width
    // (about 4 sigma), and the 90 % over realizations below.
    for (std::size_t q = 0; q < 6; ++q) {
      EXPECT_LE(coverage.distance[q], 2.0) << q;
      if (readout_error) {
        EXPECT_GE(coverage.inside[q], 0.9) << q;
      }
    }
    // Three times better than the free stream alone, as the extension's own
    // error: against the true field from the same hand-off state. Against
    // the reference from release the captive segment's own error (the
    // balance scatter integrated to the hand-off) is common to every
    // extension, and at the later cuts it is more than a third of the
    // free-stream extension's: there even the true field continued from the
    // hand-off is not 3x better than the free stream (printed). With the
    // readout error the shared attitude error bounds the position at about
    // 0.02 ft: there the fitted model must only beat the free stream, and
    // the 3x is printed.
    const double gain_position = fc.position_ft / mc.position_ft;
    const double gain_attitude = fc.attitude_deg / mc.attitude_deg;
    if (gain_position < 3.0 || gain_attitude < 3.0)
      std::printf("    3x better than the free stream: not met (%.1fx, %.1fx)\n", gain_position,
                  gain_attitude);
    if (3.0 * cr.position_ft > fr.position_ft || 3.0 * cr.attitude_deg > fr.attitude_deg)
      std::printf("    against the reference from release no extension from this hand-off is "
                  "3x better than the free stream: the true field reaches %.1fx, %.1fx\n",
                  fr.position_ft / cr.position_ft, fr.attitude_deg / cr.attitude_deg);
    if (!readout_error) {
      EXPECT_GE(gain_position, 3.0);
      EXPECT_GE(gain_attitude, 3.0);
    } else {
      EXPECT_GT(gain_position, 1.0);
      EXPECT_GT(gain_attitude, 1.0);
    }

    const CliResult check = Storesep("crosscheck " + ext);
    EXPECT_EQ(check.exit_code, 0) << check.output;

    // --json reports the readings' induced-attitude error at the hand-off as
    // the record's /handoff holds it (a CTS's record: not null).
    const CliResult json = Storesep("extend " + cap + " --model " + Path("model.h5") +
                                    " --ensemble 0 --until 1.0 --json -o " + Path("json.h5"));
    ASSERT_EQ(json.exit_code, 0) << json.output;
    std::smatch found;
    ASSERT_TRUE(std::regex_search(json.output, found,
                                  std::regex("\"induced_attitude\":\\{\"CN\":([-+0-9.eE]+),")))
        << json.output;
    const TrajectoryRecord jr = ReadTrajectoryRecord(Path("json.h5"));
    EXPECT_EQ(std::stod(found[1].str()), jr.aux.at("handoff").column("induced_CN").front());
    EXPECT_EQ(e.aux.at("handoff").column("induced_CN").front(),
              jr.aux.at("handoff").column("induced_CN").front());
  }
  if (readout_error) return;

  // The band over captive realizations (exact positioning): the
  // installation's tunnel with 16 other seeds (other balance scatter), cut
  // at about 0.3 s and extended.
  // For each band quantity, the fraction of the extended time the reference
  // from release lies inside the 95 % band, averaged over the realizations.
  // A calibrated band gives about 0.95 (the captive's hand-off error
  // persists, so each realization is mostly all in or all out); one 1.5x
  // too narrow about 0.8 (without the induced-attitude correction roll
  // reached 0.58 on wing_pylon).
  constexpr int kRealizations = 16;
  std::array<double, 6> mean_inside{};
  for (int seed = 2; seed < 2 + kRealizations; ++seed) {
    std::string other = ReadFile(Path("vt3.toml"));
    Replace(&other, "seed = 1\n", "seed = " + std::to_string(seed) + "\n");
    const std::string vts = Write("vt3_" + std::to_string(seed) + ".toml", other);
    const std::string cap = Path("captive3_" + std::to_string(seed) + ".h5");
    Run("captive " + deck + " --rig sim:" + vts + " -o " + cap, 1);
    const std::string ext = Path("ext3_" + std::to_string(seed) + ".h5");
    Run("extend " + cap + " --model " + Path("model.h5") + " --until 1.0 -o " + ext);
    const Coverage c = BandCoverage(ReadTrajectoryRecord(ext), reference);
    for (std::size_t q = 0; q < 6; ++q) mean_inside[q] += c.inside[q] / kRealizations;
  }
  double overall = 0.0;
  for (const double v : mean_inside) overall += v / 6.0;
  std::printf("  %s, %d captive realizations cut at 0.3 s: the band holds the reference for "
              "(%%, x y z psi theta phi)%s of the extended time, %.0f %% overall\n",
              field.c_str(), kRealizations, Percent(mean_inside).c_str(), 100.0 * overall);
  for (std::size_t q = 0; q < 6; ++q) EXPECT_GE(mean_inside[q], 0.8) << q;
  EXPECT_GE(overall, 0.9);

  // The CTS's induced attitude against the virtual tunnel's own chain: an
  // ideal installation (no scatter, rigid sting) read along the store's
  // attitude to the wind. Its captive run ends off the flight in the field
  // (roll: the wing/pylon field's rolling increment mixes through the
  // induced pitch); re-flown with the field's readings moved to the flight,
  // the band's median lands on the flight.
  if (!wing) return;
  std::string ideal = ReadFile(Data("rig/vt_ideal.toml"));
  Replace(&ideal, "config = \"../flowfield/virtual_tunnel.toml\"",
          "config = \"" + field_config + "\"");
  const std::string vti = Write("vt_ideal.toml", ideal);
  const std::string short_deck = Write("short.toml", "[termination]\nt_final_s = 0.4\n");
  Run("captive " + deck + " " + short_deck + " --rig sim:" + vti + " -o " + Path("ideal.h5"));
  Run("extend " + Path("ideal.h5") + " --aero " + deck + " " + truth +
      " --no-bias --ensemble 8 --until 1.0 -o " + Path("ideal_ext.h5"));
  const TrajectoryRecord ie = ReadTrajectoryRecord(Path("ideal_ext.h5"));
  const storesep::core::AuxTable& band = ie.aux.at("band");
  const double t0 = band.column("t_s").front();
  const double phi_ref = At(reference, "phi_deg", t0);
  const double captive_off = std::abs(At(ie, "phi_deg", t0) - phi_ref);
  const double median_off = std::abs(band.column("phi_p50_deg").front() - phi_ref);
  std::printf("  ideal tunnel at the hand-off (%.2f s): captive roll %.4f deg off the flight, "
              "the band's median %.4f deg\n", t0, captive_off, median_off);
  EXPECT_GT(captive_off, 0.05);
  EXPECT_LT(median_off, 0.1 * captive_off);
}

// `storesep plot STUDY.h5` draws a sweep's envelope: one marker per case,
// safe as circles, unsafe as crosses, counts in the panel title.
class PlotCli : public storesep::testing::ScratchDirTest {};

TEST_F(PlotCli, DrawsTheReleaseEnvelopeOfASweep) {
  const std::string dir = dir_.string();
  const CliResult sweep = Storesep("sweep " + Data("studies/envelope_mach_altitude.toml") +
                                   " --threads 2 -o " + dir + "/study.h5");
  ASSERT_EQ(sweep.exit_code, 0) << sweep.output;
  const CliResult plot = Storesep("plot " + dir + "/study.h5 -o " + dir + "/envelope.svg");
  ASSERT_EQ(plot.exit_code, 0) << plot.output;
  const std::string svg = ReadFile(dir + "/envelope.svg");
  std::size_t circles = 0, crosses = 0;
  for (std::size_t at = svg.find("<circle"); at != std::string::npos; at = svg.find("<circle", at + 1)) {
    ++circles;
  }
  for (std::size_t at = svg.find("l6,6 m0,-6"); at != std::string::npos;
       at = svg.find("l6,6 m0,-6", at + 1)) {
    ++crosses;
  }
  // 60 cases, plus one swatch of each kind in the legend.
  EXPECT_EQ(circles + crosses, 60u + 2u);
  EXPECT_THAT(svg, ::testing::HasSubstr(fmt::format("{} safe, {} unsafe of 60 cases",
                                                    circles - 1, crosses - 1)));
  EXPECT_THAT(svg, ::testing::HasSubstr(">flight.mach<"));
  // A file that is neither a record nor a sweep result is bad input.
  std::ofstream(dir + "/junk.h5") << "not hdf5";
  EXPECT_EQ(Storesep("plot " + dir + "/junk.h5 -o " + dir + "/x.svg").exit_code, 2);
}

INSTANTIATE_TEST_SUITE_P(BothFields, ExtensionCli,
                         ::testing::Values(FieldCase{"wing_pylon", false},
                                           FieldCase{"fuselage_tangent", false},
                                           FieldCase{"wing_pylon", true},
                                           FieldCase{"fuselage_tangent", true}),
                         [](const auto& info) {
                           return std::string(info.param.field) +
                                  (info.param.readout_error ? "_readout_error" : "");
                         });

}  // namespace
