// The Ceres fit of the direct-expansion model (and the NLopt choice of its
// oblique wave). The only translation unit
// that includes Ceres (compile time).
#include "storesep/fitting/fit.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <nlopt.hpp>
#include <random>
#include <stdexcept>

#include "storesep/core/units.hpp"
#include "storesep/fitting/internal/costs.hpp"
#include "storesep/fitting/internal/huber_ridge.hpp"
#include "storesep/fitting/internal/ridge_cv.hpp"
#include "storesep/fitting/internal/station_gram.hpp"
#include "storesep/fitting/model_form_error.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {

using internal::RowMatrix;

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
  if (selection_folds < 2)
    return no(fmt::format("selection_folds = {} must be >= 2", selection_folds));
  if (!(selection_time_budget_s > 0.0))
    return no(fmt::format("selection_time_budget_s = {} must be > 0", selection_time_budget_s));
  if (!(station_tolerance_ft >= 0.0) || !(station_tolerance_deg >= 0.0))
    return no("station tolerances must be >= 0");
  if (!(max_memory_mb > 0.0) || !std::isfinite(max_memory_mb))
    return no(fmt::format(
        "max_memory_mb = {:.6g} (fit --max-memory-mb) must be positive and finite", max_memory_mb));
  return true;
}

std::vector<double> Stations(std::vector<double> values, double tolerance) {
  std::sort(values.begin(), values.end());
  std::vector<double> out;
  double sum = 0.0;
  int count = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (count > 0 && values[i] - values[i - 1] > tolerance) {
      out.push_back(sum / count);
      sum = 0.0;
      count = 0;
    }
    sum += values[i];
    ++count;
  }
  if (count > 0) out.push_back(sum / count);
  return out;
}

namespace {

// Stations per pose axis (kPoseAxes order): the values clustered, so that
// a rig grid's scattered poses count as the nodes they were aimed at.
std::array<std::vector<double>, 6> PoseStations(const flowfield::GridSet& set,
                                                const FitOptions& options) {
  std::array<std::vector<double>, 6> st;
  for (int d = 0; d < 6; ++d) {
    std::vector<double> v;
    v.reserve(set.points.size());
    for (const auto& g : set.points) v.push_back(flowfield::AxisValue(g, flowfield::kPoseAxes[d]));
    st[d] = Stations(std::move(v), d < 3 ? options.station_tolerance_ft
                                         : options.station_tolerance_deg);
  }
  return st;
}

}  // namespace

ExpansionBasis BasisForGrid(const flowfield::GridSet& set, const FitOptions& options) {
  const flowfield::GridCoverage cov = flowfield::Coverage(set);
  const std::array<std::vector<double>, 6> st = PoseStations(set, options);
  ExpansionBasis b;
  auto lateral = [&](int d, double* centre, double* scale, int* terms) {
    const auto& ax = cov.axis(flowfield::kPoseAxes[d]);
    const bool swept = st[d].size() > 1;
    *centre = 0.5 * (ax.min + ax.max);
    *scale = swept ? 0.5 * (ax.max - ax.min) : 1.0;
    *terms = swept ? std::min<int>(options.max_xy_terms, static_cast<int>(st[d].size())) : 1;
  };
  lateral(0, &b.x_centre_ft, &b.x_scale_ft, &b.x_terms);
  lateral(1, &b.y_centre_ft, &b.y_scale_ft, &b.y_terms);
  b.decay_length_ft = options.decay_length_ft;
  b.decay_ratio = options.decay_ratio;
  b.z_terms = options.z_terms;
  const auto& zn = st[2];
  b.z_origin_ft = cov.axis(flowfield::GridAxis::kZ).min - options.decay_length_ft;
  if (options.z_bumps && zn.size() >= 3 &&
      zn.size() <= static_cast<std::size_t>(ExpansionBasis::kMaxBumps)) {
    // As many local functions as leave the z functions no more than the z
    // stations (no direction the data cannot see), at the shallowest
    // stations, where the aircraft's local structure is; the deeper ones and
    // the tail beyond the grid are the decays'.
    const std::size_t bumps =
        zn.size() > static_cast<std::size_t>(options.z_terms) ? zn.size() - options.z_terms : 0;
    for (std::size_t j = 0; j < bumps; ++j) {
      const double left = j > 0 ? zn[j] - zn[j - 1] : zn[1] - zn[0];
      const double right = j + 1 < zn.size() ? zn[j + 1] - zn[j] : left;
      b.bump_centres_ft.push_back(zn[j]);
      b.bump_widths_ft.push_back(0.5 * (left + right));
    }
  }
  // Squares of an axis with two stations are not determined: linear only then.
  bool two_node = false;
  for (int d = 0; d < 3; ++d) {
    const auto& ax = cov.axis(flowfield::kPoseAxes[3 + d]);
    b.attitude_swept[d] = st[3 + d].size() > 1;
    b.attitude_scale_rad[d] = b.attitude_swept[d] ? core::DegToRad(0.5 * (ax.max - ax.min)) : 1.0;
    if (b.attitude_swept[d] && st[3 + d].size() < 3) two_node = true;
  }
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
  /// Per grid row (all rows; 0 where not fitted or without neighbours): the
  /// local model-form misfit m_r its neighbours' residuals show
  /// (LocalMisfit).
  std::vector<double> misfit;
  std::string report;
  Eigen::VectorXd residual;  ///< y - F a at every row
  /// The Gram of the rows inside the Huber threshold at `a` (closed-form
  /// fits only): the warm start of the cross-validation folds.
  internal::RowGram inside;
};

double Median(std::vector<double> v);

