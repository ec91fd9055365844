// The test-peculiar module extension point (Vol. II Sections 3.1, 3.4.3, 5.2):
// a user substitutes an offset-coefficient module without touching the core.
// The worked example of docs/extending.md: a pitch autopilot.
#include "storesep/core/modules.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "support/configs.hpp"

namespace storesep::core {
namespace {

/// A pitch autopilot: elevator deflection from the pitch error to the flight
/// axes and the pitch rate, delta_e = K_theta (theta - theta_cmd) + K_q q,
/// limited to +/- 20 deg; the elevator adds Delta C_N = C_N_delta delta_e and
/// Delta C_m = C_m_delta delta_e (per rad) through the offset coefficients.
class PitchAutopilot final : public OffsetCoefficientModule {
 public:
  Coefficients Offsets(const ModuleContext& c) const override {
    const double theta = EulerFromMatrix(c.kinematics->R_BF).theta;
    const double q = c.kinematics->w_IB_B.y();
    const double limit = DegToRad(20.0);
    const double delta_e = std::clamp(k_theta_ * (theta - theta_cmd_) + k_q_ * q, -limit, limit);
    Coefficients offsets;
    offsets.CN = cn_delta_ * delta_e;
    offsets.Cm = cm_delta_ * delta_e;
    return offsets;
  }

 private:
  double theta_cmd_ = 0.0;  ///< hold the release attitude, rad
  double k_theta_ = 2.0;    ///< rad of elevator per rad of pitch error
  double k_q_ = 0.15;       ///< rad of elevator per rad/s of pitch rate
  double cn_delta_ = 1.2;   ///< per rad
  double cm_delta_ = -4.0;  ///< per rad (tail control: trailing edge down pitches down)
};

TEST(ExtensionTest, AutopilotModuleHoldsThePitchAttitude) {
  RunConfig c = storesep::testing::TwoThousandPoundStore();
  c.store.cmq_per_rad = -40.0;
  c.aero.closed_form.normal_alpha_per_rad = 6.0;
  c.aero.closed_form.pitch_alpha_per_rad = -2.5;
  c.aero.closed_form.pitch0 = 0.15;  // a nose-up disturbance the autopilot must fight
  const ClosedFormAero aero(c.aero.closed_form);

  Simulation open_loop(c, aero);
  open_loop.Run(nullptr, RecordHeader{});
  ModuleOverrides modules;
  modules.offsets = std::make_shared<PitchAutopilot>();
  Simulation closed_loop(c, aero, modules);
  closed_loop.Run(nullptr, RecordHeader{});

  const double free_theta = std::abs(open_loop.CurrentPoint()[Column::kTheta]);
  const double held_theta = std::abs(closed_loop.CurrentPoint()[Column::kTheta]);
  EXPECT_GT(free_theta, 3.0);  // without the autopilot the store pitches up (4.7 deg)
  EXPECT_LT(held_theta, 0.2 * free_theta);
  // The elevator's increment reaches the record as an offset: total minus measured.
  const TrajectoryPoint p = closed_loop.CurrentPoint();
  EXPECT_GT(std::abs(p[Column::kCm] - p[Column::kCmx]), 1e-3);
  RecordProperty("theta_free_held", std::to_string(free_theta) + "," + std::to_string(held_theta));
}

}  // namespace
}  // namespace storesep::core
