#pragma once
// The six body-axis aerodynamic coefficients in the sign convention of the
// Vol. II nomenclature: CN along -Z_B, CY along +Y_B, CA along -X_B; Cl, Cm, Cn
// about +X_B, +Y_B, +Z_B (Cl on l3, Cm on l1, Cn on l2).
#include <array>
#include <cmath>

namespace storesep::core {

struct Coefficients {
  double CN = 0.0;
  double CY = 0.0;
  double CA = 0.0;
  double Cl = 0.0;
  double Cm = 0.0;
  double Cn = 0.0;

  static constexpr int kSize = 6;

  std::array<double, kSize> ToArray() const { return {CN, CY, CA, Cl, Cm, Cn}; }
  static Coefficients FromArray(const std::array<double, kSize>& a) {
    return {a[0], a[1], a[2], a[3], a[4], a[5]};
  }
  bool AllFinite() const {
    return std::isfinite(CN) && std::isfinite(CY) && std::isfinite(CA) && std::isfinite(Cl) &&
           std::isfinite(Cm) && std::isfinite(Cn);
  }

  friend Coefficients operator+(const Coefficients& a, const Coefficients& b) {
    return {a.CN + b.CN, a.CY + b.CY, a.CA + b.CA, a.Cl + b.Cl, a.Cm + b.Cm, a.Cn + b.Cn};
  }
  friend Coefficients operator-(const Coefficients& a, const Coefficients& b) {
    return {a.CN - b.CN, a.CY - b.CY, a.CA - b.CA, a.Cl - b.Cl, a.Cm - b.Cm, a.Cn - b.Cn};
  }
  friend Coefficients operator*(double s, const Coefficients& a) {
    return {s * a.CN, s * a.CY, s * a.CA, s * a.Cl, s * a.Cm, s * a.Cn};
  }
};

/// Names of the six coefficients in record and CSV columns, in ToArray order.
inline constexpr std::array<const char*, Coefficients::kSize> kCoefficientNames = {
    "CN", "CY", "CA", "Cl", "Cm", "Cn"};

}  // namespace storesep::core
