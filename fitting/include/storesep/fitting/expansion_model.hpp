#pragma once
// The direct-expansion interference model (issue 6, "a direct expansion of
// the six interference coefficients"; docs/fitting.md). Each interference
// coefficient c is a linear combination of fixed basis functions of the pose:
//   Delta C_c(pose) = sum_m a_{c,m} f_m(pose),
//   f_m = X_i(x) Y_j(y) Z_k(z) A_l(dpsi, dtheta, dphi)
// with (pylon axes, ft; attitude in rad):
//   X_i(x) = u^i, u = t / sqrt(1 + t^2), t = (x - x_c) / x_s, i < x_terms (<= 3)
//   Y_j(y) likewise in y,
//   Z_k(z) = 1 / (1 + (s / L_k)^2), s = z - z_origin, L_k = L r^k, k < z_terms
//   A_l: 1, the swept angles (scaled by their half range) and, if quadratic,
//        their squares and products;
// plus local Gaussian z functions B_j(z) X_i(x) Y_j(y) at the grid's z
// stations (attitude-independent), which vanish beyond the grid.
// Every f_m is C-infinity in position and attitude, bounded, and tends to
// zero as |z| grows (like 1 / z^2, the decay of a doublet or of a wing's
// upwash), so the model's interference vanishes far below the aircraft. It is
// bounded (not decaying) in x and y. Cheap: about 10 transcendental calls and
// one dot product of length NumFeatures() per coefficient.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "storesep/core/coefficients.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {

/// Upper bound on the number of basis functions (Evaluate keeps them on the stack).
inline constexpr int kMaxFeatures = 1024;

/// Pose box of the training data (pylon axes): x, y, z in ft, dpsi, dtheta,
/// dphi in deg, in kPoseAxes order.
struct PoseBox {
  std::array<double, 6> min{}, max{};
  bool Contains(const flowfield::StorePose& pose, double tolerance = 1e-6) const;
};

struct ExpansionBasis {
  double x_centre_ft = 0.0, x_scale_ft = 1.0;
  int x_terms = 1;  ///< 1..3 powers of the squashed x
  double y_centre_ft = 0.0, y_scale_ft = 1.0;
  int y_terms = 1;
  /// Origin of the radial decay in z (ft, pylon axes): the fitter puts it one
  /// decay length above the grid's top station.
  double z_origin_ft = -2.0;
  double decay_length_ft = 2.0;  ///< L > 0, the shortest decay length
  double decay_ratio = 2.0;      ///< r > 1: L_k = L r^k
  int z_terms = 4;               ///< >= 1
  /// Per attitude axis (dpsi, dtheta, dphi): swept in the training data; its
  /// half range, rad (the scale of A_l).
  std::array<bool, 3> attitude_swept{};
  std::array<double, 3> attitude_scale_rad{1.0, 1.0, 1.0};
  bool quadratic_attitude = true;
  /// Local z functions inside the grid, B_j(z) = exp(-((z - c_j) / h_j)^2)
  /// times X_i Y_j (no attitude terms): they carry structure the decays
  /// cannot (a shock crossing the stations) and vanish beyond the grid. At
  /// most kMaxBumps; centres and widths in ft (widths > 0).
  std::vector<double> bump_centres_ft, bump_widths_ft;
  static constexpr int kMaxBumps = 16;
  /// Oblique wave: a smoothed step W = 0.5 (1 - tanh(xi)),
  /// xi = (x - wave_x_ft - wave_slope z) / wave_width_ft, whose front lies on
  /// the line x = wave_x_ft + wave_slope z of the x-z plane (pylon axes, ft;
  /// wave_slope dimensionless, dx/dz of the front). It carries a shock or
  /// expansion that crosses the grid obliquely (the fuselage field's, Mach
  /// 0.95) and so leaves the grid's x range at a depth the data show: the
  /// features W Z_k(z) Y_j(y) A_l (l over the constant and linear attitude
  /// terms) extrapolate in z along the front instead of straight down. Their
  /// geometry is chosen by the fitter (FitOptions::oblique_wave).
  bool wave = false;
  double wave_x_ft = 0.0, wave_slope = 0.0, wave_width_ft = 1.0;

