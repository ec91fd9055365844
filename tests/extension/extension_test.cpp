// Extension of a foreshortened trajectory (fitting/extension.hpp): exact
// resumption, the hand-off bias and its fade, the combined record and the
// ensemble band, on the virtual tunnel's analytic wing/pylon field. The
// "captive" segments here are model-driven runs whose source calls itself
// "rig" (with a known offset: core::OffsetAeroSource), so every expectation is
// exact; the
// rig proper and fitted models are exercised end to end in
// tests/e2e/extension_cli_test.cpp.
#include "storesep/fitting/extension.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <memory>

#include "storesep/core/crosscheck.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/flowfield/synthetic.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::fitting {
namespace {

using ::testing::HasSubstr;

const std::string kData = STORESEP_DATA_DIR;

/// The field's free stream and interference as shared models.
struct Field {
  std::shared_ptr<const flowfield::FreeStreamModel> free_stream;
  std::shared_ptr<const flowfield::InterferenceModel> interference;
};

/// What the extension flies: the field itself (no parameter samples).
ExtensionModel ModelOf(const Field& f) {
  ExtensionModel m;
  m.free_stream = f.free_stream;
  m.interference = f.interference;
  m.description = "field";
  return m;
}

Field WingPylon() {
  const flowfield::AnalyticFieldConfig config =
      flowfield::LoadAnalyticFieldConfig(kData + "/flowfield/virtual_tunnel.toml");
  return {std::make_shared<flowfield::FinnedStoreFreeStream>(config.free_stream),
          std::shared_ptr<const flowfield::InterferenceModel>(
              flowfield::MakeAnalyticField(config, "wing_pylon"))};
}

class ExtensionTest : public storesep::testing::ScratchDirTest {
 protected:
  void SetUp() override {
    ScratchDirTest::SetUp();
    deck_ = core::LoadDecks({kData + "/decks/finned_store_2000lb.toml",
                             kData + "/decks/wing_pylon_field.toml"});
  }

  /// A run to t_final_s against `aero`, recorded to `name`; `cts`: with a
  /// /rig table, as a captive loop's record has (its readings are then taken
  /// as a CTS's, at the attitude to the wind).
  core::TrajectoryRecord Record(const core::AeroSource& aero, double t_final_s,
                                const std::string& name, bool cts = false) {
    core::Deck deck = deck_;
    deck.config.termination.t_final_s = t_final_s;
    // The stored deck keeps t_final = 1 s: the extension's default end time.
    core::Simulation sim(deck.config, aero);
    const auto writer = core::MakeHdf5RecordWriter(Path(name));
    core::RecordHeader header;
    header.title = name;
    header.deck_text = deck.merged_toml;
    if (cts) header.aux_tables.push_back({"rig", "test marker", {{"t_s", "s", "time"}}});
    sim.Run(writer.get(), header);
    return core::ReadTrajectoryRecord(Path(name));
  }

