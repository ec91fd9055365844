// Reading a record for resuming and checking that the run given is the
// record's (record_resume.hpp). The /points and auxiliary tables come from
// ReadTrajectoryRecord; this file reads /snapshots only, through the checked
// layer of hdf5_util.hpp.
#include "storesep/core/record_resume.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <sstream>

#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/snapshot_codec.hpp"

namespace storesep::core {

namespace {

using hdf5::Handle;

hdf5::Checker ResumeChecker(const std::string& path) {
  return hdf5::Checker(path, "trajectory record", [path](const std::string& message) {
    throw ResumeError(fmt::format("trajectory record '{}': {}", path, message));
  });
}

/// The /snapshots columns, cut to the rows present in all of them.
struct SnapshotTable {
  std::vector<std::int64_t> data, offset, bytes, checksum, point;
  std::size_t rows = 0;
};

/// Opens a record read-only; a file whose writer was killed is still marked
/// open for SWMR writing and opens only for a SWMR read.
Handle OpenForReading(const std::string& path, const hdf5::Checker& c) {
  hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) {
    H5Eclear2(H5E_DEFAULT);
    id = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, H5P_DEFAULT);
  }
  return hdf5::File(id, c, "opening the file for reading");
}

SnapshotTable ReadSnapshotTable(const std::string& path) {
  hdf5::QuietHdf5Errors quiet;
  const hdf5::Checker c = ResumeChecker(path);
  Handle file = OpenForReading(path, c);
  if (!hdf5::HasLink(file.get(), "snapshots", c)) {
    throw ResumeError(fmt::format(
        "trajectory record '{}' has no per-point snapshots (/snapshots): it was written by a "
        "storesep from before resumable runs and cannot be resumed; run it again",
        path));
  }
  Handle group = hdf5::Group(H5Gopen2(file.get(), "snapshots", H5P_DEFAULT), c,
                             "opening /snapshots");
  const std::int64_t version = hdf5::ReadInt64Attribute(group.get(), "encoding_version", c);
  if (version != kSnapshotEncodingVersion) {
    throw ResumeError(fmt::format(
        "trajectory record '{}': /snapshots encoding_version {}, but this build of storesep "
        "resumes version {}",
        path, version, kSnapshotEncodingVersion));
  }
  SnapshotTable t;
  t.data = hdf5::ReadNumericDataset<std::int64_t>(group.get(), "data", c);
  t.offset = hdf5::ReadNumericDataset<std::int64_t>(group.get(), "offset", c);
  t.bytes = hdf5::ReadNumericDataset<std::int64_t>(group.get(), "bytes", c);
  t.checksum = hdf5::ReadNumericDataset<std::int64_t>(group.get(), "checksum", c);
  t.point = hdf5::ReadNumericDataset<std::int64_t>(group.get(), "point", c);
  // A kill between the extensions leaves the columns with different lengths.
  t.rows = std::min({t.offset.size(), t.bytes.size(), t.checksum.size(), t.point.size()});
  return t;
}

/// Row `r`'s encoding if it is complete and intact (its point number
/// written, its words present, its checksum right).
std::optional<std::vector<std::uint8_t>> RowBytes(const SnapshotTable& t, std::size_t r) {
  if (t.point[r] <= 0 || t.offset[r] < 0 || t.bytes[r] < 0) return std::nullopt;
  const auto offset = static_cast<std::uint64_t>(t.offset[r]);
  const auto bytes = static_cast<std::uint64_t>(t.bytes[r]);
  const std::uint64_t words = (bytes + 7) / 8;
  if (offset > t.data.size() || words > t.data.size() - offset) return std::nullopt;
  std::vector<std::uint8_t> out(bytes);
  if (bytes > 0) std::memcpy(out.data(), t.data.data() + offset, bytes);
  if (static_cast<std::int64_t>(SnapshotChecksum(out)) != t.checksum[r]) return std::nullopt;
  return out;
}

std::int64_t IntegerOf(const StateSnapshot& s, const std::string& key, const std::string& path) {
  const auto it = s.integers.find(key);
  if (it == s.integers.end()) {
    throw ResumeError(fmt::format("trajectory record '{}': the last snapshot lacks '{}'", path, key));
  }
  return it->second;
}

