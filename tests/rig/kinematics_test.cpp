// CTS kinematics (Vol. II App. A, App. K; 1968 Eqs. 7-9): the exact inverse
// against the forward chain, the report's approximate inverse against the
// exact one, and the chain against the 1968 report's closed forms.
#include "storesep/rig/kinematics.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <random>

#include "rig/fixtures.hpp"
#include "storesep/core/units.hpp"
#include "support/compare.hpp"

namespace storesep::rig {
namespace {

using core::DegToRad;
using core::RadToDeg;
using testing::CompareMatrices;

// The acceptance tolerance of issue 7: 1e-9 in. and 1e-9 deg. The chain is a
// few dozen operations on O(30 in.) lengths, so round-off is ~1e-13 in.; the
// tolerance leaves four orders of margin and still fails on any real error.
constexpr double kRoundTripIn = 1e-9;
constexpr double kRoundTripDeg = 1e-9;

struct Case {
  const char* name;
  double offset_in;
  double prebend_pitch_deg;
  double prebend_yaw_deg;
};

RigSetup SetupFor(const Case& c) {
  RigSetup s = testing::SampleSetup();
  s.sting.roll_mechanism_offset_in = c.offset_in;
  s.sting.prebend_pitch_deg = c.prebend_pitch_deg;
  s.sting.prebend_yaw_deg = c.prebend_yaw_deg;
  s.model.y_m_in = 0.02;  // a cg off the balance axis exercises Delta X_R,1
  s.model.z_m_in = -0.03;
  s.balance.x_m_ec_in = 0.4;
  return s;
}

Mat3 RandomAttitude(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> pitch(-30.0, 30.0), yaw(-20.0, 20.0), roll(-180.0, 180.0);
  return core::Tme(DegToRad(pitch(rng)), DegToRad(yaw(rng)), DegToRad(roll(rng)),
                   core::Sequence::kPitchYawRoll);
}

Deflections RandomDeflections(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> ang(-0.5, 0.5), lin(-0.05, 0.05);
  return {DegToRad(ang(rng)), DegToRad(ang(rng)), DegToRad(ang(rng)), lin(rng), lin(rng)};
}

class RoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(RoundTrip, ExactInverseReproducesRandomPosesAndRigCoordinates) {
  const RigSetup setup = SetupFor(GetParam());
  const CtsKinematics kin(setup);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> pos(-10.0, 10.0);
  double worst_in = 0.0, worst_deg = 0.0, worst_rig_in = 0.0, worst_rig_deg = 0.0;
  for (int i = 0; i < 500; ++i) {
    const ModelPose target{Vec3(pos(rng), pos(rng), pos(rng)), RandomAttitude(rng)};
    const Deflections d = RandomDeflections(rng);
    const RigPose rig = kin.InverseExact(target, d);
    const ModelPose back = kin.Forward(rig, d);
    worst_in = std::max(worst_in, (back.p_cg_R_in - target.p_cg_R_in).cwiseAbs().maxCoeff());
    worst_deg = std::max(worst_deg, RadToDeg(RotationAngle(back.R_BR, target.R_BR)));
    // And the other way: rig coordinates -> pose -> rig coordinates.
    const RigPose again = kin.InverseExact(back, d, rig.omega);
    worst_rig_in = std::max(worst_rig_in, (again.p_PC_R_in - rig.p_PC_R_in).cwiseAbs().maxCoeff());
    worst_rig_deg = std::max({worst_rig_deg, RadToDeg(std::abs(again.nu - rig.nu)),
                              RadToDeg(std::abs(again.eta - rig.eta)),
                              RadToDeg(std::abs(again.omega - rig.omega))});
  }
  EXPECT_LE(worst_in, kRoundTripIn);
  EXPECT_LE(worst_deg, kRoundTripDeg);
  EXPECT_LE(worst_rig_in, kRoundTripIn);
  EXPECT_LE(worst_rig_deg, kRoundTripDeg);
  RecordProperty("worst_position_in", fmt::format("{:.3e}", worst_in));
  RecordProperty("worst_attitude_deg", fmt::format("{:.3e}", worst_deg));
}

INSTANTIATE_TEST_SUITE_P(RollMechanismsAndStings, RoundTrip,
                         ::testing::Values(Case{"offset0", 0.0, 0.0, 0.0},
                                           Case{"offset3", 3.0, 0.0, 0.0},
                                           Case{"offset6", 6.0, 0.0, 0.0},
                                           Case{"bent12_offset0", 0.0, 12.0, 0.0},
                                           Case{"bent12_yaw5_offset6", 6.0, 12.0, 5.0},
                                           Case{"bent27_offset3", 3.0, 27.0, 0.0}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Kinematics, RollNearKeepsTheRollCommandContinuous) {
  const CtsKinematics kin(SetupFor({"", 3.0, 12.0, 0.0}));
  const ModelPose target{Vec3(1, 2, 3),
                         core::Tme(0.1, 0.2, DegToRad(179.0), core::Sequence::kPitchYawRoll)};
  const RigPose near = kin.InverseExact(target, {}, DegToRad(-175.0));
  const RigPose plain = kin.InverseExact(target, {});
  EXPECT_NEAR(std::abs(near.omega - plain.omega), 2.0 * std::numbers::pi, 1e-12);
  EXPECT_LT(std::abs(near.omega - DegToRad(-175.0)), std::numbers::pi);
}

TEST(Kinematics, ReportInverseIsExactForAStraightStingAtAnyRoll) {
  // With no prebend the product of bend and pitch-yaw is a pitch-yaw rotation,
  // and roll about the balance axis is what the chain does: the report's
  // App. K and the exact inverse must agree to round-off (no deflection).
  for (double offset : {0.0, 3.0, 6.0}) {
    const CtsKinematics kin(SetupFor({"", offset, 0.0, 0.0}));
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> pos(-5.0, 5.0);
    for (int i = 0; i < 200; ++i) {
      const ModelPose target{Vec3(pos(rng), pos(rng), pos(rng)), RandomAttitude(rng)};
      const RigPose exact = kin.InverseExact(target, {});
      const RigPose report =
          kin.InverseReport(target.p_cg_R_in, core::PitchYawRollFromMatrix(target.R_BR), {});
      ASSERT_LE((exact.p_PC_R_in - report.p_PC_R_in).cwiseAbs().maxCoeff(), kRoundTripIn)
          << "offset " << offset;
      ASSERT_NEAR(exact.nu, report.nu, DegToRad(kRoundTripDeg));
      ASSERT_NEAR(exact.eta, report.eta, DegToRad(kRoundTripDeg));
      ASSERT_NEAR(std::remainder(exact.omega - report.omega, 2.0 * std::numbers::pi), 0.0,
                  DegToRad(kRoundTripDeg));
    }
  }
}

TEST(Kinematics, ReportInverseWithABentStingMissesByTheDesignCheck) {
  // DESIGN.md section 9: a 12-deg prebend, pitch up to 30 deg, yaw up to 20 deg,
  // "the attitude error reached 0.9 deg in a check". The report drops the roll
  // part of Bend^T TME(nu_t, eta_t, 0, 1); the store's axis then points off by
  // that roll times sin(12 deg): measured here on a 1-deg grid.
  const CtsKinematics kin(SetupFor({"", 0.0, 12.0, 0.0}));
  double worst_pointing = 0.0, worst_rotation = 0.0;
  for (int p = -30; p <= 30; ++p) {
    for (int y = -20; y <= 20; ++y) {
      const Mat3 R = core::Tme(DegToRad(p), DegToRad(y), 0.0, core::Sequence::kPitchYawRoll);
      const ModelPose target{Vec3::Zero(), R};
      const RigPose report =
          kin.InverseReport(target.p_cg_R_in, core::PitchYawRollFromMatrix(R), {});
      const ModelPose got = kin.Forward(report, {});
      worst_pointing = std::max(worst_pointing, RadToDeg(PointingAngle(got.R_BR, R)));
      worst_rotation = std::max(worst_rotation, RadToDeg(RotationAngle(got.R_BR, R)));
      const ModelPose exact = kin.Forward(kin.InverseExact(target, {}), {});
      ASSERT_LE(RadToDeg(RotationAngle(exact.R_BR, R)), kRoundTripDeg);
    }
  }
  // 0.90 deg pointing (the design check) and 4.3 deg about the axis.
  EXPECT_NEAR(worst_pointing, 0.90, 0.02);
  EXPECT_NEAR(worst_rotation, 4.33, 0.05);
  RecordProperty("worst_pointing_deg", fmt::format("{:.3e}", worst_pointing));
  RecordProperty("worst_rotation_deg", fmt::format("{:.3e}", worst_rotation));
}

TEST(Kinematics, StraightStingOnTheOffsetMechanismMatchesThe1968Equations) {
  // 1968 Eqs. 7-9 (roll axis offset d, l_1 = yaw centre to cg, no prebend, no
  // roll, cg on the balance axis):
  //   X_R = X_R1 + 12 lambda x + (l_1 + 3) - (l_1 cos eta + 3) cos nu + d sin nu
  //   Y_R = Y_R1 + 12 lambda y - l_1 sin eta
  //   Z_R = Z_R1 + 12 lambda z + (l_1 cos eta + 3) sin nu - d (1 - cos nu)
  // with the store's displacement from launch in rig axes; here x = y = z = 0,
  // so these give the pitch-centre travel that keeps the cg in place.
  RigSetup s = SetupFor({"", 6.0, 0.0, 0.0});
  s.model.y_m_in = s.model.z_m_in = 0.0;
  const CtsKinematics kin(s);
  const ReportRigParameters& r = kin.report_parameters();
  const double l1 = r.l1R, d = 6.0, a = s.sting.pitch_to_yaw_in;
  const Vec3 cg(0.5, -1.0, 2.0);
  const RigPose at_zero = kin.InverseExact({cg, Mat3::Identity()}, {});
  for (double nu_deg : {-20.0, 5.0, 30.0}) {
    for (double eta_deg : {-15.0, 0.0, 10.0}) {
      const double nu = DegToRad(nu_deg), eta = DegToRad(eta_deg);
      const RigPose rig =
          kin.InverseExact({cg, core::Tme(nu, eta, 0.0, core::Sequence::kPitchYawRoll)}, {});
      const Vec3 expected =
          at_zero.p_PC_R_in +
          Vec3((l1 + a) - (l1 * std::cos(eta) + a) * std::cos(nu) + d * std::sin(nu),
               -l1 * std::sin(eta),
               (l1 * std::cos(eta) + a) * std::sin(nu) - d * (1.0 - std::cos(nu)));
      EXPECT_TRUE(CompareMatrices(rig.p_PC_R_in, expected, 1e-12));
    }
  }
}

TEST(Kinematics, AppAParametersOfAStraightStingAreItsDimensions) {
  RigSetup s = SetupFor({"", 3.0, 0.0, 0.0});
  const CtsKinematics kin(s);
  const ReportRigParameters& r = kin.report_parameters();
  // X_PITC: pitch centre to balance face; Z_PITC: the balance centreline above
  // the head axis (the roll mechanism's offset); l_1,R: yaw centre to cg.
  EXPECT_NEAR(r.X_PITC,
              s.sting.pitch_to_yaw_in + s.sting.knuckle_in + s.sting.bend_to_balance_face_in,
              1e-12);
  EXPECT_NEAR(r.Z_PITC, 3.0, 1e-12);
  EXPECT_NEAR(r.Y_PITC, 0.0, 1e-12);
  EXPECT_NEAR(r.l1R, r.X_PITC - s.sting.pitch_to_yaw_in + s.model.x_bf_in - r.X_m, 1e-12);
  EXPECT_NEAR(r.dR, 3.0, 1e-12);
}

TEST(Kinematics, AppBDeflectionsAreTheBodyPlaneDeflectionsInRigAxes) {
  const DeflectionConstants k = testing::SampleDeflection();
  const Loads6 g{3.0, -1.0, 0.5, 0.2, 1.5, -0.8};
  const Deflections body = StingDeflections(g, k);
  // Unrolled: identical (z sign: the report's Delta Z_B is up).
  const ReportDeflections r0 = AppBDeflections(g, k, 0.0);
  EXPECT_DOUBLE_EQ(r0.dnu, body.pitch);
  EXPECT_DOUBLE_EQ(r0.deta, body.yaw);
  EXPECT_DOUBLE_EQ(r0.domega, body.roll);
  EXPECT_DOUBLE_EQ(r0.dy_in, body.y_in);
  EXPECT_DOUBLE_EQ(r0.dz_up_in, -body.z_in);
  // Rolled: the angular deflection is the body-plane rotation vector
  // expressed in the unrolled axes, (0, a, b) -> (0, a cos w - b sin w, a sin w + b cos w).
  const double w = DegToRad(35.0);
  const ReportDeflections r = AppBDeflections(g, k, w);
  const Vec3 unrolled = core::Tme(0.0, 0.0, w, core::Sequence::kPitchYawRoll).transpose() *
                        Vec3(0.0, body.pitch, body.yaw);
  EXPECT_NEAR(r.dnu, unrolled.y(), 1e-15);
  EXPECT_NEAR(r.deta, unrolled.z(), 1e-15);
}

TEST(Kinematics, GearMomentsOfANormalForceAreItsLeverArms) {
  const RigSetup s = SetupFor({"", 0.0, 0.0, 0.0});
  const CtsKinematics kin(s);
  const RigPose rig{Vec3(0, 0, 0), 0.0, 0.0, 0.0};
  const InstallationPoints pts = kin.Points(rig, {});
  const double F = 10.0;  // lb up (F_N along -Z_B)
  const GearMoments m = kin.Moments(rig, {}, Loads6{F, 0, 0, 0, 0, 0});
  // An upward force ahead of the pitch centre pitches the head nose up (+Y).
  EXPECT_NEAR(m.pitch_inlb, F * (pts.bec.x() - pts.pitch_center.x()), 1e-12);
  EXPECT_NEAR(m.yaw_inlb, 0.0, 1e-12);
  EXPECT_NEAR(m.sting_root_inlb, F * (pts.bec.x() - pts.roll_face.x()), 1e-12);
  const GearMoments side = kin.Moments(rig, {}, Loads6{0, F, 0, 0, 0, 0});
  EXPECT_NEAR(side.yaw_inlb, F * (pts.bec.x() - pts.yaw_center.x()), 1e-12);
}

TEST(Kinematics, InducedAnglesReduceToAppJForSmallVelocities) {
  const Mat3 R_BI =
      core::Tme(DegToRad(3.0), DegToRad(-2.0), DegToRad(10.0), core::Sequence::kPitchYawRoll);
  const Vec3 v(-2.0, 3.0, 15.0);
  const double U = 932.0;
  const core::PitchYawRoll exact = core::PitchYawRollFromMatrix(AttitudeToWindExact(R_BI, v, U));
  const core::PitchYawRoll report = AttitudeToWindReport(R_BI, v, U);
  // The two agree to second order in the induced angles (~1 deg here): within 1e-3 deg.
  EXPECT_NEAR(RadToDeg(exact.nu), RadToDeg(report.nu), 1e-3);
  EXPECT_NEAR(RadToDeg(exact.eta), RadToDeg(report.eta), 1e-3);
  EXPECT_NEAR(RadToDeg(exact.omega), RadToDeg(report.omega), 2e-2);
  // And the exact one puts the relative wind where the store in flight sees it.
  const Vec3 wind_B = AttitudeToWindExact(R_BI, v, U) * Vec3::UnitX();
  const Vec3 flight_B = (R_BI * (Vec3(U, 0, 0) + v)).normalized();
  EXPECT_TRUE(CompareMatrices(wind_B, flight_B, 1e-15));
}

}  // namespace
}  // namespace storesep::rig
