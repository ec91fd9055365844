// The closed-form robust ridge fit (internal/huber_ridge.hpp).
#include "storesep/fitting/internal/huber_ridge.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace storesep::fitting::internal {

namespace {

// Rows per rank update: a block of this many rows is copied out of F (a few
// MB at most) so that the update runs as one blocked product.
constexpr std::size_t kBlockRows = 2048;

// Which piece of Phi a residual is on: -1 / +1 beyond the threshold, 0 inside;
// rows not fitted are 2.
signed char PieceOf(double e, double threshold) {
  return std::abs(e) <= threshold ? 0 : (e > 0.0 ? 1 : -1);
}

// Phi at residuals e (data units) and parameters a.
double Objective(const Eigen::VectorXd& e, const Eigen::VectorXd& a, const std::vector<int>& rows,
                 const Eigen::VectorXd& ridge, double t) {
  double phi = 0.5 * a.dot(ridge.cwiseProduct(a));
  for (int r : rows) {
    const double u = std::abs(e[r]);
    phi += u <= t ? 0.5 * u * u : t * u - 0.5 * t * t;
  }
  return phi;
}

}  // namespace

namespace {

void Add(const RowMatrix& F, const std::vector<int>& rows, double sign, Eigen::MatrixXd* lower,
         const GramUpdate* update, const std::vector<double>& weights = {}) {
  if (rows.empty()) return;
  if (update != nullptr)
    (*update)(rows, sign, lower, weights);
  else
    AddRows(F, rows, sign, lower, weights);
}

}  // namespace

RowGram GramOf(const RowMatrix& F, const std::vector<int>& rows, const GramUpdate* update) {
  RowGram g;
  g.lower = Eigen::MatrixXd::Zero(F.cols(), F.cols());
  g.held.assign(F.rows(), 0);
  Add(F, rows, 1.0, &g.lower, update);
  for (int r : rows) g.held[r] = 1;
  return g;
}

void AddRows(const RowMatrix& F, const std::vector<int>& rows, double sign,
             Eigen::MatrixXd* lower, const std::vector<double>& weights) {
  if (!weights.empty() && weights.size() != rows.size())
    throw std::logic_error("AddRows: one weight per row");
  const Eigen::Index p = F.cols();
  for (std::size_t b = 0; b < rows.size(); b += kBlockRows) {
    const std::size_t m = std::min(kBlockRows, rows.size() - b);
    RowMatrix block(m, p);
    // A signed weight w enters as sign(w) (sqrt|w| f)(sqrt|w| f)': split the
    // block by sign so that each part is one rank update.
    std::vector<std::size_t> neg;
    Eigen::Index filled = 0;
    for (std::size_t i = 0; i < m; ++i) {
      const double w = weights.empty() ? sign : weights[b + i];
      if (w < 0.0) {
        neg.push_back(i);
        continue;
      }
      block.row(filled++) = std::sqrt(w) * F.row(rows[b + i]);
    }
    if (filled > 0)
      lower->selfadjointView<Eigen::Lower>().rankUpdate(block.topRows(filled).transpose(), 1.0);
    filled = 0;
    for (std::size_t i : neg) {
      const double w = weights.empty() ? sign : weights[b + i];
      block.row(filled++) = std::sqrt(-w) * F.row(rows[b + i]);
    }
    if (filled > 0)
      lower->selfadjointView<Eigen::Lower>().rankUpdate(block.topRows(filled).transpose(), -1.0);
  }
}

void MakeHold(const RowMatrix& F, const std::vector<char>& want, RowGram* gram,
              const GramUpdate* update) {
  std::vector<int> add, remove;
  for (Eigen::Index r = 0; r < F.rows(); ++r) {
    if (want[r] && !gram->held[r]) add.push_back(static_cast<int>(r));
    if (!want[r] && gram->held[r]) remove.push_back(static_cast<int>(r));
  }
  Add(F, add, 1.0, &gram->lower, update);
  Add(F, remove, -1.0, &gram->lower, update);
  gram->held = want;
}

