#pragma once
// `storesep fit` (issue 6; docs/fitting.md, "storesep fit"): an interference
// model fitted to a grid set, written as a self-contained model file. Exit
// codes of DESIGN.md section 4: 0 success, 1 the fit failed, 2 bad input or
// usage.
#include <string>
#include <vector>

#include "storesep/core/config.hpp"
#include "storesep/fitting/fit.hpp"

namespace storesep::apps {

struct FitArgs {
  /// Grid sets (.h5 or .csv): total or interference coefficients; more than
  /// one are fitted together (a grid and the points `plan-grid` asked for).
  std::vector<std::string> grids;
  std::string free_stream;  ///< free-air grid set the grid is reduced with (embedded in the model)
  std::string output;       ///< model file to write
  std::string family = "direct-expansion";
  std::string free_stream_axes = "alpha_beta";  ///< or "cruciform" (FreeStreamAxes)
  /// "on" or "off": FreeStreamTableOptions::smoothing of the embedded free
  /// stream (alpha_beta tables; a cruciform table is not smoothed), used for
  /// the reduction of the grid too. Off by default: on the demo's rig
  /// free-air set it made the extension worse (docs/flowfield.md).
  std::string free_stream_smoothing = "on";
  std::string loss = "huber";                   ///< huber, cauchy or least_squares
  int folds = 5;                                ///< k-fold cross-validation (0: none)
  /// > 0: the wall-clock budget of the basis selection (closed-form ridge
  /// cross-validation over basis sizes, NLopt over decay length and
  /// regularisation; FitOptions::selection_time_budget_s), which runs by
  /// default with its own budget.
  double time_budget_s = 0.0;
  /// FitOptions::max_memory_mb: the fit's memory estimate may not exceed it.
  double max_memory_mb = fitting::FitOptions{}.max_memory_mb;
  /// The points each grid file (and the free-air file) may hold.
  std::size_t max_grid_points = core::kDefaultMaxGridPoints;
  bool json = false;
};

int FitCommand(const FitArgs& args);

}  // namespace storesep::apps
