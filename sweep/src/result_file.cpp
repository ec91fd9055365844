// The sweep result file (result_file.hpp), written from the journal and read
// back. Layout in docs/sweep.md ("Result file"); keep the two in agreement.
#include "storesep/sweep/result_file.hpp"

#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <map>

#include "storesep/core/hdf5_probe.hpp"
#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/trajectory_point.hpp"
#include "storesep/core/version.hpp"
#include "storesep/sweep/journal.hpp"

namespace storesep::sweep {

using core::BuildVersion;
using core::ColumnInfo;
using core::kColumns;
using core::kNumColumns;
namespace hdf5 = core::hdf5;

namespace {

constexpr const char* kFormatName = "storesep-sweep";
constexpr std::int64_t kFormatVersion = 1;

using QuietErrors = hdf5::QuietHdf5Errors;

[[noreturn]] void Fail(const std::string& path, std::string_view what) {
  const std::string detail = hdf5::TakeHdf5ErrorDetail();
  throw std::runtime_error(fmt::format("sweep file '{}': {} failed{}{}", path, what,
                                       detail.empty() ? "" : ": HDF5 says ", detail));
}

/// One HDF5 identifier, closed with its H5*close; checked when made.
class Id : public hdf5::Handle {
 public:
  Id(hid_t id, Closer close, const std::string& path, std::string_view what)
      : Handle(id, close) {
    if (id < 0) Fail(path, what);
  }
};

void Check(herr_t status, const std::string& path, std::string_view what) {
  if (status < 0) Fail(path, what);
}

class FileWriter {
 public:
  explicit FileWriter(std::string path)
      : path_(std::move(path)), check_(path_, "sweep file", [p = path_](const std::string& m) {
          throw std::runtime_error(fmt::format("sweep file '{}': {}", p, m));
        }) {
    // No object modification times: a file depends on its content only, so a
    // resumed sweep writes the same bytes as an uninterrupted one.
    // (The root group's too: the 1.10 format's object headers carry times.)
    Id fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose, path_, "creating file properties");
    Check(H5Pset_obj_track_times(fcpl.get(), false), path_, "file properties");
    const hdf5::Handle fapl = hdf5::ChecksummedFormatAccess(check_);
    file_ = H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get());
    if (file_ < 0) throw std::runtime_error(fmt::format("sweep file '{}': cannot create", path_));
    gcpl_ = H5Pcreate(H5P_GROUP_CREATE);
    dcpl_ = H5Pcreate(H5P_DATASET_CREATE);
    Check(H5Pset_obj_track_times(gcpl_, false), path_, "group properties");
    Check(H5Pset_obj_track_times(dcpl_, false), path_, "dataset properties");
    Check(H5Pset_link_creation_order(gcpl_, H5P_CRT_ORDER_TRACKED), path_, "group properties");
  }
  ~FileWriter() {
    H5Pclose(dcpl_);
    H5Pclose(gcpl_);
    if (file_ >= 0) H5Fclose(file_);
  }
  FileWriter(const FileWriter&) = delete;
  FileWriter& operator=(const FileWriter&) = delete;

  hid_t root() const { return file_; }
  void Close() {
    groups_.clear();
    Check(H5Fclose(file_), path_, "closing");
    file_ = -1;
  }

