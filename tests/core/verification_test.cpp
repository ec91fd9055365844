// Vol. II Section 3.8 verification cases (DESIGN.md section 8) through the whole
// integrator: free fall, ejector-augmented gravity release, rapidly divergent
// and short-period pitch motions, torque-free asymmetric body, mirror image.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include <fmt/core.h>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "support/configs.hpp"
#include "support/test_sources.hpp"
#include "support/run.hpp"
#include "support/vector_sink.hpp"

namespace storesep::core {
namespace {

using storesep::testing::PrescribedPitchAero;
using storesep::testing::TwoThousandPoundStore;
using storesep::testing::RunAll;
using storesep::testing::VectorSink;
using storesep::testing::ZeroAero;


// Free fall (Fig. 16): constant acceleration W'/m in inertial axes, which the
// fourth-order schemes integrate exactly; the tolerance is round-off growth over
// 1,000 steps of positions of order 10 ft.
TEST(VerificationTest, FreeFallMatchesExactSolutionAtAnyDiveAndBank) {
  for (const auto& [dive, bank] : {std::pair{0.0, 0.0}, {30.0, 0.0}, {-20.0, 45.0}, {60.0, -70.0}}) {
    RunConfig c = TwoThousandPoundStore();
    c.flight.dive_deg = dive;
    c.flight.bank_deg = bank;
    c.carriage.incidence_pitch_deg = 2.0;  // attitude must stay exactly constant
    c.integration.record_every_step = true;
    const auto points = RunAll(c, ZeroAero{});
    ASSERT_GT(points.size(), 900u);
    const double g = kGravity_fps2, gm = DegToRad(dive), ph = DegToRad(bank);
    const Vec3 a(g * std::sin(gm), g * std::cos(gm) * std::sin(ph), g * std::cos(gm) * std::cos(ph));
    double max_pos = 0.0, max_att = 0.0;
    for (const auto& p : points) {
      const double t = p[Column::kT];
      const Vec3 exact = 0.5 * a * t * t;
      max_pos = std::max(max_pos, (Vec3(p[Column::kX], p[Column::kY], p[Column::kZ]) - exact)
                                      .cwiseAbs().maxCoeff());
      max_att = std::max({max_att, std::abs(p[Column::kTheta] - 2.0), std::abs(p[Column::kPsi]),
                          std::abs(p[Column::kPhi])});
    }
    EXPECT_LT(max_pos, 1e-9) << "dive " << dive << " bank " << bank;
    RecordProperty(fmt::format("free_fall_dive{}_bank{}", dive, bank),
                   fmt::format("{:.2e} ft, {:.2e} deg", max_pos, max_att));
    EXPECT_LT(max_att, 1e-9) << "dive " << dive << " bank " << bank;
    EXPECT_NEAR(points.back()[Column::kT], 1.0, 1e-12);
  }
}

// Ejector-augmented gravity release (Fig. 16a): both pistons at the cg (no
// moment), constant force, cutoff by time between integration points. After
// cutoff the motion is free fall from the cutoff state. Section 3.8: the step
// in acceleration changes the integrated velocity by at most half an
// integration step's worth of the step, dv <= 0.5 dt Da, and the position by
// that velocity error carried forward.
struct EjectorCase {
  double dt;
  double dv;  // velocity error at 1 s
  double dz;  // displacement error at 1 s
};

EjectorCase EjectorRelease(double dt, Sampling sampling, bool locate_events) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = dt;
  c.integration.sampling = sampling;
  c.integration.locate_events = locate_events;
  c.ejector.mode = EjectMode::kTime;
  c.ejector.x_fe_ft = c.store.x_cg_ft;  // X_E1 = 0
  c.ejector.dx_ae_ft = 0.0;             // X_E2 = 0
  c.ejector.forward.poly1_lb = {6000.0, 0, 0, 0, 0, 0};
  c.ejector.aft.poly1_lb = {6000.0, 0, 0, 0, 0, 0};
  // Cutoff at the same phase (0.3) within an integration step on every grid.
  const double tc = 0.05 + 0.3 * dt;
  c.ejector.forward.cutoff = c.ejector.aft.cutoff = tc;
  const auto points = RunAll(c, ZeroAero{});
  const double m = 2000.0 / kGravity_fps2, g = kGravity_fps2, aE = 12000.0 / m;
  const double zc = 0.5 * (g + aE) * tc * tc, vc = (g + aE) * tc;
  const double t = points.back()[Column::kT];
  const double z_exact = zc + vc * (t - tc) + 0.5 * g * (t - tc) * (t - tc);
  const double w_exact = vc + g * (t - tc);
  return {dt, std::abs(points.back()[Column::kW] - w_exact),
          std::abs(points.back()[Column::kZ] - z_exact)};
}

TEST(VerificationTest, EjectorReleaseWithinHalfStepErrorAndFirstOrderInDt) {
  // The report's scheme (integration.locate_events = false): the cut-off is
  // latched at the next integration point.
  const double m = 2000.0 / kGravity_fps2, aE = 12000.0 / m;
  for (Sampling s : {Sampling::kDataCycle, Sampling::kContinuous}) {
    const EjectorCase a = EjectorRelease(0.002, s, false), b = EjectorRelease(0.001, s, false),
                      c = EjectorRelease(0.0005, s, false);
    for (const EjectorCase& e : {a, b, c}) {
      const double dv_bound = 0.5 * e.dt * aE;
      EXPECT_LE(e.dv, dv_bound) << "dt " << e.dt;
      EXPECT_LE(e.dz, dv_bound * 1.0) << "dt " << e.dt;
    }
    // The error shrinks in proportion to dt: ratios near 2 per halving. The
    // phase of the cutoff within a step differs between grids, so accept 1.4-2.9.
    EXPECT_GT(a.dz / b.dz, 1.4);
    EXPECT_LT(a.dz / b.dz, 2.9);
    EXPECT_GT(b.dz / c.dz, 1.4);
    EXPECT_LT(b.dz / c.dz, 2.9);
    RecordProperty(s == Sampling::kContinuous ? "ejector_continuous" : "ejector_datacycle",
                   fmt::format("dz {:.3e} {:.3e} {:.3e} ft, dv {:.3e} {:.3e} {:.3e} ft/s (dt 2, 1, "
                               "0.5 ms; half-step bound on dv {:.3e})",
                               a.dz, b.dz, c.dz, a.dv, b.dv, c.dv, 0.5 * a.dt * aE));
  }
}

// The same release with the cut-off located inside its step (the default):
// exact to round-off in velocity and position. The motion is a quadratic in t
// on either side of the cut-off, which the Runge-Kutta part steps and the
// fourth-order Adams-Moulton steps integrate exactly, provided the derivative
// history after the event lies on the post-event branch (rebuilt backwards
// from the event; the constant shift of the history it replaced left the
// velocity's kink in it: dz 3.2e-6, 8.0e-7, 2.0e-7 ft at dt 2, 1, 0.5 ms,
// second order).
TEST(VerificationTest, EjectorReleaseWithALocatedCutOffIsExactToRoundOff) {
  for (Sampling s : {Sampling::kDataCycle, Sampling::kContinuous}) {
    std::string measured;
    for (const double dt : {0.002, 0.001, 0.0005}) {
      const EjectorCase e = EjectorRelease(dt, s, true);
      // Round-off: about a thousand steps of eps on z ~ 16 ft and w ~ 35 ft/s.
      EXPECT_LT(e.dv, 1e-10) << "dt " << e.dt;
      EXPECT_LT(e.dz, 1e-10) << "dt " << e.dt;
      measured += fmt::format("dt {}: dz {:.1e} ft, dv {:.1e} ft/s; ", dt, e.dz, e.dv);
    }
    RecordProperty(s == Sampling::kContinuous ? "located_continuous" : "located_datacycle",
                   measured);
  }
}

// Pitch-only motions with a moment prescribed from the state (Section 3.8):
// rapidly divergent, 30 deg in 0.1 s, and a short-period sinusoid of 15 deg
// amplitude and 0.3 s period. Typical data scatter (0.005 in Cm) moves these by
// more than 0.1 deg; the integration error must be ten times smaller: 0.01 deg.
struct PitchCase {
  double max_error_deg;
  double final_error_deg;
};

PitchCase Divergent(double dt, Sampling sampling) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = dt;
  c.integration.sampling = sampling;
  c.integration.record_every_step = true;
  c.termination.t_final_s = 0.1;
  const double lambda = 40.0;                                         // 1/s
  const double delta = DegToRad(30.0) / (std::cosh(lambda * 0.1) - 1.0);  // 30 deg in 0.1 s
  const PrescribedPitchAero aero(360.0, 2.182, 1.667, lambda * lambda, -delta);
  PitchCase r{0.0, 0.0};
  for (const auto& p : RunAll(c, aero)) {
    const double exact = RadToDeg(delta * (std::cosh(lambda * p[Column::kT]) - 1.0));
    r.final_error_deg = std::abs(p[Column::kTheta] - exact);
    r.max_error_deg = std::max(r.max_error_deg, r.final_error_deg);
  }
  return r;
}

