#pragma once
// The compared states of a run, point by point, and their deviations from
// another run's at common times: shared by the cross-check (crosscheck.cpp)
// and the step chosen by a tolerance (step_choice.cpp). Internal to core.
#include <array>
#include <cstddef>
#include <limits>
#include <vector>

#include "storesep/core/crosscheck.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/simulation.hpp"

namespace storesep::core::series {

constexpr std::size_t kStates = kCrosscheckStates.size();
using StateArray = std::array<double, kStates>;

/// Points of two runs match when their times differ by at most this, s. Both
/// integrators compute their data times as t0 + n (dt/2) from an integer n,
/// so matching points agree bit for bit; the tolerance only absorbs a record
/// written by another build.
constexpr double kTimeMatch_s = 1e-9;

bool IsAngle(Column c);

/// |a - b| in the column's unit; Euler angles modulo 360 deg (a roll through
/// +-180 deg is not a deviation). Non-finite rules of ColumnDeviation.
double Deviation(double a, double b, bool angle);

/// The compared states (kCrosscheckStates) of one run, point by point.
struct Series {
  std::vector<double> t;
  std::vector<StateArray> x;
};

Series FromPoints(const std::vector<TrajectoryPoint>& points);

struct Comparison {
  std::size_t n = 0;
  double t_first = std::numeric_limits<double>::quiet_NaN();
  double t_last = std::numeric_limits<double>::quiet_NaN();
  StateArray max{}, t_at_max{}, last{};
};

/// Deviations of a from b on their common times (each point of b used once, in order).
Comparison Compare(const Series& a, const Series& b);

/// Per-state deviations summed up: position as the root sum of squares of
/// x, y, z (ft), attitude the largest of psi, theta, phi (deg).
struct PositionAttitude {
  double ft = 0.0, deg = 0.0;
};
PositionAttitude Summed(const StateArray& per_state);

/// Collects a run's points.
class PointSink final : public RecordSink {
 public:
  void Begin(const RecordHeader&) override {}
  void Append(const TrajectoryPoint& p) override { points.push_back(p); }
  void Finish(const Termination& t, const StateSnapshot&) override { termination = t; }
  std::vector<TrajectoryPoint> points;
  Termination termination;
};

IntegrationWork WorkOf(const Simulation& sim, const RunSummary& summary);

/// A run's recorded points as a Series (and its work, if asked).
Series RunSeries(const RunConfig& config, const AeroSource& aero, IntegrationWork* work = nullptr);

}  // namespace storesep::core::series
