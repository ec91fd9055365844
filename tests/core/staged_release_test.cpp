// Staged separation (Vol. II App. I, Fig. I-3; Figs. 17-19), accelerated
// flight (App. A, J), postlaunch initial conditions and the lanyard-delayed
// thrust (App. C, F).
#include "storesep/core/staged_release.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "support/compare.hpp"
#include "support/configs.hpp"
#include "support/test_sources.hpp"
#include "support/run.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

using storesep::testing::CompareMatrices;
using storesep::testing::Mirrored;
using storesep::testing::TwoThousandPoundStore;
using storesep::testing::RunAll;
using storesep::testing::VectorSink;
using storesep::testing::ZeroAero;


// The Fig. 17 case: MOTION = 3, Wt = 2,000 lb, gamma = 60 deg, X_o = 5 ft,
// Z_o = 1 ft, Y_o = 0; released after 10 deg of pitch travel.
RunConfig PivotCase() {
  RunConfig c = TwoThousandPoundStore();
  c.flight.dive_deg = 60.0;
  c.staging.motion = MotionOption::kPivotPitchYawRoll;
  c.staging.center_to_cg_ft = {5.0, 0.0, 1.0};
  c.staging.pitch_release_deg = 10.0;
  c.integration.record_every_step = true;
  return c;
}

// Round-off and truncation of the integrated constraint over ~0.3 s at dt =
// 1 ms: the restrained accelerations satisfy the constraint exactly, so only
// the integration error of positions of order 1 ft remains.
constexpr double kConstraintTolerance_ft = 1e-9;

TEST(StagedReleaseTest, PivotHoldsThePivotPointUntilTheCriterionThenFreesTheStore) {
  const RunConfig c = PivotCase();
  RunSummary s;
  const auto points = RunAll(c, ZeroAero{}, &s);
  ASSERT_FALSE(std::isnan(s.release_s)) << "never released";
  const double r_o = std::sqrt(26.0);
  std::size_t release = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const TrajectoryPoint& p = points[i];
    if (p[Column::kMotion] == 0.0) {
      release = i;
      break;
    }
    // The pivot (the hook column) has not moved relative to the aircraft, and
    // the cg stays at |r_o| from it.
    EXPECT_LT(std::abs(p[Column::kHookXP]), kConstraintTolerance_ft) << "t " << p[Column::kT];
    EXPECT_LT(std::abs(p[Column::kHookYP]), kConstraintTolerance_ft);
    EXPECT_LT(std::abs(p[Column::kHookZP]), kConstraintTolerance_ft);
    const Vec3 pivot_F = -TrajectoryModel(c).R_BI0().transpose() * Vec3(5.0, 0.0, 1.0);
    const Vec3 cg_F(p[Column::kX], p[Column::kY], p[Column::kZ]);
    EXPECT_NEAR((cg_F - pivot_F).norm(), r_o, kConstraintTolerance_ft);
  }
  ASSERT_GT(release, 1u);
  RecordProperty("pivot_release_s", std::to_string(s.release_s));
  // Released at the criterion: the point before was short of 10 deg, this one past it.
  EXPECT_LT(std::abs(points[release - 1][Column::kPitchTravel]), 10.0);
  EXPECT_GE(std::abs(points[release][Column::kPitchTravel]), 10.0);
  // The criterion is an event: Adams-Moulton locates it inside the step
  // (integration.locate_events) and latches the release there.
  EXPECT_GT(s.release_s, points[release - 1][Column::kT]);
  EXPECT_LE(s.release_s, points[release][Column::kT]);
  // After release: free (no reactions) and continuous in position and velocity.
  const TrajectoryPoint& a = points[release - 1];
  const TrajectoryPoint& b = points[release];
  const TrajectoryPoint& d = points[release + 1];
  EXPECT_EQ(d[Column::kRZ], 0.0);
  const double dt = c.integration.dt_s;
  for (Column x : {Column::kX, Column::kY, Column::kZ}) {
    const Column v = static_cast<Column>(static_cast<int>(x) + 0);
    (void)v;
    // Second differences stay bounded: no jump in position or velocity.
    const double jump = (d[x] - b[x]) - (b[x] - a[x]);
    EXPECT_LT(std::abs(jump), 200.0 * dt * dt) << kColumns[static_cast<int>(x)].name;
  }
  for (Column v : {Column::kU, Column::kV, Column::kW}) {
    EXPECT_LT(std::abs(d[v] - b[v]), 200.0 * dt) << kColumns[static_cast<int>(v)].name;
  }
}

