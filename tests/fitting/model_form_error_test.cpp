// The model-form error (issue 15; docs/fitting.md, "Model-form error"):
// against an injected truth the fitted family cannot follow below its grid
// (a 1/z decay the model's 1/z^2 decays miss) and across an axis the grid did
// not sweep (roll), the true error of the model lies within two of its
// model-form sigmas, and the sigma grows with the distance from the data.
// Also: the formula by hand, the outlier rule (misfit kept, wild points
// flagged) and the error field's statistics.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "storesep/core/units.hpp"
#include "storesep/fitting/fit.hpp"
#include "storesep/fitting/model_form_error.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {
namespace {

using flowfield::StorePose;

/// A slowly decaying interference (1/z far below, as a line vortex's
/// velocity), linear in pitch and yaw, independent of x and y, with Gaussian
/// scatter sigma: CN = 0.2 a(z) (1 + 2 dtheta), CY = -0.1 a(z) (1 + 2 dpsi),
/// Cm = -0.08 a(z), Cn = 0.04 a(z), CA = Cl = 0, a(z) = 1 / (1 + z / 0.5).
core::Coefficients SlowDecay(double z, double dpsi_rad, double dtheta_rad) {
  const double a = 1.0 / (1.0 + z / 0.5);
  core::Coefficients c;
  c.CN = 0.2 * a * (1.0 + 2.0 * dtheta_rad);
  c.CY = -0.1 * a * (1.0 + 2.0 * dpsi_rad);
  c.Cm = -0.08 * a;
  c.Cn = 0.04 * a;
  return c;
}

flowfield::GridSet SlowDecayGrid(double sigma, std::uint64_t seed) {
  flowfield::GridSet g;
  g.metadata.content = flowfield::GridContent::kInterference;
  g.metadata.axis_system = flowfield::GridAxisSystem::kPylon;
  g.metadata.synthetic = true;
  g.metadata.mach = 0.95;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::int64_t run = 0;
  for (double x : {-1.0, 0.0, 1.0})
    for (double dtheta : {-6.0, 0.0, 6.0})
      for (double dpsi : {-4.0, 0.0, 4.0}) {
        ++run;
        std::int64_t ndx = 0;
        for (double z : {0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0}) {
          flowfield::GridPoint p;
          p.x_ft = x, p.z_ft = z, p.dpsi_deg = dpsi, p.dtheta_deg = dtheta;
          core::Coefficients c = SlowDecay(z, core::DegToRad(dpsi), core::DegToRad(dtheta));
          std::array<double, 6> v = c.ToArray();
          for (double& e : v) e += noise(rng);
          p.coefficients = core::Coefficients::FromArray(v);
          p.mach = 0.95, p.q_psf = 500.0, p.run = run, p.ndx = ++ndx;
          g.points.push_back(p);
        }
      }
  return g;
}

const FitResult& SlowDecayFit() {
  static const FitResult r = FitInterference(SlowDecayGrid(0.002, 7), FitOptions{});
  return r;
}

TEST(ModelFormErrorTest, SigmaFollowsItsFormulaByHand) {
  ModelFormError m;
  m.inside = {0.01, 0.0, 0.0, 0.0, 0.0, 0.0};
  m.growth[0] = {0.0, 0.0, 0.02, 0.0, 0.0, 0.001};
  m.cap[0] = {1.0, 1.0, 0.05, 1.0, 1.0, 1.0};
  m.resolution = {0.5, 0.5, 0.5, 1.0, 1.0, 1.0};
  m.correlation_length = {1, 1, 1, 10, 10, 10};
  m.support = {{0, 0, 0, 0, 0, 0}, {0, 0, 1, 0, 0, 0}};
  m.deep = {0.05, 0, 0, 0, 0, 0};
  m.z_deepest_ft = 1.0, m.z_reference_ft = -1.0;
  // Inside the cells: the inside error alone.
  EXPECT_DOUBLE_EQ(m.Sigma({0, 0, 1.4, 0, 0, 0}).CN, 0.01);
  // 1 ft below the deeper support point's cell: 0.02 x 1, in quadrature;
  // 2 ft below, 0.04 would exceed the cap 0.05 x 2 / 4.5.
  EXPECT_NEAR(m.Sigma({0, 0, 2.5, 0, 0, 0}).CN, std::hypot(0.01, 0.02), 1e-15);
  EXPECT_NEAR(m.Sigma({0, 0, 3.5, 0, 0, 0}).CN, std::hypot(0.01, 0.05 * 2.0 / 4.5), 1e-15);
  // Capped at 0.05 x 2 / (z + 1) below the deepest station (1/r), and roll
  // adds in quadrature (11 deg: 10 beyond the cell).
  const double cap = 0.05 * 2.0 / 11.0;
  EXPECT_NEAR(m.Sigma({0, 0, 10.0, 0, 0, 11.0}).CN, std::sqrt(1e-4 + cap * cap + 1e-4), 1e-15);
  EXPECT_DOUBLE_EQ(m.Sigma({0, 0, 10.0, 0, 0, 0}).CY, 0.0);
}

// Below the grid (z = 4 ft) the fitted 1/z^2 decays fall faster than the
// truth's 1/z: the true error is up to the noise's size at 2-4x the depth.
// The model-form sigma must hold it within 2 sigma (a 95 % statement), be
// larger there than inside the grid and stay within 25x of it (its 1/r cap).
TEST(ModelFormErrorTest, HoldsTheTrueErrorBelowTheGrid) {
  const FitResult& r = SlowDecayFit();
  ASSERT_FALSE(r.model_form.empty());
  EXPECT_EQ(r.model_form.source[2], GrowthSource::kHeldOutBlocks);
  double inside = 0.0;
  std::printf("  z ft   CN error / sigma   CY   Cm   Cn\n");
  for (double z : {2.25, 6.0, 8.0, 12.0, 16.0}) {
    const StorePose pose = StorePose::FromGrid(0.0, 0.0, z, 0.0, 0.0, 0.0);
    const core::Coefficients model = r.model->Evaluate(pose, 0.95).coefficients;
    const std::array<double, 6> truth = SlowDecay(z, 0.0, 0.0).ToArray();
    const std::array<double, 6> m = model.ToArray();
    const std::array<double, 6> s = r.model_form.Sigma(PoseVectorOf(pose)).ToArray();
    std::printf("  %5.2f", z);
    for (int c : {0, 1, 4, 5}) {
      const double err = std::abs(m[c] - truth[c]);
      std::printf("   %.4f / %.4f", err, s[c]);
      EXPECT_LE(err, 2.0 * s[c] + 0.002) << core::kCoefficientNames[c] << " at z = " << z;
    }
    std::printf("\n");
    if (z > 4.0) {
      // Beyond the grid: larger than inside, and conservative: measured 3-20x
      // the true error here (held-out blocks extrapolate from a smaller grid
      // than the model's); asserted at most 25x.
      EXPECT_GE(s[0], 3.0 * inside) << z;
      EXPECT_LE(s[0], 25.0 * std::abs(m[0] - truth[0]) + 0.002) << z;
    } else {
      // Inside the grid: within a few noise sigmas.
      inside = s[0];
      EXPECT_LE(s[0], 3.0 * 0.002) << z;
    }
  }
}

// The grid held no roll: the fitted model does not depend on it, the true
// wing/pylon interference does (its flow angles rotate with the store). The
// rotation bound must hold that error.
TEST(ModelFormErrorTest, RotationBoundHoldsAnUnsweptRoll) {
  const auto config = flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) +
                                                         "/flowfield/virtual_tunnel.toml");
  const auto field = flowfield::MakeAnalyticField(config, "wing_pylon");
  flowfield::GridSet g;
  g.metadata.content = flowfield::GridContent::kInterference;
  g.metadata.synthetic = true;
  g.metadata.mach = 0.95;
  for (double x : {-1.0, 0.0, 1.0})
    for (double z : {0.5, 1.0, 1.5, 2.0, 3.0, 4.0})
      for (double dtheta : {-6.0, 0.0, 6.0})
        for (double dpsi : {-4.0, 0.0, 4.0}) {
          flowfield::GridPoint p;
          p.x_ft = x, p.z_ft = z, p.dpsi_deg = dpsi, p.dtheta_deg = dtheta, p.mach = 0.95;
          const StorePose pose = StorePose::FromGrid(x, 0.0, z, dpsi, dtheta, 0.0);
          p.coefficients = field->Interference(pose.p_cg_P_ft, pose.R_BP);
          g.points.push_back(p);
        }
  const FitResult r = FitInterference(g, FitOptions{});
  ASSERT_FALSE(r.model_form.empty());
  EXPECT_EQ(r.model_form.source[5], GrowthSource::kRotationBound);
  for (double phi : {5.0, 10.0, 20.0}) {
    const StorePose pose = StorePose::FromGrid(0.0, 0.0, 1.0, 0.0, 0.0, phi);
    const auto m = r.model->Evaluate(pose, 0.95).coefficients.ToArray();
    const auto t = field->Interference(pose.p_cg_P_ft, pose.R_BP).ToArray();
    const auto s = r.model_form.Sigma(PoseVectorOf(pose)).ToArray();
    for (int c = 0; c < 6; ++c)
      EXPECT_LE(std::abs(m[c] - t[c]), 2.0 * s[c] + 1e-4)
          << core::kCoefficientNames[c] << " at roll " << phi;
  }
}

