// The closed-form Huber ridge fit (internal/huber_ridge.hpp) against what it
// replaced: Ceres's minimum of the same problem (PointCost under HuberLoss
// plus RegularisationCost) and ceres::Covariance of it; the least-squares
// limit against the ridge normal equations; a warm start from another Gram.
#include "storesep/fitting/internal/huber_ridge.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <limits>
#include <random>

#include "storesep/fitting/internal/costs.hpp"

namespace storesep::fitting::internal {
namespace {

// Parameters of a conditioned 12-parameter problem agree to this relative
// to their norm: Ceres is run to its tightest tolerances, and the two solve
// the same normal equations on the same piece.
constexpr double kSameMinimum = 1e-9;

struct Problem {
  RowMatrix F;
  Eigen::VectorXd y, ridge;
  std::vector<int> rows;
  double scale = 0.1;
};

// 400 rows, 12 features, noise 0.1 with 5 % gross outliers (+-2).
Problem MakeProblem() {
  Problem p;
  const int n = 400, m = 12;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  p.F.resize(n, m);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) p.F(i, j) = normal(rng);
  Eigen::VectorXd a(m);
  for (int j = 0; j < m; ++j) a[j] = normal(rng);
  p.y = p.F * a;
  for (int i = 0; i < n; ++i) p.y[i] += 0.1 * normal(rng) + (i % 20 == 3 ? 2.0 : 0.0);
  p.ridge = Eigen::VectorXd::LinSpaced(m, 0.5, 3.0);
  for (int i = 0; i < n; ++i)
    if (i % 7 != 0) p.rows.push_back(i);  // a subset: rows not fitted are ignored
  return p;
}

struct CeresSolution {
  Eigen::VectorXd a;
  Eigen::MatrixXd covariance;  // in the residuals' units (divided by the scale)
};

// The former fit: residuals (y - f a) / s under HuberLoss(delta), the
// regularisation block sqrt(lambda / s^2) w a with lambda w^2 = ridge.
CeresSolution SolveWithCeres(const Problem& p, double delta) {
  const int m = static_cast<int>(p.F.cols());
  CeresSolution out;
  out.a = Eigen::VectorXd::Zero(m);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::HuberLoss loss(delta);
  for (int r : p.rows)
    problem.AddResidualBlock(new PointCost(p.F.row(r).data(), m, p.y[r], p.scale), &loss,
                             out.a.data());
  problem.AddResidualBlock(
      new RegularisationCost(p.ridge.cwiseSqrt(), 1.0 / (p.scale * p.scale)), nullptr,
      out.a.data());
  ceres::Solver::Options so;
  so.logging_type = ceres::SILENT;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.max_num_iterations = 500;
  so.function_tolerance = 1e-16;
  so.gradient_tolerance = 1e-16;
  so.parameter_tolerance = 1e-16;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  EXPECT_TRUE(summary.IsSolutionUsable()) << summary.BriefReport();
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{out.a.data(), out.a.data()}};
  EXPECT_TRUE(cov.Compute(blocks, &problem));
  RowMatrix C(m, m);
  cov.GetCovarianceBlock(out.a.data(), out.a.data(), C.data());
  out.covariance = C;
  return out;
}

TEST(HuberRidgeTest, MinimumAndCovarianceAreCeressOnTheSameProblem) {
  const Problem p = MakeProblem();
  const double delta = 1.345;
  const CeresSolution ceres = SolveWithCeres(p, delta);
  const HuberRidgeFit fit =
      FitHuberRidge(p.F, p.y, p.rows, p.ridge, delta * p.scale,
                    Eigen::VectorXd::Zero(p.F.cols()), GramOf(p.F, p.rows), 50);
  EXPECT_TRUE(fit.converged) << fit.report;
  EXPECT_LE((fit.a - ceres.a).norm(), kSameMinimum * ceres.a.norm()) << fit.report;
  // Ceres's covariance is in the residuals' units: (J'J)^-1 = s^2 H^-1.
  const Eigen::MatrixXd C =
      p.scale * p.scale * HuberInverseHessian(p.F, p.y, p.rows, p.ridge, delta * p.scale, fit);
  EXPECT_LE((C - ceres.covariance).norm(), 1e-8 * ceres.covariance.norm());
  // Rows beyond the threshold: the outliers and some noise.
  int beyond = 0;
  for (int r : p.rows) beyond += fit.inside.held[r] ? 0 : 1;
  EXPECT_GE(beyond, 18);
}

TEST(HuberRidgeTest, InfiniteThresholdIsTheRidgeNormalEquations) {
  const Problem p = MakeProblem();
  const HuberRidgeFit fit =
      FitHuberRidge(p.F, p.y, p.rows, p.ridge, std::numeric_limits<double>::infinity(),
                    Eigen::VectorXd::Zero(p.F.cols()), GramOf(p.F, p.rows), 50);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(p.F.cols(), p.F.cols());
  Eigen::VectorXd b = Eigen::VectorXd::Zero(p.F.cols());
  for (int r : p.rows) {
    A += p.F.row(r).transpose() * p.F.row(r);
    b += p.F.row(r).transpose() * p.y[r];
  }
  A.diagonal() += p.ridge;
  const Eigen::VectorXd a = A.ldlt().solve(b);
  EXPECT_EQ(fit.iterations, 1) << fit.report;
  EXPECT_LE((fit.a - a).norm(), 1e-12 * a.norm());
}

// A warm start from another Gram (every row held) reaches the same minimum:
// the solver takes out the rows it does not want.
TEST(HuberRidgeTest, AnyStartingGramGivesTheSameMinimum) {
  const Problem p = MakeProblem();
  std::vector<int> all(p.F.rows());
  for (int i = 0; i < p.F.rows(); ++i) all[i] = i;
  const double t = 1.345 * p.scale;
  const HuberRidgeFit cold = FitHuberRidge(p.F, p.y, p.rows, p.ridge, t,
                                           Eigen::VectorXd::Zero(p.F.cols()), GramOf(p.F, p.rows), 50);
  const HuberRidgeFit warm = FitHuberRidge(p.F, p.y, p.rows, p.ridge, t,
                                           Eigen::VectorXd::Ones(p.F.cols()), GramOf(p.F, all), 50);
  EXPECT_LE((cold.a - warm.a).norm(), kSameMinimum * cold.a.norm());
  EXPECT_LE((cold.inside.lower - warm.inside.lower).triangularView<Eigen::Lower>().toDenseMatrix().norm(),
            1e-12 * cold.inside.lower.norm());
}

}  // namespace
}  // namespace storesep::fitting::internal
