#pragma once
// Conditions at the simulated altitude, Vol. II App. A (once-only calculations):
// the 1975 U.S. Standard Atmosphere fit, valid from sea level to 65,800 ft.

namespace storesep::core {

/// Free-stream conditions at the simulated pressure altitude and flight Mach number.
struct FreeStream {
  double altitude_ft = 0.0;      ///< h, simulated pressure altitude
  double geopotential_km = 0.0;  ///< h' = 6356.766 h / (2.0855532e7 + h)
  double mach = 0.0;             ///< M_B
  double T_R = 0.0;              ///< T_A, static temperature, deg R
  double p_psf = 0.0;            ///< p_A, static pressure, psf
  double U_fps = 0.0;            ///< U_A = 49.021 M sqrt(T_A), aircraft velocity
  double rho_slugft3 = 0.0;      ///< rho_A = 1.4 p_A M^2 / U_A^2
  double q_psf = 0.0;            ///< 0.5 rho_A U_A^2, dynamic pressure of the aircraft
};

/// Highest altitude of the App. A fit, ft.
inline constexpr double kAtmosphereCeiling_ft = 65800.0;

/// App. A atmosphere. Throws std::invalid_argument if altitude_ft is outside
/// [0, 65,800] ft or mach is not positive and finite.
FreeStream StandardAtmosphere(double altitude_ft, double mach);

}  // namespace storesep::core