/// The nearest grid neighbours of every row, in station units (each axis
/// divided by its station spacing; an unswept axis does not count): the
/// 2 per swept axis a product grid's cell has, at least 2. Ties in distance
/// go to the lower row; each row's list is in increasing (distance, row).
/// A k-d tree (median splits, leaves of kLeaf points) finds them: exact,
/// in about n log n instead of the n^2 of comparing every pair.
using Neighbours = std::vector<std::vector<int>>;
Neighbours NearestNeighbours(const std::vector<flowfield::StorePose>& poses,
                             const std::array<std::vector<double>, 6>& stations) {
  const int n = static_cast<int>(poses.size());
  std::array<double, 6> scale{};
  int swept = 0;
  for (int d = 0; d < 6; ++d) {
    const std::vector<double>& s = stations[d];
    if (s.size() >= 2) {
      scale[d] = 1.0 / ((s.back() - s.front()) / static_cast<double>(s.size() - 1));
      ++swept;
    }
  }
  const int k = std::clamp(2 * swept, 2, std::max(2, n - 1));
  std::vector<PoseVector> v(n);
  for (int i = 0; i < n; ++i) {
    v[i] = PoseVectorOf(poses[i]);
    for (int d = 0; d < 6; ++d) v[i][d] *= scale[d];
  }
  Neighbours out(n);
  const int m = std::min(k, n - 1);
  if (m <= 0) return out;

  // The tree: `index` permuted so that each node's points are a range; an
  // inner node splits its range at the median of its widest axis.
  constexpr int kLeaf = 16;
  struct Node {
    int begin, end;      // range in `index`
    int axis = -1;       // -1: leaf
    double split = 0.0;  // points [begin, mid) have v[axis] <= split <= points [mid, end)
    int left = -1, right = -1;
  };
  std::vector<int> index(n);
  std::iota(index.begin(), index.end(), 0);
  std::vector<Node> nodes;
  nodes.reserve(2 * n / kLeaf + 2);
  auto build = [&](auto&& self, int begin, int end) -> int {
    const int id = static_cast<int>(nodes.size());
    nodes.push_back({begin, end});
    if (end - begin <= kLeaf) return id;
    int axis = 0;
    double widest = -1.0;
    for (int d = 0; d < 6; ++d) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int t = begin; t < end; ++t) {
        lo = std::min(lo, v[index[t]][d]);
        hi = std::max(hi, v[index[t]][d]);
      }
      if (hi - lo > widest) widest = hi - lo, axis = d;
    }
    if (!(widest > 0.0)) return id;  // all points alike: a leaf
    const int mid = begin + (end - begin) / 2;
    std::nth_element(index.begin() + begin, index.begin() + mid, index.begin() + end,
                     [&](int a, int b) { return v[a][axis] < v[b][axis]; });
    const double split = v[index[mid]][axis];
    const int left = self(self, begin, mid);
    const int right = self(self, mid, end);
    nodes[id].axis = axis;
    nodes[id].split = split;
    nodes[id].left = left;
    nodes[id].right = right;
    return id;
  };
  build(build, 0, n);

  // Query: the m smallest (d2, j) pairs, d2 as the pairwise comparison
  // computed it. A subtree is skipped only if the plane's distance squared
  // exceeds the m-th best d2 (every d2 in it is at least that: rounding is
  // monotone), so ties are still found.
  std::vector<std::pair<double, int>> best;  // max-heap on (d2, j)
  auto visit = [&](auto&& self, int id, int i) -> void {
    const Node& nd = nodes[id];
    if (nd.axis < 0) {
      for (int t = nd.begin; t < nd.end; ++t) {
        const int j = index[t];
        if (j == i) continue;
        double d2 = 0.0;
        for (int d = 0; d < 6; ++d) d2 += (v[i][d] - v[j][d]) * (v[i][d] - v[j][d]);
        const std::pair<double, int> c{d2, j};
        if (static_cast<int>(best.size()) < m) {
          best.push_back(c);
          std::push_heap(best.begin(), best.end());
        } else if (c < best.front()) {
          std::pop_heap(best.begin(), best.end());
          best.back() = c;
          std::push_heap(best.begin(), best.end());
        }
      }
      return;
    }
    const double delta = v[i][nd.axis] - nd.split;
    const int near = delta < 0.0 ? nd.left : nd.right;
    const int far = delta < 0.0 ? nd.right : nd.left;
    self(self, near, i);
    if (static_cast<int>(best.size()) < m || delta * delta <= best.front().first)
      self(self, far, i);
  };
  for (int i = 0; i < n; ++i) {
    best.clear();
    visit(visit, 0, i);
    std::sort_heap(best.begin(), best.end());
    out[i].reserve(m);
    for (const auto& [d2, j] : best) out[i].push_back(j);
  }
  return out;
}

/// Local model-form misfit at each fitted row: what its neighbours'
/// residuals hold beyond the noise, m_r^2 = max(0, (median |e_j| / 0.6745)^2
/// - s^2) (0.6745 s is the median |e| of N(0, s^2) noise). A point the model
/// family cannot follow has neighbours that share the misfit; a wild point
/// has neighbours that do not (docs/fitting.md, "Outliers").
// `residual`: y - F a at every row.
std::vector<double> LocalMisfit(const Eigen::VectorXd& residual, const std::vector<int>& rows,
                                const Neighbours* neighbours, double s) {
  std::vector<double> m(residual.size(), 0.0);
  if (neighbours == nullptr) return m;
  std::vector<double> e(residual.size(), std::numeric_limits<double>::quiet_NaN());
  for (int r : rows) e[r] = residual[r];
  std::vector<double> absn;
  for (int r : rows) {
    absn.clear();
    for (int j : (*neighbours)[r])
      if (!std::isnan(e[j])) absn.push_back(std::abs(e[j]));
    if (absn.empty()) continue;
    const double spread = Median(absn) / 0.6745;
    m[r] = std::sqrt(std::max(0.0, spread * spread - s * s));
  }
  return m;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

// Row Grams of the chosen basis from its station Grams where the rows share
// few depths (internal/station_gram.hpp: a row costs nh^2 / 2 instead of
// p^2 / 2, plus p^2 per station), else rank updates of F's rows.
internal::GramUpdate FactoredUpdate(const ExpansionBasis& basis,
                                    const std::vector<flowfield::StorePose>& poses,
                                    const RowMatrix& F) {
  return [&basis, &poses, &F](const std::vector<int>& rows, double sign, Eigen::MatrixXd* lower,
                              const std::vector<double>& weights) {
    // Below ~64 rows the expansion (p^2 per station) costs more than it saves.
    if (rows.size() < 64 || !internal::StationGram::WorthIt(poses, rows)) {
      internal::AddRows(F, rows, sign, lower, weights);
      return;
    }
    const internal::StationGram sg(basis, poses, nullptr, rows, weights);
    Eigen::MatrixXd T = Eigen::MatrixXd::Zero(F.cols(), F.cols());
    sg.AddTo(basis, {}, &T, nullptr);
    if (sign > 0.0)
      *lower += T;
    else
      *lower -= T;
  };
}

// Cauchy: Ceres from the closed-form start (the loss is not convex and
// reweights every row at every step: the one nonlinear solve left). The
// problem is kept for ceres::Covariance.
struct CauchySolve {
  std::unique_ptr<ceres::LossFunction> loss;
  std::unique_ptr<ceres::Problem> problem;  // destroyed before `loss`
  Eigen::VectorXd a;                        // the parameter block
  std::string report;
};

std::unique_ptr<CauchySolve> SolveCauchy(const RowMatrix& F, const Eigen::VectorXd& y,
                                         const std::vector<int>& rows,
                                         const Eigen::VectorXd& weights, const FitOptions& o,
                                         double scale, const Eigen::VectorXd& start) {
  auto c = std::make_unique<CauchySolve>();
  c->a = start;
  const int p = static_cast<int>(F.cols());
  c->loss = std::make_unique<ceres::CauchyLoss>(o.huber_delta);
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  c->problem = std::make_unique<ceres::Problem>(po);
  for (int r : rows)
    c->problem->AddResidualBlock(new internal::PointCost(F.row(r).data(), p, y[r], scale),
                                 c->loss.get(), c->a.data());
  // lambda / s^2: in data units the ridge normal equations (F'F + lambda W^2)
  // a = F'y, as the closed-form fits.
  if (o.regularisation > 0.0)
    c->problem->AddResidualBlock(
        new internal::RegularisationCost(weights, o.regularisation / (scale * scale)), nullptr,
        c->a.data());
  ceres::Solver::Options so;
  so.logging_type = ceres::SILENT;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.num_threads = 1;
  so.max_num_iterations = o.max_iterations;
  so.initial_trust_region_radius = 1e12;
  // Relative cost change 1e-7: far below the CV error's own sampling noise.
  so.function_tolerance = 1e-7;
  so.gradient_tolerance = 1e-10;
  so.parameter_tolerance = 1e-7;
  ceres::Solver::Summary summary;
  ceres::Solve(so, c->problem.get(), &summary);
  c->report = summary.BriefReport();
  if (!summary.IsSolutionUsable())
    throw std::runtime_error("fit: Ceres found no usable solution: " + summary.message);
  return c;
}

// ceres::Covariance (DENSE_SVD) of a Cauchy solve, in the residuals' units
// (divided by the noise scale).
Eigen::MatrixXd CauchyCovariance(CauchySolve& c) {
  const int p = static_cast<int>(c.a.size());
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  co.min_reciprocal_condition_number = 1e-14;
  co.num_threads = 1;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{c.a.data(), c.a.data()}};
  if (!cov.Compute(blocks, c.problem.get()))
    throw std::runtime_error("fit: ceres::Covariance failed (parameters not determined)");
  RowMatrix C(p, p);
  cov.GetCovarianceBlock(c.a.data(), c.a.data(), C.data());
  return C;
}

