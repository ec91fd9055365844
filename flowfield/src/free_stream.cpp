#include "storesep/flowfield/free_stream.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "storesep/core/units.hpp"

namespace storesep::flowfield {

namespace {

using Values = TensorTable::Values;

/// Parities of the aeroballistic coefficients (CN', CY', CA, Cl, Cm', Cn').
/// Mirror in the X-Z plane (phi_a -> -phi_a): CY', Cl, Cn' change sign.
constexpr std::array<double, 6> kMirror = {1.0, -1.0, 1.0, -1.0, 1.0, -1.0};
/// alpha_t -> -alpha_t (the same state as phi_a + 180 deg, i.e. the
/// aeroballistic axes rolled by 180 deg): CN', CY', Cm', Cn' change sign.
constexpr std::array<double, 6> kAlphaParity = {-1.0, -1.0, 1.0, 1.0, -1.0, -1.0};

Values Apply(const std::array<double, 6>& parity, Values v) {
  for (int c = 0; c < 6; ++c) v[c] *= parity[c];
  return v;
}

/// Physical beta-parity of the body-axis coefficients of a symmetric store
/// (CN, CY, CA, Cl, Cm, Cn): +1 even, -1 odd.
constexpr std::array<int, 6> kBetaParity = {1, -1, 1, -1, 1, -1};

/// A hat diagonal this close to 1 makes the leave-one-out residual undefined
/// (the candidate interpolates that reading).
constexpr double kHatLimit = 1.0 - 1e-8;

/// Legendre polynomials P_0..P_degree at x (three-term recurrence).
void Legendre(double x, int degree, double* p) {
  p[0] = 1.0;
  if (degree >= 1) p[1] = x;
  for (int k = 2; k <= degree; ++k)
    p[k] = ((2.0 * k - 1.0) * x * p[k - 1] - (k - 1.0) * p[k - 2]) / k;
}

/// A one-dimensional linear smoother of the readings along one axis: the
/// least-squares fit of P_j(x), j in `degrees`, with the ridge penalty
/// lambda n sum_j (j (j + 1))^2 c_j^2 (the Legendre operator's eigenvalues
/// squared: a roughness penalty that spares the constant; lambda = 0 is the
/// plain projection),
///   S = A (A^T A + lambda n W)^-1 A^T,  A_ij = P_j(x_i).
/// A tensor product S_a (x) S_b is again a penalised least-squares fit, so
/// its leave-one-out residuals are r_i / (1 - S_ii) exactly.
struct Smoother {
  int degree = 0, parity = 0;
  double lambda = 0.0;
  Eigen::MatrixXd S;
  double trace = 0.0, trace_sq = 0.0;  ///< tr S, tr S^T S
};

Smoother MakeSmoother(const std::vector<double>& x, const std::vector<int>& degrees, int parity,
                      double lambda) {
  const int n = static_cast<int>(x.size());
  const int top = degrees.back();
  Eigen::MatrixXd A(n, static_cast<Eigen::Index>(degrees.size()));
  std::vector<double> p(static_cast<std::size_t>(top) + 1);
  for (int i = 0; i < n; ++i) {
    Legendre(x[i], top, p.data());
    for (std::size_t c = 0; c < degrees.size(); ++c) A(i, c) = p[degrees[c]];
  }
  Smoother s;
  s.degree = top;
  s.parity = parity;
  s.lambda = lambda;
  if (lambda == 0.0) {
    // The Legendre columns on [-1, 1] are well conditioned; thin QR.
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
    const Eigen::MatrixXd Q = qr.householderQ() * Eigen::MatrixXd::Identity(n, A.cols());
    s.S = Q * Q.transpose();
  } else {
    Eigen::MatrixXd G = A.transpose() * A;
    for (std::size_t c = 0; c < degrees.size(); ++c) {
      const double e = degrees[c] * (degrees[c] + 1.0);
      G(c, c) += lambda * n * e * e;
    }
    s.S = A * G.ldlt().solve(A.transpose());
  }
  s.trace = s.S.trace();
  s.trace_sq = (s.S.transpose() * s.S).trace();
  return s;
}

/// The ridge weights tried for every degree (0: the plain projection).
constexpr std::array<double, 8> kLambdas = {0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0};

/// Nodes mapped for the Legendre basis: alpha onto [-1, 1]; beta divided by
/// max |beta| (so that the parity of P_j is the parity in beta).
std::vector<double> Scaled(const std::vector<double>& nodes, bool centre) {
  std::vector<double> x(nodes);
  if (nodes.size() < 2) return std::vector<double>(nodes.size(), 0.0);
  if (centre) {
    const double mid = 0.5 * (nodes.front() + nodes.back());
    const double half = 0.5 * (nodes.back() - nodes.front());
    for (double& v : x) v = (v - mid) / half;
  } else {
    const double m = std::max(std::abs(nodes.front()), std::abs(nodes.back()));
    for (double& v : x) v /= m;
  }
  return x;
}

}  // namespace

std::string FreeStreamSmoothing::Report() const {
  if (!done) return "free stream not smoothed (table interpolates the readings)\n";
  std::string s = fmt::format(
      "free stream smoothed (tensor Legendre least squares, degrees by leave-one-out; {} Mach)\n"
      "  coefficient  degree alpha x beta  parity  ridge alpha, beta  dof    loo rms   "
      "noise sigma  value sigma\n",
      choices.size());
  for (int c = 0; c < 6; ++c) {
    const Choice& ch = choices.front()[c];
    s += fmt::format(
        "  {:<11}  {:>8} x {:<8}  {:<6}  {:>7.0e}, {:<7.0e}  {:>5.1f}  {:>8.5f}  {:>11.5f}  "
        "{:>11.5f}\n",
        core::kCoefficientNames[c], ch.alpha_degree, ch.beta_degree,
        ch.parity > 0   ? "even"
        : ch.parity < 0 ? "odd"
                        : "none",
        ch.alpha_ridge, ch.beta_ridge, ch.dof, ch.loo_rms, noise_sigma[c], value_sigma[c]);
  }
  if (choices.size() > 1) s += "  (degrees and loo rms of the first Mach; sigmas pooled)\n";
  return s;
}

AeroballisticAngles ToAeroballistic(double alpha_rad, double beta_rad) {
  // Unit relative-wind vector in body axes (App. C): (cos a cos b, sin b, sin a cos b).
  const double vx = std::cos(alpha_rad) * std::cos(beta_rad);
  const double vy = std::sin(beta_rad);
  const double vz = std::sin(alpha_rad) * std::cos(beta_rad);
  AeroballisticAngles out;
  out.alpha_total_rad = std::atan2(std::hypot(vy, vz), vx);
  out.phi_aero_rad = std::atan2(vy, vz);
  return out;
}

void FromAeroballistic(double alpha_total_rad, double phi_aero_rad, double* alpha_rad,
                       double* beta_rad) {
  const double st = std::sin(alpha_total_rad);
  const double vx = std::cos(alpha_total_rad);
  const double vy = st * std::sin(phi_aero_rad);
  const double vz = st * std::cos(phi_aero_rad);
  *alpha_rad = std::atan2(vz, vx);
  *beta_rad = std::asin(std::clamp(vy, -1.0, 1.0));
}

core::Coefficients BodyToAeroballistic(const core::Coefficients& b, double phi, double r) {
  const double c = std::cos(phi), s = std::sin(phi);
  core::Coefficients a;
  a.CN = b.CN * c - b.CY * s;
  a.CY = b.CY * c + b.CN * s;
  a.CA = b.CA;
  a.Cl = b.Cl;
  a.Cm = b.Cm * c - r * b.Cn * s;
  a.Cn = b.Cm * s / r + b.Cn * c;
  return a;
}

core::Coefficients AeroballisticToBody(const core::Coefficients& a, double phi, double r) {
  const double c = std::cos(phi), s = std::sin(phi);
  core::Coefficients b;
  b.CN = a.CN * c + a.CY * s;
  b.CY = a.CY * c - a.CN * s;
  b.CA = a.CA;
  b.Cl = a.Cl;
  b.Cm = a.Cm * c + r * a.Cn * s;
  b.Cn = -a.Cm * s / r + a.Cn * c;
  return b;
}

// ---------------------------------------------------------------------------

void FreeStreamTable::Smooth(std::vector<Values>* values) {
  smoothing_ = {};
  if (!options_.smoothing) return;
  if (options_.axes != FreeStreamAxes::kAlphaBeta) {
    throw std::invalid_argument(
        "free-stream smoothing is implemented for alpha_beta tables only (a cruciform table "
        "already averages by its symmetry)");
  }
  if (options_.smoothing_max_degree < 0) {
    throw std::invalid_argument(fmt::format("free-stream smoothing_max_degree {} is negative",
                                            options_.smoothing_max_degree));
  }
  const std::size_t na = nodes_[0].size(), nb = nodes_[1].size(), nm = nodes_[2].size();
  const std::size_t n = na * nb;
  if (n < 2) return;  // nothing to smooth: one reading per Mach
  const std::vector<double> xa = Scaled(nodes_[0], true), xb = Scaled(nodes_[1], false);
  const bool both_signs = nodes_[1].front() < 0.0 && nodes_[1].back() > 0.0;
  // Smoothers along alpha per degree and ridge weight, and along beta per
  // degree, parity (0 all, +1 even, -1 odd) and ridge weight: every candidate
  // is the Kronecker product of one of each, so H = S_a (x) S_b, its
  // diagonal the products of theirs and the fit of the na x nb readings Y is
  // S_a Y S_b^T.
  const int max_a = std::min<int>(options_.smoothing_max_degree, static_cast<int>(na) - 1);
  const int max_b = std::min<int>(options_.smoothing_max_degree, static_cast<int>(nb) - 1);
  std::vector<Smoother> along_a, along_b;
  for (int d = 0; d <= max_a; ++d) {
    std::vector<int> deg(static_cast<std::size_t>(d) + 1);
    for (int k = 0; k <= d; ++k) deg[k] = k;
    for (double lambda : kLambdas) {
      if (lambda > 0.0 && d < 2) continue;  // nothing to shrink but the linear term
      along_a.push_back(MakeSmoother(xa, deg, 0, lambda));
    }
  }
  for (int d = 0; d <= max_b; ++d) {
    for (int parity : {0, 1, -1}) {
      std::vector<int> deg;
      for (int k = 0; k <= d; ++k) {
        if (parity == 0 || (parity > 0) == (k % 2 == 0)) deg.push_back(k);
      }
      // A parity family's top degree must be of its parity (else it repeats
      // the candidate one degree lower).
      if (deg.empty() || deg.back() != d) continue;
      for (double lambda : kLambdas) {
        if (lambda > 0.0 && d < 2) continue;
        along_b.push_back(MakeSmoother(xb, deg, parity, lambda));
      }
    }
  }
  std::array<double, 6> rss{}, dof{}, params{};
  smoothing_.choices.resize(nm);
  for (std::size_t k = 0; k < nm; ++k) {
    for (int c = 0; c < 6; ++c) {
      Eigen::MatrixXd Y(na, nb);
      for (std::size_t i = 0; i < na; ++i)
        for (std::size_t j = 0; j < nb; ++j) Y(i, j) = (*values)[(i * nb + j) * nm + k][c];
      double best = std::numeric_limits<double>::infinity();
      Eigen::MatrixXd best_fit;
      FreeStreamSmoothing::Choice choice;
      double best_rss = 0.0, best_trace = 0.0, best_dof = 0.0;
      for (const Smoother& a : along_a) {
        const Eigen::MatrixXd SaY = a.S * Y;
        for (const Smoother& b : along_b) {
          const bool allowed =
              b.parity == 0
                  ? options_.smoothing_symmetry != FreeStreamSymmetry::kImpose || !both_signs
                  : options_.smoothing_symmetry != FreeStreamSymmetry::kNone && both_signs &&
                        b.parity == kBetaParity[c];
          if (!allowed) continue;
          const Eigen::MatrixXd fit = SaY * b.S.transpose();
          double press = 0.0, r2 = 0.0;
          bool defined = true;
          for (std::size_t i = 0; i < na && defined; ++i) {
            for (std::size_t j = 0; j < nb; ++j) {
              const double h = a.S(i, i) * b.S(j, j);
              if (h > kHatLimit) {
                defined = false;
                break;
              }
              const double r = Y(i, j) - fit(i, j);
              r2 += r * r;
              press += (r / (1.0 - h)) * (r / (1.0 - h));
            }
          }
          // Ties (e.g. readings that are exactly zero) keep the first, smaller model.
          if (!defined || !(press < best)) continue;
          best = press;
          best_fit = fit;
          best_rss = r2;
          best_trace = a.trace * b.trace;
          // E RSS = sigma^2 (n - 2 tr H + tr H^T H) for a linear smoother H.
          best_dof = static_cast<double>(n) - 2.0 * best_trace + a.trace_sq * b.trace_sq;
          choice = {a.degree, b.degree, b.parity,  std::sqrt(press / static_cast<double>(n)),
                    a.lambda, b.lambda, best_trace};
        }
      }
      if (!std::isfinite(best)) return;  // no candidate: leave the readings (done = false)
      for (std::size_t i = 0; i < na; ++i)
        for (std::size_t j = 0; j < nb; ++j) (*values)[(i * nb + j) * nm + k][c] = best_fit(i, j);
      smoothing_.choices[k][c] = choice;
      rss[c] += best_rss;
      params[c] += best_trace;
      dof[c] += best_dof;
    }
  }
  for (int c = 0; c < 6; ++c) {
    smoothing_.noise_sigma[c] = std::sqrt(rss[c] / dof[c]);
    smoothing_.value_sigma[c] =
        smoothing_.noise_sigma[c] * std::sqrt(params[c] / static_cast<double>(n * nm));
  }
  smoothing_.done = true;
}

void FreeStreamTable::Build(std::vector<Values> values) {
  const std::size_t n0 = nodes_[0].size(), n1 = nodes_[1].size(), n2 = nodes_[2].size();
  auto at = [&](std::size_t i, std::size_t j, std::size_t k) -> Values& {
    return values[(i * n1 + j) * n2 + k];
  };
  if (options_.axes == FreeStreamAxes::kAlphaBeta) {
    Smooth(&values);
    std::vector<HermiteAxis> axes;
    for (int d = 0; d < 3; ++d) {
      in_table_[d] = nodes_[d].size() > 1;
      if (in_table_[d]) axes.emplace_back(nodes_[d]);
    }
    // Dropping size-1 axes leaves the row-major order unchanged.
    table_ = TensorTable(std::move(axes), std::move(values));
    return;
  }
  if (options_.smoothing) Smooth(&values);  // throws: not for cruciform tables
  // Cruciform: symmetrise, then extend by one ghost node at each end of the
  // angle axes so that the slopes at alpha_t = 0 and at the mirror planes are
  // central differences of the symmetric continuation (C1 across the folds).
  if (n0 < 2 || nodes_[0].front() != 0.0) {
    throw std::invalid_argument(
        "cruciform free-stream table: alpha_t nodes must start at 0 and have at least 2 nodes");
  }
  if (n1 < 2 || nodes_[1].front() != 0.0 || nodes_[1].back() != 45.0) {
    throw std::invalid_argument(
        "cruciform free-stream table: phi_a nodes must run from 0 to 45 deg");
  }
  for (std::size_t k = 0; k < n2; ++k) {
    double ca0 = 0.0;
    for (std::size_t j = 0; j < n1; ++j) ca0 += at(0, j, k)[2];
    ca0 /= static_cast<double>(n1);
    for (std::size_t j = 0; j < n1; ++j) at(0, j, k) = {0.0, 0.0, ca0, 0.0, 0.0, 0.0};
    for (std::size_t i = 0; i < n0; ++i) {
      for (std::size_t j : {std::size_t{0}, n1 - 1}) {
        Values& v = at(i, j, k);
        for (int c = 0; c < 6; ++c) {
          if (kMirror[c] < 0.0) v[c] = 0.0;
        }
      }
    }
  }
  std::vector<double> a_ext, p_ext;
  a_ext.push_back(-nodes_[0][1]);
  a_ext.insert(a_ext.end(), nodes_[0].begin(), nodes_[0].end());
  p_ext.push_back(-nodes_[1][1]);
  p_ext.insert(p_ext.end(), nodes_[1].begin(), nodes_[1].end());
  p_ext.push_back(90.0 - nodes_[1][n1 - 2]);
  const std::size_t m0 = a_ext.size(), m1 = p_ext.size();
  std::vector<Values> ext(m0 * m1 * n2);
  for (std::size_t i = 0; i < m0; ++i) {
    const std::size_t si = i == 0 ? 1 : i - 1;
    for (std::size_t j = 0; j < m1; ++j) {
      std::size_t sj = 0;
      bool mirror = false;
      if (j == 0) {
        sj = 1;
        mirror = true;
      } else if (j == m1 - 1) {
        sj = n1 - 2;
        mirror = true;
      } else {
        sj = j - 1;
      }
      for (std::size_t k = 0; k < n2; ++k) {
        Values v = at(si, sj, k);
        if (mirror) v = Apply(kMirror, v);
        if (i == 0) v = Apply(kAlphaParity, v);
        ext[(i * m1 + j) * n2 + k] = v;
      }
    }
  }
  in_table_ = {true, true, n2 > 1};
  std::vector<HermiteAxis> axes;
  axes.emplace_back(std::move(a_ext));
  axes.emplace_back(std::move(p_ext));
  if (n2 > 1) axes.emplace_back(nodes_[2]);
  table_ = TensorTable(std::move(axes), std::move(ext));
}

FreeStreamTable FreeStreamTable::Sample(const FreeStreamModel& model, std::vector<double> first,
                                        std::vector<double> second, std::vector<double> mach,
                                        const FreeStreamTableOptions& options) {
  FreeStreamTable t;
  t.options_ = options;
  t.nodes_ = {std::move(first), std::move(second), std::move(mach)};
  std::vector<Values> values;
  values.reserve(t.nodes_[0].size() * t.nodes_[1].size() * t.nodes_[2].size());
  for (double a : t.nodes_[0]) {
    for (double b : t.nodes_[1]) {
      for (double m : t.nodes_[2]) {
        double alpha = core::DegToRad(a), beta = core::DegToRad(b);
        if (options.axes == FreeStreamAxes::kCruciform) {
          FromAeroballistic(core::DegToRad(a), core::DegToRad(b), &alpha, &beta);
          const core::Coefficients body = model.Evaluate(alpha, beta, m).coefficients;
          values.push_back(
              BodyToAeroballistic(body, core::DegToRad(b), options.l2_over_l1).ToArray());
        } else {
          values.push_back(model.Evaluate(alpha, beta, m).coefficients.ToArray());
        }
      }
    }
  }
  t.source_ = fmt::format("sampled from {}", model.Describe());
  t.Build(std::move(values));
  return t;
}

FreeStreamTable FreeStreamTable::FromFreeAir(const GridSet& set,
                                             const FreeStreamTableOptions& options,
                                             const std::string& name) {
  if (!set.metadata.free_air) {
    throw GridError(
        name, 0, 0, "free_air",
        "not a free-air set (metadata free_air = false): a free-stream table needs data "
        "taken with no aircraft present");
  }
  if (set.metadata.content != GridContent::kCoefficients) {
    throw GridError(name, 0, 0, "content", "holds interference coefficients, not free-stream data");
  }
  if (set.points.empty()) throw GridError(name, 0, 0, "", "the set is empty: no points");
  FreeStreamTable t;
  t.options_ = options;
  t.source_ = fmt::format("free-air set '{}' ({} points{})", name, set.points.size(),
                          set.metadata.synthetic ? ", synthetic" : "");
  const double tol = options.node_tolerance;

  if (options.axes == FreeStreamAxes::kAlphaBeta) {
    const GridCoverage cov = Coverage(set, kFreeAirAxes, tol);
    if (!cov.structured) {
      throw GridError(name, 0, 0, "",
                      fmt::format("not a structured product grid in alpha_deg, beta_deg, mach: {}",
                                  cov.structure_problem));
    }
    for (int d = 0; d < 3; ++d) t.nodes_[d] = cov.axis(kFreeAirAxes[d]).nodes;
    const std::size_t n1 = t.nodes_[1].size(), n2 = t.nodes_[2].size();
    std::vector<Values> values(t.nodes_[0].size() * n1 * n2);
    for (const GridPoint& p : set.points) {
      const int i = FindNode(t.nodes_[0], p.alpha_deg, tol);
      const int j = FindNode(t.nodes_[1], p.beta_deg, tol);
      const int k = FindNode(t.nodes_[2], p.mach, tol);
      values[(static_cast<std::size_t>(i) * n1 + j) * n2 + k] = p.coefficients.ToArray();
    }
    t.Build(std::move(values));
    return t;
  }

  // Cruciform: total angle and roll angle of every point.
  struct Polar {
    double at_deg, phi_deg;
  };
  std::vector<Polar> polar(set.points.size());
  std::vector<double> at_nodes, phi_nodes, mach_nodes;
  auto add_node = [tol](std::vector<double>* nodes, double v) {
    if (FindNode(*nodes, v, tol) < 0) {
      nodes->insert(std::upper_bound(nodes->begin(), nodes->end(), v), v);
    }
  };
  for (std::size_t i = 0; i < set.points.size(); ++i) {
    const GridPoint& p = set.points[i];
    const AeroballisticAngles ab =
        ToAeroballistic(core::DegToRad(p.alpha_deg), core::DegToRad(p.beta_deg));
    polar[i] = {core::RadToDeg(ab.alpha_total_rad), core::RadToDeg(ab.phi_aero_rad)};
    add_node(&mach_nodes, p.mach);
    if (polar[i].at_deg <= tol) {
      polar[i].at_deg = 0.0;
      continue;  // at the pole the roll angle is undefined
    }
    if (polar[i].phi_deg < -tol || polar[i].phi_deg > 45.0 + tol) {
      throw GridError(name, i + 1, 0, "beta_deg",
                      fmt::format("aerodynamic roll angle {:.6g} deg is outside [0, 45] deg, the "
                                  "range a cruciform table is built on (alpha_t = {:.6g} deg)",
                                  polar[i].phi_deg, polar[i].at_deg));
    }
    add_node(&at_nodes, polar[i].at_deg);
    add_node(&phi_nodes, std::clamp(polar[i].phi_deg, 0.0, 45.0));
  }
  if (phi_nodes.empty() || std::abs(phi_nodes.front()) > tol ||
      std::abs(phi_nodes.back() - 45.0) > tol) {
    throw GridError(name, 0, 0, "beta_deg",
                    "a cruciform table needs aerodynamic roll angles 0 and 45 deg among its nodes");
  }
  phi_nodes.front() = 0.0;
  phi_nodes.back() = 45.0;
  at_nodes.insert(at_nodes.begin(), 0.0);
  t.nodes_ = {at_nodes, phi_nodes, mach_nodes};
  const std::size_t n0 = at_nodes.size(), n1 = phi_nodes.size(), n2 = mach_nodes.size();
  std::vector<Values> values(n0 * n1 * n2);
  std::vector<int> taken(n0 * n1 * n2, 0);
  std::vector<int> pole_count(n2, 0);
  std::vector<Values> pole_sum(n2, Values{});
  for (std::size_t i = 0; i < set.points.size(); ++i) {
    const GridPoint& p = set.points[i];
    const int k = FindNode(mach_nodes, p.mach, tol);
    const double phi = core::DegToRad(polar[i].phi_deg);
    const Values ab = BodyToAeroballistic(p.coefficients, phi, options.l2_over_l1).ToArray();
    if (polar[i].at_deg == 0.0) {
      ++pole_count[k];
      for (int c = 0; c < 6; ++c) pole_sum[k][c] += ab[c];
      continue;
    }
    const int a = FindNode(at_nodes, polar[i].at_deg, tol);
    const int b = FindNode(phi_nodes, std::clamp(polar[i].phi_deg, 0.0, 45.0), tol);
    const std::size_t index = (static_cast<std::size_t>(a) * n1 + b) * n2 + k;
    if (taken[index]++ > 0) {
      throw GridError(
          name, i + 1, 0, "",
          fmt::format("a second point at alpha_t = {:.6g} deg, phi_a = {:.6g} deg, mach = {:g}",
                      polar[i].at_deg, polar[i].phi_deg, p.mach));
    }
    values[index] = ab;
  }
  for (std::size_t k = 0; k < n2; ++k) {
    if (pole_count[k] == 0) {
      throw GridError(name, 0, 0, "alpha_deg",
                      fmt::format("no point at zero incidence (alpha = beta = 0) for mach {:g}",
                                  mach_nodes[k]));
    }
    Values mean = pole_sum[k];
    for (double& v : mean) v /= pole_count[k];
    for (std::size_t j = 0; j < n1; ++j) values[j * n2 + k] = mean;
  }
  for (std::size_t a = 1; a < n0; ++a) {
    for (std::size_t b = 0; b < n1; ++b) {
      for (std::size_t k = 0; k < n2; ++k) {
        if (taken[(a * n1 + b) * n2 + k] == 0) {
          throw GridError(name, 0, 0, "",
                          fmt::format("not a product grid in (alpha_t, phi_a, mach): no point at "
                                      "alpha_t = {:g} deg, phi_a = {:g} deg, mach = {:g}",
                                      at_nodes[a], phi_nodes[b], mach_nodes[k]));
        }
      }
    }
  }
  t.Build(std::move(values));
  return t;
}

FreeStreamSample FreeStreamTable::Evaluate(double alpha_rad, double beta_rad, double mach) const {
  FreeStreamSample out;
  std::array<double, 3> q{};
  std::array<double, 3> x{};
  double phi_body = 0.0;
  bool mirror = false;
  if (options_.axes == FreeStreamAxes::kAlphaBeta) {
    q = {core::RadToDeg(alpha_rad), core::RadToDeg(beta_rad), mach};
  } else {
    const AeroballisticAngles ab = ToAeroballistic(alpha_rad, beta_rad);
    phi_body = ab.phi_aero_rad;
    // Fold phi_a into [0, 45] deg: period 90, mirror about 45.
    double p = std::fmod(core::RadToDeg(ab.phi_aero_rad), 90.0);
    if (p < 0.0) p += 90.0;
    if (p > 45.0) {
      p = 90.0 - p;
      mirror = true;
    }
    q = {core::RadToDeg(ab.alpha_total_rad), p, mach};
  }
  int dims = 0;
  bool outside = false;
  for (int d = 0; d < 3; ++d) {
    if (in_table_[d]) {
      x[dims++] = q[d];
    } else {
      const double tolerance =
          d == 2 ? options_.mach_tolerance : options_.unswept_angle_tolerance_deg;
      if (std::abs(q[d] - nodes_[d].front()) > tolerance) outside = true;
    }
  }
  std::array<double, 3> distance{};
  Values v = table_.Evaluate(std::span<const double>(x.data(), static_cast<std::size_t>(dims)),
                             distance.data());
  for (int d = 0; d < dims; ++d) {
    // Round-off (a node in degrees through radians and back) is not "outside".
    if (!(distance[d] <= options_.node_tolerance)) outside = true;
  }
  if (options_.axes == FreeStreamAxes::kCruciform) {
    if (mirror) v = Apply(kMirror, v);
    out.coefficients =
        AeroballisticToBody(core::Coefficients::FromArray(v), phi_body, options_.l2_over_l1);
  } else {
    out.coefficients = core::Coefficients::FromArray(v);
  }
  out.extrapolated = outside;
  return out;
}

std::string FreeStreamTable::Describe() const {
  const bool cruciform = options_.axes == FreeStreamAxes::kCruciform;
  return fmt::format(
             "free-stream table ({}, C1 cubic Hermite): {} {:g}..{:g} deg ({} nodes), {} "
             "{:g}..{:g} deg "
             "({} nodes), Mach {:g}..{:g} ({} nodes); {}",
             cruciform ? "cruciform: alpha_t, phi_a with 90-deg symmetry" : "alpha, beta",
             cruciform ? "alpha_t" : "alpha", nodes_[0].front(), nodes_[0].back(), nodes_[0].size(),
             cruciform ? "phi_a" : "beta", nodes_[1].front(), nodes_[1].back(), nodes_[1].size(),
             nodes_[2].front(), nodes_[2].back(), nodes_[2].size(), source_) +
         (smoothing_.done ? "; node values smoothed (tensor Legendre least squares, degrees by "
                            "leave-one-out)"
                          : "");
}

}  // namespace storesep::flowfield
