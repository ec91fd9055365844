#pragma once
// CTS kinematics (Vol. II App. A "CTS rig physical parameters", App. K; the
// 1968 report's Eqs. 7-9). The physical chain, rebuilt from the report's
// equations because Fig. A-2 did not survive (docs/rig.md, "Kinematics"):
//
//   pitch centre PC (the rig's x, y, z) -- pitch nu_R about Y_R --
//   yaw centre YC, a_py ahead on the pitched axis -- yaw eta_R --
//   roll axis along the yawed head axis, offset by the roll mechanism
//   (0, 3 or 6 in. up) -- roll omega_R -- sting from the roll face to the
//   knuckle on the roll axis -- prebend TME(psi_S, theta_S, 0, 2) --
//   balance face, balance electrical centre (BEC) -- sting deflection
//   (rotation D about the BEC and displacement, body planes) -- model, cg.
//
// R_SR = TME(psi_S, theta_S, 0, 2) TME(nu_R, eta_R, omega_R, 1) is the
// undeflected balance frame and R_BR = D R_SR the model's attitude, with
// D = TME(d_pitch, d_yaw, d_roll, 1). Forward() evaluates the chain;
// InverseExact() inverts it in closed form (round trip to round-off);
// InverseReport() is App. K Sections A and B as written (approximate with a
// bent sting and roll: DESIGN.md section 9).
//
// Rig axes R: X_R upstream, Y_R right, Z_R down as seen by the pilot of the
// aircraft model, origin at the pitch centre's midpoint of travel (tunnel
// station 133.26 on the centreline): parallel to the flight axes, since the
// tunnel's wind is the flight path. Model-scale inches, radians.
#include <optional>

#include "storesep/core/frames.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/types.hpp"

namespace storesep::rig {

using core::Mat3;
using core::Vec3;

/// The six drives in kinematics units.
struct RigPose {
  Vec3 p_PC_R_in = Vec3::Zero();  ///< pitch centre, rig axes, in.
  double nu = 0.0;                ///< nu_R, rig pitch, rad
  double eta = 0.0;               ///< eta_R, rig yaw, rad
  double omega = 0.0;             ///< omega_R, rig roll, rad
};
RigPose ToPose(const RigCoordinates& c);
RigCoordinates ToCoordinates(const RigPose& p);

/// The store model's pose: cg position (rig axes, in.) and attitude
/// (v_B = R_BR v_R).
struct ModelPose {
  Vec3 p_cg_R_in = Vec3::Zero();
  Mat3 R_BR = Mat3::Identity();
};

/// Sting deflections in the body planes (nomenclature: constants "in the
/// X_B-Z_B plane", ...): the model's rotation about +Y_B (pitch), +Z_B (yaw)
/// and +X_B (roll), rad, and the displacement of the balance centre along
/// +Y_B and +Z_B, in. (z positive down).
struct Deflections {
  double pitch = 0.0;
  double yaw = 0.0;
  double roll = 0.0;
  double y_in = 0.0;
  double z_in = 0.0;
};

/// Deflections under gross balance loads with the given constants:
///   pitch = K_alpha,N F_N + K_alpha,m M_m,  yaw = K_psi,Y F_Y + K_psi,n M_n,
///   roll = K_phi,l M_l,  y = K_Y,Y F_Y + K_Y,n M_n,  z = -(K_Z,N F_N + K_Z,m M_m)
/// (constants in deg and in.; F_N is up, so an upward load moves the model up).
Deflections StingDeflections(const Loads6& gross, const DeflectionConstants& k);

/// App. B as written: the same loads resolved into the rig's unrolled pitch
/// and yaw planes with the roll omega_R:
///   d_nu  = [K_a,N F_N + K_a,m M_m] cos w - [K_p,Y F_Y + K_p,n M_n] sin w
///   d_eta = [K_p,Y F_Y + K_p,n M_n] cos w + [K_a,N F_N + K_a,m M_m] sin w
///   dY_B = K_Y,Y [F_Y cos w + F_N sin w] + K_Y,n [M_n cos w + M_m sin w]
///   dZ_B = K_Z,N [F_N cos w - F_Y sin w] + K_Z,m [M_m cos w - M_n sin w]  (up)
///   d_omega = K_phi,l M_l
struct ReportDeflections {
  double dnu = 0.0, deta = 0.0, domega = 0.0;  ///< rad
  double dy_in = 0.0;
  double dz_up_in = 0.0;  ///< upward (the report's Delta Z_B sign, docs/rig.md)
};
ReportDeflections AppBDeflections(const Loads6& gross, const DeflectionConstants& k,
                                  double omega_R_rad);

/// App. A's CTS rig physical parameters, derived from the geometry so that
/// the report's chain puts the cg where the physical chain does at zero rig
/// angles and zero roll: X_PITC, Y_PITC, Z_PITC (pitch centre to balance face
/// along, and to the balance centreline across, the balance axis), l_1,R,
/// l_2,R, d_R, l_3,R (in.) and X_m (nose to cg, model).
struct ReportRigParameters {
  double X_PITC = 0.0, Y_PITC = 0.0, Z_PITC = 0.0;
  double l1R = 0.0, l2R = 0.0, dR = 0.0, l3R = 0.0;
  double X_m = 0.0;
};

/// Points of the installation in rig axes (in.), for clearance and contact.
struct InstallationPoints {
  Vec3 pitch_center, yaw_center, roll_face, knuckle, balance_face, bec, cg, nose, base;
  Mat3 R_BR;
  Mat3 R_H1R;  ///< pitched head: its Y is the pitch axis, its Z the yaw axis
  Mat3 R_H2R;  ///< yawed head: its X is the roll axis
};

/// Moments of the gross loads about the CTS gears (Section 3.3 critical
/// moment) and the bending moment at the sting root (roll face).
struct GearMoments {
  double pitch_inlb = 0.0;       ///< about the pitch axis through the pitch centre
  double yaw_inlb = 0.0;         ///< about the yaw axis through the yaw centre
  double sting_root_inlb = 0.0;  ///< bending at the roll face, perpendicular to the roll axis
};

class CtsKinematics {
 public:
  explicit CtsKinematics(const RigSetup& setup);