  int NumAttitudeTerms() const;
  /// Basis functions of the oblique wave (0 without it).
  int NumWaveFeatures() const;
  int NumFeatures() const;
  /// Writes the NumFeatures() basis values at `pose` into f. Does not allocate.
  void Features(const flowfield::StorePose& pose, double* f) const;
  /// The features factored for evaluation, f_m = w_q y_t: the NumBlocks()
  /// block weights w (A_l Z_k for the main tensor, B_b for the local z
  /// functions, W A_l Z_k for the wave) times the lateral products
  /// y_t = Y_j X_i (t = j x_terms + i; kMaxLateral values, zero beyond
  /// x_terms y_terms; the wave's features take i = 0, where X_0 = 1). Each
  /// block is one w times every lateral product but the wave's, one times the
  /// Y_j; Features writes exactly these products. Does not allocate.
  static constexpr int kMaxLateral = 9;   ///< 3 x 3 lateral products
  static constexpr int kMaxBlocks = 128;  ///< 10 x 8 + 16 + 4 x 8
  int NumBlocks() const;
  void Blocks(const flowfield::StorePose& pose, double* w, double* y) const;
  /// Calls emit(m, q, t) for every feature m in Features order: f_m = w_q y_t.
  template <typename Emit>
  void ForEachFeature(Emit&& emit) const;
  /// The features factored as f_m(pose) = s_m(z) h_{u_m}(pose): s_m
  /// (ZFactors) the feature's function of z alone (Z_k(z) for the main
  /// tensor's and the wave's features, B_b(z) for the local z functions'),
  /// h (PoseFactors, NumPoseFactors() values) the rest, which does not depend
  /// on z's functions: A_l Y_j X_i (l, j, i in Features order), then for the
  /// wave W A_l Y_j. Points at one z share s, so a Gram over many points is
  /// a small Gram of h per z station, expanded (internal/ridge_cv.hpp).
  /// Neither allocates.
  int NumPoseFactors() const;
  void ZFactors(double z_ft, double* s) const;
  void PoseFactors(const flowfield::StorePose& pose, double* h) const;
  /// u_m of each feature (NumFeatures() values).
  std::vector<int> PoseFactorIndex() const;
  /// Smoothness weight of each feature: 1 + its polynomial degree in x, y
  /// and attitude + its z index (higher-order terms are penalised more).
  Eigen::VectorXd SmoothnessWeights() const;
  /// Throws std::invalid_argument naming the field if a value is impossible.
  void Validate() const;
  bool operator==(const ExpansionBasis&) const = default;
};

template <typename Emit>
void ExpansionBasis::ForEachFeature(Emit&& emit) const {
  const int lateral = x_terms * y_terms;
  int m = 0, q = 0;
  const int main_blocks = NumAttitudeTerms() * z_terms + static_cast<int>(bump_centres_ft.size());
  for (; q < main_blocks; ++q)
    for (int t = 0; t < lateral; ++t) emit(m++, q, t);
  for (const int blocks = NumBlocks(); q < blocks; ++q)
    for (int j = 0; j < y_terms; ++j) emit(m++, q, j * x_terms);
}

/// The fitted model: implements flowfield::InterferenceModel, so it goes
/// into flowfield::FlowFieldAeroSource with a free-stream model and
/// core::Simulation runs against it.
class ExpansionInterference final : public flowfield::InterferenceModel {
 public:
  /// `parameters[c]` has basis.NumFeatures() entries; `covariance[c]` is its
  /// covariance (square, same size) or empty (no uncertainty).
  /// `model_error[c]` (>= 0) is the standard deviation of the model's own
  /// (bias) error estimated by cross-validation, added to the parameter
  /// uncertainty in Sigma().
  ExpansionInterference(ExpansionBasis basis, std::array<Eigen::VectorXd, 6> parameters,
                        std::array<Eigen::MatrixXd, 6> covariance, PoseBox coverage,
                        double mach, std::array<double, 6> model_error = {});

  /// Interference at `pose`; extrapolated if the pose is outside the training
  /// box or Mach differs from the grid's by more than 0.005. Does not allocate.
  flowfield::InterferenceSample Evaluate(const flowfield::StorePose& pose,
                                         double mach) const override;
  std::string Describe() const override;

  /// Prediction standard deviation of each coefficient at `pose`: the
  /// parameter uncertainty and the model error, sqrt(f^T C f + b^2)
  /// (docs/fitting.md, "Uncertainty"). b alone where there is no covariance.
  core::Coefficients Sigma(const flowfield::StorePose& pose) const;
  /// The parameter part alone, sqrt(f^T C f): the spread of SampleParameters
  /// draws at `pose`.
  core::Coefficients ParameterSigma(const flowfield::StorePose& pose) const;
  /// A model whose parameters are one draw from N(parameters, covariance)
  /// (Cholesky factor of the covariance, flowfield::GaussianNoise(seed)).
  ExpansionInterference SampleParameters(std::uint64_t seed) const;
  /// `count` draws from one factorisation and one noise stream (seed): the
  /// way to build an uncertainty band (SampleParameters(seed) is the first).
  std::vector<ExpansionInterference> SampleParameters(std::uint64_t seed, int count) const;

  const ExpansionBasis& basis() const { return basis_; }
  const std::array<Eigen::VectorXd, 6>& parameters() const { return parameters_; }
  const std::array<Eigen::MatrixXd, 6>& covariance() const { return covariance_; }
  const PoseBox& coverage() const { return coverage_; }
  double mach() const { return mach_; }
  /// Model-error standard deviation b per coefficient (CN..Cn).
  const std::array<double, 6>& model_error() const { return model_error_; }

 private:
  ExpansionBasis basis_;
  std::array<Eigen::VectorXd, 6> parameters_;
  /// The same parameters a column per block (ExpansionBasis::Blocks):
  /// column q holds theta_c of the feature (q, t) in entry c lateral_ + t,
  /// zero elsewhere, 6 lateral_ entries padded to a multiple of 4. Evaluate
  /// sums w_q times the columns, then each coefficient's entries times the
  /// lateral products: six coefficients from one pass over the parameters,
  /// without forming the features.
  std::vector<double> columns_;
  int blocks_ = 0, lateral_ = 0;
  std::array<Eigen::MatrixXd, 6> covariance_;
  PoseBox coverage_;
  double mach_ = 0.0;
  std::array<double, 6> model_error_{};
};

}  // namespace storesep::fitting
