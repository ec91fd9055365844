#pragma once
// Simple installation geometry for clearance (the client's checks before a
// move, Section 3.7) and contact (the virtual tunnel's store-ground system,
// Section 2.2.5): the store model as a capsule from nose to base, the sting as
// two capsules (roll face to knuckle, knuckle to the model base), the aircraft
// model as boxes fixed in its pylon axes at carriage, and the test-section
// walls as planes. Model-scale inches, rig axes.
#include <limits>
#include <string>

#include "storesep/rig/kinematics.hpp"
#include "storesep/rig/setup.hpp"

namespace storesep::rig {

struct Capsule {
  Vec3 a = Vec3::Zero();
  Vec3 b = Vec3::Zero();
  double radius = 0.0;
};

/// Distance from a capsule's surface to an axis-aligned box given in box
/// coordinates (p_box = R (p - origin)); negative when the capsule's axis is
/// inside the box or the surface overlaps it (then it is -radius at most:
/// penetration depth is not computed). Exact for the axis-to-box distance
/// (a convex function along the segment, minimised by golden-section search
/// to 1e-12 of the segment).
double CapsuleBoxDistance(const Capsule& c, const Box& box, const Mat3& R_box_R,
                          const Vec3& box_origin_R);

struct Clearance {
  static constexpr double kNone = std::numeric_limits<double>::infinity();
  double store_aircraft_in = kNone;  ///< store surface to the nearest aircraft box
  std::string store_nearest;         ///< that box's name
  double sting_aircraft_in = kNone;
  std::string sting_nearest;
  double nose_wall_in = kNone;   ///< nose tip to the nearest wall (Section 3.7 check)
  double store_wall_in = kNone;  ///< store surface to the nearest wall
  double sting_wall_in = kNone;
  std::string nose_wall_name;  ///< "left", "right", "top", "bottom"
};

class InstallationGeometry {
 public:
  /// `carriage` is the model pose at carriage (where the aircraft boxes are
  /// anchored; the boxes turn with its pitch-yaw part, the pylon axes).
  InstallationGeometry(const RigSetup& setup, const ModelPose& carriage);

  Clearance Evaluate(const InstallationPoints& pts) const;
  /// The pylon axes at carriage in rig axes: v_P = R_PR v_R.
  const Mat3& R_PR() const { return R_PR_; }
  const Vec3& carriage_cg_R_in() const { return carriage_cg_; }
  bool free_air() const { return boxes_.empty(); }

 private:
  std::vector<Box> boxes_;
  Mat3 R_PR_;
  Vec3 carriage_cg_;
  double half_width_, half_height_;
  double store_radius_, sting_radius_;
};

}  // namespace storesep::rig
