// Sweep throughput (issue 9): trajectories per second per core for a 1-s
// trajectory at dt = 1 ms against the analytic wing/pylon field, the scaling
// of a sweep from 1 to 2 threads, and the integrator overhead
//   overhead = trajectory time / (derivative evaluations x one evaluation's time),
// one evaluation being TrajectoryModel::Derivative alone (App. C-I; no aero
// query, no integrator arithmetic). A fitted model needs a model file from
// `storesep fit`; none is in data/, so only the analytic field is measured here.
#include <benchmark/benchmark.h>

#include <chrono>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/sweep.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/flow_field_source.hpp"

namespace {

using namespace storesep;
using core::RunConfig;

const std::string kData = STORESEP_DATA_DIR;

core::Deck FieldDeck() {
  return core::LoadDecks(
      {kData + "/decks/finned_store_2000lb.toml", kData + "/decks/wing_pylon_field.toml"});
}

std::unique_ptr<core::AeroSource> AnalyticField(const RunConfig& c) {
  return flowfield::MakeAnalyticAeroSource(
      flowfield::LoadAnalyticFieldConfig(c.aero.flowfield.field_config), c.aero.flowfield.field);
}

/// Seconds of one TrajectoryModel::Derivative at a state off carriage.
double DerivativeSeconds(const RunConfig& c) {
  const core::TrajectoryModel model(c);
  core::StateVector P = model.InitialState();
  P(core::state::kW) = 10.0;
  P(core::state::kZI) = 0.5;
  const core::Coefficients Cx{0.1, 0.0, 0.3, 0.0, -0.05, 0.0};
  const core::ModuleFlags flags;
  core::StateVector Pdot;
  constexpr int kCalls = 200000;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kCalls; ++i) {
    model.Derivative(0.1, P, Cx, flags, &Pdot);
    benchmark::DoNotOptimize(Pdot.data());
    benchmark::ClobberMemory();
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / kCalls;
}

void BM_Trajectory_AnalyticField(benchmark::State& state) {
  const RunConfig c = FieldDeck().config;
  const auto aero = AnalyticField(c);
  const double derivative_s = DerivativeSeconds(c);
  std::int64_t evaluations = 0;
  double run_s = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    core::Simulation sim(c, *aero);
    const core::RunSummary s = sim.Run(nullptr, core::RecordHeader{});
    run_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    evaluations = s.derivative_evaluations;
    benchmark::DoNotOptimize(sim.P().data());
  }
  state.SetItemsProcessed(state.iterations());  // items/s: trajectories per second on one core
  const double per_run_s = run_s / static_cast<double>(state.iterations());
  state.counters["evaluations"] = static_cast<double>(evaluations);
  state.counters["derivative_ns"] = derivative_s * 1e9;
  state.counters["overhead"] = per_run_s / (static_cast<double>(evaluations) * derivative_s);
}

/// A sweep of 64 cases of the Monte Carlo study of docs/sweep.md on N threads:
/// items/s over wall time; per-core rate = items/s / N.
void BM_Sweep_AnalyticField(benchmark::State& state) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("storesep_bench_sweep_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string study_file = (dir / "bench.toml").string();
  const std::string text =
      "[study]\ndecks = [\"" + kData + "/decks/finned_store_2000lb.toml\", \"" + kData +
      "/decks/wing_pylon_field.toml\"]\nseed = 1\nsamples = 64\n"
      "[[parameter]]\nkey = \"ejector.forward.poly1_lb[0]\"\ndistribution = \"normal\"\n"
      "mean = 2400.0\nsd = 240.0\n"
      "[[parameter]]\nkey = \"store.cmq_per_rad\"\ndistribution = \"uniform\"\nlow = 0.5\n"
      "high = 1.5\nrelative = true\n"
      "[safety]\nclearance_ft = 3.0\nclearance_time_s = 0.3\n[output]\ntrajectories = \"none\"\n";
  const core::Study study = core::ParseStudyString(text, study_file);
  core::SweepOptions options;
  options.threads = static_cast<int>(state.range(0));
  std::int64_t cases = 0;
  for (auto _ : state) {
    const std::string journal = (dir / "journal").string();
    std::filesystem::remove_all(journal);
    core::PrepareJournal(study, journal);
    const std::vector<std::int64_t> all = core::CasesToRun(core::ReadJournal(study, journal), 0, 1);
    cases += core::RunCases(study, AnalyticField, all, journal, options).run;
  }
  state.SetItemsProcessed(cases);
  std::filesystem::remove_all(dir);
}

BENCHMARK(BM_Trajectory_AnalyticField)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Sweep_AnalyticField)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
