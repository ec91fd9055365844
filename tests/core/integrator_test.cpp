// The integration scheme's own properties: data-cycle (multiple-pass) mode
// against continuous sampling, the data schedule, resuming from a snapshot,
// STEP doubling, and no allocation in the integration loop.
#include "storesep/core/adams_moulton.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include <fmt/core.h>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"
#include "support/allocation_counter.hpp"
#include "support/configs.hpp"
#include "support/test_sources.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

using storesep::testing::TwoThousandPoundStore;
using storesep::testing::VectorSink;

// The sample finned store with its placeholder aerodynamics and the flow-field
// increments of Vol. I: smooth, with steep gradients near carriage.
RunConfig SmoothCase() {
  RunConfig c = TwoThousandPoundStore();
  c.store.cmq_per_rad = -40.0;
  c.store.cnr_per_rad = -40.0;
  c.store.clp_per_rad = -4.0;
  c.carriage.incidence_pitch_deg = 1.0;
  c.initial.w_fps = 10.0;  // a released store already moving away (no ejector step)
  c.initial.q_degps = 20.0;
  return c;
}

ClosedFormAeroConfig SmoothAero() {
  ClosedFormAeroConfig a;
  a.axial0 = 0.3;
  a.normal_alpha_per_rad = 6.0;
  a.pitch_alpha_per_rad = -2.5;
  a.side_beta_per_rad = -6.0;
  a.yaw_beta_per_rad = 2.5;
  a.dalpha_carriage_deg = 4.0;
  a.dpitch_carriage = 0.3;
  a.decay_length_ft = 2.0;
  return a;
}

TrajectoryPoint Final(const RunConfig& c, const AeroSource& aero) {
  Simulation sim(c, aero);
  VectorSink sink;
  sim.Run(&sink, RecordHeader{});
  return sink.points.back();
}

// Multiple-pass integration (Fig. 13) with a smooth source agrees with
// continuous sampling within the extrapolation error, which falls as the data
// cycle shrinks: quadratic pseudo data over a cycle Delta t err ~ Delta t^3.
TEST(IntegratorTest, DataCycleModeConvergesToContinuousSampling) {
  const ClosedFormAero aero(SmoothAero());
  RunConfig ref_cfg = SmoothCase();
  ref_cfg.integration.sampling = Sampling::kContinuous;
  const TrajectoryPoint ref = Final(ref_cfg, aero);
  double previous = 1e9;
  for (int kint : {16, 8, 4, 2}) {
    RunConfig c = SmoothCase();
    c.integration.kint = kint;
    const TrajectoryPoint p = Final(c, aero);
    const double dz = std::abs(p[Column::kZ] - ref[Column::kZ]);
    const double dtheta = std::abs(p[Column::kTheta] - ref[Column::kTheta]);
    // Within the extrapolation error: far below the 0.01 deg / 0.01 ft that
    // typical data scatter would move this trajectory by a tenth of.
    EXPECT_LT(dz, 1e-3) << "kint " << kint;
    EXPECT_LT(dtheta, 1e-2) << "kint " << kint;
    EXPECT_LT(dtheta, previous) << "kint " << kint;
    previous = dtheta;
    RecordProperty("kint" + std::to_string(kint), fmt::format("dz {:.3e} ft, dtheta {:.3e} deg", dz, dtheta));
  }
}

// The data schedule of Section 3.3: data at 0, Dt/2, Dt, 3Dt/2, 2Dt, 3Dt, 4Dt, ...
TEST(IntegratorTest, DataPointsFollowTheHalfCycleStart) {
  RunConfig c = SmoothCase();
  c.integration.kint = 4;
  c.termination.t_final_s = 0.03;
  const ClosedFormAero aero(SmoothAero());
  Simulation sim(c, aero);
  VectorSink sink;
  sim.Run(&sink, RecordHeader{});
  std::vector<double> times;
  for (const auto& p : sink.points) {
    if (p[Column::kDataPoint] == 1.0) times.push_back(p[Column::kT]);
  }
  const std::vector<double> expected = {0.0, 0.002, 0.004, 0.006, 0.008, 0.012, 0.016,
                                        0.020, 0.024, 0.028};
  ASSERT_GE(times.size(), expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) EXPECT_NEAR(times[i], expected[i], 1e-15);
  // The integration passes: four RK half steps, then full steps.
  EXPECT_EQ(sim.integrator().pass(), 4 + 1 + (30 - 3));
}

// A run saved at 0.4 s and resumed reproduces the uninterrupted run exactly:
// the snapshot holds the full integrator and module state.
TEST(IntegratorTest, ResumedRunReproducesTheUninterruptedRun) {
  for (int kint : {1, 6}) {
    RunConfig c = SmoothCase();
    c.integration.kint = kint;
    c.ejector.mode = EjectMode::kStroke;
    c.ejector.x_fe_ft = 3.41;
    c.ejector.dx_ae_ft = 1.65;
    c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
    c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
    c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
    const ClosedFormAero aero(SmoothAero());
    const TrajectoryPoint full = Final(c, aero);

    RunConfig first = c;
    first.termination.t_final_s = 0.4;
    Simulation a(first, aero);
    VectorSink sa;
    a.Run(&sa, RecordHeader{});
    ASSERT_TRUE(a.flags().ejector1_cut);
    Simulation b(c, aero, sa.snapshot);
    VectorSink sb;
    b.Run(&sb, RecordHeader{}, /*record_first=*/false);
    const TrajectoryPoint& resumed = sb.points.back();
    for (std::size_t i = 0; i < kNumColumns; ++i) {
      EXPECT_EQ(resumed.values[i], full.values[i]) << kColumns[i].name << " kint " << kint;
    }
  }
}