  core::Deck deck_;
};

double MaxDeviation(const core::TrajectoryRecord& a, const core::TrajectoryRecord& b,
                    const std::string& column, double t_from) {
  const auto& ta = a.column("t_s");
  const auto& tb = b.column("t_s");
  double worst = 0.0;
  std::size_t j = 0;
  int matched = 0;
  for (std::size_t i = 0; i < ta.size(); ++i) {
    if (ta[i] < t_from) continue;
    while (j < tb.size() && tb[j] < ta[i] - 1e-12) ++j;
    if (j == tb.size() || std::abs(tb[j] - ta[i]) > 1e-12) continue;
    worst = std::max(worst, std::abs(a.column(column)[i] - b.column(column)[j]));
    ++matched;
  }
  EXPECT_GT(matched, 10) << column;
  return worst;
}

TEST_F(ExtensionTest, ExtendedFromItsOwnSnapshotItReproducesTheUninterruptedRun) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference, "rig");
  const core::TrajectoryRecord full = Record(field, 1.0, "full.h5");
  const core::TrajectoryRecord part = Record(field, 0.3, "part.h5");

  ExtensionOptions options;
  options.ensemble = 0;
  const auto writer = core::MakeHdf5RecordWriter(Path("ext.h5"));
  const ExtensionResult r = ExtendCaptive(part, ModelOf(f),
                                          writer.get(), options);
  const core::TrajectoryRecord ext = core::ReadTrajectoryRecord(Path("ext.h5"));
  // The bias of a source against itself is nearly zero: a data point's C_x
  // was sampled at the predicted state, the recorded state is the corrected
  // one (Section 3.5), about 1e-11 apart in the coefficients here.
  for (const double b : r.bias.bias.ToArray()) EXPECT_LT(std::abs(b), 1e-9);
  for (const char* c : {"x_ft", "y_ft", "z_ft", "u_fps", "v_fps", "w_fps"}) {
    EXPECT_LT(MaxDeviation(full, ext, c, 0.0), 1e-9) << c;
  }
  for (const char* c : {"psi_deg", "theta_deg", "phi_deg", "p_degps", "q_degps", "r_degps"}) {
    EXPECT_LT(MaxDeviation(full, ext, c, 0.0), 1e-8) << c;
  }
  EXPECT_EQ(ext.size(), full.size());
  EXPECT_DOUBLE_EQ(ext.column("t_s").back(), 1.0);
}

TEST_F(ExtensionTest, TheCombinedRecordIsOneTrajectoryWithBothSegments) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource rig_field(f.free_stream, f.interference, "rig");
  const core::OffsetAeroSource rig(rig_field, {0.02, 0.0, 0.0, 0.0, -0.01, 0.0});
  const core::TrajectoryRecord captive = Record(rig, 0.25, "captive.h5");
  ExtensionOptions options;
  options.ensemble = 8;
  const auto writer = core::MakeHdf5RecordWriter(Path("ext.h5"));
  const ExtensionResult r = ExtendCaptive(captive, ModelOf(f),
                                          writer.get(), options);
  const core::TrajectoryRecord ext = core::ReadTrajectoryRecord(Path("ext.h5"));

  ASSERT_TRUE(ext.finished);
  ASSERT_EQ(ext.size(), captive.size() + r.extended_points);
  const auto& t = ext.column("t_s");
  for (std::size_t i = 0; i < ext.size(); ++i) {
    EXPECT_EQ(ext.sources[i], i < captive.size() ? "rig" : "extension") << i;
    if (i > 0) {
      EXPECT_GT(t[i], t[i - 1]) << i;
    }
  }
  // The captive points are copied bit for bit: position and velocity at the
  // hand-off are the snapshot's, continuous to round-off (exactly here).
  for (const char* c : {"x_ft", "y_ft", "z_ft", "u_fps", "v_fps", "w_fps", "theta_deg"}) {
    EXPECT_EQ(ext.column(c)[captive.size() - 1], captive.column(c).back()) << c;
  }
  EXPECT_THAT(ext.termination.reason, HasSubstr("captive: "));
  EXPECT_THAT(ext.termination.reason, HasSubstr("; extension: "));
  const core::AuxTable& segments = ext.aux.at("segments");
  ASSERT_EQ(segments.rows, 2u);
  EXPECT_EQ(segments.column("t_end_s")[0], captive.column("t_s").back());
  EXPECT_EQ(segments.column("t_end_s")[1], t.back());
  EXPECT_EQ(ext.aux.at("handoff").column("bias_CN")[0], r.bias.bias.CN);
  EXPECT_EQ(ext.aux.at("band").rows, r.band.t_s.size());
  EXPECT_EQ(ext.header.deck_text, captive.header.deck_text);

  // The Hermite/CVODE cross-check of the record treats it as one trajectory.
  const core::CrosscheckReport check = core::CrosscheckRecord(ext, Path("ext.h5"), {});
  EXPECT_TRUE(check.within_budget) << core::FormatCrosscheckText(check);
}

