// The state-correction hook of the trajectory core (AeroSample::
// roll_override_rad, Vol. II App. L): a source that measures where the store
// really is sets the simulated roll at a data point. The state's roll equals
// the override after the point, the derivative there is the corrected state's,
// nothing is corrected during the Runge-Kutta start, the run stays finite, and
// a run resumed from a snapshot reproduces the uninterrupted run exactly.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "storesep/core/adams_moulton.hpp"
#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"
#include "support/configs.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

using storesep::testing::TwoThousandPoundStore;
using storesep::testing::VectorSink;

/// atan2 of components of an orthonormal matrix built in a few roundings.
constexpr double kAngleRoundoff = 64 * std::numeric_limits<double>::epsilon();

RunConfig RollingCase() {
  RunConfig c = TwoThousandPoundStore();
  c.store.cmq_per_rad = -40.0;
  c.store.cnr_per_rad = -40.0;
  c.store.clp_per_rad = -4.0;
  c.carriage.incidence_pitch_deg = 1.0;
  c.initial.w_fps = 10.0;
  c.initial.q_degps = 20.0;
  c.initial.p_degps = 90.0;  // a rolling store: the override fights a real roll rate
  c.integration.kint = 4;
  return c;
}

ClosedFormAeroConfig RollingAero() {
  ClosedFormAeroConfig a;
  a.axial0 = 0.3;
  a.roll0 = 0.02;
  a.normal_alpha_per_rad = 6.0;
  a.pitch_alpha_per_rad = -2.5;
  a.side_beta_per_rad = -6.0;
  a.yaw_beta_per_rad = 2.5;
  return a;
}

/// The roll the test source asks for at time t, rad: a smooth function of time
/// that differs from where the store rolls by itself.
double OverrideAt(double t) { return 0.1 + 0.2 * std::sin(15.0 * t); }

/// The closed-form aerodynamics plus a roll override at every sample.
class RollOverrideAero final : public AeroSource {
 public:
  explicit RollOverrideAero(const ClosedFormAeroConfig& c) : aero_(c) {}
  AeroSample Evaluate(const AeroQuery& q) const override {
    AeroSample s = aero_.Evaluate(q);
    s.roll_override_rad = OverrideAt(q.t_s);
    return s;
  }
  std::string Describe() const override { return "closed form with a roll override (test)"; }

 private:
  ClosedFormAero aero_;
};

Mat3 Tobody(const StateVector& P) { return Eigen::Map<const Mat3>(P.data() + state::kTobody); }

/// omega_I of Fig. C-2, rad.
double RollOf(const StateVector& P) {
  const Mat3 T = Tobody(P);
  return std::atan2(-T(2, 1), T(1, 1));
}

double AngleDifference(double a, double b) { return std::remainder(a - b, 2.0 * std::numbers::pi); }