// A noise-free grid the family cannot follow exactly: no point is flagged as
// an outlier (the misfit is the family's, shared by neighbours); corrupted
// rows are still flagged.
TEST(ModelFormErrorTest, OutliersStandOutFromTheirNeighboursMisfit) {
  flowfield::GridSet g = SlowDecayGrid(1e-5, 3);
  const FitResult clean = FitInterference(g, FitOptions{});
  EXPECT_TRUE(clean.outliers.empty()) << clean.outliers.size() << " flagged";
  std::vector<std::size_t> corrupted;
  for (std::size_t i = 5; i < g.points.size(); i += 37) {
    g.points[i].coefficients.CN += 0.05;
    corrupted.push_back(i + 1);
  }
  const FitResult dirty = FitInterference(g, FitOptions{});
  std::size_t found = 0;
  for (const Outlier& o : dirty.outliers)
    if (o.coefficient == 0 &&
        std::find(corrupted.begin(), corrupted.end(), o.row) != corrupted.end())
      ++found;
  EXPECT_EQ(found, corrupted.size());
}

// The error field: unit variance over draws, correlated along a short step,
// nearly independent a few correlation lengths away.
TEST(ModelFormErrorTest, ErrorFieldHasUnitVarianceAndItsCorrelation) {
  ModelFormError m;
  m.inside.fill(1.0);
  m.resolution.fill(0.0);
  m.correlation_length = {1.0, 1.0, 1.0, 10.0, 10.0, 10.0};
  m.support = {{0, 0, 0, 0, 0, 0}};
  m.z_deepest_ft = 0.0, m.z_reference_ft = -1.0;
  const PoseVector a = {0, 0, 0, 0, 0, 0}, b = {0, 0, 0.1, 0, 0, 0}, far = {0, 0, 4.0, 0, 0, 0};
  double saa = 0, sab = 0, sbb = 0, saf = 0;
  constexpr int kDraws = 4000;
  for (int k = 0; k < kDraws; ++k) {
    const ModelFormErrorField f(m, 1000 + k);
    const double ea = f.At(a).CN, eb = f.At(b).CN, ef = f.At(far).CN;
    saa += ea * ea, sab += ea * eb, sbb += eb * eb, saf += ea * ef;
  }
  EXPECT_NEAR(saa / kDraws, 1.0, 0.08);
  // exp(-0.1^2 / 2) = 0.995; exp(-16 / 2) = 3e-4.
  EXPECT_NEAR(sab / std::sqrt(saa * sbb), 0.995, 0.01);
  EXPECT_NEAR(saf / kDraws, 0.0, 0.08);
}

}  // namespace
}  // namespace storesep::fitting
