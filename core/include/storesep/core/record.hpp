#pragma once
// Trajectory records (DESIGN.md section 5): the HDF5 file is the record, CSV
// an export. Writers are record sinks that the simulation feeds point by point;
// points reach the file as the run goes, so an abort or a kill keeps them.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "storesep/core/trajectory_point.hpp"

namespace storesep::core {

/// Everything needed to resume a run exactly (integrator state and derivative
/// history, extrapolator stacks, module flags and timers), as named arrays so
/// that the record does not depend on the integrator's internals.
struct StateSnapshot {
  std::map<std::string, std::vector<double>> reals;
  std::map<std::string, std::int64_t> integers;
  std::map<std::string, std::string> strings;
};

/// One float64 column of an auxiliary table.
struct AuxColumn {
  std::string name;         ///< dataset name, carrying its unit (e.g. "pitch_cmd_deg")
  std::string unit;         ///< `units` attribute ("1" for dimensionless)
  std::string description;  ///< `description` attribute
};

/// An auxiliary table written beside /points, one row at a time, with the
/// same SWMR and flush rules (e.g. /rig: one row per rig point of a captive
/// run, written as it happens). Declared in the header because no HDF5
/// object can be created once the file is in SWMR write mode.
struct AuxTableSpec {
  std::string name;         ///< root group name; not points, deck, integrator, snapshot(s)
  std::string description;  ///< the group's `aux_table` attribute
  std::vector<AuxColumn> columns;
};

struct RecordHeader {
  std::string title;
  std::string deck_text;      ///< the merged deck, TOML
  std::string build_version;  ///< storesep version + git describe
  std::string aero_source;    ///< one line describing the aero source
  /// Integrator settings as key/value text (method, dt_s, kint, sampling, ...).
  std::vector<std::pair<std::string, std::string>> integrator;
  /// Auxiliary tables (none for an ordinary run).
  std::vector<AuxTableSpec> aux_tables;
};

/// How a run ended.
enum class TerminationKind {
  kEndTime,        ///< reached t_final
  kMissDistance,   ///< a user bound was reached (normal end)
  kAttitudeBound,  ///< a user bound was reached (normal end)
  kNonFinite,      ///< the state became non-finite: abnormal
  kAborted,        ///< stopped by a fault or a user: abnormal
};

const char* TerminationKindName(TerminationKind kind);
/// True for the kinds that end a run normally (exit code 0).
bool IsNormalTermination(TerminationKind kind);

struct Termination {
  TerminationKind kind = TerminationKind::kEndTime;
  std::string reason;  ///< e.g. "pitch bound (45.0 deg) at t = 0.312 s"
  double t_s = 0.0;    ///< time of the last recorded point
};

class RecordSink {
 public:
  virtual ~RecordSink() = default;
  virtual void Begin(const RecordHeader& header) = 0;
  virtual void Append(const TrajectoryPoint& point) = 0;
  virtual void Finish(const Termination& termination, const StateSnapshot& snapshot) = 0;
  /// One row of auxiliary table `table` (index into RecordHeader::aux_tables),
  /// one value per column. Sinks without auxiliary tables ignore it.
  virtual void AppendAux(std::size_t /*table*/, const std::vector<double>& /*row*/) {}
  /// The snapshot at the point just appended (everything needed to resume
  /// there; docs/file-formats.md, "Per-point snapshots"). Sinks that cannot
  /// resume ignore it.
  virtual void AppendSnapshot(const StateSnapshot& /*snapshot*/) {}
};

/// Feeds several sinks (HDF5 and CSV together).
class MultiSink final : public RecordSink {
 public:
  void Add(RecordSink* sink) { sinks_.push_back(sink); }
  void Begin(const RecordHeader& header) override;
  void Append(const TrajectoryPoint& point) override;
  void Finish(const Termination& termination, const StateSnapshot& snapshot) override;
  void AppendAux(std::size_t table, const std::vector<double>& row) override;
  void AppendSnapshot(const StateSnapshot& snapshot) override;

 private:
  std::vector<RecordSink*> sinks_;
};

/// Writes the HDF5 record. Throws std::runtime_error naming the file on any
/// HDF5 failure. Points are written as they come and flushed to disk at least
/// every `flush_interval_s` of wall time (0: after every point).
std::unique_ptr<RecordSink> MakeHdf5RecordWriter(const std::string& path,
                                                 double flush_interval_s = 0.0);

/// Writes the CSV export (header of DESIGN.md section 5 first, then the rest of
/// the columns); each line is flushed as it is written.
std::unique_ptr<RecordSink> MakeCsvRecordWriter(const std::string& path);

/// An auxiliary table read back (rows the writer completed; see file-formats).
struct AuxTable {
  std::string description;
  std::vector<std::string> column_names;  ///< in creation order
  std::map<std::string, std::vector<double>> columns;
  std::map<std::string, std::string> units;
  std::size_t rows = 0;
  /// The named column; throws std::out_of_range naming the column if absent.
  const std::vector<double>& column(const std::string& name) const;
};

/// A trajectory record read back.
struct TrajectoryRecord {
  RecordHeader header;
  bool finished = false;  ///< false if the run was killed before Finish
  Termination termination;
  std::vector<std::string> column_names;
  std::map<std::string, std::vector<double>> columns;
  std::map<std::string, std::string> units;
  std::vector<std::string> sources;
  StateSnapshot snapshot;
  /// Auxiliary tables by name (empty for an ordinary run).
  std::map<std::string, AuxTable> aux;

  std::size_t size() const { return sources.size(); }
  /// The named column; throws std::out_of_range naming the column if absent.
  const std::vector<double>& column(const std::string& name) const;
};

/// Reads a record written by MakeHdf5RecordWriter. Throws std::runtime_error
/// naming the file and what is wrong (not HDF5, not a storesep record, ...).
TrajectoryRecord ReadTrajectoryRecord(const std::string& path);

}  // namespace storesep::core
