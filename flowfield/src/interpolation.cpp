#include "storesep/flowfield/interpolation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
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
  // Cell i: x_[i] <= x <= x_[i + 1].
  std::size_t i = static_cast<std::size_t>(std::upper_bound(x_.begin(), x_.end(), x) - x_.begin());
  i = i == 0 ? 0 : i - 1;
  if (i > n - 2) i = n - 2;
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

double HermiteAxis::Weights(double x, Stencil* s) const { return Fill<false>(x, s); }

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

void TensorTable::Accumulate(const HermiteAxis::Stencil* st, int d, double weight,
                             std::size_t offset, Values* out) const {
  const HermiteAxis::Stencil& s = st[d];
  const std::size_t stride = strides_[d];
  if (d + 1 == dims()) {
    for (int j = 0; j < s.count; ++j) {
      const double w = weight * s.w[j];
      if (w == 0.0) continue;
      const Values& v = values_[offset + static_cast<std::size_t>(s.first + j) * stride];
      for (int c = 0; c < 6; ++c) (*out)[c] += w * v[c];
    }
    return;
  }
  for (int j = 0; j < s.count; ++j) {
    const double w = weight * s.w[j];
    if (w == 0.0) continue;
    Accumulate(st, d + 1, w, offset + static_cast<std::size_t>(s.first + j) * stride, out);
  }
}

TensorTable::Values TensorTable::Evaluate(std::span<const double> x,
                                          double* distance_outside) const {
  Values out{};
  if (axes_.empty()) return values_.front();
  std::array<HermiteAxis::Stencil, kMaxDims> st;
  for (int d = 0; d < dims(); ++d) {
    const double dist = axes_[d].Weights(x[d], &st[d]);
    if (distance_outside) distance_outside[d] = dist;
  }
  Accumulate(st.data(), 0, 1.0, 0, &out);
  return out;
}

TensorTable::Values TensorTable::Derivative(std::span<const double> x, int axis) const {
  Values out{};
  if (axes_.empty()) return out;
  std::array<HermiteAxis::Stencil, kMaxDims> st;
  for (int d = 0; d < dims(); ++d) {
    if (d == axis) {
      axes_[d].WeightsAndSlopes(x[d], &st[d]);
      st[d].w = st[d].dw;
    } else {
      axes_[d].Weights(x[d], &st[d]);
    }
  }
  Accumulate(st.data(), 0, 1.0, 0, &out);
  return out;
}

double SmoothFade(double s) {
  if (s <= 0.0) return 1.0;
  if (s >= 1.0) return 0.0;
  return 1.0 - s * s * (3.0 - 2.0 * s);
}

}  // namespace storesep::flowfield
