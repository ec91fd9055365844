// The safety judgment of a sweep case (safety.hpp). The criteria are
// specified in docs/sweep.md ("Safety judgment").
#include "storesep/sweep/safety.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

namespace storesep::sweep {

using core::Column;
using core::StoreConfig;
using core::Termination;
using core::TrajectoryPoint;
using core::Vec3;

namespace {

/// Distance from point x to an axis-aligned box (0 inside), ft.
double PointBoxDistance(const Vec3& x, const AircraftBox& box) {
  const Vec3 outside = (box.min_P_ft - x).cwiseMax(x - box.max_P_ft).cwiseMax(0.0);
  return outside.norm();
}

/// Iterations of the ternary search along the store axis: each keeps 2/3 of
/// the interval, so 80 reach (2/3)^80 = 8e-15 of the store length.
constexpr int kSegmentSearchIterations = 80;

/// Distance from the segment a-b to a box. The distance to a convex set is a
/// convex function of the point, hence of the parameter along the segment:
/// a ternary search finds its minimum.
double SegmentBoxDistance(const Vec3& a, const Vec3& b, const AircraftBox& box) {
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < kSegmentSearchIterations; ++i) {
    const double m1 = lo + (hi - lo) / 3.0, m2 = hi - (hi - lo) / 3.0;
    if (PointBoxDistance(a + m1 * (b - a), box) <= PointBoxDistance(a + m2 * (b - a), box)) {
      hi = m2;
    } else {
      lo = m1;
    }
  }
  const double s = 0.5 * (lo + hi);
  return std::min({PointBoxDistance(a, box), PointBoxDistance(b, box),
                   PointBoxDistance(a + s * (b - a), box)});
}

Vec3 Columns3(const TrajectoryPoint& p, Column first) {
  const auto i = static_cast<std::size_t>(first);
  return Vec3(p.values[i], p.values[i + 1], p.values[i + 2]);
}

/// Points within this of clearance_time_s count as at or after it: the
/// recorded times are multiples of dt and carry roundoff (s).
constexpr double kTimeSlack_s = 1e-9;

}  // namespace

SafetyJudge::SafetyJudge(const SafetyCriteria& criteria, const StoreConfig& store)
    : c_(criteria),
      nose0_P_ft_(store.x_cg_ft, 0.0, 0.0),
      tail0_P_ft_(store.x_cg_ft - store.length_ft, 0.0, 0.0) {}

double SafetyJudge::Clearance(const TrajectoryPoint& p) const {
  const Vec3 d_nose = Columns3(p, Column::kNoseXP), d_tail = Columns3(p, Column::kTailXP);
  if (c_.aircraft.empty()) {
    // Separation from carriage: the least displacement of nose, cg and tail.
    return std::min({Columns3(p, Column::kXP).norm(), d_nose.norm(), d_tail.norm()});
  }
  const Vec3 nose = nose0_P_ft_ + d_nose, tail = tail0_P_ft_ + d_tail;
  double c = std::numeric_limits<double>::infinity();
  for (const AircraftBox& box : c_.aircraft) c = std::min(c, SegmentBoxDistance(nose, tail, box));
  return c - c_.store_radius_ft;
}

void SafetyJudge::Add(const TrajectoryPoint& p) {
  const double t = p[Column::kT];
  const double c = Clearance(p);
  ++points_;
  last_t_ = t;
  last_c_ = c;
  last_sep_ = std::min({Columns3(p, Column::kXP).norm(), Columns3(p, Column::kNoseXP).norm(),
                        Columns3(p, Column::kTailXP).norm()});
  if (t >= c_.clearance_time_s - kTimeSlack_s && c < min_c_) {
    min_c_ = c;
    t_min_c_ = t;
  }
  const std::array<double, 3> attitude = {p[Column::kThetaP], p[Column::kPsiP], p[Column::kPhiP]};
  const std::array<std::optional<double>, 3> limit = {c_.max_pitch_deg, c_.max_yaw_deg,
                                                      c_.max_roll_deg};
  for (int i = 0; i < 3; ++i) {
    if (std::abs(attitude[i]) > std::abs(peak_[i])) peak_[i] = attitude[i];
    if (limit[i] && !attitude_failed_[i] && std::abs(attitude[i]) > *limit[i]) {
      attitude_failed_[i] = true;
      t_attitude_[i] = t;
    }
  }
  const double z = p[Column::kZP];
  lowest_z_ft_ = std::max(lowest_z_ft_, z);
  const double rise = lowest_z_ft_ - z;
  if (rise > worst_return_ft_) {
    if (worst_return_ft_ <= c_.return_tolerance_ft && rise > c_.return_tolerance_ft) t_return_s_ = t;
    worst_return_ft_ = rise;
  }
}

void SafetyJudge::Finish(const Termination& termination, CaseResult* r) const {
  r->points = points_;
  r->t_end_s = last_t_;
  r->termination = TerminationKindName(termination.kind);
  r->final_separation_ft = last_sep_;
  r->peak_pitch_deg = peak_[0];
  r->peak_yaw_deg = peak_[1];
  r->peak_roll_deg = peak_[2];
  // A run that ended before clearance_time_s is judged at its last point.
  const bool window = !std::isnan(t_min_c_);
  r->miss_distance_ft = window ? min_c_ : last_c_;
  r->t_closest_approach_s = window ? t_min_c_ : last_t_;
  r->failed = 0;
  std::vector<std::string> why;
  if (!IsNormalTermination(termination.kind)) {
    r->failed |= kFailAbnormal;
    why.push_back(fmt::format("the run ended abnormally: {}", termination.reason));
  }
  if (c_.clearance_ft && r->miss_distance_ft < *c_.clearance_ft) {
    r->failed |= kFailClearance;
    why.push_back(fmt::format("clearance {:.3f} ft below {:.3f} ft at t = {:.4f} s",
                              r->miss_distance_ft, *c_.clearance_ft, r->t_closest_approach_s));
  }
  static constexpr const char* kAxis[3] = {"pitch", "yaw", "roll"};
  const std::array<std::optional<double>, 3> limit = {c_.max_pitch_deg, c_.max_yaw_deg,
                                                      c_.max_roll_deg};
  for (int i = 0; i < 3; ++i) {
    if (!attitude_failed_[i]) continue;
    r->failed |= kFailAttitude;
    why.push_back(fmt::format("{} passed {:.2f} deg at t = {:.4f} s (peak {:+.2f} deg)", kAxis[i],
                              *limit[i], t_attitude_[i], peak_[i]));
  }
  if (c_.no_return && worst_return_ft_ > c_.return_tolerance_ft) {
    r->failed |= kFailReturn;
    why.push_back(fmt::format("the cg rose {:.3f} ft back toward the aircraft (from t = {:.4f} s)",
                              worst_return_ft_, t_return_s_));
  }
  r->reason.clear();
  for (const std::string& w : why) r->reason += (r->reason.empty() ? "" : "; ") + w;
  if (r->reason.empty()) r->reason = "safe";
}

}  // namespace storesep::sweep