  hid_t Group(hid_t parent, const std::string& name) {
    const hid_t g = H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, gcpl_, H5P_DEFAULT);
    if (g < 0) throw std::runtime_error(fmt::format("sweep file '{}': creating group {} failed", path_, name));
    groups_.push_back(std::make_unique<Id>(g, H5Gclose, path_, name));
    return g;
  }

  void Doubles(hid_t parent, const std::string& name, const std::vector<double>& v,
               const std::string& units, const std::string& description = "") {
    const hid_t d = Dataset(parent, name, H5T_IEEE_F64LE, v.size());
    Check(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), path_, name);
    StringAttribute(d, "units", units);
    if (!description.empty()) StringAttribute(d, "description", description);
    H5Dclose(d);
  }
  /// A rows x `columns` float64 dataset from row-major values.
  void Matrix(hid_t parent, const std::string& name, const std::vector<double>& v,
              std::size_t columns) {
    const hsize_t dims[2] = {v.size() / columns, columns};
    Id space(H5Screate_simple(2, dims, nullptr), H5Sclose, path_, name);
    Id d(H5Dcreate2(parent, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, dcpl_,
                    H5P_DEFAULT),
         H5Dclose, path_, "creating " + name);
    Check(H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), path_, name);
  }
  void Integers(hid_t parent, const std::string& name, const std::vector<std::int64_t>& v,
                const std::string& description) {
    const hid_t d = Dataset(parent, name, H5T_STD_I64LE, v.size());
    Check(H5Dwrite(d, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), path_, name);
    StringAttribute(d, "description", description);
    H5Dclose(d);
  }
  void Strings(hid_t parent, const std::string& name, const std::vector<std::string>& v,
               const std::string& description = "") {
    hdf5::WriteStringDataset(parent, name, v, false, dcpl_, check_);
    if (description.empty()) return;
    const Id d(H5Dopen2(parent, name.c_str(), H5P_DEFAULT), H5Dclose, path_, "opening " + name);
    StringAttribute(d.get(), "description", description);
  }
  void Text(hid_t parent, const std::string& name, const std::string& text) {
    hdf5::WriteStringDataset(parent, name, {text}, true, dcpl_, check_);
  }
  void StringAttribute(hid_t object, const std::string& name, const std::string& value) {
    hdf5::WriteStringAttribute(object, name, value, check_);
  }
  void IntegerAttribute(hid_t object, const std::string& name, std::int64_t value) {
    Id space(H5Screate(H5S_SCALAR), H5Sclose, path_, name);
    Id a(H5Acreate2(object, name.c_str(), H5T_STD_I64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
         H5Aclose, path_, "attribute " + name);
    Check(H5Awrite(a.get(), H5T_NATIVE_INT64, &value), path_, "attribute " + name);
  }

 private:
  hid_t Dataset(hid_t parent, const std::string& name, hid_t type, std::size_t n) {
    const hsize_t dims = n;
    Id space(H5Screate_simple(1, &dims, nullptr), H5Sclose, path_, name);
    const hid_t d =
        H5Dcreate2(parent, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl_, H5P_DEFAULT);
    if (d < 0) throw std::runtime_error(fmt::format("sweep file '{}': creating {} failed", path_, name));
    return d;
  }

  std::string path_;
  hdf5::Checker check_;
  hid_t file_ = -1;
  hid_t gcpl_ = -1, dcpl_ = -1;
  std::vector<std::unique_ptr<Id>> groups_;
};

std::string TrajectoryName(std::int64_t case_index) { return fmt::format("case_{:06d}", case_index); }

}  // namespace