TEST_F(ExtensionTest, TheHandOffBiasIsTheOffsetAndFadesWithDistance) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference);
  const core::Coefficients offset{0.02, -0.01, 0.005, 0.001, -0.01, 0.004};
  const flowfield::FlowFieldAeroSource rig_field(f.free_stream, f.interference, "rig");
  const core::OffsetAeroSource rig(rig_field, offset);
  const core::TrajectoryRecord captive = Record(rig, 0.25, "captive.h5");
  const HandOffBias b = EstimateHandOffBias(captive, deck_.config.flight.mach, field, 5);
  EXPECT_EQ(b.points, 5);
  const auto got = b.bias.ToArray(), want = offset.ToArray();
  for (std::size_t c = 0; c < 6; ++c) {
    // Exact but for the predictor-corrector difference of the sampled state
    // (see the first test).
    EXPECT_NEAR(got[c], want[c], 1e-9) << c;
    EXPECT_LT(b.sigma.ToArray()[c], 1e-9) << c;
  }

  // Fade: w(d) = exp(-d / L) with d the distance from the hand-off point.
  const core::Vec3 p0(0.1, 0.2, 3.0);
  const HandOffCorrectedSource corrected(field, offset, p0, 10.0);
  core::AeroQuery q = QueryAtRecordedPoint(captive, captive.size() - 1, deck_.config.flight.mach);
  q.p_cg_F_ft = p0 + core::Vec3(3.0, 0.0, 4.0);  // 5 ft away
  const double w = std::exp(-0.5);
  EXPECT_DOUBLE_EQ(corrected.Weight(q), w);
  const auto c1 = corrected.Evaluate(q).coefficients.ToArray();
  const auto c0 = field.Evaluate(q).coefficients.ToArray();
  for (std::size_t c = 0; c < 6; ++c) EXPECT_NEAR(c1[c] - c0[c], w * want[c], 1e-15) << c;

  // At the hand-off the corrected model continues the measured coefficients:
  // the first extended data point differs from the last captive one only by
  // the motion over one data cycle (checked against the rig source there).
  ExtensionOptions options;
  options.ensemble = 0;
  options.fade_length_ft = 10.0;  // as `corrected` above
  const auto writer = core::MakeHdf5RecordWriter(Path("ext.h5"));
  ExtendCaptive(captive, ModelOf(f), writer.get(), options);
  const core::TrajectoryRecord ext = core::ReadTrajectoryRecord(Path("ext.h5"));
  const std::size_t k = captive.size();  // first extended point
  const core::AeroQuery qk = QueryAtRecordedPoint(ext, k, deck_.config.flight.mach);
  const double fade = corrected.Weight(qk);  // ~1 so close to the hand-off
  EXPECT_GT(fade, 0.95);
  EXPECT_NEAR(ext.column("CN_x")[k], rig.Evaluate(qk).coefficients.CN, (1.0 - fade) * 0.02 + 1e-9);
}

