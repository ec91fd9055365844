// The fit on a realistic, sparse rig-like grid (issue 6; docs/fitting.md,
// "Basis selection"): the schedule of data/rig/grid_demo.toml (z 0.75-4 ft at
// 8 depths, x at 5 stations, pitch at 5, yaw at 3; y and roll not swept: 600
// points) with every pose scattered about its node as the virtual tunnel's
// sting deflections and positioning scatter leave it, sampled from the
// analytic wing/pylon field with the balance scatter of
// flowfield::ScatterSigma. The basis selection must keep the basis well below
// the points, cross-validate at the noise, and extrapolate below the grid
// towards the truth (which decays over ~2.5 ft) instead of away from it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "storesep/fitting/fit.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/interference.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {
namespace {

using flowfield::StorePose;

constexpr double kDeepestFt = 4.0;  // the grid's deepest station

struct SparseCase {
  std::shared_ptr<flowfield::AnalyticField> field;
  std::unique_ptr<flowfield::FinnedStoreFreeStream> free_stream;
  flowfield::GridSet grid;
  FitResult result;
};

/// The grid (built once; the fit is shared by the tests of this file).
const SparseCase& Sparse() {
  static const SparseCase c = [] {
    SparseCase s;
    const auto config = flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) +
                                                           "/flowfield/virtual_tunnel.toml");
    s.free_stream = std::make_unique<flowfield::FinnedStoreFreeStream>(config.free_stream);
    s.field = flowfield::MakeAnalyticField(config, "wing_pylon");
    // Pose scatter about the nodes, Gaussian: of the size the virtual
    // tunnel's grid of data/rig/grid_demo.toml shows (x +-0.03 ft, y and z
    // +-0.05 ft, yaw +-0.1 deg, pitch +-0.17 deg, roll +-0.36 deg at most).
    const std::array<double, 6> jitter = {0.01, 0.02, 0.015, 0.04, 0.06, 0.12};
    std::mt19937_64 rng(2024);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uint64_t seed = 100;
    for (double z : {0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, kDeepestFt})
      for (double x : {-1.5, -1.0, -0.5, 0.0, 0.5})
        for (double dtheta : {-6.0, -3.0, 0.0, 3.0, 6.0})
          for (double dpsi : {-3.0, 0.0, 3.0}) {
            const std::array<double, 6> node = {x, 0.0, z, dpsi, dtheta, 0.0};
            std::array<std::vector<double>, 6> one;
            for (int d = 0; d < 6; ++d) one[d] = {node[d] + jitter[d] * normal(rng)};
            flowfield::GridSet g =
                flowfield::SampleGrid(*s.free_stream, *s.field, config.conditions, one,
                                      flowfield::ScatterSigma{}, ++seed, "sparse rig-like grid");
            if (s.grid.points.empty()) s.grid.metadata = g.metadata;
            g.points.front().run = static_cast<std::int64_t>(s.grid.points.size() + 1);
            s.grid.points.push_back(g.points.front());
          }
    s.result = FitInterferenceModel(s.grid, *s.free_stream, FitOptions{});
    return s;
  }();
  return c;
}

std::array<double, 6> SigmaArray() {
  const flowfield::ScatterSigma s;
  return {s.CN, s.CY, s.CA, s.Cl, s.Cm, s.Cn};
}

