// Trajectory records: the HDF5 writer and reader, the CSV export and the
// multi-sink. The file layout is specified in docs/file-formats.md
// ("Trajectory records (HDF5)"); keep the two in agreement.
#include "storesep/core/record.hpp"

#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/record_resume.hpp"
#include "storesep/core/snapshot_codec.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <system_error>

namespace storesep::core {

namespace {

constexpr std::string_view kFormatName = "storesep-trajectory";
constexpr std::int64_t kFormatVersion = 1;
/// Bytes of the fixed-length /points/source strings (NUL-padded, no terminator
/// needed): "extension" and the other labels fit with room to spare.
constexpr std::size_t kSourceLabelBytes = 16;
/// Points per chunk of each /points dataset. 512 doubles = 4 KiB, one file
/// system page: small enough that a short run does not waste space, large
/// enough that the chunk index stays small for long runs.
constexpr hsize_t kChunkPoints = 512;

// --------------------------------------------------------------------------
// HDF5 wrapper: RAII handles, checked calls, error messages that name the file.

using hdf5::Handle;
using hdf5::QuietHdf5Errors;
using hdf5::TakeHdf5ErrorDetail;

[[noreturn]] void ThrowHdf5(const std::string& path, std::string_view operation) {
  const std::string detail = TakeHdf5ErrorDetail();
  throw std::runtime_error(fmt::format("trajectory record '{}': {} failed{}{}", path, operation,
                                       detail.empty() ? "" : ": HDF5 says ", detail));
}

/// HDF5 returns a negative hid_t, herr_t or htri_t on failure.
template <typename T>
T Check(T result, const std::string& path, std::string_view operation) {
  if (result < 0) ThrowHdf5(path, operation);
  return result;
}

/// Closes `handle` now and checks the result (the destructor only closes).
void Close(Handle& handle, const std::string& path, std::string_view operation) {
  const hdf5::Checker check(path, "writing", [&](const std::string& message) {
    throw std::runtime_error(fmt::format("trajectory record '{}': {}", path, message));
  });
  handle.Close(check, operation);
}

Handle MakeFile(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Fclose};
}
Handle MakeGroup(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Gclose};
}
Handle MakeDataset(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Dclose};
}
Handle MakeAttribute(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Aclose};
}
Handle MakeSpace(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Sclose};
}
Handle MakeType(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Tclose};
}
Handle MakePlist(hid_t id, const std::string& path, std::string_view op) {
  return {Check(id, path, op), H5Pclose};
}

/// Errors about the object `where` of a record (writing or reading): messages
/// name the file and the object.
hdf5::Checker RecordChecker(const std::string& path, std::string_view where) {
  return hdf5::Checker(path, "trajectory record",
                       [path, where = std::string(where)](const std::string& message) {
                         throw std::runtime_error(
                             fmt::format("trajectory record '{}': {}: {}", path, where, message));
                       });
}

/// File access properties for writing: the 1.10 file format, which SWMR
/// requires (checksummed metadata, extensible-array chunk indexes).
Handle LatestFormatAccess(const std::string& path) {
  const hdf5::Checker c = RecordChecker(path, "/");
  Handle fapl = hdf5::ChecksummedFormatAccess(c);
  // No file lock: a record is read while it is written (SWMR: `show`, a
  // watcher polling its points), and the reader's lock made the writer's
  // switch to SWMR and its reopen in Finish fail (errno 11) whenever the two
  // met.
  c(H5Pset_file_locking(fapl.get(), false, true), "switching file locking off");
  return fapl;
}

/// The /points/source element type: kSourceLabelBytes bytes, NUL-padded.
Handle SourceLabelType(const std::string& path) {
  Handle type = MakeType(H5Tcopy(H5T_C_S1), path, "creating the source label type");
  Check(H5Tset_size(type.get(), kSourceLabelBytes), path, "creating the source label type");
  Check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), path, "creating the source label type");
  Check(H5Tset_cset(type.get(), H5T_CSET_UTF8), path, "creating the source label type");
  return type;
}

/// HDF5 strings end at the first NUL, so a string holding one would come back
/// shorter than it went in: refuse it rather than lose data silently.
void RequireNoNul(const std::string& value, const std::string& path, std::string_view what) {
  if (value.find('\0') != std::string::npos) {
    throw std::invalid_argument(fmt::format(
        "trajectory record '{}': {} contains a NUL character, which HDF5 strings cannot hold", path,
        what));
  }
}

void WriteStringAttribute(hid_t object, const std::string& name, const std::string& value,
                          const std::string& path, std::string_view where) {
  RequireNoNul(value, path, fmt::format("attribute '{}' of {}", name, where));
  hdf5::WriteStringAttribute(object, name, value, RecordChecker(path, where));
}

void WriteInt64Attribute(hid_t object, const std::string& name, std::int64_t value,
                         const std::string& path, std::string_view where) {
  const std::string op = fmt::format("writing integer attribute '{}' of {}", name, where);
  Handle space = MakeSpace(H5Screate(H5S_SCALAR), path, op);
  Handle attr = MakeAttribute(
      H5Acreate2(object, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), path,
      op);
  Check(H5Awrite(attr.get(), H5T_NATIVE_INT64, &value), path, op);
  Close(attr, path, op);
}

void WriteDoubleAttribute(hid_t object, const std::string& name, double value,
                          const std::string& path, std::string_view where) {
  const std::string op = fmt::format("writing real attribute '{}' of {}", name, where);
  Handle space = MakeSpace(H5Screate(H5S_SCALAR), path, op);
  Handle attr = MakeAttribute(
      H5Acreate2(object, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), path,
      op);
  Check(H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value), path, op);
  Close(attr, path, op);
}

bool HasAttribute(hid_t object, const char* name, const std::string& path) {
  return Check(H5Aexists(object, name), path, fmt::format("looking for attribute '{}'", name)) > 0;
}

/// Group creation properties that keep links and attributes in creation order,
/// so that /points lists columns in kColumns order and /integrator keeps the
/// order of RecordHeader::integrator.
Handle CreationOrderGroupProperties(const std::string& path) {
  Handle gcpl = MakePlist(H5Pcreate(H5P_GROUP_CREATE), path, "creating group properties");
  Check(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED), path,
        "tracking link creation order");
  Check(H5Pset_attr_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED), path,
        "tracking attribute creation order");
  return gcpl;
}