TEST_F(ExtensionTest, TheBandWidensWithTheBiasUncertaintyAndHoldsTheNominal) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference);
  // A rig whose readings scatter: the bias has a standard error.
  class ScatteringRig final : public core::AeroSource {
   public:
    explicit ScatteringRig(const core::AeroSource& inner) : inner_(inner) {}
    core::AeroSample Evaluate(const core::AeroQuery& q) const override {
      core::AeroSample s = inner_.Evaluate(q);
      // Deterministic "scatter" of +-0.01 in CN and Cm alternating with time.
      const double sign = std::fmod(std::floor(q.t_s / 0.01 + 0.5), 2.0) == 0.0 ? 1.0 : -1.0;
      s.coefficients.CN += 0.01 * sign;
      s.coefficients.Cm += 0.01 * sign;
      return s;
    }
    std::string Label() const override { return "rig"; }
    std::string Describe() const override { return "scattering test rig"; }

   private:
    const core::AeroSource& inner_;
  } rig(field);
  const core::TrajectoryRecord captive = Record(rig, 0.25, "captive.h5");
  ExtensionOptions options;
  options.ensemble = 40;
  options.threads = 2;
  options.refly_captive = false;  // the bias's band alone (the re-fly: below)
  const ExtensionResult r =
      ExtendCaptive(captive, ModelOf(f), nullptr, options);
  EXPECT_GT(r.bias.sigma.CN, 1e-3);
  // ModelOf has no error estimate: no prior, the mean is carried in full.
  for (std::size_t c = 0; c < 6; ++c) {
    EXPECT_EQ(r.bias.weight.ToArray()[c], 1.0) << c;
    EXPECT_EQ(r.bias.bias.ToArray()[c], r.bias.mean.ToArray()[c]) << c;
  }
  // A prior tau equal to the standard error: half the mean is carried, with
  // sigma se / sqrt(2) (posterior of N(0, tau^2) seen through N(0, se^2)).
  std::array<double, 6> prior{};
  for (std::size_t c = 0; c < 6; ++c) prior[c] = r.bias.standard_error.ToArray()[c];
  const HandOffBias shrunk =
      EstimateHandOffBias(captive, deck_.config.flight.mach, field, 5, prior);
  for (std::size_t c = 0; c < 6; ++c) {
    if (!(prior[c] > 0.0)) continue;
    EXPECT_NEAR(shrunk.weight.ToArray()[c], 0.5, 1e-15) << c;
    EXPECT_NEAR(shrunk.bias.ToArray()[c], 0.5 * r.bias.mean.ToArray()[c], 1e-15) << c;
    EXPECT_NEAR(shrunk.sigma.ToArray()[c], prior[c] / std::sqrt(2.0), 1e-15) << c;
  }
  const ExtensionBand& band = r.band;
  ASSERT_FALSE(band.t_s.empty());
  EXPECT_EQ(band.members, 40);
  for (std::size_t q = 0; q < 6; ++q) {
    for (std::size_t j = 0; j < band.t_s.size(); ++j) {
      ASSERT_LE(band.lo[q][j], band.median[q][j]);
      ASSERT_LE(band.median[q][j], band.hi[q][j]);
    }
  }
  // The pitch band opens from zero width at the hand-off.
  const std::size_t theta = 4;
  EXPECT_LT(band.hi[theta].front() - band.lo[theta].front(),
            0.1 * (band.hi[theta].back() - band.lo[theta].back()));
  EXPECT_GT(band.hi[theta].back() - band.lo[theta].back(), 1e-3);

  // The same seed gives the same band whatever the thread count.
  options.threads = 1;
  const ExtensionResult again =
      ExtendCaptive(captive, ModelOf(f), nullptr, options);
  EXPECT_EQ(again.band.hi[theta], band.hi[theta]);
  EXPECT_EQ(again.band.lo[2], band.lo[2]);
}

/// A "rig" whose readings scatter: the field plus N(0, sigma_c) per
/// coefficient, one draw per reading time (seeded by seed and the time).
class NoisyRig final : public core::AeroSource {
 public:
  NoisyRig(const core::AeroSource& inner, std::array<double, 6> sigma, std::uint64_t seed)
      : inner_(inner), sigma_(sigma), seed_(seed) {}
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroSample s = inner_.Evaluate(q);
    flowfield::GaussianNoise noise(seed_ * 1000003ull +
                                   static_cast<std::uint64_t>(std::llround(q.t_s * 1e6)));
    auto c = s.coefficients.ToArray();
    for (std::size_t k = 0; k < 6; ++k) c[k] += sigma_[k] * noise.Next();
    s.coefficients = core::Coefficients::FromArray(c);
    return s;
  }
  std::string Label() const override { return "rig"; }
  std::string Describe() const override { return "noisy test rig"; }

 private:
  const core::AeroSource& inner_;
  std::array<double, 6> sigma_;
  std::uint64_t seed_;
};

constexpr std::array<double, 6> kReadingSigma = {0.01, 0.008, 0.004, 0.002, 0.01, 0.006};

