#pragma once
// What the captive drivers share (captive.cpp: the open loop, the fixed data
// cycle and the 1968 prediction; model_captive.cpp: the model prediction).
// Not API.
#include <string>

#include "storesep/core/model.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/rig/captive.hpp"
#include "storesep/rig/session.hpp"

namespace storesep::rig::internal {

/// Lets the captive runner begin the record before the Simulation exists
/// (the Reset CTS and Set CTS to IP rows go in first); the Simulation's own
/// Begin is then ignored.
class EarlySink final : public core::RecordSink {
 public:
  explicit EarlySink(core::RecordSink* inner) : inner_(inner) {}
  void Begin(const core::RecordHeader& header) override {
    if (begun_) return;
    begun_ = true;
    if (inner_) inner_->Begin(header);
  }
  void Append(const core::TrajectoryPoint& point) override {
    ++points_;
    if (inner_) inner_->Append(point);
  }
  void Finish(const core::Termination& t, const core::StateSnapshot& s) override {
    if (inner_) inner_->Finish(t, s);
  }
  void AppendAux(std::size_t table, const std::vector<double>& row) override {
    if (inner_) inner_->AppendAux(table, row);
  }
  /// The driver's snapshot plus the session's state (RigSession::Save).
  void AppendSnapshot(const core::StateSnapshot& snapshot) override {
    if (!inner_) return;
    core::StateSnapshot s = snapshot;
    if (session_) session_->Save(&s);
    inner_->AppendSnapshot(s);
  }
  std::size_t points() const { return points_; }
  void set_session(const RigSession* session) { session_ = session; }
  /// A resumed run counts the points its record holds already.
  void set_points(std::size_t points) { points_ = points; }

 private:
  core::RecordSink* inner_;
  const RigSession* session_ = nullptr;
  bool begun_ = false;
  std::size_t points_ = 0;
};

/// The core's end checks (Simulation::CheckTermination) for the drivers that
/// step the Simulation themselves.
bool EndReached(const core::Simulation& sim, const core::RunConfig& c, core::Termination* out);

/// The session's counts into the result.
void Fill(CaptiveResult* r, const RigSession& s);

/// One captive run's shared state, for the trajectory stages.
struct CaptiveRun {
  const core::RunConfig& cfg;  ///< with the sampling the driver needs
  const RigSetup& setup;       ///< the deck's [rig] choices applied
  const CaptiveOptions& options;
  const core::RecordHeader& header;
  EarlySink& early;
  RigSession& session;
  CaptiveResult& result;
  /// The deck's data cycle, K_int integration steps (before a driver's own
  /// sampling replaced it): mode "model" records model points at it.
  int data_cycle_steps = 1;

  /// Ends the run: result, counts, the record's termination and snapshot.
  void Finish(const core::Termination& t, const core::StateSnapshot& snapshot);
  /// Ends a resumed run that could not go on (the rig failed while
  /// resuming): the result says why, the record is left unfinished, as it
  /// was, so that it can be resumed again.
  void LeaveUnfinished(const core::Termination& t);
  /// A fault before the first trajectory point.
  void FinishBeforeFirstPoint(const core::SourceFault& fault, double t0_s, const char* where);
};

core::Termination Aborted(const std::string& why, double t_s);
/// The state became non-finite after the last good point at t_j.
core::Termination NonFinite(double t_j_s);
/// The store's query at the simulation's current state.
core::AeroQuery QueryNow(const core::Simulation& sim);
/// A trajectory reading a prediction accepted: its /rig row, the hit count,
/// and NOROLL 1-3's roll reset (App. L: the simulated roll set to the
/// model's at the measured point, as the fixed cycle does in the integrator).
void AcceptRow(CaptiveRun& run, core::Simulation* sim, Measurement& m);
/// A miss: its /rig row (event 9, not accepted) and the miss count.
void RejectRow(CaptiveRun& run, Measurement& m);

/// Before a resumed run goes on: the rig back at the last good point. False
/// (the record left unfinished, resumable) if it could not get there.
bool ReturnToLastPoint(CaptiveRun& run, const core::Simulation& sim);

/// Mode "model" (model_captive.cpp); `q0` is the release state's query.
void RunModelPrediction(CaptiveRun& run, const core::AeroQuery& q0);
/// Mode "model" continued from `run.options.resume`, the snapshot of its
/// last good rig point (the session's state restored and the loop reopened).
void ResumeModelPrediction(CaptiveRun& run);

/// The /model_bias table (index 1 of a model-mode record): per trajectory
/// point its source and the bias in force.
core::AuxTableSpec ModelBiasTableSpec();

}  // namespace storesep::rig::internal
