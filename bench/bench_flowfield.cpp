// Cost of one evaluation of the flow-field aero source (six coefficients):
// the tabulated model built from data/grids/ (free-air table in alpha, beta,
// Mach + 5-D interference table) and the two analytic fields, at a pose inside
// the grid and at one outside it; plus the parts (free-stream table alone,
// interference table alone).
//
//   storesep_bench_flowfield [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "storesep/core/frames.hpp"
#include "storesep/flowfield/flow_field_source.hpp"

namespace {

using storesep::core::AeroQuery;
using storesep::core::AeroSource;
namespace ff = storesep::flowfield;

const std::string kData = STORESEP_DATA_DIR;

std::unique_ptr<AeroSource> Tabulated(const char* field) {
  ff::FlowFieldSourceSpec spec;
  spec.kind = ff::FlowFieldSourceSpec::Kind::kTabulated;
  spec.free_stream = kData + "/grids/finned_store_free_air.h5";
  spec.interference_grid = kData + "/grids/" + std::string(field) + "_interference.h5";
  return ff::MakeFlowFieldAeroSource(spec);
}

std::unique_ptr<AeroSource> Analytic(const char* field) {
  ff::FlowFieldSourceSpec spec;
  spec.field_config = kData + "/flowfield/virtual_tunnel.toml";
  spec.field = field;
  return ff::MakeFlowFieldAeroSource(spec);
}

/// A store 1.7 ft below carriage, pitched, yawed and rolled a little (inside
/// the shipped grid), or 9 ft below (outside: held and faded).
AeroQuery Query(bool inside) {
  AeroQuery q;
  q.mach = 0.95;
  q.q_psf = 470.0;
  q.alpha_rad = 0.061;
  q.beta_rad = -0.013;
  q.p_cg_P_ft = storesep::core::Vec3(-0.31, 0.12, inside ? 1.7 : 9.0);
  q.R_BP = storesep::core::Tme(0.021, 0.052, 0.0, storesep::core::Sequence::kEuler);
  return q;
}

void Evaluate(benchmark::State& state, const AeroSource& source, bool inside) {
  AeroQuery q = Query(inside);
  double sum = 0.0;
  for (auto _ : state) {
    // Vary the point a little so that nothing is hoisted out of the loop.
    q.p_cg_P_ft.z() += 1e-9;
    const storesep::core::AeroSample s = source.Evaluate(q);
    sum += s.coefficients.CN + s.coefficients.Cm;
    benchmark::DoNotOptimize(sum + 0.0);  // an rvalue (BUILD-NOTES: GCC 12 and lvalues)
  }
  state.SetLabel(source.Describe().substr(0, 60));
}

void BM_TabulatedWingPylonInside(benchmark::State& state) {
  static const auto source = Tabulated("wing_pylon");
  Evaluate(state, *source, true);
}
void BM_TabulatedWingPylonOutside(benchmark::State& state) {
  static const auto source = Tabulated("wing_pylon");
  Evaluate(state, *source, false);
}
void BM_TabulatedFuselageInside(benchmark::State& state) {
  static const auto source = Tabulated("fuselage_tangent");
  Evaluate(state, *source, true);
}
void BM_AnalyticWingPylon(benchmark::State& state) {
  static const auto source = Analytic("wing_pylon");
  Evaluate(state, *source, true);
}
void BM_AnalyticFuselageTangent(benchmark::State& state) {
  static const auto source = Analytic("fuselage_tangent");
  Evaluate(state, *source, true);
}

void BM_FreeStreamTableAlone(benchmark::State& state) {
  static const auto source = Tabulated("wing_pylon");
  const auto& model = static_cast<const ff::FlowFieldAeroSource&>(*source).free_stream();
  double a = 0.061, sum = 0.0;
  for (auto _ : state) {
    a += 1e-12;
    sum += model.Evaluate(a, -0.013, 0.93).coefficients.CN;
    benchmark::DoNotOptimize(sum + 0.0);
  }
}

void BM_InterferenceTableAlone(benchmark::State& state) {
  static const auto source = Tabulated("wing_pylon");
  const auto* model = static_cast<const ff::FlowFieldAeroSource&>(*source).interference();
  AeroQuery q = Query(true);
  ff::StorePose pose = ff::StorePose::FromMatrix(q.p_cg_P_ft, q.R_BP);
  double sum = 0.0;
  for (auto _ : state) {
    pose.p_cg_P_ft.z() += 1e-9;
    sum += model->Evaluate(pose, 0.95).coefficients.CN;
    benchmark::DoNotOptimize(sum + 0.0);
  }
}

BENCHMARK(BM_TabulatedWingPylonInside);
BENCHMARK(BM_TabulatedWingPylonOutside);
BENCHMARK(BM_TabulatedFuselageInside);
BENCHMARK(BM_AnalyticWingPylon);
BENCHMARK(BM_AnalyticFuselageTangent);
BENCHMARK(BM_FreeStreamTableAlone);
BENCHMARK(BM_InterferenceTableAlone);

}  // namespace

BENCHMARK_MAIN();
