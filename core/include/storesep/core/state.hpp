#pragma once
// The integrator outputs P1..P21 of Vol. II App. C and I, Section D.
#include <Eigen/Core>

namespace storesep::core {

inline constexpr int kStateSize = 21;
using StateVector = Eigen::Matrix<double, kStateSize, 1>;

/// 0-based indices of the report's P1..P21.
namespace state {
inline constexpr int kU = 0;   ///< P1 u, body-axis cg velocity, ft/s
inline constexpr int kV = 1;   ///< P2 v
inline constexpr int kW = 2;   ///< P3 w
inline constexpr int kXI = 3;  ///< P4 X_I, cg position in inertial axes, ft
inline constexpr int kYI = 4;  ///< P5 Y_I
inline constexpr int kZI = 5;  ///< P6 Z_I
inline constexpr int kP = 6;   ///< P7 p, body rates, rad/s
inline constexpr int kQ = 7;   ///< P8 q
inline constexpr int kR = 8;   ///< P9 r
/// P10..P18: TOBODY = R_BI stored column by column (P10 = T(1,1), P11 = T(2,1),
/// P12 = T(3,1), P13 = T(1,2), ...), which is exactly Eigen's column-major layout.
inline constexpr int kTobody = 9;
inline constexpr int kUHook = 18;  ///< P19 u_B, rotation-center (hook) velocity, ft/s
inline constexpr int kVHook = 19;  ///< P20 v_B
inline constexpr int kWHook = 20;  ///< P21 w_B
}  // namespace state

}  // namespace storesep::core