/// An empty 1-D dataspace of unlimited extent and chunked creation
/// properties: what every column of /points, /snapshots and the auxiliary
/// tables is created with, to be extended point by point.
struct ExtendibleColumns {
  Handle space, dcpl;
};
ExtendibleColumns MakeExtendibleColumns(const std::string& path, std::string_view what) {
  const hsize_t initial_size = 0;
  const hsize_t max_size = H5S_UNLIMITED;
  ExtendibleColumns c;
  c.space = MakeSpace(H5Screate_simple(1, &initial_size, &max_size), path, "creating a dataspace");
  c.dcpl = MakePlist(H5Pcreate(H5P_DATASET_CREATE), path, "creating dataset properties");
  Check(H5Pset_chunk(c.dcpl.get(), 1, &kChunkPoints), path,
        fmt::format("setting the chunk size of {}", what));
  return c;
}

/// Group names that HDF5 would take as a path or refuse.
void RequirePlainName(const std::string& name, const std::string& path, std::string_view what) {
  if (name.empty() || name == "." || name.find('/') != std::string::npos) {
    throw std::invalid_argument(fmt::format(
        "trajectory record '{}': {} name '{}' cannot be an HDF5 name (empty, '.' or contains '/')",
        path, what, name));
  }
}

// --------------------------------------------------------------------------
// Reading helpers: every attribute and dataset goes through the checked layer
// of core/hdf5_util.hpp (the file's type, shape and size checked first).

/// Reads attribute `name` of the object `where` (std::string, double or
/// std::int64_t), refusing a missing one.
template <typename T>
T ReadAttribute(hid_t object, const std::string& name, const std::string& path,
                std::string_view where) {
  return hdf5::ReadAttribute<T>(object, name, RecordChecker(path, where));
}

/// The `units` attribute of a column, empty if it has none.
std::string ReadUnits(hid_t group, const std::string& name, const std::string& path,
                      std::string_view where) {
  const hdf5::Checker c = RecordChecker(path, where);
  Handle dataset = hdf5::Dataset(H5Dopen2(group, name.c_str(), H5P_DEFAULT), c, "opening");
  return hdf5::HasAttribute(dataset.get(), "units", c)
             ? hdf5::ReadStringAttribute(dataset.get(), "units", c)
             : std::string();
}

/// A one-dimensional (or scalar) dataset of numbers, whole.
std::vector<double> ReadDoubles(hid_t group, const std::string& name, const std::string& path,
                                std::string_view where) {
  return hdf5::ReadNumericDataset<double>(group, name, RecordChecker(path, where));
}

/// /points/source: fixed-length strings, as the writer makes them.
std::vector<std::string> ReadSourceLabels(hid_t group, const std::string& path) {
  const hdf5::Checker c = RecordChecker(path, "/points/source");
  {
    Handle dataset = hdf5::Dataset(H5Dopen2(group, "source", H5P_DEFAULT), c, "opening");
    Handle type = hdf5::Type(H5Dget_type(dataset.get()), c, "reading its type");
    if (H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get()) != 0)
      c.Refuse("not a fixed-length string dataset");
  }
  return hdf5::ReadStringDataset(group, "source", c);
}

/// Names of an object's attributes or a group's links, in creation order where
/// the file tracks it (storesep's writer does) and in name order otherwise.
std::vector<std::string> AttributeNames(hid_t object, const std::string& path,
                                        std::string_view where) {
  std::vector<std::string> names;
  for (H5_index_t index : {H5_INDEX_CRT_ORDER, H5_INDEX_NAME}) {
    if (hdf5::ListNames(object, false, index, &names)) return names;
    H5Eclear2(H5E_DEFAULT);  // creation order not tracked: fall back to names
  }
  ThrowHdf5(path, fmt::format("listing the attributes of {}", where));
}

std::vector<std::string> LinkNames(hid_t group, const std::string& path, std::string_view where) {
  std::vector<std::string> names;
  for (H5_index_t index : {H5_INDEX_CRT_ORDER, H5_INDEX_NAME}) {
    if (hdf5::ListNames(group, true, index, &names)) return names;
    H5Eclear2(H5E_DEFAULT);
  }
  ThrowHdf5(path, fmt::format("listing the members of {}", where));
}

TerminationKind TerminationKindFromName(const std::string& name, const std::string& path) {
  for (TerminationKind kind :
       {TerminationKind::kEndTime, TerminationKind::kMissDistance, TerminationKind::kAttitudeBound,
        TerminationKind::kNonFinite, TerminationKind::kAborted}) {
    if (name == TerminationKindName(kind)) return kind;
  }
  throw std::runtime_error(
      fmt::format("trajectory record '{}': unknown termination_kind '{}'", path, name));
}

// --------------------------------------------------------------------------
// The HDF5 writer.

