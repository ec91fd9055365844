#include "storesep/core/frames.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace storesep::core {

Mat3 Tme(double a, double a1, double a2, Sequence seq) {
  const double ca = std::cos(a), sa = std::sin(a);
  const double c1 = std::cos(a1), s1 = std::sin(a1);
  const double c2 = std::cos(a2), s2 = std::sin(a2);
  Mat3 T;
  if (seq == Sequence::kPitchYawRoll) {
    // App. M, TME(a, a1, a2, 1) row by row: a pitch, a1 yaw, a2 roll.
    T << ca * c1, s1, -sa * c1,                          //
        s2 * sa - c2 * ca * s1, c2 * c1, c2 * sa * s1 + ca * s2,  //
        s2 * ca * s1 + c2 * sa, -s2 * c1, c2 * ca - s2 * s1 * sa;
  } else {
    // Euler yaw a (psi), pitch a1 (theta), roll a2 (phi): R_x(phi) R_y(theta) R_z(psi).
    T << c1 * ca, c1 * sa, -s1,                          //
        s2 * s1 * ca - c2 * sa, s2 * s1 * sa + c2 * ca, s2 * c1,  //
        c2 * s1 * ca + s2 * sa, c2 * s1 * sa - s2 * ca, c2 * c1;
  }
  return T;
}

double Atan2(double y, double x) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double big = std::max(ax, ay), small = std::min(ax, ay);
  // Squares that neither overflow nor lose the smaller one to underflow
  // (and no zero, infinity or NaN): else the library's.
  if (!(big < 1e150 && small > 1e-150)) return std::atan2(y, x);
  const double r = std::sqrt(ax * ax + ay * ay);
  // asin of the smaller side over r: at most 45 deg, where asin's slope is
  // at most sqrt(2), so the quotient's rounding costs about an ulp.
  const double a = ay <= ax ? std::asin(ay / r) : M_PI_2 - std::asin(ax / r);
  return std::copysign(x < 0.0 ? M_PI - a : a, y);
}

EulerAngles EulerFromMatrix(const Mat3& T) {
  // App. C, Euler orientation; asin argument clamped against round-off past 1.
  EulerAngles e;
  e.theta = std::asin(std::clamp(-T(0, 2), -1.0, 1.0));
  e.psi = Atan2(T(0, 1), T(0, 0));
  e.phi = Atan2(T(1, 2), T(2, 2));
  return e;
}

PitchYawRoll PitchYawRollFromMatrix(const Mat3& T) {
  // App. C, pitch, yaw, roll orientation.
  PitchYawRoll a;
  a.eta = std::asin(std::clamp(T(0, 1), -1.0, 1.0));
  a.nu = std::atan2(-T(0, 2), T(0, 0));
  a.omega = std::atan2(-T(2, 1), T(1, 1));
  return a;
}

Mat3 Skew(const Vec3& w) {
  Mat3 S;
  S << 0.0, -w.z(), w.y(),  //
      w.z(), 0.0, -w.x(),   //
      -w.y(), w.x(), 0.0;
  return S;
}

Mat3 AttitudeToWindExact(const Mat3& R_BI, const Vec3& v_cg_I_fps, double U_A_fps) {
  const Vec3 v = Vec3(U_A_fps, 0.0, 0.0) + v_cg_I_fps;
  const double n = v.norm();
  if (!(n > 0.0)) throw std::invalid_argument("attitude to the wind: zero air speed");
  const Vec3 u = v / n;
  // X of TME(a, b, 0, 1) in the reference axes is (cos a cos b, sin b, -sin a cos b).
  const double b = std::asin(std::clamp(u.y(), -1.0, 1.0));
  const double a = std::atan2(-u.z(), u.x());
  return R_BI * Tme(a, b, 0.0, Sequence::kPitchYawRoll).transpose();
}

}  // namespace storesep::core
