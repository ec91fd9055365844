// The fitted model's model-form error (model_form_error.hpp; docs/fitting.md,
// "Model-form error").
#include "storesep/fitting/model_form_error.hpp"

#include <fmt/core.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {

namespace {

constexpr std::array<const char*, 6> kAxisNames = {"x", "y", "z", "dpsi", "dtheta", "dphi"};

/// Half the median spacing of an axis's stations; for an axis with one
/// station 0 (any departure from it counts).
double HalfSpacing(const std::vector<double>& stations) {
  if (stations.size() < 2) return 0.0;
  std::vector<double> gaps;
  for (std::size_t k = 1; k < stations.size(); ++k) gaps.push_back(stations[k] - stations[k - 1]);
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  return 0.5 * gaps[gaps.size() / 2];
}

/// x^k for a small whole k >= 0 (the error model's exponents; std::pow is
/// much slower in the members' evaluations).
double IntPower(double x, int k) {
  double r = 1.0;
  for (int i = 0; i < k; ++i) r *= x;
  return r;
}

/// Per-axis distances of q beyond the cell of support point p.
std::array<double, 6> Excess(const PoseVector& q, const PoseVector& p,
                             const std::array<double, 6>& h) {
  std::array<double, 6> e{};
  for (int d = 0; d < 6; ++d) e[d] = std::max(0.0, std::abs(q[d] - p[d]) - h[d]);
  return e;
}

/// The rows of `in` whose value on `axis` lies beyond the midpoint between
/// the k-th and (k+1)-th station from the `side` end.
std::vector<int> BlockRows(const ModelFormInputs& in, int axis, int side, int k) {
  const std::vector<double>& s = in.stations[axis];
  const std::size_t m = s.size();
  const double cut = side < 0 ? 0.5 * (s[k - 1] + s[k]) : 0.5 * (s[m - k] + s[m - k - 1]);
  std::vector<int> rows;
  for (std::size_t i = 0; i < in.poses.size(); ++i) {
    const double v = in.poses[i][axis];
    if (side < 0 ? v < cut : v > cut) rows.push_back(static_cast<int>(i));
  }
  return rows;
}

}  // namespace

PoseVector PoseVectorOf(const flowfield::StorePose& pose) {
  return {pose.p_cg_P_ft.x(),
          pose.p_cg_P_ft.y(),
          pose.p_cg_P_ft.z(),
          core::RadToDeg(pose.euler_rad.psi),
          core::RadToDeg(pose.euler_rad.theta),
          core::RadToDeg(pose.euler_rad.phi)};
}

std::array<double, 6> ModelFormError::ZCap(const PoseVector& q) const {
  // Below the grid the z cap decays as 1/r from the deepest station.
  std::array<double, 6> z_cap;
  for (int c = 0; c < 6; ++c) {
    z_cap[c] = q[2] > z_deepest_ft
                   ? deep[c] * (z_deepest_ft - z_reference_ft) / (q[2] - z_reference_ft)
                   : cap[c][2];
  }
  return z_cap;
}

std::array<double, 6> ModelFormError::VarianceFrom(const PoseVector& q, const PoseVector& p,
                                                   const std::array<double, 6>& z_cap) const {
  const std::array<double, 6> e = Excess(q, p, resolution);
  std::array<double, 6> v{};
  for (int c = 0; c < 6; ++c) {
    for (int d = 0; d < 6; ++d) {
      const double t = std::min(growth[c][d] * IntPower(e[d], exponent[d]),
                                d == 2 ? z_cap[c] : cap[c][d]);
      v[c] += t * t;
    }
  }
  return v;
}

core::Coefficients ModelFormError::ExtrapolationSigma(const PoseVector& q) const {
  std::array<double, 6> best;
  best.fill(std::numeric_limits<double>::infinity());
  const std::array<double, 6> z_cap = ZCap(q);
  for (const PoseVector& p : support) {
    const std::array<double, 6> v = VarianceFrom(q, p, z_cap);
    for (int c = 0; c < 6; ++c) best[c] = std::min(best[c], v[c]);
  }
  for (double& b : best) b = std::isfinite(b) ? std::sqrt(b) : 0.0;
  return core::Coefficients::FromArray(best);
}

