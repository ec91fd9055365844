#pragma once
// Comparing two trajectory records (`storesep compare`, `crosscheck`) and the
// standard tabulated summary of a record (Vol. II Table 1).
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "storesep/core/record.hpp"

namespace storesep::core {

/// Deviation |a - b| of one column over the compared points, in the column's
/// unit. Where a and b are both NaN, or the same infinity, the deviation is 0;
/// where only one of them is non-finite, it is +infinity (so a run that blew up
/// shows as an infinite deviation, not as a NaN that every max ignores).
struct ColumnDeviation {
  std::string column;
  std::string unit;         ///< the column's unit (identical in a and b)
  double max_abs = 0.0;     ///< max |a - b|
  double t_at_max_s = 0.0;  ///< a's time of the first point where max_abs occurs
  double final_abs = 0.0;   ///< |a - b| at the last compared point
  double rms = 0.0;         ///< sqrt(mean((a - b)^2)) over the compared points
};

struct RecordComparison {
  std::size_t common_points = 0;  ///< number of compared points
  double t_first_s = 0.0;         ///< a's time of the first compared point
  double t_last_s = 0.0;          ///< a's time of the last compared point
  /// False: points matched on common times (|t_a - t_b| <= time tolerance).
  /// True: the records had no common time, so b was interpolated linearly onto
  /// the times of a that lie inside b's time range.
  bool interpolated = false;
  /// One entry per numeric column present in both records except t_s, in a's
  /// column order.
  std::vector<ColumnDeviation> columns;
  std::vector<std::string> only_in_a;  ///< numeric columns that b lacks
  std::vector<std::string> only_in_b;  ///< numeric columns that a lacks
};

/// Compares b against a on their common times. Both records' t_s must be
/// nondecreasing. Points match when |t_a - t_b| <= time_tolerance_s (each
/// point of b is used once, in order); if no point matches, b is interpolated
/// linearly onto a's times inside b's range and `interpolated` is set.
/// @throws std::invalid_argument if either record has no t_s column or no
/// points, if t_s decreases, if a column's units differ between the two, or if
/// the records do not overlap in time (the message gives both time ranges).
RecordComparison CompareRecords(const TrajectoryRecord& a, const TrajectoryRecord& b,
                                double time_tolerance_s = 1e-9);

/// Frames a trajectory CSV may state its position and attitude in: the
/// record's flight, pylon, aircraft and earth columns (docs/file-formats.md).
inline constexpr std::array<const char*, 4> kCsvTrajectoryFrames = {"flight", "pylon", "aircraft",
                                                                     "earth"};

/// A trajectory from another program as a record to compare against: a CSV
/// (csv_table.hpp) of t_s and any of x_ft, y_ft, z_ft (cg displacement from
/// carriage) and psi_deg, theta_deg, phi_deg (Euler yaw-pitch-roll) in the
/// stated frame, read into the record's columns of that frame (pylon: x_p_ft
/// .. phi_p_deg; aircraft: x_a_ft ..; earth: x_e_ft ..). Other columns that
/// are record columns (u_fps, alpha_deg, ...) are kept as they are; the rest
/// are ignored. Throws TableError naming the file, row and column, or
/// std::invalid_argument for an unknown frame.
TrajectoryRecord TrajectoryFromCsv(const std::string& path, const std::string& frame);

/// A fixed-width text table of the comparison: one row per column with unit,
/// max |dev|, time of the max, final |dev| and rms, under a line saying how many
/// points were compared over which times and whether b was interpolated.
std::string FormatComparisonTable(const RecordComparison& comparison);

/// The comparison as one JSON object (for `--json`):
/// {"common_points":N,"t_first_s":..,"t_last_s":..,"interpolated":bool,
///  "columns":[{"column":..,"unit":..,"max_abs":..,"t_at_max_s":..,
///  "final_abs":..,"rms":..},...],"only_in_a":[..],"only_in_b":[..]}.
/// Numbers are printed in the shortest form that reads back to the same
/// double (nlohmann-json); a non-finite number is null.
std::string ComparisonJson(const RecordComparison& comparison);

/// The standard trajectory tabulated summary of Vol. II Table 1: a header block
/// (title, build, aero source, termination) and three blocks of fixed-width
/// columns, one line per point numbered from 1: (1) cg position and Euler
/// attitude in flight axes and in pylon axes, (2) body-axis velocities, rates
/// and store angles, (3) the six total coefficients and the point's source.
/// A column the record lacks prints as "-".
std::string FormatTable1Summary(const TrajectoryRecord& record);

}  // namespace storesep::core
