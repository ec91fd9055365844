// Closed-form ridge k-fold cross-validation and the basis selection built on
// it (internal/ridge_cv.hpp; docs/fitting.md, "Basis selection").
#include "storesep/fitting/internal/ridge_cv.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <nlopt.hpp>
#include <numeric>
#include <random>
#include <stdexcept>

namespace storesep::fitting::internal {

namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

int SweptAttitudeAxes(const ExpansionBasis& b) {
  int n = 0;
  for (bool s : b.attitude_swept) n += s ? 1 : 0;
  return n;
}

int BumpsFor(const BasisSize& size, int z_stations, int available) {
  if (!size.bumps) return 0;
  return std::clamp(z_stations - size.z_terms, 0, available);
}

// M(cols, cols) and M(cols, :).
Eigen::MatrixXd SubMatrix(const Eigen::MatrixXd& M, const std::vector<int>& cols) {
  const int p = static_cast<int>(cols.size());
  Eigen::MatrixXd S(p, p);
  for (int b = 0; b < p; ++b)  // column by column (column-major)
    for (int a = 0; a < p; ++a) S(a, b) = M(cols[a], cols[b]);
  return S;
}

Eigen::MatrixXd SubRows(const Eigen::MatrixXd& M, const std::vector<int>& cols) {
  Eigen::MatrixXd S(cols.size(), M.cols());
  for (std::size_t a = 0; a < cols.size(); ++a) S.row(a) = M.row(cols[a]);
  return S;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  return v[h];
}

}  // namespace

ExpansionBasis CutBasis(const ExpansionBasis& largest, const BasisSize& size, int z_stations) {
  ExpansionBasis b = largest;
  b.x_terms = size.x_terms;
  b.y_terms = size.y_terms;
  b.z_terms = size.z_terms;
  if (size.attitude == 0) {
    b.attitude_swept = {false, false, false};
    b.attitude_scale_rad = {1.0, 1.0, 1.0};
  }
  b.quadratic_attitude = size.attitude >= 2 && largest.quadratic_attitude;
  const int nb = BumpsFor(size, z_stations, static_cast<int>(largest.bump_centres_ft.size()));
  b.bump_centres_ft.resize(nb);
  b.bump_widths_ft.resize(nb);
  return b;
}

std::vector<int> ColumnsOf(const ExpansionBasis& largest, const BasisSize& size, int z_stations) {
  // Attitude terms of `largest` in Features order: 1, the n linear terms,
  // then the n (n + 1) / 2 products (if quadratic).
  const int n = SweptAttitudeAxes(largest);
  const int na_largest = largest.NumAttitudeTerms();
  std::vector<int> att = {0};
  if (size.attitude >= 1)
    for (int i = 0; i < n; ++i) att.push_back(1 + i);
  if (size.attitude >= 2 && largest.quadratic_attitude)
    for (int q = 0; q < n * (n + 1) / 2; ++q) att.push_back(1 + n + q);
  const int X = largest.x_terms, Y = largest.y_terms, Z = largest.z_terms;
  std::vector<int> cols;
  for (int l : att)
    for (int k = 0; k < size.z_terms; ++k)
      for (int j = 0; j < size.y_terms; ++j)
        for (int i = 0; i < size.x_terms; ++i) cols.push_back(((l * Z + k) * Y + j) * X + i);
  const int main = X * Y * Z * na_largest;
  const int nb = BumpsFor(size, z_stations, static_cast<int>(largest.bump_centres_ft.size()));
  for (int b = 0; b < nb; ++b)
    for (int j = 0; j < size.y_terms; ++j)
      for (int i = 0; i < size.x_terms; ++i) cols.push_back(main + (b * Y + j) * X + i);
  if (largest.wave) {
    // Wave features in Features order: the constant and the linear attitude
    // terms (l), z decays (k), y powers (j).
    const int wave = main + static_cast<int>(largest.bump_centres_ft.size()) * Y * X;
    const int nl = size.attitude >= 1 ? n : 0;
    for (int l = 0; l <= nl; ++l)
      for (int k = 0; k < size.z_terms; ++k)
        for (int j = 0; j < size.y_terms; ++j) cols.push_back(wave + (l * Z + k) * Y + j);
  }
  return cols;
}

