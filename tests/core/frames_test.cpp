#include "storesep/core/frames.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "storesep/core/units.hpp"
#include "support/compare.hpp"

namespace storesep::core {
namespace {

using storesep::testing::CompareMatrices;
using storesep::testing::kRoundoff;

// A passive (axis) rotation by angle a about a unit axis: converts components
// in the old axes to components in the rotated axes.
Mat3 Axis(double a, const Vec3& axis) { return Eigen::AngleAxisd(-a, axis).toRotationMatrix(); }

TEST(FramesTest, PitchYawRollIsPitchThenYawThenRoll) {
  const double a = 0.3, a1 = -0.7, a2 = 1.1;
  const Mat3 expected = Axis(a2, Vec3::UnitX()) * Axis(a1, Vec3::UnitZ()) * Axis(a, Vec3::UnitY());
  EXPECT_TRUE(CompareMatrices(Tme(a, a1, a2, Sequence::kPitchYawRoll), expected, kRoundoff));
}

TEST(FramesTest, EulerIsYawThenPitchThenRoll) {
  const double psi = -0.4, theta = 0.9, phi = 2.5;
  const Mat3 expected =
      Axis(phi, Vec3::UnitX()) * Axis(theta, Vec3::UnitY()) * Axis(psi, Vec3::UnitZ());
  EXPECT_TRUE(CompareMatrices(Tme(psi, theta, phi, Sequence::kEuler), expected, kRoundoff));
}

TEST(FramesTest, AngleExtractionInvertsTme) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> half(-1.5, 1.5), full(-3.1, 3.1);
  for (int i = 0; i < 1000; ++i) {
    const double a = full(rng), a1 = half(rng), a2 = full(rng);
    const PitchYawRoll pyr = PitchYawRollFromMatrix(Tme(a, a1, a2, Sequence::kPitchYawRoll));
    EXPECT_NEAR(pyr.nu, a, 1e-9);
    EXPECT_NEAR(pyr.eta, a1, 1e-9);
    EXPECT_NEAR(pyr.omega, a2, 1e-9);
    const EulerAngles e = EulerFromMatrix(Tme(a, a1, a2, Sequence::kEuler));
    EXPECT_NEAR(e.psi, a, 1e-9);
    EXPECT_NEAR(e.theta, a1, 1e-9);
    EXPECT_NEAR(e.phi, a2, 1e-9);
  }
}

TEST(FramesTest, SkewIsCrossProduct) {
  const Vec3 w(0.3, -2.0, 1.5), v(-1.0, 0.25, 4.0);
  EXPECT_TRUE(CompareMatrices(Skew(w) * v, w.cross(v), kRoundoff));
}

}  // namespace
}  // namespace storesep::core
