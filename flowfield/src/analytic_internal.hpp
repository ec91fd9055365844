#pragma once
// Helper functions of the analytic fields (docs/flowfield.md, "Interference:
// the common form"), shared by analytic.cpp and analytic_shapes.cpp.
#include <cmath>

namespace storesep::flowfield::internal {

/// D(z; z0, L) = (z0^2 + L^2) / ((z + z0)^2 + L^2): 1 at carriage, ~ 1 / z^2 far below.
inline double Decay(double z, double z0, double L) {
  const double zz = z + z0;
  return (z0 * z0 + L * L) / (zz * zz + L * L);
}
/// dD/dz (per ft).
inline double DecaySlope(double z, double z0, double L) {
  const double zz = z + z0;
  return -2.0 * zz * Decay(z, z0, L) / (zz * zz + L * L);
}
/// E(z; lam) = 2 / (1 + exp(z / lam)): 1 at carriage with slope -1 / (2 lam), 0 far below.
inline double NearDecay(double z, double lam) { return 2.0 / (1.0 + std::exp(z / lam)); }
/// Y(y; l) = 1 / (1 + (y / l)^2).
inline double Lateral(double y, double l) {
  const double yl = y / l;
  return 1.0 / (1.0 + yl * yl);
}

}  // namespace storesep::flowfield::internal
