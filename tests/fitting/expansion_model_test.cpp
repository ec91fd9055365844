// ExpansionInterference::Evaluate forms the six coefficients from one pass
// over the basis values, the parameters laid out a row per coefficient and
// padded to whole groups of lanes (issue 16). Checked here against the plain
// sum f . theta_c of ExpansionBasis::Features, the form the fit solves for.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "storesep/fitting/expansion_model.hpp"

namespace storesep::fitting {
namespace {

ExpansionBasis BasisWith(int x_terms, int y_terms, int z_terms, std::array<bool, 3> swept,
                         int bumps, bool wave) {
  ExpansionBasis b;
  b.x_terms = x_terms;
  b.y_terms = y_terms;
  b.z_terms = z_terms;
  b.attitude_swept = swept;
  b.attitude_scale_rad = {0.1, 0.12, 0.3};
  b.x_centre_ft = 0.2;
  b.x_scale_ft = 1.5;
  b.y_scale_ft = 0.8;
  for (int i = 0; i < bumps; ++i) {
    b.bump_centres_ft.push_back(0.5 + 0.4 * i);
    b.bump_widths_ft.push_back(0.3);
  }
  b.wave = wave;
  b.wave_x_ft = 0.1;
  b.wave_slope = 0.4;
  b.wave_width_ft = 0.6;
  return b;
}

TEST(ExpansionModel, EvaluateEqualsTheFeatureSumOnEveryBasisShape) {
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const std::vector<ExpansionBasis> bases = {
      BasisWith(1, 1, 1, {false, false, false}, 0, false),  // p = 1
      BasisWith(2, 3, 4, {true, true, true}, 5, true),      // p a multiple of neither 4 nor 8
      BasisWith(3, 3, 8, {true, true, false}, 16, true),    // the largest lateral block
      BasisWith(1, 2, 3, {false, true, false}, 1, false)};
  for (const ExpansionBasis& basis : bases) {
    const int p = basis.NumFeatures();
    std::array<Eigen::VectorXd, 6> theta;
    for (auto& t : theta) t = Eigen::VectorXd::NullaryExpr(p, [&] { return u(rng); });
    const ExpansionInterference model(basis, theta, {}, PoseBox{}, 0.95, {});
    for (int k = 0; k < 20; ++k) {
      const auto pose = flowfield::StorePose::FromGrid(u(rng), u(rng), 1.0 + u(rng), 10 * u(rng),
                                                       10 * u(rng), 30 * u(rng));
      std::vector<double> f(p);
      basis.Features(pose, f.data());
      const core::Coefficients got = model.Evaluate(pose, 0.95).coefficients;
      for (int c = 0; c < 6; ++c) {
        double sum = 0.0, magnitude = 0.0;
        for (int i = 0; i < p; ++i) {
          sum += f[i] * theta[c][i];
          magnitude += std::abs(f[i] * theta[c][i]);
        }
        // Summation order differs: each sum is within (p - 1) eps of the sum
        // of magnitudes of the exact one (the standard bound), so both within
        // twice that of each other.
        const double bound = 2.0 * p * std::numeric_limits<double>::epsilon() * magnitude;
        EXPECT_NEAR(got.ToArray()[c], sum, bound)
            << "p = " << p << ", coefficient " << c;
      }
    }
  }
}

}  // namespace
}  // namespace storesep::fitting
