#include "storesep/core/atmosphere.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/core.h>

#include "storesep/core/units.hpp"

namespace storesep::core {

FreeStream StandardAtmosphere(double altitude_ft, double mach) {
  if (!std::isfinite(altitude_ft) || altitude_ft < 0.0 || altitude_ft > kAtmosphereCeiling_ft) {
    throw std::invalid_argument(fmt::format(
        "altitude {} ft is outside the App. A standard-atmosphere fit (0 to {} ft)", altitude_ft,
        kAtmosphereCeiling_ft));
  }
  if (!std::isfinite(mach) || mach <= 0.0) {
    throw std::invalid_argument(fmt::format("Mach number must be positive (got {})", mach));
  }
  FreeStream fs;
  fs.altitude_ft = altitude_ft;
  fs.mach = mach;
  // h' in km of geopotential altitude: 6356.766 km is the earth radius of the
  // 1975 standard, 2.0855532e7 ft the same radius in feet.
  fs.geopotential_km = 6.356766e3 * altitude_ft / (2.0855532e7 + altitude_ft);
  const double hp = fs.geopotential_km;
  if (hp < 11.0) {
    fs.T_R = 518.67 - 11.7 * hp;  // 6.5 K/km lapse = 11.7 deg R/km
    fs.p_psf = kSeaLevelPressure_psf * std::pow(1.0 - 0.0225577 * hp, 5.2559);
  } else {
    fs.T_R = 389.97;
    fs.p_psf = 472.677 * std::exp(-0.157688 * (hp - 11.0));
  }
  fs.U_fps = kSpeedOfSoundFactor * mach * std::sqrt(fs.T_R);
  fs.rho_slugft3 = kGammaAir * fs.p_psf * mach * mach / (fs.U_fps * fs.U_fps);
  fs.q_psf = 0.5 * fs.rho_slugft3 * fs.U_fps * fs.U_fps;
  return fs;
}

}  // namespace storesep::core
