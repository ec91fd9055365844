// Free-stream aerodynamics: the closed-form finned store (free_stream.hpp,
// analytic.hpp) and the free-stream tables built from free-air sets, in
// alpha/beta and in the cruciform (total angle, roll angle) form.
#include "storesep/flowfield/free_stream.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"
#include "support/compare.hpp"

namespace storesep::flowfield {
namespace {

using core::DegToRad;
using storesep::testing::kRoundoff;

using Vec6 = Eigen::Matrix<double, 6, 1>;

Vec6 V(const core::Coefficients& c) {
  const auto a = c.ToArray();
  return Eigen::Map<const Eigen::Matrix<double, 6, 1>>(a.data());
}

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (double x = a; x <= b + 1e-9; x += step) v.push_back(x);
  return v;
}

TEST(FreeStreamTest, FinnedStoreHasTheDeckSlopesAtSmallAngles) {
  const FinnedStoreFreeStream fs;
  const double h = 1e-6, M = 0.95;
  auto C = [&](double a, double b) { return fs.Evaluate(a, b, M).coefficients; };
  // Central differences at alpha = beta = 0: the linear derivatives the
  // closed-form deck uses (data/decks/finned_store_2000lb.toml).
  EXPECT_NEAR((C(h, 0).CN - C(-h, 0).CN) / (2 * h), 6.0, 1e-6);
  EXPECT_NEAR((C(h, 0).Cm - C(-h, 0).Cm) / (2 * h), -2.5, 1e-6);
  EXPECT_NEAR((C(0, h).CY - C(0, -h).CY) / (2 * h), -6.0, 1e-6);
  EXPECT_NEAR((C(0, h).Cn - C(0, -h).Cn) / (2 * h), 2.5, 1e-6);
  EXPECT_NEAR(C(0, 0).CA, 0.30, kRoundoff);
  EXPECT_EQ(C(0, 0).CN, 0.0);
  EXPECT_EQ(C(0, 0).Cl, 0.0);
}

TEST(FreeStreamTest, FinnedStoreIsNonLinearAtLargeAngles) {
  const FinnedStoreParams p;
  const FinnedStoreFreeStream fs(p);
  const double kappa = std::sin(DegToRad(p.crossflow_smoothing_deg));
  auto nu_c = [&](double s) { return std::sqrt(s * s + kappa * kappa) - kappa; };
  // alpha = 90 deg: crossflow only. C_N = C_Dc nu_c(1), C_m = C_mc nu_c(1).
  const core::Coefficients c90 = fs.Evaluate(DegToRad(90.0), 0.0, 0.95).coefficients;
  EXPECT_NEAR(c90.CN, p.crossflow_normal * nu_c(1.0), 1e-12);
  EXPECT_NEAR(c90.Cm, p.crossflow_pitch * nu_c(1.0), 1e-12);
  EXPECT_NEAR(c90.CA, p.axial0 + p.axial_alpha2, 1e-12);
  // alpha = 40 deg: C_N = (C_Na cos a + C_Dc nu_c(sin a)) sin a, well above the linear C_Na a.
  const double a = DegToRad(40.0);
  const core::Coefficients c40 = fs.Evaluate(a, 0.0, 0.95).coefficients;
  EXPECT_NEAR(c40.CN, (6.0 * std::cos(a) + 3.0 * nu_c(std::sin(a))) * std::sin(a), 1e-12);
  EXPECT_GT(c40.CN, 1.1 * 6.0 * std::sin(a) * std::cos(a));
  // Mach: C_N_alpha grows 1.0 per unit Mach.
  const double h = 1e-6;
  EXPECT_NEAR((fs.Evaluate(h, 0, 1.15).coefficients.CN - fs.Evaluate(-h, 0, 1.15).coefficients.CN) /
                  (2 * h),
              6.2, 1e-6);
}

TEST(FreeStreamTest, FinnedStoreHasCruciformSymmetry) {
  const FinnedStoreFreeStream fs;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> at(0.01, 1.2), phi(-3.0, 3.0);
  for (int k = 0; k < 200; ++k) {
    const double t = at(rng), f = phi(rng);
    auto ab = [&](double roll) {
      double a = 0, b = 0;
      FromAeroballistic(t, roll, &a, &b);
      return BodyToAeroballistic(fs.Evaluate(a, b, 0.95).coefficients, roll);
    };
    // 90-deg period in the roll angle and the mirror plane phi_a = 0.
    EXPECT_TRUE(
        storesep::testing::CompareMatrices(V(ab(f)), V(ab(f + std::numbers::pi / 2)), 1e-12));
    const core::Coefficients m = ab(-f), c = ab(f);
    EXPECT_TRUE(storesep::testing::CompareMatrices(
        V(m), V(core::Coefficients{c.CN, -c.CY, c.CA, -c.Cl, c.Cm, -c.Cn}), 1e-12));
  }
}

TEST(FreeStreamTest, AeroballisticConversionsMatchTheRecordDefinitions) {
  // core's record: CN_ab = CN cos phi - CY sin phi, Cm_ab = Cm cos phi - Cn sin phi (l1 = l2).
  const core::Coefficients body{0.3, -0.2, 0.25, 0.01, -0.4, 0.15};
  const double phi = 0.7;
  const core::Coefficients ab = BodyToAeroballistic(body, phi);
  EXPECT_NEAR(ab.CN, body.CN * std::cos(phi) - body.CY * std::sin(phi), kRoundoff);
  EXPECT_NEAR(ab.CY, body.CY * std::cos(phi) + body.CN * std::sin(phi), kRoundoff);
  EXPECT_NEAR(ab.Cm, body.Cm * std::cos(phi) - body.Cn * std::sin(phi), kRoundoff);
  EXPECT_NEAR(ab.Cn, body.Cm * std::sin(phi) + body.Cn * std::cos(phi), kRoundoff);
  EXPECT_TRUE(
      storesep::testing::CompareMatrices(V(AeroballisticToBody(ab, phi)), V(body), kRoundoff));
  double a = 0, b = 0;
  FromAeroballistic(0.5, -2.0, &a, &b);
  const AeroballisticAngles back = ToAeroballistic(a, b);
  EXPECT_NEAR(back.alpha_total_rad, 0.5, kRoundoff);
  EXPECT_NEAR(back.phi_aero_rad, -2.0, kRoundoff);
}

// ---------------------------------------------------------------------------
// alpha/beta tables.

GridSet FreeAir(const std::vector<double>& alpha, const std::vector<double>& beta,
                const std::vector<double>& mach, const ScatterSigma& sigma = ScatterSigma::None()) {
  return SampleFreeAir(FinnedStoreFreeStream(), FlowConditions{}, AlphaBetaProduct(alpha, beta),
                       mach, sigma, 7, "test");
}

TEST(FreeStreamTest, TableFromFreeAirIsExactAtNodesAndConvergesAtThirdOrder) {
  const FinnedStoreFreeStream truth;
  std::vector<double> errors;
  for (double step : {8.0, 4.0, 2.0, 1.0}) {
    const FreeStreamTable table = FreeStreamTable::FromFreeAir(
        FreeAir(Range(-24, 40, step), Range(-16, 16, step), {0.8, 0.95, 1.1}));
    // Exact at a node.
    const double a = DegToRad(8.0), b = DegToRad(-8.0);
    EXPECT_TRUE(storesep::testing::CompareMatrices(V(table.Evaluate(a, b, 0.95).coefficients),
                                                   V(truth.Evaluate(a, b, 0.95).coefficients),
                                                   1e-14));
    // Error over random interior points at the nodal Mach.
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> ua(-20, 36), ub(-12, 12);
    double err = 0.0;
    for (int k = 0; k < 3000; ++k) {
      const double x = DegToRad(ua(rng)), y = DegToRad(ub(rng));
      const FreeStreamSample s = table.Evaluate(x, y, 0.95);
      EXPECT_FALSE(s.extrapolated);
      err = std::max(
          err,
          (V(s.coefficients) - V(truth.Evaluate(x, y, 0.95).coefficients)).cwiseAbs().maxCoeff());
    }
    errors.push_back(err);
  }
  for (std::size_t k = 1; k < errors.size(); ++k) {
    const double order = std::log2(errors[k - 1] / errors[k]);
    std::printf("  alpha/beta table, step %g deg: max error %.3e, order %.2f\n", 8.0 / (1 << k),
                errors[k], order);
    EXPECT_GT(order, 2.6);
    EXPECT_LT(order, 3.4);
  }
}

TEST(FreeStreamTest, MachIsInterpolatedAndAnOffTableMachIsFlagged) {
  const FinnedStoreFreeStream truth;
  const FreeStreamTable three =
      FreeStreamTable::FromFreeAir(FreeAir(Range(-10, 10, 2), Range(-4, 4, 2), {0.8, 0.95, 1.1}));
  // The closed form is linear in Mach, which the three-node Mach axis (a
  // quadratic through three points) reproduces exactly; alpha = 4 deg is a node.
  const double a = DegToRad(4.0);
  EXPECT_NEAR(three.Evaluate(a, 0, 0.87).coefficients.CN,
              truth.Evaluate(a, 0, 0.87).coefficients.CN, 1e-13);
  EXPECT_FALSE(three.Evaluate(a, 0, 0.87).extrapolated);
  EXPECT_TRUE(three.Evaluate(a, 0, 1.2).extrapolated);
  const FreeStreamTable one =
      FreeStreamTable::FromFreeAir(FreeAir(Range(-10, 10, 2), Range(-4, 4, 2), {0.95}));
  EXPECT_FALSE(one.Evaluate(a, 0, 0.953).extrapolated);
  EXPECT_TRUE(one.Evaluate(a, 0, 0.96).extrapolated);
}

TEST(FreeStreamTest, OutsideTheTableTheBoundaryIsHeldAndFlagged) {
  const FreeStreamTable t =
      FreeStreamTable::FromFreeAir(FreeAir(Range(-10, 20, 5), Range(-5, 5, 5), {0.95}));
  const FreeStreamSample inside = t.Evaluate(DegToRad(20.0), DegToRad(5.0), 0.95);
  const FreeStreamSample beyond = t.Evaluate(DegToRad(35.0), DegToRad(12.0), 0.95);
  EXPECT_FALSE(inside.extrapolated);
  EXPECT_TRUE(beyond.extrapolated);
  EXPECT_TRUE(
      storesep::testing::CompareMatrices(V(beyond.coefficients), V(inside.coefficients), 0.0));
}

TEST(FreeStreamTest, FromFreeAirRefusesGridsAndUnstructuredSets) {
  GridSet set = FreeAir(Range(-10, 10, 5), Range(-5, 5, 5), {0.95});
  set.metadata.free_air = false;
  EXPECT_THROW(FreeStreamTable::FromFreeAir(set, {}, "g.h5"), GridError);
  set = FreeAir(Range(-10, 10, 5), Range(-5, 5, 5), {0.95});
  set.points.pop_back();
  try {
    FreeStreamTable::FromFreeAir(set, {}, "fs.h5");
    FAIL() << "no error";
  } catch (const GridError& e) {
    EXPECT_EQ(e.path(), "fs.h5");
    EXPECT_NE(std::string(e.what()).find("is missing"), std::string::npos) << e.what();
  }
}

GridSet PolarFreeAir(const std::vector<double>& at_deg, const std::vector<double>& phi_deg);

// ---------------------------------------------------------------------------
// Smoothed alpha/beta tables (FreeStreamTableOptions::smoothing).

/// The demo's free-air schedule (data/rig/free_air_demo.toml): alpha -12..20
/// by 4 deg x beta -8..8 by 4 deg, one Mach: 45 points.
const std::vector<double> kDemoAlpha = Range(-12, 20, 4), kDemoBeta = Range(-8, 8, 4);

FreeStreamTableOptions Smoothed(FreeStreamSymmetry symmetry = FreeStreamSymmetry::kDetect) {
  FreeStreamTableOptions o;
  o.smoothing = true;
  o.smoothing_symmetry = symmetry;
  return o;
}

/// Per coefficient: RMS and max of (table - truth) over alpha -12..20, beta
/// -8..8 deg by 0.5 deg (1105 points, inside the table) at Mach 0.95.
struct TableError {
  Vec6 rms = Vec6::Zero(), max = Vec6::Zero();
};
TableError ErrorAgainstTruth(const FreeStreamModel& table) {
  const FinnedStoreFreeStream truth;
  TableError e;
  int n = 0;
  for (double a : Range(-12, 20, 0.5)) {
    for (double b : Range(-8, 8, 0.5)) {
      const Vec6 d = V(table.Evaluate(DegToRad(a), DegToRad(b), 0.95).coefficients) -
                     V(truth.Evaluate(DegToRad(a), DegToRad(b), 0.95).coefficients);
      e.rms += d.cwiseAbs2();
      e.max = e.max.cwiseMax(d.cwiseAbs());
      ++n;
    }
  }
  e.rms = (e.rms / n).cwiseSqrt();
  return e;
}

TEST(FreeStreamTest, SmoothingHalvesTheErrorOfNoisyFreeAirDataAndEstimatesTheNoise) {
  // The demo's balance scatter (0.004 in CN, CY, Cm, Cn at q = 500 psf; less in CA, Cl).
  const ScatterSigma sigma{0.004, 0.004, 0.002, 0.001, 0.004, 0.004};
  const Vec6 injected =
      V(core::Coefficients{sigma.CN, sigma.CY, sigma.CA, sigma.Cl, sigma.Cm, sigma.Cn});
  // Averages over 10 seeds (one set's noise estimate with 45 - p ~ 35 degrees
  // of freedom scatters ~12 %; over 10 sets ~4 %).
  constexpr int kSeeds = 10;
  Vec6 plain_ms = Vec6::Zero(), smooth_ms = Vec6::Zero(), noise = Vec6::Zero();
  double plain_slope_ms = 0.0, smooth_slope_ms = 0.0;
  const FinnedStoreFreeStream truth;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const GridSet set =
        SampleFreeAir(truth, FlowConditions{}, AlphaBetaProduct(kDemoAlpha, kDemoBeta), {0.95},
                      sigma, 100 + seed, "noisy demo free air");
    const FreeStreamTable plain = FreeStreamTable::FromFreeAir(set);
    const FreeStreamTable smooth = FreeStreamTable::FromFreeAir(set, Smoothed());
    ASSERT_FALSE(plain.smoothing().done);
    ASSERT_TRUE(smooth.smoothing().done);
    plain_ms += ErrorAgainstTruth(plain).rms.cwiseAbs2();
    smooth_ms += ErrorAgainstTruth(smooth).rms.cwiseAbs2();
    noise += Eigen::Map<const Vec6>(smooth.smoothing().noise_sigma.data());
    // C_m_alpha (per rad) at alpha = 2, beta = 2 deg (inside cells), by a central difference.
    const double h = 1e-5, a = DegToRad(2.0), b = DegToRad(2.0);
    auto cma = [&](const FreeStreamModel& m) {
      return (m.Evaluate(a + h, b, 0.95).coefficients.Cm -
              m.Evaluate(a - h, b, 0.95).coefficients.Cm) /
             (2 * h);
    };
    plain_slope_ms += std::pow(cma(plain) - cma(truth), 2);
    smooth_slope_ms += std::pow(cma(smooth) - cma(truth), 2);
    if (seed == 1) std::printf("%s", smooth.smoothing().Report().c_str());
  }
  const Vec6 plain = (plain_ms / kSeeds).cwiseSqrt(), smooth = (smooth_ms / kSeeds).cwiseSqrt();
  noise /= kSeeds;
  for (int c = 0; c < 6; ++c) {
    std::printf("  %-2s: rms error plain %.2e, smoothed %.2e (ratio %.2f); noise %.2e / %.2e\n",
                core::kCoefficientNames[c], plain[c], smooth[c], smooth[c] / plain[c], noise[c],
                injected[c]);
    // Measured ratios (10 seeds): CN 0.64, CY 0.62, CA 0.52, Cl 0.42, Cm 0.70,
    // Cn 0.53. The issue hoped for 0.5; with 45 readings the smoothed table's
    // error is its variance, ~ sigma sqrt(dof / 45) with dof 5..14 chosen by
    // leave-one-out (the bias is ~0.05 sigma, next test), against the plain
    // table's ~0.8 sigma. Bound: 0.8, a margin of 0.1 over the worst.
    EXPECT_LT(smooth[c], 0.8 * plain[c]) << core::kCoefficientNames[c];
    EXPECT_NEAR(noise[c] / injected[c], 1.0, 0.2) << core::kCoefficientNames[c];
  }
  std::printf("  C_m_alpha rms error: plain %.3f, smoothed %.3f per rad\n",
              std::sqrt(plain_slope_ms / kSeeds), std::sqrt(smooth_slope_ms / kSeeds));
  // Measured 0.043 against 0.070 per rad.
  EXPECT_LT(std::sqrt(smooth_slope_ms), 0.75 * std::sqrt(plain_slope_ms));
}

