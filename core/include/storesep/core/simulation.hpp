#pragma once
// One trajectory run: the trajectory model (App. A, C-J) integrated by the
// Adams-Moulton scheme (Section 3.5) against an aero source, with the output
// processing, termination checks and STEP option of Section 3.6, feeding a
// record sink point by point.
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/integrator.hpp"
#include "storesep/core/model.hpp"
#include "storesep/core/record.hpp"

namespace storesep::core {

struct RunSummary {
  Termination termination;
  std::size_t points = 0;        ///< points recorded
  std::int64_t passes = 0;       ///< integration passes (NPASS)
  std::int64_t aero_samples = 0; ///< calls of the aero source
  std::int64_t derivative_evaluations = 0;
  /// Time of the first point at which the aero source left its data, if any.
  double first_extrapolated_t_s = std::numeric_limits<double>::quiet_NaN();
  double step_doubled_at_s = std::numeric_limits<double>::quiet_NaN();
  /// Staged release: when a rail's forward hook left (X_P,1) and when the
  /// restraint ended (NaN: never, or no restraint).
  double initial_release_s = std::numeric_limits<double>::quiet_NaN();
  double release_s = std::numeric_limits<double>::quiet_NaN();
};

/// The integrator settings written into records (method, dt_s, kint, ...).
std::vector<std::pair<std::string, std::string>> IntegratorSettings(const RunConfig& config);

class Simulation final : public IntegratedSystem {
 public:
  /// A run from release. `aero` must outlive the simulation.
  /// `overrides` substitute test-peculiar modules for standard ones (modules.hpp).
  Simulation(const RunConfig& config, const AeroSource& aero, ModuleOverrides overrides = {});
  Simulation(const RunConfig& config, const AeroSource&& aero,
             ModuleOverrides overrides = {}) = delete;  // would dangle
  /// A run resumed from a snapshot written by Save (the same config, source
  /// and overrides continue it exactly as the uninterrupted run).
  Simulation(const RunConfig& config, const AeroSource& aero, const StateSnapshot& snapshot,
             ModuleOverrides overrides = {});

  /// Integrates to t_final or a termination criterion. Calls sink->Begin with
  /// `header` (integrator settings filled in if empty), records the current
  /// point if `record_first`, then every data point (every pass if the deck
  /// says so) and the last point, each followed by sink->AppendSnapshot with
  /// the state there, and finally sink->Finish with the snapshot. `sink` may
  /// be null. A run resumed from a snapshot passes record_first = false (its
  /// point is in the record already).
  RunSummary Run(RecordSink* sink, RecordHeader header, bool record_first = true);

  /// One integration pass with its commit and STEP check; false if the state
  /// became non-finite (nothing changed). For tests and benchmarks.
  bool Step();

  double t() const { return integrator_->t(); }
  const StateVector& P() const { return integrator_->P(); }
  const TrajectoryModel& model() const { return model_; }
  const TrajectoryIntegrator& integrator() const { return *integrator_; }
  const ModuleFlags& flags() const { return flags_; }
  const RunSummary& summary() const { return summary_; }

  /// Called at every recorded point with (t, t_final), for progress displays.
  void SetProgress(std::function<void(double, double)> progress) { progress_ = std::move(progress); }

  /// Applies a sample's state correction (AeroSample::roll_override_rad) at
  /// the current point, as a data point's sample does inside the integrator,
  /// for a driver that measures after the point was accepted (the rig's 1968
  /// prediction). Module flags are latched again at the corrected state.
  /// Returns true if the state changed (false during the integrator's start,
  /// without a correction, or with an integrator that has none).
  bool ApplyCorrection(const AeroSample& sample);

  /// The current point's record columns.
  TrajectoryPoint CurrentPoint() const;
  /// Everything needed to resume exactly.
  void Save(StateSnapshot* snapshot) const;

  // IntegratedSystem
  void Derivative(double t, const StateVector& P, const Coefficients& Cx,
                  StateVector* Pdot) override;
  AeroSample Sample(double t, const StateVector& P) override;
  /// App. L's roll reset: TOBODY = TME(nu_I, eta_I, omega_override, 1), as
  /// R_x(omega_override - omega_I) TOBODY (the first row, P10, P13, P16, is
  /// unchanged; the report updates P11, P12, P14, P15, P17, P18). The
  /// history's TOBODY derivatives are rolled the same way: they become the
  /// derivatives of the rolled past R_x TOBODY(t).
  bool CorrectState(double t, const AeroSample& sample, StateVector* P,
                    StateVector* const* history, int n) override;
  int EventCount() const override { return TrajectoryModel::kEventCount; }
  void Events(double t, const StateVector& P, double* g) override;
  void Events(double t, const StateVector& P, const Coefficients& Cx, double* g) override;
  void Latch(double t, const StateVector& P, const Coefficients& Cx) override;
  bool EventsUseCoefficients() const override;
  bool EventsPending(double t) const override { return model_.EventsPending(t, flags_); }
  bool EventsAtLastDerivative(double t, const Coefficients& Cx, double* g) override;
  void HoldSwitches(bool hold, double t) override {
    flags_.hold_switches = hold;
    flags_.hold_t_s = t;
  }

 private:
  /// Termination check at the current point; returns true and fills `out` if the run ends.
  bool CheckTermination(Termination* out) const;
  /// The same, without the call while no bound is set and t_final is not reached.
  bool Ended(Termination* out) const {
    return (has_bounds_ || t() >= t_end_s_) && CheckTermination(out);
  }
  /// Conversion-module results at the current point: those of the
  /// integrator's last derivative evaluation if it was there
  /// (TrajectoryIntegrator::last_derivative_at_current), else a Convert.
  const Kinematics& CurrentKinematics() const;
  /// After the integrator moved to a new current point: CurrentKinematics may
  /// reuse the last derivative evaluation's results if the integrator says
  /// they are the point's (asked only when they are needed).
  void NoteCurrentPoint() {
    current_k_ = nullptr;
    current_pending_ = true;
  }

  TrajectoryModel model_;
  const AeroSource& aero_;
  std::string label_;
  ModuleFlags flags_;
  bool step_done_ = false;
  RunSummary summary_;
  std::unique_ptr<TrajectoryIntegrator> integrator_;
  std::function<void(double, double)> progress_;
  // The conversion-module results of the last sampled state: the derivative at
  // an accepted point is evaluated at the state just sampled, so Convert runs
  // once for both.
  double sampled_t_ = std::numeric_limits<double>::quiet_NaN();
  StateVector sampled_P_ = StateVector::Zero();
  Kinematics sampled_k_;
  // The conversion-module results of the last derivative evaluation (its own
  // Convert into converted_k_, or sampled_k_), and those of the current point
  // once known (null: not yet). A Sample or Derivative call forgets the latter.
  Kinematics converted_k_;
  const Kinematics* derivative_k_ = nullptr;
  mutable Kinematics current_converted_k_;
  mutable const Kinematics* current_k_ = nullptr;
  mutable bool current_pending_ = false;  ///< derivative_k_ may be the current point's
  /// CheckTermination's end time: t_final less a quarter tick (the clock is exact in ticks).
  double t_end_s_ = 0.0;
  /// A miss-distance or attitude bound is set (CheckTermination at every point).
  bool has_bounds_ = false;
};

}  // namespace storesep::core
