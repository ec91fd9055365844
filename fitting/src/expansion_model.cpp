#include "storesep/fitting/expansion_model.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {

bool PoseBox::Contains(const flowfield::StorePose& pose, double tolerance) const {
  const std::array<double, 6> v = {pose.p_cg_P_ft.x(),
                                   pose.p_cg_P_ft.y(),
                                   pose.p_cg_P_ft.z(),
                                   core::RadToDeg(pose.euler_rad.psi),
                                   core::RadToDeg(pose.euler_rad.theta),
                                   core::RadToDeg(pose.euler_rad.phi)};
  for (int d = 0; d < 6; ++d)
    if (v[d] < min[d] - tolerance || v[d] > max[d] + tolerance) return false;
  return true;
}

int ExpansionBasis::NumAttitudeTerms() const {
  int n = 0;
  for (bool s : attitude_swept) n += s ? 1 : 0;
  return 1 + n + (quadratic_attitude ? n * (n + 1) / 2 : 0);
}

int ExpansionBasis::NumWaveFeatures() const {
  if (!wave) return 0;
  int n = 0;
  for (bool s : attitude_swept) n += s ? 1 : 0;
  return (1 + n) * z_terms * y_terms;
}

int ExpansionBasis::NumFeatures() const {
  return x_terms * y_terms *
             (z_terms * NumAttitudeTerms() + static_cast<int>(bump_centres_ft.size())) +
         NumWaveFeatures();
}

void ExpansionBasis::Validate() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("expansion basis: " + what);
  };
  if (!(decay_length_ft > 0.0) || !std::isfinite(decay_length_ft))
    fail(fmt::format("decay_length_ft = {} must be positive and finite", decay_length_ft));
  if (!(decay_ratio > 1.0)) fail(fmt::format("decay_ratio = {} must exceed 1", decay_ratio));
  if (x_terms < 1 || x_terms > 3) fail(fmt::format("x_terms = {} must be 1..3", x_terms));
  if (y_terms < 1 || y_terms > 3) fail(fmt::format("y_terms = {} must be 1..3", y_terms));
  if (z_terms < 1 || z_terms > 8) fail(fmt::format("z_terms = {} must be 1..8", z_terms));
  if (!(x_scale_ft > 0.0) || !(y_scale_ft > 0.0)) fail("x_scale_ft and y_scale_ft must be positive");
  for (double s : attitude_scale_rad)
    if (!(s > 0.0)) fail("attitude scales must be positive");
  if (bump_centres_ft.size() != bump_widths_ft.size() || bump_centres_ft.size() > kMaxBumps)
    fail("bump centres and widths must pair up, at most 16");
  for (double h : bump_widths_ft)
    if (!(h > 0.0)) fail("bump widths must be positive");
  if (wave && (!(wave_width_ft > 0.0) || !std::isfinite(wave_width_ft) ||
               !std::isfinite(wave_x_ft) || !std::isfinite(wave_slope)))
    fail(fmt::format("wave: x {} ft, slope {}, width {} ft (width must be positive, all finite)",
                     wave_x_ft, wave_slope, wave_width_ft));
  if (NumFeatures() > kMaxFeatures)
    fail(fmt::format("{} features exceed the limit {}", NumFeatures(), kMaxFeatures));
}