// ReadingScatter against the injected scatter, pooled over four records of
// 100 readings each (1 s at the 10-ms data cycle; the variances averaged).
// The residual from the cubic through two neighbours on each side is a
// fourth difference of the noise (lag correlations -0.8, 0.4, -0.11, 0.01),
// so the 4 x ~95 trimmed squared residuals count as ~140 independent ones:
// relative standard error of sigma ~ 0.065; bound 20 % (3 of those). A
// smooth history (no scatter) leaves only its fourth derivative: bound 1e-4
// (issue 15 point 5; the printed estimates are about 1e-6).
TEST_F(ExtensionTest, ReadingScatterEstimatesTheNoiseOfTheReadings) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference);
  std::array<double, 6> var{};
  constexpr int kRecords = 4;
  for (int k = 0; k < kRecords; ++k) {
    const NoisyRig rig(field, kReadingSigma, 7 + k);
    const auto s = ReadingScatter(Record(rig, 1.0, "noisy.h5")).ToArray();
    for (std::size_t c = 0; c < 6; ++c) var[c] += s[c] * s[c] / kRecords;
  }
  for (std::size_t c = 0; c < 6; ++c) {
    std::printf("    %s: injected %.4f, estimated %.4f\n", core::kCoefficientNames[c],
                kReadingSigma[c], std::sqrt(var[c]));
    EXPECT_NEAR(std::sqrt(var[c]), kReadingSigma[c], 0.2 * kReadingSigma[c]) << c;
  }
  const core::TrajectoryRecord smooth = Record(field, 1.0, "smooth.h5");
  const auto smooth_sigma = ReadingScatter(smooth).ToArray();
  for (std::size_t c = 0; c < 6; ++c) {
    std::printf("    %s: no scatter, estimated %.2e\n", core::kCoefficientNames[c], smooth_sigma[c]);
    EXPECT_LT(smooth_sigma[c], 1e-4) << c;
  }
}

// The re-fly (ExtensionOptions::refly_captive): the band at the hand-off
// holds the captive segment's own spread. Independent expectation: the
// spread of the hand-off cg height over 40 captive runs of the same noisy
// rig with other seeds. The band's 95 % width / 3.92 is a standard
// deviation estimate (100 members: ~10 % error; 40 runs: ~11 %): the two
// agree within a factor 1.6. Without the re-fly every member starts at the
// recorded hand-off: zero width there.
TEST_F(ExtensionTest, ReflyingTheCaptiveSegmentPutsItsOwnSpreadIntoTheBand) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference);
  constexpr double kHandOff = 0.3;
  std::vector<double> z;
  for (std::uint64_t seed = 100; seed < 140; ++seed) {
    const NoisyRig rig(field, kReadingSigma, seed);
    const core::TrajectoryRecord r = Record(rig, kHandOff, "run.h5");
    z.push_back(r.column("z_ft").back());
  }
  double mean = 0, ss = 0;
  for (double v : z) mean += v / z.size();
  for (double v : z) ss += (v - mean) * (v - mean);
  const double sd_runs = std::sqrt(ss / (z.size() - 1));

  const NoisyRig rig(field, kReadingSigma, 7);
  const core::TrajectoryRecord captive = Record(rig, kHandOff, "captive.h5");
  ExtensionOptions options;
  options.ensemble = 100;
  options.threads = 2;
  options.correct_bias = false;
  const ExtensionResult with = ExtendCaptive(captive, ModelOf(f), nullptr, options);
  const std::size_t zq = 2;
  const double sd_band = (with.band.hi[zq].front() - with.band.lo[zq].front()) / 3.92;
  std::printf("  hand-off z spread: %d captive runs %.5f ft, band %.5f ft (t = %.3f s)\n",
              static_cast<int>(z.size()), sd_runs, sd_band, with.band.t_s.front());
  EXPECT_GT(sd_runs, 1e-4);  // the scatter moves the hand-off measurably
  EXPECT_GT(sd_band, sd_runs / 1.6);
  EXPECT_LT(sd_band, sd_runs * 1.6);

  options.refly_captive = false;
  const ExtensionResult without = ExtendCaptive(captive, ModelOf(f), nullptr, options);
  for (std::size_t q = 0; q < 6; ++q)
    EXPECT_EQ(without.band.hi[q].front(), without.band.lo[q].front()) << q;
}

