// The readout offsets a band member flies with (issue 8, and the roll
// readout of issue 15): ReadoutOffsetSource moves the query by the offsets
// and adds what its slope source changes by there. Checked against the
// geometry by hand: a model rolled by 90 deg sees its angle of attack as
// sideslip.
#include <gtest/gtest.h>

#include <cmath>

#include "storesep/core/frames.hpp"
#include "storesep/core/units.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting::internal {
namespace {

/// CN = alpha, CY = beta (rad), Cl = the Euler roll of R_BP: what the
/// offsets move, readable.
class AnglesSource final : public core::AeroSource {
 public:
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroSample s;
    s.coefficients.CN = q.alpha_rad;
    s.coefficients.CY = q.beta_rad;
    s.coefficients.Cl = core::EulerFromMatrix(q.R_BP).phi;
    return s;
  }
  std::string Describe() const override { return "angles (test)"; }
};

TEST(ReadoutOffsetTest, ARolledModelSeesItsAngleOfAttackAsSideslip) {
  const AnglesSource angles;
  core::AeroQuery q;
  q.alpha_rad = core::DegToRad(5.0);
  const double quarter = core::DegToRad(90.0);
  const ReadoutOffsetSource rolled(angles, angles, 0.0, 0.0, quarter, core::Vec3::Zero());
  // base + slope(q') - slope(q) with base = slope: the angles at q'.
  const core::Coefficients c = rolled.Evaluate(q).coefficients;
  EXPECT_NEAR(c.CN, 0.0, 1e-15);
  EXPECT_NEAR(std::abs(c.CY), core::DegToRad(5.0), 1e-15);
  EXPECT_NEAR(std::abs(c.Cl), quarter, 1e-15);
  // A small roll: the wind (cos a, 0, sin a) turned by d about X.
  const double d = core::DegToRad(1.0);
  const ReadoutOffsetSource small(angles, angles, 0.0, 0.0, d, core::Vec3::Zero());
  const core::Coefficients s = small.Evaluate(q).coefficients;
  const double a = core::DegToRad(5.0);
  EXPECT_NEAR(std::abs(s.CY), std::asin(std::sin(a) * std::sin(d)), 1e-15);
  EXPECT_NEAR(s.CN, std::atan(std::tan(a) * std::cos(d)), 1e-15);
  // No offsets: the base source unchanged.
  const ReadoutOffsetSource none(angles, angles, 0.0, 0.0, 0.0, core::Vec3::Zero());
  EXPECT_EQ(none.Evaluate(q).coefficients.ToArray(), angles.Evaluate(q).coefficients.ToArray());
}

}  // namespace
}  // namespace storesep::fitting::internal
