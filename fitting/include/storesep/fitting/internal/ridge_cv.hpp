#pragma once
// Closed-form ridge regression with k-fold cross-validation, the engine of
// the basis selection (FitOptions::select_basis; docs/fitting.md, "Basis
// selection"). Not API: fit.cpp and the tests use it.
//
// The model is linear in its parameters, so for a basis F (n x p), a ridge
// weight lambda and the smoothness weights W (ExpansionBasis::
// SmoothnessWeights) the fold-k fit is a = (G - G_k + lambda W^2)^-1 (B - B_k)
// with G_k = F_k'F_k, B_k = F_k'Y the fold's Gram matrix and right-hand
// sides (G, B their sums), and its held-out sum of squares is
// y_k'y_k - 2 a'B_k + a'G_k a: after one pass over the data per decay length,
// every basis that is a subset of the largest one's columns costs k Cholesky
// factorisations of its p x p matrix, however many points there are.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "storesep/fitting/expansion_model.hpp"
#include "storesep/fitting/fit.hpp"
#include "storesep/fitting/internal/station_gram.hpp"

namespace storesep::fitting::internal {

/// A basis size: the discrete part of the selection. A candidate is a subset
/// of the columns of the largest basis (same decay length and stations).
struct BasisSize {
  int x_terms = 1, y_terms = 1, z_terms = 1;
  int attitude = 2;  ///< 0: no attitude terms, 1: linear, 2: linear and quadratic
  bool bumps = false;
  bool operator==(const BasisSize&) const = default;
};

/// `largest` cut down to `size`: the first x/y/z functions, the attitude
/// terms of the level, and (if size.bumps) the local z functions at the
/// shallowest stations that leave no more z functions than stations
/// (`z_stations` of them), and largest's oblique wave (if any) at the
/// size's y, z and attitude terms.
ExpansionBasis CutBasis(const ExpansionBasis& largest, const BasisSize& size, int z_stations);
/// Column of each of CutBasis(largest, size)'s features among largest's.
std::vector<int> ColumnsOf(const ExpansionBasis& largest, const BasisSize& size, int z_stations);
std::string Describe(const BasisSize& size);

/// k-fold ridge cross-validation of the six coefficients on fixed data.
class RidgeCv {
 public:
  /// `rows`: the points used (outliers left out); folds by a seeded
  /// Fisher-Yates permutation of them, dealt round-robin. `scale[c]`: the
  /// noise scale each coefficient's CV RMS is divided by in Score.
  RidgeCv(std::vector<flowfield::StorePose> poses, Eigen::MatrixXd Y, std::vector<int> rows,
          int folds, std::uint64_t seed, std::array<double, 6> scale);

  /// Blocked folds: `folds[k]` the rows held out together (e.g. one z
  /// station each); `train_only` rows are in every training set and never
  /// held out. `scale` as above.
  RidgeCv(std::vector<flowfield::StorePose> poses, Eigen::MatrixXd Y,
          std::vector<std::vector<int>> folds, std::vector<int> train_only,
          std::array<double, 6> scale);