// AtAttitudeToWind against the geometry of a CTS by hand: a store level
// with the aircraft (R_BI = R_BP = 1) that sinks at w or slides right at v
// meets the air at alpha = atan(w / U) or beta = asin(v / U_R). The CTS sets
// the model so that the tunnel's wind (along X_R) comes from that body
// direction: nose up by alpha, or nose left by beta, relative to the
// aircraft model; the flight query is otherwise unchanged.
TEST(AtAttitudeToWind, PitchesAndYawsTheModelByTheInducedAngles) {
  core::AeroQuery q;
  q.R_BI = q.R_BF = q.R_BP = core::Mat3::Identity();
  q.p_cg_P_ft = core::Vec3(0.1, 0.2, 1.5);
  const double U = 900.0;
  for (const double w : {0.0, 20.0, -35.0}) {
    q.alpha_rad = std::atan2(w, U);
    q.beta_rad = 0.0;
    const core::AeroQuery t = AtAttitudeToWind(q);
    const core::Mat3 expected = core::Tme(0.0, std::atan2(w, U), 0.0, core::Sequence::kEuler);
    EXPECT_LT((t.R_BP - expected).norm(), 1e-14) << w;
    EXPECT_EQ(t.alpha_rad, q.alpha_rad);
    EXPECT_EQ(t.p_cg_P_ft, q.p_cg_P_ft);
  }
  const double v = 15.0;
  q.alpha_rad = 0.0;
  q.beta_rad = std::asin(v / std::hypot(U, v));
  const core::Mat3 yawed = core::Tme(-q.beta_rad, 0.0, 0.0, core::Sequence::kEuler);
  EXPECT_LT((AtAttitudeToWind(q).R_BP - yawed).norm(), 1e-14);
  // A store pitched and rolled in the carriage frame with the wind along its
  // flight axes (no induced angles): the pose stays.
  q.R_BI = q.R_BF = core::Tme(0.05, 0.08, 0.3, core::Sequence::kEuler);
  q.R_BP = q.R_BF * core::Tme(0.0, -0.04, 0.0, core::Sequence::kEuler).transpose();
  const core::Vec3 wind_B = q.R_BI * core::Vec3::UnitX();
  q.alpha_rad = std::atan2(wind_B.z(), wind_B.x());
  q.beta_rad = std::asin(wind_B.y());
  EXPECT_LT((AtAttitudeToWind(q).R_BP - q.R_BP).norm(), 1e-14);
}

