#pragma once
// A grid plan that closes the loop (issue 15, point 4; docs/extension.md,
// "Planning the next grid"): the poses where new grid data would shrink the
// extension's band most, by the model-form error's own account.
#include <array>
#include <functional>
#include <vector>

#include "storesep/fitting/model_form_error.hpp"

namespace storesep::fitting {

struct GridPlanOptions {
  int budget = 40;  ///< points to plan (>= 1)
  /// Whether the rig can set a pose (pylon axes); unset: every pose.
  std::function<bool(const PoseVector&)> reachable;
};

struct PlannedPoint {
  PoseVector pose;     ///< pylon axes: x, y, z ft; dpsi, dtheta, dphi deg
  double t_s = 0.0;    ///< the extension's time it was taken from
  double gain = 0.0;   ///< expected reduction of the path's error variance (normalised)
};

struct GridPlan {
  std::vector<PlannedPoint> points;  ///< in the order chosen (largest gain first)
  int candidates = 0;
  int unreachable = 0;  ///< candidates the rig cannot set
  /// The path's normalised extrapolation variance before and after the plan.
  double variance_before = 0.0, variance_after = 0.0;
};

/// Plans up to `options.budget` grid points along an extension. Candidates:
/// each path pose and the pose moved by +- `half_width` (the band's
/// half-width at that time, per coordinate) along each coordinate. With
/// v_c(p | S) = ExtrapolationSigma_c(p)^2 / G_c^2 (G_c the coefficient's
/// largest interference, so that coefficients count alike) summed over the
/// path's poses p and coefficients c, a new point q lowers v to
/// min(v(p | S), v(p | {q})); the greedy plan takes the reachable candidate
/// of largest reduction, adds it to S, and repeats. Stops early when no
/// candidate reduces it.
GridPlan PlanGrid(const std::vector<double>& t_s, const std::vector<PoseVector>& path,
                  const std::vector<PoseVector>& half_width, const ModelFormError& error,
                  const GridPlanOptions& options);

}  // namespace storesep::fitting
