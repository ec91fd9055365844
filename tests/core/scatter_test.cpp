// core/scatter.hpp: the cubic residual stencil against closed forms, the
// trimmed scale against normal draws of known sigma.
#include "storesep/core/scatter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace storesep::core {
namespace {

constexpr double kRoundoff = 64 * std::numeric_limits<double>::epsilon();

TEST(ScatterTest, TheCubicResidualOfEqualStepsIsTheFourthDifferenceOverSix) {
  const CubicResidualStencil s = MiddleFromCubic({0.0, 0.01, 0.02, 0.03, 0.04});
  const std::array<double, 5> delta4 = {1.0, -4.0, 6.0, -4.0, 1.0};
  for (std::size_t j = 0; j < 5; ++j) EXPECT_NEAR(s.w[j], delta4[j] / 6.0, kRoundoff);
  EXPECT_NEAR(s.scale, 6.0 / std::sqrt(70.0), kRoundoff);
}

TEST(ScatterTest, ACubicLeavesNoResidualAtUnequalSteps) {
  const std::array<double, 5> x = {0.0, 0.7, 1.1, 2.5, 2.6};
  const CubicResidualStencil s = MiddleFromCubic(x);
  double r = 0.0;
  for (std::size_t j = 0; j < 5; ++j) r += s.w[j] * (1.0 - 2.0 * x[j] + 0.5 * std::pow(x[j], 3));
  EXPECT_NEAR(r, 0.0, 1e-12);
  EXPECT_EQ(s.w[2], 1.0);
}

// 20,000 normal draws of sigma 0.3, one in a hundred replaced by a wild one
// (20 sigma: the untrimmed RMS would read 2.2 sigma). The trimmed scale
// drops them with the largest normal ones, keeping 0.909 of those instead of
// the 0.9 it corrects for: +1.8 % (closed form); its relative standard error
// at this n ~0.006; bound 4 %.
TEST(ScatterTest, TheTrimmedScaleReadsSigmaThroughAFewWildResiduals) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 0.3);
  std::vector<double> z;
  for (int i = 0; i < 20000; ++i) z.push_back(i % 100 == 0 ? 6.0 : normal(rng));
  EXPECT_NEAR(TrimmedScale(z), 0.3, 0.04 * 0.3);
  EXPECT_EQ(TrimmedScale({}), 0.0);
}

}  // namespace
}  // namespace storesep::core