class Hdf5RecordWriter final : public RecordSink {
 public:
  Hdf5RecordWriter(std::string path, double flush_interval_s)
      : path_(std::move(path)), flush_interval_(flush_interval_s) {
    if (!(flush_interval_s >= 0.0) || !std::isfinite(flush_interval_s)) {
      throw std::invalid_argument(
          fmt::format("trajectory record '{}': flush interval must be finite and >= 0 s, got {}",
                      path_, flush_interval_s));
    }
    QuietHdf5Errors quiet;
    // Create the file now so that a bad output path fails before the run starts.
    Handle fapl = LatestFormatAccess(path_);
    file_ = MakeFile(H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), path_,
                     "creating the file");
  }

  ~Hdf5RecordWriter() override {
    // A run that never reached Finish (exception, abort) still leaves a
    // readable file: closing a SWMR-write file clears its "open for writing"
    // flags. Datasets first: the file closes when its last object does.
    QuietHdf5Errors quiet;
    for (Handle& dataset : columns_) dataset = Handle();
    source_ = Handle();
    aux_.clear();
    snapshots_ = SnapshotWriter();
    file_ = Handle();
  }

  void Begin(const RecordHeader& header) override {
    if (state_ != State::kCreated) {
      throw std::logic_error(
          fmt::format("trajectory record '{}': Begin called twice or after Finish", path_));
    }
    QuietHdf5Errors quiet;
    const hid_t root = file_.get();
    WriteStringAttribute(root, "format", std::string(kFormatName), path_, "/");
    WriteInt64Attribute(root, "format_version", kFormatVersion, path_, "/");
    WriteStringAttribute(root, "title", header.title, path_, "/");
    WriteStringAttribute(root, "build_version", header.build_version, path_, "/");
    WriteStringAttribute(root, "aero_source", header.aero_source, path_, "/");
    WriteDeck(header.deck_text);
    WriteIntegrator(header.integrator);
    CreatePointDatasets();
    CreateAuxTables(header.aux_tables);
    CreateSnapshotTable();
    // From here on the file is only ever consistent on disk: SWMR write mode
    // orders metadata writes so that a reader (or a reader after a SIGKILL)
    // sees every point up to the last flush. No new object may be created
    // until the file is closed, hence the reopen in Finish.
    Check(H5Fstart_swmr_write(file_.get()), path_, "switching to SWMR write mode");
    last_flush_ = std::chrono::steady_clock::now();
    state_ = State::kWriting;
  }

  void Append(const TrajectoryPoint& point) override {
    if (state_ != State::kWriting) {
      throw std::logic_error(
          fmt::format("trajectory record '{}': Append called before Begin or after Finish", path_));
    }
    const std::string_view label = point.source;
    if (label.empty() || label.size() > kSourceLabelBytes ||
        label.find('\0') != std::string_view::npos) {
      // An empty label is what an unwritten element reads as (the fill value),
      // so the reader relies on every written point having one.
      throw std::invalid_argument(
          fmt::format("trajectory record '{}': source label '{}' must be 1 to {} bytes without NUL",
                      path_, label, kSourceLabelBytes));
    }
    QuietHdf5Errors quiet;
    const hsize_t index = n_points_;
    const hsize_t new_size = n_points_ + 1;
    for (std::size_t c = 0; c < kNumColumns; ++c) {
      WriteElement(columns_[c].get(), index, new_size, H5T_NATIVE_DOUBLE, &point.values[c],
                   kColumns[c].name);
    }
    // The label goes last: a point whose label reached the file was complete
    // when it was written.
    std::array<char, kSourceLabelBytes> label_bytes{};
    std::copy(label.begin(), label.end(), label_bytes.begin());
    WriteElement(source_.get(), index, new_size, source_type_.get(), label_bytes.data(), "source");
    n_points_ = new_size;

    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_flush_).count() >= flush_interval_) {
      if (H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) < 0) {
        ThrowHdf5(path_, fmt::format("flushing point {} to disk", index));
      }
      last_flush_ = now;
    }
  }

  void AppendAux(std::size_t table, const std::vector<double>& row) override {
    if (state_ != State::kWriting) {
      throw std::logic_error(fmt::format(
          "trajectory record '{}': AppendAux called before Begin or after Finish", path_));
    }
    if (table >= aux_.size()) {
      throw std::invalid_argument(fmt::format(
          "trajectory record '{}': auxiliary table {} does not exist ({} declared)", path_, table,
          aux_.size()));
    }
    AuxWriter& aux = aux_[table];
    if (row.size() != aux.columns.size()) {
      throw std::invalid_argument(fmt::format(
          "trajectory record '{}': a row of /{} needs {} values, got {}", path_, aux.name,
          aux.columns.size(), row.size()));
    }
    QuietHdf5Errors quiet;
    const hsize_t index = aux.rows;
    const hsize_t new_size = aux.rows + 1;
    for (std::size_t c = 0; c < row.size(); ++c) {
      WriteAuxElement(aux.columns[c].get(), index, new_size, &row[c], aux.name, aux.column_names[c]);
    }
    // The row number goes last (1-based, never 0): a row whose number reached
    // the file was complete when it was written.
    const double number = static_cast<double>(new_size);
    WriteAuxElement(aux.row.get(), index, new_size, &number, aux.name, "row");
    aux.rows = new_size;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_flush_).count() >= flush_interval_) {
      if (H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) < 0) {
        ThrowHdf5(path_, fmt::format("flushing row {} of /{} to disk", index, aux.name));
      }
      last_flush_ = now;
    }
  }

  void AppendSnapshot(const StateSnapshot& snapshot) override {
    if (state_ != State::kWriting) {
      throw std::logic_error(fmt::format(
          "trajectory record '{}': AppendSnapshot called before Begin or after Finish", path_));
    }
    // The writer adds where the record stood, so that a resume truncates
    // /points and every auxiliary table to this point.
    StateSnapshot s = snapshot;
    s.integers[std::string(kSnapshotPointsKey)] = static_cast<std::int64_t>(n_points_);
    for (const AuxWriter& aux : aux_) {
      s.integers[std::string(kSnapshotAuxRowsPrefix) + aux.name] = static_cast<std::int64_t>(aux.rows);
    }
    AppendSnapshotBytes(EncodeSnapshot(s), static_cast<std::int64_t>(n_points_));
  }

  /// One /snapshots row from its encoding; `point` (1-based, written last)
  /// marks it complete.
  void AppendSnapshotBytes(const std::vector<std::uint8_t>& bytes, std::int64_t point) {
    QuietHdf5Errors quiet;
    const std::size_t words = (bytes.size() + 7) / 8;
    std::vector<std::int64_t> packed(words, 0);
    if (!bytes.empty()) std::memcpy(packed.data(), bytes.data(), bytes.size());
    const hsize_t row = snapshot_rows_;
    WriteInt64Range(snapshots_.data.get(), snapshot_words_, packed, "data");
    const std::int64_t fields[] = {static_cast<std::int64_t>(snapshot_words_),
                                   static_cast<std::int64_t>(bytes.size()),
                                   static_cast<std::int64_t>(SnapshotChecksum(bytes)), point};
    Handle* datasets[] = {&snapshots_.offset, &snapshots_.bytes, &snapshots_.checksum,
                          &snapshots_.point};
    const char* names[] = {"offset", "bytes", "checksum", "point"};
    for (std::size_t i = 0; i < 4; ++i) {
      WriteInt64Range(datasets[i]->get(), row, {fields[i]}, names[i]);
    }
    snapshot_words_ += words;
    snapshot_rows_ = row + 1;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_flush_).count() >= flush_interval_) {
      if (H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) < 0) {
        ThrowHdf5(path_, fmt::format("flushing snapshot {} to disk", row));
      }
      last_flush_ = now;
    }
  }

  /// After a resume's replay into a temporary file: flush it, put it in
  /// place of `final_path` (one rename, so a kill leaves either the old
  /// record or the new), and go on writing there.
  void MoveTo(const std::string& final_path) {
    QuietHdf5Errors quiet;
    if (H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) < 0) ThrowHdf5(path_, "flushing the replay");
    std::error_code ec;
    std::filesystem::rename(path_, final_path, ec);
    if (ec) {
      throw std::runtime_error(fmt::format("trajectory record '{}': replacing it with '{}' failed: {}",
                                           final_path, path_, ec.message()));
    }
    path_ = final_path;
  }

  void Finish(const Termination& termination, const StateSnapshot& snapshot) override {
    if (state_ != State::kWriting) {
      throw std::logic_error(fmt::format(
          "trajectory record '{}': Finish called before Begin or a second time", path_));
    }
    QuietHdf5Errors quiet;
    state_ = State::kFinished;
    // SWMR write mode cannot create objects, so close (which flushes and clears
    // the SWMR flags) and reopen in ordinary read-write mode for the summary.
    for (Handle& dataset : columns_) Close(dataset, path_, "closing a /points dataset");
    Close(source_, path_, "closing /points/source");
    for (AuxWriter& aux : aux_) {
      for (Handle& dataset : aux.columns) Close(dataset, path_, "closing an auxiliary dataset");
      Close(aux.row, path_, "closing an auxiliary dataset");
    }
    for (Handle* dataset : {&snapshots_.data, &snapshots_.offset, &snapshots_.bytes,
                            &snapshots_.checksum, &snapshots_.point}) {
      Close(*dataset, path_, "closing a /snapshots dataset");
    }
    Close(source_type_, path_, "closing the source label type");
    Close(element_space_, path_, "closing a dataspace");
    Close(file_, path_, "closing the file after the last point");

    Handle fapl = LatestFormatAccess(path_);
    file_ = MakeFile(H5Fopen(path_.c_str(), H5F_ACC_RDWR, fapl.get()), path_,
                     "reopening the file to write the termination and snapshot");
    const hid_t root = file_.get();
    WriteStringAttribute(root, "termination_kind", TerminationKindName(termination.kind), path_,
                         "/");
    WriteStringAttribute(root, "termination_reason", termination.reason, path_, "/");
    WriteDoubleAttribute(root, "t_end_s", termination.t_s, path_, "/");
    WriteSnapshot(snapshot);
    // Last, so that `finished` promises everything above is in the file.
    WriteInt64Attribute(root, "finished", 1, path_, "/");
    Close(file_, path_, "closing the finished file");
  }

 private:
  enum class State { kCreated, kWriting, kFinished };

  void WriteDeck(const std::string& deck_text) {
    RequireNoNul(deck_text, path_, "the deck text");
    hdf5::WriteStringDataset(file_.get(), "deck", {deck_text}, true, H5P_DEFAULT,
                             RecordChecker(path_, "/deck"));
  }

  void WriteIntegrator(const std::vector<std::pair<std::string, std::string>>& settings) {
    Handle gcpl = CreationOrderGroupProperties(path_);
    Handle group =
        MakeGroup(H5Gcreate2(file_.get(), "integrator", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT),
                  path_, "creating /integrator");
    for (const auto& [key, value] : settings) {
      if (key.empty() || key == ".") {
        throw std::invalid_argument(fmt::format(
            "trajectory record '{}': integrator setting name '{}' cannot be an HDF5 attribute name",
            path_, key));
      }
      if (HasAttribute(group.get(), key.c_str(), path_)) {
        throw std::invalid_argument(fmt::format(
            "trajectory record '{}': integrator setting '{}' appears twice in the header", path_,
            key));
      }
      WriteStringAttribute(group.get(), key, value, path_, "/integrator");
    }
    Close(group, path_, "closing /integrator");
  }

  void CreatePointDatasets() {
    Handle gcpl = CreationOrderGroupProperties(path_);
    Handle group =
        MakeGroup(H5Gcreate2(file_.get(), "points", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), path_,
                  "creating /points");
    const auto [space, dcpl] = MakeExtendibleColumns(path_, "/points");

    for (std::size_t c = 0; c < kNumColumns; ++c) {
      const std::string name(kColumns[c].name);
      const std::string op = fmt::format("creating /points/{}", name);
      columns_[c] = MakeDataset(H5Dcreate2(group.get(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                           H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                                path_, op);
      const std::string where = fmt::format("/points/{}", name);
      WriteStringAttribute(columns_[c].get(), "units", std::string(kColumns[c].unit), path_, where);
      WriteStringAttribute(columns_[c].get(), "description", std::string(kColumns[c].description),
                           path_, where);
    }
    source_type_ = SourceLabelType(path_);
    source_ = MakeDataset(H5Dcreate2(group.get(), "source", source_type_.get(), space.get(),
                                     H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                          path_, "creating /points/source");
    WriteStringAttribute(source_.get(), "units", "", path_, "/points/source");
    WriteStringAttribute(source_.get(), "description",
                         "where the point's coefficients came from: model, rig, extension, ...",
                         path_, "/points/source");
    Close(group, path_, "closing /points");

    const hsize_t one = 1;
    element_space_ = MakeSpace(H5Screate_simple(1, &one, nullptr), path_, "creating a dataspace");
  }

  /// Root groups of auxiliary tables, one extendible float64 dataset per
  /// column plus `row`, created before SWMR write mode begins.
  void CreateAuxTables(const std::vector<AuxTableSpec>& tables) {
    static const char* const kReserved[] = {"points", "deck", "integrator", "snapshot",
                                            "snapshots"};
    for (const AuxTableSpec& spec : tables) {
      RequirePlainName(spec.name, path_, "auxiliary table");
      for (const char* reserved : kReserved) {
        if (spec.name == reserved) {
          throw std::invalid_argument(fmt::format(
              "trajectory record '{}': auxiliary table name '{}' is reserved", path_, spec.name));
        }
      }
      for (const AuxWriter& other : aux_) {
        if (other.name == spec.name) {
          throw std::invalid_argument(fmt::format(
              "trajectory record '{}': auxiliary table '{}' declared twice", path_, spec.name));
        }
      }
      Handle gcpl = CreationOrderGroupProperties(path_);
      const std::string where = "/" + spec.name;
      Handle group = MakeGroup(
          H5Gcreate2(file_.get(), spec.name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), path_,
          "creating " + where);
      WriteStringAttribute(group.get(), "aux_table", spec.description, path_, where);
      const ExtendibleColumns columns = MakeExtendibleColumns(path_, where);
      const Handle &space = columns.space, &dcpl = columns.dcpl;  // clang 14 captures no bindings
      AuxWriter aux;
      aux.name = spec.name;
      auto create = [&](const std::string& name, const std::string& unit,
                        const std::string& description) {
        RequirePlainName(name, path_, "auxiliary column");
        const std::string op = fmt::format("creating {}/{}", where, name);
        Handle dataset = MakeDataset(H5Dcreate2(group.get(), name.c_str(), H5T_IEEE_F64LE,
                                                space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                                     path_, op);
        const std::string at = where + "/" + name;
        WriteStringAttribute(dataset.get(), "units", unit, path_, at);
        WriteStringAttribute(dataset.get(), "description", description, path_, at);
        return dataset;
      };
      for (const AuxColumn& col : spec.columns) {
        if (col.name == "row") {
          throw std::invalid_argument(fmt::format(
              "trajectory record '{}': column name 'row' of /{} is reserved", path_, spec.name));
        }
        for (const std::string& existing : aux.column_names) {
          if (existing == col.name) {
            throw std::invalid_argument(fmt::format(
                "trajectory record '{}': column '{}' of /{} declared twice", path_, col.name,
                spec.name));
          }
        }
        aux.columns.push_back(create(col.name, col.unit, col.description));
        aux.column_names.push_back(col.name);
      }
      aux.row = create("row", "1", "1-based row number, written last: 0 (the fill value) marks "
                                   "a row that was not completed");
      Close(group, path_, "closing " + where);
      aux_.push_back(std::move(aux));
    }
  }

  /// /snapshots: one row per point of a run that can resume (offset, bytes,
  /// checksum, point), the encodings packed in int64 words in `data`.
  void CreateSnapshotTable() {
    const std::string where = "/snapshots";
    Handle gcpl = CreationOrderGroupProperties(path_);
    Handle group = MakeGroup(
        H5Gcreate2(file_.get(), "snapshots", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), path_,
        "creating /snapshots");
    WriteInt64Attribute(group.get(), "encoding_version", kSnapshotEncodingVersion, path_, where);
    WriteStringAttribute(group.get(), "description",
                         "the resumable state at each point (docs/file-formats.md); row i: "
                         "data[offset, offset + ceil(bytes / 8)) holds its encoding",
                         path_, where);
    const ExtendibleColumns columns = MakeExtendibleColumns(path_, where);
    const Handle &space = columns.space, &dcpl = columns.dcpl;  // clang 14 captures no bindings
    auto create = [&](const char* name, const char* description) {
      const std::string op = fmt::format("creating /snapshots/{}", name);
      Handle dataset = MakeDataset(H5Dcreate2(group.get(), name, H5T_STD_I64LE, space.get(),
                                              H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                                   path_, op);
      WriteStringAttribute(dataset.get(), "description", description, path_, where + "/" + name);
      return dataset;
    };
    snapshots_.data = create("data", "the encodings, 8 bytes a word, little-endian");
    snapshots_.offset = create("offset", "first word of the row's encoding in data");
    snapshots_.bytes = create("bytes", "length of the row's encoding, bytes");
    snapshots_.checksum = create("checksum", "FNV-1a 64 of the encoding (as int64)");
    snapshots_.point =
        create("point", "points in /points when the row was written, written last: 0 (the "
                        "fill value) marks a row that was not completed");
    Close(group, path_, "closing /snapshots");
  }

  /// Extends `dataset` to hold `values` from element `first` on and writes them.
  void WriteInt64Range(hid_t dataset, hsize_t first, const std::vector<std::int64_t>& values,
                       std::string_view name) {
    if (values.empty()) return;
    const hsize_t count = values.size();
    const hsize_t new_size = first + count;
    if (H5Dset_extent(dataset, &new_size) < 0) {
      ThrowHdf5(path_, fmt::format("extending /snapshots/{} to {}", name, new_size));
    }
    Handle file_space = MakeSpace(H5Dget_space(dataset), path_, "getting a dataspace");
    Check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &first, nullptr, &count, nullptr),
          path_, "selecting snapshot words");
    Handle memory = MakeSpace(H5Screate_simple(1, &count, nullptr), path_, "creating a dataspace");
    if (H5Dwrite(dataset, H5T_NATIVE_INT64, memory.get(), file_space.get(), H5P_DEFAULT,
                 values.data()) < 0) {
      ThrowHdf5(path_, fmt::format("writing /snapshots/{} from {}", name, first));
    }
  }

  void WriteAuxElement(hid_t dataset, hsize_t index, hsize_t new_size, const double* value,
                       const std::string& table, std::string_view column) {
    if (H5Dset_extent(dataset, &new_size) < 0) {
      ThrowHdf5(path_, fmt::format("extending /{}/{} to {} rows", table, column, new_size));
    }
    Handle file_space = MakeSpace(H5Dget_space(dataset), path_, "getting a dataspace");
    const hsize_t count = 1;
    Check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &index, nullptr, &count, nullptr),
          path_, "selecting a row");
    if (H5Dwrite(dataset, H5T_NATIVE_DOUBLE, element_space_.get(), file_space.get(), H5P_DEFAULT,
                 value) < 0) {
      ThrowHdf5(path_, fmt::format("writing row {} of /{}/{}", index, table, column));
    }
  }

  /// Extends `dataset` to `new_size` elements and writes element `index`.
  /// (The messages are formatted only on failure: this runs for every column
  /// of every point.)
  void WriteElement(hid_t dataset, hsize_t index, hsize_t new_size, hid_t mem_type,
                    const void* value, std::string_view column) {
    if (H5Dset_extent(dataset, &new_size) < 0) {
      ThrowHdf5(path_, fmt::format("extending /points/{} to {} points", column, new_size));
    }
    Handle file_space = MakeSpace(H5Dget_space(dataset), path_, "getting a dataspace");
    const hsize_t count = 1;
    Check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &index, nullptr, &count, nullptr),
          path_, "selecting a point");
    if (H5Dwrite(dataset, mem_type, element_space_.get(), file_space.get(), H5P_DEFAULT, value) <
        0) {
      ThrowHdf5(path_, fmt::format("writing point {} of /points/{}", index, column));
    }
  }

  void WriteSnapshot(const StateSnapshot& snapshot) {
    Handle group =
        MakeGroup(H5Gcreate2(file_.get(), "snapshot", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), path_,
                  "creating /snapshot");
    for (const auto& [name, values] : snapshot.reals) {
      RequirePlainName(name, path_, "snapshot array");
      const std::string op = fmt::format("writing /snapshot/{}", name);
      const hsize_t size = values.size();
      Handle space = MakeSpace(H5Screate_simple(1, &size, nullptr), path_, op);
      Handle dataset = MakeDataset(H5Dcreate2(group.get(), name.c_str(), H5T_IEEE_F64LE,
                                              space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                                   path_, op);
      if (size > 0) {
        Check(H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                       values.data()),
              path_, op);
      }
      Close(dataset, path_, op);
    }
    for (const auto& [name, value] : snapshot.integers) {
      RequirePlainName(name, path_, "snapshot integer");
      WriteInt64Attribute(group.get(), name, value, path_, "/snapshot");
    }
    for (const auto& [name, value] : snapshot.strings) {
      RequirePlainName(name, path_, "snapshot string");
      if (snapshot.integers.count(name) != 0) {
        throw std::invalid_argument(
            fmt::format("trajectory record '{}': snapshot key '{}' is both an integer and a string",
                        path_, name));
      }
      WriteStringAttribute(group.get(), name, value, path_, "/snapshot");
    }
    Close(group, path_, "closing /snapshot");
  }

  std::string path_;
  double flush_interval_;
  State state_ = State::kCreated;
  // Declared before the datasets so that they are destroyed first.
  Handle file_;
  std::array<Handle, kNumColumns> columns_;
  Handle source_;
  Handle source_type_;
  Handle element_space_;  ///< memory dataspace of one element, reused by Append
  hsize_t n_points_ = 0;
  struct AuxWriter {
    std::string name;
    std::vector<std::string> column_names;
    std::vector<Handle> columns;
    Handle row;
    hsize_t rows = 0;
  };
  std::vector<AuxWriter> aux_;
  struct SnapshotWriter {
    Handle data, offset, bytes, checksum, point;
  } snapshots_;
  hsize_t snapshot_rows_ = 0;
  hsize_t snapshot_words_ = 0;
  std::chrono::steady_clock::time_point last_flush_;
};

