// Run termination: end time, user bounds, and a non-finite state that stops the
// run cleanly with every finite point kept.
#include "storesep/core/simulation.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/configs.hpp"
#include "support/test_sources.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

using storesep::testing::TwoThousandPoundStore;
using storesep::testing::VectorSink;
using storesep::testing::ZeroAero;
using ::testing::HasSubstr;

// Returns NaN coefficients from a given time on, as a broken model would.
class NanAfter final : public AeroSource {
 public:
  explicit NanAfter(double t) : t_(t) {}
  AeroSample Evaluate(const AeroQuery& q) const override {
    AeroSample s;
    if (q.t_s >= t_) s.coefficients.CN = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  std::string Describe() const override { return "NaN after a time (test)"; }

 private:
  double t_;
};

TEST(SimulationTest, NonFiniteStateStopsCleanlyKeepingThePoints) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.kint = 10;
  const NanAfter aero(0.3037);
  Simulation sim(c, aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kNonFinite);
  EXPECT_FALSE(IsNormalTermination(s.termination.kind));
  EXPECT_THAT(s.termination.reason, HasSubstr("non-finite"));
  ASSERT_TRUE(sink.finished);
  ASSERT_FALSE(sink.points.empty());
  // With K_int = 10 the source is sampled at data points only: 0.31 s is the
  // first sample past 0.3037 s, so the last good point is the pass before it.
  // Every point up to the fault is there, and all of them are finite.
  EXPECT_NEAR(sink.points.back()[Column::kT], 0.309, 1e-12);
  for (const auto& p : sink.points) {
    for (double v : p.values) EXPECT_TRUE(std::isfinite(v));
  }
  EXPECT_TRUE(sim.P().allFinite());
}

// A source that cannot go on (a rig limit, say) throws SourceFault: the run
// ends cleanly, aborted, at the last accepted point, and keeps its record.
class FaultAfter final : public AeroSource {
 public:
  explicit FaultAfter(double t) : t_(t) {}
  AeroSample Evaluate(const AeroQuery& q) const override {
    if (q.t_s > t_) throw SourceFault("pitch travel limit (+43.0 deg)");
    return {};
  }
  std::string Describe() const override { return "fault after a time (test)"; }

 private:
  double t_;
};

TEST(SimulationTest, SourceFaultAbortsCleanlyAtTheLastGoodPoint) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.kint = 10;
  const FaultAfter aero(0.25);
  Simulation sim(c, aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kAborted);
  EXPECT_THAT(s.termination.reason, HasSubstr("pitch travel limit (+43.0 deg)"));
  EXPECT_TRUE(sink.finished);
  // Data points every 10 ms: 0.26 s is the first sample past 0.25 s.
  EXPECT_NEAR(sink.points.back()[Column::kT], 0.259, 1e-12);
  EXPECT_NEAR(s.termination.t_s, 0.259, 1e-12);
}

TEST(SimulationTest, MissDistanceBoundEndsTheRunNormally) {
  RunConfig c = TwoThousandPoundStore();
  c.termination.max_miss_distance_ft = 4.0;
  const ZeroAero aero;
  Simulation sim(c, aero);
  VectorSink sink;
  const RunSummary s = sim.Run(&sink, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kMissDistance);
  EXPECT_TRUE(IsNormalTermination(s.termination.kind));
  // Free fall: 4 ft after sqrt(8 / g) s, at the first point past it.
  const double t_exact = std::sqrt(8.0 / 32.174);
  EXPECT_GE(s.termination.t_s, t_exact);
  EXPECT_LT(s.termination.t_s, t_exact + c.integration.dt_s + 1e-12);
  EXPECT_THAT(s.termination.reason, HasSubstr("miss distance"));
}

TEST(SimulationTest, AttitudeBoundNamesTheAxisAndTime) {
  RunConfig c = TwoThousandPoundStore();
  c.initial.q_degps = 100.0;  // torque-free pitch at 100 deg/s
  c.termination.max_attitude_deg = 30.0;
  const ZeroAero aero;
  Simulation sim(c, aero);
  const RunSummary s = sim.Run(nullptr, RecordHeader{});
  EXPECT_EQ(s.termination.kind, TerminationKind::kAttitudeBound);
  EXPECT_NEAR(s.termination.t_s, 0.3, c.integration.dt_s);
  EXPECT_THAT(s.termination.reason, HasSubstr("pitch +30."));
}

}  // namespace
}  // namespace storesep::core