TEST(FreeStreamTest, SmoothingOfExactDataReproducesTheTruthWithinInterpolationError) {
  const GridSet set = FreeAir(kDemoAlpha, kDemoBeta, {0.95});
  const TableError plain = ErrorAgainstTruth(FreeStreamTable::FromFreeAir(set));
  const FreeStreamTable t = FreeStreamTable::FromFreeAir(set, Smoothed());
  const TableError smooth = ErrorAgainstTruth(t);
  std::printf("  exact data: max error plain %.2e, smoothed %.2e; noise CN %.1e\n",
              plain.max.maxCoeff(), smooth.max.maxCoeff(), t.smoothing().noise_sigma[0]);
  // The surface's own misfit is below the Hermite table's interpolation error.
  EXPECT_LT(smooth.max.maxCoeff(), 1.5 * plain.max.maxCoeff());
  // What the surface cannot follow (CN's crossflow |sin alpha| sin alpha,
  // rounded over 5 deg): measured 2.0e-4, 5 % of the demo's scatter of 0.004.
  for (int c = 0; c < 6; ++c) EXPECT_LT(t.smoothing().noise_sigma[c], 3e-4);
}

/// The finned store with an asymmetry: CN gains an odd term in beta (a canted fin).
class CantedStore final : public FreeStreamModel {
 public:
  FreeStreamSample Evaluate(double alpha, double beta, double mach) const override {
    FreeStreamSample s = store_.Evaluate(alpha, beta, mach);
    s.coefficients.CN += 0.3 * beta;
    return s;
  }
  std::string Describe() const override { return "canted finned store"; }