// Fits one coefficient on `rows` of (F, y). `gram`: a Gram of rows of F
// (internal::RowGram; the Gram of every row for a full fit, a warm start's
// for a fold): the closed-form solves add and take out rows from it.
// A warm start (`start`) is a cross-validation fold: its rows come without
// the full fit's outliers, so the hard-rejection pass is skipped.
// `neighbours` (optional): rows beyond the threshold are rejected only if
// they also stand out from their neighbours' misfit (LocalMisfit).
SingleFit FitOne(const RowMatrix& F, const Eigen::VectorXd& y, const std::vector<int>& rows,
                 internal::RowGram gram, const Eigen::VectorXd& weights, const FitOptions& o,
                 bool covariance, const internal::GramUpdate* update,
                 const SingleFit* start = nullptr, const Neighbours* neighbours = nullptr) {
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
    // the normal equations, s = 1.4826 MAD of its residuals (robust to
    // outliers).
    std::vector<char> want(F.rows(), 0);
    for (int r : rows) want[r] = 1;
    internal::MakeHold(F, want, &gram, update);
    Eigen::MatrixXd A = gram.lower.selfadjointView<Eigen::Lower>();
    Eigen::VectorXd yr = Eigen::VectorXd::Zero(F.rows());
    for (int r : rows) yr[r] = y[r];
    const Eigen::VectorXd b = F.transpose() * yr;
    const double ridge =
        std::max(o.regularisation, 1e-8 * std::max(1.0, A.diagonal().maxCoeff()));
    A.diagonal() += (ridge * weights.array().square()).matrix();
    out.a = A.ldlt().solve(b);
    std::vector<double> absr;
    absr.reserve(n);
    for (int r : rows) absr.push_back(std::abs(y[r] - F.row(r).dot(out.a)));
    out.scale = std::max(1.4826 * Median(absr), 1e-12);
  }

  // Pass 2: the robust, regularised fit. Huber and least squares in closed
  // form (internal/huber_ridge.hpp: Newton on the Huber pieces, the minimum
  // of the objective Ceres's HuberLoss had), Cauchy with Ceres. In data
  // units the ridge normal equations are (F'F + lambda W^2) a = F'y.
  const double threshold = o.loss == Loss::kHuber ? o.huber_delta * out.scale
                                                  : std::numeric_limits<double>::infinity();
  const Eigen::VectorXd ridge = (o.regularisation * weights.array().square()).matrix();
  std::unique_ptr<CauchySolve> cauchy;
  internal::HuberRidgeFit huber;
  auto solve = [&](const std::vector<int>& use) {
    if (o.loss == Loss::kCauchy) {
      cauchy = SolveCauchy(F, y, use, weights, o, out.scale, out.a);
      out.a = cauchy->a;
      out.report = cauchy->report;
    } else {
      huber = internal::FitHuberRidge(F, y, use, ridge, threshold, out.a, std::move(gram),
                                      o.max_iterations, update);
      gram = huber.inside;
      out.a = huber.a;
      out.report = huber.report;
    }
  };
  solve(rows);

  // Pass 3, hard rejection: points beyond k s are dropped and the fit
  // repeated (a redescending step: Huber's bounded but non-zero pull of gross
  // outliers is removed).
  std::vector<int> last = rows;
  auto limit = [&](int r) {
    return o.outlier_threshold_sigma * std::hypot(out.scale, out.misfit[r]);
  };
  out.misfit.assign(F.rows(), 0.0);
  out.residual = y - F * out.a;
  if (o.loss != Loss::kLeastSquares && start == nullptr) {
    out.misfit = LocalMisfit(out.residual, rows, neighbours, out.scale);
    std::vector<int> kept;
    kept.reserve(n);
    for (int r : rows)
      if (std::abs(out.residual[r]) < limit(r)) kept.push_back(r);
    if (kept.size() < rows.size() && static_cast<int>(kept.size()) > p) {
      solve(kept);
      last = std::move(kept);
      out.residual = y - F * out.a;
    }
  }

  // Noise: inlier residuals (|r| < k s) with the degrees-of-freedom correction.
  double ss = 0.0;
  int inliers = 0;
  for (int r : rows) {
    const double e = out.residual[r];
    if (std::abs(e) < o.outlier_threshold_sigma * out.scale) {
      ss += e * e;
      ++inliers;
    }
  }
  out.sigma = std::sqrt(ss / std::max(1, inliers - p));

  if (covariance) {
    // The inverse Hessian of the last problem (Ceres's covariance of its
    // corrected residuals), rescaled to the estimated noise.
    if (cauchy) {
      const double k = out.sigma / out.scale;  // Ceres's residuals were divided by s
      out.covariance = k * k * CauchyCovariance(*cauchy);
    } else {
      out.covariance = out.sigma * out.sigma *
                       internal::HuberInverseHessian(F, y, last, ridge, threshold, huber, update);
    }
  }
  if (!cauchy) out.inside = std::move(huber.inside);
  return out;
}

// The oblique wave's geometry (ExpansionBasis::wave) by screening: plain
// least squares of all six coefficients with the wave's features (a tiny
// ridge only for conditioning), scored by generalised cross-validation,
// GCV_c = n RSS_c / (n - p)^2, summed over the coefficients in units of
// their noise scales. The basis without the wave is scored alike; the wave
// is kept only if it scores lower. The features split as F = [F_b | W M]
// with W the wave's step at each point and M (the wave features' other
// factors) fixed, so each trial geometry costs only the W M blocks of the
// normal equations. Points that share (x, z) share W (a product grid has
// one group per x-z node): their blocks are summed once per group, so that
// a trial geometry costs a sum over the groups, not over the points.
class WaveScreen {
 public:
  WaveScreen(const ExpansionBasis& basis, const std::vector<flowfield::StorePose>& poses,
             const Eigen::MatrixXd& Y)
      : Y_(Y), n_(static_cast<int>(poses.size())) {
    ExpansionBasis b = basis;
    b.wave = true;
    b.wave_x_ft = 1e12;  // W = 1 everywhere: the last columns are M
    b.wave_slope = 0.0;
    b.wave_width_ft = 1.0;
    const int p = b.NumFeatures();
    pw_ = b.NumWaveFeatures();
    pb_ = p - pw_;
    x_.resize(n_);
    z_.resize(n_);
    for (int i = 0; i < n_; ++i) {
      x_[i] = poses[i].p_cg_P_ft.x();
      z_[i] = poses[i].p_cg_P_ft.z();
    }
    yy_ = Y_.colwise().squaredNorm().transpose();
    Eigen::MatrixXd R;  // the base fit's residuals
    if (!Group(b, poses, &R)) {
      RowMatrix F(n_, p);
      for (int i = 0; i < n_; ++i) b.Features(poses[i], F.row(i).data());
      Fb_ = F.leftCols(pb_);
      M_ = F.rightCols(pw_);
      Gbb_ = Eigen::MatrixXd::Zero(pb_, pb_);
      Gbb_.selfadjointView<Eigen::Lower>().rankUpdate(Fb_.transpose());
      Gbb_ = Gbb_.selfadjointView<Eigen::Lower>();
      Bb_ = Fb_.transpose() * Y_;
      R = Y_ - Fb_ * Solve(Gbb_, Bb_);
    }
    // Noise scales: 1.4826 MAD of the base fit's residuals (robust).
    for (int c = 0; c < 6; ++c) {
      std::vector<double> absr(n_);
      for (int i = 0; i < n_; ++i) absr[i] = std::abs(R(i, c));
      scale_[c] = std::max(1.4826 * Median(absr), 1e-12);
    }
    base_score_ = Score(Gbb_, Bb_, Solve(Gbb_, Bb_), pb_);
  }

  double base_score() const { return base_score_; }