std::string Describe(const BasisSize& s) {
  static const char* kAttitude[] = {"no attitude terms", "linear attitude", "quadratic attitude"};
  return fmt::format("{} x, {} y, {} z functions, {}{}", s.x_terms, s.y_terms, s.z_terms,
                     kAttitude[std::clamp(s.attitude, 0, 2)],
                     s.bumps ? ", local z functions" : "");
}

ExpansionBasis WithDecayLength(ExpansionBasis basis, double decay_length_ft, double z_min_ft) {
  basis.decay_length_ft = decay_length_ft;
  basis.z_origin_ft = z_min_ft - decay_length_ft;
  return basis;
}

RidgeCv::RidgeCv(std::vector<flowfield::StorePose> poses, Eigen::MatrixXd Y,
                 std::vector<int> rows, int folds, std::uint64_t seed,
                 std::array<double, 6> scale)
    : poses_(std::move(poses)), Y_(std::move(Y)), rows_(std::move(rows)), scale_(scale) {
  if (folds < 2) throw std::invalid_argument("ridge cross-validation needs >= 2 folds");
  std::vector<int> perm = rows_;
  std::mt19937_64 rng(seed);
  for (int i = static_cast<int>(perm.size()) - 1; i > 0; --i) {
    const int j = static_cast<int>(rng() % static_cast<std::uint64_t>(i + 1));
    std::swap(perm[i], perm[j]);
  }
  fold_rows_.assign(folds, {});
  for (std::size_t i = 0; i < perm.size(); ++i) fold_rows_[i % folds].push_back(perm[i]);
}

RidgeCv::RidgeCv(std::vector<flowfield::StorePose> poses, Eigen::MatrixXd Y,
                 std::vector<std::vector<int>> folds, std::vector<int> train_only,
                 std::array<double, 6> scale)
    : poses_(std::move(poses)),
      Y_(std::move(Y)),
      fold_rows_(std::move(folds)),
      train_only_(std::move(train_only)),
      scale_(scale) {
  if (fold_rows_.empty()) throw std::invalid_argument("ridge cross-validation needs a fold");
  rows_ = train_only_;
  for (const auto& f : fold_rows_) rows_.insert(rows_.end(), f.begin(), f.end());
}

void RidgeCv::SetBasis(const ExpansionBasis& basis) {
  const int p = basis.NumFeatures();
  const int k = static_cast<int>(fold_rows_.size());
  Gk_.assign(k, Eigen::MatrixXd());
  Bk_.assign(k, Eigen::MatrixXd());
  yyk_.assign(k, Eigen::VectorXd());
  G_ = Eigen::MatrixXd::Zero(p, p);
  B_ = Eigen::MatrixXd::Zero(p, 6);
  for (int f = 0; f < k; ++f) {
    const auto& rows = fold_rows_[f];
    RowMatrix F(rows.size(), p);
    Eigen::MatrixXd Yf(rows.size(), 6);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      basis.Features(poses_[rows[i]], F.row(i).data());
      Yf.row(i) = Y_.row(rows[i]);
    }
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p);
    G.selfadjointView<Eigen::Lower>().rankUpdate(F.transpose());
    Gk_[f] = G.selfadjointView<Eigen::Lower>();
    Bk_[f] = F.transpose() * Yf;
    yyk_[f] = Yf.colwise().squaredNorm().transpose();
    G_ += Gk_[f];
    B_ += Bk_[f];
  }
  if (!train_only_.empty()) {
    RowMatrix F(train_only_.size(), p);
    Eigen::MatrixXd Yt(train_only_.size(), 6);
    for (std::size_t i = 0; i < train_only_.size(); ++i) {
      basis.Features(poses_[train_only_[i]], F.row(i).data());
      Yt.row(i) = Y_.row(train_only_[i]);
    }
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p);
    G.selfadjointView<Eigen::Lower>().rankUpdate(F.transpose());
    G_ += Eigen::MatrixXd(G.selfadjointView<Eigen::Lower>());
    B_ += F.transpose() * Yt;
  }
}

