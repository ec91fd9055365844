// Sweep throughput (issue 9): trajectories per second per core for a 1-s
// trajectory at dt = 1 ms against the analytic wing/pylon field and against a
// fitted model, the scaling of a sweep from 1 to 2 threads, and the integrator
// overhead. This is the one place that reports the overhead in CPU time; its
// definition is bench/overhead.hpp's (docs/integration.md, "Integrator
// overhead"), and scripts/integrator-overhead.sh gives the same ratio in
// callgrind instructions, which a loaded machine does not disturb.
//
// The fitted model is fitted once per process in setup (about 9 s): the
// wing/pylon grid of data/grids reduced with the finned store's free-air set,
// FitOptions defaults without cross-validation, as `storesep fit GRID
// --freestream FS --folds 0` does.
#include <benchmark/benchmark.h>

#include <time.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "overhead.hpp"
#include "storesep/core/crosscheck.hpp"
#include "storesep/core/step_choice.hpp"
#include "storesep/fitting/fit.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/interference.hpp"
#include "storesep/sweep/journal.hpp"
#include "storesep/sweep/run.hpp"
#include "storesep/sweep/study.hpp"

namespace {

using namespace storesep;
using core::RunConfig;

const std::string kData = STORESEP_DATA_DIR;

/// This thread's CPU time, s: on a shared machine wall time counts the other
/// users' work too.
double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// A scratch folder for this process, removed at exit.
const std::filesystem::path& ScratchDir() {
  static const struct Dir {
    Dir() : path(std::filesystem::temp_directory_path() /
                 ("storesep_bench_sweep_" + std::to_string(getpid()))) {
      std::filesystem::create_directories(path);
    }
    ~Dir() { std::filesystem::remove_all(path); }
    std::filesystem::path path;
  } dir;
  return dir.path;
}

/// The deck that names the fitted model (fitted on first use).
const std::string& FittedDeck() {
  static const std::string deck = [] {
    const std::string model = (ScratchDir() / "wing_pylon_model.h5").string();
    const flowfield::GridSet free_air = flowfield::ReadGridSet(kData + "/grids/finned_store_free_air.h5");
    const auto table = flowfield::FreeStreamTable::FromFreeAir(free_air, {}, "free air");
    const flowfield::GridSet grid = flowfield::ReadGridSet(kData + "/grids/wing_pylon_grid.h5");
    fitting::FitOptions options;
    options.cv_folds = 0;
    const fitting::FitResult fit =
        fitting::FitInterference(flowfield::ComputeInterference(grid, table).interference, options);
    fitting::WriteModelFile(model, fit, options, free_air);
    const std::string path = (ScratchDir() / "fitted.toml").string();
    std::ofstream(path) << "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\nmodel = \"fitted\"\n"
                        << "model_file = \"" << model << "\"\n";
    return path;
  }();
  return deck;
}

/// The aero source a deck names: the analytic field or the fitted model.
std::unique_ptr<core::AeroSource> MakeSource(const RunConfig& c) {
  if (c.aero.flowfield.model == "fitted") {
    return fitting::MakeFittedAeroSource(fitting::ReadModelFile(c.aero.flowfield.model_file));
  }
  return bench::OverheadAero(c);
}

std::string AeroDeck(bool fitted) {
  return fitted ? FittedDeck() : kData + "/decks/wing_pylon_field.toml";
}

/// CPU seconds of one bench::EvaluateDerivative, and of one bench::EvaluateSample.
std::pair<double, double> EvaluationSeconds(const RunConfig& c, const core::AeroSource& aero) {
  const bench::EvaluationPoint e(c);
  core::StateVector Pdot;
  constexpr int kCalls = 200000;
  double start = ThreadCpuSeconds();
  for (int i = 0; i < kCalls; ++i) {
    bench::EvaluateDerivative(e, &Pdot);
    benchmark::DoNotOptimize(Pdot.data());
    benchmark::ClobberMemory();
  }
  const double derivative_s = (ThreadCpuSeconds() - start) / kCalls;
  start = ThreadCpuSeconds();
  for (int i = 0; i < kCalls; ++i) {
    const core::AeroSample s = bench::EvaluateSample(e, aero);
    benchmark::DoNotOptimize(s.coefficients.CN);
  }
  return {derivative_s, (ThreadCpuSeconds() - start) / kCalls};
}

/// One trajectory per iteration, timed in CPU time: items/s is trajectories
/// per second on one core. With `overhead`, the integrator overhead of
/// bench/overhead.hpp.
void Trajectory(benchmark::State& state, const RunConfig& c, bool overhead) {
  const auto aero = MakeSource(c);
  core::RunSummary s;
  core::StateVector P_end;
  double cpu_s = 0.0;
  for (auto _ : state) {
    const double start = ThreadCpuSeconds();
    s = bench::RunTrajectory(c, *aero, &P_end);
    cpu_s += ThreadCpuSeconds() - start;
    benchmark::DoNotOptimize(P_end.data());
  }
  const double per_run_s = cpu_s / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations());
  state.counters["cpu_ms"] = per_run_s * 1e3;
  state.counters["traj_per_cpu_s"] = 1.0 / per_run_s;
  state.counters["evaluations"] = static_cast<double>(s.derivative_evaluations);
  state.counters["samples"] = static_cast<double>(s.aero_samples);
  if (!overhead) return;
  const auto [derivative_s, sample_s] = EvaluationSeconds(c, *aero);
  state.counters["derivative_ns"] = derivative_s * 1e9;
  state.counters["sample_ns"] = sample_s * 1e9;
  state.counters["overhead"] =
      per_run_s / (static_cast<double>(s.derivative_evaluations) * derivative_s +
                   static_cast<double>(s.aero_samples) * sample_s);
}