  /// GCV score with the wave at front x = wave_x + slope z, width (ft).
  double Score(double wave_x_ft, double slope, double width_ft) const {
    if (!groups_.empty()) return GroupedScore(wave_x_ft, slope, width_ft);
    Eigen::VectorXd W(n_);
    for (int i = 0; i < n_; ++i)
      W[i] = 0.5 * (1.0 - std::tanh((x_[i] - wave_x_ft - slope * z_[i]) / width_ft));
    const RowMatrix Fw = W.asDiagonal() * M_;
    const int p = pb_ + pw_;
    Eigen::MatrixXd G(p, p);
    G.topLeftCorner(pb_, pb_) = Gbb_;
    G.topRightCorner(pb_, pw_) = Fb_.transpose() * Fw;
    G.bottomLeftCorner(pw_, pb_) = G.topRightCorner(pb_, pw_).transpose();
    G.bottomRightCorner(pw_, pw_) = Fw.transpose() * Fw;
    Eigen::MatrixXd B(p, 6);
    B.topRows(pb_) = Bb_;
    B.bottomRows(pw_) = Fw.transpose() * Y_;
    return Score(G, B, Solve(G, B), p);
  }

 private:
  // The x-z groups' blocks F_b'M, M'M and M'Y, and the base Gram G_bb, B_b,
  // from the small Grams of the pose factors (f = s o h[u],
  // internal/station_gram.hpp: the points of a group share z, so s), and
  // the base fit's residuals (*R). False (nothing made) if the points do
  // not share few x-z nodes: a rig grid's scattered poses.
  struct XzGroup {
    double x = 0.0, z = 0.0;
    Eigen::MatrixXd bw, ww, wy;  // F_b'M, M'M, M'Y over the group's points
  };
  bool Group(const ExpansionBasis& b, const std::vector<flowfield::StorePose>& poses,
             Eigen::MatrixXd* R) {
    std::vector<int> order(n_);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int i, int j) {
      return x_[i] < x_[j] || (x_[i] == x_[j] && z_[i] < z_[j]);
    });
    std::vector<std::pair<int, int>> ranges;  // [begin, end) in `order`
    for (int i = 0; i < n_; ++i)
      if (i == 0 || x_[order[i]] != x_[order[i - 1]] || z_[order[i]] != z_[order[i - 1]])
        ranges.push_back({i, i + 1});
      else
        ranges.back().second = i + 1;
    // Worth it only with several points a group.
    if (static_cast<int>(ranges.size()) * 8 > n_) return false;
    const int p = pb_ + pw_, nh = b.NumPoseFactors();
    const std::vector<int> u = b.PoseFactorIndex();
    std::vector<double> s(p);
    // Expanded block of the group's small Gram Q: rows r0.., columns c0...
    auto expand = [&](const Eigen::MatrixXd& Q, int r0, int rows, int c0, int cols) {
      Eigen::MatrixXd E(rows, cols);
      for (int c = 0; c < cols; ++c)
        for (int r = 0; r < rows; ++r)
          E(r, c) = s[r0 + r] * s[c0 + c] * Q(u[r0 + r], u[c0 + c]);
      return E;
    };
    Gbb_ = Eigen::MatrixXd::Zero(pb_, pb_);
    Bb_ = Eigen::MatrixXd::Zero(pb_, 6);
    std::vector<RowMatrix> H(ranges.size());
    for (std::size_t g = 0; g < ranges.size(); ++g) {
      const auto [lo, hi] = ranges[g];
      const int m = hi - lo;
      H[g].resize(m, nh);
      Eigen::MatrixXd Yg(m, 6);
      for (int i = 0; i < m; ++i) {
        b.PoseFactors(poses[order[lo + i]], H[g].row(i).data());
        Yg.row(i) = Y_.row(order[lo + i]);
      }
      Eigen::MatrixXd Q = Eigen::MatrixXd::Zero(nh, nh);
      Q.selfadjointView<Eigen::Lower>().rankUpdate(H[g].transpose());
      Q = Q.selfadjointView<Eigen::Lower>();
      const Eigen::MatrixXd V = H[g].transpose() * Yg;
      XzGroup xg;
      xg.x = x_[order[lo]];
      xg.z = z_[order[lo]];
      b.ZFactors(xg.z, s.data());
      Gbb_ += expand(Q, 0, pb_, 0, pb_);
      xg.bw = expand(Q, 0, pb_, pb_, pw_);
      xg.ww = expand(Q, pb_, pw_, pb_, pw_);
      xg.wy.resize(pw_, 6);
      for (int a = 0; a < pb_; ++a) Bb_.row(a) += s[a] * V.row(u[a]);
      for (int a = 0; a < pw_; ++a) xg.wy.row(a) = s[pb_ + a] * V.row(u[pb_ + a]);
      groups_.push_back(std::move(xg));
    }
    // Residuals of the base fit: F_b A = H (sum over features of s_a A_a
    // onto their pose factor).
    const Eigen::MatrixXd A = Solve(Gbb_, Bb_);
    R->resize(n_, 6);
    for (std::size_t g = 0; g < ranges.size(); ++g) {
      b.ZFactors(groups_[g].z, s.data());
      Eigen::MatrixXd At = Eigen::MatrixXd::Zero(nh, 6);
      for (int a = 0; a < pb_; ++a) At.row(u[a]) += s[a] * A.row(a);
      const Eigen::MatrixXd fit = H[g] * At;
      for (int i = ranges[g].first; i < ranges[g].second; ++i)
        R->row(order[i]) = Y_.row(order[i]) - fit.row(i - ranges[g].first);
    }
    return true;
  }
  double GroupedScore(double wave_x_ft, double slope, double width_ft) const {
    const int p = pb_ + pw_;
    Eigen::MatrixXd G(p, p);
    Eigen::MatrixXd B(p, 6);
    G.topLeftCorner(pb_, pb_) = Gbb_;
    G.topRightCorner(pb_, pw_).setZero();
    G.bottomRightCorner(pw_, pw_).setZero();
    B.topRows(pb_) = Bb_;
    B.bottomRows(pw_).setZero();
    for (const XzGroup& g : groups_) {
      const double W = 0.5 * (1.0 - std::tanh((g.x - wave_x_ft - slope * g.z) / width_ft));
      G.topRightCorner(pb_, pw_) += W * g.bw;
      G.bottomRightCorner(pw_, pw_) += (W * W) * g.ww;
      B.bottomRows(pw_) += W * g.wy;
    }
    G.bottomLeftCorner(pw_, pb_) = G.topRightCorner(pb_, pw_).transpose();
    return Score(G, B, Solve(G, B), p);
  }

  static Eigen::MatrixXd Solve(const Eigen::MatrixXd& G, const Eigen::MatrixXd& B) {
    Eigen::MatrixXd A = G;
    A.diagonal().array() += 1e-10 * std::max(1.0, G.diagonal().maxCoeff());
    return A.ldlt().solve(B);
  }
  double Score(const Eigen::MatrixXd& G, const Eigen::MatrixXd& B, const Eigen::MatrixXd& A,
               int p) const {
    if (n_ <= p) return std::numeric_limits<double>::infinity();
    double score = 0.0;
    for (int c = 0; c < 6; ++c) {
      // RSS = y'y - 2 a'F'y + a'F'F a.
      const double rss = std::max(
          0.0, yy_[c] - 2.0 * A.col(c).dot(B.col(c)) + A.col(c).dot(G * A.col(c)));
      score += n_ * rss / (double(n_ - p) * (n_ - p)) / (scale_[c] * scale_[c]);
    }
    return score / 6.0;
  }

  const Eigen::MatrixXd& Y_;
  int n_, pb_ = 0, pw_ = 0;
  std::vector<double> x_, z_;
  RowMatrix Fb_, M_;
  Eigen::MatrixXd Gbb_, Bb_;
  Eigen::VectorXd yy_;
  std::array<double, 6> scale_{};
  double base_score_ = 0.0;
  std::vector<XzGroup> groups_;  // empty: the direct path (Fb_, M_)
};

