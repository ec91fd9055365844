// The closed-form ridge cross-validation of the basis selection
// (internal/ridge_cv.hpp): a cut basis is exactly a column subset of the
// largest one, and the fold-Gram downdate gives the CV error of explicit
// refits on each fold's training rows; Stations clusters scattered poses.
#include "storesep/fitting/internal/ridge_cv.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

namespace storesep::fitting::internal {
namespace {

ExpansionBasis Largest() {
  ExpansionBasis b;
  b.x_terms = 3, b.y_terms = 2, b.z_terms = 4;
  b.x_scale_ft = 1.0, b.y_scale_ft = 0.5;
  b.z_origin_ft = -0.5, b.decay_length_ft = 0.5;
  b.attitude_swept = {true, true, false};
  b.attitude_scale_rad = {0.05, 0.1, 1.0};
  b.quadratic_attitude = true;
  b.bump_centres_ft = {0.0, 0.5, 1.0};
  b.bump_widths_ft = {0.5, 0.5, 0.5};
  return b;
}

// Round-off of a copied double: none (the same arithmetic).
// With and without the oblique wave.
TEST(RidgeCvTest, ACutBasisIsAColumnSubsetOfTheLargest) {
  for (bool wave : {false, true}) {
    ExpansionBasis big = Largest();
    big.wave = wave;
    big.wave_x_ft = 0.4, big.wave_slope = -0.6, big.wave_width_ft = 0.3;
    std::vector<double> fb(big.NumFeatures());
    const auto pose = flowfield::StorePose::FromGrid(0.3, -0.2, 0.8, 2.0, -4.0, 1.0);
    big.Features(pose, fb.data());
    for (int att = 0; att <= 2; ++att)
      for (bool bumps : {false, true}) {
        const BasisSize size{2, 1, 3, att, bumps};
        const ExpansionBasis cut = CutBasis(big, size, 5);
        const std::vector<int> cols = ColumnsOf(big, size, 5);
        ASSERT_EQ(cut.wave, wave);
        ASSERT_EQ(static_cast<int>(cols.size()), cut.NumFeatures()) << Describe(size);
        std::vector<double> fc(cut.NumFeatures());
        cut.Features(pose, fc.data());
        const Eigen::VectorXd wb = big.SmoothnessWeights(), wc = cut.SmoothnessWeights();
        for (std::size_t m = 0; m < cols.size(); ++m) {
          EXPECT_EQ(fc[m], fb[cols[m]]) << Describe(size) << " feature " << m << " wave " << wave;
          EXPECT_EQ(wc[m], wb[cols[m]]) << Describe(size) << " weight " << m << " wave " << wave;
        }
      }
  }
}

// The downdated fold fits against explicit ridge fits of the training rows
// (relative 1e-8: two factorisations of a conditioned p x p system).
TEST(RidgeCvTest, FoldGramDowndateMatchesExplicitRefits) {
  const ExpansionBasis basis = CutBasis(Largest(), {2, 1, 2, 1, false}, 5);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 120;
  std::vector<flowfield::StorePose> poses;
  Eigen::MatrixXd Y(n, 6);
  for (int i = 0; i < n; ++i) {
    poses.push_back(flowfield::StorePose::FromGrid(u(rng), 0.0, 2.0 + 2.0 * u(rng), 3.0 * u(rng),
                                                   5.0 * u(rng), 0.0));
    for (int c = 0; c < 6; ++c) Y(i, c) = std::sin(c + poses[i].p_cg_P_ft.z()) + 0.01 * u(rng);
  }
  std::vector<int> rows(n);
  for (int i = 0; i < n; ++i) rows[i] = i;
  RidgeCv cv(poses, Y, rows, 4, 9, {1, 1, 1, 1, 1, 1});
  cv.SetBasis(basis);
  const double lambda = 0.3;
  const Eigen::VectorXd w = basis.SmoothnessWeights();
  const auto rms = cv.CvRms({}, w, lambda);
  // The same folds by hand: RidgeCv's seeded permutation dealt round-robin.
  std::vector<int> perm = rows;
  std::mt19937_64 r2(9);
  for (int i = n - 1; i > 0; --i) std::swap(perm[i], perm[r2() % static_cast<std::uint64_t>(i + 1)]);
  const int p = basis.NumFeatures();
  std::array<double, 6> ss{};
  for (int k = 0; k < 4; ++k) {
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p), B = Eigen::MatrixXd::Zero(p, 6);
    Eigen::VectorXd f(p);
    for (int i = 0; i < n; ++i) {
      if (i % 4 == k) continue;
      basis.Features(poses[perm[i]], f.data());
      G += f * f.transpose();
      B += f * Y.row(perm[i]);
    }
    G.diagonal() += (lambda * w.array().square() + 1e-10 * std::max(1.0, G.diagonal().maxCoeff()))
                        .matrix();
    const Eigen::MatrixXd a = G.llt().solve(B);
    for (int i = k; i < n; i += 4) {
      basis.Features(poses[perm[i]], f.data());
      for (int c = 0; c < 6; ++c) ss[c] += std::pow(Y(perm[i], c) - f.dot(a.col(c)), 2);
    }
  }
  for (int c = 0; c < 6; ++c) EXPECT_NEAR(rms[c], std::sqrt(ss[c] / n), 1e-8 * rms[c]) << c;
}

// Blocked folds (each z band held out in turn, the shallowest band always in
// training) against explicit refits (relative 1e-8, as above): the
// held-out-station score.
TEST(RidgeCvTest, BlockedFoldsMatchExplicitRefits) {
  const ExpansionBasis basis = CutBasis(Largest(), {2, 1, 2, 1, false}, 5);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 150;
  std::vector<flowfield::StorePose> poses;
  Eigen::MatrixXd Y(n, 6);
  std::vector<std::vector<int>> folds(4);
  std::vector<int> top;
  for (int i = 0; i < n; ++i) {
    const int band = i % 5;  // z station 0..4; 0 is train-only
    poses.push_back(flowfield::StorePose::FromGrid(u(rng), 0.0, 0.5 * band, 3.0 * u(rng),
                                                   5.0 * u(rng), 0.0));
    for (int c = 0; c < 6; ++c) Y(i, c) = std::sin(c + poses[i].p_cg_P_ft.z()) + 0.01 * u(rng);
    (band == 0 ? top : folds[band - 1]).push_back(i);
  }
  RidgeCv cv(poses, Y, folds, top, {1, 1, 1, 1, 1, 1});
  EXPECT_EQ(cv.used_points(), n);
  cv.SetBasis(basis);
  const double lambda = 0.3;
  const Eigen::VectorXd w = basis.SmoothnessWeights();
  const auto rms = cv.CvRms({}, w, lambda);
  const int p = basis.NumFeatures();
  std::array<double, 6> ss{};
  int held = 0;
  for (int k = 1; k <= 4; ++k) {
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(p, p), B = Eigen::MatrixXd::Zero(p, 6);
    Eigen::VectorXd f(p);
    for (int i = 0; i < n; ++i) {
      if (i % 5 == k) continue;
      basis.Features(poses[i], f.data());
      G += f * f.transpose();
      B += f * Y.row(i);
    }
    G.diagonal() += (lambda * w.array().square() + 1e-10 * std::max(1.0, G.diagonal().maxCoeff()))
                        .matrix();
    const Eigen::MatrixXd a = G.llt().solve(B);
    for (int i = k; i < n; i += 5) {
      basis.Features(poses[i], f.data());
      for (int c = 0; c < 6; ++c) ss[c] += std::pow(Y(i, c) - f.dot(a.col(c)), 2);
      ++held;
    }
  }
  for (int c = 0; c < 6; ++c) EXPECT_NEAR(rms[c], std::sqrt(ss[c] / held), 1e-8 * rms[c]) << c;
}

// Features factor as f_m = s_m(z) h_{u_m}(pose) (relative 1e-14: the same
// factors multiplied in another order), at two decay lengths.
TEST(RidgeCvTest, FeaturesAreZFactorsTimesPoseFactors) {
  ExpansionBasis a = Largest();
  a.wave = true;
  a.wave_x_ft = 0.4, a.wave_slope = -0.6, a.wave_width_ft = 0.3;
  for (const ExpansionBasis& b : {a, WithDecayLength(a, 1.7, 0.0)}) {
    const int p = b.NumFeatures();
    const std::vector<int> u = b.PoseFactorIndex();
    ASSERT_EQ(static_cast<int>(u.size()), p);
    std::vector<double> f(p), s(p), h(b.NumPoseFactors());
    for (double z : {0.0, 0.5, 3.0}) {
      const auto pose = flowfield::StorePose::FromGrid(0.3, -0.2, z, 2.0, -4.0, 1.0);
      b.Features(pose, f.data());
      b.ZFactors(z, s.data());
      b.PoseFactors(pose, h.data());
      for (int m = 0; m < p; ++m) {
        ASSERT_LT(u[m], b.NumPoseFactors());
        EXPECT_NEAR(f[m], s[m] * h[u[m]], 1e-14 * std::abs(f[m])) << m << " z " << z;
      }
    }
  }
}

// The station Grams at a new decay length, cut to a size's columns, against
// SetBasis of that cut basis (relative 1e-10: sums of the same products in
// another order), with random and with blocked folds.
TEST(RidgeCvTest, StationGramsAtANewDecayLengthMatchSetBasis) {
  ExpansionBasis big = Largest();
  big.wave = true;
  big.wave_x_ft = 0.4, big.wave_slope = -0.6, big.wave_width_ft = 0.3;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 400;
  std::vector<flowfield::StorePose> poses;
  Eigen::MatrixXd Y(n, 6);
  std::vector<std::vector<int>> folds(4);
  std::vector<int> top, rows;
  for (int i = 0; i < n; ++i) {
    const int band = i % 5;  // z station 0..4
    poses.push_back(flowfield::StorePose::FromGrid(u(rng), 0.3 * u(rng), 0.5 * band, 3.0 * u(rng),
                                                   5.0 * u(rng), 0.0));
    for (int c = 0; c < 6; ++c) Y(i, c) = std::sin(c + poses[i].p_cg_P_ft.z()) + 0.01 * u(rng);
    (band == 0 ? top : folds[band - 1]).push_back(i);
    rows.push_back(i);
  }
  const BasisSize size{2, 1, 3, 1, true};
  const std::vector<int> cols = ColumnsOf(big, size, 5);
  for (bool blocked : {false, true}) {
    RidgeCv grams = blocked ? RidgeCv(poses, Y, folds, top, {1, 1, 1, 1, 1, 1})
                            : RidgeCv(poses, Y, rows, 4, 9, {1, 1, 1, 1, 1, 1});
    RidgeCv direct = grams;
    grams.SetBasisColumns(WithDecayLength(big, 0.5, 0.0), {});  // makes the station Grams
    for (double L : {0.8, 2.5}) {
      const ExpansionBasis at = WithDecayLength(big, L, 0.0);
      const ExpansionBasis cut = CutBasis(at, size, 5);
      grams.SetBasisColumns(at, cols);
      direct.SetBasis(cut);
      const Eigen::VectorXd w = cut.SmoothnessWeights();
      const auto a = grams.CvRms({}, w, 0.3), b = direct.CvRms({}, w, 0.3);
      for (int c = 0; c < 6; ++c) EXPECT_NEAR(a[c], b[c], 1e-10 * b[c]) << c << " L " << L;
    }
  }
}

TEST(RidgeCvTest, StationsClusterScatteredValues) {
  const std::vector<double> s = Stations({0.02, -0.01, 0.49, 0.51, 1.0, 0.0}, 0.1);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_NEAR(s[0], 0.01 / 3, 1e-15);
  EXPECT_NEAR(s[1], 0.5, 1e-15);
  EXPECT_NEAR(s[2], 1.0, 1e-15);
  EXPECT_EQ(Stations({-0.3, 0.1, 0.36, -0.05}, 0.5).size(), 1u);  // roll scatter: one station
}

}  // namespace
}  // namespace storesep::fitting::internal