// Reactions against solutions written by hand (level, unaccelerated, no aerodynamics).
TEST(StagedReleaseTest, PivotReactionsEqualTheHandSolutions) {
  // Hanging straight below the pivot: static equilibrium, R_P,Z = -Wt, no motion.
  {
    RunConfig c = TwoThousandPoundStore();
    c.staging.motion = MotionOption::kPivotPitch;
    c.staging.center_to_cg_ft = {0.0, 0.0, 1.0};
    const ZeroAero aero;
    Simulation sim(c, aero);
    for (int i = 0; i < 200; ++i) ASSERT_TRUE(sim.Step());
    const TrajectoryPoint p = sim.CurrentPoint();
    EXPECT_NEAR(p[Column::kRPZ], -2000.0, 1e-9);
    EXPECT_NEAR(p[Column::kRPX], 0.0, 1e-9);
    EXPECT_NEAR(p[Column::kZ], 0.0, 1e-12);
    EXPECT_EQ(p[Column::kMotion], 1.0);
  }
  // Cg 5 ft ahead of the pivot, released from rest: at t = 0 the weight's
  // moment about the pivot, -5 Wt, gives qdot = -5 Wt / (I_YY + 25 m), and the
  // pivot carries R_Z = -Wt I_YY / (I_YY + 25 m).
  {
    RunConfig c = TwoThousandPoundStore();
    c.staging.motion = MotionOption::kPivotPitch;
    c.staging.center_to_cg_ft = {5.0, 0.0, 0.0};
    const TrajectoryModel model(c);
    StateVector Pdot;
    Loads L;
    model.Derivative(0.0, model.InitialState(), Coefficients{}, model.InitialFlags(), &Pdot, &L);
    const double m = 2000.0 / kGravity_fps2, Ibar = 360.0 + 25.0 * m;
    EXPECT_NEAR(Pdot(state::kQ), -5.0 * 2000.0 / Ibar, 1e-12);
    EXPECT_NEAR(L.R_B.z(), -2000.0 * 360.0 / Ibar, 1e-9);
    EXPECT_NEAR(L.R_B.x(), 0.0, 1e-9);
    EXPECT_NEAR(Pdot(state::kW), 25.0 * 2000.0 / Ibar, 1e-12);  // wdot = -qdot X_o
  }
}

// The report's closed form for the pitch-only pivot (Section B4A, v_o = a_o = 0,
// Y_o = 0): R_l = -(M_X - Z_o F_Y), R_n = -(M_Z + X_o F_Y).
TEST(StagedReleaseTest, PitchOnlyPivotMatchesTheClosedFormOfB4A) {
  RestraintInputs in;
  in.motion = MotionOption::kPivotPitch;
  in.mass_slug = 62.16;
  in.inertia << 20.0, 0.0, -3.0, 0.0, 360.0, 0.0, -3.0, 0.0, 360.0;
  in.r_o_B = Vec3(5.0, 0.0, 1.0);
  in.w_B = Vec3(0.0, 1.3, 0.0);
  in.F_B = Vec3(300.0, -450.0, 1800.0);
  in.M_B = Vec3(120.0, -900.0, 260.0);
  const RestraintSolution s = SolveRestrainedMotion(in);
  EXPECT_NEAR(s.R_M_B.x(), -(in.M_B.x() - 1.0 * in.F_B.y()), 1e-9);
  EXPECT_NEAR(s.R_M_B.z(), -(in.M_B.z() + 5.0 * in.F_B.y()), 1e-9);
  EXPECT_NEAR(s.R_M_B.y(), 0.0, 1e-12);
  EXPECT_NEAR(s.wdot_B.x(), 0.0, 1e-12);
  EXPECT_NEAR(s.wdot_B.z(), 0.0, 1e-12);
  // The pivot does not accelerate, and the reaction closes Newton's law (C4).
  EXPECT_TRUE(CompareMatrices(s.a_O_B, Vec3::Zero(), 1e-9));
  EXPECT_TRUE(CompareMatrices(s.R_B, in.mass_slug * s.a_cg_B - in.F_B, 1e-9));
}