// The basis follows the data: y and roll (scattered about one node) are not
// swept, and the parameters per coefficient stay well below the points (at
// most a fifth); CV error per coefficient at most 1.3 x the injected scatter
// (the bound) and the noise estimate within 20 % of it.
TEST(SparseGridTest, SelectionKeepsTheBasisSmallAndCrossValidatesAtTheNoise) {
  const SparseCase& s = Sparse();
  const FitResult& r = s.result;
  const ExpansionBasis& b = r.model->basis();
  std::printf("  %zu points, %d parameters per coefficient, lambda %.3g, fit %.2f s\n  %s\n",
              r.points, r.parameters_per_coefficient, r.regularisation, r.fit_seconds,
              r.selection.chosen.c_str());
  ASSERT_EQ(r.points, 600u);
  EXPECT_TRUE(r.selection.done);
  EXPECT_EQ(b.y_terms, 1);
  EXPECT_FALSE(b.attitude_swept[2]) << "roll scatter taken for a swept axis";
  EXPECT_LE(5 * r.parameters_per_coefficient, static_cast<int>(r.points));
  const auto sigma = SigmaArray();
  for (int c = 0; c < 6; ++c) {
    const auto& st = r.stats[c];
    std::printf("    %s: cv %.4f (%.2f x), noise %.4f (%.2f x)\n", core::kCoefficientNames[c],
                st.cv_rms, st.cv_rms / sigma[c], st.noise_sigma, st.noise_sigma / sigma[c]);
    EXPECT_LE(st.cv_rms, 1.3 * sigma[c]) << core::kCoefficientNames[c];
    EXPECT_NEAR(st.noise_sigma, sigma[c], 0.2 * sigma[c]) << core::kCoefficientNames[c];
  }
}

// Below the grid, at 1.5 x and 3 x its depth (z = 6 and 12 ft), over the x
// stations at zero attitude and at pitch +-6 deg, yaw +-3 deg, roll 5 deg
// (roll was not swept: the model is roll-independent there): per coefficient
// |model - truth| <= kFraction |truth| + kFloor sigma_c. kFraction 0.25 is
// the extrapolation bound; kFloor (half the injected scatter) admits
// the error of a model fitted to noisy data where the truth itself is below
// the noise (the 1/z^2 decay of the basis is not the field's). The model's
// interference also falls from z = 6 to 12 to 20 ft in every coefficient
// whose truth is above the floor at 6 ft (no growth below the grid).
TEST(SparseGridTest, ExtrapolationBelowTheGridFollowsTheTruth) {
  constexpr double kFraction = 0.25;
  constexpr double kFloor = 0.5;
  const SparseCase& s = Sparse();
  const auto sigma = SigmaArray();
  double worst = 0.0;
  for (double x : {-1.5, -0.5, 0.5})
    for (const std::array<double, 3>& att :
         {std::array<double, 3>{0, 0, 0}, {3, 6, 0}, {-3, -6, 5}}) {
      std::array<std::array<double, 6>, 3> m{}, t{};
      const double zs[3] = {1.5 * kDeepestFt, 3.0 * kDeepestFt, 5.0 * kDeepestFt};
      for (int k = 0; k < 3; ++k) {
        const StorePose pose = StorePose::FromGrid(x, 0.0, zs[k], att[0], att[1], att[2]);
        m[k] = s.result.model->Evaluate(pose, 0.95).coefficients.ToArray();
        t[k] = s.field->Interference(pose.p_cg_P_ft, pose.R_BP).ToArray();
      }
      for (int k = 0; k < 2; ++k)
        for (int c = 0; c < 6; ++c) {
          const double err = std::abs(m[k][c] - t[k][c]);
          const double bound = kFraction * std::abs(t[k][c]) + kFloor * sigma[c];
          worst = std::max(worst, err / bound);
          EXPECT_LE(err, bound) << core::kCoefficientNames[c] << " at x " << x << ", z " << zs[k]
                                << ", attitude " << att[0] << " " << att[1] << " " << att[2]
                                << ": model " << m[k][c] << ", truth " << t[k][c];
        }
      for (int c = 0; c < 6; ++c)
        if (std::abs(t[0][c]) > kFloor * sigma[c]) {
          EXPECT_LT(std::abs(m[1][c]), std::abs(m[0][c])) << core::kCoefficientNames[c];
          EXPECT_LT(std::abs(m[2][c]), std::abs(m[1][c])) << core::kCoefficientNames[c];
        }
    }
  std::printf("  worst extrapolation error / bound at 1.5 x and 3 x the depth: %.2f\n", worst);
}

}  // namespace
}  // namespace storesep::fitting
