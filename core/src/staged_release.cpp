#include "storesep/core/staged_release.hpp"

#include <Eigen/Dense>
#include <stdexcept>

namespace storesep::core {

namespace {

// Unknowns x = [a_cg (3), wdot (3), R (3), R_M (3)], body axes.
constexpr int kA = 0, kWdot = 3, kR = 6, kRM = 9;
using Matrix12 = Eigen::Matrix<double, 12, 12>;
using Vector12 = Eigen::Matrix<double, 12, 1>;



/// Which body-axis angular accelerations the option holds at zero (the
/// reaction moment about that axis is then the unknown), per Fig. I-3 and
/// Sections B4A-B6C: e.g. pitch only holds pdot = rdot = 0 (hence p = r = 0).
std::array<bool, 3> HeldRotations(MotionOption m) {
  switch (m) {
    case MotionOption::kPivotPitch: return {true, false, true};
    case MotionOption::kPivotPitchYaw: return {true, false, false};
    case MotionOption::kPivotPitchYawRoll: return {false, false, false};
    case MotionOption::kRailTranslate: return {true, true, true};
    case MotionOption::kRailPitch: return {true, false, true};
    case MotionOption::kRailYaw: return {true, true, false};
    case MotionOption::kRailPitchYaw: return {true, false, false};
    default: return {false, false, false};
  }
}

}  // namespace

RestraintSolution SolveRestrainedMotion(const RestraintInputs& in) {
  if (in.motion == MotionOption::kFree) {
    throw std::logic_error("SolveRestrainedMotion called for free motion");
  }
  const Vec3& r = in.r_o_B;
  const Vec3& w = in.w_B;
  const Mat3 I3 = Mat3::Identity();
  Matrix12 A = Matrix12::Zero();
  Vector12 b = Vector12::Zero();

  // Newton: m a_cg = F + R (Vol. I App. C: F + R = m a).
  A.block<3, 3>(0, kA) = in.mass_slug * I3;
  A.block<3, 3>(0, kR) = -I3;
  b.segment<3>(0) = in.F_B;
  // Euler about the cg: [I] wdot = M - w x [I] w + R_M + (-r_o) x R, the
  // reaction force acting at O, a distance r_o behind the cg.
  A.block<3, 3>(3, kWdot) = in.inertia;
  A.block<3, 3>(3, kR) = Skew(r);
  A.block<3, 3>(3, kRM) = -I3;
  b.segment<3>(3) = in.M_B - w.cross(in.inertia * w);

  // Acceleration of O: a_O = a_cg - wdot x r_o - w x (w x r_o)
  //                        = a_cg + [r_o x] wdot - w x (w x r_o).
  const Vec3 centripetal = w.cross(w.cross(r));
  if (IsPivot(in.motion)) {
    // The pivot moves with the aircraft (Section B3).
    A.block<3, 3>(6, kA) = I3;
    A.block<3, 3>(6, kWdot) = Skew(r);
    b.segment<3>(6) = in.a_aircraft_B + centripetal;
  } else if (IsRail(in.motion)) {
    // The hook slides along the rail (X_P) without friction (C5B: R_P,X = 0);
    // across the rail it moves with the aircraft.
    const Vec3 along = in.R_BP.col(0), across1 = in.R_BP.col(1), across2 = in.R_BP.col(2);
    int row = 6;
    for (const Vec3& n : {across1, across2}) {
      A.block<1, 3>(row, kA) = n.transpose();
      A.block<1, 3>(row, kWdot) = n.transpose() * Skew(r);
      b(row) = n.dot(in.a_aircraft_B + centripetal);
      ++row;
    }
    A.block<1, 3>(row, kR) = along.transpose();
  } else {
    // Ejector plane (C5C): the cg does not accelerate across the X_E-Z_E plane,
    // and the reaction force acts only across it.
    const Vec3 e1 = in.R_BE.col(0), n = in.R_BE.col(1), e2 = in.R_BE.col(2);
    A.block<1, 3>(6, kA) = n.transpose();
    b(6) = n.dot(in.a_aircraft_B);
    A.block<1, 3>(7, kR) = e1.transpose();
    A.block<1, 3>(8, kR) = e2.transpose();
  }

  if (in.motion == MotionOption::kEjectorPlane) {
    // Rotation only about the plane's normal: no angular acceleration about
    // X_E or Z_E, and no reaction moment about the normal.
    const Vec3 e1 = in.R_BE.col(0), n = in.R_BE.col(1), e2 = in.R_BE.col(2);
    A.block<1, 3>(9, kWdot) = e1.transpose();
    A.block<1, 3>(10, kWdot) = e2.transpose();
    A.block<1, 3>(11, kRM) = n.transpose();
  } else {
    const std::array<bool, 3> held = HeldRotations(in.motion);
    for (int i = 0; i < 3; ++i) A(9 + i, (held[i] ? kWdot : kRM) + i) = 1.0;
  }

  const Vector12 x = A.partialPivLu().solve(b);
  RestraintSolution s;
  s.a_cg_B = x.segment<3>(kA);
  s.wdot_B = x.segment<3>(kWdot);
  s.R_B = x.segment<3>(kR);
  s.R_M_B = x.segment<3>(kRM);
  s.a_O_B = s.a_cg_B + Skew(r) * s.wdot_B - centripetal;
  return s;
}

}  // namespace storesep::core
