#pragma once
// Fitting the direct-expansion interference model (expansion_model.hpp) to
// grid data with Ceres (issue 6): robust loss, smoothness regularisation,
// parameter covariance, k-fold cross-validation. docs/fitting.md.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "storesep/fitting/expansion_model.hpp"
#include "storesep/fitting/model_form_error.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"

namespace storesep::fitting {

enum class Loss {
  kLeastSquares,  ///< plain sum of squares (for comparison)
  kHuber,         ///< ceres::HuberLoss(huber_delta) on residual / noise scale
  kCauchy,        ///< ceres::CauchyLoss(huber_delta)
};

struct FitOptions {
  /// Shortest z decay length L of the basis, ft (> 0). The others are L r^k.
  /// With select_basis, the start of the search.
  double decay_length_ft = 0.5;
  double decay_ratio = 2.0;  ///< r > 1
  /// Number of z decays; with select_basis, the most tried.
  int z_terms = 5;
  /// Powers per lateral axis (limited by its node count); with select_basis,
  /// the most tried.
  int max_xy_terms = 3;
  /// Squares and products of the attitude angles; with select_basis, allowed
  /// (the selection may drop them, or every attitude term).
  bool quadratic_attitude = true;
  /// Local Gaussian z functions at the grid's z stations (ExpansionBasis);
  /// with select_basis, allowed.
  bool z_bumps = true;
  /// Try an oblique wave (ExpansionBasis::wave): its front position, slope
  /// and width are chosen by minimising the generalised cross-validation
  /// error of a least-squares screening fit of all six coefficients
  /// (NLopt LN_BOBYQA from the best of a coarse scan), and it is kept only
  /// if it lowers that error below the basis without it; with select_basis
  /// the geometry is screened without x powers, must also beat the basis
  /// with them, and the sizes are then selected with the wave in
  /// (docs/fitting.md, "Basis selection"). Needs x at >= 2 and z at >= 3
  /// nodes.
  bool oblique_wave = true;
  /// Smoothness regularisation: (lambda / s^2) sum_m (w_m a_m)^2 added to the
  /// objective sum_i rho(r_i / s), s the noise scale, w_m
  /// ExpansionBasis::SmoothnessWeights(): for least squares the ridge
  /// normal equations (F'F + lambda W^2) a = F'y, whatever the
  /// coefficient's scale (lambda counts like points with unit features).
  /// >= 0. With select_basis, the start of the search.
  double regularisation = 1e-3;
  Loss loss = Loss::kHuber;
  /// Huber / Cauchy scale in units of the noise scale s (1.345: 95 %
  /// efficiency under Gaussian noise).
  double huber_delta = 1.345;
  /// A point whose residual exceeds this many estimated noise sigmas is an
  /// outlier: listed, and left out of the noise estimate and the CV error.
  double outlier_threshold_sigma = 4.0;
  int cv_folds = 5;  ///< k of k-fold cross-validation; 0: none
  std::uint64_t cv_seed = 1;
  bool compute_covariance = true;
  int max_iterations = 50;  ///< Ceres max_num_iterations per solve
  /// Basis selection (docs/fitting.md, "Basis selection"): before the robust
  /// fit, the basis size (z decays, x and y powers, attitude terms none /
  /// linear / quadratic, local z functions, oblique wave), the decay length
  /// and lambda are chosen by minimising the k-fold (selection_folds)
  /// cross-validated error of closed-form ridge fits: a greedy search over
  /// the sizes and NLopt LN_BOBYQA over (log10 L, log10 lambda), with L no
  /// shorter than the grid's mean z spacing. The options above are then the
  /// largest basis tried and the start of the search.
  bool select_basis = true;
  int selection_folds = 5;  ///< >= 2
  /// Wall-clock budget of the selection, s (> 0); the best basis so far is
  /// kept when it runs out.
  double selection_time_budget_s = 30.0;
  /// Poses of a rig grid are not exactly on its nodes (sting deflections,
  /// positioning scatter): values of one pose axis closer than this to
  /// their neighbours form one station (ft for x, y, z; deg for the
  /// attitude angles). An axis with one station is not swept: no basis
  /// functions of it.
  double station_tolerance_ft = 0.1;
  double station_tolerance_deg = 0.5;
  /// Bounded work (issue 18): the memory the fit may take, MiB, estimated
  /// as 8 bytes x (n p + 8 p^2) for n points and p basis functions (the
  /// design matrix, the p x p Grams, factors and six covariances), before
  /// the selection with its largest basis and again with the chosen one.
  /// `storesep fit --max-memory-mb`.
  double max_memory_mb = 4096.0;
  /// Called (if set) as the fit goes: the fraction of the work done, in
  /// [0, 1], and what it is doing ("CN", "cross-validation fold 2 of 5", ...).
  /// Not written to model files.
  std::function<void(double fraction, const std::string& stage)> progress;

