#include "storesep/core/model.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>

#include "storesep/core/staged_release.hpp"
#include "storesep/core/units.hpp"

namespace storesep::core {

namespace {

Vec3 ToVec3(const std::array<double, 3>& a) { return Vec3(a[0], a[1], a[2]); }

/// sin(x) / x - 1 from x and sin x, with its series near 0 (no 0/0).
double SincMinusOne(double x, double sin_x) {
  return std::abs(x) < 1e-4 ? -x * x / 6.0 * (1.0 - x * x / 20.0) : sin_x / x - 1.0;
}
/// (1 - cos x) / x from x and cos x.
double OneMinusCosOverX(double x, double cos_x) {
  return std::abs(x) < 1e-4 ? x / 2.0 * (1.0 - x * x / 12.0) : (1.0 - cos_x) / x;
}


}  // namespace

TrajectoryModel::TrajectoryModel(const RunConfig& config, ModuleOverrides overrides)
    : config_(config), overrides_(std::move(overrides)) {
  const std::vector<std::string> problems = ValidateRunConfig(config);
  if (!problems.empty()) {
    std::string all;
    for (const auto& p : problems) all += (all.empty() ? "" : "; ") + p;
    throw std::invalid_argument("invalid run configuration: " + all);
  }
  const StoreConfig& s = config.store;
  const FlightConfig& f = config.flight;

  // Conditions at simulated altitude and weight components (App. A-3).
  free_stream_ = StandardAtmosphere(f.altitude_ft, f.mach);
  t0_ = config.initial.t_s;
  mass_ = s.weight_lb / kGravity_fps2;
  const double gamma = DegToRad(f.dive_deg);
  const double bank = DegToRad(f.bank_deg);
  W_I_ = s.weight_lb * Vec3(std::sin(gamma), std::cos(gamma) * std::sin(bank),
                            std::cos(gamma) * std::cos(bank));

  // Accelerated flight (App. A, Fig. 10): a_Z,p = (1 - N_Z) 32.174 and
  // q_p = -a_Z,p / U_A; the effective arm R_p = a_Z,p / q_p^2 = -U_A / q_p is
  // used through the closed forms of AircraftDisplacement below.
  a_zp_ = (1.0 - f.load_factor) * kGravity_fps2;
  q_p_ = -a_zp_ / free_stream_.U_fps;

  // Inertia matrix with the products entered negatively (App. A).
  inertia_ << s.ixx_slugft2, -s.ixy_slugft2, -s.ixz_slugft2,  //
      -s.ixy_slugft2, s.iyy_slugft2, -s.iyz_slugft2,          //
      -s.ixz_slugft2, -s.iyz_slugft2, s.izz_slugft2;
  inertia_inv_ = inertia_.inverse();
  // Moment-reference offsets in reference lengths (App. E, ComputeLoads).
  moment_shift_m_ = s.dx_m_cg_ft / s.l1_ft;
  moment_shift_n_ = s.dx_n_cg_ft / s.l2_ft;

  // Carriage attitude. The report builds TOBODY_o from the rig's pitch-yaw-roll
  // and the sting prebend (App. A-3); without a rig the store's attitude to the
  // flight path at carriage is the aircraft's angle of attack and sideslip plus
  // the store's incidence angles: nu = alpha + I_P, eta = I_Y - beta, omega = I_R.
  nu0_ = DegToRad(f.aircraft_alpha_deg + config.carriage.incidence_pitch_deg);
  eta0_ = DegToRad(config.carriage.incidence_yaw_deg - f.aircraft_beta_deg);
  const double omega0 = DegToRad(config.carriage.incidence_roll_deg);
  R_BC_ = Tme(nu0_, eta0_, omega0, Sequence::kPitchYawRoll);
  // Postlaunch (POST != 0): the attitude given to the inertial axes (App. A-3).
  const InitialConfig& ic = config.initial;
  R_BI0_ = ic.postlaunch ? Tme(DegToRad(ic.nu_deg), DegToRad(ic.eta_deg), DegToRad(ic.omega_deg),
                               Sequence::kPitchYawRoll)
                         : R_BC_;

  // Pylon axes: X_P along the store axis at release, Y_P parallel to the X_F-Y_F
  // plane, fixed to the aircraft: TME(nu_o, eta_o, 0, 1) from the flight axes
  // (App. G Section C writes TME(nu_o + theta_p, eta_o, 0, 1) from the
  // inertial axes, which is this times the flight axes' pitch theta_p).
  R_PF_ = Tme(nu0_, eta0_, 0.0, Sequence::kPitchYawRoll);
  R_AF_ = Tme(DegToRad(f.aircraft_alpha_deg), DegToRad(-f.aircraft_beta_deg), 0.0,
              Sequence::kPitchYawRoll);
  // Earth axes: X level, Z down. The inertial axes are the earth axes pitched
  // down by the dive angle and rolled by the bank angle, which is what puts the
  // weight into (Wt sin gamma, Wt cos gamma sin phi, Wt cos gamma cos phi).
  R_EI_ = Tme(0.0, -gamma, bank, Sequence::kEuler).transpose();

  // Ejector piston arms, positive forward of the cg (App. G Section A).
  const EjectorConfig& e = config.ejector;
  x_e1_ft_ = s.x_cg_ft - e.x_fe_ft;
  x_e2_ft_ = x_e1_ft_ - e.dx_ae_ft;
  ejector_roll_ = omega0 + DegToRad(e.omega_m_deg);
  sin_ejector_roll_ = std::sin(ejector_roll_);
  cos_ejector_roll_ = std::cos(ejector_roll_);
  sin_omega_m_ = std::sin(DegToRad(e.omega_m_deg));
  cos_omega_m_ = std::cos(DegToRad(e.omega_m_deg));
  // The rack's line and the contact points at carriage, where R_BP = R_BC R_PF^T.
  const Mat3 R_PB0 = R_PF_ * R_BC_.transpose();
  ejector_line_P_ = R_PB0 * Vec3(0.0, -sin_omega_m_, cos_omega_m_);
  piston1_P0_ = R_PB0 * Vec3(x_e1_ft_, 0.0, 0.0);
  piston2_P0_ = R_PB0 * Vec3(x_e2_ft_, 0.0, 0.0);

  lanyard_store_B_ = ToVec3(config.lanyard.store_point_B_ft);
  lanyard_aircraft_F_ = R_BC_.transpose() * ToVec3(config.lanyard.aircraft_point_B_ft);
  nose_B_ = Vec3(s.x_cg_ft, 0.0, 0.0);
  tail_B_ = Vec3(s.x_cg_ft - s.length_ft, 0.0, 0.0);
  r_o_B_ = config.staging.motion == MotionOption::kEjectorPlane
               ? Vec3::Zero()  // ejector plane: motion about the cg (Fig. I-3c)
               : ToVec3(config.staging.center_to_cg_ft);
}

StateVector TrajectoryModel::InitialState() const {
  const InitialConfig& ic = config_.initial;
  StateVector P = StateVector::Zero();
  P(state::kU) = ic.u_fps;
  P(state::kV) = ic.v_fps;
  P(state::kW) = ic.w_fps;
  P.segment<3>(state::kP) = Vec3(DegToRad(ic.p_degps), DegToRad(ic.q_degps), DegToRad(ic.r_degps));
  if (ic.postlaunch) {
    P.segment<3>(state::kXI) = Vec3(ic.x_ft, ic.y_ft, ic.z_ft);
  } else {
    // A launch trajectory leaves with the aircraft's pitch rate (App. A-3,
    // initial store angular rates for accelerated flight).
    P.segment<3>(state::kP) += R_BI0_ * Vec3(0.0, q_p_, 0.0);
  }
  Eigen::Map<Mat3>(P.data() + state::kTobody) = R_BI0_;
  // Hook velocity (P19-P21): v_o = v - w x r_o (Vol. I App. C).
  P.segment<3>(state::kUHook) =
      P.segment<3>(state::kU) - P.segment<3>(state::kP).cross(r_o_B_);
  return P;
}

ModuleFlags TrajectoryModel::InitialFlags() const {
  ModuleFlags f;
  const MotionOption m = config_.staging.motion;
  // Rails with rotation start in the translate-only phase (MOTION table: their
  // initial release criterion X_P,1 lets them rotate).
  f.motion = (m == MotionOption::kRailPitch || m == MotionOption::kRailYaw ||
              m == MotionOption::kRailPitchYaw)
                 ? MotionOption::kRailTranslate
                 : m;
  return f;
}

Kinematics TrajectoryModel::Convert(double t, const StateVector& P) const {
  Kinematics k;
  Convert(t, P, &k);
  return k;
}

void TrajectoryModel::Convert(double t, const StateVector& P, Kinematics* out) const {
  Kinematics& k = *out;
  // Pick up integration results (App. C).
  k.v_cg_B = P.segment<3>(state::kU);
  k.p_cg_I = P.segment<3>(state::kXI);
  k.w_IB_B = P.segment<3>(state::kP);
  k.R_BI = Eigen::Map<const Mat3>(P.data() + state::kTobody);

  k.v_cg_I = k.R_BI.transpose() * k.v_cg_B;
  k.W_B = k.R_BI * W_I_;
  // Total velocity relative to the air: the inertial axes move at U_A along the
  // initial flight path through still air (App. C, total velocity components).
  k.v_air_B = k.R_BI * Vec3(free_stream_.U_fps, 0.0, 0.0) + k.v_cg_B;
  k.U_R = k.v_air_B.norm();
  k.q_A = 0.5 * free_stream_.rho_slugft3 * k.U_R * k.U_R;

  // Store relative to the aircraft (App. J): the flight-axis origin flies a
  // circle of radius U_A / q_p at U_A while the inertial origin goes straight
  // on at U_A, so relative to the inertial origin it has moved
  // (U_A t (sin theta_p / theta_p - 1), 0, -U_A t (1 - cos theta_p) / theta_p);
  // X_C = X_I + R_p sin theta_p + U_A t and Z_C = Z_I - R_p (1 - cos theta_p)
  // with R_p = -U_A / q_p, written without the 0/0 of unaccelerated flight.
  k.theta_p = q_p_ * t;
  if (q_p_ == 0.0) {
    // Unaccelerated flight: the flight axes are the inertial axes (no trigonometry).
    k.p_cg_NF = k.p_cg_I;
    k.R_BF = k.R_BI;
    k.p_cg_F = k.p_cg_I;
  } else {
    const double Ut = free_stream_.U_fps * t;
    const double s = std::sin(k.theta_p), c = std::cos(k.theta_p);
    const Vec3 aircraft_I(Ut * SincMinusOne(k.theta_p, s), 0.0,
                          -Ut * OneMinusCosOverX(k.theta_p, c));
    k.p_cg_NF = k.p_cg_I - aircraft_I;
    // Flight axes pitched by theta_p from the inertial axes: [AA]' = TME(0, theta_p, 0, 2).
    Mat3 R_FI;
    R_FI << c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c;
    k.R_BF = k.R_BI * R_FI.transpose();
    k.p_cg_F = R_FI * k.p_cg_NF;
  }
}

double TrajectoryModel::LanyardLength(const Kinematics& k) const {
  // The aircraft point moves with the flight-axis origin (the report does not
  // rotate it with theta_p either).
  const Vec3 store_point_NF = k.p_cg_NF + k.R_BI.transpose() * lanyard_store_B_;
  return (store_point_NF - lanyard_aircraft_F_).norm();
}

AeroQuery TrajectoryModel::Query(double t, const Kinematics& k) const {
  AeroQuery q;
  q.t_s = t;
  q.mach = free_stream_.mach;
  q.q_psf = k.q_A;
  q.U_R_fps = k.U_R;
  q.alpha_rad = k.alpha();
  q.beta_rad = k.beta();
  q.w_B_radps = k.w_IB_B;
  q.p_cg_P_ft = p_cg_P(k);
  q.p_cg_F_ft = k.p_cg_F;
  q.R_BP = R_BP(k);
  q.R_BF = k.R_BF;
  q.R_BI = k.R_BI;
  q.v_cg_I_fps = k.v_cg_I;
  q.U_A_fps = free_stream_.U_fps;
  return q;
}

std::pair<double, double> TrajectoryModel::EjectorStrokes(const Kinematics& k) const {
  // The store's X axis in pylon axes, BPYLON's first row: R_BP(0, :)^T = R_PF R_BF(0, :)^T.
  const Vec3 x_B_P = R_PF_ * k.R_BF.row(0).transpose();
  if (config_.ejector.direction == EjectorDirection::kCarriage) {
    // The contact point's travel along the rack's line: d_P . (p_cg_P +
    // R_BP^T (X_E, 0, 0) - p_E,0), with R_BP^T (X_E, 0, 0) = X_E R_BP(0, :)^T.
    const Vec3 p = p_cg_P(k);
    return {ejector_line_P_.dot(p + x_e1_ft_ * x_B_P - piston1_P0_),
            ejector_line_P_.dot(p + x_e2_ft_ * x_B_P - piston2_P0_)};
  }
  // App. G Section C: the piston displacement along the ejector line, with
  // Delta theta, Delta psi the store's Euler pitch and yaw relative to the
  // pylon axes and Z_I - R_p (1 - cos theta_p) = Z_C.
  // sin(Delta theta) = -BPYLON(1,3); sin(Delta psi) from atan2's arguments.
  const double sin_dtheta = std::clamp(-x_B_P.z(), -1.0, 1.0);
  // A unit vector's components: no overflow for hypot to guard against.
  const double h = std::sqrt(x_B_P.x() * x_B_P.x() + x_B_P.y() * x_B_P.y());
  const double sin_dpsi = h > 0.0 ? x_B_P.y() / h : 0.0;
  const double c = cos_ejector_roll_, sn = sin_ejector_roll_;
  const double Z = k.p_cg_NF.z(), Y = k.p_cg_I.y();
  return {(Z - x_e1_ft_ * sin_dtheta) * c - (Y + x_e1_ft_ * sin_dpsi) * sn,
          (Z - x_e2_ft_ * sin_dtheta) * c - (Y + x_e2_ft_ * sin_dpsi) * sn};
}

bool TrajectoryModel::EjectorActive(int piston, double t, double stroke,
                                    const ModuleFlags& flags) const {
  const EjectorConfig& e = config_.ejector;
  const EjectorPiston& p = piston == 1 ? e.forward : e.aft;
  const bool cut = piston == 1 ? flags.ejector1_cut : flags.ejector2_cut;
  switch (e.mode) {
    case EjectMode::kNone: return false;
    case EjectMode::kTime: return (flags.hold_switches ? flags.hold_t_s : t) < p.cutoff;
    case EjectMode::kStroke:
    case EjectMode::kTimeForceStrokeCutoff: return !cut && (flags.hold_switches || stroke < p.cutoff);
  }
  return false;
}

Loads TrajectoryModel::ComputeLoads(double t, const Kinematics& k, const Coefficients& Cx,
                                    const ModuleFlags& flags) const {
  const StoreConfig& s = config_.store;
  Loads L;
  const double p = k.w_IB_B.x(), q = k.w_IB_B.y(), r = k.w_IB_B.z();
  const ModuleContext context{t, &k, &Cx, &flags};

  // Offset coefficients (App. D): constants plus the ramp axial force, which
  // starts after t_COF and is held at (C_A,o)_max.
  Coefficients offsets;
  if (overrides_.offsets) {
    offsets = overrides_.offsets->Offsets(context);
  } else {
    const OffsetConfig& o = config_.offsets;
    offsets = {o.normal, o.side, o.axial, o.roll, o.pitch, o.yaw};
    if (o.axial_ramp_per_s != 0.0 && t >= o.axial_ramp_delay_s) {
      offsets.CA = o.axial_ramp_per_s * (t - o.axial_ramp_delay_s) + o.axial;
      if (o.axial_max) {
        offsets.CA = o.axial_ramp_per_s > 0.0 ? std::min(offsets.CA, *o.axial_max)
                                              : std::max(offsets.CA, *o.axial_max);
      }
    }
  }

  // Total coefficients (App. E). The moment-reference offsets Delta X_m,cg and
  // Delta X_n,cg move the pitching and yawing moments from the cg to the
  // moment reference centers, as the App. B reduction does through X_m,t and
  // X_n,t: C_m,ref = C_m,cg - (Delta X_m,cg / l_1) C_N, C_n,ref = C_n,cg -
  // (Delta X_n,cg / l_2) C_Y.
  const double damping = 1.0 / (2.0 * k.U_R);
  L.total.CN = Cx.CN + offsets.CN;
  L.total.CY = Cx.CY + offsets.CY;
  L.total.CA = Cx.CA + offsets.CA;
  L.total.Cl = Cx.Cl + offsets.Cl + s.clp_per_rad * p * s.l3_ft * damping;
  L.total.Cm = Cx.Cm - moment_shift_m_ * Cx.CN + offsets.Cm +
               s.cmq_per_rad * q * s.l1_ft * damping;
  L.total.Cn = Cx.Cn - moment_shift_n_ * Cx.CY + offsets.Cn +
               s.cnr_per_rad * r * s.l2_ft * damping;

  // Thrust (App. F): longitudinal force only, moments from jet damping.
  ThrustOutput thrust;
  bool thrusting = true;  // whether thrust adds to the forces and moments
  if (overrides_.thrust) {
    thrust = overrides_.thrust->Thrust(context);
    L.F_TX_lb = thrust.F_B.x();
  } else {
    const ThrustConfig& th = config_.thrust;
    // The time the switches are taken at (held on their side while an
    // integrator steps up to an event, ModuleFlags::hold_switches).
    const double t_switch = flags.hold_switches ? flags.hold_t_s : t;
    std::optional<double> t_t;  // time from thrust initiation
    std::optional<double> t_t_switch;
    switch (th.mode) {
      case ThrustMode::kNone: break;
      case ThrustMode::kNoDelay: t_t = t, t_t_switch = t_switch; break;
      case ThrustMode::kTimeDelay:
        if (t_switch >= th.delay_s) t_t = t - th.delay_s, t_t_switch = t_switch - th.delay_s;
        break;
      case ThrustMode::kLanyardThenTime:
        if (flags.lanyard_pull_s && t_switch >= *flags.lanyard_pull_s + th.delay_s) {
          t_t = t - *flags.lanyard_pull_s - th.delay_s;
          t_t_switch = t_switch - *flags.lanyard_pull_s - th.delay_s;
        }
        break;
    }
    thrusting = t_t.has_value();
    if (thrusting) {
      const bool second = th.breakpoint_s && *t_t_switch >= *th.breakpoint_s;
      L.F_TX_lb = EvaluatePoly5(second ? th.poly2_lb : th.poly1_lb, *t_t);
      thrust.F_B = Vec3(L.F_TX_lb, 0.0, 0.0);
      thrust.M_B = Vec3(th.jet_damping_roll_fts * p, th.jet_damping_pitch_fts * q,
                        th.jet_damping_yaw_fts * r) * L.F_TX_lb;
    }
  }

  // Ejectors (App. G).
  EjectorOutput ejector;
  bool ejecting = false;  // whether the ejectors add to the forces and moments
  const EjectorConfig& e = config_.ejector;
  if (overrides_.ejector) {
    ejector = overrides_.ejector->Eject(context);
    ejecting = true;
  } else if (e.mode != EjectMode::kNone) {
    std::tie(L.stroke1, L.stroke2) = EjectorStrokes(k);
    // The report's equations write the stroke polynomials "(Eject <= 2)" and the
    // time polynomials "(Eject = 3)"; its EJECT table says 1 is a function of
    // time. We follow the table: forces against time for EJECT 1 and 3, against
    // stroke for EJECT 2 (docs/equations.md).
    auto piston_force = [&](int i, const EjectorPiston& piston, double stroke) {
      if (!EjectorActive(i, t, stroke, flags)) return 0.0;
      const double x = e.mode == EjectMode::kStroke ? stroke : t;
      const double x_switch = e.mode == EjectMode::kStroke || !flags.hold_switches ? x : flags.hold_t_s;
      const bool second = piston.breakpoint && x_switch >= *piston.breakpoint;
      return EvaluatePoly5(second ? piston.poly2_lb : piston.poly1_lb, x);
    };
    ejector.F_E1_lb = piston_force(1, e.forward, L.stroke1);
    ejector.F_E2_lb = piston_force(2, e.aft, L.stroke2);
    // Component resolution (App. G Section D): the line of action d_B, fixed in
    // body axes or in pylon axes; the moment of F_i d_B at (X_Ei, 0, 0) about
    // the cg is X_Ei F_i (0, -d_B,z, d_B,y).
    ejecting = ejector.F_E1_lb != 0.0 || ejector.F_E2_lb != 0.0;
    if (ejecting) {
      const double FE = ejector.F_E1_lb + ejector.F_E2_lb;
      const double ME = ejector.F_E1_lb * x_e1_ft_ + ejector.F_E2_lb * x_e2_ft_;
      const Vec3 d_B = e.direction == EjectorDirection::kCarriage
                           ? Vec3(R_BP(k) * ejector_line_P_)
                           : Vec3(0.0, -sin_omega_m_, cos_omega_m_);
      ejector.F_B = FE * d_B;
      ejector.M_B = ME * Vec3(0.0, -d_B.z(), d_B.y());
    }
  }
  L.F_E1_lb = ejector.F_E1_lb;
  L.F_E2_lb = ejector.F_E2_lb;

  // Full-scale forces and moments about the cg (App. H). Thrust and ejectors
  // add theirs only while they push: adding their zeros would change nothing.
  const double qA = k.q_A * s.ref_area_ft2;
  L.F_B = k.W_B + qA * Vec3(-L.total.CA, L.total.CY, -L.total.CN);
  L.M_B = qA * Vec3(s.l3_ft * L.total.Cl, s.l1_ft * L.total.Cm, s.l2_ft * L.total.Cn);
  if (thrusting) {
    L.F_B += thrust.F_B;
    L.M_B += thrust.M_B;
  }
  if (ejecting) {
    L.F_B += ejector.F_B;
    L.M_B += ejector.M_B;
  }
  return L;
}

void TrajectoryModel::Restrain(const Kinematics& k, MotionOption motion, Loads* L, Vec3* a_cg_B,
                               Vec3* wdot_B, Vec3* a_hook_B) const {
  RestraintInputs in;
  in.motion = motion;
  in.mass_slug = mass_;
  in.inertia = inertia_;
  in.r_o_B = r_o_B_;
  in.w_B = k.w_IB_B;
  in.F_B = L->F_B;
  in.M_B = L->M_B;
  // Hook motion from the accelerating aircraft (App. I Section B2).
  in.a_aircraft_B = k.R_BF * Vec3(0.0, 0.0, a_zp_);
  in.R_BP = R_BP(k);
  if (motion == MotionOption::kEjectorPlane) {
    // [EJ] = TME(nu_o + theta_p, eta_o, omega_m + I_R, 1), inertial to ejector,
    // and [EBODY] = [TOBODY][EJ]' (App. I Section C5C).
    const Mat3 EJ = Tme(nu0_ + k.theta_p, eta0_, ejector_roll_, Sequence::kPitchYawRoll);
    in.R_BE = k.R_BI * EJ.transpose();
  }
  const RestraintSolution s = SolveRestrainedMotion(in);
  L->R_B = s.R_B;
  L->R_M_B = s.R_M_B;
  *a_cg_B = s.a_cg_B;
  *wdot_B = s.wdot_B;
  *a_hook_B = s.a_O_B;
}

void TrajectoryModel::Derivative(double t, const StateVector& P, const Coefficients& Cx,
                                 const ModuleFlags& flags, StateVector* Pdot, Loads* loads) const {
  Derivative(t, Convert(t, P), Cx, flags, Pdot, loads);
}

void TrajectoryModel::Derivative(double t, const Kinematics& k, const Coefficients& Cx,
                                 const ModuleFlags& flags, StateVector* Pdot, Loads* loads) const {
  Loads L = ComputeLoads(t, k, Cx, flags);
  const Vec3& v = k.v_cg_B;
  const Vec3& w = k.w_IB_B;
  Vec3 a_cg, wdot, a_hook;
  if (MotionInForce(t, k, flags, &L, &a_cg, &wdot, &a_hook) == MotionOption::kFree) {
    // Unrestrained motion (App. I; Vol. I App. B-C with r_o = 0).
    // Linear: udot = F_X/m + r v - q w, vdot = F_Y/m + p w - r u, wdot = F_Z/m + q u - p v.
    Pdot->segment<3>(state::kU) = L.F_B / mass_ - w.cross(v);
    // Angular: Hdot = M - w x H with H = [I] w, then (pdot, qdot, rdot) = [I]^-1 Hdot.
    Pdot->segment<3>(state::kP) = inertia_inv_ * (L.M_B - w.cross(inertia_ * w));
    // Hook velocities P19-P21 are integrated only in staged release.
    Pdot->segment<3>(state::kUHook).setZero();
  } else {
    // Staged release (App. I Sections B-C): the cg's and the hook's inertial
    // accelerations, resolved as rates of the body-axis components
    // (udot = a_X - q w + r v, Vol. I App. C; likewise the hook velocities).
    Pdot->segment<3>(state::kU) = a_cg - w.cross(v);
    Pdot->segment<3>(state::kP) = wdot;
    const Vec3 v_hook = v - w.cross(r_o_B_);  // u_B = u - q Z_o + r Y_o, ... (Vol. I App. C)
    Pdot->segment<3>(state::kUHook) = a_hook - w.cross(v_hook);
  }
  // Inertial-axis velocities: [TOBODY]' (u, v, w).
  Pdot->segment<3>(state::kXI) = k.v_cg_I;
  // Direction-cosine derivative (App. I Section D, P10-P18): Tdot = -[w x] T,
  // e.g. Pdot10 = T(2,1) r - T(3,1) q. Column by column -w x T_j = T_j x w:
  // the same two products a term as the matrix product, without its zeros.
  Eigen::Map<Mat3> Tdot(Pdot->data() + state::kTobody);
  for (int j = 0; j < 3; ++j) Tdot.col(j) = k.R_BI.col(j).cross(w);
  if (loads) *loads = L;
}

MotionOption TrajectoryModel::MotionInForce(double t, const Kinematics& k,
                                            const ModuleFlags& flags, Loads* L, Vec3* a_cg_B,
                                            Vec3* wdot_B, Vec3* a_hook_B) const {
  // Release criteria of the MOTION table (App. I, Fig. I-3). Not while an
  // integrator steps up to an event (hold_switches): the restraint then keeps
  // the side it had, so that the part step integrates one smooth right-hand
  // side (a release at a Runge-Kutta stage would make it first order).
  const StagingConfig& st = config_.staging;
  MotionOption m = flags.motion;
  if (m == MotionOption::kFree) return m;  // released for good: no restraint to test
  if (flags.hold_switches) {
    Restrain(k, m, L, a_cg_B, wdot_B, a_hook_B);
    return m;
  }
  if (IsRail(m)) {
    const double travel = std::abs(HookDisplacement_P(k).x());  // X_P,CK
    if (travel >= st.rail_x2_ft) {
      m = MotionOption::kFree;  // the aft hook leaves the rail
    } else if (m == MotionOption::kRailTranslate && st.motion != MotionOption::kRailTranslate &&
               travel >= st.rail_x1_ft) {
      m = st.motion;  // forward hook off the rail: rotation allowed
    }
  } else if (m == MotionOption::kEjectorPlane) {
    const auto [stroke1, stroke2] = EjectorStrokes(k);
    if (!EjectorActive(1, t, stroke1, flags) && !EjectorActive(2, t, stroke2, flags)) {
      m = MotionOption::kFree;
    }
  }
  if (m == MotionOption::kFree) return m;
  Restrain(k, m, L, a_cg_B, wdot_B, a_hook_B);
  if (IsPivot(m)) {
    // Delta theta_CK = asin(-BPYLON(1,3)): the pivot lets go after the pitch
    // travel Delta theta_R, or as soon as it would have to push the store away
    // from the pylon (R_P,Z >= 0; a hook only pulls), docs/equations.md.
    const Mat3 bpylon = R_BP(k);
    const double travel = std::abs(RadToDeg(std::asin(std::clamp(-bpylon(0, 2), -1.0, 1.0))));
    const double R_PZ = (bpylon.transpose() * L->R_B).z();
    if ((st.pitch_release_deg && travel >= *st.pitch_release_deg) || R_PZ >= 0.0) {
      L->R_B.setZero();  // termination equations C6
      L->R_M_B.setZero();
      return MotionOption::kFree;
    }
  }
  return m;
}

Vec3 TrajectoryModel::HookDisplacement_P(const Kinematics& k) const {
  // Hook at p_cg - R_FB r_o in flight axes; at carriage -R_FB,carriage r_o.
  const Vec3 hook_F = k.p_cg_F - k.R_BF.transpose() * r_o_B_;
  const Vec3 carriage_F = -R_BC_.transpose() * r_o_B_;
  return R_PF_ * (hook_F - carriage_F);
}

void TrajectoryModel::Commit(double t, const StateVector& P, const Coefficients& Cx,
                             ModuleFlags* flags) const {
  if (!CanLatch(*flags)) return;  // nothing to latch
  Commit(t, Convert(t, P), Cx, flags);
}

void TrajectoryModel::Commit(double t, const Kinematics& k, const Coefficients& Cx,
                             ModuleFlags* flags) const {
  const EjectorConfig& e = config_.ejector;
  const bool stroke_cutoff = StrokeCutoffPending(*flags);
  const bool lanyard = LanyardPending(*flags);
  const MotionOption motion = flags->motion;
  if (stroke_cutoff) {
    const auto [stroke1, stroke2] = EjectorStrokes(k);
    if (stroke1 >= e.forward.cutoff) flags->ejector1_cut = true;
    if (stroke2 >= e.aft.cutoff) flags->ejector2_cut = true;
  }
  if (lanyard && LanyardLength(k) >= config_.thrust.lanyard_length_ft) flags->lanyard_pull_s = t;
  if (motion == MotionOption::kFree) return;

  // Latch the restraint the state is in (the MOTION table's release criteria,
  // then the termination equations C6: reactions zero, MOTION = 0).
  Loads L = ComputeLoads(t, k, Cx, *flags);
  Vec3 a, wdot, a_hook;
  const MotionOption now = MotionInForce(t, k, *flags, &L, &a, &wdot, &a_hook);
  if (now == motion) return;
  if (IsRail(motion) && motion == MotionOption::kRailTranslate && !flags->initial_release_s) {
    flags->initial_release_s = t;  // the forward hook left the rail (X_P,1)
  }
  flags->motion = now;
  if (now == MotionOption::kFree) flags->release_s = t;
}

bool TrajectoryModel::EventsPending(double t, const ModuleFlags& flags) const {
  // The cases of Events, each: can its function still change sign?
  if (flags.motion != MotionOption::kFree) return true;  // restraint criteria
  const EjectorConfig& e = config_.ejector;
  if (e.mode != EjectMode::kNone && !overrides_.ejector) {
    if (e.mode == EjectMode::kTime) {
      for (const EjectorPiston* p : {&e.forward, &e.aft}) {
        if (t <= p->cutoff || (p->breakpoint && t <= *p->breakpoint)) return true;
      }
    } else if (!flags.ejector1_cut || !flags.ejector2_cut) {
      return true;  // a stroke cut-off (and the stroke breakpoints before it)
    }
  }
  const ThrustConfig& th = config_.thrust;
  if (!overrides_.thrust && th.mode != ThrustMode::kNone) {
    if (th.mode == ThrustMode::kLanyardThenTime && !flags.lanyard_pull_s) return true;
    const double onset = th.mode == ThrustMode::kNoDelay      ? 0.0
                         : th.mode == ThrustMode::kTimeDelay ? th.delay_s
                                                              : *flags.lanyard_pull_s + th.delay_s;
    if (t <= onset + th.breakpoint_s.value_or(0.0)) return true;
  }
  const OffsetConfig& o = config_.offsets;
  return o.axial_ramp_per_s != 0.0 && !overrides_.offsets && t <= o.axial_ramp_delay_s;
}

void TrajectoryModel::Events(double t, const StateVector& P, const Coefficients& Cx,
                             const ModuleFlags& flags, double* g) const {
  Events(t, Convert(t, P), Cx, flags, g);
}

void TrajectoryModel::Events(double t, const Kinematics& k, const Coefficients& Cx,
                             const ModuleFlags& flags, double* g) const {
  for (int i = 0; i < kEventCount; ++i) g[i] = 1.0;
  const EjectorConfig& e = config_.ejector;
  if (e.mode != EjectMode::kNone && !overrides_.ejector) {
    const auto [stroke1, stroke2] = EjectorStrokes(k);
    const bool by_time = e.mode != EjectMode::kStroke;  // force polynomial variable
    const double x1 = by_time ? t : stroke1, x2 = by_time ? t : stroke2;
    if (e.forward.breakpoint) g[0] = x1 - *e.forward.breakpoint;
    if (e.aft.breakpoint) g[1] = x2 - *e.aft.breakpoint;
    if (e.mode == EjectMode::kTime) {
      g[2] = t - e.forward.cutoff;
      g[3] = t - e.aft.cutoff;
    } else {
      if (!flags.ejector1_cut) g[2] = stroke1 - e.forward.cutoff;
      if (!flags.ejector2_cut) g[3] = stroke2 - e.aft.cutoff;
    }
  }
  const ThrustConfig& th = config_.thrust;
  std::optional<double> onset;
  switch (th.mode) {
    case ThrustMode::kNone: break;
    case ThrustMode::kNoDelay: onset = 0.0; break;
    case ThrustMode::kTimeDelay: onset = th.delay_s; break;
    case ThrustMode::kLanyardThenTime:
      if (flags.lanyard_pull_s) {
        onset = *flags.lanyard_pull_s + th.delay_s;
      } else {
        g[4] = LanyardLength(k) - th.lanyard_length_ft;
      }
      break;
  }
  if (onset && !overrides_.thrust) {
    g[5] = t - *onset;
    if (th.breakpoint_s) g[6] = t - *onset - *th.breakpoint_s;
  }
  const OffsetConfig& o = config_.offsets;
  if (o.axial_ramp_per_s != 0.0 && !overrides_.offsets) g[7] = t - o.axial_ramp_delay_s;

  // Restraint release (App. I): the criteria Commit applies.
  const StagingConfig& st = config_.staging;
  if (IsPivot(flags.motion)) {
    const Mat3 bpylon = R_BP(k);
    if (st.pitch_release_deg) {
      g[8] = std::abs(RadToDeg(std::asin(std::clamp(-bpylon(0, 2), -1.0, 1.0)))) -
             *st.pitch_release_deg;
    }
    Loads L = ComputeLoads(t, k, Cx, flags);
    Vec3 a, wdot, a_hook;
    Restrain(k, flags.motion, &L, &a, &wdot, &a_hook);
    g[9] = (bpylon.transpose() * L.R_B).z();
  } else if (IsRail(flags.motion)) {
    const double travel = std::abs(HookDisplacement_P(k).x());
    if (flags.motion == MotionOption::kRailTranslate && st.motion != MotionOption::kRailTranslate) {
      g[8] = travel - st.rail_x1_ft;
    }
    g[10] = travel - st.rail_x2_ft;
  }
}

void TrajectoryModel::FillPoint(double t, const StateVector& P, const Coefficients& Cx,
                                const ModuleFlags& flags, TrajectoryPoint* point) const {
  const Kinematics k = Convert(t, P);
  const Mat3 bpylon = R_BP(k);
  Loads L = ComputeLoads(t, k, Cx, flags);
  Vec3 a, wdot, a_hook;
  const MotionOption motion = MotionInForce(t, k, flags, &L, &a, &wdot, &a_hook);
  TrajectoryPoint& pt = *point;
  using C = Column;
  auto put3 = [&](C first, const Vec3& v) {
    const auto i = static_cast<std::size_t>(first);
    pt.values[i] = v.x();
    pt.values[i + 1] = v.y();
    pt.values[i + 2] = v.z();
  };
  auto put_euler = [&](C first, const Mat3& R) {
    const EulerAngles a = EulerFromMatrix(R);
    put3(first, Vec3(RadToDeg(a.psi), RadToDeg(a.theta), RadToDeg(a.phi)));
  };

  pt[C::kT] = t;
  put3(C::kX, k.p_cg_F);
  put_euler(C::kPsi, k.R_BF);
  put3(C::kU, k.v_cg_B);
  put3(C::kP, k.w_IB_B * kDegPerRad);
  const double alpha = k.alpha(), beta = k.beta();
  pt[C::kAlpha] = RadToDeg(alpha);
  pt[C::kBeta] = RadToDeg(beta);
  const auto total = L.total.ToArray();
  const auto measured = Cx.ToArray();
  for (std::size_t i = 0; i < Coefficients::kSize; ++i) {
    pt.values[static_cast<std::size_t>(C::kCN) + i] = total[i];
    pt.values[static_cast<std::size_t>(C::kCNx) + i] = measured[i];
  }
  pt[C::kQA] = k.q_A;
  pt[C::kUR] = k.U_R;
  put3(C::kXI, k.p_cg_I);
  put3(C::kXNF, k.p_cg_NF);
  put3(C::kXP, p_cg_P(k));
  put_euler(C::kPsiP, bpylon);
  put3(C::kXA, R_AF_ * k.p_cg_F);
  put_euler(C::kPsiA, k.R_BF * R_AF_.transpose());
  // Earth axes: release point fixed to the earth; the inertial origin has moved
  // U_A t along the initial flight path since release.
  put3(C::kXE, R_EI_ * (k.p_cg_I + Vec3(free_stream_.U_fps * t, 0.0, 0.0)));
  put_euler(C::kPsiE, k.R_BI * R_EI_.transpose());

  // Pitch-yaw-roll to the inertial axes, and to the wind with the induced-angle
  // corrections the rig uses (App. J).
  const PitchYawRoll pyr = PitchYawRollFromMatrix(k.R_BI);
  pt[C::kNu] = RadToDeg(pyr.nu);
  pt[C::kEta] = RadToDeg(pyr.eta);
  pt[C::kOmega] = RadToDeg(pyr.omega);
  const double Xd = k.v_cg_I.x() + free_stream_.U_fps, Yd = k.v_cg_I.y(), Zd = k.v_cg_I.z();
  pt[C::kNuT] = RadToDeg(pyr.nu + std::atan(Zd / Xd));
  pt[C::kEtaT] =
      RadToDeg(pyr.eta - std::atan(Yd / (Xd * std::cos(pyr.nu) - Zd * std::sin(pyr.nu))));
  pt[C::kOmegaT] = RadToDeg(pyr.omega);

  // Nose and tail displacements from their carriage positions.
  const Mat3 R_FB = k.R_BF.transpose(), R_FB0 = R_BC_.transpose();
  const Vec3 nose_F = k.p_cg_F + R_FB * nose_B_ - R_FB0 * nose_B_;
  const Vec3 tail_F = k.p_cg_F + R_FB * tail_B_ - R_FB0 * tail_B_;
  put3(C::kNoseXF, nose_F);
  put3(C::kTailXF, tail_F);
  put3(C::kNoseXP, R_PF_ * nose_F);
  put3(C::kTailXP, R_PF_ * tail_F);

  // Coefficients in stability, wind and aeroballistic axes (Section 3.6).
  const StoreConfig& s = config_.store;
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  const double cb = std::cos(beta), sb = std::sin(beta);
  const Coefficients& T = L.total;
  pt[C::kCLs] = T.CN * ca - T.CA * sa;
  pt[C::kCDs] = T.CA * ca + T.CN * sa;
  pt[C::kClS] = (T.Cl * s.l3_ft * ca + T.Cn * s.l2_ft * sa) / s.l3_ft;
  pt[C::kCnS] = (T.Cn * s.l2_ft * ca - T.Cl * s.l3_ft * sa) / s.l2_ft;
  pt[C::kCLw] = pt[C::kCLs];
  pt[C::kCDw] = T.CA * ca * cb - T.CY * sb + T.CN * sa * cb;
  pt[C::kCCw] = T.CA * ca * sb + T.CY * cb + T.CN * sa * sb;
  // Aeroballistic: rotate about X_B by the aerodynamic roll angle so that the
  // crossflow lies in the X-Z plane.
  const double phi_a = std::atan2(k.v_air_B.y(), k.v_air_B.z());
  const double cp = std::cos(phi_a), sp = std::sin(phi_a);
  pt[C::kAlphaTotal] = RadToDeg(std::acos(std::clamp(k.v_air_B.x() / k.U_R, -1.0, 1.0)));
  pt[C::kPhiAero] = RadToDeg(phi_a);
  pt[C::kCNab] = T.CN * cp - T.CY * sp;
  pt[C::kCYab] = T.CY * cp + T.CN * sp;
  pt[C::kCmAb] = (T.Cm * s.l1_ft * cp - T.Cn * s.l2_ft * sp) / s.l1_ft;
  pt[C::kCnAb] = (T.Cm * s.l1_ft * sp + T.Cn * s.l2_ft * cp) / s.l2_ft;

  pt[C::kFE1] = L.F_E1_lb;
  pt[C::kFE2] = L.F_E2_lb;
  pt[C::kStroke1] = L.stroke1;
  pt[C::kStroke2] = L.stroke2;
  pt[C::kFT] = L.F_TX_lb;
  pt[C::kLanyard] = LanyardLength(k);

  // Staged release: restraint state and reactions (App. I B7, C4-C5).
  pt[C::kMotion] = static_cast<double>(motion);
  put3(C::kRX, L.R_B);
  put3(C::kRl, L.R_M_B);
  put3(C::kRPX, bpylon.transpose() * L.R_B);
  put3(C::kRPl, bpylon.transpose() * L.R_M_B);
  put3(C::kHookXP, HookDisplacement_P(k));
  put3(C::kUHook, P.segment<3>(state::kUHook));
  pt[C::kPitchTravel] = RadToDeg(std::asin(std::clamp(-bpylon(0, 2), -1.0, 1.0)));
  pt[C::kThetaAircraft] = RadToDeg(k.theta_p);
}

}  // namespace storesep::core
