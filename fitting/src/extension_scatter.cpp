// The scatter of a captive record's readings (extension.hpp, ReadingScatter;
// docs/extension.md, "Uncertainty band").
#include <cmath>

#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

using internal::At;
using internal::kMeasured;

core::Coefficients ReadingScatter(const core::TrajectoryRecord& captive) {
  const std::vector<double>& data = captive.column("data_point");
  const std::vector<double>& t = captive.column("t_s");
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < captive.size(); ++i)
    if (data[i] == 1.0 && t[i] > 0.0) rows.push_back(i);
  std::array<double, 6> sum{};
  int n = 0;
  for (std::size_t k = 1; k + 1 < rows.size(); ++k) {
    const double t0 = t[rows[k - 1]], t1 = t[rows[k]], t2 = t[rows[k + 1]];
    if (!(t2 > t0)) continue;
    const double a = (t2 - t1) / (t2 - t0), b = (t1 - t0) / (t2 - t0);
    const double var = 1.0 + a * a + b * b;
    for (std::size_t c = 0; c < 6; ++c) {
      const char* col = kMeasured[c];
      const double r = At(captive, col, rows[k]) -
                       (a * At(captive, col, rows[k - 1]) + b * At(captive, col, rows[k + 1]));
      sum[c] += r * r / var;
    }
    ++n;
  }
  std::array<double, 6> sigma{};
  for (std::size_t c = 0; c < 6; ++c) sigma[c] = n > 0 ? std::sqrt(sum[c] / n) : 0.0;
  return core::Coefficients::FromArray(sigma);
}

}  // namespace storesep::fitting