namespace {

// `basis` with the decay length and origin of `like`: two bases equal after
// this differ only in their decay length and origin.
ExpansionBasis WithDecayOf(ExpansionBasis basis, const ExpansionBasis& like) {
  basis.decay_length_ft = like.decay_length_ft;
  basis.z_origin_ft = like.z_origin_ft;
  return basis;
}

}  // namespace

void RidgeCv::MakeStationGrams(const ExpansionBasis& basis) {
  stations_ = StationGrams{};
  stations_.shape = basis;
  stations_.made = true;
  if (!StationGram::WorthIt(poses_, rows_)) return;  // scattered depths: SetBasis
  // The row sets: the folds, then the train-only rows.
  for (const auto& f : fold_rows_) stations_.sets.emplace_back(basis, poses_, &Y_, f);
  stations_.sets.emplace_back(basis, poses_, &Y_, train_only_);
  yyk_.assign(fold_rows_.size(), Eigen::VectorXd());
  for (std::size_t k = 0; k < fold_rows_.size(); ++k) yyk_[k] = stations_.sets[k].yy();
  stations_.usable = true;
}

void RidgeCv::CutCurrent(const std::vector<int>& columns) {
  if (columns.empty()) return;
  G_ = SubMatrix(G_, columns);
  B_ = SubRows(B_, columns);
  for (auto& G : Gk_) G = SubMatrix(G, columns);
  for (auto& B : Bk_) B = SubRows(B, columns);
}

void RidgeCv::SetBasisColumns(const ExpansionBasis& basis, const std::vector<int>& columns) {
  if (!stations_.made || !(WithDecayOf(stations_.shape, basis) == basis)) MakeStationGrams(basis);
  if (!stations_.usable) {
    SetBasis(basis);
    CutCurrent(columns);
    return;
  }
  const int p = columns.empty() ? basis.NumFeatures() : static_cast<int>(columns.size());
  const int k = static_cast<int>(fold_rows_.size());
  Gk_.assign(k, Eigen::MatrixXd::Zero(p, p));
  Bk_.assign(k, Eigen::MatrixXd::Zero(p, 6));
  G_ = Eigen::MatrixXd::Zero(p, p);
  B_ = Eigen::MatrixXd::Zero(p, 6);
  stations_.sets[k].AddTo(basis, columns, &G_, &B_);  // the train-only rows
  for (int f = 0; f < k; ++f) {
    stations_.sets[f].AddTo(basis, columns, &Gk_[f], &Bk_[f]);
    G_ += Gk_[f];
    B_ += Bk_[f];
  }
}