core::Coefficients ModelFormError::Sigma(const PoseVector& q) const {
  std::array<double, 6> s = ExtrapolationSigma(q).ToArray();
  for (int c = 0; c < 6; ++c) s[c] = std::hypot(s[c], inside[c]);
  return core::Coefficients::FromArray(s);
}

void ModelFormError::Validate() const {
  auto check = [](double v, const std::string& what) {
    if (!std::isfinite(v) || v < 0.0)
      throw std::invalid_argument(fmt::format("model-form error: {} is {} (expected finite, >= 0)",
                                              what, v));
  };
  for (int c = 0; c < 6; ++c) {
    check(inside[c], fmt::format("inside[{}]", core::kCoefficientNames[c]));
    for (int d = 0; d < 6; ++d) {
      check(growth[c][d], fmt::format("growth[{}][{}]", core::kCoefficientNames[c], kAxisNames[d]));
      check(cap[c][d], fmt::format("cap[{}][{}]", core::kCoefficientNames[c], kAxisNames[d]));
    }
  }
  for (int c = 0; c < 6; ++c) check(deep[c], fmt::format("deep[{}]", core::kCoefficientNames[c]));
  if (!std::isfinite(z_deepest_ft) || !(z_reference_ft < z_deepest_ft))
    throw std::invalid_argument(fmt::format(
        "model-form error: z_reference_ft {} must lie above z_deepest_ft {}", z_reference_ft,
        z_deepest_ft));
  for (int d = 0; d < 6; ++d) {
    check(resolution[d], fmt::format("resolution[{}]", kAxisNames[d]));
    if (!(correlation_length[d] > 0.0) || !std::isfinite(correlation_length[d]))
      throw std::invalid_argument(fmt::format(
          "model-form error: correlation_length[{}] is {} (expected > 0)", kAxisNames[d],
          correlation_length[d]));
    if (static_cast<int>(source[d]) < 0 || static_cast<int>(source[d]) > 3)
      throw std::invalid_argument("model-form error: unknown growth source");
    if (exponent[d] < 1 || exponent[d] > 4)
      throw std::invalid_argument(fmt::format("model-form error: exponent[{}] is {} (expected 1..4)",
                                              kAxisNames[d], exponent[d]));
  }
  for (const PoseVector& p : support)
    for (const double v : p)
      if (!std::isfinite(v)) throw std::invalid_argument("model-form error: non-finite support pose");
}

ModelFormErrorField::ModelFormErrorField(const ModelFormError& error, std::uint64_t seed)
    : error_(error) {
  flowfield::GaussianNoise noise(seed);
  constexpr double kTwoPi = 6.283185307179586;
  for (int c = 0; c < 6; ++c) {
    for (int k = 0; k < kFeatures; ++k) {
      for (int d = 0; d < 6; ++d) w_[c][k][d] = noise.Next();
      // A uniform phase from a normal draw (its CDF).
      b_[c][k] = kTwoPi * 0.5 * (1.0 + std::erf(noise.Next() / std::sqrt(2.0)));
    }
  }
}

std::array<double, 6> ModelFormErrorField::UnitField(const PoseVector& q) const {
  PoseVector u;
  for (int d = 0; d < 6; ++d) u[d] = q[d] / error_.correlation_length[d];
  std::array<double, 6> xi{};
  const double norm = std::sqrt(2.0 / kFeatures);
  for (int c = 0; c < 6; ++c) {
    double sum = 0.0;
    for (int k = 0; k < kFeatures; ++k) {
      double phase = b_[c][k];
      for (int d = 0; d < 6; ++d) phase += w_[c][k][d] * u[d];
      sum += std::cos(phase);
    }
    xi[c] = norm * sum;
  }
  return xi;
}

core::Coefficients ModelFormErrorField::At(const PoseVector& q) const {
  if (error_.empty()) return {};
  const std::array<double, 6> s = error_.Sigma(q).ToArray();
  const std::array<double, 6> xi = UnitField(q);
  std::array<double, 6> e{};
  for (int c = 0; c < 6; ++c) e[c] = s[c] * xi[c];
  return core::Coefficients::FromArray(e);
}

