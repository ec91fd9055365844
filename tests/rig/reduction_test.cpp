// Input processing (Vol. II App. B): gross loads to coefficients about the cg.
#include "storesep/rig/reduction.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <random>

#include "rig/fixtures.hpp"
#include "storesep/core/units.hpp"
#include "storesep/rig/kinematics.hpp"
#include "support/compare.hpp"

namespace storesep::rig {
namespace {

using core::DegToRad;

// Synthesis and reduction are each a dozen multiply-adds on O(1-10) numbers:
// they must invert each other to round-off, 64 ulp of the largest term.
constexpr double kExact = testing::kRoundoff;

RigSetup OffsetSetup(bool zeroed) {
  RigSetup s = testing::SampleSetup();
  // Everything off-centre, so that every transfer term of App. B is exercised.
  s.model.y_m_in = 0.03;
  s.model.z_m_in = -0.05;
  s.balance.x_m_ec_in = 0.4;
  s.balance.x_n_ec_in = 0.25;
  s.model.xbar_m_in = 0.12;
  s.model.xbar_n_in = 0.09;
  s.model.ybar_in = 0.02;
  s.model.zbar_in = -0.04;
  s.model.weight_normal_lb = 0.45;
  s.model.weight_side_lb = 0.44;
  s.model.weight_axial_lb = 0.46;
  s.model.weight_zeroed = zeroed;
  return s;
}

TEST(Reduction, LoadsFromKnownCoefficientsPlusWeightReduceBackExactly) {
  for (bool zeroed : {false, true}) {
    const RigSetup s = OffsetSetup(zeroed);
    const BalanceReduction red(s);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> c(-2.0, 2.0), a(-40.0, 40.0);
    double worst = 0.0;
    for (int i = 0; i < 1000; ++i) {
      const core::Coefficients C{c(rng), c(rng), c(rng), c(rng), c(rng), c(rng)};
      const Mat3 R = core::Tme(DegToRad(a(rng)), DegToRad(a(rng)), DegToRad(4.0 * a(rng)),
                               core::Sequence::kPitchYawRoll);
      const double q = 500.0;
      const Loads6 gross = red.GrossLoads(C, R, q);
      const core::Coefficients back = red.Coefficients(gross, R, q);
      const auto x = C.ToArray(), y = back.ToArray();
      for (std::size_t k = 0; k < 6; ++k) worst = std::max(worst, std::abs(x[k] - y[k]));
    }
    EXPECT_LE(worst, kExact) << (zeroed ? "weight zeroed" : "weight not zeroed");
    RecordProperty(zeroed ? "worst_zeroed" : "worst", fmt::format("{:.3e}", worst));
  }
}

TEST(Reduction, StaticTaresAreTheModelWeightAtItsMassCentre) {
  // Independent check of App. B's tare formulas: the weight W (0, 0, 1) in rig
  // axes acting at the mass centre r = (xbar, ybar, zbar) from the BEC.
  RigSetup s = OffsetSetup(false);
  s.model.weight_normal_lb = s.model.weight_side_lb = s.model.weight_axial_lb = 0.45;
  s.model.xbar_n_in = s.model.xbar_m_in;
  const BalanceReduction red(s);
  const Mat3 R =
      core::Tme(DegToRad(20.0), DegToRad(-10.0), DegToRad(35.0), core::Sequence::kPitchYawRoll);
  const Vec3 F_B = R * Vec3(0.0, 0.0, 0.45);
  const Vec3 r(s.model.xbar_m_in, s.model.ybar_in, s.model.zbar_in);
  const Vec3 M_B = r.cross(F_B);
  const Loads6 t = red.StaticTares(R);
  EXPECT_NEAR(t.FN_lb, -F_B.z(), 1e-15);  // F_N along -Z_B
  EXPECT_NEAR(t.FY_lb, F_B.y(), 1e-15);
  EXPECT_NEAR(t.FA_lb, -F_B.x(), 1e-15);  // F_A along -X_B
  EXPECT_NEAR(t.Ml_inlb, M_B.x(), 1e-15);
  EXPECT_NEAR(t.Mm_inlb, M_B.y(), 1e-15);
  EXPECT_NEAR(t.Mn_inlb, M_B.z(), 1e-15);
  // With the weight zeroed at zero attitude the tare there is zero.
  s.model.weight_zeroed = true;
  const Loads6 z = BalanceReduction(s).StaticTares(Mat3::Identity());
  for (double v : z.ToArray()) EXPECT_NEAR(v, 0.0, 1e-15);
}

TEST(Reduction, MomentsTransferToTheCgByTheLeverArms) {
  // A pure normal force F at the balance electrical centre, no weight: about
  // the cg, which is X_m,t ahead, the pitching moment is -X_m,t F (nose down
  // for an upward force behind... ahead-of-cg BEC gives -).
  RigSetup s = OffsetSetup(false);
  s.model.weight_normal_lb = s.model.weight_side_lb = s.model.weight_axial_lb = 0.0;
  const BalanceReduction red(s);
  const double F = 2.0;
  const Loads6 net = red.NetLoads(Loads6{F, 0, 0, 0, 0, 0}, Mat3::Identity());
  EXPECT_NEAR(net.Mm_inlb, -red.x_m_t_in() * F, 1e-15);
  EXPECT_NEAR(net.Ml_inlb, s.model.y_m_in * F, 1e-15);
  // Reference area and lengths (App. A): A_m = A lambda^2, l_m = 12 lambda l.
  EXPECT_NEAR(red.area_m_ft2(), 2.182 * 0.05 * 0.05, 1e-15);
  EXPECT_NEAR(red.l1_m_in(), 1.667 * 12.0 * 0.05, 1e-15);
}

TEST(Reduction, StaticLimitNamesTheComponent) {
  RigSetup s = OffsetSetup(false);
  s.balance.static_limit = {10, 10, 4, 4, 15, 15};
  const BalanceReduction red(s);
  EXPECT_FALSE(red.StaticLimitExceeded(Loads6{9.9, -9.9, 3.9, -3.9, 14.9, -14.9}).has_value());
  const auto over = red.StaticLimitExceeded(Loads6{1, 1, 1, 1, -15.5, 1});
  ASSERT_TRUE(over.has_value());
  EXPECT_EQ(*over, "balance static limit: M_m -15.500 in.-lb beyond the limit 15.000 in.-lb");
  EXPECT_TRUE(red.StaticLimitExceeded(Loads6{std::nan(""), 0, 0, 0, 0, 0}).has_value());
  // Issue 18: a reading no balance gives printed short, not in 300 digits.
  const auto huge = red.StaticLimitExceeded(Loads6{1e300, 0, 0, 0, 0, 0});
  ASSERT_TRUE(huge.has_value());
  EXPECT_EQ(*huge, "balance static limit: F_N +1e+300 lb beyond the limit 10.000 lb");
}

}  // namespace
}  // namespace storesep::rig
