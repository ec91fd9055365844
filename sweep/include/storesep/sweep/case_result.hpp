#pragma once
// One sweep case's outcome: its inputs, what failed and why, the figures the
// safety judgment measured and, if kept, its recorded points. Written by the
// run (run.hpp) through the judgment (safety.hpp), carried by the journal
// (journal.hpp) and the result file (result_file.hpp); docs/sweep.md,
// "Safety judgment" and "Result file".
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace storesep::sweep {

/// Bits of CaseResult::failed, in the order status names the first.
enum CaseFailure : std::uint32_t {
  kFailInvalid = 1u << 0,    ///< the case deck or its aero source was refused
  kFailAbnormal = 1u << 1,   ///< the run ended abnormally (non-finite, source fault)
  kFailClearance = 1u << 2,  ///< clearance below the minimum after the clearance time
  kFailAttitude = 1u << 3,   ///< an attitude limit passed
  kFailReturn = 1u << 4,     ///< the store moved back toward the aircraft
};
/// "safe", "invalid", "abnormal", "clearance", "attitude", "return": the
/// first failed criterion.
const char* CaseStatusName(std::uint32_t failed);

struct CaseResult {
  std::int64_t case_index = 0;
  std::vector<double> inputs;
  std::uint32_t failed = 0;  ///< CaseFailure bits; 0: safe
  std::string reason;        ///< why unsafe (every failed criterion), or "safe"
  /// min c(t) over [clearance_time_s, t_end] and when (the last point if the
  /// run ended before clearance_time_s), ft and s.
  double miss_distance_ft = std::numeric_limits<double>::quiet_NaN();
  double t_closest_approach_s = std::numeric_limits<double>::quiet_NaN();
  double final_separation_ft = std::numeric_limits<double>::quiet_NaN();  ///< s(t_end)
  /// Attitude relative to the pylon axes at its largest magnitude (signed), deg.
  double peak_pitch_deg = 0.0, peak_yaw_deg = 0.0, peak_roll_deg = 0.0;
  double t_end_s = std::numeric_limits<double>::quiet_NaN();
  std::string termination;  ///< TerminationKindName, or "none" for an invalid case
  std::int64_t points = 0;
  /// Recorded points (row major, kNumColumns a row) if the case is kept.
  std::vector<double> trajectory;

  bool safe() const { return failed == 0; }
};

}  // namespace storesep::sweep
