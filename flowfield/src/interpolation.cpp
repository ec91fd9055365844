#include "storesep/flowfield/interpolation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace storesep::flowfield {

HermiteAxis::HermiteAxis(std::vector<double> nodes) : x_(std::move(nodes)) {
  if (x_.empty()) throw std::invalid_argument("interpolation axis: no nodes");
  for (std::size_t i = 0; i < x_.size(); ++i) {
    if (!std::isfinite(x_[i])) {
      throw std::invalid_argument(fmt::format("interpolation axis: node {} is not finite", i));
    }
    if (i > 0 && !(x_[i] > x_[i - 1])) {
      throw std::invalid_argument(
          fmt::format("interpolation axis: nodes must increase strictly (node {} = {} after {})", i,
                      x_[i], x_[i - 1]));
    }
  }
  const std::size_t n = x_.size();
  if (n >= 2) {
    double h_min = x_[1] - x_[0], h_max = h_min;
    for (std::size_t i = 2; i < n; ++i) {
      h_min = std::min(h_min, x_[i] - x_[i - 1]);
      h_max = std::max(h_max, x_[i] - x_[i - 1]);
    }
    near_uniform_ = h_max <= 1.5 * h_min;
    cells_per_unit_ = static_cast<double>(n - 1) / (x_.back() - x_.front());
  }
  slope_.assign(n, {0.0, 0.0, 0.0});
  slope_first_.assign(n, 0);
  if (n == 2) {
    // Linear: both slopes are the chord.
    const double h = x_[1] - x_[0];
    slope_[0] = {-1.0 / h, 1.0 / h, 0.0};
    slope_[1] = slope_[0];
  } else if (n >= 3) {
    for (std::size_t i = 0; i < n; ++i) {
      if (i == 0) {
        // One-sided three-point, second order (exact for quadratics).
        const double h1 = x_[1] - x_[0], h2 = x_[2] - x_[1];
        slope_[i] = {-(2.0 * h1 + h2) / (h1 * (h1 + h2)), (h1 + h2) / (h1 * h2),
                     -h1 / (h2 * (h1 + h2))};
        slope_first_[i] = 0;
      } else if (i == n - 1) {
        const double h1 = x_[n - 1] - x_[n - 2], h2 = x_[n - 2] - x_[n - 3];
        // Coefficients of f[n-3], f[n-2], f[n-1].
        slope_[i] = {h1 / (h2 * (h1 + h2)), -(h1 + h2) / (h1 * h2),
                     (2.0 * h1 + h2) / (h1 * (h1 + h2))};
        slope_first_[i] = static_cast<int>(n) - 3;
      } else {
        // Central three-point on a non-uniform grid (exact for quadratics).
        const double hm = x_[i] - x_[i - 1], hp = x_[i + 1] - x_[i];
        slope_[i] = {-hp / (hm * (hm + hp)), (hp - hm) / (hm * hp), hm / (hp * (hm + hp))};
        slope_first_[i] = static_cast<int>(i) - 1;
      }
    }
  }
}

std::size_t HermiteAxis::Cell(double x) const {
  const std::size_t n = x_.size();
  if (!near_uniform_) {
    const std::size_t i =
        static_cast<std::size_t>(std::upper_bound(x_.begin(), x_.end(), x) - x_.begin());
    return std::min(i == 0 ? 0 : i - 1, n - 2);
  }
  // On a near-uniform axis the cell from the spacing is at most a cell or
  // two off; walking from it finds the one the search would.
  std::size_t i = std::min(static_cast<std::size_t>((x - x_.front()) * cells_per_unit_), n - 2);
  while (i > 0 && x_[i] > x) --i;
  while (i < n - 2 && x_[i + 1] <= x) ++i;
  return i;
}

