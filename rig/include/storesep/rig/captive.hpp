#pragma once
// Closed-loop captive trajectories on a rig (Vol. II Fig. 8, Section 3.1):
// Reset CTS, Set CTS to IP, then the trajectory, either with the deck's fixed
// data cycle (the trajectory core samples the rig every K_int integrations,
// with multiple-pass integration and pseudo data in between, Section 3.5) or
// with the 1968 report's coefficient prediction (Section 3.3): a straight-line
// prediction of each coefficient over an adaptive prediction interval, a
// measured point inside the acceptance band is a hit, a miss discards the
// interval and re-integrates it from the last good state with a halved
// interval; a run of hits doubles it. The record gets every trajectory point,
// every rig point (/rig) as it happens, the termination (which limit, when)
// and the resumable snapshot at the last good point.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "storesep/core/config.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/rig/model_captive.hpp"
#include "storesep/rig/session.hpp"
#include "storesep/rig/setup.hpp"

namespace storesep::rig {

/// A deck that does not fit the installation (different store reference
/// data, a carriage attitude or angle of attack the touch point does not
/// have). Throws SetupError naming both files.
void CheckDeckAgainstSetup(const core::RunConfig& config, const std::string& deck_name,
                           const RigSetup& setup);

/// The per-trajectory choices of a deck's [rig] tables (kinematics, noroll,
/// ip_mode, [rig.prediction]; core::RigRunConfig) over the setup's: what a
/// deck sets replaces the setup file's value, what it leaves unset stays.
/// (`rig.setup` names the setup file itself; the caller loads it.) Throws
/// SetupError naming `deck_name` if the result is not a valid setup.
RigSetup ApplyDeckRigChoices(const RigSetup& setup, const core::RigRunConfig& deck,
                             const std::string& deck_name);

struct CaptiveOptions {
  std::string url;  ///< the rig URL, for the record
  OperatorControl* control = nullptr;
  std::function<void(double, double)> progress;  ///< (t, t_final) at recorded points
  /// The fitted model of rig.prediction.mode = "model" (model_captive.hpp);
  /// not owned. Required in that mode, unused in the others.
  const PredictionModel* model = nullptr;
  /// Resume (captive --resume): the snapshot of the record's last good point
  /// (core::ReadForResume) and the points the record keeps. The sink has
  /// begun already; the rig is moved back to that point, then the run goes
  /// on as the uninterrupted one would. Every prediction mode; mode
  /// "model" needs the record's `model` again.
  const core::StateSnapshot* resume = nullptr;
  std::size_t resumed_points = 0;
};

struct CaptiveResult {
  core::Termination termination;
  std::size_t points = 0;       ///< trajectory points recorded
  std::int64_t passes = 0;      ///< integration passes
  std::int64_t rig_points = 0;  ///< balance readings
  std::int64_t moves = 0;       ///< moves sent
  std::int64_t repositions = 0;
  std::int64_t prediction_hits = 0;    ///< adaptive: accepted intervals
  std::int64_t prediction_misses = 0;  ///< adaptive, model: discarded intervals
  double rig_time_s = 0.0;             ///< simulated (or real) tunnel time
  double max_roll_error_deg = 0.0;     ///< NOROLL
  std::string rig_name;
  bool has_last = false;
  core::TrajectoryPoint last;
};

/// The record header RunCaptive writes (deck, integrator and rig settings,
/// the /rig table and, in mode "model", /model_bias), for a resumed run's
/// writer. Throws as RunCaptive does for an unusable configuration.
core::RecordHeader CaptiveRecordHeader(const core::RunConfig& config, const std::string& deck_toml,
                                       const RigSetup& setup, const CaptiveOptions& options);

/// Runs a captive trajectory. The deck's [rig] choices (`config.rig`) apply
/// over `setup`'s (ApplyDeckRigChoices). `sink` gets the header (with the
/// /rig table) at once, every point and Finish; it may be null. Never throws
/// for a rig fault (the result's termination says what happened, kAborted);
/// throws std::invalid_argument for an unusable configuration (NOROLL 1-3
/// with a CVODE integrator: its state correction is the Adams-Moulton one's)
/// and SetupError for [rig] choices the setup cannot take.
CaptiveResult RunCaptive(const core::RunConfig& config, const std::string& deck_toml,
                         const RigSetup& setup, std::unique_ptr<RigClient> client,
                         core::RecordSink* sink, const CaptiveOptions& options = {});

}  // namespace storesep::rig