std::array<double, 6> RidgeCv::CvRms(const std::vector<int>& columns,
                                     const Eigen::VectorXd& weights, double lambda) const {
  const int pm = static_cast<int>(G_.rows());
  std::vector<int> cols = columns;
  if (cols.empty()) {
    cols.resize(pm);
    std::iota(cols.begin(), cols.end(), 0);
  }
  const int p = static_cast<int>(cols.size());
  if (weights.size() != p) throw std::logic_error("RidgeCv: weights do not match the columns");
  auto sub = [&](const Eigen::MatrixXd& M) { return SubMatrix(M, cols); };
  auto subrows = [&](const Eigen::MatrixXd& M) { return SubRows(M, cols); };
  const Eigen::MatrixXd G = sub(G_), B = subrows(B_);
  // A tiny relative ridge keeps a rank-deficient basis (more functions than
  // a fold's data determine) factorable; lambda W^2 is the model's.
  const double jitter = 1e-10 * std::max(1.0, G.diagonal().maxCoeff());
  std::array<double, 6> ss{};
  double count = 0;
  Eigen::MatrixXd A(p, p);  // kept across the folds: no reallocation
  Eigen::LLT<Eigen::MatrixXd> llt(p);
  for (std::size_t f = 0; f < fold_rows_.size(); ++f) {
    const Eigen::MatrixXd Gf = sub(Gk_[f]);
    const Eigen::MatrixXd Bf = subrows(Bk_[f]);
    A = G - Gf;
    A.diagonal() += (lambda * weights.array().square() + jitter).matrix();
    llt.compute(A);
    if (llt.info() != Eigen::Success) {
      ss.fill(std::numeric_limits<double>::infinity());
      return ss;
    }
    const Eigen::MatrixXd a = llt.solve(B - Bf);
    const Eigen::MatrixXd Ga = Gf * a;
    for (int c = 0; c < 6; ++c)
      ss[c] += std::max(0.0, yyk_[f][c] - 2.0 * a.col(c).dot(Bf.col(c)) + a.col(c).dot(Ga.col(c)));
    count += static_cast<double>(fold_rows_[f].size());
  }
  for (double& s : ss) s = std::sqrt(s / std::max(1.0, count));
  return ss;
}

double RidgeCv::Score(const std::vector<int>& columns, const Eigen::VectorXd& weights,
                      double lambda) const {
  const auto r = CvRms(columns, weights, lambda);
  double s = 0.0;
  for (int c = 0; c < 6; ++c) s += r[c] / scale_[c];
  return s / 6.0;
}

Eigen::MatrixXd RidgeCv::Fit(const std::vector<int>& columns, const Eigen::VectorXd& weights,
                             double lambda) const {
  const int p = columns.empty() ? static_cast<int>(G_.rows()) : static_cast<int>(columns.size());
  Eigen::MatrixXd G(p, p), B(p, 6);
  for (int a = 0; a < p; ++a) {
    const int ca = columns.empty() ? a : columns[a];
    B.row(a) = B_.row(ca);
    for (int b = 0; b < p; ++b) G(a, b) = G_(ca, columns.empty() ? b : columns[b]);
  }
  G.diagonal() += (lambda * weights.array().square() +
                   1e-10 * std::max(1.0, G.diagonal().maxCoeff()))
                      .matrix();
  return G.ldlt().solve(B);
}

void ScreenRows(const std::vector<flowfield::StorePose>& poses, const Eigen::MatrixXd& Y,
                const ExpansionBasis& basis, double lambda, double threshold,
                std::vector<int>* rows, std::array<double, 6>* scale) {
  const int n = static_cast<int>(poses.size());
  const int p = basis.NumFeatures();
  RowMatrix F(n, p);
  for (int i = 0; i < n; ++i) basis.Features(poses[i], F.row(i).data());
  const Eigen::VectorXd w = basis.SmoothnessWeights();
  std::vector<char> use(n, 1);
  scale->fill(1.0);
  for (int pass = 0; pass < 3; ++pass) {
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p);
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(p, 6);
    int used = 0;
    for (int i = 0; i < n; ++i) {
      if (!use[i]) continue;
      G.selfadjointView<Eigen::Lower>().rankUpdate(F.row(i).transpose());
      B += F.row(i).transpose() * Y.row(i);
      ++used;
    }
    if (used <= p) break;  // too few to judge: keep every row
    G = G.selfadjointView<Eigen::Lower>();
    G.diagonal() += (lambda * w.array().square() + 1e-10 * std::max(1.0, G.diagonal().maxCoeff()))
                        .matrix();
    const Eigen::MatrixXd a = G.ldlt().solve(B);
    const Eigen::MatrixXd R = Y - F * a;
    for (int c = 0; c < 6; ++c) {
      std::vector<double> absr;
      for (int i = 0; i < n; ++i)
        if (use[i]) absr.push_back(std::abs(R(i, c)));
      (*scale)[c] = std::max(1.4826 * Median(absr), 1e-12);
    }
    if (pass == 2) break;
    for (int i = 0; i < n; ++i) {
      use[i] = 1;
      for (int c = 0; c < 6; ++c)
        if (std::abs(R(i, c)) > threshold * (*scale)[c]) use[i] = 0;
    }
  }
  rows->clear();
  for (int i = 0; i < n; ++i)
    if (use[i]) rows->push_back(i);
}