// A CTS's readings of the field (the field at the attitude to the wind, in a
// record with a /rig table) differ from the field along the flight by the
// induced attitude: the hand-off bias against the field is zero only where
// the field is taken at the CTS's attitude, and the readings re-flown with
// the field and no scatter give the flight in the field from release (the
// model-driven run), to the integrator's round-off.
TEST_F(ExtensionTest, ACtsReadingsReflownWithTheFieldGiveTheFlightInTheField) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference);
  class CtsOfField final : public core::AeroSource {
   public:
    explicit CtsOfField(const core::AeroSource& field) : field_(field) {}
    core::AeroSample Evaluate(const core::AeroQuery& q) const override {
      return field_.Evaluate(AtAttitudeToWind(q));
    }
    std::string Label() const override { return "rig"; }
    std::string Describe() const override { return "the field as a CTS reads it"; }

   private:
    const core::AeroSource& field_;
  };
  constexpr double kHandOff = 0.4;
  const CtsOfField cts(field);
  const core::TrajectoryRecord captive = Record(cts, kHandOff, "captive.h5", true);
  const core::TrajectoryRecord flight = Record(field, kHandOff, "flight.h5");
  const double mach = deck_.config.flight.mach;

  const HandOffBias at_wind = EstimateHandOffBias(captive, mach, field, 5, {}, true);
  const HandOffBias at_pose = EstimateHandOffBias(captive, mach, field, 5, {}, false);
  // Sampled at the predicted state, recorded at the corrected one: ~1e-11.
  for (const double m : at_wind.mean.ToArray()) EXPECT_LT(std::abs(m), 1e-9);
  EXPECT_GT(std::abs(at_pose.mean.CN), 1e-5);

  const core::RecordCoefficientSource readings(captive);
  const RefliedReadingsSource reflown(captive, readings, field, mach, true, {}, 1);
  core::Deck deck = deck_;
  deck.config.termination.t_final_s = kHandOff;
  const auto writer = core::MakeHdf5RecordWriter(Path("reflown.h5"));
  core::Simulation(deck.config, reflown).Run(writer.get(), core::RecordHeader{});
  const core::TrajectoryRecord again = core::ReadTrajectoryRecord(Path("reflown.h5"));
  const double phi_cts = std::abs(captive.column("phi_deg").back() - flight.column("phi_deg").back());
  std::printf("  at %.2f s: the CTS's roll %.4f deg off the flight, re-flown %.2e deg\n", kHandOff,
              phi_cts, MaxDeviation(again, flight, "phi_deg", 0.0));
  EXPECT_GT(phi_cts, 0.05);
  for (const char* c : {"x_ft", "y_ft", "z_ft"}) EXPECT_LT(MaxDeviation(again, flight, c, 0.0), 1e-9) << c;
  for (const char* c : {"psi_deg", "theta_deg", "phi_deg"})
    EXPECT_LT(MaxDeviation(again, flight, c, 0.0), 1e-7) << c;

  // The extension finds the record a CTS's, and reports the readings' error.
  ExtensionOptions options;
  options.ensemble = 0;
  const ExtensionResult r = ExtendCaptive(captive, ModelOf(f), nullptr, options);
  EXPECT_TRUE(r.induced_attitude_corrected);
  EXPECT_LT(std::abs(r.bias.mean.CN), 1e-9);
  EXPECT_GT(std::abs(r.induced_attitude_error.CN), 1e-6);
  options.correct_induced_attitude = false;
  EXPECT_FALSE(ExtendCaptive(captive, ModelOf(f), nullptr, options).induced_attitude_corrected);

  // Extended again: the earlier extension's points are the model's, read
  // at the store's own pose. The bias of the field against itself there is
  // zero and no induced-attitude error is reported at the new hand-off.
  options.correct_induced_attitude = true;
  options.until_s = 0.6;
  {
    const auto writer = core::MakeHdf5RecordWriter(Path("extended.h5"));
    ExtendCaptive(captive, ModelOf(f), writer.get(), options);
  }
  const core::TrajectoryRecord extended = core::ReadTrajectoryRecord(Path("extended.h5"));
  options.until_s = 1.0;
  const ExtensionResult twice = ExtendCaptive(extended, ModelOf(f), nullptr, options);
  EXPECT_TRUE(twice.induced_attitude_corrected);
  for (const double e : twice.induced_attitude_error.ToArray()) EXPECT_EQ(e, 0.0);
  for (const double m : twice.bias.mean.ToArray()) EXPECT_LT(std::abs(m), 1e-9);
}

