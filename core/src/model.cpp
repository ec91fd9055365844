#include "storesep/core/model.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>
#include <string>
#include <tuple>

#include "storesep/core/units.hpp"

namespace storesep::core {

namespace {

Vec3 ToVec3(const std::array<double, 3>& a) { return Vec3(a[0], a[1], a[2]); }


}  // namespace

TrajectoryModel::TrajectoryModel(const RunConfig& config) : config_(config) {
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

  // Inertia matrix with the products entered negatively (App. A).
  inertia_ << s.ixx_slugft2, -s.ixy_slugft2, -s.ixz_slugft2,  //
      -s.ixy_slugft2, s.iyy_slugft2, -s.iyz_slugft2,          //
      -s.ixz_slugft2, -s.iyz_slugft2, s.izz_slugft2;
  inertia_inv_ = inertia_.inverse();

  // Carriage attitude. The report builds TOBODY_o from the rig's pitch-yaw-roll
  // and the sting prebend (App. A-3); without a rig the store's attitude to the
  // flight path at carriage is the aircraft's angle of attack and sideslip plus
  // the store's incidence angles: nu = alpha + I_P, eta = I_Y - beta, omega = I_R.
  const double nu0 = DegToRad(f.aircraft_alpha_deg + config.carriage.incidence_pitch_deg);
  const double eta0 = DegToRad(config.carriage.incidence_yaw_deg - f.aircraft_beta_deg);
  const double omega0 = DegToRad(config.carriage.incidence_roll_deg);
  R_BI0_ = Tme(nu0, eta0, omega0, Sequence::kPitchYawRoll);

  // Pylon axes: X_P along the store axis at release, Y_P parallel to the X_F-Y_F
  // plane, i.e. the carriage attitude without its roll (App. G Section C: [AA] =
  // TME(nu_o, eta_o, 0, 1)). Aircraft axes likewise from alpha and beta.
  R_PI_ = Tme(nu0, eta0, 0.0, Sequence::kPitchYawRoll);
  R_AI_ = Tme(DegToRad(f.aircraft_alpha_deg), DegToRad(-f.aircraft_beta_deg), 0.0,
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
  sin_omega_m_ = std::sin(DegToRad(e.omega_m_deg));
  cos_omega_m_ = std::cos(DegToRad(e.omega_m_deg));

  lanyard_store_B_ = ToVec3(config.lanyard.store_point_B_ft);
  lanyard_aircraft_I_ = R_BI0_.transpose() * ToVec3(config.lanyard.aircraft_point_B_ft);
  nose_B_ = Vec3(s.x_cg_ft, 0.0, 0.0);
  tail_B_ = Vec3(s.x_cg_ft - s.length_ft, 0.0, 0.0);
}

StateVector TrajectoryModel::InitialState() const {
  const InitialConfig& ic = config_.initial;
  StateVector P = StateVector::Zero();
  P(state::kU) = ic.u_fps;
  P(state::kV) = ic.v_fps;
  P(state::kW) = ic.w_fps;
  P(state::kP) = DegToRad(ic.p_degps);
  P(state::kQ) = DegToRad(ic.q_degps);
  P(state::kR) = DegToRad(ic.r_degps);
  Eigen::Map<Mat3>(P.data() + state::kTobody) = R_BI0_;
  return P;
}

Kinematics TrajectoryModel::Convert(double /*t*/, const StateVector& P) const {
  Kinematics k;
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
  k.alpha = std::atan2(k.v_air_B.z(), k.v_air_B.x());
  k.beta = std::asin(k.v_air_B.y() / k.U_R);

  // Unaccelerated flight: flight axes coincide with the inertial axes (App. J).
  k.p_cg_F = k.p_cg_I;
  k.p_cg_P = R_PI_ * k.p_cg_F;
  k.R_BP = k.R_BI * R_PI_.transpose();

  // Lanyard length Z_L,C (App. C).
  const Vec3 store_point_I = k.p_cg_I + k.R_BI.transpose() * lanyard_store_B_;
  k.lanyard_ft = (store_point_I - lanyard_aircraft_I_).norm();
  return k;
}

AeroQuery TrajectoryModel::Query(double t, const Kinematics& k) const {
  AeroQuery q;
  q.t_s = t;
  q.mach = free_stream_.mach;
  q.q_psf = k.q_A;
  q.U_R_fps = k.U_R;
  q.alpha_rad = k.alpha;
  q.beta_rad = k.beta;
  q.w_B_radps = k.w_IB_B;
  q.p_cg_P_ft = k.p_cg_P;
  q.p_cg_F_ft = k.p_cg_F;
  q.R_BP = k.R_BP;
  return q;
}

std::pair<double, double> TrajectoryModel::EjectorStrokes(const Kinematics& k) const {
  // App. G Section C: the piston displacement along the ejector line, with
  // Delta theta, Delta psi the store's Euler pitch and yaw relative to the
  // pylon axes. Unaccelerated flight: R_p (1 - cos theta_p) = 0.
  const double dtheta = std::asin(std::clamp(-k.R_BP(0, 2), -1.0, 1.0));
  const double dpsi = std::atan2(k.R_BP(0, 1), k.R_BP(0, 0));
  const double c = std::cos(ejector_roll_), sn = std::sin(ejector_roll_);
  const double Z = k.p_cg_I.z(), Y = k.p_cg_I.y();
  return {(Z - x_e1_ft_ * std::sin(dtheta)) * c - (Y + x_e1_ft_ * std::sin(dpsi)) * sn,
          (Z - x_e2_ft_ * std::sin(dtheta)) * c - (Y + x_e2_ft_ * std::sin(dpsi)) * sn};
}

Loads TrajectoryModel::ComputeLoads(double t, const Kinematics& k, const Coefficients& Cx,
                                    const ModuleFlags& flags) const {
  const StoreConfig& s = config_.store;
  Loads L;
  const double p = k.w_IB_B.x(), q = k.w_IB_B.y(), r = k.w_IB_B.z();

  // Offset coefficients (App. D): constants plus the ramp axial force, which
  // starts after t_COF and is held at (C_A,o)_max.
  const OffsetConfig& o = config_.offsets;
  double ca_o = o.axial;
  if (o.axial_ramp_per_s != 0.0 && t >= o.axial_ramp_delay_s) {
    ca_o = o.axial_ramp_per_s * (t - o.axial_ramp_delay_s) + o.axial;
    if (o.axial_max) ca_o = o.axial_ramp_per_s > 0.0 ? std::min(ca_o, *o.axial_max)
                                                     : std::max(ca_o, *o.axial_max);
  }

  // Total coefficients (App. E). The moment-reference offsets Delta X_m,cg and
  // Delta X_n,cg move the pitching and yawing moments from the cg to the
  // moment reference centers, as the App. B reduction does through X_m,t and
  // X_n,t: C_m,ref = C_m,cg - (Delta X_m,cg / l_1) C_N, C_n,ref = C_n,cg -
  // (Delta X_n,cg / l_2) C_Y.
  const double damping = 1.0 / (2.0 * k.U_R);
  L.total.CN = Cx.CN + o.normal;
  L.total.CY = Cx.CY + o.side;
  L.total.CA = Cx.CA + ca_o;
  L.total.Cl = Cx.Cl + o.roll + s.clp_per_rad * p * s.l3_ft * damping;
  L.total.Cm = Cx.Cm - (s.dx_m_cg_ft / s.l1_ft) * Cx.CN + o.pitch +
               s.cmq_per_rad * q * s.l1_ft * damping;
  L.total.Cn = Cx.Cn - (s.dx_n_cg_ft / s.l2_ft) * Cx.CY + o.yaw +
               s.cnr_per_rad * r * s.l2_ft * damping;

  // Thrust (App. F): longitudinal force only, moments from jet damping.
  const ThrustConfig& th = config_.thrust;
  std::optional<double> t_t;  // time from thrust initiation
  switch (th.mode) {
    case ThrustMode::kNone: break;
    case ThrustMode::kNoDelay: t_t = t; break;
    case ThrustMode::kTimeDelay:
      if (t >= th.delay_s) t_t = t - th.delay_s;
      break;
    case ThrustMode::kLanyardThenTime:
      if (flags.lanyard_pull_s && t >= *flags.lanyard_pull_s + th.delay_s) {
        t_t = t - *flags.lanyard_pull_s - th.delay_s;
      }
      break;
  }
  if (t_t) {
    const bool second = th.breakpoint_s && *t_t >= *th.breakpoint_s;
    L.F_TX_lb = EvaluatePoly5(second ? th.poly2_lb : th.poly1_lb, *t_t);
  }
  const Vec3 M_th_B(th.jet_damping_roll_fts * p * L.F_TX_lb, th.jet_damping_pitch_fts * q * L.F_TX_lb,
                 th.jet_damping_yaw_fts * r * L.F_TX_lb);

  // Ejectors (App. G).
  const EjectorConfig& e = config_.ejector;
  if (e.mode != EjectMode::kNone) {
    std::tie(L.stroke1, L.stroke2) = EjectorStrokes(k);
    // The report's equations write the stroke polynomials "(Eject <= 2)" and the
    // time polynomials "(Eject = 3)"; its EJECT table says 1 is a function of
    // time. We follow the table: forces against time for EJECT 1 and 3, against
    // stroke for EJECT 2 (docs/equations.md).
    auto piston_force = [&](const EjectorPiston& piston, double stroke, bool cut) {
      bool active = false;
      double x = 0.0;
      switch (e.mode) {
        case EjectMode::kTime: active = t < piston.cutoff; x = t; break;
        case EjectMode::kStroke: active = !cut && stroke < piston.cutoff; x = stroke; break;
        case EjectMode::kTimeForceStrokeCutoff:
          active = !cut && stroke < piston.cutoff;
          x = t;
          break;
        case EjectMode::kNone: break;
      }
      if (!active) return 0.0;
      const bool second = piston.breakpoint && x >= *piston.breakpoint;
      return EvaluatePoly5(second ? piston.poly2_lb : piston.poly1_lb, x);
    };
    L.F_E1_lb = piston_force(e.forward, L.stroke1, flags.ejector1_cut);
    L.F_E2_lb = piston_force(e.aft, L.stroke2, flags.ejector2_cut);
  }
  // Component resolution (App. G Section D).
  const double FE = L.F_E1_lb + L.F_E2_lb;
  const double ME = L.F_E1_lb * x_e1_ft_ + L.F_E2_lb * x_e2_ft_;
  const Vec3 F_ej_B(0.0, -FE * sin_omega_m_, FE * cos_omega_m_);
  const Vec3 M_ej_B(0.0, -ME * cos_omega_m_, -ME * sin_omega_m_);

  // Full-scale forces and moments about the cg (App. H).
  const double qA = k.q_A * s.ref_area_ft2;
  L.F_B = k.W_B + qA * Vec3(-L.total.CA, L.total.CY, -L.total.CN) + Vec3(L.F_TX_lb, 0.0, 0.0) + F_ej_B;
  L.M_B = qA * Vec3(s.l3_ft * L.total.Cl, s.l1_ft * L.total.Cm, s.l2_ft * L.total.Cn) + M_th_B + M_ej_B;
  return L;
}

void TrajectoryModel::Derivative(double t, const StateVector& P, const Coefficients& Cx,
                                 const ModuleFlags& flags, StateVector* Pdot, Loads* loads) const {
  Derivative(t, Convert(t, P), Cx, flags, Pdot, loads);
}

void TrajectoryModel::Derivative(double t, const Kinematics& k, const Coefficients& Cx,
                                 const ModuleFlags& flags, StateVector* Pdot, Loads* loads) const {
  const Loads L = ComputeLoads(t, k, Cx, flags);
  const double u = k.v_cg_B.x(), v = k.v_cg_B.y(), w = k.v_cg_B.z();
  const double p = k.w_IB_B.x(), q = k.w_IB_B.y(), r = k.w_IB_B.z();

  // Unrestrained motion (App. I; Vol. I App. B-C with r_o = 0).
  // Linear: udot = F_X/m + r v - q w, vdot = F_Y/m + p w - r u, wdot = F_Z/m + q u - p v.
  Pdot->segment<3>(state::kU) = L.F_B / mass_ + Vec3(r * v - q * w, p * w - r * u, q * u - p * v);
  // Inertial-axis velocities: [TOBODY]' (u, v, w).
  Pdot->segment<3>(state::kXI) = k.v_cg_I;
  // Angular: Hdot = M - w x H with H = [I] w, then (pdot, qdot, rdot) = [I]^-1 Hdot.
  const Vec3 H = inertia_ * k.w_IB_B;
  Pdot->segment<3>(state::kP) = inertia_inv_ * (L.M_B - k.w_IB_B.cross(H));
  // Direction-cosine derivative (App. I Section D, P10-P18): Tdot = -[w x] T,
  // e.g. Pdot10 = T(2,1) r - T(3,1) q.
  Eigen::Map<Mat3>(Pdot->data() + state::kTobody) = -Skew(k.w_IB_B) * k.R_BI;
  // Hook velocities P19-P21 are integrated only in staged release.
  Pdot->segment<3>(state::kUHook).setZero();
  if (loads) *loads = L;
}

void TrajectoryModel::Commit(double t, const StateVector& P, ModuleFlags* flags) const {
  const EjectorConfig& e = config_.ejector;
  const bool stroke_cutoff =
      (e.mode == EjectMode::kStroke || e.mode == EjectMode::kTimeForceStrokeCutoff) &&
      !(flags->ejector1_cut && flags->ejector2_cut);
  const bool lanyard = config_.thrust.mode == ThrustMode::kLanyardThenTime && !flags->lanyard_pull_s;
  if (!stroke_cutoff && !lanyard) return;  // nothing left to latch
  const Kinematics k = Convert(t, P);
  if (stroke_cutoff) {
    const auto [stroke1, stroke2] = EjectorStrokes(k);
    if (stroke1 >= e.forward.cutoff) flags->ejector1_cut = true;
    if (stroke2 >= e.aft.cutoff) flags->ejector2_cut = true;
  }
  if (lanyard && k.lanyard_ft >= config_.thrust.lanyard_length_ft) flags->lanyard_pull_s = t;
}

void TrajectoryModel::Events(double t, const StateVector& P, const ModuleFlags& flags,
                             double* g) const {
  for (int i = 0; i < kEventCount; ++i) g[i] = 1.0;
  const EjectorConfig& e = config_.ejector;
  if (e.mode != EjectMode::kNone) {
    const auto [stroke1, stroke2] = EjectorStrokes(Convert(t, P));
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
        g[4] = Convert(t, P).lanyard_ft - th.lanyard_length_ft;
      }
      break;
  }
  if (onset) {
    g[5] = t - *onset;
    if (th.breakpoint_s) g[6] = t - *onset - *th.breakpoint_s;
  }
  const OffsetConfig& o = config_.offsets;
  if (o.axial_ramp_per_s != 0.0) g[7] = t - o.axial_ramp_delay_s;
}

void TrajectoryModel::FillPoint(double t, const StateVector& P, const Coefficients& Cx,
                                const ModuleFlags& flags, TrajectoryPoint* point) const {
  const Kinematics k = Convert(t, P);
  const Loads L = ComputeLoads(t, k, Cx, flags);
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
  put_euler(C::kPsi, k.R_BI);  // flight axes = inertial axes in unaccelerated flight
  put3(C::kU, k.v_cg_B);
  put3(C::kP, k.w_IB_B * kDegPerRad);
  pt[C::kAlpha] = RadToDeg(k.alpha);
  pt[C::kBeta] = RadToDeg(k.beta);
  const auto total = L.total.ToArray();
  const auto measured = Cx.ToArray();
  for (std::size_t i = 0; i < Coefficients::kSize; ++i) {
    pt.values[static_cast<std::size_t>(C::kCN) + i] = total[i];
    pt.values[static_cast<std::size_t>(C::kCNx) + i] = measured[i];
  }
  pt[C::kQA] = k.q_A;
  pt[C::kUR] = k.U_R;
  put3(C::kXI, k.p_cg_I);
  put3(C::kXNF, k.p_cg_I);  // nonrotating flight axes: no pull-up rotation here
  put3(C::kXP, k.p_cg_P);
  put_euler(C::kPsiP, k.R_BP);
  put3(C::kXA, R_AI_ * k.p_cg_F);
  put_euler(C::kPsiA, k.R_BI * R_AI_.transpose());
  // Earth axes: release point fixed to the earth; the inertial origin has moved
  // U_A t along the initial flight path since release.
  put3(C::kXE, R_EI_ * (k.p_cg_I + Vec3(free_stream_.U_fps * (t - t0_), 0.0, 0.0)));
  put_euler(C::kPsiE, k.R_BI * R_EI_.transpose());

  const PitchYawRoll pyr = PitchYawRollFromMatrix(k.R_BI);
  pt[C::kNu] = RadToDeg(pyr.nu);
  pt[C::kEta] = RadToDeg(pyr.eta);
  pt[C::kOmega] = RadToDeg(pyr.omega);
  // Attitude to the free-stream wind with induced-angle corrections (App. J).
  const double Xd = k.v_cg_I.x() + free_stream_.U_fps, Yd = k.v_cg_I.y(), Zd = k.v_cg_I.z();
  pt[C::kNuT] = RadToDeg(pyr.nu + std::atan(Zd / Xd));
  pt[C::kEtaT] =
      RadToDeg(pyr.eta - std::atan(Yd / (Xd * std::cos(pyr.nu) - Zd * std::sin(pyr.nu))));
  pt[C::kOmegaT] = RadToDeg(pyr.omega);

  // Nose and tail displacements from their carriage positions.
  const Mat3 R_IB = k.R_BI.transpose(), R_IB0 = R_BI0_.transpose();
  const Vec3 nose_F = k.p_cg_F + R_IB * nose_B_ - R_IB0 * nose_B_;
  const Vec3 tail_F = k.p_cg_F + R_IB * tail_B_ - R_IB0 * tail_B_;
  put3(C::kNoseXF, nose_F);
  put3(C::kTailXF, tail_F);
  put3(C::kNoseXP, R_PI_ * nose_F);
  put3(C::kTailXP, R_PI_ * tail_F);

  // Coefficients in stability, wind and aeroballistic axes (Section 3.6).
  const StoreConfig& s = config_.store;
  const double ca = std::cos(k.alpha), sa = std::sin(k.alpha);
  const double cb = std::cos(k.beta), sb = std::sin(k.beta);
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
  pt[C::kLanyard] = k.lanyard_ft;
}

}  // namespace storesep::core
