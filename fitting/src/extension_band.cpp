// The uncertainty band of an extension: percentiles of the ensemble members'
// series (internal/extension_stages.hpp; docs/extension.md, "Uncertainty band").
#include <algorithm>
#include <cmath>

#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting::internal {

namespace {

/// Percentile p in [0, 1] of sorted values, linear between order statistics.
double Percentile(const std::vector<double>& sorted, double p) {
  const double pos = p * static_cast<double>(sorted.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  if (i + 1 >= sorted.size()) return sorted.back();
  const double f = pos - static_cast<double>(i);
  return sorted[i] + f * (sorted[i + 1] - sorted[i]);
}

}  // namespace

ExtensionBand FormBand(const std::vector<double>& t_s, const std::vector<SeriesSink>& series) {
  ExtensionBand band;
  band.members = static_cast<int>(series.size());
  band.t_s = t_s;
  for (std::size_t q = 0; q < 6; ++q) {
    band.lo[q].resize(band.t_s.size());
    band.median[q].resize(band.t_s.size());
    band.hi[q].resize(band.t_s.size());
  }
  std::vector<double> values(series.size());
  for (std::size_t j = 0; j < band.t_s.size(); ++j) {
    for (std::size_t q = 0; q < 6; ++q) {
      for (std::size_t i = 0; i < values.size(); ++i) {
        values[i] = Interpolate(series[i].t, series[i].values[q], band.t_s[j]);
      }
      std::sort(values.begin(), values.end());
      band.lo[q][j] = Percentile(values, 0.025);
      band.median[q][j] = Percentile(values, 0.5);
      band.hi[q][j] = Percentile(values, 0.975);
    }
  }
  return band;
}

}  // namespace storesep::fitting::internal