/// `basis` with the oblique wave whose screening score is lowest, or
/// unchanged if no wave beats the basis without one.
ExpansionBasis ChooseWave(const ExpansionBasis& basis,
                          const std::vector<flowfield::StorePose>& poses,
                          const Eigen::MatrixXd& Y, const flowfield::GridCoverage& cov,
                          const std::array<std::vector<double>, 6>& stations) {
  const auto& xa = cov.axis(flowfield::GridAxis::kX);
  const auto& za = cov.axis(flowfield::GridAxis::kZ);
  if (stations[0].size() < 2 || stations[2].size() < 3) return basis;
  // The wave and the local z functions are two ways of carrying the local
  // structure near the aircraft: the wave is tried in place of the local
  // functions, and the basis with them is the one it must beat.
  ExpansionBasis without_bumps = basis;
  without_bumps.bump_centres_ft.clear();
  without_bumps.bump_widths_ft.clear();
  const WaveScreen screen(without_bumps, poses, Y);
  const double base_score =
      basis.bump_centres_ft.empty() ? screen.base_score() : WaveScreen(basis, poses, Y).base_score();
  const double dx = xa.max - xa.min, zm = 0.5 * (za.min + za.max);
  // Variables: the front's x at mid-depth zm (ft), its slope dx/dz, and
  // log10 of its width (ft); bounds keep the front within half the x range
  // of the grid at mid-depth, the slope within +-3 (a front within 18 deg
  // of the x axis is a wave the z stations cannot place) and the width
  // between 2.5 % and 100 % of the x range.
  const std::vector<double> lo = {xa.min - 0.5 * dx, -3.0, std::log10(0.025 * dx)};
  const std::vector<double> hi = {xa.max + 0.5 * dx, 3.0, std::log10(dx)};
  auto score = [&](const std::vector<double>& v) {
    return screen.Score(v[0] - v[1] * zm, v[1], std::pow(10.0, v[2]));
  };
  // A coarse scan first (the score has a local minimum wherever the front
  // passes near a station's step), then BOBYQA from its three best points.
  std::vector<std::pair<double, std::vector<double>>> scan;
  const double w0 = std::log10(0.25 * dx);
  for (int i = 0; i <= 12; ++i)
    for (int j = 0; j <= 8; ++j) {
      const std::vector<double> v = {lo[0] + (hi[0] - lo[0]) * i / 12.0, -2.0 + 0.5 * j, w0};
      scan.emplace_back(score(v), v);
    }
  std::partial_sort(scan.begin(), scan.begin() + 3, scan.end(),
                    [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<double> best = scan.front().second;
  double best_score = scan.front().first;
  for (int start = 0; start < 3; ++start) {
    nlopt::opt opt(nlopt::LN_BOBYQA, 3);
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
    opt.set_maxeval(60);
    opt.set_xtol_abs({0.005 * dx, 0.005, 0.005});
    opt.set_initial_step({0.1 * dx, 0.2, 0.2});
    opt.set_min_objective(
        [](const std::vector<double>& v, std::vector<double>&, void* data) {
          return (*static_cast<decltype(score)*>(data))(v);
        },
        &score);
    std::vector<double> v = scan[start].second;
    double f = scan[start].first;
    try {
      opt.optimize(v, f);
    } catch (const std::exception&) {
      // A roundoff-limited stop: NLopt leaves the best point found in v.
    }
    if (f < best_score) best = v, best_score = f;
  }
  // The lowest of the three: with the local functions, without them, and
  // with the wave in their place.
  if (!(best_score < base_score && best_score < screen.base_score()))
    return screen.base_score() < base_score ? without_bumps : basis;
  ExpansionBasis b = without_bumps;
  b.wave = true;
  b.wave_slope = best[1];
  b.wave_x_ft = best[0] - best[1] * zm;
  b.wave_width_ft = std::pow(10.0, best[2]);
  b.Validate();
  return b;
}

// The basis selection (FitOptions::select_basis): closed-form ridge k-fold
// CV over basis sizes, decay length and lambda (internal/ridge_cv.hpp); then,
// if the screening finds an oblique wave, the same search with the wave in
// place of the local z functions, kept if it scores within 1 %.
ExpansionBasis SelectBasisFor(const flowfield::GridSet& set, const FitOptions& options,
                              const std::vector<flowfield::StorePose>& poses,
                              const Eigen::MatrixXd& Y, const flowfield::GridCoverage& coverage,
                              const std::array<std::vector<double>, 6>& stations,
                              double* regularisation, BasisSelectionSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto& zs = stations[2];
  const int nz = static_cast<int>(zs.size());
  // The largest basis: the options' sizes, local z functions at every
  // station but the deepest.
  FitOptions big = options;
  big.z_terms = 1;
  ExpansionBasis largest = BasisForGrid(set, big);
  largest.z_terms = options.z_terms;
  const ExpansionBasis start_basis = BasisForGrid(set, options);
  internal::SelectionSpace sp;
  sp.largest = largest;
  sp.z_stations = nz;
  sp.z_min_ft = coverage.axis(flowfield::GridAxis::kZ).min;
  sp.most = {largest.x_terms, largest.y_terms, std::max(1, std::min(options.z_terms, nz - 1)),
             largest.quadratic_attitude ? 2 : 1, !largest.bump_centres_ft.empty()};
  sp.start = {start_basis.x_terms, start_basis.y_terms, std::min(options.z_terms, sp.most.z_terms),
              start_basis.quadratic_attitude ? 2 : 1, !start_basis.bump_centres_ft.empty()};
  // Decay lengths: no shorter than the mean z spacing (a shorter decay
  // wiggles between the stations and is not seen by the data), no longer
  // than twice the grid's depth.
  const double depth = zs.size() > 1 ? zs.back() - zs.front() : 1.0;
  const double spacing = zs.size() > 1 ? depth / (nz - 1) : 1.0;
  sp.min_decay_length_ft = std::max(0.05, spacing);
  sp.max_decay_length_ft = std::max(sp.min_decay_length_ft * 1.5, 2.0 * depth);
  sp.start_decay_length_ft = options.decay_length_ft;
  sp.start_regularisation = std::max(options.regularisation, sp.min_regularisation);
  // Rows and noise scales from a small ridge fit (gross outliers left out).
  internal::BasisSize screen_size = sp.start;
  screen_size.z_terms = std::min(3, sp.most.z_terms);
  screen_size.attitude = std::min(1, screen_size.attitude);
  screen_size.bumps = false;
  const ExpansionBasis screen_basis = internal::CutBasis(
      internal::WithDecayLength(largest, std::clamp(options.decay_length_ft,
                                                    sp.min_decay_length_ft,
                                                    sp.max_decay_length_ft),
                                sp.z_min_ft),
      screen_size, nz);
  std::vector<int> rows;
  std::array<double, 6> scale{};
  internal::ScreenRows(poses, Y, screen_basis, 1e-3, 2.0 * options.outlier_threshold_sigma, &rows,
                       &scale);
  internal::RidgeCv cv(poses, Y, rows, options.selection_folds, options.cv_seed, scale);
  internal::BasisChoice choice = internal::SelectBasis(cv, sp, options);
  ExpansionBasis basis = choice.basis;
  double lambda = choice.regularisation;
  double score = choice.summary.score;
  if (options.oblique_wave && nz >= 3 && stations[0].size() >= 2) {
    if (options.progress) options.progress(0.0, "oblique wave");
    // The wave's own screening (ChooseWave: least-squares GCV of the basis
    // with the local z functions, without them, and with the wave in their
    // place) decides whether a wave is there; the k-fold score only guards
    // the fit inside the grid (the wave may cost at most 1 % of it). Random
    // folds of a product grid hold out points whose station the training
    // rows still see, so they hardly tell a wave that crosses the stations
    // from local z functions that do not; below the grid the two differ
    // (docs/fitting.md, "Basis selection").
    // The geometry is screened on the start basis without x powers: the
    // front is placed by the data's x structure, which such a basis can only
    // carry with the wave. With x powers, a wave elsewhere and the powers
    // explain the few x nodes alike (measured on the fuselage field with 3 x
    // powers and 5 z decays: the front's mirror, x = -1.34 + 0.81 z, against
    // the shock's 1.5 - 0.577 z; without them 1.41 - 0.544 z).
    // Least squares on the screened rows only: a gross outlier would pull
    // the front.
    std::vector<flowfield::StorePose> rposes;
    rposes.reserve(rows.size());
    Eigen::MatrixXd rY(static_cast<Eigen::Index>(rows.size()), 6);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      rposes.push_back(poses[rows[i]]);
      rY.row(static_cast<Eigen::Index>(i)) = Y.row(rows[i]);
    }
    const int nr = static_cast<int>(rows.size());
    ExpansionBasis wave_screen_basis = start_basis;
    wave_screen_basis.x_terms = 1;
    const ExpansionBasis screened =
        nr > wave_screen_basis.NumFeatures()
            ? ChooseWave(wave_screen_basis, rposes, rY, coverage, stations)
            : wave_screen_basis;
    // Kept only if it also lowers the screening score of the start basis
    // with its x powers: a wave that only stands in for them (on the
    // wing/pylon field a step at an x node, of any width between the nodes)
    // is no structure of the field.
    bool keep_wave = screened.wave;
    if (keep_wave && nr > start_basis.NumFeatures() + screened.NumWaveFeatures()) {
      ExpansionBasis judged = start_basis;
      judged.bump_centres_ft.clear();
      judged.bump_widths_ft.clear();
      const WaveScreen judge(judged, rposes, rY);
      const double with_wave =
          judge.Score(screened.wave_x_ft, screened.wave_slope, screened.wave_width_ft);
      keep_wave = with_wave < judge.base_score();
    }
    if (keep_wave) {
      // The sizes, decay length and lambda chosen again with the wave in the
      // basis and without the local z functions (the two carry the same
      // local structure): on sizes chosen for the local functions the wave
      // is starved (docs/fitting.md, "Basis selection").
      internal::SelectionSpace wsp = sp;
      wsp.largest.bump_centres_ft.clear();
      wsp.largest.bump_widths_ft.clear();
      wsp.largest.wave = true;
      wsp.largest.wave_x_ft = screened.wave_x_ft;
      wsp.largest.wave_slope = screened.wave_slope;
      wsp.largest.wave_width_ft = screened.wave_width_ft;
      wsp.most.bumps = false;
      wsp.start = choice.size;
      wsp.start.bumps = false;
      wsp.start_decay_length_ft = choice.basis.decay_length_ft;
      wsp.start_regularisation = lambda;
      FitOptions rest = options;  // what is left of the time budget
      rest.selection_time_budget_s = std::max(
          1e-3, options.selection_time_budget_s -
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      const internal::BasisChoice wave = internal::SelectBasis(cv, wsp, rest);
      choice.summary.candidates += wave.summary.candidates;
      if (wave.summary.score <= 1.01 * score) {
        const int candidates = choice.summary.candidates;
        choice = wave;
        choice.summary.candidates = candidates;
        choice.summary.chosen += fmt::format(
            "; oblique wave at x = {:.3g} {:+.3g} z ft, width {:.3g} ft in place of the local z "
            "functions",
            wave.basis.wave_x_ft, wave.basis.wave_slope, wave.basis.wave_width_ft);
        basis = wave.basis;
        lambda = wave.regularisation;
        score = wave.summary.score;
      }
    }
  }
  *regularisation = lambda;
  *summary = choice.summary;
  summary->score = score;
  summary->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return basis;
}

// The pure-noise variance and the lack of fit of `basis` (fitted with ridge
// weight `lambda`) per coefficient, from a basis that contains it and is
// saturated in z (`large`): closed-form least squares of both on `rows`
// (ridge lambda W^2 for `basis`, a conditioning jitter for `large`). With
// H the hat matrix of a fit and nu = 2 tr H - tr H^2 its residual degrees
// of freedom used, E[RSS] = sigma^2 (n - nu) + ||(I - H) t||^2 (t the true
// values at the poses): the large basis's RSS / (n - nu_L) estimates the
// noise variance without most of the chosen basis's lack of fit (the
// classical lack-of-fit F test), and the chosen basis's mean squared lack
// of fit at the data poses is RSS_c / n - sigma_pure^2 (n - nu_c) / n.
// It sees only the lack of fit the large basis removes (docs/fitting.md,
// "Uncertainty").
struct LackOfFit {
  std::array<double, 6> pure_noise_variance{};  ///< NaN: not estimated
  std::array<double, 6> bias_variance{};
};

LackOfFit EstimateLackOfFit(const RowMatrix& F, const internal::RowGram& gram,
                            const internal::GramUpdate* update,
                            const ExpansionBasis& basis, const ExpansionBasis& large,
                            double lambda, const std::vector<flowfield::StorePose>& poses,
                            const Eigen::MatrixXd& Y, const std::vector<int>& rows) {
  LackOfFit out;
  out.pure_noise_variance.fill(std::numeric_limits<double>::quiet_NaN());
  const int n = static_cast<int>(rows.size());
  // RSS per coefficient and nu of the ridge fit with Gram G (both triangles)
  // and right-hand sides B; `residuals` gives Y - F a on the rows.
  auto fit = [&](const Eigen::MatrixXd& G, const Eigen::MatrixXd& B, const Eigen::VectorXd& ridge,
                 const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& residuals,
                 Eigen::VectorXd* rss, double* nu) {
    Eigen::MatrixXd A = G;
    A.diagonal() += (ridge.array() + 1e-10 * std::max(1.0, G.diagonal().maxCoeff())).matrix();
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
    const Eigen::MatrixXd a = ldlt.solve(B);
    *rss = residuals(a).colwise().squaredNorm().transpose();
    const Eigen::MatrixXd AG = ldlt.solve(G);  // tr H = tr(A^-1 G)
    // tr H^2 = tr(AG AG) = sum_ij AG_ij AG_ji.
    *nu = 2.0 * AG.trace() - AG.cwiseProduct(AG.transpose()).sum();
  };
  if (n <= 2 * large.NumFeatures()) return out;
  Eigen::MatrixXd Yr(n, 6);
  for (int i = 0; i < n; ++i) Yr.row(i) = Y.row(rows[i]);
  Eigen::VectorXd rss_c, rss_l;
  double nu_c = 0, nu_l = 0;
  {
    // The chosen basis: the fit's Gram less the rows not used.
    internal::RowGram g = gram;
    std::vector<char> want(F.rows(), 0);
    for (int r : rows) want[r] = 1;
    internal::MakeHold(F, want, &g, update);
    const Eigen::MatrixXd G = g.lower.selfadjointView<Eigen::Lower>();
    Eigen::MatrixXd Yz = Eigen::MatrixXd::Zero(F.rows(), 6);
    for (int r : rows) Yz.row(r) = Y.row(r);
    const Eigen::MatrixXd B = F.transpose() * Yz;
    fit(G, B, lambda * basis.SmoothnessWeights().array().square().matrix(),
        [&](const Eigen::MatrixXd& a) {
          const Eigen::MatrixXd Fa = F * a;
          Eigen::MatrixXd R(n, 6);
          for (int i = 0; i < n; ++i) R.row(i) = Yr.row(i) - Fa.row(rows[i]);
          return R;
        },
        &rss_c, &nu_c);
  }
  if (internal::StationGram::WorthIt(poses, rows)) {
    // The large basis from its station Grams (internal/station_gram.hpp):
    // RSS = y'y - 2 a'B + a'G a, no pass over its features.
    const int p = large.NumFeatures();
    const internal::StationGram sg(large, poses, &Y, rows);
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p), B = Eigen::MatrixXd::Zero(p, 6);
    sg.AddTo(large, {}, &G, &B);
    Eigen::MatrixXd A = G;
    A.diagonal().array() += 1e-10 * std::max(1.0, G.diagonal().maxCoeff());
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
    const Eigen::MatrixXd a = ldlt.solve(B);
    rss_l.resize(6);
    for (int c = 0; c < 6; ++c)
      rss_l[c] = std::max(0.0, sg.yy()[c] - 2.0 * a.col(c).dot(B.col(c)) +
                                   a.col(c).dot(G * a.col(c)));
    const Eigen::MatrixXd AG = ldlt.solve(G);
    nu_l = 2.0 * AG.trace() - AG.cwiseProduct(AG.transpose()).sum();
  } else {
    const int p = large.NumFeatures();
    RowMatrix FL(n, p);
    for (int i = 0; i < n; ++i) large.Features(poses[rows[i]], FL.row(i).data());
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p);
    G.selfadjointView<Eigen::Lower>().rankUpdate(FL.transpose());
    G = G.selfadjointView<Eigen::Lower>();
    fit(G, FL.transpose() * Yr, Eigen::VectorXd::Zero(p),
        [&](const Eigen::MatrixXd& a) -> Eigen::MatrixXd { return Yr - FL * a; }, &rss_l, &nu_l);
  }
  for (int c = 0; c < 6; ++c) {
    const double s2 = rss_l[c] / (n - nu_l);
    out.pure_noise_variance[c] = s2;
    out.bias_variance[c] = std::max(0.0, rss_c[c] / n - s2 * (n - nu_c) / n);
  }
  return out;
}