std::map<std::string, std::int64_t> WriteSweepFile(const Study& study,
                                                   const std::string& journal_dir,
                                                   const std::string& output_h5,
                                                   const std::string& aero_source) {
  const std::vector<CaseResult> cases = CollectJournal(study, journal_dir);
  std::map<std::string, std::int64_t> by_status;
  for (const CaseResult& r : cases) ++by_status[CaseStatusName(r.failed)];
  // Written under a temporary name and renamed: a kill while merging leaves
  // the journal and no half-written result.
  const std::string tmp = output_h5 + ".tmp";
  {
    QuietErrors quiet;
    FileWriter w(tmp);
    w.StringAttribute(w.root(), "format", kFormatName);
    w.IntegerAttribute(w.root(), "format_version", kFormatVersion);
    w.StringAttribute(w.root(), "build_version", BuildVersion());
    w.StringAttribute(w.root(), "title", study.name);

    const hid_t s = w.Group(w.root(), "study");
    w.Text(s, "study_toml", study.text);
    w.Text(s, "base_deck_toml", study.base.merged_toml);
    w.StringAttribute(s, "aero_source", aero_source);
    w.IntegerAttribute(s, "seed", static_cast<std::int64_t>(study.seed));
    w.IntegerAttribute(s, "samples", study.samples);
    w.IntegerAttribute(s, "grid_points", study.grid_points);
    w.IntegerAttribute(s, "case_count", study.case_count);
    std::vector<std::string> keys, kinds;
    for (const SweepParameter& p : study.parameters) {
      keys.push_back(p.key);
      kinds.push_back(p.distribution ? (p.distribution->kind == Distribution::Kind::kUniform
                                            ? "uniform"
                                            : "normal")
                                     : "grid");
      if (p.relative) kinds.back() += " relative";
    }
    w.Strings(s, "parameter_keys", keys, "varied deck keys, in study order");
    w.Strings(s, "parameter_kinds", kinds, "grid, uniform or normal; relative: times the base value");

    const hid_t c = w.Group(w.root(), "cases");
    const hid_t in = w.Group(c, "inputs");
    for (std::size_t j = 0; j < keys.size(); ++j) {
      std::vector<double> v;
      for (const CaseResult& r : cases) v.push_back(r.inputs[j]);
      w.Doubles(in, keys[j], v, "deck key", "the value of the deck key in this case");
    }
    std::vector<std::int64_t> index, safe, failed, points;
    std::vector<std::string> status, reason, termination;
    std::map<std::string, std::vector<double>> metric;
    for (const CaseResult& r : cases) {
      index.push_back(r.case_index);
      safe.push_back(r.safe() ? 1 : 0);
      failed.push_back(r.failed);
      points.push_back(r.points);
      status.push_back(CaseStatusName(r.failed));
      reason.push_back(r.reason);
      termination.push_back(r.termination);
      metric["miss_distance_ft"].push_back(r.miss_distance_ft);
      metric["t_closest_approach_s"].push_back(r.t_closest_approach_s);
      metric["final_separation_ft"].push_back(r.final_separation_ft);
      metric["peak_pitch_deg"].push_back(r.peak_pitch_deg);
      metric["peak_yaw_deg"].push_back(r.peak_yaw_deg);
      metric["peak_roll_deg"].push_back(r.peak_roll_deg);
      metric["t_end_s"].push_back(r.t_end_s);
    }
    w.Integers(c, "case", index, "case number");
    w.Integers(c, "safe", safe, "1 safe, 0 unsafe");
    w.Integers(c, "failed", failed,
               "failed criteria: 1 invalid, 2 abnormal, 4 clearance, 8 attitude, 16 return");
    w.Strings(c, "status", status, "safe, or the first failed criterion");
    w.Strings(c, "reason", reason, "every failed criterion with its value and time");
    w.Strings(c, "termination", termination, "how the run ended (none: invalid case)");
    w.Integers(c, "points", points, "recorded points");
    const std::pair<const char*, const char*> units[] = {
        {"miss_distance_ft", "ft"},      {"t_closest_approach_s", "s"},
        {"final_separation_ft", "ft"},   {"peak_pitch_deg", "deg"},
        {"peak_yaw_deg", "deg"},         {"peak_roll_deg", "deg"},
        {"t_end_s", "s"}};
    for (const auto& [name, unit] : units) w.Doubles(c, name, metric[name], unit);

    const hid_t e = w.Group(w.root(), "envelope");
    w.StringAttribute(e, "x_parameter", study.output.envelope[0]);
    w.StringAttribute(e, "y_parameter", study.output.envelope[1]);
    for (int axis = 0; axis < 2; ++axis) {
      const auto it = std::find(keys.begin(), keys.end(), study.output.envelope[axis]);
      if (it == keys.end()) continue;
      const std::size_t j = static_cast<std::size_t>(it - keys.begin());
      std::vector<double> v;
      for (const CaseResult& r : cases) v.push_back(r.inputs[j]);
      w.Doubles(e, axis == 0 ? "x" : "y", v, "deck key", keys[j]);
    }
    w.Integers(e, "safe", safe, "1 safe, 0 unsafe");

    // One 2-D dataset per kept case (rows of the trajectory point columns):
    // thousands of kept cases stay thousands of datasets, not hundreds of thousands.
    const hid_t t = w.Group(w.root(), "trajectories");
    std::vector<std::string> names, column_units;
    for (const ColumnInfo& col : kColumns) {
      names.emplace_back(col.name);
      column_units.emplace_back(col.unit);
    }
    w.Strings(t, "columns", names, "the columns of every points dataset, in order");
    w.Strings(t, "units", column_units, "the unit of each column");
    for (const CaseResult& r : cases) {
      if (r.trajectory.empty()) continue;
      const hid_t g = w.Group(t, TrajectoryName(r.case_index));
      w.IntegerAttribute(g, "case", r.case_index);
      w.StringAttribute(g, "status", CaseStatusName(r.failed));
      w.StringAttribute(g, "reason", r.reason);
      w.Matrix(g, "points", r.trajectory, kNumColumns);
    }
    w.Close();
  }
  std::filesystem::rename(tmp, output_h5);
  std::filesystem::remove_all(journal_dir);
  return by_status;
}

// ---------------------------------------------------------------------------
// Reading back.

namespace {

/// The result file as read: every dataset and attribute through the checked
/// readers of core/hdf5_util.hpp (type, rank, size), so that a damaged or
/// foreign file is an error naming the file and the part, not a crash.
class FileReader {
 public:
  explicit FileReader(const std::string& path)
      : check_(path, "sweep file", [path](const std::string& m) {
          throw std::runtime_error(fmt::format("sweep file '{}': {}", path, m));
        }) {
    if (const auto problem = core::InputFileProblem(path))
      throw std::runtime_error(fmt::format("sweep file '{}': {}", path, *problem));
    if (const auto problem = hdf5::Hdf5StructureProblem(path))
      throw std::runtime_error(fmt::format("sweep file '{}': {}", path, *problem));
    file_ = hdf5::File(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), check_,
                       "opening as HDF5");
  }
  hid_t root() const { return file_.get(); }
  const hdf5::Checker& check() const { return check_; }