/// Cuts the record's /points and auxiliary tables to where the snapshot was taken.
void Truncate(ResumableRecord* r, const std::string& path) {
  TrajectoryRecord& rec = r->record;
  const std::int64_t points = IntegerOf(r->snapshot, std::string(kSnapshotPointsKey), path);
  if (points < 1 || static_cast<std::size_t>(points) > rec.size()) {
    throw ResumeError(fmt::format(
        "trajectory record '{}': the last snapshot was taken at point {} but the record holds {}",
        path, points, rec.size()));
  }
  r->points = static_cast<std::size_t>(points);
  rec.sources.resize(r->points);
  for (auto& [name, values] : rec.columns) values.resize(r->points);
  for (auto& [name, table] : rec.aux) {
    const std::int64_t rows =
        IntegerOf(r->snapshot, std::string(kSnapshotAuxRowsPrefix) + name, path);
    if (rows < 0 || static_cast<std::size_t>(rows) > table.rows) {
      throw ResumeError(fmt::format(
          "trajectory record '{}': the last snapshot counts {} rows of /{} but it holds {}", path,
          rows, name, table.rows));
    }
    table.rows = static_cast<std::size_t>(rows);
    for (auto& [column, values] : table.columns) values.resize(table.rows);
  }
}

/// The first line where two texts differ, for a message.
std::string FirstDifference(const std::string& a, const std::string& b) {
  std::istringstream sa(a), sb(b);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool more_a = static_cast<bool>(std::getline(sa, la));
    const bool more_b = static_cast<bool>(std::getline(sb, lb));
    if (!more_a && !more_b) return "";
    if (!more_a) la = "(end)";
    if (!more_b) lb = "(end)";
    if (la != lb) {
      return fmt::format("merged deck line {}: the record has '{}', the decks given have '{}'",
                         line, la, lb);
    }
  }
}

}  // namespace

ResumableRecord ReadForResume(const std::string& path) {
  ResumableRecord r;
  try {
    r.record = ReadTrajectoryRecord(path);
  } catch (const std::exception& e) {
    throw ResumeError(e.what());
  }
  if (r.record.finished) {
    throw NothingToResume(fmt::format(
        "trajectory record '{}' is finished ({}): nothing to resume", path,
        r.record.termination.reason));
  }
  const SnapshotTable t = ReadSnapshotTable(path);
  // The last rows may be torn by the kill; every row before the last good
  // one must be intact.
  std::size_t last = t.rows;
  std::optional<std::vector<std::uint8_t>> bytes;
  while (last > 0 && !(bytes = RowBytes(t, last - 1))) --last;
  if (last == 0) {
    throw ResumeError(fmt::format(
        "trajectory record '{}' has no complete snapshot (the run was stopped before its first "
        "point was written): nothing to resume from; run it again without --resume",
        path));
  }
  try {
    r.snapshot = DecodeSnapshot(*bytes);
  } catch (const SnapshotFormatError& e) {
    throw ResumeError(fmt::format("trajectory record '{}': snapshot {}: {}", path, last - 1, e.what()));
  }
  r.snapshot_rows.reserve(last);
  for (std::size_t row = 0; row + 1 < last; ++row) {
    auto earlier = RowBytes(t, row);
    if (!earlier) {
      throw ResumeError(fmt::format(
          "trajectory record '{}': snapshot {} is damaged (before the last good one, {})", path,
          row, last - 1));
    }
    r.snapshot_rows.push_back(std::move(*earlier));
  }
  r.snapshot_rows.push_back(std::move(*bytes));
  Truncate(&r, path);
  return r;
}

void RequireSameRun(const std::string& path, const RecordHeader& record, const RecordHeader& run) {
  if (record.deck_text != run.deck_text) {
    throw ResumeError(fmt::format(
        "trajectory record '{}' was written by another run: {}; resume with the decks the run "
        "began with",
        path, FirstDifference(record.deck_text, run.deck_text)));
  }
  for (const auto& setting : run.integrator) {
    const std::string& key = setting.first;
    const std::string& value = setting.second;
    const auto it = std::find_if(record.integrator.begin(), record.integrator.end(),
                                 [&](const auto& kv) { return kv.first == key; });
    const std::string had = it == record.integrator.end() ? "(none)" : "'" + it->second + "'";
    if (it == record.integrator.end() || it->second != value) {
      throw ResumeError(fmt::format(
          "trajectory record '{}' was written by another run: setting {} is {} in the record but "
          "'{}' now",
          path, key, had, value));
    }
  }
}

}  // namespace storesep::core
