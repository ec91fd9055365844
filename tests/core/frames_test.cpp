#include "storesep/core/frames.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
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

// Distance in units in the last place between two finite doubles of one sign.
double Ulps(double a, double b) {
  if (a == b) return 0.0;
  return std::abs(a - b) / std::abs(std::nextafter(a, b) - a);
}

TEST(FramesTest, Atan2IsTheLibrarysWithinThreeUlps) {
  std::mt19937_64 rng(20261220);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), decade(-140.0, 140.0);
  double worst = 0.0;
  auto check = [&](double y, double x) {
    const double want = std::atan2(y, x), got = Atan2(y, x);
    ASSERT_EQ(std::signbit(want), std::signbit(got)) << y << " " << x;
    worst = std::max(worst, Ulps(want, got));
  };
  for (int i = 0; i < 200000; ++i) {
    const double a = angle(rng), r = std::pow(10.0, decade(rng));
    check(r * std::sin(a), r * std::cos(a));
  }
  // Near the axes and the diagonals, where the formula switches.
  for (double a : {0.0, M_PI_4, M_PI_2, 3 * M_PI_4, M_PI}) {
    for (int k = -50; k <= 50; ++k) {
      const double b = a + k * 1e-15;
      check(std::sin(b), std::cos(b));
      check(-std::sin(b), std::cos(b));
    }
  }
  check(1.0, 1.0);
  check(1.0, -1.0);
  check(1e-300, 1.0);
  EXPECT_LE(worst, 3.0);  // an ulp from the quotient, its slope sqrt(2), the subtraction
  // The library's own answers where the formula does not apply.
  const double inf = std::numeric_limits<double>::infinity();
  for (double y : {0.0, -0.0, 1.0, -1.0, inf, -inf, 1e300}) {
    for (double x : {0.0, -0.0, 1.0, -1.0, inf, -inf, 1e300}) {
      if (std::abs(y) == 1.0 && std::abs(x) == 1.0) continue;
      EXPECT_EQ(std::atan2(y, x), Atan2(y, x)) << y << " " << x;
      EXPECT_EQ(std::signbit(std::atan2(y, x)), std::signbit(Atan2(y, x)));
    }
  }
  EXPECT_TRUE(std::isnan(Atan2(std::nan(""), 1.0)));
  EXPECT_TRUE(std::isnan(Atan2(1.0, std::nan(""))));
}

TEST(FramesTest, SkewIsCrossProduct) {
  const Vec3 w(0.3, -2.0, 1.5), v(-1.0, 0.25, 4.0);
  EXPECT_TRUE(CompareMatrices(Skew(w) * v, w.cross(v), kRoundoff));
}

}  // namespace
}  // namespace storesep::core
