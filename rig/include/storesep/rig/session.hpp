#pragma once
// The closed-loop CTS positioning and input processing of Vol. II Fig. 8 on
// one rig connection: "Reset CTS" (station keeping), "Set CTS to IP" (the four
// carriage-positioning modes of Section 2.2.7), and the data point: store pose
// to rig coordinates (App. J, K), every limit checked before the move
// (Section 3.7 travel limits, the 2-in. nose wall clearance, sting clearance,
// the critical moment of the previous point), move, read, position tolerance
// (reposition until within it), balance static and dynamic limits, sting
// deflections and the deflection-change check (reposition), reduction to
// coefficients (App. B), and NOROLL (App. L). Every rig point is written to
// the record's /rig table as it happens. docs/rig.md, "The closed loop".
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/record.hpp"
#include "storesep/rig/geometry.hpp"
#include "storesep/rig/kinematics.hpp"
#include "storesep/rig/reduction.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/transport.hpp"

namespace storesep::rig {

/// What a /rig row records (the `event` column).
/// A limit of the pose a move would need (a travel limit, the nose-wall or
/// the sting clearance, Section 3.7): nothing was sent for it, and a pose
/// nearer the last point may be within. Mode "model" backs up and measures
/// nearer (model_captive.cpp); every other driver ends the run as for any
/// SourceFault.
class PoseLimitStop final : public core::SourceFault {
 public:
  using core::SourceFault::SourceFault;
};

enum class RigEvent {
  kStationKeeping = 1,        ///< Reset CTS
  kInitialPosition = 2,       ///< Set CTS to IP (each step of IP modes 1 and 2)
  kTrajectory = 3,            ///< a trajectory data point
  kRepositionTolerance = 4,   ///< a reading out of position tolerance: repositioned
  kRepositionDeflection = 5,  ///< the deflections changed too much: repositioned
  kLimitStop = 6,             ///< a limit met before a move: nothing sent
  kFault = 7,                 ///< the rig or the link failed
  kGrid = 8,                  ///< a grid or free-air point
  kPredictionMiss = 9,        ///< adaptive prediction: the point missed the band and is discarded
  kResume = 10,               ///< a resumed run moved the rig back to its last good point
};

/// The /rig auxiliary table (columns in order; docs/rig.md lists them).
core::AuxTableSpec RigTableSpec();
inline constexpr std::size_t kRigTableColumns = 63;

/// One row of /rig.
struct RigRow {
  double t_s = 0.0;
  RigEvent event = RigEvent::kTrajectory;
  double rig_time_s = 0.0;  ///< cumulative rig time after this point
  double move_s = 0.0, read_s = 0.0;
  int repositions = 0;
  RigCoordinates commanded, set;
  Loads6 gross;
  core::Coefficients coefficients;
  Deflections deflections;
  Vec3 target_cg_R_in = Vec3::Zero();
  protocol::Conditions conditions;
  protocol::Flags flags;
  GearMoments moments;
  double nose_wall_in = 0.0, sting_clearance_in = 0.0;
  double roll_error_deg =
      0.0;  ///< NOROLL: simulated minus actual model roll (App. L, Delta omega_TR)
  /// NOROLL 1-3: the correction of the simulated roll asked of the trajectory
  /// at this point (App. L: minus roll_error_deg when that reaches 0.25 deg), deg.
  double roll_reset_deg = 0.0;
  std::optional<core::Coefficients> predicted;  ///< adaptive prediction
  bool accepted = true;
  bool measured = true;  ///< false: nothing was read (a limit stop or a fault before reading)
  std::vector<double> ToValues() const;
};

/// DAP operator controls (Section 3.1): pause, continue, terminate. Polled by
/// the session before every move; safe to set from a signal handler.
struct OperatorControl {
  std::atomic<bool> pause{false};
  std::atomic<bool> terminate{false};
  /// While paused, a `conditions` request this often (real s) keeps the
  /// session: a rig server drops a silent connection after its idle timeout
  /// (storesep rigd: 60 s by default, docs/rig-protocol.md section 5).
  double keepalive_s = 10.0;
};

/// What one data point gave.
struct Measurement {
  core::Coefficients coefficients;
  RigRow row;
  ModelPose pose_estimate;  ///< the model's pose from the set coordinates and the deflections
  /// NOROLL 1-3 (App. L): the store roll omega_I (pitch-yaw-roll sequence of
  /// TOBODY) that makes the simulated roll the model's actual roll, rad; unset
  /// when the two differ by less than App. L's 0.25 deg. For the core's
  /// AeroSample::roll_override_rad.
  std::optional<double> roll_override_rad;
};

/// App. L: the simulated roll is not reset while it is within this of the
/// model's ("If (Delta omega_TR < 0.25)" bypass), deg.
inline constexpr double kNorollResetThresholdDeg = 0.25;

/// The touch job (Section 3.7): the carriage pose (rig axes) from the touch
/// point's coordinates, with the air-off sting deflection the model's weight
/// causes there (App. K's solution with the report's kinematics).
struct TouchJob {
  ModelPose carriage;
  Deflections deflections;
};
TouchJob RunTouchJob(const RigSetup& setup, const CtsKinematics& kin,
                     const BalanceReduction& reduction);

class RigSession {
 public:
  /// `sink` (may be null) gets the /rig rows as AppendAux(table, ...); it
  /// must have begun with RigTableSpec() at index `table`. The carriage
  /// attitude (rig axes) is the deck's; for grids, the touch point's.
  RigSession(const RigSetup& setup, std::unique_ptr<RigClient> client, core::RecordSink* sink,
             std::size_t table);

