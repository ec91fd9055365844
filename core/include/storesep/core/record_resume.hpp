#pragma once
// Resuming a run from its record (docs/file-formats.md, "Per-point
// snapshots"; docs/cli.md, "--resume"): the last point whose snapshot is
// complete, the check that the run given is the record's, and a writer that
// continues the record from there.
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "storesep/core/record.hpp"

namespace storesep::core {

/// Keys the HDF5 writer adds to each per-point snapshot: the points in
/// /points, and the rows of each auxiliary table (prefix + table name), when
/// the snapshot was taken.
inline constexpr std::string_view kSnapshotPointsKey = "record.points";
inline constexpr std::string_view kSnapshotAuxRowsPrefix = "record.aux_rows.";

/// A record that cannot be resumed, or a run that is not the record's: a
/// user error (exit code 2), the message naming the file and the reason.
class ResumeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The record finished: there is nothing to resume (the commands exit 0).
class NothingToResume : public ResumeError {
 public:
  using ResumeError::ResumeError;
};

/// A record read for resuming, cut at its last resumable point.
struct ResumableRecord {
  /// The record with /points and the auxiliary tables truncated to the
  /// snapshot's point.
  TrajectoryRecord record;
  StateSnapshot snapshot;  ///< the state at the last resumable point
  std::size_t points = 0;  ///< points kept (the snapshot's record.points)
  /// The encodings of the /snapshots rows kept, in order (the last is `snapshot`'s).
  std::vector<std::vector<std::uint8_t>> snapshot_rows;
};

/// Reads `path` for resuming. Throws NothingToResume if it finished, and
/// ResumeError if it is not a record, was written without per-point
/// snapshots (an older storesep) or has no complete snapshot.
ResumableRecord ReadForResume(const std::string& path);

/// Throws ResumeError naming `path` and the first difference if the run
/// about to resume (its deck text and integrator settings) is not the one
/// the record holds.
void RequireSameRun(const std::string& path, const RecordHeader& record, const RecordHeader& run);

/// A writer that continues `path`: a new file with `header`, the kept
/// points, auxiliary rows and snapshots replayed, put in place of `path` by
/// one rename once complete (a kill before that leaves the old record), then
/// open for more points like MakeHdf5RecordWriter's after Begin.
std::unique_ptr<RecordSink> ResumeHdf5RecordWriter(const std::string& path,
                                                   const RecordHeader& header,
                                                   const ResumableRecord& resumable,
                                                   double flush_interval_s = 0.0);

/// Forwards everything but Begin (a resumed record has begun already).
class BegunSink final : public RecordSink {
 public:
  explicit BegunSink(RecordSink* inner) : inner_(inner) {}
  void Begin(const RecordHeader&) override {}
  void Append(const TrajectoryPoint& point) override { inner_->Append(point); }
  void Finish(const Termination& t, const StateSnapshot& s) override { inner_->Finish(t, s); }
  void AppendAux(std::size_t table, const std::vector<double>& row) override {
    inner_->AppendAux(table, row);
  }
  void AppendSnapshot(const StateSnapshot& s) override { inner_->AppendSnapshot(s); }

 private:
  RecordSink* inner_;
};

}  // namespace storesep::core