  /// The physical chain: model pose from the drives and the deflections.
  ModelPose Forward(const RigPose& rig, const Deflections& d) const;
  InstallationPoints Points(const RigPose& rig, const Deflections& d) const;

  /// The drives that put the model at `target` with deflections `d`, exactly
  /// (closed form). Roll is taken in (-180, 180] deg, or within 180 deg of
  /// `roll_near_rad` when given (so that a trajectory's roll command does not
  /// jump by 360 deg). Requires |eta_R| < 90 deg.
  RigPose InverseExact(const ModelPose& target, const Deflections& d,
                       std::optional<double> roll_near_rad = std::nullopt) const;

  /// App. K Sections A and B as written: rig angles from the store attitude
  /// to the wind (nu_t, eta_t, omega_t) with the prebend removed from the
  /// pitch-yaw part and roll set separately, omega_R = omega_t - d_omega;
  /// linear coordinates from Delta X_R,1..5 and the linear deflections
  /// (docs/rig.md for the two sign decisions).
  RigPose InverseReport(const Vec3& p_cg_R_in, const core::PitchYawRoll& attitude_t,
                        const ReportDeflections& d) const;
  /// The cg position the report's chain gives for rig angles (nu_R, eta_R)
  /// and store attitude to the wind: what the touch job solves for.
  Vec3 ReportCgOffset(const RigPose& rig, const core::PitchYawRoll& attitude_t,
                      const ReportDeflections& d) const;

  GearMoments Moments(const RigPose& rig, const Deflections& d, const Loads6& gross) const;

  const ReportRigParameters& report_parameters() const { return report_; }
  /// X_m,t = X_BF + X_m,ec - X_m: balance electrical centre to cg, +X_B, in.
  double x_bec_to_cg_in() const { return x_mt_; }
  double model_length_in() const { return length_m_; }
  double model_radius_in() const { return radius_m_; }
  double model_nose_to_cg_in() const { return x_m_; }

 private:
  double a_py_;        ///< pitch centre to yaw centre
  Vec3 roll_axis_H2_;  ///< o: a point of the roll axis, yawed-head axes
  double roll_face_;   ///< along the roll axis from o's foot
  double knuckle_;
  double bend_to_bf_;  ///< knuckle to balance face along the balance axis
  double x_bf_, x_m_ec_, x_mt_, y_m_, z_m_, x_m_;
  double length_m_, radius_m_;
  Mat3 bend_;  ///< TME(psi_S, theta_S, 0, 2)
  double psi_s_, theta_s_;
  ReportRigParameters report_;
};

/// Store attitude to the wind (App. J), exactly: core/frames.hpp.
using core::AttitudeToWindExact;
/// App. J as written: nu_t = nu_I + atan(Zdot / (Xdot + U_A)),
/// eta_t = eta_I - atan(Ydot / ((Xdot + U_A) cos nu_I - Zdot sin nu_I)), omega_t = omega_I.
core::PitchYawRoll AttitudeToWindReport(const Mat3& R_BI, const Vec3& v_cg_I_fps, double U_A_fps);

/// Angle of the rotation R_a R_b^T (the attitude error between two
/// attitudes), rad; and the angle between their body X axes (pointing), rad.
double RotationAngle(const Mat3& R_a, const Mat3& R_b);
double PointingAngle(const Mat3& R_a, const Mat3& R_b);

}  // namespace storesep::rig
