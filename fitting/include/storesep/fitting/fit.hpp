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
  double decay_length_ft = 0.5;
  double decay_ratio = 2.0;  ///< r > 1
  int z_terms = 4;           ///< number of z decays
  int max_xy_terms = 3;      ///< powers per lateral axis (limited by its node count)
  bool quadratic_attitude = true;
  /// Local Gaussian z functions at the grid's z stations (ExpansionBasis).
  bool z_bumps = true;
  /// Try an oblique wave (ExpansionBasis::wave): its front position, slope
  /// and width are chosen by minimising the generalised cross-validation
  /// error of a least-squares screening fit of all six coefficients
  /// (NLopt LN_BOBYQA from the best of a coarse scan), and it is kept only
  /// if it lowers that error below the basis without it. Needs x at >= 2
  /// and z at >= 3 nodes.
  bool oblique_wave = true;
  /// Smoothness regularisation: lambda sum_m (w_m a_m)^2 added to the
  /// objective sum_i rho((r_i / s)^2), s the noise scale, w_m
  /// ExpansionBasis::SmoothnessWeights(). Dimensionless, >= 0.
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
  std::size_t outliers = 0;
  /// Model (bias) error: sqrt(max(0, cv_rms^2 - mean_i noise_sigma^2 /
  /// (1 - h_i k/(k-1)))), h_i the leverage of point i (docs/fitting.md,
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

struct FitResult {
  std::shared_ptr<const ExpansionInterference> model;
  std::array<CoefficientStats, 6> stats;  ///< CN, CY, CA, Cl, Cm, Cn
  std::vector<Outlier> outliers;
  std::size_t points = 0;
  int parameters_per_coefficient = 0;
  double fit_seconds = 0.0;
  std::string termination;  ///< Ceres's brief report of the last solve, per coefficient
};

/// The basis a grid's coverage calls for (centres, scales, swept axes).
ExpansionBasis BasisForGrid(const flowfield::GridSet& interference, const FitOptions& options);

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
