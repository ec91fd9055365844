#pragma once
// The analytic Ceres costs of the expansion fit (not API; includes Ceres, so
// only fit.cpp and its test include it).
#include <ceres/ceres.h>

#include <Eigen/Core>

namespace storesep::fitting::internal {

/// One grid point: r = (y - f . a) / s, dr/da = -f / s. One residual, one
/// parameter block of f.size() (the coefficient's basis weights a).
class PointCost final : public ceres::CostFunction {
 public:
  PointCost(const double* f, int n, double y, double scale) : f_(f), y_(y), inv_scale_(1.0 / scale) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const int n = parameter_block_sizes()[0];
    double dot = 0.0;
    for (int m = 0; m < n; ++m) dot += f_[m] * parameters[0][m];
    residuals[0] = (y_ - dot) * inv_scale_;
    if (jacobians != nullptr && jacobians[0] != nullptr)
      for (int m = 0; m < n; ++m) jacobians[0][m] = -f_[m] * inv_scale_;
    return true;
  }

 private:
  const double* f_;  ///< features, owned by the caller (outlives the problem)
  double y_, inv_scale_;
};

/// Smoothness regularisation: r_m = sqrt(lambda) w_m a_m, dr_m/da_m = sqrt(lambda) w_m.
class RegularisationCost final : public ceres::CostFunction {
 public:
  RegularisationCost(Eigen::VectorXd weights, double lambda)
      : w_(std::sqrt(lambda) * weights) {
    set_num_residuals(static_cast<int>(w_.size()));
    mutable_parameter_block_sizes()->push_back(static_cast<int>(w_.size()));
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const int n = static_cast<int>(w_.size());
    for (int m = 0; m < n; ++m) residuals[m] = w_[m] * parameters[0][m];
    if (jacobians != nullptr && jacobians[0] != nullptr) {
      for (int i = 0; i < n * n; ++i) jacobians[0][i] = 0.0;
      for (int m = 0; m < n; ++m) jacobians[0][m * n + m] = w_[m];  // row-major
    }
    return true;
  }

 private:
  Eigen::VectorXd w_;
};

}  // namespace storesep::fitting::internal