PitchCase Sinusoid(double dt, Sampling sampling) {
  RunConfig c = TwoThousandPoundStore();
  c.integration.dt_s = dt;
  c.integration.sampling = sampling;
  c.integration.record_every_step = true;
  const double w = 2.0 * std::numbers::pi / 0.3, A = 15.0;  // rad/s, deg
  c.initial.q_degps = A * w;
  const PrescribedPitchAero aero(360.0, 2.182, 1.667, -w * w, 0.0);
  PitchCase r{0.0, 0.0};
  for (const auto& p : RunAll(c, aero)) {
    const double exact = A * std::sin(w * p[Column::kT]);
    r.final_error_deg = std::abs(p[Column::kTheta] - exact);
    r.max_error_deg = std::max(r.max_error_deg, r.final_error_deg);
  }
  return r;
}

TEST(VerificationTest, RapidlyDivergentAndShortPeriodMotionsWithinATenthOfScatter) {
  for (Sampling s : {Sampling::kDataCycle, Sampling::kContinuous}) {
    const PitchCase div = Divergent(0.001, s);
    const PitchCase sin = Sinusoid(0.001, s);
    EXPECT_LT(div.max_error_deg, 0.01) << "divergent, sampling " << static_cast<int>(s);
    EXPECT_LT(sin.max_error_deg, 0.01) << "sinusoid, sampling " << static_cast<int>(s);
    RecordProperty(s == Sampling::kContinuous ? "pitch_err_continuous" : "pitch_err_datacycle",
                   fmt::format("divergent {:.3e} deg, sinusoid {:.3e} deg", div.max_error_deg,
                               sin.max_error_deg));
  }
}