  /// hello; conditions. Throws core::SourceFault on any failure.
  void Connect();
  /// The tunnel's Mach must match `mach` within the setup's tolerance; sets
  /// the aircraft angle of attack. Throws core::SourceFault.
  void CheckConditions(double mach, double aircraft_alpha_deg);
  /// The carriage attitude the trajectory starts from (rig axes = flight
  /// axes). Without it, the touch point's.
  void SetCarriageAttitude(const Mat3& R_BR);
  /// The initial position of the trajectory (normally carriage: the default).
  void SetInitialPosition(const ModelPose& ip) { ip_ = ip; }
  /// Reset CTS: to station keeping (the initial position plus the setup's offset).
  void ResetCts();
  /// Set CTS to IP by the setup's mode, deflections included.
  void SetCtsToIp();

  /// A trajectory data point at the store state in `query` (App. J, K, B).
  /// Throws core::SourceFault (with which limit or fault and when). Writes
  /// the /rig rows of repositions and faults; the point's own row is written
  /// too unless `defer_row` (the adaptive driver writes it after deciding).
  Measurement MeasureAt(const core::AeroQuery& query, bool defer_row = false);
  /// A resumed run (captive --resume): reads where the rig is, then moves
  /// it back to the last good point's command (the restored last command),
  /// staged and checked like any move, and writes a kResume row. `target` is
  /// the store's pose there, for the row and the clearance checks. Throws
  /// core::SourceFault. Nothing to do before any command was sent.
  void ReturnToLastPoint(const ModelPose& target, double t_s);
  /// The session state a resumed run needs to command, check and count as
  /// the uninterrupted one would (keys "rig.*"; docs/file-formats.md).
  void Save(core::StateSnapshot* snapshot) const;
  /// Restores what Save wrote; throws std::runtime_error for a snapshot
  /// without it.
  void Restore(const core::StateSnapshot& snapshot);

  /// A grid point at a model pose (rig axes). Throws core::SourceFault.
  Measurement MeasurePose(const ModelPose& target, RigEvent event, double t_s);
  /// Writes a row to the record (no-op without a sink).
  void WriteRow(const RigRow& row);

  /// The model's pose for a trajectory state (App. J and K: carriage plus
  /// 12 lambda times the flight-axis displacement plus the box inputs; the
  /// attitude to the wind).
  ModelPose TargetPose(const core::AeroQuery& q) const;

