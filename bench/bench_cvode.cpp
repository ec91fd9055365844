// Adams-Moulton against CVODE-Adams and CVODE-BDF at equal final accuracy
// (issue 4): each integrator's setting (dt for Adams-Moulton, rtol for CVODE)
// is calibrated so that the cg position at 1 s is within about 1e-6 ft of a
// tight CVODE reference (Adams, rtol 1e-13), then 1-s trajectories are timed.
// Cases: the smooth sample case (finned_store_2000lb.toml + no_ejectors.toml,
// source sampled at every evaluation, as a model run is), and the sample deck
// itself with its stroke-cut ejectors, where Adams-Moulton, fourth order
// through the located cut-offs since issue 16, is calibrated the same way;
// the deck's own settings (data-cycle sampling at K_int 10) are shown beside.
// After the Google Benchmark table, a summary gives error, evaluations, time
// per trajectory and the ratios to Adams-Moulton.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"

namespace {

using namespace storesep::core;

/// The final accuracy every integrator is set to reach, ft.
constexpr double kTargetError_ft = 1e-6;

RunConfig SampleCase(bool ejectors) {
  std::vector<std::string> decks = {std::string(STORESEP_DATA_DIR) +
                                    "/decks/finned_store_2000lb.toml"};
  if (!ejectors) decks.push_back(std::string(STORESEP_DATA_DIR) + "/decks/no_ejectors.toml");
  RunConfig c = LoadDecks(decks).config;
  c.termination.t_final_s = 1.0;
  return c;
}

struct Outcome {
  Vec3 position_ft = Vec3::Zero();
  std::int64_t evaluations = 0;
};

Outcome RunOnce(const RunConfig& c, const AeroSource& aero) {
  Simulation sim(c, aero);
  const RunSummary s = sim.Run(nullptr, RecordHeader{});
  const TrajectoryPoint p = sim.CurrentPoint();
  return {Vec3(p[Column::kX], p[Column::kY], p[Column::kZ]), s.derivative_evaluations};
}

RunConfig WithAdamsMoulton(RunConfig c, int steps_per_s, Sampling sampling, int kint) {
  c.integration.method = IntegratorMethod::kAdamsMoulton;
  c.integration.dt_s = 1.0 / steps_per_s;
  c.integration.sampling = sampling;
  c.integration.kint = kint;
  return c;
}

RunConfig WithCvode(RunConfig c, IntegratorMethod m, double rtol) {
  c.integration.method = m;
  c.integration.rtol = rtol;
  c.integration.atol = 1e-2 * rtol;  // states are O(0.1-1000) in their units
  return c;
}

struct Entry {
  std::string name;
  std::string setting;
  RunConfig config;
  double error_ft = 0.0;
  std::int64_t evaluations = 0;
};

double ErrorOf(const RunConfig& c, const AeroSource& aero, const Vec3& reference,
               std::int64_t* evaluations) {
  const Outcome o = RunOnce(c, aero);
  if (evaluations) *evaluations = o.evaluations;
  return (o.position_ft - reference).cwiseAbs().maxCoeff();
}

/// The coarsest Adams-Moulton step (continuous sampling) within the target.
Entry CalibrateAdamsMoulton(const RunConfig& base, const AeroSource& aero, const Vec3& ref) {
  for (int n : {10,  12,  16,  20,  25,  32,  40,   50,   64,   80,   100,  125,  160,  200,
                250, 320, 400, 500, 640, 800, 1000, 1250, 1600, 2000, 2500, 3200, 4000, 5000}) {
    Entry e{"adams_moulton", "", WithAdamsMoulton(base, n, Sampling::kContinuous, 1)};
    e.error_ft = ErrorOf(e.config, aero, ref, &e.evaluations);
    if (e.error_ft <= kTargetError_ft) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "dt %.3g ms", 1000.0 / n);
      e.setting = buf;
      return e;
    }
  }
  return {"adams_moulton", "not reached", base};
}

/// The loosest CVODE tolerance within the target.
Entry CalibrateCvode(const RunConfig& base, IntegratorMethod m, const AeroSource& aero,
                     const Vec3& ref) {
  for (int k = 16; k <= 52; ++k) {  // rtol = 10^(-k/4): 1e-4 .. 1e-13
    const double rtol = std::pow(10.0, -k / 4.0);
    Entry e{IntegratorMethodName(m), "", WithCvode(base, m, rtol)};
    e.error_ft = ErrorOf(e.config, aero, ref, &e.evaluations);
    if (e.error_ft <= kTargetError_ft) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "rtol %.2g", rtol);
      e.setting = buf;
      return e;
    }
  }
  return {IntegratorMethodName(m), "not reached", base};
}

