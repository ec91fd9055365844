// Trajectory core throughput: 1-s trajectories of the sample finned store at
// dt = 1 ms against the closed-form source, and the cost of one evaluation of
// the trajectory equations (App. C-I) and of the source. The integrator
// overhead is reported in one place only, bench_sweep (its definition in
// bench/overhead.hpp, docs/integration.md "Integrator overhead").
#include <benchmark/benchmark.h>

#include <string>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"

namespace {

using namespace storesep::core;

// The sample case, from the deck users run (data/decks/finned_store_2000lb.toml).
RunConfig SampleStore(Sampling sampling, int kint) {
  RunConfig c = LoadDecks({std::string(STORESEP_DATA_DIR) + "/decks/finned_store_2000lb.toml"}).config;
  c.integration.dt_s = 0.001;
  c.integration.kint = kint;
  c.integration.sampling = sampling;
  c.termination.t_final_s = 1.0;
  return c;
}

void Trajectory(benchmark::State& state, Sampling sampling, int kint) {
  const RunConfig c = SampleStore(sampling, kint);
  const ClosedFormAero aero(c.aero.closed_form);
  std::int64_t evaluations = 0;
  for (auto _ : state) {
    Simulation sim(c, aero);
    const RunSummary s = sim.Run(nullptr, RecordHeader{});
    evaluations = s.derivative_evaluations;
    benchmark::DoNotOptimize(sim.P().data());
  }
  state.SetItemsProcessed(state.iterations());  // items/s = trajectories per second
  state.counters["evaluations"] = static_cast<double>(evaluations);
}

void BM_Trajectory_DataCycle_Kint1(benchmark::State& s) { Trajectory(s, Sampling::kDataCycle, 1); }
void BM_Trajectory_DataCycle_Kint10(benchmark::State& s) { Trajectory(s, Sampling::kDataCycle, 10); }
void BM_Trajectory_Continuous(benchmark::State& s) { Trajectory(s, Sampling::kContinuous, 1); }

void BM_DerivativeEvaluation(benchmark::State& state) {
  const RunConfig c = SampleStore(Sampling::kDataCycle, 1);
  const TrajectoryModel model(c);
  StateVector P = model.InitialState();
  P(state::kW) = 10.0;
  P(state::kZI) = 0.5;
  const Coefficients Cx{0.1, 0.0, 0.3, 0.0, -0.05, 0.0};
  const ModuleFlags flags;
  StateVector Pdot;
  for (auto _ : state) {
    model.Derivative(0.1, P, Cx, flags, &Pdot);
    benchmark::DoNotOptimize(Pdot.data());
    benchmark::ClobberMemory();
  }
}

void BM_ClosedFormAeroEvaluation(benchmark::State& state) {
  const RunConfig c = SampleStore(Sampling::kDataCycle, 1);
  const TrajectoryModel model(c);
  const ClosedFormAero aero(c.aero.closed_form);
  StateVector P = model.InitialState();
  P(state::kZI) = 0.5;
  const AeroQuery q = model.Query(0.1, model.Convert(0.1, P));
  for (auto _ : state) {
    const AeroSample s = aero.Evaluate(q);
    benchmark::DoNotOptimize(s.coefficients.CN);
  }
}

BENCHMARK(BM_Trajectory_DataCycle_Kint1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Trajectory_DataCycle_Kint10)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Trajectory_Continuous)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DerivativeEvaluation);
BENCHMARK(BM_ClosedFormAeroEvaluation);

}  // namespace

BENCHMARK_MAIN();
