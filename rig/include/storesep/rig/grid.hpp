#pragma once
// Grid and free-air tests on a CTS rig (Vol. II Section 4): a schedule of store
// positions and attitudes relative to the aircraft, in flight, pylon or
// aircraft axes (full scale, relative to carriage), run point by point on the
// rig and reduced to coefficients; the result is a grid set in the flowfield
// library's format (DESIGN.md section 6), each point at the model's actual
// pose (the rig as set plus the sting deflections). A free-air schedule (no
// aircraft model in the tunnel) rotates the store in pitch, yaw and roll.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storesep/core/record.hpp"

#include "storesep/flowfield/grid_set.hpp"
#include "storesep/rig/session.hpp"

namespace storesep::rig {

struct GridPosition {
  double x_ft = 0.0, y_ft = 0.0, z_ft = 0.0;  ///< cg from carriage, schedule axes, full scale
  double dpsi_deg = 0.0, dtheta_deg = 0.0,
         dphi_deg = 0.0;  ///< Euler yaw, pitch, roll to those axes
  std::int64_t run = 1;
  std::int64_t ndx = 1;
};

struct GridSchedule {
  std::string path;
  std::string title;
  flowfield::GridAxisSystem axes = flowfield::GridAxisSystem::kPylon;
  bool free_air = false;
  std::vector<GridPosition> points;
};

/// Reads a schedule (TOML: title, axes, free_air, [[sweep]] Cartesian products
/// and [[point]] single points; docs/rig.md, "Grid schedules"). Throws
/// SetupError naming file, line and key.
GridSchedule LoadGridSchedule(const std::string& path);

/// Rotation from flight axes into the schedule's axes (R_GF: v_G = R_GF v_F):
/// pylon axes from the carriage attitude's pitch and yaw, aircraft axes
/// TME(alpha, 0, 0, 1), flight axes the identity.
Mat3 GridAxesFromFlight(flowfield::GridAxisSystem axes, const ModelPose& carriage,
                        double alpha_deg);

/// The model pose (rig axes) of a grid position and back.
ModelPose GridToRig(const GridPosition& g, const Mat3& R_GF, const ModelPose& carriage,
                    double scale_in_per_ft, const Vec3& box_in);
flowfield::GridPoint RigToGrid(const ModelPose& pose, const Mat3& R_GF, const ModelPose& carriage,
                               double scale_in_per_ft, const Vec3& box_in);

/// Whether the CTS of `setup` can set pylon-axis grid position `g` air off
/// (the exact inverse with the carriage's deflection, within the travel
/// limits): std::nullopt if so, else the drive and its limit in words. Air-on
/// deflections and clearances are the grid run's own checks.
class GridReach {
 public:
  explicit GridReach(const RigSetup& setup);
  std::optional<std::string> Check(const GridPosition& g) const;

 private:
  const RigSetup& setup_;
  CtsKinematics kin_;
  TouchJob touch_;
  Mat3 R_GF_;
};

struct GridResult {
  flowfield::GridSet set;
  bool complete = true;
  std::string reason;  ///< why it stopped early, if it did
  std::int64_t rig_points = 0;
  std::int64_t moves = 0;
  double rig_time_s = 0.0;
};

/// Runs the schedules in order on a connected session (Connect is called
/// here; the rig goes to station keeping first). A rig fault ends the run:
/// the set holds the points measured before it and `complete` is false.
/// Every rig point goes to the session's sink as it happens (its /rig table).
GridResult RunGrid(const std::vector<GridSchedule>& schedules, RigSession* session,
                   const std::string& url);

/// The header of a grid run's rig record: a trajectory record without
/// trajectory points whose /rig table (RigTableSpec, at index 0) gets every
/// rig point of the run as it happens, so that a killed run keeps them
/// (docs/rig.md, "Grid runs"). The schedules' text stands in the deck's place.
core::RecordHeader GridRecordHeader(const std::vector<GridSchedule>& schedules,
                                    const RigSetup& setup, const std::string& url);

/// How a grid run ended, for its rig record: kEndTime ("grid complete: N
/// points") or kAborted with the reason.
core::Termination GridTermination(const GridResult& result);

}  // namespace storesep::rig