/// Keeps each benchmark's mean time per iteration (ms) for the summary.
class SummaryReporter final : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Iteration || r.iterations == 0) continue;
      times_ms[r.benchmark_name()] =
          r.real_accumulated_time / static_cast<double>(r.iterations) * 1e3;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  std::map<std::string, double> times_ms;
};

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;

  struct Case {
    std::string title;
    RunConfig base;
    std::vector<Entry> entries;
    std::unique_ptr<ClosedFormAero> aero;
  };
  std::vector<Case> cases;
  for (bool ejectors : {false, true}) {
    Case k;
    k.title = ejectors ? "sample deck, stroke-cut ejectors" : "smooth sample case (no ejectors)";
    k.base = SampleCase(ejectors);
    k.aero = std::make_unique<ClosedFormAero>(k.base.aero.closed_form);
    const Vec3 ref =
        RunOnce(WithCvode(k.base, IntegratorMethod::kCvodeAdams, 1e-13), *k.aero).position_ft;
    k.entries.push_back(CalibrateAdamsMoulton(k.base, *k.aero, ref));
    if (ejectors) {
      Entry e{"adams_moulton", "deck: dt 1 ms, K_int 10, data cycle",
              WithAdamsMoulton(k.base, 1000, Sampling::kDataCycle, 10)};
      e.error_ft = ErrorOf(e.config, *k.aero, ref, &e.evaluations);
      k.entries.push_back(e);
    }
    k.entries.push_back(CalibrateCvode(k.base, IntegratorMethod::kCvodeAdams, *k.aero, ref));
    k.entries.push_back(CalibrateCvode(k.base, IntegratorMethod::kCvodeBdf, *k.aero, ref));
    cases.push_back(std::move(k));
  }

  for (std::size_t c = 0; c < cases.size(); ++c) {
    for (std::size_t i = 0; i < cases[c].entries.size(); ++i) {
      const Entry& e = cases[c].entries[i];
      const AeroSource* aero = cases[c].aero.get();
      const std::string name =
          "BM_Trajectory/case" + std::to_string(c) + "/" + std::to_string(i) + "_" + e.name;
      benchmark::RegisterBenchmark(name.c_str(), [config = e.config, aero,
                                                  entry = e](benchmark::State& state) {
        for (auto _ : state) {
          Simulation sim(config, *aero);
          sim.Run(nullptr, RecordHeader{});
          benchmark::DoNotOptimize(sim.P().data());
        }
        state.counters["evaluations"] = static_cast<double>(entry.evaluations);
        state.counters["error_ft"] = entry.error_ft;
      })->Unit(benchmark::kMicrosecond);
    }
  }
  SummaryReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);

  std::printf(
      "\nSummary: 1-s trajectories, final cg position error against CVODE-Adams at rtol 1e-13\n");
  for (std::size_t c = 0; c < cases.size(); ++c) {
    std::printf("\n%s\n", cases[c].title.c_str());
    std::printf("  %-14s %-38s %10s %8s %10s %9s %9s\n", "integrator", "setting", "error ft",
                "evals", "ms/traj", "time/AM", "evals/AM");
    double am_ms = 0.0, am_evals = 0.0;
    for (std::size_t i = 0; i < cases[c].entries.size(); ++i) {
      const Entry& e = cases[c].entries[i];
      const std::string name =
          "BM_Trajectory/case" + std::to_string(c) + "/" + std::to_string(i) + "_" + e.name;
      const double ms = reporter.times_ms.count(name) ? reporter.times_ms[name] : NAN;
      if (i == 0) {
        am_ms = ms;
        am_evals = static_cast<double>(e.evaluations);
      }
      std::printf("  %-14s %-38s %10.2e %8lld %10.3f %9.2f %9.2f\n", e.name.c_str(),
                  e.setting.c_str(), e.error_ft, static_cast<long long>(e.evaluations), ms,
                  ms / am_ms, static_cast<double>(e.evaluations) / am_evals);
    }
  }
  benchmark::Shutdown();
  return 0;
}
