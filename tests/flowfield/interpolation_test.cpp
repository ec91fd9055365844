// C1 tensor-product cubic Hermite interpolation (interpolation.hpp): exact at
// nodes, reproduces its space Q2 to round-off, converges at third order, and
// has continuous first derivatives across cell boundaries.
#include "storesep/flowfield/interpolation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "support/compare.hpp"

namespace storesep::flowfield {
namespace {

using storesep::testing::kRoundoff;
using Values = TensorTable::Values;

/// Strictly increasing non-uniform nodes on [a, b]: uniform plus a random
/// jitter of up to 30 % of the spacing (spacing ratios up to about 2).
std::vector<double> JitteredNodes(int n, double a, double b, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const double h = (b - a) / (n - 1);
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i) x[i] = a + h * i + ((i == 0 || i == n - 1) ? 0.0 : h * jitter(*rng));
  return x;
}

std::vector<double> Uniform(int n, double a, double b) {
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i) x[i] = a + (b - a) * i / (n - 1);
  return x;
}

/// A 3-D table of f sampled at the nodes, f's value in every slot of Values
/// (times 1..6 so the slots differ).
TensorTable Table3(const std::vector<double>& x, const std::vector<double>& y,
                   const std::vector<double>& z,
                   const std::function<double(double, double, double)>& f) {
  std::vector<Values> v;
  for (double a : x) {
    for (double b : y) {
      for (double c : z) {
        const double fv = f(a, b, c);
        v.push_back({fv, 2 * fv, 3 * fv, 4 * fv, 5 * fv, 6 * fv});
      }
    }
  }
  return TensorTable({HermiteAxis(x), HermiteAxis(y), HermiteAxis(z)}, std::move(v));
}

/// Least-squares slope of log2(error) against log2(1/h) over the last `n`
/// halvings: the measured order of convergence.
double FittedOrder(const std::vector<double>& errors, std::size_t n) {
  const std::size_t first = errors.size() - n;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t k = first; k < errors.size(); ++k) {
    const double x = static_cast<double>(k), y = -std::log2(errors[k]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double m = static_cast<double>(n);
  return (m * sxy - sx * sy) / (m * sxx - sx * sx);
}

double MaxError3(const TensorTable& t, const std::function<double(double, double, double)>& f,
                 double a, double b, int samples, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(a, b);
  double err = 0.0;
  for (int s = 0; s < samples; ++s) {
    const std::array<double, 3> p = {u(rng), u(rng), u(rng)};
    err = std::max(err, std::abs(t.Evaluate(p)[0] - f(p[0], p[1], p[2])));
  }
  return err;
}

TEST(InterpolationTest, ExactAtTheNodes) {
  std::mt19937_64 rng(1);
  const auto x = JitteredNodes(7, -2.0, 3.0, &rng), y = JitteredNodes(5, 0.0, 1.0, &rng),
             z = JitteredNodes(4, 10.0, 20.0, &rng);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Values> v(x.size() * y.size() * z.size());
  for (Values& e : v) {
    for (double& c : e) c = value(rng);
  }
  const TensorTable t({HermiteAxis(x), HermiteAxis(y), HermiteAxis(z)}, v);
  double err = 0.0;
  std::size_t k = 0;
  for (double a : x) {
    for (double b : y) {
      for (double c : z) {
        const Values got = t.Evaluate(std::array{a, b, c});
        for (int i = 0; i < 6; ++i) err = std::max(err, std::abs(got[i] - v[k][i]));
        ++k;
      }
    }
  }
  // Weights at a node are 1 and 0 up to the rounding of t = (x - x_i) / h.
  EXPECT_LE(err, kRoundoff);
}

// The interpolant's space: tensor-product polynomials of degree <= 2 in each
// variable (Q2), cross terms included, on a non-uniform grid.
TEST(InterpolationTest, ReproducesTensorProductQuadraticsToRoundoff) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> coef(-1.0, 1.0);
  std::array<double, 27> c{};
  for (double& e : c) e = coef(rng);
  auto q2 = [&](double a, double b, double d) {
    double s = 0.0;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        for (int k = 0; k < 3; ++k)
          s += c[9 * i + 3 * j + k] * std::pow(a, i) * std::pow(b, j) * std::pow(d, k);
      }
    }
    return s;
  };
  const auto x = JitteredNodes(6, -1.0, 1.0, &rng), y = JitteredNodes(5, -1.0, 1.0, &rng),
             z = JitteredNodes(4, -1.0, 1.0, &rng);
  const TensorTable t = Table3(x, y, z, q2);
  // |q2| <= 27 on the cube; 1e-13 is a few hundred ulps of that.
  EXPECT_LE(MaxError3(t, q2, -1.0, 1.0, 2000, 3), 1e-13);
  // And the space is no larger: a cubic is not reproduced (the slopes of a
  // cubic are only second-order accurate).
  auto cubic = [](double a, double, double) { return a * a * a; };
  EXPECT_GT(MaxError3(Table3(x, y, z, cubic), cubic, -1.0, 1.0, 2000, 3), 1e-4);
}