// The Fig. 18 case: MOTION = 7, gamma = 60 deg, X_o = 5 ft: the hook runs
// along the rail; translate only to X_P,1, then rotation, free at X_P,2.
TEST(StagedReleaseTest, RailKeepsTheHookOnTheRailAndReleasesInTwoStages) {
  RunConfig c = TwoThousandPoundStore();
  c.flight.dive_deg = 60.0;
  c.staging.motion = MotionOption::kRailPitchYaw;
  c.staging.center_to_cg_ft = {5.0, 0.0, 0.5};
  c.staging.rail_x1_ft = 0.5;
  c.staging.rail_x2_ft = 1.5;
  c.integration.record_every_step = true;
  RunSummary s;
  const auto points = RunAll(c, ZeroAero{}, &s);
  ASSERT_FALSE(std::isnan(s.initial_release_s));
  ASSERT_FALSE(std::isnan(s.release_s));
  EXPECT_LT(s.initial_release_s, s.release_s);
  RecordProperty("rail_release_s",
                 std::to_string(s.initial_release_s) + "," + std::to_string(s.release_s));
  double travel_before = 0.0;
  for (const TrajectoryPoint& p : points) {
    const double motion = p[Column::kMotion];
    if (motion == 0.0) break;
    EXPECT_LT(std::abs(p[Column::kHookYP]), kConstraintTolerance_ft) << p[Column::kT];
    EXPECT_LT(std::abs(p[Column::kHookZP]), kConstraintTolerance_ft) << p[Column::kT];
    EXPECT_NEAR(p[Column::kRPX], 0.0, 1e-9);  // no friction along the rail (C5B)
    if (motion == 4.0) {
      EXPECT_NEAR(p[Column::kQ], 0.0, 1e-12);  // translate only
      EXPECT_LT(p[Column::kHookXP], 0.5);
    }
    if (p[Column::kT] == s.initial_release_s) {
      EXPECT_GE(p[Column::kHookXP], 0.5);
      EXPECT_LT(travel_before, 0.5);
    }
    if (p[Column::kT] < s.release_s) {
      EXPECT_LT(p[Column::kHookXP], 1.5);
    }
    travel_before = p[Column::kHookXP];
  }
  // The aft hook leaves at X_P,2: the point that released has passed it.
  for (const TrajectoryPoint& p : points) {
    if (p[Column::kT] == s.release_s) {
      EXPECT_GE(p[Column::kHookXP], 1.5);
    }
  }
}

// The Fig. 19 case, omega_m = 49 deg: while the ejectors act the cg moves in
// the ejector plane and the angular velocity is normal to it.
TEST(StagedReleaseTest, EjectorPlaneRestraintHoldsToRoundOff) {
  RunConfig c = TwoThousandPoundStore();
  c.staging.motion = MotionOption::kEjectorPlane;
  c.ejector.mode = EjectMode::kStroke;
  c.ejector.omega_m_deg = 49.0;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
  c.flight.bank_deg = 15.0;  // weight has a component across the plane
  c.aero.closed_form.normal_alpha_per_rad = 6.0;
  c.aero.closed_form.pitch_alpha_per_rad = -2.5;
  c.aero.closed_form.side0 = 0.2;
  c.aero.closed_form.yaw0 = 0.05;
  const ClosedFormAero aero(c.aero.closed_form);
  Simulation sim(c, aero);
  // Ejector plane in inertial axes: [EJ] = TME(nu_o, eta_o, omega_m + I_R, 1).
  const Mat3 EJ = Tme(0.0, 0.0, DegToRad(49.0), Sequence::kPitchYawRoll);
  const Vec3 n_I = EJ.row(1).transpose();
  int restrained = 0;
  double max_vn = 0.0, max_w_in_plane = 0.0, max_w = 0.0;
  while (sim.flags().motion == MotionOption::kEjectorPlane) {
    ASSERT_TRUE(sim.Step());
    // The step in which the pistons stop integrates free motion past their
    // cutoff: check the points that are still restrained.
    if (sim.flags().motion != MotionOption::kEjectorPlane) break;
    const Mat3 R_BI = Eigen::Map<const Mat3>(sim.P().data() + state::kTobody);
    const Vec3 v_I = R_BI.transpose() * sim.P().segment<3>(state::kU);
    const Vec3 w_I = R_BI.transpose() * sim.P().segment<3>(state::kP);
    max_vn = std::max(max_vn, std::abs(v_I.dot(n_I)));
    max_w_in_plane = std::max(max_w_in_plane, (w_I - w_I.dot(n_I) * n_I).norm());
    max_w = std::max(max_w, w_I.norm());
    ++restrained;
  }
  EXPECT_GT(restrained, 20);
  RecordProperty("ejector_plane", std::to_string(restrained) + "," + std::to_string(max_vn) + "," +
                                      std::to_string(max_w_in_plane) + "," + std::to_string(max_w));
  EXPECT_GT(max_w, 0.1);  // it does rotate (the aft piston is stronger)
  EXPECT_LT(max_vn, 1e-12);
  EXPECT_LT(max_w_in_plane, 1e-12);
  EXPECT_FALSE(std::isnan(sim.summary().release_s));
}