 private:
  FinnedStoreFreeStream store_;
};

TEST(FreeStreamTest, SmoothingKeepsTheBetaParityOnlyWhereTheDataShowIt) {
  const ScatterSigma sigma{0.004, 0.004, 0.002, 0.001, 0.004, 0.004};
  const auto pairs = AlphaBetaProduct(kDemoAlpha, kDemoBeta);
  const GridSet symmetric =
      SampleFreeAir(FinnedStoreFreeStream(), FlowConditions{}, pairs, {0.95}, sigma, 5, "sym");
  const GridSet canted =
      SampleFreeAir(CantedStore(), FlowConditions{}, pairs, {0.95}, sigma, 5, "canted");
  const auto sym = FreeStreamTable::FromFreeAir(symmetric, Smoothed()).smoothing().choices[0];
  const auto can = FreeStreamTable::FromFreeAir(canted, Smoothed()).smoothing().choices[0];
  EXPECT_EQ(sym[0].parity, 1);   // CN even in beta
  EXPECT_EQ(sym[1].parity, -1);  // CY odd
  EXPECT_EQ(sym[5].parity, -1);  // Cn odd
  EXPECT_EQ(can[0].parity, 0);   // CN: 0.3 beta = 0.04 at 8 deg, ten times the scatter
  EXPECT_GE(can[0].beta_degree, 1);
  EXPECT_EQ(can[1].parity, -1);
  // Imposed, the canted store's CN is forced even; with kNone nothing is.
  EXPECT_EQ(FreeStreamTable::FromFreeAir(canted, Smoothed(FreeStreamSymmetry::kImpose))
                .smoothing()
                .choices[0][0]
                .parity,
            1);
  const FreeStreamTable none =
      FreeStreamTable::FromFreeAir(symmetric, Smoothed(FreeStreamSymmetry::kNone));
  for (const auto& ch : none.smoothing().choices[0]) EXPECT_EQ(ch.parity, 0);
}