// f_i' C_c f_i at every row i for the six covariances C_c: per z station
// the p x p form folded onto the pose factors (f = s o h[u],
// internal/station_gram.hpp), so a row costs nh^2 instead of p^2; rows at
// scattered depths directly. Empty covariances give zeros.
Eigen::MatrixXd QuadraticForms(const ExpansionBasis& basis,
                               const std::vector<flowfield::StorePose>& poses,
                               const RowMatrix& F, const std::array<Eigen::MatrixXd, 6>& C) {
  const int n = static_cast<int>(F.rows()), p = static_cast<int>(F.cols());
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(n, 6);
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  if (!internal::StationGram::WorthIt(poses, all)) {
    for (int c = 0; c < 6; ++c)
      if (C[c].size() != 0) out.col(c) = (F * C[c]).cwiseProduct(F).rowwise().sum();
    return out;
  }
  std::vector<int> order = all;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return poses[a].p_cg_P_ft.z() < poses[b].p_cg_P_ft.z();
  });
  const int nh = basis.NumPoseFactors();
  const std::vector<int> u = basis.PoseFactorIndex();
  std::vector<double> s(p);
  for (int b = 0; b < n;) {
    int e = b;
    const double z = poses[order[b]].p_cg_P_ft.z();
    while (e < n && poses[order[e]].p_cg_P_ft.z() == z) ++e;
    RowMatrix H(e - b, nh);
    for (int i = b; i < e; ++i) basis.PoseFactors(poses[order[i]], H.row(i - b).data());
    basis.ZFactors(z, s.data());
    for (int c = 0; c < 6; ++c) {
      if (C[c].size() == 0) continue;
      Eigen::MatrixXd P = Eigen::MatrixXd::Zero(nh, nh);
      for (int j = 0; j < p; ++j)
        for (int i = 0; i < p; ++i) P(u[i], u[j]) += s[i] * s[j] * C[c](i, j);
      const Eigen::VectorXd q = (H * P).cwiseProduct(H).rowwise().sum();
      for (int i = b; i < e; ++i) out(order[i], c) = q[i - b];
    }
    b = e;
  }
  return out;
}

