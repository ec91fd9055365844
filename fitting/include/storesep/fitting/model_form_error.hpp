#pragma once
// The fitted model's own error as a function of where it is queried (issue
// 15; docs/fitting.md, "Model-form error"). A model that cannot follow the
// field is wrong by an amount no scatter estimate sees, and most wrong where
// the grid has no data. Per coefficient c the standard deviation is
//   sigma_c(q)^2 = s_c^2 + min_i sum_d min(g_cd e_id^k_d, G_cd)^2
//   e_id = max(0, |q_d - p_id| - h_d)
// k_d the order of the first term the basis lacks along the axis (a
// polynomial of degree m extrapolated errs like e^(m+1): 3 for quadratic
// attitude terms, 2 for linear; 1 for the position axes, whose functions
// are bounded).
// Below the grid's deepest station z_e the z cap decays as 1/r, the
// slowest decay of a flow perturbation (a line vortex's): G_cz(z) = D_c
// (z_e - z_r) / (z - z_r), D_c the interference's RMS at z_e, z_r the
// basis's decay origin (above the grid).
// with p_i the grid's poses (pylon axes: x, y, z ft; dpsi, dtheta, dphi deg),
// h_d half the axis's station spacing (inside the grid's cells e = 0), s_c
// the error inside the data (the fit's model error), g_cd the growth rate
// per ft or deg and G_cd its cap. g comes from cross-validation that holds
// out whole blocks of stations at each end of every swept axis; for an
// axis the grid did not sweep, from a rotation bound (attitude) or the swept
// position axes' rates (position).
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/coefficients.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {

/// A pose as the error model measures it: x, y, z (ft), dpsi, dtheta, dphi
/// (deg), pylon axes (PoseBox order).
using PoseVector = std::array<double, 6>;
PoseVector PoseVectorOf(const flowfield::StorePose& pose);

/// How an axis's growth rate was found.
enum class GrowthSource {
  kHeldOutBlocks = 0,  ///< residuals of held-out blocks of stations
  kRotationBound = 1,  ///< unswept attitude axis: |Delta C| per rad of rotation
  kPositionAxes = 2,   ///< unswept position axis: the largest swept position axis's rate
  kNone = 3,           ///< nothing to learn from (no swept axis of that kind)
};

struct ModelFormError {
  std::array<double, 6> inside{};                  ///< s_c, CN .. Cn
  std::array<std::array<double, 6>, 6> growth{};  ///< g_cd [coefficient][axis], per ft^k or deg^k
  std::array<int, 6> exponent{1, 1, 1, 1, 1, 1};   ///< k_d
  /// G_cd, same units as C: the largest interference the grid saw (for z,
  /// above and inside the grid).
  std::array<std::array<double, 6>, 6> cap{};
  std::array<double, 6> deep{};  ///< D_c: RMS interference at the deepest station
  double z_deepest_ft = 0.0;     ///< z_e
  double z_reference_ft = -1.0;  ///< z_r < z_e
  std::array<GrowthSource, 6> source{};             ///< per axis
  std::array<double, 6> resolution{};               ///< h_d, ft or deg
  /// Correlation lengths of a member's error field along each axis (ft, deg):
  /// the grid's extent on the axis, at least 1 ft or 10 deg.
  std::array<double, 6> correlation_length{};
  std::vector<PoseVector> support;  ///< p_i: the grid's poses

  bool empty() const { return support.empty(); }
  /// sigma_c(q) of the header's formula.
  core::Coefficients Sigma(const PoseVector& q) const;
  /// The extrapolation term alone (sigma without s_c), per coefficient.
  core::Coefficients ExtrapolationSigma(const PoseVector& q) const;
  /// The caps G_cz at q (1/r below the deepest station).
  std::array<double, 6> ZCap(const PoseVector& q) const;
  /// The extrapolation variance at q from one support pose p (the term the
  /// minimum runs over), with the caps `z_cap` = ZCap(q).
  std::array<double, 6> VarianceFrom(const PoseVector& q, const PoseVector& p,
                                     const std::array<double, 6>& z_cap) const;
  /// Throws std::invalid_argument naming the field for a negative, non-finite
  /// or missing value.
  void Validate() const;
};

/// One realisation of the model-form error along any path (a band member's
/// draw): e_c(q) = sigma_c(q) xi_c(q), xi_c a Gaussian field of unit
/// variance and squared-exponential correlation exp(-sum_d (dq_d /
/// l_d)^2 / 2) (l_d the error model's correlation lengths), by random
/// Fourier features: xi_c(q) = sqrt(2 / K) sum_k cos(w_ck . (q / l) + b_ck),
/// w_ck ~ N(0, I), b_ck ~ U(0, 2 pi), K = kFeatures. Correlated along a
/// trajectory (neighbouring queries see nearly the same error), not white
/// noise per query.
class ModelFormErrorField {
 public:
  static constexpr int kFeatures = 32;
  /// `error` must outlive the field.
  ModelFormErrorField(const ModelFormError& error, std::uint64_t seed);
  core::Coefficients At(const PoseVector& q) const;
  /// xi_c(q) alone.
  std::array<double, 6> UnitField(const PoseVector& q) const;

 private:
  const ModelFormError& error_;
  std::array<std::array<std::array<double, 6>, kFeatures>, 6> w_{};  ///< per coefficient
  std::array<std::array<double, kFeatures>, 6> b_{};
};

/// `base` plus one realisation of the model-form error at the query's pose
/// (pylon axes; the model's query point).
class ModelFormErrorSource final : public core::AeroSource {
 public:
  /// `base` and `field` must outlive this source.
  ModelFormErrorSource(const core::AeroSource& base, const ModelFormErrorField& field)
      : base_(base), field_(field) {}
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override { return base_.Describe() + ", model-form error drawn"; }

 private:
  const core::AeroSource& base_;
  const ModelFormErrorField& field_;
};

/// What the estimate works from: the fit's design, per coefficient its
/// inliers, noise and inside error.
struct ModelFormInputs {
  /// Features of the chosen basis at the grid's poses (n x p, row major).
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>* features = nullptr;
  /// The Gram of every row of `features` (lower triangle; the upper is not
  /// read), if the caller has it; else it is computed.
  const Eigen::MatrixXd* gram_lower = nullptr;
  /// Adds the Gram of some rows of `features` to a lower triangle (the
  /// upper may be written too), if the caller has a faster way than rank
  /// updates of the rows (fit.cpp: the basis's station Grams).
  std::function<void(const std::vector<int>& rows, Eigen::MatrixXd* lower)> add_gram;
  Eigen::VectorXd ridge;        ///< lambda w_m^2 (+ conditioning) on the Gram diagonal
  const Eigen::MatrixXd* values = nullptr;  ///< n x 6 interference coefficients
  std::vector<PoseVector> poses;            ///< n poses
  std::array<std::vector<char>, 6> outlier;  ///< per coefficient, n flags
  std::array<double, 6> noise_variance{};    ///< pure-noise variance per coefficient
  std::array<double, 6> inside{};            ///< s_c
  std::array<std::vector<double>, 6> stations;  ///< per axis, ascending
  double z_reference_ft = -1.0;  ///< the basis's decay origin (ExpansionBasis::z_origin_ft)
  std::array<int, 6> exponent{1, 1, 1, 1, 1, 1};  ///< k_d per axis
};

/// One held-out block's result (for reporting and docs/fitting.md).
struct HeldOutBlock {
  int axis = 0;
  int side = 0;  ///< -1 low end, +1 high end
  int stations = 0;
  int points = 0;
  std::array<double, 6> rms{};  ///< held-out RMS residual per coefficient
  double mean_distance = 0.0;   ///< mean e of its points, ft or deg
};

/// Estimates the error model by blocked cross-validation: for every swept
/// axis the outermost one and two stations at each end are held out in turn
/// (only where max(2, k_d) stations are left: the basis's terms along the
/// axis stay determined), the chosen basis refitted in closed form (ridge
/// normal equations, the full Gram less the block's), and the held-out
/// residuals r at distance e from the training stations give
///   g_cd^2 = max(0, sum (r^2 - sigma_0^2 - s_c^2)) / sum e^(2 k_d).
/// `blocks` (if not null) receives what each block measured.
ModelFormError EstimateModelFormError(const ModelFormInputs& in,
                                      std::vector<HeldOutBlock>* blocks = nullptr);

}  // namespace storesep::fitting