  void set_operator(OperatorControl* op) { operator_ = op; }
  /// Messages say "at LABEL" instead of "at t = ..." while set (grid points).
  void set_grid_label(std::string label) { grid_label_ = std::move(label); }
  const std::string& rig_name() const { return rig_name_; }
  const protocol::Conditions& conditions() const { return conditions_; }
  const ModelPose& carriage() const { return carriage_; }
  const CtsKinematics& kinematics() const { return kin_; }
  const BalanceReduction& reduction() const { return red_; }
  const InstallationGeometry& geometry() const { return *geometry_; }
  const RigSetup& setup() const { return setup_; }
  RigClient& client() { return *client_; }

  std::int64_t points() const { return points_; }  ///< readings
  std::int64_t moves() const { return client_->moves_sent(); }
  std::int64_t repositions() const { return repositions_; }
  double rig_time_s() const { return rig_time_s_; }
  /// The largest NOROLL roll discrepancy seen, deg.
  double max_roll_error_deg() const { return max_roll_error_deg_; }

 private:
  [[noreturn]] void Fault(RigRow row, const std::string& message);
  /// A row for a command at `target` before (or without) a reading.
  RigRow UnreadRow(const RigCoordinates& cmd, const ModelPose& target, double t_s,
                   RigEvent event) const;
  /// Limits, nose clearance, sting clearance for a command: throws a
  /// SourceFault (and writes a kLimitStop row) before anything is sent.
  void CheckBeforeMove(const RigCoordinates& cmd, const ModelPose& target, double t_s,
                       const char* what);
  RigCoordinates Command(const ModelPose& target,
                         const std::optional<core::PitchYawRoll>& report_attitude) const;
  /// Move to `cmd` for `target`, read, reposition until within tolerance and
  /// until the deflections settle, reduce.
  Measurement Execute(const ModelPose& target,
                      const std::optional<core::PitchYawRoll>& report_attitude, RigEvent event,
                      double t_s, bool defer_row);
  void PollOperator(double t_s);
  /// Sends `cmd`, as a series of smaller moves if it is a large step from the
  /// last command (LoopConfig::max_step_deg, max_step_in), each checked before
  /// it is sent. Returns the rig time. Throws what RigClient::Move throws.
  /// With StraightMoves() the rig moves all drives together along the
  /// straight line: the same intermediate poses are checked, one move is sent.
  double StagedMove(const RigCoordinates& cmd, const ModelPose& target, double t_s);
  /// Model prediction with loop.prediction.model_straight_moves.
  bool StraightMoves() const;
  /// "at t = 0.3120 s", or "at grid point ..." while a grid label is set.
  std::string At(double t_s) const;

  RigSetup setup_;
  std::unique_ptr<RigClient> client_;
  core::RecordSink* sink_;
  std::size_t table_;
  CtsKinematics kin_;
  BalanceReduction red_;
  std::unique_ptr<InstallationGeometry> geometry_;
  ModelPose carriage_;
  std::optional<ModelPose> ip_;
  double position_scale_;  ///< 12 lambda: ft full scale to in. model (App. K)
  Vec3 box_;               ///< (0, Delta Y_c, Delta Z_c)
  std::string rig_name_;
  protocol::Conditions conditions_;
  Deflections defl_;
  ReportDeflections report_defl_;
  std::optional<double> last_roll_;
  std::optional<RigCoordinates> last_cmd_;   ///< the last move sent
  double noroll_roll_ = 0.0;                 ///< the rig roll held with NOROLL >= 1, rad
  std::optional<std::string> pending_stop_;  ///< critical moment: stop before the next move
  OperatorControl* operator_ = nullptr;
  std::string grid_label_;
  std::int64_t points_ = 0;
  std::int64_t repositions_ = 0;
  double rig_time_s_ = 0.0;
  double max_roll_error_deg_ = 0.0;
};

/// The rig as the trajectory core's aero source (Sampling::kDataCycle): every
/// Evaluate is one data point on the rig.
class RigAeroSource final : public core::AeroSource {
 public:
  RigAeroSource(RigSession* session, std::string url);
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return "rig"; }
  std::string Describe() const override;

 private:
  RigSession* session_;
  std::string url_;
};

}  // namespace storesep::rig