namespace {

using Lanes8 = double __attribute__((vector_size(64)));

/// Eight doubles from `p` into `v` (written, not returned: clang refuses a
/// 64-byte vector return in the generic clone, which has no AVX-512).
[[gnu::always_inline]] inline void Load8(const double* p, Lanes8& v) {
  std::memcpy(&v, p, sizeof v);
}

/// Entries of a block column for `lateral` lateral products: the six
/// coefficients' `lateral` each, padded to whole eight-lane vectors.
constexpr std::size_t ColumnEntries(int lateral) {
  return (6 * static_cast<std::size_t>(lateral) + 7) / 8 * 8;
}

/// v_c = sum_t y_t sum_q w_q columns[q][c kLateral + t]: the block columns
/// weighted and summed in ColumnEntries / 8 independent eight-lane chains
/// (the loop then waits on throughput, not on one sum's latency), then each
/// coefficient's entries times the lateral products. Instantiated for each
/// lateral count, so that the chains stay in registers, and inlined into
/// SumBlocks's clones.
template <int kLateral>
[[gnu::always_inline]] inline void SumBlocksOf(const double* w, int blocks, const double* y,
                                               const double* columns, double* v) {
  constexpr std::size_t kEntries = ColumnEntries(kLateral), kChains = kEntries / 8;
  Lanes8 a[kChains] = {};
  for (int q = 0; q < blocks; ++q, columns += kEntries) {
    const double wq = w[q];
    for (std::size_t j = 0; j < kChains; ++j) {
      Lanes8 column;
      Load8(columns + 8 * j, column);
      a[j] += wq * column;
    }
  }
  double acc[kEntries];
  std::memcpy(acc, a, sizeof a);
  for (int c = 0; c < 6; ++c) {
    double sum = 0.0;
    for (int t = 0; t < kLateral; ++t) sum += acc[c * kLateral + t] * y[t];
    v[c] = sum;
  }
}

/// SumBlocksOf for `lateral` lateral products, compiled three times (GCC and
/// clang target_clones, chosen at load time): AVX-512, AVX2 (a chain two
/// registers) or generic x86-64. The order of the sums is the same in all
/// three; the generic build rounds the products before adding them, the
/// others fuse them, so its results differ in the last bits.
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
void SumBlocks(int lateral, const double* w, int blocks, const double* y, const double* columns,
               double* v) {
  switch (lateral) {  // x_terms y_terms, each 1..3
    case 1: return SumBlocksOf<1>(w, blocks, y, columns, v);
    case 2: return SumBlocksOf<2>(w, blocks, y, columns, v);
    case 3: return SumBlocksOf<3>(w, blocks, y, columns, v);
    case 4: return SumBlocksOf<4>(w, blocks, y, columns, v);
    case 6: return SumBlocksOf<6>(w, blocks, y, columns, v);
    case 9: return SumBlocksOf<9>(w, blocks, y, columns, v);
  }
  assert(false && "the lateral products number x_terms y_terms, 1..3 each");
}

// Powers 0..n-1 of the squashed coordinate t / sqrt(1 + t^2).
void Powers(double t, int n, double* out) {
  const double u = t / std::sqrt(1.0 + t * t);
  out[0] = 1.0;
  for (int i = 1; i < n; ++i) out[i] = out[i - 1] * u;
}

// The attitude terms A_l at `pose` (1, the swept angles scaled, their
// squares and products if quadratic) into A; returns their number, the
// number of swept axes in *swept.
int AttitudeTerms(const flowfield::StorePose& pose, const std::array<bool, 3>& swept_axes,
                  const std::array<double, 3>& scale_rad, bool quadratic, double* A, int* swept) {
  const double ang[3] = {pose.euler_rad.psi, pose.euler_rad.theta, pose.euler_rad.phi};
  double lin[3];
  int n = 0;
  for (int d = 0; d < 3; ++d)
    if (swept_axes[d]) lin[n++] = ang[d] / scale_rad[d];
  int na = 0;
  A[na++] = 1.0;
  for (int i = 0; i < n; ++i) A[na++] = lin[i];
  if (quadratic)
    for (int i = 0; i < n; ++i)
      for (int j = i; j < n; ++j) A[na++] = lin[i] * lin[j];
  *swept = n;
  return na;
}

}  // namespace

int ExpansionBasis::NumBlocks() const {
  int n = 0;
  for (bool sw : attitude_swept) n += sw ? 1 : 0;
  return (NumAttitudeTerms() + (wave ? 1 + n : 0)) * z_terms +
         static_cast<int>(bump_centres_ft.size());
}

