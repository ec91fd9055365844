#pragma once
// The virtual tunnel: a simulated Tunnel 4T with its CTS (Vol. II Section 2),
// speaking rig protocol v1 as a LineHandler (in process for `sim:` URLs, or
// behind RigServer for `storesep rigd`). It models the six drives (Section
// 2.2.2 velocities, the proportional band and threshold of Section 2.2.3,
// settling and data-acquisition dwell), positioning and readout error, the
// physical CTS chain with sting deflections in equilibrium with the loads,
// balance loads from the flow-field library's analytic fields at the model's
// actual pose (plus model weight and seeded scatter), the store-ground system
// (store or sting touching the aircraft boxes or a wall), e-stop, and fault
// injection. docs/rig.md, "Virtual tunnel".
#include <cstdint>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/rig/geometry.hpp"
#include "storesep/rig/kinematics.hpp"
#include "storesep/rig/protocol.hpp"
#include "storesep/rig/reduction.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/transport.hpp"

namespace storesep::rig {

class VirtualTunnel final : public LineHandler {
 public:
  /// The field comes from config.field_config / field_name (flowfield's
  /// MakeFlowFieldAeroSource). Throws SetupError for an unusable field file.
  explicit VirtualTunnel(VirtualTunnelConfig config);
  /// With a given field (tests): any aero source evaluated at the model's pose.
  VirtualTunnel(VirtualTunnelConfig config, std::shared_ptr<const core::AeroSource> field);

  Reply Handle(std::string_view line) override;

  struct Stats {
    std::int64_t requests = 0;  ///< lines handled
    std::int64_t bad_requests = 0;
    std::int64_t moves =
        0;  ///< accepted move requests (executed, also those that stopped on contact)
    std::int64_t refused_moves = 0;  ///< refused before moving (limit, e-stop or ground latched)
    std::int64_t reads = 0;
    double rig_time_s = 0.0;  ///< moves, settling, dwell and alpha changes
  };
  Stats stats() const;
  /// Every move command the tunnel executed, in order.
  std::vector<RigCoordinates> move_log() const;
  /// Requests in order (their command names; "?" for a bad request).
  std::vector<std::string> request_log() const;

  /// The model's true pose now (with the deflections in equilibrium).
  ModelPose actual_pose() const;
  /// The carriage pose the tunnel's aircraft is anchored at (true).
  ModelPose carriage() const;
  /// The query the field is asked at a model pose (the tunnel's conversion
  /// from rig axes to the flight and pylon axes, docs/rig.md).
  core::AeroQuery QueryAt(const ModelPose& pose) const;
  /// Noise-free gross balance loads at a pose with given deflections' effect
  /// already in the pose.
  Loads6 GrossLoadsAt(const ModelPose& pose) const;
  const VirtualTunnelConfig& config() const { return config_; }
  const CtsKinematics& kinematics() const { return kin_; }
  /// The field's description.
  std::string DescribeField() const;

 private:
  Reply HandleLocked(std::string_view line);
  /// `straight`: all drives together along the straight line (protocol
  /// move member "path"); otherwise each drive independently.
  std::string DoMove(const RigCoordinates& target, bool straight);
  std::string DoRead();
  /// Deflections in equilibrium with the loads at the drive positions `actual`.
  Deflections Equilibrium(const RigPose& actual, const Deflections& start) const;
  /// Time (rig s) axis i takes to move `distance` and its position at time t.
  double AxisTime(int axis, double distance) const;
  double AxisPosition(int axis, double from, double to, double t) const;
  double ReadoutError(int axis, double position) const;
  double FullScale(int axis) const;
  void Sleep(double rig_s) const;

  mutable std::mutex mutex_;
  VirtualTunnelConfig config_;
  std::shared_ptr<const core::AeroSource> field_;
  CtsKinematics kin_;
  BalanceReduction reading_;   ///< what the balance reads (as the installation zeroes it)
  BalanceReduction physical_;  ///< the true loads on the sting (weight never zeroed)
  ModelPose carriage_;
  std::unique_ptr<InstallationGeometry> geometry_;
  double to_model_ = 0.0;  ///< ft full scale to in. model
  double U_fps_ = 0.0;
  core::Mat3 R_PF_;

  RigCoordinates commanded_, actual_, reported_;
  Deflections deflection_;
  double alpha_deg_ = 0.0;
  bool ground_ = false, estop_ = false;
  std::optional<Axis> limit_;
  Stats stats_;
  std::vector<RigCoordinates> move_log_;
  std::vector<std::string> request_log_;
  std::mt19937_64 rng_;  ///< the readout error's phases and biases, drawn once
  /// Keys of the move and reading noise (virtual_tunnel.cpp, NoiseKey).
  std::int64_t same_command_moves_ = 0;
  std::int64_t reads_since_move_ = 0;
  std::array<double, 6> readout_phase_{};
  std::array<double, 6> readout_bias_{};
};

}  // namespace storesep::rig