// Mirror-image trajectories for every MOTION option that allows a mirror.
TEST(StagedReleaseTest, MirroredInputsMirrorEveryMotionOption) {
  for (MotionOption m : {MotionOption::kPivotPitch, MotionOption::kPivotPitchYaw,
                         MotionOption::kPivotPitchYawRoll, MotionOption::kRailTranslate,
                         MotionOption::kRailPitch, MotionOption::kRailYaw,
                         MotionOption::kRailPitchYaw, MotionOption::kEjectorPlane}) {
    RunConfig c = TwoThousandPoundStore();
    c.flight.dive_deg = 30.0;
    c.flight.bank_deg = 20.0;
    c.carriage.incidence_yaw_deg = 2.0;
    c.staging.motion = m;
    c.staging.center_to_cg_ft = {5.0, 0.0, 1.0};
    c.staging.pitch_release_deg = 8.0;
    c.staging.rail_x1_ft = 0.3;
    c.staging.rail_x2_ft = 0.8;
    c.ejector.mode = EjectMode::kStroke;
    c.ejector.omega_m_deg = 20.0;
    c.ejector.x_fe_ft = 3.41;
    c.ejector.dx_ae_ft = 1.65;
    c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
    c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
    c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
    c.aero.closed_form.normal_alpha_per_rad = 6.0;
    c.aero.closed_form.pitch_alpha_per_rad = -2.5;
    c.aero.closed_form.side_beta_per_rad = -6.0;
    c.aero.closed_form.yaw_beta_per_rad = 2.5;
    c.aero.closed_form.side0 = 0.1;
    c.aero.closed_form.yaw0 = -0.03;
    const RunConfig mc = Mirrored(c);
    const auto p = RunAll(c, ClosedFormAero(c.aero.closed_form));
    const auto q = RunAll(mc, ClosedFormAero(mc.aero.closed_form));
    ASSERT_EQ(p.size(), q.size()) << static_cast<int>(m);
    double worst = 0.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      for (Column col : {Column::kY, Column::kPsi, Column::kPhi, Column::kV, Column::kP,
                         Column::kR, Column::kRY, Column::kRl, Column::kRn}) {
        worst = std::max(worst, std::abs(p[i][col] + q[i][col]));
      }
      for (Column col : {Column::kX, Column::kZ, Column::kTheta, Column::kU, Column::kW,
                         Column::kQ, Column::kRX, Column::kRZ, Column::kRm, Column::kMotion}) {
        worst = std::max(worst, std::abs(p[i][col] - q[i][col]));
      }
    }
    // Round-off relative to the largest quantities compared (reactions of
    // order 1e4 lb, angles of order 10 deg).
    EXPECT_LT(worst, 1e-7) << "MOTION " << static_cast<int>(m);
    EXPECT_GT(std::abs(p.back()[Column::kY]), 0.01) << "MOTION " << static_cast<int>(m);
  }
}

