// Fit time of the direct-expansion model (six coefficients, one core) for a
// synthetic wing/pylon grid of about 10,000 points, with and without the
// 5-fold cross-validation and covariance, and the cost of one evaluation.
#include <benchmark/benchmark.h>

#include <string>

#include "storesep/core/coefficients.hpp"
#include "storesep/fitting/fit.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace {

using namespace storesep;

const flowfield::AnalyticFieldConfig& Config() {
  static const auto c =
      flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) + "/flowfield/virtual_tunnel.toml");
  return c;
}

/// 5 x 5 x 9 x 3 x 5 x 3 = 10,125 points.
const flowfield::GridSet& Grid() {
  static const flowfield::GridSet g = [] {
    const flowfield::FinnedStoreFreeStream fs(Config().free_stream);
    const auto field = flowfield::MakeAnalyticField(Config(), "wing_pylon");
    const std::array<std::vector<double>, 6> nodes = {
        std::vector<double>{-1.0, -0.5, 0.0, 0.5, 1.0},
        std::vector<double>{-0.5, -0.25, 0.0, 0.25, 0.5},
        std::vector<double>{0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0},
        std::vector<double>{-5.0, 0.0, 5.0},
        std::vector<double>{-10.0, -5.0, 0.0, 5.0, 10.0},
        std::vector<double>{-10.0, 0.0, 10.0}};
    return flowfield::ComputeInterference(
               flowfield::SampleGrid(fs, *field, Config().conditions, nodes, flowfield::ScatterSigma{},
                                     3, "bench grid"),
               fs)
        .interference;
  }();
  return g;
}

void BM_Fit10k(benchmark::State& state) {
  fitting::FitOptions o;
  o.cv_folds = static_cast<int>(state.range(0));
  o.compute_covariance = state.range(1) != 0;
  Grid();  // made outside the timed loop: the fit's time only
  for (auto _ : state) {
    const fitting::FitResult r = fitting::FitInterference(Grid(), o);
    benchmark::DoNotOptimize(r.stats[0].rms_residual + 0.0);
    state.counters["points"] = static_cast<double>(r.points);
    state.counters["params_per_coefficient"] = r.parameters_per_coefficient;
    // The cross-validated RMS per coefficient (with CV) and the chosen basis:
    // a faster fit must not be a worse one (docs/fitting.md, "Measured").
    if (o.cv_folds >= 2)
      for (int c = 0; c < 6; ++c)
        state.counters[std::string("cv_") + core::kCoefficientNames[c]] = r.stats[c].cv_rms;
    state.SetLabel(r.selection.chosen);
  }
}
BENCHMARK(BM_Fit10k)->Args({0, 0})->Args({0, 1})->Args({5, 1})->Unit(benchmark::kSecond)->Iterations(1);

void BM_Evaluate(benchmark::State& state) {
  fitting::FitOptions o;
  o.cv_folds = 0;
  o.compute_covariance = false;
  static const fitting::FitResult r = fitting::FitInterference(Grid(), o);
  const flowfield::StorePose pose = flowfield::StorePose::FromGrid(0.3, 0.1, 1.7, 2.0, -4.0, 3.0);
  for (auto _ : state) benchmark::DoNotOptimize(r.model->Evaluate(pose, 0.95).coefficients.CN + 0.0);
}
BENCHMARK(BM_Evaluate);

}  // namespace

BENCHMARK_MAIN();