  hdf5::Handle Open(hid_t parent, const std::string& name) const {
    if (!hdf5::HasLink(parent, name.c_str(), check_)) check_.Refuse(fmt::format("no '{}'", name));
    return hdf5::Group(H5Gopen2(parent, name.c_str(), H5P_DEFAULT), check_, "opening " + name);
  }
  bool Exists(hid_t parent, const std::string& name) const {
    return hdf5::HasLink(parent, name.c_str(), check_);
  }
  std::string StringAttribute(hid_t object, const std::string& name) const {
    if (!hdf5::HasAttribute(object, name.c_str(), check_))
      check_.Refuse(fmt::format("no attribute '{}'", name));
    return hdf5::ReadStringAttribute(object, name, check_);
  }
  /// A dataset of one value per case: `cases` of them.
  template <typename T>
  std::vector<T> PerCase(hid_t parent, const std::string& name, std::size_t cases) const {
    std::vector<T> v = hdf5::ReadNumericDataset<T>(parent, name, check_);
    if (v.size() != cases) check_.Refuse(fmt::format("'{}' holds {} values for {} cases", name, v.size(), cases));
    return v;
  }
  std::vector<std::string> PerCaseStrings(hid_t parent, const std::string& name,
                                          std::size_t cases) const {
    std::vector<std::string> v = hdf5::ReadStringDataset(parent, name, check_);
    if (v.size() != cases) check_.Refuse(fmt::format("'{}' holds {} values for {} cases", name, v.size(), cases));
    return v;
  }

 private:
  hdf5::Checker check_;
  hdf5::Handle file_;
};

}  // namespace

SweepTable ReadSweepFile(const std::string& path) {
  QuietErrors quiet;
  const FileReader f(path);
  const hdf5::Checker& check = f.check();
  if (!hdf5::HasAttribute(f.root(), "format", check) ||
      f.StringAttribute(f.root(), "format") != kFormatName) {
    throw std::runtime_error(fmt::format("sweep file '{}': not a storesep sweep result", path));
  }
  SweepTable table;
  const hdf5::Handle study = f.Open(f.root(), "study");
  table.study_toml = hdf5::ReadTextDataset(study.get(), "study_toml", check);
  table.parameter_keys = hdf5::ReadStringDataset(study.get(), "parameter_keys", check);
  const hdf5::Handle env = f.Open(f.root(), "envelope");
  table.envelope = {f.StringAttribute(env.get(), "x_parameter"),
                    f.StringAttribute(env.get(), "y_parameter")};
  const hdf5::Handle c = f.Open(f.root(), "cases");
  const hdf5::Handle in = f.Open(c.get(), "inputs");
  const std::vector<std::int64_t> index = hdf5::ReadNumericDataset<std::int64_t>(c.get(), "case", check);
  const std::size_t n = index.size();
  const auto failed = f.PerCase<std::int64_t>(c.get(), "failed", n);
  const auto points = f.PerCase<std::int64_t>(c.get(), "points", n);
  const auto reason = f.PerCaseStrings(c.get(), "reason", n);
  const auto termination = f.PerCaseStrings(c.get(), "termination", n);
  std::vector<std::vector<double>> inputs;
  for (const std::string& k : table.parameter_keys) inputs.push_back(f.PerCase<double>(in.get(), k, n));
  const auto metric = [&](const char* name) { return f.PerCase<double>(c.get(), name, n); };
  const auto miss = metric("miss_distance_ft"), tca = metric("t_closest_approach_s"),
             sep = metric("final_separation_ft"), pitch = metric("peak_pitch_deg"),
             yaw = metric("peak_yaw_deg"), roll = metric("peak_roll_deg"), tend = metric("t_end_s");
  const hdf5::Handle traj = f.Open(f.root(), "trajectories");
  for (std::size_t i = 0; i < n; ++i) {
    CaseResult r;
    r.case_index = index[i];
    for (const auto& column : inputs) r.inputs.push_back(column[i]);
    if (failed[i] < 0 || failed[i] > std::numeric_limits<std::uint32_t>::max())
      check.Refuse(fmt::format("case {}: failed = {} is not a set of criteria", index[i], failed[i]));
    r.failed = static_cast<std::uint32_t>(failed[i]);
    r.reason = reason[i];
    r.termination = termination[i];
    r.points = points[i];
    r.miss_distance_ft = miss[i];
    r.t_closest_approach_s = tca[i];
    r.final_separation_ft = sep[i];
    r.peak_pitch_deg = pitch[i];
    r.peak_yaw_deg = yaw[i];
    r.peak_roll_deg = roll[i];
    r.t_end_s = tend[i];
    const std::string name = TrajectoryName(r.case_index);
    if (f.Exists(traj.get(), name)) {
      const hdf5::Handle g = f.Open(traj.get(), name);
      std::vector<hsize_t> dims;
      r.trajectory = hdf5::ReadNumericDataset<double>(g.get(), "points", check, 2, &dims);
      if (dims.size() != 2 || dims[1] != kNumColumns)
        check.Refuse(fmt::format("{}/points is not a table of {} columns", name, kNumColumns));
    }
    table.cases.push_back(std::move(r));
  }
  return table;
}

}  // namespace storesep::sweep