template <bool kSlopes>
double HermiteAxis::Fill(double x, Stencil* s) const {
  const std::size_t n = x_.size();
  double distance = 0.0;
  if (x < x_.front()) {
    distance = x_.front() - x;
    x = x_.front();
  } else if (x > x_.back()) {
    distance = x - x_.back();
    x = x_.back();
  } else if (std::isnan(x)) {
    distance = std::numeric_limits<double>::infinity();
    x = x_.front();
  }
  if (n == 1) {
    s->first = 0;
    s->count = 1;
    s->w = {1.0, 0.0, 0.0, 0.0};
    s->dw = {0.0, 0.0, 0.0, 0.0};
    return distance;
  }
  const std::size_t i = Cell(x);
  const double h = x_[i + 1] - x_[i];
  const double t = (x - x_[i]) / h;
  const double t2 = t * t, t3 = t2 * t;
  // Cubic Hermite basis and its derivatives with respect to t (these only
  // for the slopes: a value needs none, and values are most calls).
  const double h00 = 2.0 * t3 - 3.0 * t2 + 1.0, h10 = t3 - 2.0 * t2 + t;
  const double h01 = -2.0 * t3 + 3.0 * t2, h11 = t3 - t2;
  double d00 = 0.0, d10 = 0.0, d01 = 0.0, d11 = 0.0;
  if constexpr (kSlopes) {
    d00 = 6.0 * t2 - 6.0 * t, d10 = 3.0 * t2 - 4.0 * t + 1.0;
    d01 = -6.0 * t2 + 6.0 * t, d11 = 3.0 * t2 - 2.0 * t;
  }

  const int first = std::clamp(static_cast<int>(i) - 1, 0, std::max(0, static_cast<int>(n) - 4));
  s->first = first;
  s->count = std::min<int>(4, static_cast<int>(n));
  s->w = {0.0, 0.0, 0.0, 0.0};
  s->dw = {0.0, 0.0, 0.0, 0.0};
  auto add = [&](int node, double w, double dw) {
    s->w[node - first] += w;
    if constexpr (kSlopes) s->dw[node - first] += dw;
  };
  add(static_cast<int>(i), h00, d00 / h);
  add(static_cast<int>(i) + 1, h01, d01 / h);
  // p = ... + h10 h d_i + h11 h d_{i+1}; dp/dx = ... + d10 d_i + d11 d_{i+1}.
  for (int k = 0; k < 3; ++k) {
    const std::size_t a = i, b = i + 1;
    if (n == 2 && k == 2) break;
    add(slope_first_[a] + k, h10 * h * slope_[a][k], d10 * slope_[a][k]);
    add(slope_first_[b] + k, h11 * h * slope_[b][k], d11 * slope_[b][k]);
  }
  return distance;
}

double HermiteAxis::Weights(double x, Stencil* s) const {
  const double distance = Fill<false>(x, s);
  // At a node only its own weight is not zero: the zeros at the stencil's
  // ends are dropped, so that a table's sums do not visit them.
  while (s->count > 1 && s->w[s->count - 1] == 0.0) --s->count;
  int lead = 0;
  while (lead + 1 < s->count && s->w[lead] == 0.0) ++lead;
  if (lead > 0) {
    for (int j = 0; j + lead < s->count; ++j) s->w[j] = s->w[j + lead];
    s->first += lead;
    s->count -= lead;
  }
  return distance;
}

double HermiteAxis::WeightsAndSlopes(double x, Stencil* s) const { return Fill<true>(x, s); }

TensorTable::TensorTable(std::vector<HermiteAxis> axes, std::vector<Values> values)
    : axes_(std::move(axes)), values_(std::move(values)) {
  if (axes_.size() > static_cast<std::size_t>(kMaxDims)) {
    throw std::invalid_argument(
        fmt::format("interpolation table: {} axes, at most {}", axes_.size(), kMaxDims));
  }
  std::size_t total = 1;
  for (std::size_t d = axes_.size(); d-- > 0;) {
    strides_[d] = total;
    total *= axes_[d].size();
  }
  if (values_.size() != total) {
    throw std::invalid_argument(
        fmt::format("interpolation table: {} values for {} nodes", values_.size(), total));
  }
}

