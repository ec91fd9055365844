// The Ceres fit of the direct-expansion model. The only translation unit
// that includes Ceres (compile time).
#include "storesep/fitting/fit.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include "storesep/core/units.hpp"
#include "storesep/fitting/internal/costs.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

bool FitOptions::IsValid(std::string* why) const {
  auto no = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (!(decay_length_ft > 0.0) || !std::isfinite(decay_length_ft))
    return no(fmt::format("decay_length_ft = {} must be positive and finite", decay_length_ft));
  if (!(decay_ratio > 1.0)) return no(fmt::format("decay_ratio = {} must exceed 1", decay_ratio));
  if (z_terms < 1 || z_terms > 8) return no(fmt::format("z_terms = {} must be 1..8", z_terms));
  if (max_xy_terms < 1 || max_xy_terms > 3)
    return no(fmt::format("max_xy_terms = {} must be 1..3", max_xy_terms));
  if (!(regularisation >= 0.0))
    return no(fmt::format("regularisation = {} must be >= 0", regularisation));
  if (!(huber_delta > 0.0)) return no(fmt::format("huber_delta = {} must be > 0", huber_delta));
  if (!(outlier_threshold_sigma > 0.0))
    return no(fmt::format("outlier_threshold_sigma = {} must be > 0", outlier_threshold_sigma));
  if (cv_folds == 1 || cv_folds < 0)
    return no(fmt::format("cv_folds = {} must be 0 (none) or >= 2", cv_folds));
  if (max_iterations < 1) return no("max_iterations must be >= 1");
  return true;
}

ExpansionBasis BasisForGrid(const flowfield::GridSet& set, const FitOptions& options) {
  const flowfield::GridCoverage cov = flowfield::Coverage(set);
  ExpansionBasis b;
  auto lateral = [&](flowfield::GridAxis a, double* centre, double* scale, int* terms) {
    const auto& ax = cov.axis(a);
    *centre = 0.5 * (ax.min + ax.max);
    *scale = ax.swept() ? 0.5 * (ax.max - ax.min) : 1.0;
    *terms = std::min<int>(options.max_xy_terms, static_cast<int>(ax.nodes.size()));
  };
  lateral(flowfield::GridAxis::kX, &b.x_centre_ft, &b.x_scale_ft, &b.x_terms);
  lateral(flowfield::GridAxis::kY, &b.y_centre_ft, &b.y_scale_ft, &b.y_terms);
  b.decay_length_ft = options.decay_length_ft;
  b.decay_ratio = options.decay_ratio;
  b.z_terms = options.z_terms;
  const auto& zax = cov.axis(flowfield::GridAxis::kZ);
  b.z_origin_ft = zax.min - options.decay_length_ft;
  if (options.z_bumps && zax.nodes.size() >= 3 &&
      zax.nodes.size() <= static_cast<std::size_t>(ExpansionBasis::kMaxBumps)) {
    // As many local functions as leave the z functions no more than the z
    // stations (no direction the data cannot see), at the shallowest
    // stations, where the aircraft's local structure is; the deeper ones and
    // the tail beyond the grid are the decays'.
    const auto& zn = zax.nodes;
    const std::size_t bumps =
        zn.size() > static_cast<std::size_t>(options.z_terms) ? zn.size() - options.z_terms : 0;
    for (std::size_t j = 0; j < bumps; ++j) {
      const double left = j > 0 ? zn[j] - zn[j - 1] : zn[1] - zn[0];
      const double right = j + 1 < zn.size() ? zn[j + 1] - zn[j] : left;
      b.bump_centres_ft.push_back(zn[j]);
      b.bump_widths_ft.push_back(0.5 * (left + right));
    }
  }
  const flowfield::GridAxis att[3] = {flowfield::GridAxis::kDpsi, flowfield::GridAxis::kDtheta,
                                      flowfield::GridAxis::kDphi};
  for (int d = 0; d < 3; ++d) {
    const auto& ax = cov.axis(att[d]);
    b.attitude_swept[d] = ax.swept();
    b.attitude_scale_rad[d] =
        ax.swept() ? core::DegToRad(0.5 * (ax.max - ax.min)) : 1.0;
  }
  // Squares of an axis with two nodes are not determined: linear only then.
  bool two_node = false;
  for (int d = 0; d < 3; ++d)
    if (b.attitude_swept[d] && cov.axis(att[d]).nodes.size() < 3) two_node = true;
  b.quadratic_attitude = options.quadratic_attitude && !two_node;
  b.Validate();
  return b;
}