// --------------------------------------------------------------------------
// The CSV export.

/// RFC 4180 quoting, only where a label needs it.
std::string CsvField(std::string_view text) {
  if (text.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(text);
  std::string quoted = "\"";
  for (char ch : text) {
    if (ch == '"') quoted += '"';
    quoted += ch;
  }
  quoted += '"';
  return quoted;
}

class CsvRecordWriter final : public RecordSink {
 public:
  explicit CsvRecordWriter(std::string path) : path_(std::move(path)) {
    out_.open(path_, std::ios::out | std::ios::trunc);
    if (!out_) {
      throw std::runtime_error(
          fmt::format("CSV export '{}': cannot open for writing: {}", path_, std::strerror(errno)));
    }
    // Column order of every line: the DESIGN.md section 5 columns, `source`,
    // then the remaining columns in kColumns order.
    for (std::size_t c = 0; c < kNumRequiredCsvColumns; ++c) order_.push_back(c);
    order_.push_back(kSourceSlot);
    for (std::size_t c = kNumRequiredCsvColumns; c < kNumColumns; ++c) order_.push_back(c);
  }

  void Begin(const RecordHeader&) override {
    fmt::memory_buffer line;
    for (std::size_t i = 0; i < order_.size(); ++i) {
      if (i > 0) line.push_back(',');
      const std::string_view name = order_[i] == kSourceSlot ? "source" : kColumns[order_[i]].name;
      line.append(name.data(), name.data() + name.size());
    }
    WriteLine(line, "header");
  }

  void Append(const TrajectoryPoint& point) override {
    line_.clear();
    for (std::size_t i = 0; i < order_.size(); ++i) {
      if (i > 0) line_.push_back(',');
      if (order_[i] == kSourceSlot) {
        const std::string field = CsvField(point.source);
        line_.append(field.data(), field.data() + field.size());
      } else {
        // 17 significant digits: every double parses back to the same bits.
        fmt::format_to(std::back_inserter(line_), "{:.17g}", point.values[order_[i]]);
      }
    }
    WriteLine(line_, "a point");
  }

  void Finish(const Termination&, const StateSnapshot&) override {
    out_.close();
    if (out_.fail()) {
      throw std::runtime_error(
          fmt::format("CSV export '{}': closing failed: {}", path_, std::strerror(errno)));
    }
  }

 private:
  static constexpr std::size_t kSourceSlot = std::numeric_limits<std::size_t>::max();

  void WriteLine(const fmt::memory_buffer& line, std::string_view what) {
    out_.write(line.data(), static_cast<std::streamsize>(line.size()));
    out_.put('\n');
    out_.flush();  // each line reaches the file as the run goes
    if (!out_) {
      throw std::runtime_error(
          fmt::format("CSV export '{}': writing {} failed: {}", path_, what, std::strerror(errno)));
    }
  }

  std::string path_;
  std::ofstream out_;
  std::vector<std::size_t> order_;
  fmt::memory_buffer line_;
};

}  // namespace

