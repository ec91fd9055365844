#pragma once
// Pieces of the `--json` summaries that several commands share (run, captive,
// extend; docs/cli.md). A number that is not finite is written null: JSON
// cannot hold NaN or infinity (core/json.hpp).
#include "storesep/core/json.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/trajectory_point.hpp"

namespace storesep::core {

/// {"kind", "reason", "t_s"}: kind as TerminationKindName.
Json TerminationJson(const Termination& t);

/// The point's required CSV columns (kColumns[0, kNumRequiredCsvColumns),
/// t_s to Cn) by column name, in the record's units.
Json PointJson(const TrajectoryPoint& p);

}  // namespace storesep::core
