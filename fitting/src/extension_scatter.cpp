// The scatter of a captive record's readings (extension.hpp, ReadingScatter;
// docs/extension.md, "Uncertainty band").
#include <algorithm>
#include <cmath>

#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

using internal::At;
using internal::kMeasured;

namespace {

/// Fraction of the smallest squared residuals kept by the trimmed scale
/// (TrimmedSigma): the largest tenth, where a kink the segments did not
/// catch lands, is left out.
constexpr double kKeptFraction = 0.9;

/// Whether the ejectors push at `row` (either force nonzero); false if the
/// record has no ejector columns.
bool EjectorsOn(const core::TrajectoryRecord& record, std::size_t row) {
  for (const char* c : {"fe1_lb", "fe2_lb"}) {
    const auto it = record.columns.find(c);
    if (it != record.columns.end() && it->second.at(row) != 0.0) return true;
  }
  return false;
}

/// The times of the rig's repositions (/rig events 4 and 5: the balance
/// reads from a new sting setting after them).
std::vector<double> RepositionTimes(const core::TrajectoryRecord& record) {
  std::vector<double> out;
  const auto rig = record.aux.find("rig");
  if (rig == record.aux.end() || !rig->second.columns.count("event") ||
      !rig->second.columns.count("t_s"))
    return out;
  const std::vector<double>& event = rig->second.column("event");
  const std::vector<double>& t = rig->second.column("t_s");
  for (std::size_t i = 0; i < event.size(); ++i)
    if (event[i] == 4.0 || event[i] == 5.0) out.push_back(t[i]);
  return out;
}

/// The readings (rows with data_point = 1 after release), split into runs
/// between the events the record holds: an ejector cut-off (or start)
/// between two readings, a reposition of the rig before a reading.
std::vector<std::vector<std::size_t>> ReadingSegments(const core::TrajectoryRecord& captive) {
  const std::vector<double>& data = captive.column("data_point");
  const std::vector<double>& t = captive.column("t_s");
  const std::vector<double> repositions = RepositionTimes(captive);
  std::vector<std::vector<std::size_t>> out;
  std::size_t previous = 0;
  for (std::size_t i = 0; i < captive.size(); ++i) {
    if (data[i] != 1.0 || !(t[i] > 0.0)) continue;
    bool split = out.empty() || EjectorsOn(captive, i) != EjectorsOn(captive, previous);
    for (const double tr : repositions) split = split || (tr > t[previous] && tr <= t[i]);
    if (split) out.emplace_back();
    out.back().push_back(i);
    previous = i;
  }
  return out;
}

/// Lagrange weights at t[2] of the cubic through t[0], t[1], t[3], t[4]
/// (w[2] unused, 0).
std::array<double, 5> CubicWeights(const std::array<double, 5>& t) {
  std::array<double, 5> w{};
  for (std::size_t j = 0; j < 5; ++j) {
    if (j == 2) continue;
    double l = 1.0;
    for (std::size_t m = 0; m < 5; ++m)
      if (m != j && m != 2) l *= (t[2] - t[m]) / (t[j] - t[m]);
    w[j] = l;
  }
  return w;
}

/// The standard deviation of normal residuals z (each already divided by
/// its own standard deviation factor) from the smallest m = ceil(0.9 n) of
/// their squares: sigma^2 = mean(kept z^2) / c, c = E[z^2 | |z| < a] / sigma^2
/// = 1 - 2 a phi(a) / p for the kept fraction p = m / n, a = Phi^-1((1 + p) / 2)
/// (a trimmed variance: robust to a tenth of wild residuals, about twice
/// as efficient as the median absolute deviation).
double TrimmedSigma(std::vector<double> z) {
  for (double& v : z) v *= v;
  std::sort(z.begin(), z.end());
  const std::size_t n = z.size();
  const std::size_t m = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::ceil(kKeptFraction * static_cast<double>(n))));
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

}  // namespace

core::Coefficients ReadingScatter(const core::TrajectoryRecord& captive) {
  std::array<std::vector<double>, 6> scaled;  // r_k / sqrt(1 + sum w^2)
  for (const std::vector<std::size_t>& rows : ReadingSegments(captive)) {
    for (std::size_t k = 2; k + 2 < rows.size(); ++k) {
      std::array<double, 5> t;
      for (std::size_t j = 0; j < 5; ++j) t[j] = At(captive, "t_s", rows[k - 2 + j]);
      if (!(t[0] < t[1] && t[1] < t[2] && t[2] < t[3] && t[3] < t[4])) continue;
      const std::array<double, 5> w = CubicWeights(t);
      double factor = 1.0;
      for (const double x : w) factor += x * x;
      for (std::size_t c = 0; c < 6; ++c) {
        double r = At(captive, kMeasured[c], rows[k]);
        for (std::size_t j = 0; j < 5; ++j)
          if (j != 2) r -= w[j] * At(captive, kMeasured[c], rows[k - 2 + j]);
        scaled[c].push_back(r / std::sqrt(factor));
      }
    }
  }
  std::array<double, 6> sigma{};
  for (std::size_t c = 0; c < 6; ++c)
    sigma[c] = scaled[c].empty() ? 0.0 : TrimmedSigma(scaled[c]);
  return core::Coefficients::FromArray(sigma);
}

}  // namespace storesep::fitting