BasisChoice SelectBasis(RidgeCv& cv, const SelectionSpace& sp, const FitOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  BasisChoice best;
  best.size = sp.start;
  double L = std::clamp(sp.start_decay_length_ft, sp.min_decay_length_ft, sp.max_decay_length_ft);
  double lambda =
      std::clamp(sp.start_regularisation, sp.min_regularisation, sp.max_regularisation);
  int candidates = 0;
  bool out_of_time = false;
  const bool attitude_swept = SweptAttitudeAxes(sp.largest) > 0;
  const int max_attitude = !attitude_swept ? 0 : (sp.largest.quadratic_attitude ? 2 : 1);
  auto size_ok = [&](const BasisSize& s) {
    if (s.x_terms < 1 || s.x_terms > sp.most.x_terms) return false;
    if (s.y_terms < 1 || s.y_terms > sp.most.y_terms) return false;
    if (s.z_terms < 1 || s.z_terms > sp.most.z_terms) return false;
    if (s.attitude < 0 || s.attitude > std::min(max_attitude, sp.most.attitude)) return false;
    if (s.bumps && !sp.most.bumps) return false;
    const int p = CutBasis(sp.largest, s, sp.z_stations).NumFeatures();
    // A fold trains on (k-1)/k of the points: keep p well below that.
    return 2 * p < cv.used_points() * (o.selection_folds - 1) / o.selection_folds;
  };
  if (!attitude_swept) best.size.attitude = 0;
  best.size.attitude = std::min(best.size.attitude, max_attitude);
  // Shrink the start until it fits the data.
  while (!size_ok(best.size) && best.size.z_terms > 1) --best.size.z_terms;
  while (!size_ok(best.size) && best.size.attitude > 0) --best.size.attitude;
  while (!size_ok(best.size) && (best.size.x_terms > 1 || best.size.y_terms > 1))
    best.size.x_terms > best.size.y_terms ? --best.size.x_terms : --best.size.y_terms;
  if (!size_ok(best.size))
    throw std::invalid_argument("basis selection: too few points for the smallest basis");

  auto score_size = [&](const BasisSize& s, double lam) {
    const ExpansionBasis b = CutBasis(WithDecayLength(sp.largest, L, sp.z_min_ft), s, sp.z_stations);
    ++candidates;
    return cv.Score(ColumnsOf(sp.largest, s, sp.z_stations), b.SmoothnessWeights(), lam);
  };
  double best_score = std::numeric_limits<double>::infinity();
  std::string termination = "converged";
  for (int round = 0; round < 3 && !out_of_time; ++round) {
    // Greedy over sizes at (L, lambda), on the largest basis's fold Grams.
    cv.SetBasisColumns(WithDecayLength(sp.largest, L, sp.z_min_ft), {});
    BasisSize inc = best.size;
    double inc_score = score_size(inc, lambda);
    for (;;) {
      if (elapsed() > o.selection_time_budget_s) {
        out_of_time = true;
        break;
      }
      std::vector<BasisSize> moves;
      for (int d = 0; d < 5; ++d)
        for (int step : {-1, 1}) {
          BasisSize s = inc;
          if (d == 0) s.x_terms += step;
          if (d == 1) s.y_terms += step;
          if (d == 2) s.z_terms += step;
          if (d == 3) s.attitude += step;
          if (d == 4) {
            if (step < 0) continue;
            s.bumps = !s.bumps;
          }
          if (size_ok(s)) moves.push_back(s);
        }
      BasisSize next = inc;
      double next_score = inc_score, next_lambda = lambda;
      for (const BasisSize& s : moves) {
        // Each size with lambda, lambda / 10 and lambda * 10: a bigger basis
        // usually wants a stronger ridge.
        for (double f : {1.0, 0.1, 10.0}) {
          const double lam = std::clamp(lambda * f, sp.min_regularisation, sp.max_regularisation);
          const double sc = score_size(s, lam);
          if (sc < next_score) next = s, next_score = sc, next_lambda = lam;
        }
      }
      if (next == inc) break;
      inc = next;
      inc_score = next_score;
      lambda = next_lambda;
    }
    const bool changed = !(inc == best.size) || round == 0;
    best.size = inc;
    if (!changed || out_of_time) {
      best_score = std::min(best_score, inc_score);
      break;
    }
    // NLopt over (log10 L, log10 lambda) at this size.
    struct Context {
      RidgeCv* cv;
      const SelectionSpace* sp;
      BasisSize size;
      const FitOptions* o;
      std::function<double()> seconds;
      int* candidates;
      double best = std::numeric_limits<double>::infinity();
      double best_L = 0, best_lambda = 0;
      bool out_of_time = false;
    } ctx{&cv, &sp, inc, &o, elapsed, &candidates};
    ctx.best_L = L;
    ctx.best_lambda = lambda;
    nlopt::opt opt(nlopt::LN_BOBYQA, 2);
    opt.set_lower_bounds({std::log10(sp.min_decay_length_ft), std::log10(sp.min_regularisation)});
    opt.set_upper_bounds({std::log10(sp.max_decay_length_ft), std::log10(sp.max_regularisation)});
    opt.set_maxeval(40);
    opt.set_xtol_abs(0.01);  // 2.3 % in L and lambda: below the CV error's resolution
    opt.set_initial_step({0.2, 1.0});
    opt.set_min_objective(
        [](const std::vector<double>& x, std::vector<double>&, void* data) -> double {
          auto* c = static_cast<Context*>(data);
          if (c->seconds() > c->o->selection_time_budget_s) {
            c->out_of_time = true;
            throw nlopt::forced_stop();
          }
          const double Lx = std::pow(10.0, x[0]), lam = std::pow(10.0, x[1]);
          // The size's columns of the largest basis at Lx: from the station
          // Grams, no pass over the data.
          const ExpansionBasis largest = WithDecayLength(c->sp->largest, Lx, c->sp->z_min_ft);
          const ExpansionBasis b = CutBasis(largest, c->size, c->sp->z_stations);
          c->cv->SetBasisColumns(largest, ColumnsOf(c->sp->largest, c->size, c->sp->z_stations));
          ++*c->candidates;
          const double s = c->cv->Score({}, b.SmoothnessWeights(), lam);
          if (s < c->best) c->best = s, c->best_L = Lx, c->best_lambda = lam;
          return s;
        },
        &ctx);
    std::vector<double> x = {std::log10(L), std::log10(lambda)};
    double f = 0;
    try {
      opt.optimize(x, f);
    } catch (const nlopt::forced_stop&) {
    } catch (const std::exception&) {
      // A roundoff-limited stop: the best point seen stands.
    }
    if (ctx.out_of_time) out_of_time = true;
    L = ctx.best_L;
    lambda = ctx.best_lambda;
    best_score = ctx.best;
  }
  if (out_of_time) termination = "time budget";
  best.basis = CutBasis(WithDecayLength(sp.largest, L, sp.z_min_ft), best.size, sp.z_stations);
  best.basis.Validate();
  best.regularisation = lambda;
  best.summary.done = true;
  best.summary.score = best_score;
  best.summary.candidates = candidates;
  best.summary.seconds = elapsed();
  best.summary.termination = termination;
  best.summary.chosen =
      fmt::format("{}; L = {:.3g} ft, lambda = {:.3g}: {} functions per coefficient",
                  Describe(best.size), L, lambda, best.basis.NumFeatures());
  return best;
}

}  // namespace storesep::fitting::internal