// Pull-up with N_Z = 2 and no aerodynamics: the store falls freely in inertial
// space while the aircraft flies a circle of radius U_A / q_p; its motion
// relative to the flight axes follows in closed form, and it keeps the
// aircraft's pitch rate, so its attitude to the flight axes stays the carriage one.
TEST(StagedReleaseTest, PullUpRelativeMotionMatchesTheClosedForm) {
  RunConfig c = TwoThousandPoundStore();
  c.flight.load_factor = 2.0;
  c.flight.dive_deg = 10.0;
  c.carriage.incidence_pitch_deg = 2.0;
  c.store.iyy_slugft2 = c.store.izz_slugft2 = 360.0;
  c.integration.record_every_step = true;
  const ZeroAero aero;
  const auto points = RunAll(c, aero);
  const FreeStream fs = StandardAtmosphere(26000.0, 0.95);
  const double U = fs.U_fps, g = kGravity_fps2, a = (1.0 - 2.0) * g, q = -a / U, R = U / q;
  const Vec3 g_I = g * Vec3(std::sin(DegToRad(10.0)), 0.0, std::cos(DegToRad(10.0)));
  double worst = 0.0, worst_att = 0.0;
  for (const TrajectoryPoint& p : points) {
    const double t = p[Column::kT], th = q * t;
    const Vec3 store_I = 0.5 * g_I * t * t;
    const Vec3 aircraft_I(R * std::sin(th) - U * t, 0.0, -R * (1.0 - std::cos(th)));
    const Vec3 rel = store_I - aircraft_I;
    // Flight axes pitched up by theta_p.
    const Vec3 rel_F(rel.x() * std::cos(th) - rel.z() * std::sin(th), rel.y(),
                     rel.x() * std::sin(th) + rel.z() * std::cos(th));
    worst = std::max(worst, (Vec3(p[Column::kX], p[Column::kY], p[Column::kZ]) - rel_F)
                                .cwiseAbs().maxCoeff());
    worst_att = std::max(worst_att, std::abs(p[Column::kTheta] - 2.0));
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(worst_att, 1e-9);
  RecordProperty("pullup", std::to_string(worst) + "," + std::to_string(worst_att));
  EXPECT_GT(points.back()[Column::kThetaAircraft], 1.0);  // the aircraft did pull up
}

// A postlaunch run from a launch run's state at 0.3 s continues it: identical
// trajectories from equivalent inputs, to the restart's integration error.
TEST(StagedReleaseTest, PostlaunchFromALaunchStateContinuesTheLaunchRun) {
  RunConfig c = TwoThousandPoundStore();
  c.aero.closed_form.normal_alpha_per_rad = 6.0;
  c.aero.closed_form.pitch_alpha_per_rad = -2.5;
  c.store.cmq_per_rad = -40.0;
  c.initial.w_fps = 12.0;
  c.initial.q_degps = 15.0;
  c.integration.sampling = Sampling::kContinuous;
  const ClosedFormAero aero(c.aero.closed_form);
  const auto launch = RunAll(c, aero);
  const TrajectoryPoint* at = nullptr;
  for (const auto& p : launch) {
    if (std::abs(p[Column::kT] - 0.3) < 1e-12) at = &p;
  }
  ASSERT_NE(at, nullptr);
  RunConfig post = c;
  post.initial.postlaunch = true;
  post.initial.t_s = 0.3;
  post.initial.x_ft = (*at)[Column::kXI];
  post.initial.y_ft = (*at)[Column::kYI];
  post.initial.z_ft = (*at)[Column::kZI];
  post.initial.nu_deg = (*at)[Column::kNu];
  post.initial.eta_deg = (*at)[Column::kEta];
  post.initial.omega_deg = (*at)[Column::kOmega];
  post.initial.u_fps = (*at)[Column::kU];
  post.initial.v_fps = (*at)[Column::kV];
  post.initial.w_fps = (*at)[Column::kW];
  post.initial.p_degps = (*at)[Column::kP];
  post.initial.q_degps = (*at)[Column::kQ];
  post.initial.r_degps = (*at)[Column::kR];
  const auto cont = RunAll(post, aero);
  EXPECT_NEAR(cont.front()[Column::kT], 0.3, 1e-12);
  // Restarting the multistep history costs a fourth-order start error.
  EXPECT_NEAR(cont.back()[Column::kZ], launch.back()[Column::kZ], 1e-7);
  EXPECT_NEAR(cont.back()[Column::kTheta], launch.back()[Column::kTheta], 1e-7);
  EXPECT_NEAR(cont.back()[Column::kX], launch.back()[Column::kX], 1e-7);
}

// THRUST = 3: thrust starts when the lanyard length reaches Z_L, plus t_D,
// within one integration step.
TEST(StagedReleaseTest, LanyardThrustStartsAtTheLanyardLengthPlusDelay) {
  RunConfig c = TwoThousandPoundStore();
  c.thrust.mode = ThrustMode::kLanyardThenTime;
  c.thrust.poly1_lb = {5000.0, 0, 0, 0, 0, 0};
  c.thrust.lanyard_length_ft = 1.0;
  c.thrust.delay_s = 0.05;
  // Both attachment points at the same place at carriage: Z_L,C is the store
  // point's fall, 0.5 g t^2 until thrust starts.
  c.lanyard.store_point_B_ft = {2.0, 0.0, -0.8};
  c.lanyard.aircraft_point_B_ft = {2.0, 0.0, -0.8};
  c.integration.record_every_step = true;
  const auto points = RunAll(c, ZeroAero{});
  const double t_expected = std::sqrt(2.0 * 1.0 / kGravity_fps2) + 0.05;
  double t_on = -1.0;
  for (const auto& p : points) {
    if (p[Column::kFT] > 0.0) {
      t_on = p[Column::kT];
      break;
    }
  }
  ASSERT_GT(t_on, 0.0);
  EXPECT_GE(t_on, t_expected - 1e-12);
  EXPECT_LE(t_on, t_expected + c.integration.dt_s + 1e-12);
}

}  // namespace
}  // namespace storesep::core