// Error against a smooth function as the grid is refined: third order.
TEST(InterpolationTest, ErrorFallsAtThirdOrder) {
  auto f = [](double a, double b, double c) {
    return std::sin(2.0 * a) * std::exp(0.5 * b) * std::cos(c);
  };
  std::vector<double> errors;
  for (int cells : {4, 8, 16, 32}) {
    const auto nodes = Uniform(cells + 1, 0.0, 2.0);
    errors.push_back(MaxError3(Table3(nodes, nodes, nodes, f), f, 0.0, 2.0, 4000, 4));
  }
  for (std::size_t k = 1; k < errors.size(); ++k) {
    std::printf("  3-D, h = 2/%d: max error %.3e, step order %.2f\n", 4 << k, errors[k],
                std::log2(errors[k - 1] / errors[k]));
  }
  // The maximum error jumps about between cells from one grid to the next, so
  // single steps scatter (2.8 to 3.2 here); the fitted slope over the last
  // three grids is the measured order.
  const double order = FittedOrder(errors, 3);
  std::printf("  3-D fitted order %.2f\n", order);
  RecordProperty("order", std::to_string(order));
  EXPECT_GT(order, 2.8);
  EXPECT_LT(order, 3.2);
}

TEST(InterpolationTest, ErrorFallsAtThirdOrderOnANonUniformGrid) {
  // Nodes x = g(xi) of a smooth map, refined by halving the xi spacing.
  auto g = [](double xi) { return xi + 0.3 * std::sin(xi); };
  auto f = [](double x) { return std::exp(std::sin(3.0 * x)); };
  std::vector<double> errors;
  for (int cells : {10, 20, 40, 80, 160}) {
    std::vector<double> x;
    for (double xi : Uniform(cells + 1, 0.0, 3.0)) x.push_back(g(xi));
    std::vector<Values> v;
    for (double a : x) v.push_back({f(a), 0, 0, 0, 0, 0});
    const TensorTable t({HermiteAxis(x)}, v);
    double err = 0.0;
    for (int s = 0; s <= 20000; ++s) {
      const double a = g(3.0 * s / 20000.0);
      err = std::max(err, std::abs(t.Evaluate(std::array{a})[0] - f(a)));
    }
    errors.push_back(err);
  }
  for (std::size_t k = 1; k < errors.size(); ++k) {
    std::printf("  1-D non-uniform, refinement %zu: max error %.3e, step order %.2f\n", k,
                errors[k], std::log2(errors[k - 1] / errors[k]));
  }
  const double order = FittedOrder(errors, 3);
  std::printf("  1-D non-uniform fitted order %.2f\n", order);
  RecordProperty("order", std::to_string(order));
  EXPECT_GT(order, 2.8);
  EXPECT_LT(order, 3.2);
}

/// max over interior nodes of |D+ - D-|, the one-sided difference quotients
/// of width delta on either side of the node.
double SlopeJump(const std::function<double(double)>& p, const std::vector<double>& nodes,
                 double delta) {
  double jump = 0.0;
  for (std::size_t i = 1; i + 1 < nodes.size(); ++i) {
    const double x = nodes[i];
    const double right = (p(x + delta) - p(x)) / delta;
    const double left = (p(x) - p(x - delta)) / delta;
    jump = std::max(jump, std::abs(right - left));
  }
  return jump;
}

TEST(InterpolationTest, FirstDerivativesAreContinuousAcrossCellBoundaries) {
  std::mt19937_64 rng(5);
  const auto x = JitteredNodes(12, 0.0, 11.0, &rng);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Values> v;
  std::vector<double> data;
  for (std::size_t i = 0; i < x.size(); ++i) {
    data.push_back(value(rng));  // rough data: jumps of O(1) between nodes
    v.push_back({data.back(), 0, 0, 0, 0, 0});
  }
  const TensorTable t({HermiteAxis(x)}, v);
  auto hermite = [&](double a) { return t.Evaluate(std::array{a})[0]; };
  auto linear = [&](double a) {  // the negative control: C0 only
    const std::size_t i = std::min<std::size_t>(
        std::upper_bound(x.begin(), x.end(), a) - x.begin() - 1, x.size() - 2);
    const double s = (a - x[i]) / (x[i + 1] - x[i]);
    return (1 - s) * data[i] + s * data[i + 1];
  };
  // For a C1 function with bounded second derivative the jump of the one-sided
  // quotients is O(delta): it falls tenfold with delta. The linear
  // interpolant's stays O(1).
  const double j1 = SlopeJump(hermite, x, 1e-4), j2 = SlopeJump(hermite, x, 1e-5);
  const double lin = SlopeJump(linear, x, 1e-5);
  std::printf("  slope jump at nodes: Hermite %.2e (delta 1e-4), %.2e (1e-5); linear %.2e\n", j1,
              j2, lin);
  EXPECT_LT(j2, 2e-3);
  EXPECT_LT(j2, 0.2 * j1);
  EXPECT_GT(lin, 0.1);
  // The analytic derivative weights agree with the one-sided quotients on
  // both sides of every node (the second derivative jumps there, so each
  // quotient is off by f'' delta / 2 <~ 50 * 1e-7 / 2).
  for (std::size_t i = 1; i + 1 < x.size(); ++i) {
    const double d = t.Derivative(std::array{x[i]}, 0)[0];
    EXPECT_NEAR(d, (hermite(x[i] + 1e-7) - hermite(x[i])) / 1e-7, 5e-6);
    EXPECT_NEAR(d, (hermite(x[i]) - hermite(x[i] - 1e-7)) / 1e-7, 5e-6);
  }
}