namespace {

// Six sums as three lane pairs (GCC/Clang vector extension: SSE2 on any
// x86-64, no fused multiply-add, so each lane rounds as scalar code does).
typedef double Pair __attribute__((vector_size(16)));
struct Sums {
  Pair p[3] = {};
};

inline void AddScaled(double w, const TensorTable::Values& v, Sums* sums) {
  for (int k = 0; k < 3; ++k) {
    Pair x;
    std::memcpy(&x, v.data() + 2 * k, sizeof x);
    sums->p[k] += w * x;
  }
}

// Sum over the stencils of axes D.. of weight * prod_d w_d[j_d] * v[node]:
// the depth is a template parameter so that the nest compiles to straight
// loops (a run-time recursion cost 3x the arithmetic, the free-stream table
// being a third of a fitted-model trajectory's cost). The weights multiply
// in axis order and the sums run in row-major node order, as the recursion
// did: the same values to the bit.
template <int D, int kDims>
inline void AccumulateFrom(const HermiteAxis::Stencil* st, const std::size_t* strides,
                           const TensorTable::Values* values, double weight, std::size_t offset,
                           Sums* sums) {
  const HermiteAxis::Stencil& s = st[D];
  for (int j = 0; j < s.count; ++j) {
    const double w = weight * s.w[j];
    if (w == 0.0) continue;  // a node's zero weight: its values (even NaN) play no part
    const std::size_t at = offset + static_cast<std::size_t>(s.first + j) * strides[D];
    if constexpr (D + 1 == kDims) {
      AddScaled(w, values[at], sums);
    } else {
      AccumulateFrom<D + 1, kDims>(st, strides, values, w, at, sums);
    }
  }
}

template <int kDims>
TensorTable::Values AccumulateAll(const HermiteAxis::Stencil* st, const std::size_t* strides,
                                  const TensorTable::Values* values) {
  Sums sums;
  AccumulateFrom<0, kDims>(st, strides, values, 1.0, 0, &sums);
  TensorTable::Values out;
  std::memcpy(out.data(), sums.p, sizeof sums.p);
  return out;
}

}  // namespace

TensorTable::Values TensorTable::Accumulate(const HermiteAxis::Stencil* st) const {
  static_assert(kMaxDims == 6, "one instantiation per number of axes");
  const Values* v = values_.data();
  switch (dims()) {
    case 1: return AccumulateAll<1>(st, strides_.data(), v);
    case 2: return AccumulateAll<2>(st, strides_.data(), v);
    case 3: return AccumulateAll<3>(st, strides_.data(), v);
    case 4: return AccumulateAll<4>(st, strides_.data(), v);
    case 5: return AccumulateAll<5>(st, strides_.data(), v);
    case 6: return AccumulateAll<6>(st, strides_.data(), v);
  }
  assert(false && "a table has 1 to kMaxDims axes here");
  return {};
}

TensorTable::Values TensorTable::Evaluate(std::span<const double> x,
                                          double* distance_outside) const {
  if (axes_.empty()) return values_.front();
  std::array<HermiteAxis::Stencil, kMaxDims> st;
  for (int d = 0; d < dims(); ++d) {
    const double dist = axes_[d].Weights(x[d], &st[d]);
    if (distance_outside) distance_outside[d] = dist;
  }
  return Accumulate(st.data());
}

TensorTable::Values TensorTable::Derivative(std::span<const double> x, int axis) const {
  if (axes_.empty()) return Values{};
  std::array<HermiteAxis::Stencil, kMaxDims> st;
  for (int d = 0; d < dims(); ++d) {
    if (d == axis) {
      axes_[d].WeightsAndSlopes(x[d], &st[d]);
      st[d].w = st[d].dw;
    } else {
      axes_[d].Weights(x[d], &st[d]);
    }
  }
  return Accumulate(st.data());
}

double SmoothFade(double s) {
  if (s <= 0.0) return 1.0;
  if (s >= 1.0) return 0.0;
  return 1.0 - s * s * (3.0 - 2.0 * s);
}

}  // namespace storesep::flowfield
