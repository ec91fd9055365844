// The safety judgment (sweep/safety.hpp) against closed forms: free fall's
// miss distance, a rise toward the aircraft, boxes and attitude limits; the
// first two through a whole case run (sweep/run.hpp).
#include "storesep/sweep/safety.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "storesep/core/units.hpp"
#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/run.hpp"
#include "storesep/sweep/study.hpp"
#include "sweep/fixtures.hpp"

namespace storesep::sweep {
namespace {

using core::Column;
using core::DegToRad;
using core::kGravity_fps2;
using core::kNumColumns;
using core::StoreConfig;
using core::TerminationKind;
using core::TrajectoryPoint;
using core::Vec3;
using ::testing::HasSubstr;
using storesep::testing::ClosedForm;
using storesep::testing::SweepTest;

TEST_F(SweepTest, FreeFallMissDistanceIsHalfGTSquared) {
  // Free fall from carriage: every store point drops g t^2 / 2 (Vol. II 3.8),
  // the least at the start of the clearance window.
  const double t_c = 0.25;
  const Study s = ParseStudyString(
      Header(FreeFall()) +
          "[[parameter]]\nkey = \"flight.dive_deg\"\nvalues = [0.0, 30.0, 60.0]\n"
          "[safety]\nclearance_ft = 1.0\nclearance_time_s = 0.25\nno_return = true\n"
          "[output]\ntrajectories = \"all\"\n",
      Path("s.toml"));
  CaseEvaluator ev(s, ClosedForm);
  for (std::int64_t i = 0; i < 3; ++i) {
    const CaseResult r = ev.Evaluate(i);
    const double expected = 0.5 * kGravity_fps2 * t_c * t_c;
    constexpr double kTol_ft = 1e-9;  // the verification cases hold free fall to roundoff
    EXPECT_NEAR(r.miss_distance_ft, expected, kTol_ft) << "case " << i;
    EXPECT_NEAR(r.t_closest_approach_s, t_c, 1e-12);
    EXPECT_NEAR(r.final_separation_ft, 0.5 * kGravity_fps2, kTol_ft);
    EXPECT_TRUE(r.safe()) << r.reason;  // 1.006 ft >= 1.0 ft, never rising
    // The dive tilts gravity in the flight axes: Z_F = g cos(gamma) t^2 / 2 at the end.
    const double gamma = DegToRad(CaseInputs(s, i)[0]);
    const std::size_t last = r.trajectory.size() - kNumColumns;
    EXPECT_NEAR(r.trajectory[last + static_cast<std::size_t>(Column::kZ)],
                0.5 * kGravity_fps2 * std::cos(gamma), kTol_ft);
  }
}

TEST_F(SweepTest, RiseTowardTheAircraftIsAReturn) {
  // Thrown up at 10 ft/s: the cg rises v^2 / (2 g) = 1.554 ft before it falls.
  const Study s = ParseStudyString(
      Header(FreeFall()) +
          "[[parameter]]\nkey = \"initial.w_fps\"\nvalues = [-10.0, 0.0]\n"
          "[safety]\nclearance_ft = 2.0\nclearance_time_s = 0.5\nno_return = true\n",
      Path("s.toml"));
  CaseEvaluator ev(s, ClosedForm);
  const CaseResult up = ev.Evaluate(0);
  EXPECT_EQ(up.failed, kFailReturn | kFailClearance) << up.reason;
  EXPECT_STREQ(CaseStatusName(up.failed), "clearance");
  EXPECT_THAT(up.reason, HasSubstr("the cg rose 1.554 ft back toward the aircraft"));
  // It passes carriage level again at 2 v / g = 0.622 s: the miss distance is
  // the least |Z| = |-v t + g t^2 / 2| on the data points (every 10 ms) from 0.5 s.
  double least = std::numeric_limits<double>::infinity(), t_least = 0.0;
  for (int k = 50; k <= 100; ++k) {
    const double t = 0.01 * k, z = std::abs(-10.0 * t + 0.5 * kGravity_fps2 * t * t);
    if (z < least) least = z, t_least = t;
  }
  EXPECT_NEAR(up.miss_distance_ft, least, 1e-9);
  EXPECT_NEAR(up.t_closest_approach_s, t_least, 1e-12);
  const CaseResult dropped = ev.Evaluate(1);
  EXPECT_TRUE(dropped.safe()) << dropped.reason;
}

TEST_F(SweepTest, JudgeMeasuresBoxesAndAttitudes) {
  SafetyCriteria c;
  c.clearance_ft = 0.6;
  c.store_radius_ft = 0.25;
  c.aircraft.push_back({"wing", Vec3(-10, -1, -3), Vec3(10, 1, -1)});  // 1 ft above the cg
  c.max_pitch_deg = 10.0;
  StoreConfig store;
  store.x_cg_ft = 4.0;
  store.length_ft = 10.0;  // nose at X_P = +4, tail at -6 at carriage
  SafetyJudge judge(c, store);
  TrajectoryPoint p;
  p[Column::kT] = 0.1;
  p[Column::kZP] = p[Column::kNoseZP] = p[Column::kTailZP] = 0.5;  // straight down 0.5 ft
  judge.Add(p);
  p = TrajectoryPoint{};
  p[Column::kT] = 0.2;
  p[Column::kZP] = 0.2;
  p[Column::kNoseZP] = -0.3;  // nose up 0.3 ft: 0.7 ft from the wing's lower face
  p[Column::kTailZP] = 0.7;
  p[Column::kThetaP] = -12.5;
  judge.Add(p);
  CaseResult r;
  judge.Finish({TerminationKind::kEndTime, "end", 0.2}, &r);
  EXPECT_NEAR(r.miss_distance_ft, 0.7 - 0.25, 1e-12);
  EXPECT_DOUBLE_EQ(r.t_closest_approach_s, 0.2);
  EXPECT_DOUBLE_EQ(r.peak_pitch_deg, -12.5);
  EXPECT_EQ(r.failed, kFailClearance | kFailAttitude);
  EXPECT_THAT(r.reason, HasSubstr("pitch passed 10.00 deg at t = 0.2000 s"));
}

}  // namespace
}  // namespace storesep::sweep