// The ejectors' stroke cut-off inside a step (integration.locate_events):
// the cg height at 0.2 s as a function of the forward piston's force, over
// 2,300-2,700 lb in 10-lb steps, is smooth, its second differences far
// below what one integration step of ejector force makes (12,000 lb on 62
// slug for 1 ms: 0.19 ft/s, ~0.03 ft by 0.2 s): bound 1e-4 ft (measured
// 2e-5 at most). The report's scheme (latched at the next point) over the
// same forces jumps where the cut-off passes a point (measured 0.02 ft);
// the test checks the scan does see that, so that it can fail.
TEST(IntegratorTest, ALocatedEjectorCutOffKeepsTheTrajectorySmoothInItsInputs) {
  RunConfig c = SmoothCase();
  c.initial.w_fps = 0.0;
  c.initial.q_degps = 0.0;
  c.ejector.mode = EjectMode::kStroke;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
  c.termination.t_final_s = 0.2;
  const ClosedFormAero aero(SmoothAero());
  auto worst_second_difference = [&](bool locate) {
    std::vector<double> z;
    for (double force = 2300.0; force <= 2700.0; force += 10.0) {
      RunConfig r = c;
      r.integration.locate_events = locate;
      r.ejector.forward.poly1_lb = {force, 0, 0, 0, 0, 0};
      z.push_back(Final(r, aero)[Column::kZ]);
    }
    double worst = 0.0;
    for (std::size_t i = 1; i + 1 < z.size(); ++i)
      worst = std::max(worst, std::abs(z[i + 1] - 2.0 * z[i] + z[i - 1]));
    return worst;
  };
  const double located = worst_second_difference(true);
  const double latched = worst_second_difference(false);
  std::printf("  largest second difference of z(0.2 s) over the force: located %.2e ft, "
              "latched at the next point %.2e ft\n",
              located, latched);
  EXPECT_LT(located, 1e-4);
  EXPECT_GT(latched, 1e-3);
}

// STEP = 1 (Fig. 14): once the lanyard length passes ZSTEP the integration and
// data-cycle intervals double, and the trajectory carries on without a jump.
TEST(IntegratorTest, StepDoublesTheIntervalsWithoutAJump) {
  RunConfig c = SmoothCase();
  c.integration.kint = 2;
  c.integration.step = StepOption::kDoubleBoth;
  c.integration.zstep_ft = 2.0;
  c.integration.record_every_step = true;
  c.lanyard.store_point_B_ft = {1.0, 0.0, -0.5};
  c.lanyard.aircraft_point_B_ft = {1.0, 0.0, -0.6};
  const ClosedFormAero aero(SmoothAero());
  Simulation sim(c, aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  ASSERT_FALSE(std::isnan(s.step_doubled_at_s));
  double lanyard_at_step = 0.0;
  for (const auto& p : sink.points) {
    if (p[Column::kT] == s.step_doubled_at_s) lanyard_at_step = p[Column::kLanyard];
  }
  EXPECT_GE(lanyard_at_step, 2.0);
  EXPECT_DOUBLE_EQ(sink.points.back()[Column::kDt], 0.002);
  // No jump: against a continuous reference at the fine step the doubled run
  // stays within the extrapolation error of the data-cycle run.
  RunConfig ref_cfg = SmoothCase();
  ref_cfg.integration.sampling = Sampling::kContinuous;
  const TrajectoryPoint ref = Final(ref_cfg, aero);
  EXPECT_NEAR(sink.points.back()[Column::kZ], ref[Column::kZ], 1e-3);
  EXPECT_NEAR(sink.points.back()[Column::kTheta], ref[Column::kTheta], 1e-2);
}

// No allocation per integration step (the brief's hot-path rule).
TEST(IntegratorTest, IntegrationLoopDoesNotAllocate) {
  for (Sampling sampling : {Sampling::kDataCycle, Sampling::kContinuous}) {
    RunConfig c = SmoothCase();
    c.integration.sampling = sampling;
    c.integration.kint = 4;
    const ClosedFormAero aero(SmoothAero());
    Simulation sim(c, aero);
    for (int i = 0; i < 10; ++i) ASSERT_TRUE(sim.Step());  // past the start
    storesep::testing::StartCountingAllocations();
    for (int i = 0; i < 500; ++i) sim.Step();
    EXPECT_EQ(storesep::testing::StopCountingAllocations(), 0)
        << "sampling " << static_cast<int>(sampling);
  }
}

TEST(IntegratorTest, RejectsOddKint) {
  AdamsMoultonOptions o;
  o.kint = 3;
  EXPECT_NE(o.Validate().find("even"), std::string::npos);
}

}  // namespace
}  // namespace storesep::core
