#pragma once
// Model selection with NLopt (issue 6): the decay length and the
// regularisation weight chosen by minimising the k-fold cross-validated
// error with a derivative-free optimiser within a time budget.
#include <string>

#include "storesep/fitting/fit.hpp"

namespace storesep::fitting {

struct SelectionOptions {
  /// Wall-clock budget for the search, s (> 0). The best point so far is
  /// returned when it runs out (a fit in progress is finished first).
  double time_budget_s = 60.0;
  int max_evaluations = 40;  ///< CV fits at most
  /// Search box: decay length L in ft and regularisation weight lambda
  /// (searched in log10).
  double min_decay_length_ft = 0.1, max_decay_length_ft = 8.0;
  double min_regularisation = 1e-8, max_regularisation = 1e2;
  bool IsValid(std::string* why) const;
};

struct SelectionResult {
  FitOptions best;        ///< the base options with the chosen L and lambda
  double best_score = 0;  ///< mean over coefficients of cv_rms / the base fit's noise estimate
  int evaluations = 0;
  double seconds = 0;
  std::string termination;  ///< NLopt's result, or "time budget"
};

/// LN_BOBYQA over (log10 L, log10 lambda) starting from `base`; each
/// evaluation is a FitInterference with base.cv_folds (>= 2 required) and no
/// covariance. Throws std::invalid_argument for invalid options.
SelectionResult SelectHyperParameters(const flowfield::GridSet& interference,
                                      const FitOptions& base, const SelectionOptions& options = {});

}  // namespace storesep::fitting