core::AeroSample ModelFormErrorSource::Evaluate(const core::AeroQuery& query) const {
  core::AeroSample s = base_.Evaluate(query);
  const PoseVector q = PoseVectorOf(flowfield::StorePose::FromMatrix(query.p_cg_P_ft, query.R_BP));
  s.coefficients = s.coefficients + field_.At(q);
  return s;
}

ModelFormError EstimateModelFormError(const ModelFormInputs& in,
                                      std::vector<HeldOutBlock>* blocks) {
  const auto& F = *in.features;
  const Eigen::MatrixXd& Y = *in.values;
  const int n = static_cast<int>(F.rows());
  const int p = static_cast<int>(F.cols());
  ModelFormError out;
  out.inside = in.inside;
  out.exponent = in.exponent;
  out.support = in.poses;
  for (int d = 0; d < 6; ++d) {
    out.resolution[d] = HalfSpacing(in.stations[d]);
    const double extent =
        in.stations[d].empty() ? 0.0 : in.stations[d].back() - in.stations[d].front();
    out.correlation_length[d] = std::max(extent, d < 3 ? 1.0 : 10.0);
  }
  // Caps: the largest interference the grid saw; below the grid (z) the
  // RMS at its deepest station: a field that decays with depth is, below
  // the grid, between zero and what it was there, and so is the model's.
  std::array<double, 6> largest{}, deep_ss{};
  int deep_n = 0;
  const double deepest = in.stations[2].empty() ? 0.0 : in.stations[2].back();
  for (int i = 0; i < n; ++i) {
    const bool deep = in.stations[2].size() < 2 || in.poses[i][2] > deepest - out.resolution[2];
    for (int c = 0; c < 6; ++c) {
      if (in.outlier[c][i]) continue;
      largest[c] = std::max(largest[c], std::abs(Y(i, c)));
      if (deep) deep_ss[c] += Y(i, c) * Y(i, c);
    }
    deep_n += deep ? 1 : 0;
  }
  for (int c = 0; c < 6; ++c) {
    out.cap[c].fill(largest[c]);
    out.deep[c] = deep_n > 0 ? std::sqrt(deep_ss[c] / deep_n) : largest[c];
  }
  out.z_deepest_ft = deepest;
  out.z_reference_ft = std::min(in.z_reference_ft, deepest - std::max(out.resolution[2], 0.1));

  // Held-out blocks: the full Gram less the block's, one LDLT per block.
  Eigen::MatrixXd G;
  if (in.gram_lower != nullptr) {
    G = in.gram_lower->selfadjointView<Eigen::Lower>();
  } else {
    G = Eigen::MatrixXd::Zero(p, p);
    G.selfadjointView<Eigen::Lower>().rankUpdate(F.transpose());
    G = G.selfadjointView<Eigen::Lower>();
  }
  const Eigen::MatrixXd B = F.transpose() * Y;
  std::array<std::array<double, 6>, 6> num{}, den{};
  for (int d = 0; d < 6; ++d) {
    const std::size_t m = in.stations[d].size();
    // The training part keeps at least k_d stations (the basis's terms along
    // the axis stay determined) and two.
    const std::size_t keep = static_cast<std::size_t>(std::max(2, in.exponent[d]));
    if (m < keep + 1) continue;
    for (const int side : {-1, +1}) {
      // The block's Gram grows with k (a block holds the previous one): only
      // the rows it adds are new, in one blocked rank update.
      Eigen::MatrixXd Gb = Eigen::MatrixXd::Zero(p, p);
      Eigen::MatrixXd Bb = Eigen::MatrixXd::Zero(p, 6);
      std::vector<char> in_block(n, 0);
      for (int k = 1; k <= 2 && static_cast<std::size_t>(k) + keep <= m; ++k) {
        const std::vector<int> rows = BlockRows(in, d, side, k);
        std::vector<int> added;
        for (const int r : rows)
          if (!in_block[r]) added.push_back(r), in_block[r] = 1;
        if (!added.empty()) {
          Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Fa(added.size(), p);
          Eigen::MatrixXd Ya(added.size(), 6);
          for (std::size_t i = 0; i < added.size(); ++i) {
            Fa.row(i) = F.row(added[i]);
            Ya.row(i) = Y.row(added[i]);
          }
          if (in.add_gram)
            in.add_gram(added, &Gb);
          else
            Gb.selfadjointView<Eigen::Lower>().rankUpdate(Fa.transpose());
          Bb.noalias() += Fa.transpose() * Ya;
        }
        if (rows.empty() || n - static_cast<int>(rows.size()) < 2) continue;
        Eigen::MatrixXd A = G;
        A.triangularView<Eigen::Lower>() -= Gb;
        A.diagonal() += in.ridge;
        const Eigen::MatrixXd a = Eigen::LDLT<Eigen::MatrixXd>(A).solve(B - Bb);
        // The nearest training station along the axis.
        const std::vector<double>& s = in.stations[d];
        const double edge = side < 0 ? s[k] : s[m - 1 - k];
        HeldOutBlock block{d, side, k, static_cast<int>(rows.size()), {}, 0.0};
        std::array<int, 6> used{};
        for (const int r : rows) {
          const double e = std::max(0.0, std::abs(in.poses[r][d] - edge) - out.resolution[d]);
          block.mean_distance += e / rows.size();
          for (int c = 0; c < 6; ++c) {
            if (in.outlier[c][r]) continue;
            const double res = Y(r, c) - F.row(r).dot(a.col(c));
            block.rms[c] += res * res;
            ++used[c];
            // Clamped as a sum, below: clamping each point's excess biases
            // the rate up by about 0.58 sigma^2 per point of pure noise.
            num[c][d] += res * res - in.noise_variance[c] - in.inside[c] * in.inside[c];
            den[c][d] += std::pow(e, 2 * in.exponent[d]);
          }
        }
        for (int c = 0; c < 6; ++c) block.rms[c] = std::sqrt(block.rms[c] / std::max(1, used[c]));
        if (blocks) blocks->push_back(block);
      }
    }
  }
  // Rates: measured where blocks were held out; else a rotation bound for an
  // attitude axis (a rigid rotation by a moves each body-axis component of
  // the interference force or moment vector by at most its magnitude times
  // a) and the swept position axes' largest rate for a position axis.
  std::array<double, 2> vector_rms{};  // force, moment groups
  {
    std::array<double, 2> ss{};
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < 6; ++c) ss[c == 0 || c == 1 || c == 2 ? 0 : 1] += Y(i, c) * Y(i, c);
    }
    for (int g = 0; g < 2; ++g) vector_rms[g] = n > 0 ? std::sqrt(ss[g] / n) : 0.0;
  }
  auto held_out = [&](int d) {
    return in.stations[d].size() >= static_cast<std::size_t>(std::max(2, in.exponent[d])) + 1;
  };
  for (int d = 0; d < 6; ++d) {
    if (held_out(d)) {
      out.source[d] = GrowthSource::kHeldOutBlocks;
      for (int c = 0; c < 6; ++c)
        out.growth[c][d] = den[c][d] > 0.0 ? std::sqrt(std::max(0.0, num[c][d]) / den[c][d]) : 0.0;
    }
  }
  for (int d = 0; d < 6; ++d) {
    if (held_out(d)) continue;
    if (d >= 3) {
      out.source[d] = GrowthSource::kRotationBound;
      out.exponent[d] = 1;
      for (int c = 0; c < 6; ++c) out.growth[c][d] = core::DegToRad(vector_rms[c < 3 ? 0 : 1]);
    } else {
      bool any = false;
      out.exponent[d] = 1;
      for (int c = 0; c < 6; ++c) {
        double g = 0.0;
        for (int e = 0; e < 3; ++e)
          if (held_out(e) && out.exponent[e] == 1) g = std::max(g, out.growth[c][e]), any = true;
        out.growth[c][d] = g;
      }
      out.source[d] = any ? GrowthSource::kPositionAxes : GrowthSource::kNone;
    }
  }
  out.Validate();
  return out;
}

}  // namespace storesep::fitting
