#pragma once
// The safety judgment of one sweep case's trajectory (docs/sweep.md, "Safety
// judgment"; keep the two in agreement): clearance from the aircraft's boxes
// or from carriage, attitude limits, no return toward the aircraft.
#include <array>
#include <cstdint>
#include <limits>

#include "storesep/core/config.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/trajectory_point.hpp"
#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/study.hpp"

namespace storesep::sweep {

/// Judges recorded points as docs/sweep.md says: fills every CaseResult field
/// but case_index, inputs and trajectory. `store` gives the nose and tail
/// positions at carriage (x_cg_ft, length_ft).
class SafetyJudge {
 public:
  SafetyJudge(const SafetyCriteria& criteria, const core::StoreConfig& store);
  void Add(const core::TrajectoryPoint& point);
  void Finish(const core::Termination& termination, CaseResult* result) const;

 private:
  double Clearance(const core::TrajectoryPoint& p) const;

  const SafetyCriteria& c_;
  core::Vec3 nose0_P_ft_, tail0_P_ft_;
  std::int64_t points_ = 0;
  double min_c_ = std::numeric_limits<double>::infinity();
  double t_min_c_ = std::numeric_limits<double>::quiet_NaN();
  double last_c_ = 0.0, last_t_ = 0.0, last_sep_ = 0.0;
  std::array<double, 3> peak_{};  ///< pitch, yaw, roll, deg
  double lowest_z_ft_ = 0.0;      ///< running maximum of the cg's Z_P (+ down)
  double worst_return_ft_ = 0.0, t_return_s_ = 0.0;
  std::array<double, 3> t_attitude_{};
  bool attitude_failed_[3] = {false, false, false};
};

}  // namespace storesep::sweep