void BM_Trajectory_ClosedForm(benchmark::State& state) {
  Trajectory(state, bench::OverheadConfig(bench::OverheadSource::kClosedForm), true);
}
void BM_Trajectory_AnalyticField(benchmark::State& state) {
  Trajectory(state, bench::OverheadConfig(bench::OverheadSource::kAnalyticField), true);
}
void BM_Trajectory_FittedModel(benchmark::State& state) {
  RunConfig c = core::LoadDecks({kData + "/decks/finned_store_2000lb.toml", FittedDeck()}).config;
  c.integration.dt_s = 0.001;
  c.termination.t_final_s = 1.0;
  Trajectory(state, c, false);
}

/// Issue 16: the step chosen by `integration.tolerance_ft = 1e-4` with
/// continuous sampling (chosen once, outside the timing, as a sweep does),
/// then trajectories per CPU second on one core and `error_ft`, the chosen
/// step's final position error against CVODE at rtol 1e-12 on the same case
/// (`crosscheck`'s tolerance check), `dt_ms` the chosen step.
void ToleranceTrajectory(benchmark::State& state, RunConfig c) {
  c.integration.sampling = core::Sampling::kContinuous;
  c.integration.kint = 1;
  c.integration.tolerance_ft = 1e-4;
  const auto aero = MakeSource(c);
  core::CrosscheckOptions check;
  check.rtol = 1e-12;
  const core::CrosscheckReport report = core::CrosscheckRun(c, *aero, check);
  Trajectory(state, core::ApplyTolerance(c, *aero, false), false);
  state.counters["error_ft"] = report.tolerance->final_ft;
  state.counters["error_deg"] = report.tolerance->final_deg;
  state.counters["dt_ms"] = report.tolerance->dt_s * 1e3;
}

void BM_Tolerance_ClosedForm(benchmark::State& state) {
  ToleranceTrajectory(state, bench::OverheadConfig(bench::OverheadSource::kClosedForm));
}
void BM_Tolerance_AnalyticField(benchmark::State& state) {
  ToleranceTrajectory(state, bench::OverheadConfig(bench::OverheadSource::kAnalyticField));
}
void BM_Tolerance_FittedModel(benchmark::State& state) {
  RunConfig c = core::LoadDecks({kData + "/decks/finned_store_2000lb.toml", FittedDeck()}).config;
  c.termination.t_final_s = 1.0;
  ToleranceTrajectory(state, c);
}

/// 128 cases of a Monte Carlo study (ejector force and pitch damping) against
/// the analytic field or the fitted model, run on 1 and then on 2 threads in
/// every iteration, wall time: the sweep rates and the 1 -> 2 thread scaling
/// (2.0 is perfect; on a machine shared with other work it is less).
void SweepScaling(benchmark::State& state, bool fitted) {
  const std::string study_file = (ScratchDir() / (fitted ? "fitted.study.toml" : "analytic.study.toml")).string();
  const std::string text =
      "[study]\ndecks = [\"" + kData + "/decks/finned_store_2000lb.toml\", \"" + AeroDeck(fitted) +
      "\"]\nseed = 1\nsamples = 128\n"
      "[[parameter]]\nkey = \"ejector.forward.poly1_lb[0]\"\ndistribution = \"normal\"\n"
      "mean = 2400.0\nsd = 240.0\n"
      "[[parameter]]\nkey = \"store.cmq_per_rad\"\ndistribution = \"uniform\"\nlow = 0.5\n"
      "high = 1.5\nrelative = true\n"
      "[safety]\nclearance_ft = 3.0\nclearance_time_s = 0.3\n[output]\ntrajectories = \"none\"\n";
  const sweep::Study study = sweep::ParseStudyString(text, study_file);
  const std::string journal = (ScratchDir() / "journal").string();
  auto run = [&](int threads) {
    std::filesystem::remove_all(journal);
    sweep::PrepareJournal(study, journal);
    const std::vector<std::int64_t> all = sweep::CasesToRun(sweep::ReadJournal(study, journal), 0, 1);
    sweep::SweepOptions options;
    options.threads = threads;
    const auto start = std::chrono::steady_clock::now();
    const std::int64_t n = sweep::RunCases(study, MakeSource, all, journal, options).run;
    return std::pair{n, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()};
  };
  std::int64_t cases = 0;
  double wall1 = 0.0, wall2 = 0.0;
  for (auto _ : state) {
    const auto [n1, w1] = run(1);
    const auto [n2, w2] = run(2);
    cases += n1 + n2;
    wall1 += w1;
    wall2 += w2;
  }
  std::filesystem::remove_all(journal);
  const double per_run = static_cast<double>(cases) / 2.0;
  state.SetItemsProcessed(cases);
  state.counters["cases_per_s_1thread"] = per_run / wall1;
  state.counters["cases_per_s_per_core_2threads"] = per_run / wall2 / 2.0;
  state.counters["scaling_1_to_2"] = wall1 / wall2;
}

void BM_SweepScaling_AnalyticField(benchmark::State& state) { SweepScaling(state, false); }
void BM_SweepScaling_FittedModel(benchmark::State& state) { SweepScaling(state, true); }

BENCHMARK(BM_Trajectory_ClosedForm)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Tolerance_ClosedForm)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Tolerance_AnalyticField)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Tolerance_FittedModel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Trajectory_AnalyticField)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Trajectory_FittedModel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SweepScaling_AnalyticField)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SweepScaling_FittedModel)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