void ExpansionBasis::Blocks(const flowfield::StorePose& pose, double* w, double* y) const {
  double X[3], Y[3], Z[8], A[10];
  Powers((pose.p_cg_P_ft.x() - x_centre_ft) / x_scale_ft, x_terms, X);
  Powers((pose.p_cg_P_ft.y() - y_centre_ft) / y_scale_ft, y_terms, Y);
  std::fill(y, y + kMaxLateral, 0.0);
  for (int j = 0; j < y_terms; ++j)
    for (int i = 0; i < x_terms; ++i) y[j * x_terms + i] = Y[j] * X[i];
  const double s = pose.p_cg_P_ft.z() - z_origin_ft;
  double L = decay_length_ft;
  for (int k = 0; k < z_terms; ++k, L *= decay_ratio) Z[k] = 1.0 / (1.0 + (s / L) * (s / L));
  int n = 0;  // swept attitude axes
  const int na = AttitudeTerms(pose, attitude_swept, attitude_scale_rad, quadratic_attitude, A, &n);
  int q = 0;
  for (int l = 0; l < na; ++l)
    for (int k = 0; k < z_terms; ++k) w[q++] = A[l] * Z[k];
  const double z = pose.p_cg_P_ft.z();
  for (std::size_t b = 0; b < bump_centres_ft.size(); ++b) {
    const double t = (z - bump_centres_ft[b]) / bump_widths_ft[b];
    w[q++] = std::exp(-t * t);
  }
  if (wave) {
    const double xi = (pose.p_cg_P_ft.x() - wave_x_ft - wave_slope * z) / wave_width_ft;
    const double W = 0.5 * (1.0 - std::tanh(xi));
    for (int l = 0; l <= n; ++l)  // the constant and the linear attitude terms
      for (int k = 0; k < z_terms; ++k) w[q++] = W * A[l] * Z[k];
  }
}

void ExpansionBasis::Features(const flowfield::StorePose& pose, double* f) const {
  double w[kMaxBlocks], y[kMaxLateral];
  Blocks(pose, w, y);
  ForEachFeature([&](int m, int q, int t) { f[m] = w[q] * y[t]; });
}

int ExpansionBasis::NumPoseFactors() const {
  int n = 0;
  for (bool s : attitude_swept) n += s ? 1 : 0;
  return NumAttitudeTerms() * y_terms * x_terms + (wave ? (1 + n) * y_terms : 0);
}

void ExpansionBasis::ZFactors(double z_ft, double* out) const {
  double Z[8];
  const double s = z_ft - z_origin_ft;
  double L = decay_length_ft;
  for (int k = 0; k < z_terms; ++k, L *= decay_ratio) Z[k] = 1.0 / (1.0 + (s / L) * (s / L));
  int m = 0;
  const int na = NumAttitudeTerms();
  for (int l = 0; l < na; ++l)
    for (int k = 0; k < z_terms; ++k)
      for (int j = 0; j < y_terms * x_terms; ++j) out[m++] = Z[k];
  for (std::size_t b = 0; b < bump_centres_ft.size(); ++b) {
    const double t = (z_ft - bump_centres_ft[b]) / bump_widths_ft[b];
    const double B = std::exp(-t * t);
    for (int j = 0; j < y_terms * x_terms; ++j) out[m++] = B;
  }
  if (wave) {
    int n = 0;
    for (bool sw : attitude_swept) n += sw ? 1 : 0;
    for (int l = 0; l <= n; ++l)
      for (int k = 0; k < z_terms; ++k)
        for (int j = 0; j < y_terms; ++j) out[m++] = Z[k];
  }
}

void ExpansionBasis::PoseFactors(const flowfield::StorePose& pose, double* h) const {
  double X[3], Y[3], A[10];
  Powers((pose.p_cg_P_ft.x() - x_centre_ft) / x_scale_ft, x_terms, X);
  Powers((pose.p_cg_P_ft.y() - y_centre_ft) / y_scale_ft, y_terms, Y);
  int n = 0;  // swept attitude axes
  const int na = AttitudeTerms(pose, attitude_swept, attitude_scale_rad, quadratic_attitude, A, &n);
  int m = 0;
  for (int l = 0; l < na; ++l)
    for (int j = 0; j < y_terms; ++j)
      for (int i = 0; i < x_terms; ++i) h[m++] = A[l] * Y[j] * X[i];
  if (wave) {
    const double z = pose.p_cg_P_ft.z();
    const double xi = (pose.p_cg_P_ft.x() - wave_x_ft - wave_slope * z) / wave_width_ft;
    const double W = 0.5 * (1.0 - std::tanh(xi));
    for (int l = 0; l <= n; ++l)
      for (int j = 0; j < y_terms; ++j) h[m++] = W * A[l] * Y[j];
  }
}

