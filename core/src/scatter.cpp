#include "storesep/core/scatter.hpp"

#include <algorithm>
#include <cmath>

namespace storesep::core {

CubicResidualStencil MiddleFromCubic(const std::array<double, 5>& x) {
  CubicResidualStencil out;
  double sum = 0.0;
  for (std::size_t j = 0; j < 5; ++j) {
    double l = 1.0;
    if (j != 2) {
      for (std::size_t m = 0; m < 5; ++m)
        if (m != j && m != 2) l *= (x[2] - x[m]) / (x[j] - x[m]);
    }
    out.w[j] = j == 2 ? 1.0 : -l;
    sum += out.w[j] * out.w[j];
  }
  out.scale = 1.0 / std::sqrt(sum);
  return out;
}

double TrimmedScale(std::vector<double> z) {
  if (z.empty()) return 0.0;
  for (double& v : z) v *= v;
  std::sort(z.begin(), z.end());
  const std::size_t n = z.size();
  const std::size_t m = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::ceil(kTrimmedScaleKept * static_cast<double>(n))));
  double mean = 0.0;
  for (std::size_t k = 0; k < m; ++k) mean += z[k] / static_cast<double>(m);
  if (m == n) return std::sqrt(mean);
  const double p = static_cast<double>(m) / static_cast<double>(n);
  double a = 1.5;  // Newton on erf(a / sqrt 2) = p
  for (int it = 0; it < 50; ++it) {
    const double f = std::erf(a / std::sqrt(2.0)) - p;
    a -= f / (std::sqrt(2.0 / M_PI) * std::exp(-0.5 * a * a));
  }
  const double phi = std::exp(-0.5 * a * a) / std::sqrt(2.0 * M_PI);
  return std::sqrt(mean / (1.0 - 2.0 * a * phi / p));
}

}  // namespace storesep::core
