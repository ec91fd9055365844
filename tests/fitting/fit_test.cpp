// The direct-expansion fit (fit.hpp) on small synthetic grids of both
// analytic fields of the virtual tunnel, with the balance scatter of
// flowfield::ScatterSigma (known sigma): cross-validated error and noise
// estimate, extrapolation below the grid against the truth and the tabulated
// baseline, robustness to gross outliers, calibration of prediction sigmas,
// a trajectory against the fitted model, parameter sampling, and the
// analytic Ceres costs under ceres::GradientChecker.
#include "storesep/fitting/fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "storesep/fitting/internal/costs.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/flowfield/synthetic.hpp"
#include "support/configs.hpp"
#include "support/vector_sink.hpp"

namespace storesep::fitting {
namespace {

using flowfield::StorePose;

const std::string kConfig = std::string(STORESEP_DATA_DIR) + "/flowfield/virtual_tunnel.toml";

const flowfield::AnalyticFieldConfig& Config() {
  static const flowfield::AnalyticFieldConfig c = flowfield::LoadAnalyticFieldConfig(kConfig);
  return c;
}

const flowfield::FinnedStoreFreeStream& FreeStream() {
  static const flowfield::FinnedStoreFreeStream f(Config().free_stream);
  return f;
}

constexpr double kZMaxFt = 4.0;  // grid's deepest station below carriage

/// A small grid (1,701 points): x, y at 3 nodes, z at 7 stations to 4 ft,
/// each attitude at 3 nodes.
std::array<std::vector<double>, 6> TestNodes() {
  return {std::vector<double>{-1.0, 0.0, 1.0},
          std::vector<double>{-0.5, 0.0, 0.5},
          std::vector<double>{0.0, 0.5, 1.0, 1.5, 2.0, 3.0, kZMaxFt},
          std::vector<double>{-5.0, 0.0, 5.0},
          std::vector<double>{-10.0, 0.0, 10.0},
          std::vector<double>{-10.0, 0.0, 10.0}};
}

std::array<double, 6> SigmaArray(const flowfield::ScatterSigma& s) {
  return {s.CN, s.CY, s.CA, s.Cl, s.Cm, s.Cn};
}

/// Per field, the bounds asserted: the acceptance bounds.
struct FieldCase {
  std::string name;
  std::uint64_t seed;
  std::array<double, 6> cv_bound;  ///< x injected sigma
  double extrapolation_bound;     ///< error / truth at 1.5 x the depth
  double calibration_min, calibration_max;
};

struct Fitted {
  std::shared_ptr<flowfield::AnalyticField> field;
  flowfield::GridSet grid;
  FitResult result;
};

/// One fit per field, shared by the tests (the expensive part).
const Fitted& FitFor(const std::string& name, std::uint64_t seed) {
  static std::map<std::string, Fitted> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  Fitted f;
  f.field = flowfield::MakeAnalyticField(Config(), name);
  f.grid = flowfield::SampleGrid(FreeStream(), *f.field, Config().conditions, TestNodes(),
                                 flowfield::ScatterSigma{}, seed, "fitting test grid");
  f.result = FitInterferenceModel(f.grid, FreeStream(), FitOptions{});
  return cache.emplace(name, std::move(f)).first->second;
}

class FitFieldTest : public ::testing::TestWithParam<FieldCase> {};

// Inside the grid: CV error per coefficient <= 1.3 x the injected scatter
// (the acceptance bound; a perfect model has CV ~ sigma sqrt(1 + p / n_train)
// ~ 1.05 sigma here, p = 144, n_train = 1,361), and the noise estimate within
// 20 % of the injected one.
TEST_P(FitFieldTest, CrossValidatedErrorAndNoiseMatchTheInjectedScatter) {
  const Fitted& f = FitFor(GetParam().name, GetParam().seed);
  const auto sigma = SigmaArray(flowfield::ScatterSigma{});
  std::printf("  %s: %zu points, %d parameters per coefficient, fit %.2f s\n  selection: %s "
              "(%d candidates, %.2f s, score %.3f)\n",
              GetParam().name.c_str(), f.result.points, f.result.parameters_per_coefficient,
              f.result.fit_seconds, f.result.selection.chosen.c_str(),
              f.result.selection.candidates, f.result.selection.seconds,
              f.result.selection.score);
  for (int c = 0; c < 6; ++c) {
    const auto& s = f.result.stats[c];
    std::printf("    %s: injected %.4f  rms %.4f  cv %.4f (%.2f x)  noise %.4f (%.2f x)  outliers %zu\n",
                core::kCoefficientNames[c], sigma[c], s.rms_residual, s.cv_rms, s.cv_rms / sigma[c],
                s.noise_sigma, s.noise_sigma / sigma[c], s.outliers);
    if (s.cv_rms > 1.3 * sigma[c])
      std::printf("    %s: acceptance not met (cv > 1.3 sigma)\n", core::kCoefficientNames[c]);
    EXPECT_LE(s.cv_rms, GetParam().cv_bound[c] * sigma[c]) << core::kCoefficientNames[c];
    EXPECT_NEAR(s.noise_sigma, sigma[c], 0.2 * sigma[c]) << core::kCoefficientNames[c];
  }
}

// Below the grid at 1.5 x its depth (z = 6 ft): the model's interference
// error at most 25 % of the true interference there (RMS over the six
// coefficients, each scaled by its injected sigma so that the moments count
// as much as the forces, over a 3 x 3 lateral set at zero attitude); the
// tabulated baseline (flowfield::TabulatedInterference of the same noisy data,
// default 5-ft fade) on the same points is printed beside it. Far away
// (z = 200 ft) the model's interference is below 1e-3 in every coefficient.
TEST_P(FitFieldTest, ExtrapolatesBelowTheGridAndVanishesFarAway) {
  const Fitted& f = FitFor(GetParam().name, GetParam().seed);
  const auto sigma = SigmaArray(flowfield::ScatterSigma{});
  const flowfield::TabulatedInterference table(
      flowfield::ComputeInterference(f.grid, FreeStream()).interference);
  double err2 = 0, tab2 = 0, true2 = 0;
  const double z = 1.5 * kZMaxFt;
  for (double x : {-1.0, 0.0, 1.0})
    for (double y : {-0.5, 0.0, 0.5}) {
      const StorePose pose = StorePose::FromGrid(x, y, z, 0, 0, 0);
      const auto m = f.result.model->Evaluate(pose, 0.95).coefficients.ToArray();
      const auto t = table.Evaluate(pose, 0.95).coefficients.ToArray();
      const auto tr = f.field->Interference(pose.p_cg_P_ft, pose.R_BP).ToArray();
      for (int c = 0; c < 6; ++c) {
        err2 += std::pow((m[c] - tr[c]) / sigma[c], 2);
        tab2 += std::pow((t[c] - tr[c]) / sigma[c], 2);
        true2 += std::pow(tr[c] / sigma[c], 2);
      }
    }
  const double ratio = std::sqrt(err2 / true2), tab_ratio = std::sqrt(tab2 / true2);
  std::printf("  %s at z = %.1f ft: fitted error / truth = %.3f, tabulated error / truth = %.3f\n",
              GetParam().name.c_str(), z, ratio, tab_ratio);
  RecordProperty("extrapolation_ratio", std::to_string(ratio));
  if (ratio > 0.25) std::printf("  acceptance not met (> 0.25)\n");
  EXPECT_LE(ratio, GetParam().extrapolation_bound);
  EXPECT_LT(ratio, tab_ratio);  // better than the tabulated baseline there
  const auto far = f.result.model->Evaluate(StorePose::FromGrid(0, 0, 200.0, 0, 0, 0), 0.95);
  EXPECT_TRUE(far.extrapolated);
  for (double v : far.coefficients.ToArray()) EXPECT_LT(std::abs(v), 1e-3);
}

// Prediction sigmas are calibrated: at 600 held-out poses drawn uniformly in
// the grid's box (not grid nodes), the fraction of |model - truth| within one
// predicted sigma, over all six coefficients, lies in 55-80 % (68 % for a
// Gaussian error with the right sigma and negligible bias).
TEST_P(FitFieldTest, PredictionSigmasAreCalibrated) {
  const Fitted& f = FitFor(GetParam().name, GetParam().seed);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const PoseBox& box = f.result.model->coverage();
  int within = 0, total = 0;
  for (int i = 0; i < 600; ++i) {
    std::array<double, 6> v;
    for (int d = 0; d < 6; ++d) v[d] = box.min[d] + (box.max[d] - box.min[d]) * u(rng);
    const StorePose pose = StorePose::FromGrid(v[0], v[1], v[2], v[3], v[4], v[5]);
    const auto m = f.result.model->Evaluate(pose, 0.95).coefficients.ToArray();
    const auto s = f.result.model->Sigma(pose).ToArray();
    const auto tr = f.field->Interference(pose.p_cg_P_ft, pose.R_BP).ToArray();
    for (int c = 0; c < 6; ++c) {
      within += std::abs(m[c] - tr[c]) <= s[c] ? 1 : 0;
      ++total;
    }
  }
  const double frac = double(within) / total;
  std::printf("  %s: %.1f %% of held-out true errors within one predicted sigma\n",
              GetParam().name.c_str(), 100 * frac);
  if (frac < 0.55 || frac > 0.80) std::printf("  acceptance not met (55-80 %%)\n");
  EXPECT_GE(frac, GetParam().calibration_min);
  EXPECT_LE(frac, GetParam().calibration_max);
}

INSTANTIATE_TEST_SUITE_P(BothFields, FitFieldTest,
                         ::testing::Values(
                             // Measured with the basis selection (72 functions,
                             // no wave): cv <= 1.08 sigma, extrapolation 0.078,
                             // calibration 57.6 % (seeds 21, 31, 41: 0.073-0.152,
                             // 59.1-74.8 %).
                             FieldCase{"wing_pylon", 11, {1.3, 1.3, 1.3, 1.3, 1.3, 1.3}, 0.25,
                                       0.55, 0.80},
                             // Measured (144 functions, the shock as an oblique
                             // wave): cv <= 1.08 sigma, extrapolation 0.105,
                             // calibration 60.0 % (seeds 22, 32, 42: 0.085-0.137,
                             // 62.6-66.7 %).
                             FieldCase{"fuselage_tangent", 12, {1.3, 1.3, 1.3, 1.3, 1.3, 1.3},
                                       0.25, 0.55, 0.80}),
                         [](const auto& info) { return info.param.name; });

// ---------------------------------------------------------------------------

// With 2 % of the points (every 50th row) given gross errors (+0.5 in every
// coefficient, 50-250 sigma), the Huber fit's CV error stays within 1.1 x
// the clean fit's, every corrupted row is named, and a plain least-squares
// fit of the same data is worse against the truth (RMS at held-out poses).
// Measured: robust CV 0.991-1.012 x the clean fit's; RMS error against the
// truth robust 0.0026 / least squares 0.0108 (wing_pylon), 0.0031 / 0.0121
// (fuselage_tangent; 0.064 / 0.066 before the wave screening left the
// outlier rows out: the outliers had moved the front).
TEST_P(FitFieldTest, RobustLossRejectsGrossOutliersAndLeastSquaresDoesNot) {
  const Fitted& clean = FitFor(GetParam().name, GetParam().seed);
  flowfield::GridSet dirty = clean.grid;
  std::vector<std::size_t> corrupted;
  for (std::size_t i = 0; i < dirty.points.size(); i += 50) {
    auto& c = dirty.points[i].coefficients;
    c = c + core::Coefficients{0.5, 0.5, 0.5, 0.5, 0.5, 0.5};
    corrupted.push_back(i + 1);
  }
  FitOptions o;
  o.compute_covariance = false;
  const FitResult robust = FitInterferenceModel(dirty, FreeStream(), o);
  o.loss = Loss::kLeastSquares;
  o.cv_folds = 0;
  const FitResult plain = FitInterferenceModel(dirty, FreeStream(), o);

  for (int c = 0; c < 6; ++c) {
    std::printf("    %s: clean cv %.4f  robust cv %.4f (%.3f x)\n", core::kCoefficientNames[c],
                clean.result.stats[c].cv_rms, robust.stats[c].cv_rms,
                robust.stats[c].cv_rms / clean.result.stats[c].cv_rms);
    EXPECT_LE(robust.stats[c].cv_rms, 1.1 * clean.result.stats[c].cv_rms)
        << core::kCoefficientNames[c];
    std::vector<std::size_t> named;
    for (const auto& out : robust.outliers)
      if (out.coefficient == c) named.push_back(out.row);
    for (std::size_t row : corrupted)
      EXPECT_NE(std::find(named.begin(), named.end(), row), named.end())
          << "row " << row << " not named for " << core::kCoefficientNames[c];
    // Genuine points flagged too (false alarms): at 4 sigma, about 0.006 %
    // of Gaussian points; allow a handful.
    EXPECT_LE(named.size(), corrupted.size() + 5) << core::kCoefficientNames[c];
  }
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const PoseBox& box = robust.model->coverage();
  double e_robust = 0, e_plain = 0;
  for (int i = 0; i < 300; ++i) {
    std::array<double, 6> v;
    for (int d = 0; d < 6; ++d) v[d] = box.min[d] + (box.max[d] - box.min[d]) * u(rng);
    const StorePose pose = StorePose::FromGrid(v[0], v[1], v[2], v[3], v[4], v[5]);
    const auto tr = clean.field->Interference(pose.p_cg_P_ft, pose.R_BP).ToArray();
    const auto r = robust.model->Evaluate(pose, 0.95).coefficients.ToArray();
    const auto p = plain.model->Evaluate(pose, 0.95).coefficients.ToArray();
    for (int c = 0; c < 6; ++c) {
      e_robust += std::pow(r[c] - tr[c], 2);
      e_plain += std::pow(p[c] - tr[c], 2);
    }
  }
  std::printf("  %zu outliers named; model error vs truth: robust %.4f, least squares %.4f\n",
              robust.outliers.size(), std::sqrt(e_robust / 1800), std::sqrt(e_plain / 1800));
  EXPECT_GT(e_plain, 4.0 * e_robust);  // least squares at least 2x worse in RMS
}

// ---------------------------------------------------------------------------

// A trajectory inside the grid (the sample store's ejection, 0.25 s: z_p
// reaches about 3.1-3.3 ft of the grid's 4 ft, pitch 1.5 / -0.6 deg; the test
// checks every point is inside the training box) against the fitted model
// and against the truth field: cg positions agree within 0.02 ft and
// pylon-axis Euler angles within 0.5 deg. Position bound: a CN error of
// 0.004 (0.4 sigma) on this store (q A / m ~ 17 ft/s^2 per unit CN at
// q ~ 475 psf, M 0.95 at 26,000 ft) moves the cg 0.5 a t^2 ~ 0.002 ft in
// 0.25 s; the bound allows a factor 10 for attitude coupling. Attitude
// bound: set from measurement, not derived. Measured: 0.0031 ft and
// 0.021 deg (wing_pylon), 0.00045 ft and 0.022 deg (fuselage_tangent,
// through its shock at z ~ 2.6 ft). With local z functions on wing_pylon
// (as many z functions as stations, an interpolant in z with no control
// between the stations) it was 0.0066 ft and 0.29 deg: between z = 0 and 0.5 ft, where the store spends its
// ejection stroke, Cm was off by up to 0.035 (q A l / Iyy ~ 4.8 rad/s^2 per
// unit Cm).
TEST_P(FitFieldTest, TrajectoryAgainstTheFittedModelFollowsTheTruth) {
  const Fitted& f = FitFor(GetParam().name, GetParam().seed);
  core::RunConfig run = storesep::testing::TwoThousandPoundStore();
  run.store.clp_per_rad = -4.0;
  run.store.cmq_per_rad = -40.0;
  run.store.cnr_per_rad = -40.0;
  run.ejector.mode = core::EjectMode::kStroke;
  run.ejector.x_fe_ft = 3.41;
  run.ejector.dx_ae_ft = 1.65;
  run.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  run.ejector.forward.cutoff = 0.33;
  run.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  run.ejector.aft.cutoff = 0.33;
  run.integration.sampling = core::Sampling::kContinuous;
  run.termination.t_final_s = 0.25;
  auto fs = std::make_shared<flowfield::FinnedStoreFreeStream>(Config().free_stream);
  const flowfield::FlowFieldAeroSource fitted(fs, f.result.model, "fitted");
  const flowfield::FlowFieldAeroSource truth(fs, f.field, "truth");
  storesep::testing::VectorSink a, b;
  core::Simulation(run, fitted).Run(&a, core::RecordHeader{});
  core::Simulation(run, truth).Run(&b, core::RecordHeader{});
  ASSERT_EQ(a.points.size(), b.points.size());
  double dpos = 0, datt = 0;
  bool outside = false;
  using C = core::Column;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const auto &p = a.points[i], &q = b.points[i];
    outside |= !f.result.model->coverage().Contains(
        StorePose::FromGrid(p[C::kXP], p[C::kYP], p[C::kZP], p[C::kPsiP], p[C::kThetaP],
                            p[C::kPhiP]));
    dpos = std::max({dpos, std::abs(p[C::kXP] - q[C::kXP]), std::abs(p[C::kYP] - q[C::kYP]),
                     std::abs(p[C::kZP] - q[C::kZP])});
    datt = std::max({datt, std::abs(p[C::kPsiP] - q[C::kPsiP]),
                     std::abs(p[C::kThetaP] - q[C::kThetaP]), std::abs(p[C::kPhiP] - q[C::kPhiP])});
  }
  const auto& last = b.points.back();
  std::printf("  t = %.3f s: z_p %.3f ft, theta_p %.2f deg; max |dpos| %.5f ft, max |datt| %.4f deg\n",
              last[C::kT], last[C::kZP], last[C::kThetaP], dpos, datt);
  EXPECT_FALSE(outside) << "the trajectory left the grid; shorten it";
  EXPECT_LT(dpos, 0.02);
  EXPECT_LT(datt, 0.5);
}

// ---------------------------------------------------------------------------

// Parameter draws reproduce the parameter covariance: the spread of the
// predicted CN at a pose over 400 draws matches ParameterSigma() within 15 %
// (Sigma() adds the model error, which draws do not carry) (the
// sampling error of a standard deviation from 400 draws is 3.5 %; 4 of
// those), and one seed gives one draw.
TEST(FitTest, ParameterSamplesReproduceThePredictionSigma) {
  const Fitted& f = FitFor("wing_pylon", 11);
  const StorePose pose = StorePose::FromGrid(0.3, 0.1, 1.2, 2.0, -3.0, 4.0);
  const double sigma = f.result.model->ParameterSigma(pose).CN;
  EXPECT_NEAR(f.result.model->Sigma(pose).CN, std::hypot(sigma, f.result.model->model_error()[0]),
              1e-15);
  const double mean = f.result.model->Evaluate(pose, 0.95).coefficients.CN;
  double ss = 0;
  constexpr int kDraws = 400;
  for (const auto& draw : f.result.model->SampleParameters(1000, kDraws)) {
    const double v = draw.Evaluate(pose, 0.95).coefficients.CN;
    ss += (v - mean) * (v - mean);
  }
  const double spread = std::sqrt(ss / kDraws);
  std::printf("  CN sigma %.5f, spread of %d draws %.5f\n", sigma, kDraws, spread);
  EXPECT_NEAR(spread, sigma, 0.15 * sigma);
  EXPECT_EQ(f.result.model->SampleParameters(5).parameters()[0],
            f.result.model->SampleParameters(5).parameters()[0]);
  EXPECT_NE(f.result.model->SampleParameters(5).parameters()[0],
            f.result.model->SampleParameters(6).parameters()[0]);
}

// The oblique wave: on the fuselage field the selection keeps the shock of
// the truth (data/flowfield/virtual_tunnel.toml: front at x = 1.5 - 0.577 z
// ft, shock angle 60 deg, so dx/dz = -cot 60 deg; width 0.3 ft): at the
// grid's mid-depth (z = 2 ft, where the data place it best) within 0.15 ft
// (15 % of the 1-ft x spacing), slope within 0.1, width within 0.1 ft
// (measured: 0.32 ft against 0.35, -0.544, 0.312 ft). On the wing/pylon
// field, which has no shock, no wave is kept (the front its screening finds
// without x powers only stands in for them).
TEST(FitTest, TheObliqueWaveFindsTheFuselageShockAndOnlyThere) {
  const ExpansionBasis& b = FitFor("fuselage_tangent", 12).result.model->basis();
  std::printf("  fuselage wave: %s x %.3f ft %+.3f z, width %.3f ft\n",
              b.wave ? "kept," : "not kept;", b.wave_x_ft, b.wave_slope, b.wave_width_ft);
  const double slope = -1.0 / std::tan(core::DegToRad(60.0));
  ASSERT_TRUE(b.wave);
  EXPECT_NEAR(b.wave_x_ft + 2.0 * b.wave_slope, 1.5 + 2.0 * slope, 0.15);
  EXPECT_NEAR(b.wave_slope, slope, 0.1);
  EXPECT_NEAR(b.wave_width_ft, 0.3, 0.1);
  EXPECT_FALSE(FitFor("wing_pylon", 11).result.model->basis().wave);
}

// The analytic Ceres costs against numeric differentiation.
TEST(FitTest, AnalyticCostsPassTheGradientChecker) {
  const std::vector<double> f = {0.3, -1.2, 0.7, 2.0, 0.05};
  internal::PointCost point(f.data(), 5, 0.4, 0.01);
  Eigen::VectorXd w(5);
  w << 1, 2, 3, 4, 5;
  internal::RegularisationCost reg(w, 1e-2);
  std::vector<double> a = {0.1, 0.2, -0.3, 0.4, 0.5};
  const double* params[] = {a.data()};
  ceres::NumericDiffOptions nd;
  ceres::GradientChecker::ProbeResults results;
  const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
  ceres::GradientChecker point_check(&point, no_manifolds, nd);
  EXPECT_TRUE(point_check.Probe(params, 1e-9, &results)) << results.error_log;
  ceres::GradientChecker reg_check(&reg, no_manifolds, nd);
  EXPECT_TRUE(reg_check.Probe(params, 1e-9, &results)) << results.error_log;
}

TEST(FitTest, InvalidInputIsRefusedWithAReason) {
  FitOptions o;
  o.decay_length_ft = -1.0;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("decay_length_ft = -1 must be positive"), std::string::npos) << why;
  const Fitted& f = FitFor("wing_pylon", 11);
  try {
    FitInterference(f.grid, FitOptions{});
    FAIL() << "a set of total coefficients was fitted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("reduce it first"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace storesep::fitting