// ----------------------------------------------------------------------------

const char* TerminationKindName(TerminationKind kind) {
  switch (kind) {
    case TerminationKind::kEndTime:
      return "end_time";
    case TerminationKind::kMissDistance:
      return "miss_distance";
    case TerminationKind::kAttitudeBound:
      return "attitude_bound";
    case TerminationKind::kNonFinite:
      return "non_finite";
    case TerminationKind::kAborted:
      return "aborted";
  }
  return "unknown";
}

bool IsNormalTermination(TerminationKind kind) {
  switch (kind) {
    case TerminationKind::kEndTime:
    case TerminationKind::kMissDistance:
    case TerminationKind::kAttitudeBound:
      return true;
    case TerminationKind::kNonFinite:
    case TerminationKind::kAborted:
      return false;
  }
  return false;
}

void MultiSink::Begin(const RecordHeader& header) {
  for (RecordSink* sink : sinks_) sink->Begin(header);
}

void MultiSink::Append(const TrajectoryPoint& point) {
  for (RecordSink* sink : sinks_) sink->Append(point);
}

void MultiSink::AppendAux(std::size_t table, const std::vector<double>& row) {
  for (RecordSink* sink : sinks_) sink->AppendAux(table, row);
}

void MultiSink::AppendSnapshot(const StateSnapshot& snapshot) {
  for (RecordSink* sink : sinks_) sink->AppendSnapshot(snapshot);
}