  /// Makes `basis` the current one (one pass over the data: the fold Grams).
  void SetBasis(const ExpansionBasis& basis);
  /// Makes `basis` restricted to `columns` (empty: all) the current basis,
  /// as SetBasis of the cut basis would, but from small Grams per z station
  /// where the points' z take few values (a grid's stations): a feature is
  /// f_m = s_m(z) h_{u_m}(pose) (ExpansionBasis::ZFactors, PoseFactors), so
  /// a fold's Gram is G_ab = sum over stations of s_a s_b Q(u_a, u_b), Q the
  /// station's Gram of h (about 100 x 100 against p x p), and a basis that
  /// differs from the last one only in its decay length (and origin) costs
  /// no pass over the data. The station Grams are made on the first call
  /// for a basis of a new shape; without few stations it is SetBasis and a
  /// column cut.
  void SetBasisColumns(const ExpansionBasis& basis, const std::vector<int>& columns);
  /// CV RMS per coefficient of the current basis restricted to `columns`
  /// (empty: all) with smoothness weights `weights` (their size) and ridge
  /// weight lambda.
  std::array<double, 6> CvRms(const std::vector<int>& columns, const Eigen::VectorXd& weights,
                              double lambda) const;
  /// Mean over the coefficients of CvRms / scale.
  double Score(const std::vector<int>& columns, const Eigen::VectorXd& weights,
               double lambda) const;
  /// The ridge fit on every used row: parameters (p x 6).
  Eigen::MatrixXd Fit(const std::vector<int>& columns, const Eigen::VectorXd& weights,
                      double lambda) const;
  int used_points() const { return static_cast<int>(rows_.size()); }

 private:
  std::vector<flowfield::StorePose> poses_;
  Eigen::MatrixXd Y_;
  std::vector<int> rows_;
  std::vector<std::vector<int>> fold_rows_;
  std::vector<int> train_only_;
  std::array<double, 6> scale_;
  std::vector<Eigen::MatrixXd> Gk_, Bk_;
  std::vector<Eigen::VectorXd> yyk_;
  Eigen::MatrixXd G_, B_;
  // Station Grams of SetBasisColumns (internal/station_gram.hpp): per set
  // of rows, the folds, then the train-only rows.
  struct StationGrams {
    ExpansionBasis shape;  // the basis they were made from
    std::vector<StationGram> sets;
    bool made = false;     // for `shape`
    bool usable = false;     // false: too many stations or too large
  };
  StationGrams stations_;
  void MakeStationGrams(const ExpansionBasis& basis);
  // The current basis restricted to `columns` (G_, B_, Gk_, Bk_ cut).
  void CutCurrent(const std::vector<int>& columns);
};

/// Robust noise scales and the rows a closed-form fit may use: ridge fits
/// of `basis` (lambda) with the rows beyond `threshold` noise scales in any
/// coefficient left out, twice; scale = 1.4826 MAD of the residuals.
void ScreenRows(const std::vector<flowfield::StorePose>& poses, const Eigen::MatrixXd& Y,
                const ExpansionBasis& basis, double lambda, double threshold,
                std::vector<int>* rows, std::array<double, 6>* scale);

}  // namespace storesep::fitting::internal

namespace storesep::fitting::internal {

/// What SelectBasis chose.
struct BasisChoice {
  ExpansionBasis basis;  ///< without the wave
  BasisSize size;
  double regularisation = 0.0;
  BasisSelectionSummary summary;
};

/// Search limits and start of SelectBasis.
struct SelectionSpace {
  ExpansionBasis largest;  ///< the largest basis (its decay length is replaced)
  int z_stations = 0;
  double z_min_ft = 0.0;  ///< top station: the decays' origin is one L above it
  BasisSize start, most;  ///< start of the greedy search; largest sizes tried
  double min_decay_length_ft = 0.1, max_decay_length_ft = 8.0;
  double min_regularisation = 1e-6, max_regularisation = 1e4;
  double start_decay_length_ft = 0.5, start_regularisation = 1e-3;
};

/// Alternates a greedy search over basis sizes (every neighbour of the
/// incumbent, one size step in one dimension; the best move until none
/// lowers the score) at fixed (L, lambda) with NLopt LN_BOBYQA over
/// (log10 L, log10 lambda) at a fixed size, until the size stays (at most
/// three rounds) or options.selection_time_budget_s runs out.
BasisChoice SelectBasis(RidgeCv& cv, const SelectionSpace& space, const FitOptions& options);

/// `basis` with decay length L and its origin one L above z_min_ft.
ExpansionBasis WithDecayLength(ExpansionBasis basis, double decay_length_ft, double z_min_ft);

}  // namespace storesep::fitting::internal