HuberRidgeFit FitHuberRidge(const RowMatrix& F, const Eigen::VectorXd& y,
                            const std::vector<int>& rows, const Eigen::VectorXd& ridge,
                            double threshold, Eigen::VectorXd start, RowGram gram,
                            int max_iterations, const GramUpdate* update) {
  const Eigen::Index n = F.rows(), p = F.cols();
  if (start.size() != p || ridge.size() != p || y.size() != n ||
      static_cast<Eigen::Index>(gram.held.size()) != n || gram.lower.rows() != p)
    throw std::logic_error("FitHuberRidge: sizes do not match");
  if (!(threshold > 0.0)) throw std::logic_error("FitHuberRidge: threshold must be > 0");
  const double t = threshold;
  HuberRidgeFit out;
  out.a = std::move(start);
  Eigen::VectorXd e = y - F * out.a;
  double phi = Objective(e, out.a, rows, ridge, t);
  std::vector<signed char> piece(n, 2);
  for (int r : rows) piece[r] = PieceOf(e[r], t);
  // The Newton target of a piece, a* = (G_in + diag(ridge))^-1 c with
  // c = sum_{r inside} f_r y_r + t sum_{r beyond} sign(e_r) f_r (the
  // gradient is c - (G_in + diag(ridge)) a), kept up to date as rows change
  // piece: each step then costs one pass over F (the residuals).
  auto beyond_sign = [](signed char q) { return q == 1 || q == -1 ? double(q) : 0.0; };
  Eigen::VectorXd c;
  {
    Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
    for (Eigen::Index r = 0; r < n; ++r) v[r] = gram.held[r] ? y[r] : 0.0;
    for (int r : rows)
      if (piece[r] != 0) v[r] += t * beyond_sign(piece[r]);  // (t may be infinite)
    c = F.transpose() * v;
  }
  std::vector<int> add, remove;
  Eigen::MatrixXd H(p, p);  // kept across steps: no reallocation
  Eigen::LLT<Eigen::MatrixXd> llt(p);
  Eigen::VectorXd a_full(p), e_full(n);
  std::string stop = "iteration limit";
  for (out.iterations = 0; out.iterations < max_iterations;) {
    // The Hessian of the current piece: the inside rows' Gram plus the ridge.
    add.clear();
    remove.clear();
    for (Eigen::Index r = 0; r < n; ++r) {
      const bool want = piece[r] == 0;
      if (want && !gram.held[r]) add.push_back(static_cast<int>(r));
      if (!want && gram.held[r]) remove.push_back(static_cast<int>(r));
    }
    Add(F, add, 1.0, &gram.lower, update);
    Add(F, remove, -1.0, &gram.lower, update);
    for (int r : add) gram.held[r] = 1, c += y[r] * F.row(r).transpose();
    for (int r : remove) gram.held[r] = 0, c -= y[r] * F.row(r).transpose();
    H = gram.lower;
    H.diagonal() += ridge;
    llt.compute(H);
    if (llt.info() != Eigen::Success) {
      H.diagonal().array() += 1e-10 * std::max(1.0, H.diagonal().maxCoeff());
      llt.compute(H);
      if (llt.info() != Eigen::Success)
        throw std::runtime_error("fit: the robust fit's Hessian is not positive definite");
    }
    // Newton step to the piece's minimum; its residuals in one pass, and
    // those of a shorter step by linearity.
    a_full = llt.solve(c);
    e_full.noalias() = y - F * a_full;
    ++out.iterations;
    // Backtracking: Phi is convex and the step descends, so halving finds a
    // decrease unless the step is below round-off.
    double step = 1.0;
    Eigen::VectorXd a_new, e_new;
    double phi_new = phi;
    bool decreased = false;
    for (int half = 0; half < 40; ++half, step *= 0.5) {
      a_new = half == 0 ? a_full : Eigen::VectorXd(out.a + step * (a_full - out.a));
      e_new = half == 0 ? e_full : Eigen::VectorXd(e + step * (e_full - e));
      phi_new = Objective(e_new, a_new, rows, ridge, t);
      if (phi_new <= phi) {
        decreased = true;
        break;
      }
    }
    if (!decreased) {
      stop = "no further decrease (round-off)";
      out.converged = true;
      break;
    }
    bool same_piece = true;
    for (int r : rows) {
      const signed char q = PieceOf(e_new[r], t);
      if (q == piece[r]) continue;
      same_piece = false;
      const double change = beyond_sign(q) - beyond_sign(piece[r]);
      if (change != 0.0) c += (t * change) * F.row(r).transpose();
      piece[r] = q;
    }
    out.a = std::move(a_new);
    e = std::move(e_new);
    const double decrease = phi - phi_new;
    phi = phi_new;
    if (same_piece && step == 1.0) {
      stop = "piece's minimum";
      out.converged = true;
      break;
    }
    if (decrease <= 1e-15 * std::abs(phi)) {
      stop = "no further decrease (round-off)";
      out.converged = true;
      break;
    }
  }
  std::vector<char> want(n, 0);
  // The inside Gram at the solution (for a warm start of nearby fits and
  // for the covariance).
  for (Eigen::Index r = 0; r < n; ++r) want[r] = piece[r] == 0 ? 1 : 0;
  MakeHold(F, want, &gram, update);
  out.inside = std::move(gram);
  int beyond = 0;
  for (int r : rows) beyond += piece[r] != 0 ? 1 : 0;
  out.report = fmt::format("closed-form Huber ridge: {} after {} Newton steps, {} of {} rows "
                           "beyond the threshold, objective {:.6e}",
                           stop, out.iterations, beyond, rows.size(), phi);
  return out;
}

Eigen::MatrixXd HuberInverseHessian(const RowMatrix& F, const Eigen::VectorXd& y,
                                    const std::vector<int>& rows, const Eigen::VectorXd& ridge,
                                    double threshold, const HuberRidgeFit& fit,
                                    const GramUpdate* update) {
  Eigen::MatrixXd M = fit.inside.lower;
  std::vector<int> beyond;
  std::vector<double> w;
  for (int r : rows) {
    if (fit.inside.held[r]) continue;
    const double e = std::abs(y[r] - F.row(r).dot(fit.a));
    beyond.push_back(r);
    w.push_back(threshold / e);
  }
  Add(F, beyond, 1.0, &M, update, w);
  M.diagonal() += ridge;
  const Eigen::Index p = M.rows();
  const Eigen::LLT<Eigen::MatrixXd> llt(M);
  if (llt.info() == Eigen::Success) {
    Eigen::MatrixXd C = llt.solve(Eigen::MatrixXd::Identity(p, p));
    return 0.5 * (C + C.transpose());
  }
  Eigen::MatrixXd S = M.selfadjointView<Eigen::Lower>();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  const Eigen::VectorXd& lam = es.eigenvalues();
  const double cut = 1e-14 * std::max(0.0, lam.maxCoeff());
  Eigen::VectorXd inv(p);
  for (Eigen::Index i = 0; i < p; ++i) inv[i] = lam[i] > cut ? 1.0 / lam[i] : 0.0;
  return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}

}  // namespace storesep::fitting::internal