// The basis that contains `basis` and is saturated in z, for EstimateLackOfFit:
// the options' largest x, y and attitude sizes, `basis`'s z decays plus
// local z functions at every z station but the deepest (so that the z
// functions at least span the stations), and `basis`'s wave if it has one.
ExpansionBasis LargeBasisFor(const flowfield::GridSet& set, const FitOptions& options,
                             const ExpansionBasis& basis) {
  FitOptions big = options;
  big.z_terms = 1;  // local functions at every station but the deepest
  big.z_bumps = true;
  ExpansionBasis b = BasisForGrid(set, big);
  b.z_terms = basis.z_terms;
  b.decay_length_ft = basis.decay_length_ft;
  b.decay_ratio = basis.decay_ratio;
  b.z_origin_ft = basis.z_origin_ft;
  b.x_terms = std::max(b.x_terms, basis.x_terms);
  b.y_terms = std::max(b.y_terms, basis.y_terms);
  b.wave = basis.wave;
  b.wave_x_ft = basis.wave_x_ft;
  b.wave_slope = basis.wave_slope;
  b.wave_width_ft = basis.wave_width_ft;
  b.Validate();
  return b;
}

/// FitOptions::max_memory_mb's estimate for n points and p basis functions,
/// before the fit allocates: std::invalid_argument (bad input) beyond it.
void RequireMemory(int n, int p, double max_memory_mb) {
  const double mb =
      8.0 * (static_cast<double>(n) * p + 8.0 * static_cast<double>(p) * p) / (1024.0 * 1024.0);
  if (mb > max_memory_mb) {
    throw std::invalid_argument(fmt::format(
        "{} points x {} basis functions need about {:.6g} MiB, more than the fit's memory limit "
        "max_memory_mb = {:.6g} (fit --max-memory-mb; raise it to fit this)",
        n, p, mb, max_memory_mb));
  }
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
  ExpansionBasis basis = BasisForGrid(set, options);
  const int n = static_cast<int>(set.points.size());
  RequireMemory(n, basis.NumFeatures(), options.max_memory_mb);
  std::vector<flowfield::StorePose> poses;
  poses.reserve(n);
  Eigen::MatrixXd Y(n, 6);
  for (const auto& g : set.points)
    poses.push_back(flowfield::StorePose::FromGrid(g.x_ft, g.y_ft, g.z_ft, g.dpsi_deg,
                                                   g.dtheta_deg, g.dphi_deg));
  for (int i = 0; i < n; ++i) {
    const auto c = set.points[i].coefficients.ToArray();
    for (int k = 0; k < 6; ++k) Y(i, k) = c[k];
  }
  const flowfield::GridCoverage coverage = flowfield::Coverage(set);
  const std::array<std::vector<double>, 6> stations = PoseStations(set, options);
  FitOptions fo = options;  // with the chosen regularisation
  BasisSelectionSummary selection;
  if (options.select_basis) {
    if (options.progress) options.progress(0.0, "basis selection");
    basis = SelectBasisFor(set, options, poses, Y, coverage, stations, &fo.regularisation,
                           &selection);
  } else if (options.oblique_wave && n > basis.NumFeatures()) {
    if (options.progress) options.progress(0.0, "oblique wave");
    basis = ChooseWave(basis, poses, Y, coverage, stations);
  }
  const int p = basis.NumFeatures();
  RequireMemory(n, p, options.max_memory_mb);  // the chosen basis may have the wave's features
  RowMatrix F(n, p);
  PoseBox box;
  box.min.fill(std::numeric_limits<double>::infinity());
  box.max.fill(-std::numeric_limits<double>::infinity());
  for (int i = 0; i < n; ++i) {
    const auto& g = set.points[i];
    basis.Features(poses[i], F.row(i).data());
    const std::array<double, 6> v = {g.x_ft, g.y_ft, g.z_ft, g.dpsi_deg, g.dtheta_deg, g.dphi_deg};
    for (int d = 0; d < 6; ++d) {
      box.min[d] = std::min(box.min[d], v[d]);
      box.max[d] = std::max(box.max[d], v[d]);
    }
  }
  const Eigen::VectorXd w = basis.SmoothnessWeights();
  const Neighbours neighbours = NearestNeighbours(poses, stations);
  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  // One Gram of the design matrix for every closed-form solve: the six
  // coefficients, the folds (the full Gram less the fold's), the lack of fit
  // and the held-out blocks of the model-form error.
  const internal::GramUpdate update = FactoredUpdate(basis, poses, F);
  const internal::RowGram all_gram = internal::GramOf(F, all, &update);

  FitResult result;
  result.points = n;
  result.parameters_per_coefficient = p;
  result.regularisation = fo.regularisation;
  result.selection = selection;
  std::array<Eigen::VectorXd, 6> params;
  std::array<Eigen::MatrixXd, 6> covs;
  std::array<std::vector<char>, 6> outlier;
  std::array<SingleFit, 6> full;
  std::array<double, 6> model_error{};
  // Progress: six full fits, then six per fold (a fold fit is warm-started
  // and about as costly as a full one without the covariance).
  const int steps = 6 * (1 + std::max(0, options.cv_folds));
  auto report = [&](int done, const std::string& stage) {
    if (options.progress) options.progress(static_cast<double>(done) / steps, stage);
  };
  for (int c = 0; c < 6; ++c) {
    report(c, core::kCoefficientNames[c]);
    const Eigen::VectorXd y = Y.col(c);
    SingleFit f =
        FitOne(F, y, all, all_gram, w, fo, options.compute_covariance, &update, nullptr,
               &neighbours);
    params[c] = f.a;
    full[c].a = f.a;
    full[c].scale = f.scale;
    full[c].inside = std::move(f.inside);
    covs[c] = std::move(f.covariance);
    auto& st = result.stats[c];
    st.noise_sigma = f.sigma;
    outlier[c].assign(n, 0);
    double ss = 0.0;
    int in = 0;
    for (int i = 0; i < n; ++i) {
      const double e = f.residual[i];
      // An outlier stands out from the noise and from its neighbours'
      // model-form misfit; beyond the noise alone but shared by its
      // neighbours it is the model family's misfit, and kept.
      const double beyond_noise = options.outlier_threshold_sigma * f.sigma;
      if (std::abs(e) > options.outlier_threshold_sigma * std::hypot(f.sigma, f.misfit[i])) {
        outlier[c][i] = 1;
        result.outliers.push_back({static_cast<std::size_t>(i + 1), c, e, e / f.sigma});
      } else {
        if (std::abs(e) > beyond_noise) {
          ++st.misfit_kept;
          st.misfit_max = std::max(st.misfit_max, f.misfit[i]);
        }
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
      const internal::RowGram test_gram = internal::GramOf(F, test, &update);
      for (int c = 0; c < 6; ++c) {
        report(6 * (1 + k) + c, fmt::format("cross-validation fold {} of {}, {}", k + 1,
                                            options.cv_folds, core::kCoefficientNames[c]));
        const Eigen::VectorXd y = Y.col(c);
        std::vector<int> kept;
        kept.reserve(train.size());
        for (int r : train)
          if (!outlier[c][r]) kept.push_back(r);
        // The warm start's Gram: the full fit's inside rows less the fold's
        // (its Gram taken out at once; the fold's rows the inside Gram did
        // not hold put back).
        internal::RowGram start = full[c].inside;
        if (start.lower.size() != 0) {
          start.lower -= test_gram.lower;
          std::vector<int> back;
          for (int r : test) {
            if (start.held[r])
              start.held[r] = 0;
            else
              back.push_back(r);
          }
          update(back, 1.0, &start.lower, {});
        } else {
          start = all_gram;  // a Cauchy fit keeps no inside Gram
        }
        const SingleFit f =
            FitOne(F, y, kept, std::move(start), w, fo, false, &update, &full[c]);
        for (int r : test) {
          if (outlier[c][r]) continue;
          const double e = f.residual[r];
          ss[c] += e * e;
          ++cnt[c];
        }
      }
    }
    for (int c = 0; c < 6; ++c) result.stats[c].cv_rms = std::sqrt(ss[c] / std::max(1, cnt[c]));
    // Model (bias) error, from the CV error's budget. Without bias a
    // held-out point i has expected squared error sigma_0^2 / (1 - h_i), the
    // leave-one-out identity of least squares, with h_i = f_i' C f_i /
    // sigma^2 its leverage; a k-fold model has seen (k-1)/k of the data, so
    // h_i is scaled by k/(k-1). What the CV error has beyond that mean is
    // bias^2. Without a covariance h_i = p / n (its mean). sigma_0 is the
    // pure noise (EstimateLackOfFit), not the chosen basis's noise_sigma,
    // which holds the lack of fit too (that budget left b ~ 0: 34 % of true
    // errors within one sigma on wing_pylon; docs/fitting.md, "Uncertainty").
    const double kscale = options.cv_folds / (options.cv_folds - 1.0);
    // f_i' C_c f_i (the leverages times sigma^2).
    const Eigen::MatrixXd forms = options.compute_covariance
                                      ? QuadraticForms(basis, poses, F, covs)
                                      : Eigen::MatrixXd();
    std::vector<int> common;
    for (int i = 0; i < n; ++i) {
      bool ok = true;
      for (int c = 0; c < 6; ++c) ok = ok && !outlier[c][i];
      if (ok) common.push_back(i);
    }
    const LackOfFit lof = EstimateLackOfFit(F, all_gram, &update, basis,
                                            LargeBasisFor(set, options, basis),
                                            fo.regularisation, poses, Y, common);
    for (int c = 0; c < 6; ++c) {
      auto& st = result.stats[c];
      const double s2c = st.noise_sigma * st.noise_sigma;
      // The noise part of the budget: the pure-noise variance when the
      // saturated basis could be fitted (the chosen basis's own noise
      // estimate has absorbed its lack of fit at the data poses), else the
      // chosen basis's.
      const bool pure = std::isfinite(lof.pure_noise_variance[c]);
      const double s2 = pure ? lof.pure_noise_variance[c] : s2c;
      Eigen::VectorXd h = Eigen::VectorXd::Constant(n, static_cast<double>(p) / n);
      if (options.compute_covariance && s2c > 0.0) h = forms.col(c) / s2c;
      double expected = 0.0;
      int count = 0;
      for (int i = 0; i < n; ++i) {
        if (outlier[c][i]) continue;
        expected += s2 / (1.0 - std::min(0.9, kscale * h[i]));
        ++count;
      }
      const double b2 = st.cv_rms * st.cv_rms - expected / std::max(1, count);
      st.model_error = std::sqrt(std::max(0.0, b2));
      // Two estimates of one bias, held-out (CV budget) and at the data
      // poses (EstimateLackOfFit); each sees only part of it (neither sees
      // the error between nodes): the larger is kept.
      if (pure) st.model_error = std::max(st.model_error, std::sqrt(lof.bias_variance[c]));
      model_error[c] = st.model_error;
    }
    // The model-form error away from the data: blocks of stations held out.
    ModelFormInputs mf;
    mf.features = &F;
    mf.gram_lower = &all_gram.lower;
    mf.add_gram = [&update](const std::vector<int>& rows, Eigen::MatrixXd* lower) {
      update(rows, 1.0, lower, {});
    };
    mf.ridge = (fo.regularisation * w.array().square()).matrix();
    mf.values = &Y;
    for (const auto& pose : poses) mf.poses.push_back(PoseVectorOf(pose));
    mf.outlier = outlier;
    mf.stations = stations;
    mf.z_reference_ft = basis.z_origin_ft;
    for (int d = 0; d < 3; ++d) {
      // The first term the attitude basis lacks along the axis.
      const int degree = !basis.attitude_swept[d] ? 0 : basis.quadratic_attitude ? 2 : 1;
      mf.exponent[3 + d] = degree + 1;
    }
    for (int c = 0; c < 6; ++c) {
      const double s0 = lof.pure_noise_variance[c];
      mf.noise_variance[c] = std::isfinite(s0) ? s0 : std::pow(result.stats[c].noise_sigma, 2);
      mf.inside[c] = model_error[c];
    }
    result.model_form = EstimateModelFormError(mf, &result.held_out);
  }
  result.model = std::make_shared<ExpansionInterference>(basis, std::move(params), std::move(covs),
                                                         box, set.metadata.mach, model_error);
  report(steps, "done");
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