TEST(InterpolationTest, DerivativesAreContinuousAcrossCellFacesIn3D) {
  std::mt19937_64 rng(6);
  const auto x = JitteredNodes(6, 0.0, 5.0, &rng), y = JitteredNodes(5, 0.0, 4.0, &rng),
             z = JitteredNodes(5, 0.0, 4.0, &rng);
  std::uniform_real_distribution<double> value(-1.0, 1.0);
  std::vector<Values> v(x.size() * y.size() * z.size());
  for (Values& e : v) e[0] = value(rng);
  const TensorTable t({HermiteAxis(x), HermiteAxis(y), HermiteAxis(z)}, v);
  const std::array<const std::vector<double>*, 3> axes = {&x, &y, &z};
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    for (int trial = 0; trial < 20; ++trial) {
      // A random point, moved onto an interior face of `axis`.
      std::array<double, 3> p = {5.0 * u(rng), 4.0 * u(rng), 4.0 * u(rng)};
      const auto& nodes = *axes[axis];
      p[axis] = nodes[1 + trial % (nodes.size() - 2)];
      // Continuity of every partial derivative across the face.
      for (int along = 0; along < 3; ++along) {
        std::array<double, 3> a = p, b = p;
        a[axis] -= 1e-9;
        b[axis] += 1e-9;
        worst = std::max(worst, std::abs(t.Derivative(a, along)[0] - t.Derivative(b, along)[0]));
      }
    }
  }
  // Second derivatives are O(10) for this rough data: a jump of 1e-9 * 10 * 2.
  EXPECT_LT(worst, 1e-6);
}

TEST(InterpolationTest, OutsideTheAxisTheBoundaryValueIsHeldAndTheDistanceReported) {
  const TensorTable t({HermiteAxis({0.0, 1.0, 2.0})},
                      {{1, 0, 0, 0, 0, 0}, {3, 0, 0, 0, 0, 0}, {2, 0, 0, 0, 0, 0}});
  double d = 0.0;
  EXPECT_DOUBLE_EQ(t.Evaluate(std::array{3.5}, &d)[0], 2.0);
  EXPECT_DOUBLE_EQ(d, 1.5);
  EXPECT_DOUBLE_EQ(t.Evaluate(std::array{-0.25}, &d)[0], 1.0);
  EXPECT_DOUBLE_EQ(d, 0.25);
  t.Evaluate(std::array{1.5}, &d);
  EXPECT_EQ(d, 0.0);
}

TEST(InterpolationTest, TwoNodesAreLinearAndOneNodeConstant) {
  const TensorTable lin({HermiteAxis({1.0, 3.0})}, {{1, 0, 0, 0, 0, 0}, {5, 0, 0, 0, 0, 0}});
  EXPECT_NEAR(lin.Evaluate(std::array{2.5})[0], 4.0, kRoundoff);
  const TensorTable one({HermiteAxis({7.0})}, {{9, 0, 0, 0, 0, 0}});
  EXPECT_EQ(one.Evaluate(std::array{-100.0})[0], 9.0);
}

TEST(InterpolationTest, RefusesBadAxesAndSizes) {
  EXPECT_THROW(HermiteAxis({}), std::invalid_argument);
  EXPECT_THROW(HermiteAxis({0.0, 1.0, 1.0}), std::invalid_argument);
  EXPECT_THROW(HermiteAxis({0.0, NAN}), std::invalid_argument);
  EXPECT_THROW(TensorTable({HermiteAxis({0.0, 1.0})}, {{}}), std::invalid_argument);
}

TEST(InterpolationTest, SmoothFadeIsC1AndSpansZeroToOne) {
  EXPECT_EQ(SmoothFade(-1.0), 1.0);
  EXPECT_EQ(SmoothFade(0.0), 1.0);
  EXPECT_EQ(SmoothFade(1.0), 0.0);
  EXPECT_DOUBLE_EQ(SmoothFade(0.5), 0.5);
  // Zero slope at both ends.
  EXPECT_NEAR((SmoothFade(1e-6) - 1.0) / 1e-6, 0.0, 1e-5);
  EXPECT_NEAR(SmoothFade(1.0 - 1e-6) / 1e-6, 0.0, 1e-5);
}

}  // namespace
}  // namespace storesep::flowfield
