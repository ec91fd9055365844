#pragma once
// The integrator overhead of issue 9, defined once for bench_sweep (CPU time)
// and integrator_overhead (callgrind instruction counts), docs/integration.md
// ("Integrator overhead"):
//
//   overhead = cost of one 1-s trajectory at dt = 1 ms
//              / (derivative evaluations x cost of one derivative evaluation
//                 + aero samples x cost of one aero sample),
//
// a trajectory being Simulation construction and Run without a record sink,
// one derivative evaluation TrajectoryModel::Derivative from a state
// (conversion module App. C and modules D-I), one aero sample the query and
// the source's Evaluate from the conversion results the derivative shares
// (Simulation::Sample). Numerator and denominator use the same deck and the
// same aero source: the sample deck's closed-form source, or the sample deck
// in the analytic wing/pylon field.
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/flow_field_source.hpp"

namespace storesep::bench {

enum class OverheadSource { kClosedForm, kAnalyticField };

inline const char* OverheadSourceName(OverheadSource s) {
  return s == OverheadSource::kClosedForm ? "closed_form" : "analytic_wing_pylon";
}

/// The sample deck (data/decks/finned_store_2000lb.toml, its kint = 10), with
/// the wing/pylon field deck merged after it for the analytic field; 1 s at
/// dt = 1 ms.
inline core::RunConfig OverheadConfig(OverheadSource source) {
  const std::string data = STORESEP_DATA_DIR;
  std::vector<std::string> decks = {data + "/decks/finned_store_2000lb.toml"};
  if (source == OverheadSource::kAnalyticField) decks.push_back(data + "/decks/wing_pylon_field.toml");
  core::RunConfig c = core::LoadDecks(decks).config;
  c.integration.dt_s = 0.001;
  c.termination.t_final_s = 1.0;
  return c;
}

inline std::unique_ptr<core::AeroSource> OverheadAero(const core::RunConfig& c) {
  if (c.aero.source == "closed_form") return std::make_unique<core::ClosedFormAero>(c.aero.closed_form);
  return flowfield::MakeAnalyticAeroSource(
      flowfield::LoadAnalyticFieldConfig(c.aero.flowfield.field_config), c.aero.flowfield.field);
}

/// The state every single-evaluation measurement uses: off carriage (0.5 ft
/// down, 10 ft/s), past the ejector stroke, as most of a trajectory is.
struct EvaluationPoint {
  explicit EvaluationPoint(const core::RunConfig& c) : model(c), P(model.InitialState()) {
    P(core::state::kW) = 10.0;
    P(core::state::kZI) = 0.5;
    k = model.Convert(t_s, P);
  }
  core::TrajectoryModel model;
  core::StateVector P;
  core::Kinematics k;
  double t_s = 0.1;
  core::Coefficients Cx{0.1, 0.0, 0.3, 0.0, -0.05, 0.0};
  core::ModuleFlags flags;
};

/// One derivative evaluation (the denominator's first term).
inline void EvaluateDerivative(const EvaluationPoint& e, core::StateVector* Pdot) {
  e.model.Derivative(e.t_s, e.P, e.Cx, e.flags, Pdot);
}

/// One aero sample from the conversion results (the denominator's second term).
inline core::AeroSample EvaluateSample(const EvaluationPoint& e, const core::AeroSource& aero) {
  return aero.Evaluate(e.model.Query(e.t_s, e.k));
}

/// The accepted points of one trajectory, for the same denominator with each
/// cost averaged over the trajectory's own states rather than taken at
/// EvaluationPoint's one state (a check on that choice: a state with no
/// lateral motion takes libm's short paths in atan2 and asin).
struct TrajectoryPoints {
  TrajectoryPoints(const core::RunConfig& c, const core::AeroSource& aero) : model(c) {
    core::Simulation sim(c, aero);
    core::Termination end;
    do {
      points.push_back({sim.t(), sim.P(), sim.integrator().C(), sim.flags()});
      if (sim.integrator().at_data_point()) {
        sampled.push_back({sim.t(), model.Convert(sim.t(), sim.P())});
      }
    } while (sim.t() < c.termination.t_final_s - 0.25 * sim.integrator().tick_s() && sim.Step());
  }
  struct Point {
    double t_s;
    core::StateVector P;
    core::Coefficients C;
    core::ModuleFlags flags;
  };
  core::TrajectoryModel model;
  std::vector<Point> points;                               ///< every accepted point
  std::vector<std::pair<double, core::Kinematics>> sampled;  ///< the data points
};

/// One trajectory (the numerator).
inline core::RunSummary RunTrajectory(const core::RunConfig& c, const core::AeroSource& aero,
                                      core::StateVector* P_end) {
  core::Simulation sim(c, aero);
  const core::RunSummary s = sim.Run(nullptr, core::RecordHeader{});
  *P_end = sim.P();
  return s;
}

}  // namespace storesep::bench
