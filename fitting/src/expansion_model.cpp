#include "storesep/fitting/expansion_model.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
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

using Lanes4 = double __attribute__((vector_size(32)));

/// Four doubles from `p` into `v` (written, not returned: clang refuses a
/// 32-byte vector return in the generic clone, which has no AVX).
[[gnu::always_inline]] inline void Load4(const double* p, Lanes4& v) {
  std::memcpy(&v, p, sizeof v);
}

/// v_c = sum_i f_i rows[c stride + i], c = 0..5: the six coefficients in one
/// pass over the basis values, four basis functions a lane and two sums a
/// coefficient (twelve independent chains: one sum's additions wait on each
/// other). `stride` is a multiple of 8, f and rows zero beyond the basis.
/// Compiled twice and chosen at load time (GCC target_clones): AVX2 and FMA
/// where the processor has them (results then differ from the generic
/// build's in the last bits), else generic x86-64.
__attribute__((target_clones("arch=x86-64-v3", "default")))
void WeightedSums(const double* f, const double* rows, std::size_t stride, double* v) {
  Lanes4 a[6][2] = {};
  for (std::size_t i = 0; i < stride; i += 8) {
    Lanes4 f0, f1, r0, r1;
    Load4(f + i, f0);
    Load4(f + i + 4, f1);
    for (std::size_t c = 0; c < 6; ++c) {
      Load4(rows + c * stride + i, r0);
      Load4(rows + c * stride + i + 4, r1);
      a[c][0] += f0 * r0;
      a[c][1] += f1 * r1;
    }
  }
  for (std::size_t c = 0; c < 6; ++c) {
    const Lanes4 s = a[c][0] + a[c][1];
    v[c] = (s[0] + s[1]) + (s[2] + s[3]);
  }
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

void ExpansionBasis::Features(const flowfield::StorePose& pose, double* f) const {
  double X[3], Y[3], Z[8], A[10];
  Powers((pose.p_cg_P_ft.x() - x_centre_ft) / x_scale_ft, x_terms, X);
  Powers((pose.p_cg_P_ft.y() - y_centre_ft) / y_scale_ft, y_terms, Y);
  const double s = pose.p_cg_P_ft.z() - z_origin_ft;
  double L = decay_length_ft;
  for (int k = 0; k < z_terms; ++k, L *= decay_ratio) Z[k] = 1.0 / (1.0 + (s / L) * (s / L));
  int n = 0;  // swept attitude axes
  const int na = AttitudeTerms(pose, attitude_swept, attitude_scale_rad, quadratic_attitude, A, &n);
  // The lateral products Y_j X_i once (at most 9), then one product a term.
  double YX[9];
  int nyx = 0;
  for (int j = 0; j < y_terms; ++j)
    for (int i = 0; i < x_terms; ++i) YX[nyx++] = Y[j] * X[i];
  int m = 0;
  for (int l = 0; l < na; ++l)
    for (int k = 0; k < z_terms; ++k) {
      const double az = A[l] * Z[k];
      for (int t = 0; t < nyx; ++t) f[m++] = az * YX[t];
    }
  const double z = pose.p_cg_P_ft.z();
  for (std::size_t b = 0; b < bump_centres_ft.size(); ++b) {
    const double t = (z - bump_centres_ft[b]) / bump_widths_ft[b];
    const double B = std::exp(-t * t);
    for (int u = 0; u < nyx; ++u) f[m++] = B * YX[u];
  }
  if (wave) {
    const double xi = (pose.p_cg_P_ft.x() - wave_x_ft - wave_slope * z) / wave_width_ft;
    const double W = 0.5 * (1.0 - std::tanh(xi));
    for (int l = 0; l <= n; ++l)  // the constant and the linear attitude terms
      for (int k = 0; k < z_terms; ++k)
        for (int j = 0; j < y_terms; ++j) f[m++] = W * A[l] * Z[k] * Y[j];
  }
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
  stride_ = (static_cast<std::size_t>(p) + 7) / 8 * 8;
  rows_.assign(6 * stride_, 0.0);
  for (int c = 0; c < 6; ++c)
    for (int i = 0; i < p; ++i) rows_[c * stride_ + static_cast<std::size_t>(i)] = parameters_[c][i];
}

flowfield::InterferenceSample ExpansionInterference::Evaluate(const flowfield::StorePose& pose,
                                                              double mach) const {
  alignas(32) std::array<double, kMaxFeatures> f;
  basis_.Features(pose, f.data());
  std::fill(f.begin() + basis_.NumFeatures(), f.begin() + static_cast<std::ptrdiff_t>(stride_), 0.0);
  double v[6];
  WeightedSums(f.data(), rows_.data(), stride_, v);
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