std::vector<int> ExpansionBasis::PoseFactorIndex() const {
  std::vector<int> u;
  u.reserve(NumFeatures());
  const int na = NumAttitudeTerms();
  for (int l = 0; l < na; ++l)
    for (int k = 0; k < z_terms; ++k)
      for (int j = 0; j < y_terms; ++j)
        for (int i = 0; i < x_terms; ++i) u.push_back((l * y_terms + j) * x_terms + i);
  for (std::size_t b = 0; b < bump_centres_ft.size(); ++b)
    for (int j = 0; j < y_terms; ++j)
      for (int i = 0; i < x_terms; ++i) u.push_back(j * x_terms + i);  // A_0 = 1
  if (wave) {
    int n = 0;
    for (bool sw : attitude_swept) n += sw ? 1 : 0;
    const int main = na * y_terms * x_terms;
    for (int l = 0; l <= n; ++l)
      for (int k = 0; k < z_terms; ++k)
        for (int j = 0; j < y_terms; ++j) u.push_back(main + l * y_terms + j);
  }
  return u;
}

Eigen::VectorXd ExpansionBasis::SmoothnessWeights() const {
  int n = 0;
  for (bool s : attitude_swept) n += s ? 1 : 0;
  std::vector<int> adeg;
  adeg.push_back(0);
  for (int i = 0; i < n; ++i) adeg.push_back(1);
  if (quadratic_attitude)
    for (int i = 0; i < n; ++i)
      for (int j = i; j < n; ++j) adeg.push_back(2);
  Eigen::VectorXd w(NumFeatures());
  int m = 0;
  for (int a : adeg)
    for (int k = 0; k < z_terms; ++k)
      for (int j = 0; j < y_terms; ++j)
        for (int i = 0; i < x_terms; ++i) w[m++] = 1.0 + a + k + i + j;
  for (std::size_t b = 0; b < bump_centres_ft.size(); ++b)
    for (int j = 0; j < y_terms; ++j)
      for (int i = 0; i < x_terms; ++i) w[m++] = 2.0 + i + j;
  if (wave)
    for (int l = 0; l <= n; ++l)
      for (int k = 0; k < z_terms; ++k)
        for (int j = 0; j < y_terms; ++j) w[m++] = 1.0 + (l > 0 ? 1 : 0) + k + j;
  return w;
}

ExpansionInterference::ExpansionInterference(ExpansionBasis basis,
                                             std::array<Eigen::VectorXd, 6> parameters,
                                             std::array<Eigen::MatrixXd, 6> covariance,
                                             PoseBox coverage, double mach,
                                             std::array<double, 6> model_error)
    : basis_(basis),
      parameters_(std::move(parameters)),
      covariance_(std::move(covariance)),
      coverage_(coverage),
      mach_(mach),
      model_error_(model_error) {
  basis_.Validate();
  for (double b : model_error_)
    if (!(b >= 0.0) || !std::isfinite(b))
      throw std::invalid_argument(fmt::format("expansion model: model error {} must be >= 0", b));
  const int p = basis_.NumFeatures();
  for (int c = 0; c < 6; ++c) {
    if (parameters_[c].size() != p)
      throw std::invalid_argument(fmt::format("expansion model: coefficient {} has {} parameters, "
                                              "the basis {}",
                                              core::kCoefficientNames[c], parameters_[c].size(), p));
    if (covariance_[c].size() != 0 && (covariance_[c].rows() != p || covariance_[c].cols() != p))
      throw std::invalid_argument(fmt::format("expansion model: covariance of {} is not {}x{}",
                                              core::kCoefficientNames[c], p, p));
  }
  blocks_ = basis_.NumBlocks();
  lateral_ = basis_.x_terms * basis_.y_terms;
  const std::size_t entries = ColumnEntries(lateral_);
  columns_.assign(static_cast<std::size_t>(blocks_) * entries, 0.0);
  basis_.ForEachFeature([&](int m, int q, int t) {
    for (int c = 0; c < 6; ++c)
      columns_[static_cast<std::size_t>(q) * entries + static_cast<std::size_t>(c * lateral_ + t)] =
          parameters_[c][m];
  });
}