namespace {

struct SingleFit {
  Eigen::VectorXd a;
  Eigen::MatrixXd covariance;  ///< empty unless asked for
  double scale = 1.0;          ///< the noise scale s the residuals were divided by
  double sigma = 0.0;          ///< noise estimate from inliers
  std::string report;
};

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

// Fits one coefficient on `rows` of (F, y).
SingleFit FitOne(const RowMatrix& F, const Eigen::VectorXd& y, const std::vector<int>& rows,
                 const Eigen::VectorXd& weights, const FitOptions& o, bool covariance,
                 const SingleFit* start = nullptr) {
  const int p = static_cast<int>(F.cols());
  const int n = static_cast<int>(rows.size());
  if (n <= p)
    throw std::invalid_argument(
        fmt::format("fit: {} points cannot determine {} parameters per coefficient", n, p));
  SingleFit out;
  if (start != nullptr) {
    // Warm start (cross-validation folds): the full fit's parameters and scale.
    out.a = start->a;
    out.scale = start->scale;
  } else {
  // Pass 1, a start and a noise scale: lightly regularised least squares by
  // the normal equations, s = 1.4826 MAD of its residuals (robust to outliers).
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(p);
  for (int r : rows) {
    A.selfadjointView<Eigen::Lower>().rankUpdate(F.row(r).transpose());
    b += F.row(r).transpose() * y[r];
  }
  A = A.selfadjointView<Eigen::Lower>();
  const double ridge = 1e-8 * std::max(1.0, A.diagonal().maxCoeff());
  A.diagonal() += (ridge * weights.array().square()).matrix();
  out.a = A.ldlt().solve(b);
  std::vector<double> absr;
  absr.reserve(n);
  for (int r : rows) absr.push_back(std::abs(y[r] - F.row(r).dot(out.a)));
  out.scale = std::max(1.4826 * Median(absr), 1e-12);
  }

  // Pass 2: the robust, regularised fit with Ceres.
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  std::unique_ptr<ceres::LossFunction> loss;
  if (o.loss == Loss::kHuber) loss = std::make_unique<ceres::HuberLoss>(o.huber_delta);
  if (o.loss == Loss::kCauchy) loss = std::make_unique<ceres::CauchyLoss>(o.huber_delta);
  for (int r : rows)
    problem.AddResidualBlock(new internal::PointCost(F.row(r).data(), p, y[r], out.scale),
                             loss.get(), out.a.data());
  if (o.regularisation > 0.0)
    problem.AddResidualBlock(new internal::RegularisationCost(weights, o.regularisation), nullptr,
                             out.a.data());
  ceres::Solver::Options so;
  so.logging_type = ceres::SILENT;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.num_threads = 1;
  so.max_num_iterations = o.max_iterations;
  // The problem is linear in the parameters: a large initial trust region
  // makes Levenberg-Marquardt take Gauss-Newton steps at once.
  so.initial_trust_region_radius = 1e12;
  // Relative cost change 1e-7: far below the CV error's own sampling noise.
  so.function_tolerance = 1e-7;
  so.gradient_tolerance = 1e-10;
  so.parameter_tolerance = 1e-7;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  out.report = summary.BriefReport();
  if (!summary.IsSolutionUsable())
    throw std::runtime_error("fit: Ceres found no usable solution: " + summary.message);

  // Pass 3, hard rejection: points beyond k s are dropped and the fit
  // repeated (a redescending step: Huber's bounded but non-zero pull of gross
  // outliers is removed).
  ceres::Problem* last = &problem;
  std::unique_ptr<ceres::Problem> again;
  if (o.loss != Loss::kLeastSquares) {
    std::vector<int> kept;
    kept.reserve(n);
    for (int r : rows)
      if (std::abs(y[r] - F.row(r).dot(out.a)) < o.outlier_threshold_sigma * out.scale)
        kept.push_back(r);
    if (kept.size() < rows.size() && static_cast<int>(kept.size()) > p) {
      again = std::make_unique<ceres::Problem>(po);
      last = again.get();
      for (int r : kept)
        again->AddResidualBlock(new internal::PointCost(F.row(r).data(), p, y[r], out.scale),
                               loss.get(), out.a.data());
      if (o.regularisation > 0.0)
        again->AddResidualBlock(new internal::RegularisationCost(weights, o.regularisation),
                               nullptr, out.a.data());
      ceres::Solve(so, again.get(), &summary);
      out.report = summary.BriefReport();
      if (!summary.IsSolutionUsable())
        throw std::runtime_error("fit: Ceres found no usable solution: " + summary.message);
    }
  }

  // Noise: inlier residuals (|r| < k s) with the degrees-of-freedom correction.
  double ss = 0.0;
  int inliers = 0;
  for (int r : rows) {
    const double e = y[r] - F.row(r).dot(out.a);
    if (std::abs(e) < o.outlier_threshold_sigma * out.scale) {
      ss += e * e;
      ++inliers;
    }
  }
  out.sigma = std::sqrt(ss / std::max(1, inliers - p));

  if (covariance) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.null_space_rank = -1;
    co.min_reciprocal_condition_number = 1e-14;
    co.num_threads = 1;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{out.a.data(), out.a.data()}};
    if (!cov.Compute(blocks, last))
      throw std::runtime_error("fit: ceres::Covariance failed (parameters not determined)");
    RowMatrix C(p, p);
    cov.GetCovarianceBlock(out.a.data(), out.a.data(), C.data());
    // Residuals were divided by s: rescale to the estimated noise.
    const double k = out.sigma / out.scale;
    out.covariance = k * k * Eigen::MatrixXd(C);
  }
  return out;
}

}  // namespace

