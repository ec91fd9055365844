#pragma once
// Axis-system transformations, Vol. II App. M (TME) and the angle extractions of
// App. A and App. C. Naming follows docs/conventions.md: R_BI converts a vector
// expressed in I into B (v_B = R_BI * v_I); it is the report's TOBODY.
#include <Eigen/Core>

namespace storesep::core {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// Rotation sequence argument of TME (App. M).
enum class Sequence {
  kPitchYawRoll = 1,  ///< pitch a, then yaw a1, then roll a2 (the rig's nu, eta, omega)
  kEuler = 2,         ///< yaw a, then pitch a1, then roll a2 (psi, theta, phi)
};

/// TME(a, a1, a2, seq) of Vol. II App. M: the matrix that converts reference-axis
/// components into the rotated (body) axes after the three rotations, angles in rad.
/// For kPitchYawRoll it is R_x(a2) R_z(a1) R_y(a); for kEuler R_x(a2) R_y(a1) R_z(a).
Mat3 Tme(double a, double a1, double a2, Sequence seq);

/// atan2(y, x) through asin, within 3 ulp of std::atan2 (tests/core/frames_test.cpp):
/// the angle extractions run at every aero sample, and Debian 12's glibc
/// atan2 costs 3 times its asin (23 against 7 ns, measured by hand). Zeros,
/// infinities, NaN and extreme magnitudes go to std::atan2.
double Atan2(double y, double x);

/// Euler yaw-pitch-roll angles, rad.
struct EulerAngles {
  double psi = 0.0;
  double theta = 0.0;
  double phi = 0.0;
};

/// Pitch-yaw-roll angles as the CTS rig sets them (nu pitch, eta yaw, omega roll), rad.
struct PitchYawRoll {
  double nu = 0.0;
  double eta = 0.0;
  double omega = 0.0;
};

/// Euler angles of the body relative to the reference axes from R_BRef (App. C):
/// theta = asin(-T13), psi = atan2(T12, T11), phi = atan2(T23, T33).
/// The report's psi = asin(T12 / cos theta) is replaced by the equivalent atan2
/// form, which keeps the quadrant for |psi| > 90 deg.
EulerAngles EulerFromMatrix(const Mat3& R_BRef);

/// Pitch-yaw-roll angles from R_BRef (App. A and C): eta = asin(T12),
/// nu = atan2(-T13, T11), omega = atan2(-T32, T22).
PitchYawRoll PitchYawRollFromMatrix(const Mat3& R_BRef);

/// The skew matrix [w x] such that [w x] v = w x v.
Mat3 Skew(const Vec3& w);

/// Store attitude to the wind (App. J) with the induced angles of the cg
/// velocity, exactly: R_BW = R_BI R_VI^T, where V is the pitch-yaw frame
/// whose X is the store's velocity relative to the air, (U_A + Xdot_I,
/// Ydot_I, Zdot_I). A CTS model at R_BR = R_BW in the tunnel sees the
/// relative wind from the same body direction as the store in flight.
/// Throws std::invalid_argument for a zero air speed.
Mat3 AttitudeToWindExact(const Mat3& R_BI, const Vec3& v_cg_I_fps, double U_A_fps);

}  // namespace storesep::core