flowfield::InterferenceSample ExpansionInterference::Evaluate(const flowfield::StorePose& pose,
                                                              double mach) const {
  double w[ExpansionBasis::kMaxBlocks], y[ExpansionBasis::kMaxLateral];
  basis_.Blocks(pose, w, y);
  double v[6];
  SumBlocks(lateral_, w, blocks_, y, columns_.data(), v);
  flowfield::InterferenceSample s;
  s.coefficients = core::Coefficients{v[0], v[1], v[2], v[3], v[4], v[5]};
  s.extrapolated = !coverage_.Contains(pose) || std::abs(mach - mach_) > 0.005;
  return s;
}

core::Coefficients ExpansionInterference::Sigma(const flowfield::StorePose& pose) const {
  auto s = ParameterSigma(pose).ToArray();
  for (int c = 0; c < 6; ++c) s[c] = std::hypot(s[c], model_error_[c]);
  return core::Coefficients::FromArray(s);
}

core::Coefficients ExpansionInterference::ParameterSigma(const flowfield::StorePose& pose) const {
  std::array<double, kMaxFeatures> f;
  basis_.Features(pose, f.data());
  const int p = basis_.NumFeatures();
  const Eigen::Map<const Eigen::VectorXd> fv(f.data(), p);
  std::array<double, 6> s{};
  for (int c = 0; c < 6; ++c)
    if (covariance_[c].size() != 0) s[c] = std::sqrt(std::max(0.0, fv.dot(covariance_[c] * fv)));
  return core::Coefficients::FromArray(s);
}

ExpansionInterference ExpansionInterference::SampleParameters(std::uint64_t seed) const {
  return SampleParameters(seed, 1).front();
}

std::vector<ExpansionInterference> ExpansionInterference::SampleParameters(std::uint64_t seed,
                                                                           int count) const {
  if (count < 1) throw std::invalid_argument("SampleParameters: count must be >= 1");
  // Per coefficient a factor L with L L^T = C: Cholesky, or for a
  // semi-definite covariance (a direction the data do not determine) the
  // symmetric square root with negative round-off clamped to zero.
  std::array<Eigen::MatrixXd, 6> factor;
  for (int c = 0; c < 6; ++c) {
    if (covariance_[c].size() == 0) continue;
    Eigen::LLT<Eigen::MatrixXd> llt(covariance_[c]);
    if (llt.info() == Eigen::Success) {
      factor[c] = llt.matrixL();
    } else {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(covariance_[c]);
      factor[c] = es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal() *
                  es.eigenvectors().transpose();
    }
  }
  flowfield::GaussianNoise noise(seed);
  std::vector<ExpansionInterference> out;
  out.reserve(count);
  for (int k = 0; k < count; ++k) {
    std::array<Eigen::VectorXd, 6> drawn = parameters_;
    for (int c = 0; c < 6; ++c) {
      if (factor[c].size() == 0) continue;
      Eigen::VectorXd z(factor[c].cols());
      for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = noise.Next();
      drawn[c] += factor[c] * z;
    }
    out.emplace_back(basis_, std::move(drawn), covariance_, coverage_, mach_, model_error_);
  }
  return out;
}

std::string ExpansionInterference::Describe() const {
  return fmt::format(
      "direct-expansion interference model: {} basis functions per coefficient ({} x, {} y, {} z "
      "decays from L = {:.3g} ft by x{:.3g}, {} attitude terms{}), Mach {:.3f}",
      basis_.NumFeatures(), basis_.x_terms, basis_.y_terms, basis_.z_terms,
      basis_.decay_length_ft, basis_.decay_ratio, basis_.NumAttitudeTerms(),
      basis_.wave ? fmt::format(", oblique wave at x = {:.3g} {:+.3g} z ft, width {:.3g} ft",
                                basis_.wave_x_ft, basis_.wave_slope, basis_.wave_width_ft)
                  : std::string(),
      mach_);
}

}  // namespace storesep::fitting