/// Largest |TOBODY TOBODY' - I| over the points of a run: the integrator
/// never re-orthonormalises TOBODY, so this is its drift.
double OrthonormalityDrift(const RunConfig& c, const AeroSource& aero) {
  Simulation sim(c, aero);
  double worst = 0.0;
  while (sim.t() < c.termination.t_final_s - 1e-9) {
    if (!sim.Step()) return std::numeric_limits<double>::infinity();
    const Mat3 T = Tobody(sim.P());
    worst = std::max(worst, (T * T.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff());
  }
  return worst;
}

TEST(StateCorrection, TheRollEqualsTheOverrideAfterEveryDataPointPastTheStart) {
  const RunConfig c = RollingCase();
  const RollOverrideAero aero(RollingAero());
  // TOBODY stays orthonormal: the history is rolled with the state. Measured
  // 2.4e-8 after 249 corrections of up to 1 deg against a 90-deg/s roll (the
  // uncorrected run drifts 6e-12; the rest is second order in dt, from the
  // body rates, which the report keeps unrolled). The report's unrolled
  // history drifts it to 4e-5 here. Bound 1e-6 (6e-5 deg of attitude).
  const double plain_drift = OrthonormalityDrift(c, ClosedFormAero(RollingAero()));
  const double drift = OrthonormalityDrift(c, aero);
  EXPECT_LT(plain_drift, 1e-10);
  EXPECT_LT(drift, 1e-6);
  RecordProperty("orthonormality_drift_plain", fmt::format("{:.2e}", plain_drift));
  RecordProperty("orthonormality_drift_corrected", fmt::format("{:.2e}", drift));
  Simulation sim(c, aero);
  // Release (pass 0) is in the start: the carriage roll stays.
  EXPECT_EQ(RollOf(sim.P()), 0.0);
  const auto& am = dynamic_cast<const AdamsMoultonIntegrator&>(sim.integrator());
  int corrected = 0, start_points = 0;
  while (sim.t() < 1.0 - 1e-9) {
    ASSERT_TRUE(sim.Step());
    const StateVector& P = sim.P();
    ASSERT_TRUE(P.allFinite());
    if (!sim.integrator().at_data_point()) continue;
    if (sim.integrator().pass() <= 5) {
      ++start_points;
      // App. L: no correction during the start (NPASS <= 5).
      EXPECT_GT(std::abs(AngleDifference(RollOf(P), OverrideAt(sim.t()))), 1e-3);
      continue;
    }
    ++corrected;
    EXPECT_NEAR(AngleDifference(RollOf(P), OverrideAt(sim.t())), 0.0, kAngleRoundoff)
        << "t = " << sim.t();
    // The derivative at the point is the corrected state's (the history head).
    StateVector f;
    sim.model().Derivative(sim.t(), P, sim.integrator().C(), sim.flags(), &f);
    EXPECT_EQ(am.Pdot(), f) << "t = " << sim.t();
  }
  EXPECT_GT(start_points, 0);
  EXPECT_GT(corrected, 200);  // 4-ms data cycle over 1 s: 249 points past the start
}

TEST(StateCorrection, WithoutAnOverrideNothingChanges) {
  // The same source without the override gives the run of the plain source
  // bit for bit: the hook costs nothing when unused.
  RunConfig c = RollingCase();
  c.termination.t_final_s = 0.3;
  const ClosedFormAero plain(RollingAero());
  Simulation a(c, plain);
  VectorSink sa;
  a.Run(&sa, RecordHeader{});
  const RollOverrideAero overriding(RollingAero());
  Simulation b(c, overriding);
  VectorSink sb;
  b.Run(&sb, RecordHeader{});
  ASSERT_EQ(sa.points.size(), sb.points.size());
  // Identical up to the first corrected data point, different after.
  std::size_t first_difference = sa.points.size();
  for (std::size_t i = 0; i < sa.points.size(); ++i) {
    if (sa.points[i].values != sb.points[i].values) {
      first_difference = i;
      break;
    }
  }
  ASSERT_LT(first_difference, sa.points.size());
  EXPECT_GT(sb.points[first_difference][Column::kPass], 5.0);
  EXPECT_GT(std::abs(sa.points.back()[Column::kPhi] - sb.points.back()[Column::kPhi]), 1.0);
}

TEST(StateCorrection, AResumedRunReproducesTheUninterruptedRun) {
  const RunConfig c = RollingCase();
  const RollOverrideAero aero(RollingAero());
  Simulation full(c, aero);
  VectorSink sf;
  full.Run(&sf, RecordHeader{});

  RunConfig first = c;
  first.termination.t_final_s = 0.4;
  Simulation a(first, aero);
  VectorSink sa;
  a.Run(&sa, RecordHeader{});
  Simulation b(c, aero, sa.snapshot);
  VectorSink sb;
  b.Run(&sb, RecordHeader{}, /*record_first=*/false);
  ASSERT_EQ(sa.points.size() + sb.points.size(), sf.points.size());
  for (std::size_t i = 0; i < sb.points.size(); ++i) {
    const TrajectoryPoint& want = sf.points[sa.points.size() + i];
    for (std::size_t k = 0; k < kNumColumns; ++k) {
      ASSERT_EQ(sb.points[i].values[k], want.values[k])
          << kColumns[k].name << " at t = " << want[Column::kT];
    }
  }
  EXPECT_EQ(b.summary().termination.kind, TerminationKind::kEndTime);
}

TEST(StateCorrection, ApplyCorrectionAtTheCurrentPointForADriverThatMeasuresLater) {
  // The rig's 1968 prediction measures after the integrator accepted the
  // point (continuous sampling of a prediction line): Simulation::
  // ApplyCorrection does there what a data point's sample does.
  RunConfig c = RollingCase();
  c.integration.sampling = Sampling::kContinuous;
  c.integration.kint = 1;
  const ClosedFormAero aero(RollingAero());
  Simulation sim(c, aero);
  AeroSample sample;
  sample.roll_override_rad = 0.25;
  ASSERT_TRUE(sim.Step());
  EXPECT_FALSE(sim.ApplyCorrection(sample));  // pass 1: in the start
  while (sim.integrator().pass() < 20) ASSERT_TRUE(sim.Step());
  const StateVector before = sim.P();
  EXPECT_FALSE(sim.ApplyCorrection(AeroSample{}));  // no override: nothing
  EXPECT_EQ(sim.P(), before);
  ASSERT_TRUE(sim.ApplyCorrection(sample));
  EXPECT_NEAR(AngleDifference(RollOf(sim.P()), 0.25), 0.0, kAngleRoundoff);
  // Only TOBODY's second and third rows change (App. L: P11, P12, P14, P15,
  // P17, P18); the first row, the position and the velocities are kept.
  for (int i = 0; i < kStateSize; ++i) {
    const bool rolled =
        i >= state::kTobody && i < state::kTobody + 9 && (i - state::kTobody) % 3 != 0;
    if (!rolled) {
      EXPECT_EQ(sim.P()[i], before[i]) << "P" << i + 1;
    }
  }
  const auto& am = dynamic_cast<const AdamsMoultonIntegrator&>(sim.integrator());
  StateVector f;
  sim.model().Derivative(sim.t(), sim.P(), sim.integrator().C(), sim.flags(), &f);
  EXPECT_EQ(am.Pdot(), f);
  // The run goes on from the corrected state.
  while (sim.t() < 0.5) ASSERT_TRUE(sim.Step());
  EXPECT_TRUE(sim.P().allFinite());
}

}  // namespace
}  // namespace storesep::core