void MultiSink::Finish(const Termination& termination, const StateSnapshot& snapshot) {
  // Every sink gets its Finish even if an earlier one fails (a full disk for
  // the CSV must not leave the HDF5 record unfinished); the first error wins.
  std::exception_ptr first_error;
  for (RecordSink* sink : sinks_) {
    try {
      sink->Finish(termination, snapshot);
    } catch (...) {
      if (!first_error) first_error = std::current_exception();
    }
  }
  if (first_error) std::rethrow_exception(first_error);
}

std::unique_ptr<RecordSink> MakeHdf5RecordWriter(const std::string& path, double flush_interval_s) {
  return std::make_unique<Hdf5RecordWriter>(path, flush_interval_s);
}

std::unique_ptr<RecordSink> MakeCsvRecordWriter(const std::string& path) {
  return std::make_unique<CsvRecordWriter>(path);
}

const std::vector<double>& AuxTable::column(const std::string& name) const {
  const auto it = columns.find(name);
  if (it == columns.end()) {
    throw std::out_of_range(fmt::format("auxiliary table has no column '{}'", name));
  }
  return it->second;
}

const std::vector<double>& TrajectoryRecord::column(const std::string& name) const {
  const auto it = columns.find(name);
  if (it == columns.end()) {
    throw std::out_of_range(fmt::format("trajectory record has no column '{}'", name));
  }
  return it->second;
}

