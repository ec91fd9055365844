// The greedy grid plan (grid_plan.hpp).
#include "storesep/fitting/grid_plan.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace storesep::fitting {

namespace {

/// Per coefficient 1 / G_c^2 (G_c the largest interference the grid saw),
/// 0 for a coefficient the grid saw none of.
std::array<double, 6> Weights(const ModelFormError& error) {
  std::array<double, 6> w{};
  for (int c = 0; c < 6; ++c) w[c] = error.cap[c][0] > 0.0 ? 1.0 / (error.cap[c][0] * error.cap[c][0]) : 0.0;
  return w;
}

/// Each path pose, and moved by +- its half-width along each coordinate.
std::vector<PlannedPoint> Candidates(const std::vector<double>& t_s,
                                     const std::vector<PoseVector>& path,
                                     const std::vector<PoseVector>& half_width) {
  std::vector<PlannedPoint> out;
  for (std::size_t k = 0; k < path.size(); ++k) {
    out.push_back({path[k], t_s[k], 0.0});
    for (int d = 0; d < 6; ++d) {
      if (!(half_width[k][d] > 0.0)) continue;
      for (const double s : {-1.0, 1.0}) {
        PoseVector q = path[k];
        q[d] += s * half_width[k][d];
        out.push_back({q, t_s[k], 0.0});
      }
    }
  }
  return out;
}

}  // namespace

GridPlan PlanGrid(const std::vector<double>& t_s, const std::vector<PoseVector>& path,
                  const std::vector<PoseVector>& half_width, const ModelFormError& error,
                  const GridPlanOptions& options) {
  if (options.budget < 1) throw std::invalid_argument("plan-grid: the budget must be >= 1");
  if (error.empty())
    throw std::invalid_argument("plan-grid: the model has no model-form error to plan with");
  if (t_s.size() != path.size() || half_width.size() != path.size())
    throw std::invalid_argument("plan-grid: times, path and half-widths differ in length");
  const std::array<double, 6> w = Weights(error);
  // The path's current variance per pose and coefficient, and its caps.
  std::vector<std::array<double, 6>> current(path.size()), z_cap(path.size());
  for (std::size_t k = 0; k < path.size(); ++k) {
    z_cap[k] = error.ZCap(path[k]);
    const std::array<double, 6> s = error.ExtrapolationSigma(path[k]).ToArray();
    for (int c = 0; c < 6; ++c) current[k][c] = s[c] * s[c];
  }
  auto total = [&] {
    double v = 0.0;
    for (const auto& a : current)
      for (int c = 0; c < 6; ++c) v += w[c] * a[c];
    return v;
  };
  GridPlan plan;
  plan.variance_before = total();
  std::vector<PlannedPoint> candidates = Candidates(t_s, path, half_width);
  plan.candidates = static_cast<int>(candidates.size());
  if (options.reachable) {
    const auto end = std::remove_if(candidates.begin(), candidates.end(), [&](const PlannedPoint& p) {
      return !options.reachable(p.pose);
    });
    plan.unreachable = static_cast<int>(candidates.end() - end);
    candidates.erase(end, candidates.end());
  }
  std::vector<char> taken(candidates.size(), 0);
  for (int n = 0; n < options.budget; ++n) {
    double best_gain = 0.0;
    std::size_t best = candidates.size();
    for (std::size_t j = 0; j < candidates.size(); ++j) {
      if (taken[j]) continue;
      double gain = 0.0;
      for (std::size_t k = 0; k < path.size(); ++k) {
        const std::array<double, 6> v = error.VarianceFrom(path[k], candidates[j].pose, z_cap[k]);
        for (int c = 0; c < 6; ++c) gain += w[c] * std::max(0.0, current[k][c] - v[c]);
      }
      if (gain > best_gain) best_gain = gain, best = j;
    }
    if (best == candidates.size()) break;  // nothing left to gain
    taken[best] = 1;
    candidates[best].gain = best_gain;
    plan.points.push_back(candidates[best]);
    for (std::size_t k = 0; k < path.size(); ++k) {
      const std::array<double, 6> v = error.VarianceFrom(path[k], candidates[best].pose, z_cap[k]);
      for (int c = 0; c < 6; ++c) current[k][c] = std::min(current[k][c], v[c]);
    }
  }
  plan.variance_after = total();
  return plan;
}

}  // namespace storesep::fitting
