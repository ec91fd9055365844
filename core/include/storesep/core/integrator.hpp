#pragma once
// The integrator interface of the trajectory core. Two implementations: the
// Adams-Moulton scheme of Vol. II Section 3.5 (adams_moulton.hpp) and CVODE
// (cvode_integrator.hpp), which cross-checks it. Both drive the identical
// right-hand side through IntegratedSystem.
#include <cstdint>
#include <memory>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/coefficients.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/state.hpp"

namespace storesep::core {

/// What an integrator integrates.
class IntegratedSystem {
 public:
  virtual ~IntegratedSystem() = default;
  /// Integrator inputs Pdot at (t, P) with the given "x" coefficients (App. C-I).
  virtual void Derivative(double t, const StateVector& P, const Coefficients& Cx,
                          StateVector* Pdot) = 0;
  /// Measured (rig) or model coefficients at (t, P).
  virtual AeroSample Sample(double t, const StateVector& P) = 0;
  /// Applies the state correction a data point's sample asks for
  /// (AeroSample::roll_override_rad) to P at time t, and maps the integrator's
  /// derivative history history[0..n) (derivatives of the uncorrected past)
  /// onto the corrected trajectory, so that a multistep method goes on with
  /// the history of one smooth trajectory (docs/integration.md, "State
  /// corrections"). Returns true if P changed. The integrator calls it at
  /// accepted data points only.
  virtual bool CorrectState(double /*t*/, const AeroSample& /*sample*/, StateVector* /*P*/,
                            StateVector* const* /*history*/, int /*n*/) {
    return false;
  }
  /// Number of event functions (constant for a run).
  virtual int EventCount() const { return 0; }
  /// Fills g[0..EventCount()) with functions of (t, P) that change sign where the
  /// right-hand side jumps (ejector cutoff, thrust onset, lanyard pull, ...),
  /// given the module flags latched so far. An integrator that locates roots
  /// stops there so that no step straddles a discontinuity.
  virtual void Events(double /*t*/, const StateVector& /*P*/, double* /*g*/) {}
  /// False once no event function can change sign after t (a cheap test:
  /// an integrator may then skip the event functions). Default: any events.
  virtual bool EventsPending(double /*t*/) const { return EventCount() > 0; }
  /// Events at the state of the Derivative call just made, at its time t and
  /// with coefficients Cx, from that call's conversion (no conversion of its
  /// own). False if the system cannot (the caller then calls Events).
  virtual bool EventsAtLastDerivative(double /*t*/, const Coefficients& /*Cx*/, double* /*g*/) {
    return false;
  }
  /// The same with the coefficients in force given, so that nothing is
  /// sampled (a rig would be asked to move): for an integrator that checks a
  /// step's ends with its own extrapolated coefficients. Default: Events.
  virtual void Events(double t, const StateVector& P, const Coefficients& /*Cx*/, double* g) {
    Events(t, P, g);
  }
  /// False if the event functions do not depend on the coefficients: an
  /// integrator then passes none and samples nothing for them.
  virtual bool EventsUseCoefficients() const { return true; }
  /// Latches the module flags at (t, P), as at an accepted point, for an
  /// integrator that stops inside a step where an event function changed
  /// sign (the ejector's stroke cut-off, docs/integration.md). Default:
  /// nothing to latch.
  virtual void Latch(double /*t*/, const StateVector& /*P*/, const Coefficients& /*Cx*/) {}
  /// While held, right-hand sides that switch by themselves at an event
  /// (an ejector's force at its stroke cut-off, a switch in time) keep the
  /// side they had at time t, so that a part step up to a located event
  /// integrates one smooth function.
  virtual void HoldSwitches(bool /*hold*/, double /*t*/) {}
};

enum class StepStatus { kOk, kNonFinite };

class TrajectoryIntegrator {
 public:
  virtual ~TrajectoryIntegrator() = default;
  /// Advances to the next accepted point. On kNonFinite nothing changes.
  virtual StepStatus Step() = 0;
  virtual double t() const = 0;
  virtual const StateVector& P() const = 0;
  /// The "x" coefficients in force at the current point.
  virtual const Coefficients& C() const = 0;
  /// The source left its data at the current point.
  virtual bool extrapolated() const = 0;
  /// The current point is a data (output) point.
  virtual bool at_data_point() const = 0;
  /// Accepted points so far (NPASS).
  virtual std::int64_t pass() const = 0;
  /// Current integration step, s (for a variable-step method, the last step).
  virtual double dt() const = 0;
  /// Resolution of the integrator's clock, s: times within a quarter of it are equal.
  virtual double tick_s() const = 0;
  /// Applies `sample`'s state correction at the current point as a data
  /// point's sample would have (IntegratedSystem::CorrectState), for a driver
  /// that measures after the integrator accepted the point (the 1968
  /// prediction). Returns true if the state changed; methods without state
  /// corrections return false.
  virtual bool CorrectCurrent(const AeroSample& /*sample*/) { return false; }
  /// Fig. 14 interval doubling; methods without it never allow it.
  virtual bool CanDouble(bool /*both*/) const { return false; }
  virtual void Double(bool /*both*/) {}
  /// Everything needed to continue exactly.
  virtual void Save(StateSnapshot* snapshot) const = 0;
  /// True if the last IntegratedSystem::Derivative call this integrator made
  /// was at exactly (t(), P()), so that the system may reuse what it computed
  /// there for the current point (Simulation keeps its conversion-module
  /// results). False if unknown.
  virtual bool last_derivative_at_current() const { return false; }
};

/// The integrator `integration.method` names, started at (t0, P0).
/// Throws std::invalid_argument for invalid integration settings.
std::unique_ptr<TrajectoryIntegrator> MakeIntegrator(IntegratedSystem* system,
                                                     const IntegrationConfig& config, double t0,
                                                     const StateVector& P0);

/// The integrator a snapshot was saved from, continuing from it.
/// Throws std::runtime_error for a snapshot no integrator recognises.
std::unique_ptr<TrajectoryIntegrator> RestoreIntegrator(IntegratedSystem* system,
                                                        const StateSnapshot& snapshot);

/// "adams_moulton", "cvode_adams", "cvode_bdf".
const char* IntegratorMethodName(IntegratorMethod method);

}  // namespace storesep::core