namespace {

/// Refuses what is not a regular HDF5 file, then opens it read-only. A file
/// whose writer was killed is still marked "open for SWMR writing"; HDF5
/// refuses an ordinary open of it but allows a SWMR read.
Handle OpenRecordForReading(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) {
    throw std::runtime_error(fmt::format("trajectory record '{}': no such file", path));
  }
  if (fs::is_directory(status)) {
    throw std::runtime_error(fmt::format("trajectory record '{}': is a directory", path));
  }
  if (const auto problem = InputFileProblem(path))
    throw std::runtime_error(fmt::format("trajectory record '{}': {}", path, *problem));
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 <= 0) {
    const std::string detail = TakeHdf5ErrorDetail();
    throw std::runtime_error(
        fmt::format("trajectory record '{}': not an HDF5 file{}{}", path,
                    detail.empty() ? "" : " (HDF5 says: ", detail.empty() ? "" : detail + ")"));
  }
  // No walk in a child here (core/hdf5_probe.hpp), unlike the other readers:
  // a record is written under SWMR and read while it is written or after its
  // writer was killed, and the walk of the whole file met a killed writer's
  // metadata in flight ("incorrect metadata checksum") that the record's own
  // reads do not, refusing a resumable record. The fuzz finding on records
  // is met by listing names in native order.
  hid_t file_id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file_id < 0) {
    const std::string first_detail = TakeHdf5ErrorDetail();
    // One read of each piece of metadata: a SWMR reader retries a checksum
    // failure (100 times by default, backing off), so a damaged file held
    // `plot` for minutes. A killed writer's file needs no retry.
    const Handle fapl = hdf5::Plist(H5Pcreate(H5P_FILE_ACCESS), RecordChecker(path, "/"),
                                    "creating file access properties");
    if (H5Pset_metadata_read_attempts(fapl.get(), 1) < 0) ThrowHdf5(path, "limiting read attempts");
    file_id = H5Fopen(path.c_str(), H5F_ACC_RDONLY | H5F_ACC_SWMR_READ, fapl.get());
    if (file_id < 0) {
      H5Eclear2(H5E_DEFAULT);
      throw std::runtime_error(fmt::format(
          "trajectory record '{}': opening for reading failed: HDF5 says {}", path, first_detail));
    }
  }
  return Handle(file_id, H5Fclose);
}

/// The root's format attributes, the header attributes, /deck and /integrator.
RecordHeader ReadHeader(hid_t root, const std::string& path) {
  const hdf5::Checker c = RecordChecker(path, "/");
  if (!hdf5::HasAttribute(root, "format", c)) {
    throw std::runtime_error(fmt::format(
        "trajectory record '{}': an HDF5 file but not a storesep trajectory record (no root "
        "attribute 'format')",
        path));
  }
  const std::string format = ReadAttribute<std::string>(root, "format", path, "/");
  if (format != kFormatName) {
    throw std::runtime_error(
        fmt::format("trajectory record '{}': not a storesep trajectory record (format = '{}', "
                    "expected '{}')",
                    path, format, kFormatName));
  }
  const auto version = ReadAttribute<std::int64_t>(root, "format_version", path, "/");
  if (version != kFormatVersion) {
    throw std::runtime_error(fmt::format(
        "trajectory record '{}': format_version {}, but this build of storesep reads version {}",
        path, version, kFormatVersion));
  }
  RecordHeader header;
  header.title = ReadAttribute<std::string>(root, "title", path, "/");
  header.build_version = ReadAttribute<std::string>(root, "build_version", path, "/");
  header.aero_source = ReadAttribute<std::string>(root, "aero_source", path, "/");
  header.deck_text = hdf5::ReadTextDataset(root, "deck", RecordChecker(path, "/deck"));
  const hdf5::Checker ci = RecordChecker(path, "/integrator");
  Handle group = hdf5::Group(H5Gopen2(root, "integrator", H5P_DEFAULT), ci, "opening");
  for (const std::string& key : AttributeNames(group.get(), path, "/integrator")) {
    header.integrator.emplace_back(key, ReadAttribute<std::string>(group.get(), key, path,
                                                                   "/integrator"));
  }
  return header;
}

/// /points. A killed run can leave the datasets with different lengths (each
/// is extended in turn); only the points present in all of them count, and a
/// trailing point whose label never reached the file is dropped.
void ReadPoints(hid_t root, const std::string& path, TrajectoryRecord* record) {
  Handle group =
      hdf5::Group(H5Gopen2(root, "points", H5P_DEFAULT), RecordChecker(path, "/points"), "opening");
  bool have_source = false;
  for (const std::string& name : LinkNames(group.get(), path, "/points")) {
    if (name == "source") {
      record->sources = ReadSourceLabels(group.get(), path);
      have_source = true;
      continue;
    }
    const std::string where = fmt::format("/points/{}", name);
    record->columns[name] = ReadDoubles(group.get(), name, path, where);
    record->units[name] = ReadUnits(group.get(), name, path, where);
    record->column_names.push_back(name);
  }
  if (!have_source) {
    throw std::runtime_error(
        fmt::format("trajectory record '{}': /points/source is missing", path));
  }
  // Every column the format has (docs/file-formats.md): show, compare,
  // plot and extend read them by name, and took a missing one as NaN.
  for (const ColumnInfo& column : kColumns) {
    if (!record->columns.contains(std::string(column.name))) {
      throw std::runtime_error(fmt::format(
          "trajectory record '{}': /points/{} is missing (a record holds every column)", path,
          column.name));
    }
  }
  std::size_t n = record->sources.size();
  for (const auto& [name, values] : record->columns) n = std::min(n, values.size());
  while (n > 0 && record->sources[n - 1].empty()) --n;
  record->sources.resize(n);
  for (auto& [name, values] : record->columns) values.resize(n);
}

/// True if the root member `name` is a group.
bool IsGroup(hid_t root, const std::string& name, const std::string& path) {
  const hdf5::Checker c = RecordChecker(path, "/" + name);
  const Handle object(c(H5Oopen(root, name.c_str(), H5P_DEFAULT), "inspecting"), H5Oclose);
  return H5Iget_type(object.get()) == H5I_GROUP;
}

