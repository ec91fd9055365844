#pragma once
// Where a trajectory leaves the region its model's grid covered (issue 15,
// point 3; docs/extension.md, "Coverage"): per pose coordinate (pylon axes:
// x, y, z ft; dpsi, dtheta, dphi deg) the excursion beyond the grid's pose
// box, when it first happens and how far it goes.
#include <array>
#include <limits>
#include <vector>

#include "storesep/fitting/expansion_model.hpp"
#include "storesep/fitting/model_form_error.hpp"

namespace storesep::fitting {

struct TrajectoryCoverage {
  /// Per coordinate: the first time outside the box (NaN: never), the
  /// largest excursion beyond it (ft or deg, 0: never outside) and its time.
  std::array<double, 6> first_outside_t_s{};
  std::array<double, 6> max_excursion{};
  std::array<double, 6> max_excursion_t_s{};
  /// The excursion at every point given, per coordinate.
  std::vector<double> t_s;
  std::array<std::vector<double>, 6> excursion;
  /// The first time any coordinate is outside (NaN: never).
  double FirstOutside() const;
};

/// Pose coordinate names (record column stems), PoseBox order.
inline constexpr std::array<const char*, 6> kCoverageCoordinates = {"x", "y", "z",
                                                                   "dpsi", "dtheta", "dphi"};

/// Excursions of the path (times t_s, poses q) beyond `box`: max(0, min - q,
/// q - max) per coordinate.
TrajectoryCoverage CoverageOf(const std::vector<double>& t_s, const std::vector<PoseVector>& q,
                              const PoseBox& box);

}  // namespace storesep::fitting