  /// False (with the reason in *why) for an impossible value.
  bool IsValid(std::string* why) const;
};

struct CoefficientStats {
  double rms_residual = 0.0;  ///< RMS training residual over inliers
  double cv_rms = 0.0;        ///< k-fold cross-validated RMS over inliers (NaN: no CV)
  double noise_sigma = 0.0;   ///< estimated noise: inlier residuals with dof correction
  /// Points flagged: beyond outlier_threshold_sigma x sqrt(noise^2 + m^2),
  /// m the local model-form misfit their grid neighbours' residuals share
  /// (docs/fitting.md, "Outliers"). Listed in FitResult::outliers.
  std::size_t outliers = 0;
  /// Points beyond the threshold in noise sigmas alone, kept because their
  /// neighbours share the misfit (the model family's, not wild points), and
  /// the largest such local misfit m.
  std::size_t misfit_kept = 0;
  double misfit_max = 0.0;
  /// Model (bias) error: the larger of sqrt(max(0, cv_rms^2 - mean_i
  /// sigma_0^2 / (1 - h_i k/(k-1)))), h_i the leverage of point i, and the
  /// lack of fit at the data poses against a basis that contains the chosen
  /// one and is saturated in z; sigma_0 is that basis's noise estimate
  /// (pure noise; noise_sigma if it cannot be fitted) (docs/fitting.md,
  /// "Uncertainty"); 0 without CV. Added to the prediction sigma
  /// (ExpansionInterference::Sigma).
  double model_error = 0.0;
};

struct Outlier {
  std::size_t row = 0;  ///< 1-based row of the grid set
  int coefficient = 0;  ///< index in core::Coefficients::ToArray order
  double residual = 0.0;
  double residual_sigmas = 0.0;  ///< residual / noise_sigma
};

/// What the basis selection (FitOptions::select_basis) did.
struct BasisSelectionSummary {
  bool done = false;
  /// Mean over the six coefficients of the selection's CV RMS / noise scale.
  double score = 0.0;
  int candidates = 0;  ///< (basis, L, lambda) combinations scored
  double seconds = 0.0;
  std::string termination;  ///< "converged", "time budget", ...
  std::string chosen;       ///< the chosen basis in words
};

struct FitResult {
  std::shared_ptr<const ExpansionInterference> model;
  std::array<CoefficientStats, 6> stats;  ///< CN, CY, CA, Cl, Cm, Cn
  std::vector<Outlier> outliers;
  std::size_t points = 0;
  int parameters_per_coefficient = 0;
  double fit_seconds = 0.0;
  std::string termination;  ///< Ceres's brief report of the last solve, per coefficient
  /// The regularisation weight lambda the model was fitted with (the chosen
  /// one with select_basis; the decay length is the basis's).
  double regularisation = 0.0;
  BasisSelectionSummary selection;
  /// The model's own error as a function of the query pose (empty without
  /// cross-validation, and in model files written before it was estimated).
  ModelFormError model_form;
  /// What each held-out block of stations measured (not in model files).
  std::vector<HeldOutBlock> held_out;
};

/// The basis a grid's coverage calls for (centres, scales, swept axes; the
/// stations of each axis are its values clustered with the options' station
/// tolerances), at the options' sizes, without the oblique wave.
ExpansionBasis BasisForGrid(const flowfield::GridSet& interference, const FitOptions& options);

/// Stations of one axis: `values` sorted and split wherever two neighbours
/// differ by more than `tolerance`; each station is its members' mean.
std::vector<double> Stations(std::vector<double> values, double tolerance);

/// Fits an interference set (content = interference, pylon axes). Throws
/// std::invalid_argument for invalid options, a set of total coefficients or
/// one in other axes, or fewer points than parameters.
FitResult FitInterference(const flowfield::GridSet& interference, const FitOptions& options = {});

/// A grid set of total coefficients is first reduced with `free_stream`
/// (flowfield::ComputeInterference); an interference set is fitted as is.
FitResult FitInterferenceModel(const flowfield::GridSet& grid,
                               const flowfield::FreeStreamModel& free_stream,
                               const FitOptions& options = {});

}  // namespace storesep::fitting