// MakeFreeStreamSamples against an independent Monte Carlo: smoothed tables
// from 30 free-air sets of the same truth with their own scatter, about the
// truth, against 30 samples rebuilt from one set, about that set's table,
// in value and in slope (C_m_alpha, what the induced-attitude correction
// feels). Measured: the samples spread 0.48 (CN), 0.59 (Cm) and 0.66
// (C_m_alpha) times as much. The bootstrap data are the smoothed table plus
// noise, smoother than the truth plus noise, and the smoothing's degree and
// ridge choice follows them: the band's free-stream term is a lower bound.
// Asserted: between 0.35 and 1.25 times (each spread from 30 draws is good
// to about 13 %); samples without the noise, or with three times it, fail.
TEST(FreeStreamSamples, SpreadAsTheTableSpreadsAboutTheTruth) {
  const flowfield::FinnedStoreFreeStream truth;
  std::vector<double> alpha, beta;
  for (double a = -12.0; a <= 20.0; a += 4.0) alpha.push_back(a);
  for (double b = -8.0; b <= 8.0; b += 4.0) beta.push_back(b);
  const auto pairs = flowfield::AlphaBetaProduct(alpha, beta);
  flowfield::FreeStreamTableOptions options;
  options.smoothing = true;
  const double a0 = core::DegToRad(2.0), b0 = core::DegToRad(2.0), h = 1e-5;
  // CN and Cm at (a0, b0), and C_m_alpha there (central difference).
  auto probe = [&](const flowfield::FreeStreamModel& m) {
    const auto c = m.Evaluate(a0, b0, 0.95).coefficients;
    const double cma = (m.Evaluate(a0 + h, b0, 0.95).coefficients.Cm -
                        m.Evaluate(a0 - h, b0, 0.95).coefficients.Cm) /
                       (2 * h);
    return std::array<double, 3>{c.CN, c.Cm, cma};
  };
  auto spread = [](const std::vector<std::array<double, 3>>& v,
                   const std::array<double, 3>& centre) {
    std::array<double, 3> sd{};
    for (const auto& x : v)
      for (std::size_t k = 0; k < 3; ++k) sd[k] += (x[k] - centre[k]) * (x[k] - centre[k]);
    for (double& d : sd) d = std::sqrt(d / static_cast<double>(v.size()));
    return sd;
  };
  constexpr int kDraws = 30;
  std::vector<std::array<double, 3>> independent;
  for (int seed = 0; seed < kDraws; ++seed) {
    const flowfield::GridSet set = flowfield::SampleFreeAir(
        truth, flowfield::FlowConditions{}, pairs, {0.95}, flowfield::ScatterSigma{},
        200 + seed, "free air");
    independent.push_back(probe(flowfield::FreeStreamTable::FromFreeAir(set, options)));
  }
  const flowfield::GridSet one = flowfield::SampleFreeAir(
      truth, flowfield::FlowConditions{}, pairs, {0.95}, flowfield::ScatterSigma{}, 7, "free air");
  const flowfield::FreeStreamTable table = flowfield::FreeStreamTable::FromFreeAir(one, options);
  std::vector<std::array<double, 3>> boot;
  for (const auto& m :
       MakeFreeStreamSamples(one, table, options, table.smoothing().noise_sigma, 1, kDraws))
    boot.push_back(probe(*m));
  const std::array<double, 3> sd_mc = spread(independent, probe(truth));
  const std::array<double, 3> sd_boot = spread(boot, probe(table));
  const char* names[] = {"CN", "Cm", "C_m_alpha"};
  for (std::size_t k = 0; k < 3; ++k) {
    std::printf("    %s: spread about the truth %.3g, of the samples about the table %.3g\n",
                names[k], sd_mc[k], sd_boot[k]);
    EXPECT_GT(sd_boot[k], 0.35 * sd_mc[k]) << names[k];
    EXPECT_LT(sd_boot[k], 1.25 * sd_mc[k]) << names[k];
  }
}

TEST_F(ExtensionTest, ARecordThatCannotBeExtendedIsRefused) {
  const Field f = WingPylon();
  const flowfield::FlowFieldAeroSource field(f.free_stream, f.interference, "rig");
  const core::TrajectoryRecord part = Record(field, 0.3, "part.h5");
  ExtensionOptions options;
  options.until_s = 0.2;
  EXPECT_THROW(ExtendCaptive(part, ModelOf(f), nullptr, options),
               std::invalid_argument);
  core::TrajectoryRecord no_snapshot = part;
  no_snapshot.snapshot = {};
  EXPECT_THROW(ExtendCaptive(no_snapshot, ModelOf(f), nullptr, {}),
               std::invalid_argument);
}

}  // namespace
}  // namespace storesep::fitting
