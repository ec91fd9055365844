#pragma once
// Constants and unit conversions, written as the Vol. II report writes them so
// that an expression can be checked against the report by eye.
#include <numbers>

namespace storesep::core {

/// Standard acceleration of gravity used throughout Vol. II (m = Wt / 32.174), ft/s^2.
inline constexpr double kGravity_fps2 = 32.174;
/// sqrt(gamma * R) for air in ft/(s sqrt(degR)): U_A = 49.021 M sqrt(T_A) (App. A).
inline constexpr double kSpeedOfSoundFactor = 49.021;
/// Ratio of specific heats of air (rho_A = 1.4 p_A M^2 / U_A^2, App. A).
inline constexpr double kGammaAir = 1.4;
/// Sea-level standard pressure of the 1975 standard atmosphere fit in App. A, psf.
inline constexpr double kSeaLevelPressure_psf = 2116.216;

inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;
inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;
inline constexpr double kInPerFt = 12.0;

constexpr double DegToRad(double deg) { return deg * kRadPerDeg; }
constexpr double RadToDeg(double rad) { return rad * kDegPerRad; }

}  // namespace storesep::core