/// Auxiliary tables: root groups carrying an `aux_table` attribute. As for
/// /points, only rows present in every column and whose `row` number (written
/// last) reached the file count.
void ReadAuxTables(hid_t root, const std::string& path, TrajectoryRecord* record) {
  for (const std::string& name : LinkNames(root, path, "/")) {
    if (!IsGroup(root, name, path)) continue;
    const std::string where = "/" + name;
    const hdf5::Checker c = RecordChecker(path, where);
    Handle group = hdf5::Group(H5Gopen2(root, name.c_str(), H5P_DEFAULT), c, "opening");
    if (!hdf5::HasAttribute(group.get(), "aux_table", c)) continue;
    AuxTable table;
    table.description = ReadAttribute<std::string>(group.get(), "aux_table", path, where);
    std::vector<double> rows;
    bool have_row = false;
    for (const std::string& col : LinkNames(group.get(), path, where)) {
      const std::string at = where + "/" + col;
      if (col == "row") {
        rows = ReadDoubles(group.get(), col, path, at);
        have_row = true;
        continue;
      }
      table.columns[col] = ReadDoubles(group.get(), col, path, at);
      table.units[col] = ReadUnits(group.get(), col, path, at);
      table.column_names.push_back(col);
    }
    if (!have_row) {
      throw std::runtime_error(fmt::format(
          "trajectory record '{}': auxiliary table {} has no 'row' dataset", path, where));
    }
    std::size_t n = rows.size();
    for (const auto& [col, values] : table.columns) n = std::min(n, values.size());
    while (n > 0 && rows[n - 1] == 0.0) --n;
    for (auto& [col, values] : table.columns) values.resize(n);
    table.rows = n;
    record->aux[name] = std::move(table);
  }
}

/// `finished` and the termination attributes; a record without them was
/// killed or crashed.
void ReadTermination(hid_t root, const std::string& path, TrajectoryRecord* record) {
  record->finished = hdf5::HasAttribute(root, "finished", RecordChecker(path, "/")) &&
                     ReadAttribute<std::int64_t>(root, "finished", path, "/") == 1;
  if (record->finished) {
    record->termination.kind = TerminationKindFromName(
        ReadAttribute<std::string>(root, "termination_kind", path, "/"), path);
    record->termination.reason = ReadAttribute<std::string>(root, "termination_reason", path, "/");
    record->termination.t_s = ReadAttribute<double>(root, "t_end_s", path, "/");
    return;
  }
  // Say so rather than leave the default (a normal end) in place.
  const auto t = record->columns.find("t_s");
  record->termination.kind = TerminationKind::kAborted;
  record->termination.t_s =
      t != record->columns.end() && !t->second.empty() ? t->second.back() : 0.0;
  record->termination.reason = fmt::format(
      "record not finished: the run stopped before writing its end (killed or crashed); "
      "{} points survive, the last at t = {} s",
      record->size(), record->termination.t_s);
}

/// /snapshot: arrays of reals as datasets, integers and strings as attributes.
void ReadSnapshot(hid_t root, const std::string& path, StateSnapshot* snapshot) {
  const hdf5::Checker c = RecordChecker(path, "/snapshot");
  Handle group = hdf5::Group(H5Gopen2(root, "snapshot", H5P_DEFAULT), c, "opening");
  for (const std::string& name : LinkNames(group.get(), path, "/snapshot")) {
    snapshot->reals[name] = ReadDoubles(group.get(), name, path, "/snapshot/" + name);
  }
  for (const std::string& name : AttributeNames(group.get(), path, "/snapshot")) {
    const std::string op = fmt::format("reading the type of attribute '{}'", name);
    Handle attr = hdf5::Attribute(H5Aopen(group.get(), name.c_str(), H5P_DEFAULT), c, op);
    Handle type = hdf5::Type(H5Aget_type(attr.get()), c, op);
    const H5T_class_t type_class = H5Tget_class(type.get());
    if (type_class == H5T_INTEGER) {
      snapshot->integers[name] = ReadAttribute<std::int64_t>(group.get(), name, path, "/snapshot");
    } else if (type_class == H5T_STRING) {
      snapshot->strings[name] = ReadAttribute<std::string>(group.get(), name, path, "/snapshot");
    } else {
      c.Refuse(fmt::format("attribute '{}' is neither an integer nor a string", name));
    }
  }
}

}  // namespace

TrajectoryRecord ReadTrajectoryRecord(const std::string& path) {
  QuietHdf5Errors quiet;
  Handle file = OpenRecordForReading(path);
  const hid_t root = file.get();
  TrajectoryRecord record;
  record.header = ReadHeader(root, path);
  ReadPoints(root, path, &record);
  ReadAuxTables(root, path, &record);
  ReadTermination(root, path, &record);
  // A snapshot is only complete, and safe to resume from, in a finished record
  // (Finish writes `finished` after it).
  if (record.finished && hdf5::HasLink(root, "snapshot", RecordChecker(path, "/"))) {
    ReadSnapshot(root, path, &record.snapshot);
  }
  Close(file, path, "closing the file");
  return record;
}

}  // namespace storesep::core

namespace storesep::core {

std::unique_ptr<RecordSink> ResumeHdf5RecordWriter(const std::string& path,
                                                   const RecordHeader& header,
                                                   const ResumableRecord& resumable,
                                                   double flush_interval_s) {
  const std::string temporary = path + ".resume-tmp";
  auto writer = std::make_unique<Hdf5RecordWriter>(temporary, flush_interval_s);
  writer->Begin(header);
  const TrajectoryRecord& old = resumable.record;
  for (std::size_t i = 0; i < resumable.points; ++i) {
    TrajectoryPoint point;
    for (std::size_t c = 0; c < kNumColumns; ++c) {
      point.values[c] = old.column(std::string(kColumns[c].name))[i];
    }
    point.source = old.sources[i];
    writer->Append(point);
  }
  for (std::size_t t = 0; t < header.aux_tables.size(); ++t) {
    const AuxTableSpec& spec = header.aux_tables[t];
    const auto table = old.aux.find(spec.name);
    if (table == old.aux.end()) continue;
    std::vector<double> row(spec.columns.size());
    for (std::size_t r = 0; r < table->second.rows; ++r) {
      for (std::size_t c = 0; c < spec.columns.size(); ++c) {
        row[c] = table->second.column(spec.columns[c].name)[r];
      }
      writer->AppendAux(t, row);
    }
  }
  for (const std::vector<std::uint8_t>& bytes : resumable.snapshot_rows) {
    const StateSnapshot s = DecodeSnapshot(bytes);
    writer->AppendSnapshotBytes(bytes, s.integers.at(std::string(kSnapshotPointsKey)));
  }
  writer->MoveTo(path);
  return writer;
}

}  // namespace storesep::core