// Observed order of accuracy with the source sampled at every evaluation: the
// RK4-started ABM4 scheme is fourth order. Errors at 1 s of the sinusoid for
// dt = 4, 2, 1 ms.
TEST(VerificationTest, ContinuousSamplingIsFourthOrder) {
  const double e4 = Sinusoid(0.004, Sampling::kContinuous).max_error_deg;
  const double e2 = Sinusoid(0.002, Sampling::kContinuous).max_error_deg;
  const double e1 = Sinusoid(0.001, Sampling::kContinuous).max_error_deg;
  const double order_a = std::log2(e4 / e2), order_b = std::log2(e2 / e1);
  EXPECT_NEAR(order_a, 4.0, 0.4) << e4 << " " << e2;
  EXPECT_NEAR(order_b, 4.0, 0.4) << e2 << " " << e1;
  RecordProperty("order", fmt::format("{:.3f} {:.3f} (errors {:.3e} {:.3e} {:.3e} deg)", order_a,
                                      order_b, e4, e2, e1));
}

// Torque-free asymmetric body: with no aerodynamic moments the angular momentum
// in inertial axes and the rotational kinetic energy are conserved, and the
// integrated direction-cosine matrix stays orthonormal.
TEST(VerificationTest, TorqueFreeAsymmetricBodyConservesMomentumAndEnergy) {
  RunConfig c = TwoThousandPoundStore();
  c.store.ixx_slugft2 = 20.0;
  c.store.iyy_slugft2 = 300.0;
  c.store.izz_slugft2 = 360.0;
  c.store.ixy_slugft2 = 4.0;
  c.store.ixz_slugft2 = -6.0;
  c.store.iyz_slugft2 = 10.0;
  c.initial.p_degps = 180.0;
  c.initial.q_degps = 45.0;
  c.initial.r_degps = -30.0;
  const ZeroAero aero;
  Simulation sim(c, aero);
  const TrajectoryModel& model = sim.model();
  auto momentum = [&](const StateVector& P) {
    const Mat3 R_BI = Eigen::Map<const Mat3>(P.data() + state::kTobody);
    return Vec3(R_BI.transpose() * (model.inertia() * P.segment<3>(state::kP)));
  };
  auto energy = [&](const StateVector& P) {
    const Vec3 w = P.segment<3>(state::kP);
    return 0.5 * w.dot(model.inertia() * w);
  };
  const Vec3 H0 = momentum(sim.P());
  const double T0 = energy(sim.P());
  double max_dH = 0.0, max_dT = 0.0, max_orth = 0.0;
  while (sim.t() < 1.0 - 1e-9) {
    ASSERT_TRUE(sim.Step());
    max_dH = std::max(max_dH, (momentum(sim.P()) - H0).norm() / H0.norm());
    max_dT = std::max(max_dT, std::abs(energy(sim.P()) - T0) / T0);
    const Mat3 R = Eigen::Map<const Mat3>(sim.P().data() + state::kTobody);
    max_orth = std::max(max_orth, (R * R.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(max_dH, 1e-8);
  EXPECT_LT(max_dT, 1e-8);
  EXPECT_LT(max_orth, 1e-10);
  RecordProperty("torque_free", fmt::format("dH/H {:.2e}, dT/T {:.2e}, orthonormality {:.2e}",
                                            max_dH, max_dT, max_orth));
}

// Mirror image (Section 3.8): mirroring the inputs about the aircraft's plane
// of symmetry (Y, yaw, roll, side force, sidewash, lateral products of inertia)
// mirrors the trajectory to round-off.
TEST(VerificationTest, MirroredInputsGiveTheMirroredTrajectory) {
  RunConfig c = TwoThousandPoundStore();
  c.flight.bank_deg = 20.0;
  c.flight.aircraft_alpha_deg = 3.0;
  c.flight.aircraft_beta_deg = 2.0;
  c.carriage.incidence_yaw_deg = 1.5;
  c.carriage.incidence_roll_deg = 10.0;
  c.store.ixy_slugft2 = 3.0;
  c.store.iyz_slugft2 = -2.0;
  c.store.ixz_slugft2 = 5.0;
  c.store.clp_per_rad = -4.0;
  c.store.cmq_per_rad = -40.0;
  c.store.cnr_per_rad = -40.0;
  c.initial.v_fps = 3.0;
  c.initial.p_degps = 20.0;
  c.initial.r_degps = -5.0;
  c.ejector.mode = EjectMode::kStroke;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.omega_m_deg = 15.0;
  c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
  ClosedFormAeroConfig a;
  a.axial0 = 0.3;
  a.normal_alpha_per_rad = 6.0;
  a.pitch_alpha_per_rad = -2.5;
  a.side_beta_per_rad = -6.0;
  a.yaw_beta_per_rad = 2.5;
  a.roll_beta_per_rad = -0.2;
  a.side0 = 0.05;
  a.yaw0 = -0.02;
  a.roll0 = 0.01;
  a.dalpha_carriage_deg = 4.0;
  a.dbeta_carriage_deg = 2.0;
  a.dpitch_carriage = 0.3;
  a.dyaw_carriage = -0.1;
  a.decay_length_ft = 2.0;

  c.aero.closed_form = a;
  const RunConfig m = storesep::testing::Mirrored(c);
  const ClosedFormAeroConfig am = m.aero.closed_form;

  const auto p = RunAll(c, ClosedFormAero(a));
  const auto q = RunAll(m, ClosedFormAero(am));
  ASSERT_EQ(p.size(), q.size());
  const std::vector<Column> odd = {Column::kY, Column::kPsi, Column::kPhi, Column::kV,
                                   Column::kP, Column::kR, Column::kBeta, Column::kCY,
                                   Column::kCl, Column::kCn};
  const std::vector<Column> even = {Column::kX, Column::kZ, Column::kTheta, Column::kU,
                                    Column::kW, Column::kQ, Column::kAlpha, Column::kCN,
                                    Column::kCA, Column::kCm};
  double worst = 0.0, scale = 0.0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (Column col : odd) worst = std::max(worst, std::abs(p[i][col] + q[i][col]));
    for (Column col : even) worst = std::max(worst, std::abs(p[i][col] - q[i][col]));
    scale = std::max({scale, std::abs(p[i][Column::kPhi]), std::abs(p[i][Column::kP])});
  }
  // Round-off relative to the largest mirrored quantity over 1,000 steps.
  EXPECT_LT(worst, 1e-10 * scale) << "scale " << scale;
  RecordProperty("mirror", fmt::format("worst {:.2e} of scale {:.3g}", worst, scale));
  // The case is genuinely asymmetric: lateral motion is not zero.
  EXPECT_GT(std::abs(p.back()[Column::kY]), 0.1);
}

}  // namespace
}  // namespace storesep::core
