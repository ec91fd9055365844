// CTS kinematics: the physical chain, its exact inverse and the report's App. K.
// Geometry and decisions: docs/rig.md, "Kinematics".
#include "storesep/rig/kinematics.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "storesep/core/units.hpp"

namespace storesep::rig {

using core::DegToRad;
using core::RadToDeg;
using core::Sequence;
using core::Tme;

RigPose ToPose(const RigCoordinates& c) {
  return {Vec3(c.x_in, c.y_in, c.z_in), DegToRad(c.pitch_deg), DegToRad(c.yaw_deg),
          DegToRad(c.roll_deg)};
}

RigCoordinates ToCoordinates(const RigPose& p) {
  return {p.p_PC_R_in.x(), p.p_PC_R_in.y(), p.p_PC_R_in.z(),
          RadToDeg(p.nu),  RadToDeg(p.eta), RadToDeg(p.omega)};
}

Deflections StingDeflections(const Loads6& g, const DeflectionConstants& k) {
  Deflections d;
  d.pitch = DegToRad(k.k_alpha_N_deg_per_lb * g.FN_lb + k.k_alpha_m_deg_per_inlb * g.Mm_inlb);
  d.yaw = DegToRad(k.k_psi_Y_deg_per_lb * g.FY_lb + k.k_psi_n_deg_per_inlb * g.Mn_inlb);
  d.roll = DegToRad(k.k_phi_l_deg_per_inlb * g.Ml_inlb);
  d.y_in = k.k_Y_Y_in_per_lb * g.FY_lb + k.k_Y_n_in_per_inlb * g.Mn_inlb;
  // F_N and M_m push the model up (-Z_B) for positive constants.
  d.z_in = -(k.k_Z_N_in_per_lb * g.FN_lb + k.k_Z_m_in_per_inlb * g.Mm_inlb);
  return d;
}

ReportDeflections AppBDeflections(const Loads6& g, const DeflectionConstants& k, double w) {
  const double c = std::cos(w), s = std::sin(w);
  const double pitch_plane =
      k.k_alpha_N_deg_per_lb * g.FN_lb + k.k_alpha_m_deg_per_inlb * g.Mm_inlb;
  const double yaw_plane = k.k_psi_Y_deg_per_lb * g.FY_lb + k.k_psi_n_deg_per_inlb * g.Mn_inlb;
  ReportDeflections d;
  d.dnu = DegToRad(pitch_plane * c - yaw_plane * s);
  d.deta = DegToRad(yaw_plane * c + pitch_plane * s);
  d.domega = DegToRad(k.k_phi_l_deg_per_inlb * g.Ml_inlb);
  d.dy_in = k.k_Y_Y_in_per_lb * (g.FY_lb * c + g.FN_lb * s) +
            k.k_Y_n_in_per_inlb * (g.Mn_inlb * c + g.Mm_inlb * s);
  d.dz_up_in = k.k_Z_N_in_per_lb * (g.FN_lb * c - g.FY_lb * s) +
               k.k_Z_m_in_per_inlb * (g.Mm_inlb * c - g.Mn_inlb * s);
  return d;
}

CtsKinematics::CtsKinematics(const RigSetup& setup) {
  const StingConfig& st = setup.sting;
  const ModelConfig& m = setup.model;
  const double to_model = 12.0 * m.scale * m.scale_change;  // ft full scale -> in. model
  a_py_ = st.pitch_to_yaw_in;
  roll_axis_H2_ = Vec3(0.0, st.roll_axis_lateral_in, -st.roll_mechanism_offset_in);
  roll_face_ = st.roll_face_in;
  knuckle_ = st.knuckle_in;
  bend_to_bf_ = st.bend_to_balance_face_in;
  x_bf_ = m.x_bf_in;
  x_m_ec_ = setup.balance.x_m_ec_in;
  x_m_ = setup.store.x_cg_ft * to_model;
  x_mt_ = x_bf_ + x_m_ec_ - x_m_;  // App. A: X_m,t with Delta X_m,cg = 0 (about the cg)
  y_m_ = m.y_m_in;
  z_m_ = m.z_m_in;
  length_m_ = setup.store.length_ft * to_model;
  radius_m_ = 0.5 * setup.store.diameter_ft * to_model;
  psi_s_ = DegToRad(st.prebend_yaw_deg);
  theta_s_ = DegToRad(st.prebend_pitch_deg);
  bend_ = Tme(psi_s_, theta_s_, 0.0, Sequence::kEuler);

  // App. A parameters that make the report's rigid chain (Delta X_R,1..5 at
  // zero roll) put the cg where the physical chain does. The cg relative to
  // the yaw centre, yawed-head axes, zero roll, no deflection:
  //   c = o + (L_k, 0, 0) + Bend^T (L_bf + X_BF - X_m, Y_m, Z_m).
  // The report writes it as l_1,R e_x + R_z(psi_S)^T (0, -l_2,R, 0) +
  // Bend^T (0, 0, -d_R) + Bend^T (0, Y_m, Z_m): solve for (l_1,R, l_2,R, d_R).
  const Vec3 v = roll_axis_H2_ + Vec3(knuckle_, 0.0, 0.0) +
                 bend_.transpose() * Vec3(bend_to_bf_ + x_bf_ - x_m_, 0.0, 0.0);
  Mat3 A;
  A.col(0) = Vec3::UnitX();
  A.col(1) = Tme(psi_s_, 0.0, 0.0, Sequence::kEuler).transpose() * Vec3(0.0, -1.0, 0.0);
  A.col(2) = bend_.transpose() * Vec3(0.0, 0.0, -1.0);
  const Vec3 l = A.fullPivLu().solve(v);
  ReportRigParameters& r = report_;
  r.l1R = l.x();
  r.l2R = l.y();
  r.dR = l.z();
  r.X_m = x_m_;
  // Invert App. A:
  //   l_1,R = {[(X_PITC + X_BF - X_m) / cos theta_S] - a} / cos psi_S
  //   l_2,R = -(l_1,R sin psi_S + Y_PITC)
  //   d_R = (l_1,R cos psi_S + a) sin theta_S + Z_PITC
  //   l_3,R = l_1,R + (X_m cos theta_S - d_R sin theta_S) cos psi_S + l_2,R sin psi_S
  const double cp = std::cos(psi_s_), sp = std::sin(psi_s_);
  const double ct = std::cos(theta_s_), stt = std::sin(theta_s_);
  r.X_PITC = (r.l1R * cp + a_py_) * ct - x_bf_ + x_m_;
  r.Y_PITC = -(r.l2R + r.l1R * sp);
  r.Z_PITC = r.dR - (r.l1R * cp + a_py_) * stt;
  r.l3R = r.l1R + (x_m_ * ct - r.dR * stt) * cp + r.l2R * sp;
}

InstallationPoints CtsKinematics::Points(const RigPose& rig, const Deflections& d) const {
  InstallationPoints pts;
  pts.R_H1R = Tme(rig.nu, 0.0, 0.0, Sequence::kPitchYawRoll);
  pts.R_H2R = Tme(rig.nu, rig.eta, 0.0, Sequence::kPitchYawRoll);
  const Mat3 R_H3R = Tme(rig.nu, rig.eta, rig.omega, Sequence::kPitchYawRoll);
  const Mat3 R_SR = bend_ * R_H3R;
  const Mat3 D = Tme(d.pitch, d.yaw, d.roll, Sequence::kPitchYawRoll);
  pts.R_BR = D * R_SR;
  const Mat3 R_RH2 = pts.R_H2R.transpose();
  const Mat3 R_RS = R_SR.transpose();
  const Mat3 R_RB = pts.R_BR.transpose();
  pts.pitch_center = rig.p_PC_R_in;
  pts.yaw_center = pts.pitch_center + pts.R_H1R.transpose() * Vec3(a_py_, 0.0, 0.0);
  // The roll face and the knuckle are on the roll axis: rolling turns the
  // sting about them and leaves them in place.
  pts.roll_face = pts.yaw_center + R_RH2 * (roll_axis_H2_ + Vec3(roll_face_, 0.0, 0.0));
  pts.knuckle = pts.yaw_center + R_RH2 * (roll_axis_H2_ + Vec3(knuckle_, 0.0, 0.0));
  // Undeflected balance face and electrical centre, then the deflection: the
  // BEC moves by (0, y, z) along the undeflected balance axes and the model
  // turns by D about it.
  const Vec3 bec0 = pts.knuckle + R_RS * Vec3(bend_to_bf_ - x_m_ec_, 0.0, 0.0);
  pts.bec = bec0 + R_RS * Vec3(0.0, d.y_in, d.z_in);
  pts.balance_face = pts.bec + R_RB * Vec3(x_m_ec_, 0.0, 0.0);
  pts.cg = pts.bec + R_RB * Vec3(x_mt_, y_m_, z_m_);
  pts.nose = pts.bec + R_RB * Vec3(x_m_ec_ + x_bf_, 0.0, 0.0);
  pts.base = pts.bec + R_RB * Vec3(x_m_ec_ + x_bf_ - length_m_, 0.0, 0.0);
  return pts;
}

ModelPose CtsKinematics::Forward(const RigPose& rig, const Deflections& d) const {
  const InstallationPoints pts = Points(rig, d);
  return {pts.cg, pts.R_BR};
}

RigPose CtsKinematics::InverseExact(const ModelPose& target, const Deflections& d,
                                    std::optional<double> roll_near_rad) const {
  const Mat3 D = Tme(d.pitch, d.yaw, d.roll, Sequence::kPitchYawRoll);
  const Mat3 R_SR = D.transpose() * target.R_BR;
  const Mat3 R_H3R = bend_.transpose() * R_SR;  // = TME(nu_R, eta_R, omega_R, 1)
  const core::PitchYawRoll a = core::PitchYawRollFromMatrix(R_H3R);
  RigPose rig;
  rig.nu = a.nu;
  rig.eta = a.eta;
  rig.omega = a.omega;
  if (roll_near_rad) {
    constexpr double kTwoPi = 2.0 * std::numbers::pi;
    rig.omega += kTwoPi * std::round((*roll_near_rad - rig.omega) / kTwoPi);
  }
  // Every vector of the chain except the pitch centre is now known.
  const Mat3 R_H1R = Tme(rig.nu, 0.0, 0.0, Sequence::kPitchYawRoll);
  const Mat3 R_H2R = Tme(rig.nu, rig.eta, 0.0, Sequence::kPitchYawRoll);
  const Vec3 pc_to_cg = R_H1R.transpose() * Vec3(a_py_, 0.0, 0.0) +
                        R_H2R.transpose() * (roll_axis_H2_ + Vec3(knuckle_, 0.0, 0.0)) +
                        R_SR.transpose() * Vec3(bend_to_bf_ - x_m_ec_, d.y_in, d.z_in) +
                        target.R_BR.transpose() * Vec3(x_mt_, y_m_, z_m_);
  rig.p_PC_R_in = target.p_cg_R_in - pc_to_cg;
  return rig;
}

Vec3 CtsKinematics::ReportCgOffset(const RigPose& rig, const core::PitchYawRoll& t,
                                   const ReportDeflections& d) const {
  const ReportRigParameters& r = report_;
  // App. K Section B.
  const Vec3 dR1 =
      Tme(t.nu, t.eta, t.omega, Sequence::kPitchYawRoll).transpose() * Vec3(0.0, y_m_, z_m_);
  const Mat3 AA = Tme(rig.nu, rig.eta, 0.0, Sequence::kPitchYawRoll);
  const Vec3 dR2 = (bend_ * AA).transpose() * Vec3(0.0, 0.0, -r.dR);
  const Vec3 dR3 = AA.transpose() * Vec3(r.l1R, 0.0, 0.0);
  const Vec3 dR4 =
      (Tme(psi_s_, 0.0, 0.0, Sequence::kEuler) * AA).transpose() * Vec3(0.0, -r.l2R, 0.0);
  const Vec3 dR5 =
      Tme(rig.nu, 0.0, 0.0, Sequence::kPitchYawRoll).transpose() * Vec3(a_py_, 0.0, 0.0);
  // App. B linear deflections (Delta X_B = 0), resolved with TME(nu_t, eta_t, 0, 1);
  // Delta Z_B is upward for positive constants, so it enters as -Z_B.
  const Vec3 dL =
      Tme(t.nu, t.eta, 0.0, Sequence::kPitchYawRoll).transpose() * Vec3(0.0, d.dy_in, -d.dz_up_in);
  return dR1 + dR2 + dR3 + dR4 + dR5 + dL;
}

RigPose CtsKinematics::InverseReport(const Vec3& p_cg_R_in, const core::PitchYawRoll& t,
                                     const ReportDeflections& d) const {
  // App. K Section A. [BB] = TME(d_nu, d_eta, 0, 1) must remove the deflection
  // (App. L's "roll position as set" adds it, Vol. 1968 Eq. 4 subtracts it):
  // the transpose, docs/rig.md decision K2.
  const Mat3 AA = Tme(t.nu, t.eta, 0.0, Sequence::kPitchYawRoll);
  const Mat3 BB = Tme(d.dnu, d.deta, 0.0, Sequence::kPitchYawRoll).transpose();
  const Mat3 DD = BB * AA;
  const Mat3 CC = bend_.transpose() * DD;  // account for the sting bend angles
  RigPose rig;
  rig.eta = std::asin(std::clamp(CC(0, 1), -1.0, 1.0));
  // nu_R = asin(-CC(1,3) / cos eta_R), in the atan2 form (same within +-90 deg).
  rig.nu = std::atan2(-CC(0, 2), CC(0, 0));
  rig.omega = t.omega - d.domega;
  rig.p_PC_R_in = p_cg_R_in - ReportCgOffset(rig, t, d);
  return rig;
}

GearMoments CtsKinematics::Moments(const RigPose& rig, const Deflections& d,
                                   const Loads6& g) const {
  const InstallationPoints pts = Points(rig, d);
  const Mat3 R_RB = pts.R_BR.transpose();
  const Vec3 F_R = R_RB * Vec3(-g.FA_lb, g.FY_lb, -g.FN_lb);
  const Vec3 M_R = R_RB * Vec3(g.Ml_inlb, g.Mm_inlb, g.Mn_inlb);
  GearMoments out;
  const Vec3 M_pc = M_R + (pts.bec - pts.pitch_center).cross(F_R);
  out.pitch_inlb = M_pc.dot(pts.R_H1R.transpose() * Vec3::UnitY());
  const Vec3 M_yc = M_R + (pts.bec - pts.yaw_center).cross(F_R);
  out.yaw_inlb = M_yc.dot(pts.R_H1R.transpose() * Vec3::UnitZ());
  const Vec3 M_rf = M_R + (pts.bec - pts.roll_face).cross(F_R);
  const Vec3 roll_axis = pts.R_H2R.transpose() * Vec3::UnitX();
  out.sting_root_inlb = (M_rf - M_rf.dot(roll_axis) * roll_axis).norm();
  return out;
}

core::PitchYawRoll AttitudeToWindReport(const Mat3& R_BI, const Vec3& v_cg_I_fps, double U_A_fps) {
  const core::PitchYawRoll pyr = core::PitchYawRollFromMatrix(R_BI);
  const double Xd = v_cg_I_fps.x() + U_A_fps, Yd = v_cg_I_fps.y(), Zd = v_cg_I_fps.z();
  core::PitchYawRoll t;
  t.nu = pyr.nu + std::atan(Zd / Xd);
  t.eta = pyr.eta - std::atan(Yd / (Xd * std::cos(pyr.nu) - Zd * std::sin(pyr.nu)));
  t.omega = pyr.omega;
  return t;
}

double RotationAngle(const Mat3& R_a, const Mat3& R_b) {
  const Mat3 E = R_a * R_b.transpose();
  // angle = atan2(|axis sin|, cos) from the skew and trace parts: accurate near 0.
  const Vec3 s(E(2, 1) - E(1, 2), E(0, 2) - E(2, 0), E(1, 0) - E(0, 1));
  return std::atan2(0.5 * s.norm(), 0.5 * (E.trace() - 1.0));
}

double PointingAngle(const Mat3& R_a, const Mat3& R_b) {
  const Vec3 xa = R_a.row(0).transpose(), xb = R_b.row(0).transpose();
  return std::atan2(xa.cross(xb).norm(), xa.dot(xb));
}

}  // namespace storesep::rig