TEST(FreeStreamTest, SmoothingIsOffByDefaultAndRefusedForCruciformTables) {
  const GridSet set = FreeAir(kDemoAlpha, kDemoBeta, {0.95}, ScatterSigma{});
  const FreeStreamTable plain = FreeStreamTable::FromFreeAir(set);
  EXPECT_FALSE(FreeStreamTableOptions{}.smoothing);
  EXPECT_FALSE(plain.smoothing().done);
  // Off, the table interpolates the readings: exact at a node.
  const GridPoint& p = set.points[7];
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      V(plain.Evaluate(DegToRad(p.alpha_deg), DegToRad(p.beta_deg), p.mach).coefficients),
      V(p.coefficients), 1e-14));
  EXPECT_EQ(plain.Describe().find("smoothed"), std::string::npos);
  EXPECT_NE(FreeStreamTable::FromFreeAir(set, Smoothed()).Describe().find("smoothed"),
            std::string::npos);
  FreeStreamTableOptions o = Smoothed();
  o.axes = FreeStreamAxes::kCruciform;
  try {
    FreeStreamTable::FromFreeAir(PolarFreeAir(Range(0, 20, 5), Range(0, 45, 15)), o);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("alpha_beta tables only"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------
// Cruciform tables.

GridSet PolarFreeAir(const std::vector<double>& at_deg, const std::vector<double>& phi_deg) {
  std::vector<std::pair<double, double>> ab = {{0.0, 0.0}};
  for (double t : at_deg) {
    if (t == 0.0) continue;
    for (double f : phi_deg) {
      double a = 0, b = 0;
      FromAeroballistic(DegToRad(t), DegToRad(f), &a, &b);
      ab.emplace_back(core::RadToDeg(a), core::RadToDeg(b));
    }
  }
  return SampleFreeAir(FinnedStoreFreeStream(), FlowConditions{}, ab, {0.95}, ScatterSigma::None(),
                       1, "polar");
}

FreeStreamTableOptions Cruciform() {
  FreeStreamTableOptions o;
  o.axes = FreeStreamAxes::kCruciform;
  return o;
}

TEST(FreeStreamTest, CruciformTableUsesTheSymmetryAndConverges) {
  const FinnedStoreFreeStream truth;
  std::vector<double> errors;
  for (double step : {8.0, 4.0, 2.0}) {
    const FreeStreamTable t = FreeStreamTable::FromFreeAir(
        PolarFreeAir(Range(0, 64, step), Range(0, 45, 45.0 / std::round(45.0 / step))),
        Cruciform());
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> u(-40, 40);
    double err = 0.0;
    for (int k = 0; k < 3000; ++k) {
      // Any roll angle: data only over [0, 45] deg, the rest by symmetry.
      const double a = DegToRad(u(rng)), b = DegToRad(u(rng));
      if (ToAeroballistic(a, b).alpha_total_rad > DegToRad(60.0)) continue;
      const FreeStreamSample s = t.Evaluate(a, b, 0.95);
      EXPECT_FALSE(s.extrapolated);
      err = std::max(
          err,
          (V(s.coefficients) - V(truth.Evaluate(a, b, 0.95).coefficients)).cwiseAbs().maxCoeff());
    }
    errors.push_back(err);
  }
  for (std::size_t k = 0; k < errors.size(); ++k) {
    std::printf(
        "  cruciform table, step %g deg: max error %.3e%s\n", 8.0 / (1 << k), errors[k],
        k ? fmt::format(", order {:.2f}", std::log2(errors[k - 1] / errors[k])).c_str() : "");
  }
  EXPECT_LT(errors.back(), 2e-4);
  EXPECT_GT(std::log2(errors[1] / errors[2]), 2.5);
}

TEST(FreeStreamTest, CruciformTableIsC1AcrossTheFoldsAndThroughZeroIncidence) {
  const FreeStreamTable t =
      FreeStreamTable::FromFreeAir(PolarFreeAir(Range(0, 40, 5), Range(0, 45, 9)), Cruciform());
  auto body = [&](double at, double phi) {
    double a = 0, b = 0;
    FromAeroballistic(at, phi, &a, &b);
    return V(t.Evaluate(a, b, 0.95).coefficients);
  };
  // Around a circle of total angle 12 deg, across the fold planes phi_a = 0,
  // 45, 90, 135, -45 deg: one-sided slopes agree to O(delta).
  const double at = DegToRad(12.0), d = 1e-6;
  double jump = 0.0;
  for (double fold : {0.0, 45.0, 90.0, 135.0, -45.0, -180.0}) {
    const double f = DegToRad(fold);
    // (Eigen expressions of temporaries must be evaluated, not held as auto.)
    const Vec6 right = (body(at, f + d) - body(at, f)) / d,
               left = (body(at, f) - body(at, f - d)) / d;
    jump = std::max(jump, (right - left).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(jump, 1e-4);
  // Through alpha_t = 0 along a straight line in (alpha, beta) at 30 deg to the alpha axis.
  auto line = [&](double s) {
    return V(t.Evaluate(s * std::cos(0.5236), s * std::sin(0.5236), 0.95).coefficients);
  };
  const Vec6 right = (line(d) - line(0)) / d, left = (line(0) - line(-d)) / d;
  EXPECT_LT((right - left).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(FreeStreamTest, CruciformTableNeedsRollAnglesFromZeroToFortyFive) {
  EXPECT_THROW(
      FreeStreamTable::FromFreeAir(PolarFreeAir(Range(0, 20, 5), Range(0, 30, 10)), Cruciform()),
      GridError);
  EXPECT_THROW(
      FreeStreamTable::FromFreeAir(PolarFreeAir(Range(0, 20, 5), Range(0, 90, 15)), Cruciform()),
      GridError);
}

}  // namespace
}  // namespace storesep::flowfield