FitResult FitInterference(const flowfield::GridSet& set, const FitOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("fit options: " + why);
  if (set.metadata.content != flowfield::GridContent::kInterference)
    throw std::invalid_argument("fit: the set holds total coefficients; reduce it first");
  if (set.metadata.axis_system != flowfield::GridAxisSystem::kPylon)
    throw std::invalid_argument(
        "fit: the set is in " +
        std::string(flowfield::GridAxisSystemName(set.metadata.axis_system)) +
        " axes; the model is fitted in pylon axes (flowfield::ToPylonAxes)");
  const ExpansionBasis basis = BasisForGrid(set, options);
  const int p = basis.NumFeatures();
  const int n = static_cast<int>(set.points.size());
  RowMatrix F(n, p);
  Eigen::MatrixXd Y(n, 6);
  PoseBox box;
  box.min.fill(std::numeric_limits<double>::infinity());
  box.max.fill(-std::numeric_limits<double>::infinity());
  for (int i = 0; i < n; ++i) {
    const auto& g = set.points[i];
    const flowfield::StorePose pose =
        flowfield::StorePose::FromGrid(g.x_ft, g.y_ft, g.z_ft, g.dpsi_deg, g.dtheta_deg, g.dphi_deg);
    basis.Features(pose, F.row(i).data());
    const auto c = g.coefficients.ToArray();
    for (int k = 0; k < 6; ++k) Y(i, k) = c[k];
    const std::array<double, 6> v = {g.x_ft, g.y_ft, g.z_ft, g.dpsi_deg, g.dtheta_deg, g.dphi_deg};
    for (int d = 0; d < 6; ++d) {
      box.min[d] = std::min(box.min[d], v[d]);
      box.max[d] = std::max(box.max[d], v[d]);
    }
  }
  const Eigen::VectorXd w = basis.SmoothnessWeights();
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);

  FitResult result;
  result.points = n;
  result.parameters_per_coefficient = p;
  std::array<Eigen::VectorXd, 6> params;
  std::array<Eigen::MatrixXd, 6> covs;
  std::array<std::vector<char>, 6> outlier;
  std::array<SingleFit, 6> full;
  for (int c = 0; c < 6; ++c) {
    const Eigen::VectorXd y = Y.col(c);
    SingleFit f = FitOne(F, y, all, w, options, options.compute_covariance);
    params[c] = f.a;
    full[c].a = f.a;
    full[c].scale = f.scale;
    covs[c] = std::move(f.covariance);
    auto& st = result.stats[c];
    st.noise_sigma = f.sigma;
    outlier[c].assign(n, 0);
    double ss = 0.0;
    int in = 0;
    for (int i = 0; i < n; ++i) {
      const double e = y[i] - F.row(i).dot(f.a);
      if (std::abs(e) > options.outlier_threshold_sigma * f.sigma) {
        outlier[c][i] = 1;
        result.outliers.push_back({static_cast<std::size_t>(i + 1), c, e, e / f.sigma});
      } else {
        ss += e * e;
        ++in;
      }
    }
    st.outliers = static_cast<std::size_t>(n - in);
    st.rms_residual = std::sqrt(ss / std::max(1, in));
    st.cv_rms = std::numeric_limits<double>::quiet_NaN();
    result.termination += fmt::format("{}: {}\n", core::kCoefficientNames[c], f.report);
  }

  if (options.cv_folds >= 2) {
    // Folds: a seeded Fisher-Yates permutation (std::shuffle's algorithm is
    // implementation-defined), dealt round-robin.
    std::vector<int> perm = all;
    std::mt19937_64 rng(options.cv_seed);
    for (int i = n - 1; i > 0; --i) {
      const int j = static_cast<int>(rng() % static_cast<std::uint64_t>(i + 1));
      std::swap(perm[i], perm[j]);
    }
    std::array<double, 6> ss{};
    std::array<int, 6> cnt{};
    for (int k = 0; k < options.cv_folds; ++k) {
      std::vector<int> train, test;
      for (int i = 0; i < n; ++i) (i % options.cv_folds == k ? test : train).push_back(perm[i]);
      for (int c = 0; c < 6; ++c) {
        const Eigen::VectorXd y = Y.col(c);
        const SingleFit f = FitOne(F, y, train, w, options, false, &full[c]);
        for (int r : test) {
          if (outlier[c][r]) continue;
          const double e = y[r] - F.row(r).dot(f.a);
          ss[c] += e * e;
          ++cnt[c];
        }
      }
    }
    for (int c = 0; c < 6; ++c) result.stats[c].cv_rms = std::sqrt(ss[c] / std::max(1, cnt[c]));
  }
  result.model = std::make_shared<ExpansionInterference>(basis, std::move(params), std::move(covs),
                                                         box, set.metadata.mach);
  result.fit_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

FitResult FitInterferenceModel(const flowfield::GridSet& grid,
                               const flowfield::FreeStreamModel& free_stream,
                               const FitOptions& options) {
  if (grid.metadata.content == flowfield::GridContent::kInterference)
    return FitInterference(grid, options);
  return FitInterference(flowfield::ComputeInterference(grid, free_stream).interference, options);
}

}  // namespace storesep::fitting
