#pragma once
// Scatter of readings on a smooth history (issue 15 point 5): the residual
// of a reading from the cubic through two neighbours on each side, and a
// trimmed scale of such residuals. Used by fitting::ReadingScatter (the
// captive readings along time); docs/extension.md, "Uncertainty band".
#include <array>
#include <vector>

namespace storesep::core {

/// The residual of the middle of five readings y_0 .. y_4 at increasing
/// abscissae x_0 .. x_4 from the cubic through the other four, as weights:
/// r = sum_j w_j y_j with w_2 = 1 and w_j = -L_j(x_2) (L_j the Lagrange
/// basis of x_0, x_1, x_3, x_4); for independent readings of scatter sigma
/// var r = sigma^2 sum_j w_j^2, so `scale` = 1 / sqrt(sum w_j^2) makes
/// scale * r an N(0, sigma^2) draw. A cubic leaves r = 0; a smooth history
/// leaves its fourth derivative (equal steps h: r = delta^4 y / 6, about
/// h^4 y'''' / 6). Requires x strictly increasing.
struct CubicResidualStencil {
  std::array<double, 5> w{};
  double scale = 0.0;
};
CubicResidualStencil MiddleFromCubic(const std::array<double, 5>& x);

/// Fraction of the smallest squared residuals TrimmedScale keeps.
inline constexpr double kTrimmedScaleKept = 0.9;

/// The standard deviation of normal residuals z from the smallest
/// m = ceil(0.9 n) of their squares: sigma^2 = mean(kept z^2) / c with
/// c = 1 - 2 a phi(a) / p, p = m / n, a = Phi^-1((1 + p) / 2) (the
/// expectation of a normal z^2 given |z| < a): robust to a tenth of wild
/// residuals, about twice as efficient as the median absolute deviation.
/// Zero for no residuals.
double TrimmedScale(std::vector<double> z);

}  // namespace storesep::core
