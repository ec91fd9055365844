// Trajectory core throughput: 1-s trajectories of the sample finned store at
// dt = 1 ms against the closed-form source, and the cost of one evaluation of
// the trajectory equations (App. C-I), so that integrator overhead can be
// stated as a ratio: trajectory time / (evaluations x cost of one evaluation).
#include <benchmark/benchmark.h>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/simulation.hpp"

namespace {

using namespace storesep::core;

RunConfig SampleStore(Sampling sampling, int kint) {
  RunConfig c;
  c.store.weight_lb = 2000.0;
  c.store.ixx_slugft2 = 20.0;
  c.store.iyy_slugft2 = c.store.izz_slugft2 = 360.0;
  c.store.x_cg_ft = 4.65;
  c.store.length_ft = 10.0;
  c.store.ref_area_ft2 = 2.182;
  c.store.l1_ft = c.store.l2_ft = c.store.l3_ft = 1.667;
  c.store.clp_per_rad = -4.0;
  c.store.cmq_per_rad = c.store.cnr_per_rad = -40.0;
  c.flight.mach = 0.95;
  c.flight.altitude_ft = 26000.0;
  c.ejector.mode = EjectMode::kStroke;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = c.ejector.aft.cutoff = 0.33;
  c.integration.dt_s = 0.001;
  c.integration.kint = kint;
  c.integration.sampling = sampling;
  c.termination.t_final_s = 1.0;
  c.aero.closed_form.axial0 = 0.3;
  c.aero.closed_form.normal_alpha_per_rad = 6.0;
  c.aero.closed_form.pitch_alpha_per_rad = -2.5;
  c.aero.closed_form.side_beta_per_rad = -6.0;
  c.aero.closed_form.yaw_beta_per_rad = 2.5;
  c.aero.closed_form.dalpha_carriage_deg = 4.0;
  c.aero.closed_form.dpitch_carriage = 0.3;
  c.aero.closed_form.decay_length_ft = 2.0;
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
