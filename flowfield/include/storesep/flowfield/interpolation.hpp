#pragma once
// C1 tensor-product interpolation on rectilinear (possibly non-uniform) grids,
// used by the free-stream tables and the tabulated interference model.
//
// Scheme (docs/flowfield.md, "Interpolation"): along each axis, piecewise cubic
// Hermite interpolation whose node slopes are three-point finite differences of
// the node values: the central non-uniform formula at interior nodes, the
// one-sided second-order formula at the two end nodes (Catmull-Rom generalised
// to non-uniform spacing; not monotone-limited, so steep data can overshoot by
// a little, as with any cubic). Slopes are shared by the two cells meeting at a
// node, so the interpolant is C1 everywhere in the grid; it is linear in the
// node values (a fixed 4-node stencil per axis), so the N-D interpolant is the
// tensor product of the 1-D ones, exact at the nodes, reproduces every
// function in the tensor-product space Q2 (degree <= 2 in each variable
// separately) to round-off, and converges at third order (error O(h^3)) for
// smooth functions. Axes with 2 nodes are linear (slopes equal the chord) and
// axes with 1 node constant.
#include <array>
#include <cstddef>
#include <span>
#include <vector>

namespace storesep::flowfield {

/// One axis of a table: strictly increasing node coordinates.
class HermiteAxis {
 public:
  /// Throws std::invalid_argument if `nodes` is empty, not finite or not strictly increasing.
  explicit HermiteAxis(std::vector<double> nodes);

  /// The interpolation weights at one coordinate: value = sum_j w[j] f[first + j],
  /// derivative = sum_j dw[j] f[first + j], j < count (count <= 4).
  struct Stencil {
    int first = 0;
    int count = 0;
    std::array<double, 4> w{};
    std::array<double, 4> dw{};
  };

  /// Weights at x clamped into [front(), back()] (the boundary value is held
  /// outside), dw left zero, zero weights at either end left out. Returns the distance of x outside the axis (0
  /// inside). Does not allocate.
  double Weights(double x, Stencil* stencil) const;
  /// Weights and their derivatives dw (outside the axis: the one-sided
  /// derivative at the boundary). Returns as Weights.
  double WeightsAndSlopes(double x, Stencil* stencil) const;

  std::size_t size() const { return x_.size(); }
  const std::vector<double>& nodes() const { return x_; }
  double front() const { return x_.front(); }
  double back() const { return x_.back(); }

 private:
  template <bool kSlopes>
  double Fill(double x, Stencil* stencil) const;
  /// The cell i of x in [front(), back()]: the last node at or below x, at
  /// most size() - 2 (size() >= 2).
  std::size_t Cell(double x) const;

  std::vector<double> x_;
  /// Spacings within a factor 1.5 of one another: Cell starts from the
  /// spacing (1 / mean spacing in cells_per_unit_) instead of a search.
  bool near_uniform_ = false;
  double cells_per_unit_ = 0.0;
  /// Node slope d_i = sum_k slope_[i][k] f[slope_first_[i] + k], k < 3.
  std::vector<std::array<double, 3>> slope_;
  std::vector<int> slope_first_;
};

/// A tensor-product table of six values per node (the six coefficients).
class TensorTable {
 public:
  static constexpr int kMaxDims = 6;
  using Values = std::array<double, 6>;

  TensorTable() = default;
  /// `values` holds one entry per node in row-major order (the last axis
  /// varies fastest). Throws std::invalid_argument if sizes disagree or there
  /// are more than kMaxDims axes. Zero axes make a constant table (one value).
  TensorTable(std::vector<HermiteAxis> axes, std::vector<Values> values);

  int dims() const { return static_cast<int>(axes_.size()); }
  const std::vector<HermiteAxis>& axes() const { return axes_; }
  const std::vector<Values>& values() const { return values_; }

  /// Interpolated values at x[0..dims()-1], each coordinate clamped into its
  /// axis. If `distance_outside` is not null it receives, per axis, how far x
  /// lies outside that axis (0 inside). Does not allocate.
  Values Evaluate(std::span<const double> x, double* distance_outside = nullptr) const;

  /// Partial derivative along axis `axis` of the interpolant (at the clamped point).
  Values Derivative(std::span<const double> x, int axis) const;

 private:
  /// The tensor-product sum over the stencils of every axis (1 or more).
  Values Accumulate(const HermiteAxis::Stencil* stencils) const;

  std::vector<HermiteAxis> axes_;
  std::vector<Values> values_;
  std::array<std::size_t, kMaxDims> strides_{};
};

/// Smooth fade from 1 at s <= 0 to 0 at s >= 1: 1 - 3 s^2 + 2 s^3 (C1; zero
/// slope at both ends).
double SmoothFade(double s);

}  // namespace storesep::flowfield
