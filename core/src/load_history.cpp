#include "storesep/core/load_history.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <fmt/format.h>

#include "storesep/core/crosscheck.hpp"
#include "storesep/core/csv_table.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/hdf5_probe.hpp"
#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/units.hpp"

namespace storesep::core {

namespace {

constexpr const char* kKind = "load history";
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Most rows a table may have (bounded memory: 48 bytes a row).
constexpr std::size_t kMaxRows = 50'000'000;

std::string Extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  return ext;
}

/// The six component columns a header names, or which are missing.
struct ColumnChoice {
  LoadKind kind = LoadKind::kLoads;
  std::array<std::string, 6> names;
  std::array<double, 6> sign{1, 1, 1, 1, 1, 1};  ///< CN, CA give -CZ, -CX
};

ColumnChoice ChooseColumns(const std::vector<std::string>& header, const std::string& path) {
  auto has = [&](const char* name) {
    return std::find(header.begin(), header.end(), name) != header.end();
  };
  ColumnChoice choice;
  const bool loads = std::any_of(kLoadColumns.begin(), kLoadColumns.end(), has);
  choice.kind = loads ? LoadKind::kLoads : LoadKind::kCoefficients;
  for (std::size_t k = 0; k < 6; ++k) {
    choice.names[k] = loads ? kLoadColumns[k] : kCoefficientColumns[k];
  }
  if (!loads && !has("CX") && has("CA")) choice.names[0] = "CA", choice.sign[0] = -1.0;
  if (!loads && !has("CZ") && has("CN")) choice.names[2] = "CN", choice.sign[2] = -1.0;
  if (!has("t_s")) {
    throw TableError(kKind, path, 0, 0, "t_s",
                     fmt::format("required column missing (the header has: {})",
                                 fmt::join(header, ", ")));
  }
  for (const std::string& name : choice.names) {
    if (!has(name.c_str())) {
      throw TableError(
          kKind, path, 0, 0, name,
          fmt::format("required column missing: a table gives t_s and either the loads {} or "
                      "the coefficients {} (CN, CA for -CZ, -CX) (the header has: {})",
                      fmt::join(kLoadColumns, ", "), fmt::join(kCoefficientColumns, ", "),
                      fmt::join(header, ", ")));
    }
  }
  return choice;
}

/// Times must increase strictly: a row at or before its predecessor is named.
void CheckTimes(const LoadHistoryTable& t, const std::string& path) {
  if (t.t_s.size() < 2) {
    throw TableError(kKind, path, 0, 0, "t_s",
                     fmt::format("{} row(s); at least 2 are needed to interpolate", t.t_s.size()));
  }
  for (std::size_t i = 1; i < t.t_s.size(); ++i) {
    if (!(t.t_s[i] > t.t_s[i - 1])) {
      throw TableError(kKind, path, i + 1, t.lines.empty() ? 0 : t.lines[i], "t_s",
                       fmt::format("time runs backwards or repeats ({:.17g} s after {:.17g} s): "
                                   "times must increase from row to row",
                                   t.t_s[i], t.t_s[i - 1]));
    }
  }
}

LoadHistoryTable ReadCsv(const std::string& path) {
  const CsvTable csv = ReadCsvTable(path, kKind);
  const ColumnChoice choice = ChooseColumns(csv.names, path);
  if (csv.rows() > kMaxRows) {
    throw TableError(kKind, path, 0, 0, "", fmt::format("{} rows: more than {}", csv.rows(), kMaxRows));
  }
  LoadHistoryTable t;
  t.kind = choice.kind;
  t.t_s = csv.columns[csv.Find("t_s")];
  for (std::size_t k = 0; k < 6; ++k) {
    t.components[k] = csv.columns[csv.Find(choice.names[k])];
    for (double& v : t.components[k]) v *= choice.sign[k];
  }
  t.lines = csv.lines;
  return t;
}

/// Errors reading `path` (the column `column`, if any) as TableErrors.
hdf5::Checker ReadChecker(const std::string& path, const std::string& column = {}) {
  return hdf5::Checker(path, "reading", [path, column](const std::string& message) {
    throw TableError(kKind, path, 0, 0, column, message);
  });
}

std::vector<std::string> DatasetNames(hid_t group) {
  std::vector<std::string> names;
  if (!hdf5::ListNames(group, true, H5_INDEX_NAME, &names)) H5Eclear2(H5E_DEFAULT);
  return names;
}

std::vector<double> ReadColumn(hid_t group, const std::string& name, const std::string& path) {
  const hdf5::Checker c = ReadChecker(path, name);
  std::vector<hsize_t> dims;
  const std::vector<double> v = hdf5::ReadNumericDataset<double>(group, name, c, 1, &dims);
  if (dims.size() != 1) c.Refuse("expected a 1-D dataset");
  if (v.size() > kMaxRows) c.Refuse(fmt::format("{} rows: more than {}", v.size(), kMaxRows));
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (std::isnan(v[i])) throw TableError(kKind, path, i + 1, 0, name, "value is NaN");
    if (!std::isfinite(v[i])) throw TableError(kKind, path, i + 1, 0, name, "value is infinite");
  }
  return v;
}

LoadHistoryTable ReadHdf5(const std::string& path) {
  const hdf5::QuietHdf5Errors quiet;
  if (const auto problem = InputFileProblem(path)) throw TableError(kKind, path, 0, 0, "", *problem);
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw TableError(kKind, path, 0, 0, "", "not an HDF5 file");
  }
  if (const auto problem = hdf5::Hdf5StructureProblem(path))
    throw TableError(kKind, path, 0, 0, "", *problem);
  const hdf5::Checker c = ReadChecker(path);
  const hdf5::Handle file = hdf5::File(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), c, "opening");
  if (!hdf5::HasLink(file.get(), "load_history", c)) {
    throw TableError(kKind, path, 0, 0, "", "no group /load_history");
  }
  const hdf5::Handle group =
      hdf5::Group(H5Gopen2(file.get(), "load_history", H5P_DEFAULT), c, "opening /load_history");
  const std::vector<std::string> names = DatasetNames(group.get());
  const ColumnChoice choice = ChooseColumns(names, path);
  LoadHistoryTable t;
  t.kind = choice.kind;
  t.t_s = ReadColumn(group.get(), "t_s", path);
  for (std::size_t k = 0; k < 6; ++k) {
    t.components[k] = ReadColumn(group.get(), choice.names[k], path);
    if (t.components[k].size() != t.t_s.size()) {
      throw TableError(kKind, path, 0, 0, choice.names[k],
                       fmt::format("{} rows, but t_s has {}", t.components[k].size(), t.t_s.size()));
    }
    for (double& v : t.components[k]) v *= choice.sign[k];
  }
  return t;
}

const std::array<const char*, 6>& ColumnNames(LoadKind kind) {
  return kind == LoadKind::kLoads ? kLoadColumns : kCoefficientColumns;
}

void WriteCsv(const LoadHistoryTable& t, const std::string& path,
              const std::vector<std::string>& comment) {
  fmt::memory_buffer buf;
  for (const std::string& line : comment) fmt::format_to(std::back_inserter(buf), "# {}\n", line);
  fmt::format_to(std::back_inserter(buf), "t_s,{}\n", fmt::join(ColumnNames(t.kind), ","));
  for (std::size_t i = 0; i < t.t_s.size(); ++i) {
    // 17 significant digits: every double reads back to the same bits.
    fmt::format_to(std::back_inserter(buf), "{:.17g}", t.t_s[i]);
    for (std::size_t k = 0; k < 6; ++k) fmt::format_to(std::back_inserter(buf), ",{:.17g}", t.components[k][i]);
    buf.push_back('\n');
  }
  std::ofstream out(path, std::ios::out | std::ios::trunc | std::ios::binary);
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  out.close();
  if (!out) throw std::runtime_error(fmt::format("load history '{}': writing failed", path));
}

void WriteHdf5(const LoadHistoryTable& t, const std::string& path,
               const std::vector<std::string>& comment) {
  const hdf5::QuietHdf5Errors quiet;
  const hdf5::Checker c(path, "writing", [path](const std::string& message) {
    throw std::runtime_error(fmt::format("load history '{}': {}", path, message));
  });
  const hdf5::Handle fapl = hdf5::ChecksummedFormatAccess(c);
  hdf5::Handle file = hdf5::File(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), c, "creating");
  hdf5::Handle group = hdf5::Group(
      H5Gcreate2(file.get(), "load_history", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), c, "creating /load_history");
  hdf5::WriteStringAttribute(group.get(), "description", fmt::format("{}", fmt::join(comment, "\n")), c);
  const hsize_t n = t.t_s.size();
  auto write = [&](const char* name, const std::vector<double>& v, const char* unit) {
    hdf5::Handle space = hdf5::Space(H5Screate_simple(1, &n, nullptr), c, "creating a dataspace");
    hdf5::Handle dataset = hdf5::Dataset(
        H5Dcreate2(group.get(), name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
        c, fmt::format("creating /load_history/{}", name));
    c(H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()),
      fmt::format("writing /load_history/{}", name));
    hdf5::WriteStringAttribute(dataset.get(), "units", unit, c);
    dataset.Close(c, "closing a dataset");
  };
  write("t_s", t.t_s, "s");
  const std::array<const char*, 6> units = t.kind == LoadKind::kLoads
                                               ? std::array<const char*, 6>{"lb", "lb", "lb", "ft-lb", "ft-lb", "ft-lb"}
                                               : std::array<const char*, 6>{"1", "1", "1", "1", "1", "1"};
  for (std::size_t k = 0; k < 6; ++k) write(ColumnNames(t.kind)[k], t.components[k], units[k]);
  group.Close(c, "closing /load_history");
  file.Close(c, "closing the file");
}

/// Force and moment scales of a coefficient row: q_A S, and q_A S l for
/// (C_l, C_m, C_n) on (l_3, l_1, l_2) as the core's App. H moments.
std::pair<double, Vec3> Scales(const LoadReference& ref, double q_psf) {
  const double qS = q_psf * ref.ref_area_ft2;
  return {qS, qS * Vec3(ref.l3_ft, ref.l1_ft, ref.l2_ft)};
}

}  // namespace

Mat3 LoadFrame::R_BS(const Mat3& R_BF, const Mat3& R_BP) const {
  switch (axes) {
    case LoadAxes::kBody: return Mat3::Identity();
    case LoadAxes::kFlight: return R_BF;
    case LoadAxes::kPylon: return R_BP;
    case LoadAxes::kRotated: return R_BF * R_SF.transpose();
  }
  return Mat3::Identity();
}

Coefficients BodyCoefficientsFromLoads(const LoadComponents& row, LoadKind kind,
                                       const LoadFrame& frame, const LoadReference& ref,
                                       double q_psf, const Mat3& R_BF, const Mat3& R_BP) {
  const auto [qS, qSl] = Scales(ref, q_psf);
  Vec3 F_S(row[0], row[1], row[2]), M_S(row[3], row[4], row[5]);
  if (kind == LoadKind::kCoefficients) {
    F_S *= qS;
    M_S = M_S.cwiseProduct(qSl);
  }
  const Mat3 R_BS = frame.R_BS(R_BF, R_BP);
  const Vec3 F_B = R_BS * F_S;
  // Moment about the cg = moment about the point + (point - cg) x F.
  const Vec3 M_B = R_BS * M_S + frame.moment_point_B_ft.cross(F_B);
  const Vec3 Cm = M_B.cwiseQuotient(qSl);
  return {-F_B.z() / qS, F_B.y() / qS, -F_B.x() / qS, Cm.x(), Cm.y(), Cm.z()};
}

LoadComponents LoadsFromBodyCoefficients(const Coefficients& C, LoadKind kind,
                                         const LoadFrame& frame, const LoadReference& ref,
                                         double q_psf, const Mat3& R_BF, const Mat3& R_BP) {
  const auto [qS, qSl] = Scales(ref, q_psf);
  const Vec3 F_B = qS * Vec3(-C.CA, C.CY, -C.CN);
  const Vec3 M_cg_B = Vec3(C.Cl, C.Cm, C.Cn).cwiseProduct(qSl);
  const Mat3 R_SB = frame.R_BS(R_BF, R_BP).transpose();
  Vec3 F_S = R_SB * F_B, M_S = R_SB * (M_cg_B - frame.moment_point_B_ft.cross(F_B));
  if (kind == LoadKind::kCoefficients) {
    F_S /= qS;
    M_S = M_S.cwiseQuotient(qSl);
  }
  return {F_S.x(), F_S.y(), F_S.z(), M_S.x(), M_S.y(), M_S.z()};
}

LoadHistoryTable ReadLoadHistory(const std::string& path) {
  const std::string ext = Extension(path);
  LoadHistoryTable t;
  if (ext == ".csv") {
    t = ReadCsv(path);
  } else if (ext == ".h5" || ext == ".hdf5") {
    t = ReadHdf5(path);
  } else {
    throw TableError(kKind, path, 0, 0, "",
                     fmt::format("unknown extension '{}' (expected .csv, .h5 or .hdf5)", ext));
  }
  CheckTimes(t, path);
  return t;
}

void WriteLoadHistory(const LoadHistoryTable& table, const std::string& path,
                      const std::vector<std::string>& comment) {
  const std::string ext = Extension(path);
  if (ext == ".csv") return WriteCsv(table, path, comment);
  if (ext == ".h5" || ext == ".hdf5") return WriteHdf5(table, path, comment);
  throw std::runtime_error(
      fmt::format("load history '{}': unknown extension '{}' (expected .csv, .h5 or .hdf5)", path, ext));
}

LoadFrame LoadFrameFromConfig(const LoadHistoryAeroConfig& config) {
  LoadFrame f;
  f.axes = config.axes == "flight"    ? LoadAxes::kFlight
           : config.axes == "pylon"   ? LoadAxes::kPylon
           : config.axes == "rotated" ? LoadAxes::kRotated
                                      : LoadAxes::kBody;
  if (config.rotation_from_flight_deg) {
    const auto& r = *config.rotation_from_flight_deg;
    f.R_SF = Tme(DegToRad(r[0]), DegToRad(r[1]), DegToRad(r[2]), Sequence::kPitchYawRoll);
  }
  if (config.moment_point_ft) {
    const auto& p = *config.moment_point_ft;
    f.moment_point_B_ft = Vec3(p[0], p[1], p[2]);
  }
  return f;
}

LoadHistorySource::LoadHistorySource(LoadHistoryTable table, std::string path,
                                     const RunConfig& config)
    : history_(std::move(table.t_s), std::move(table.components)),
      kind_(table.kind),
      frame_(LoadFrameFromConfig(config.aero.load_history)),
      reference_{config.store.ref_area_ft2, config.store.l1_ft, config.store.l2_ft,
                 config.store.l3_ft},
      hold_(config.aero.load_history.extrapolate == "hold"),
      hold_from_s_(kNaN),
      path_(std::move(path)),
      axes_name_(config.aero.load_history.axes) {
  const double t0 = config.initial.t_s, t1 = config.termination.t_final_s;
  const std::size_t n = history_.times().size();
  auto line = [&](std::size_t i) { return table.lines.empty() ? std::size_t{0} : table.lines[i]; };
  if (t0 < history_.front()) {
    if (!hold_) {
      throw TableError(kKind, path_, 1, line(0), "t_s",
                       fmt::format("the table starts at t = {:g} s, after the run's start "
                                   "(initial.t_s = {:g} s); set aero.load_history.extrapolate = "
                                   "\"hold\" to hold its first row before it",
                                   history_.front(), t0));
    }
  }
  if (t1 > history_.back()) {
    if (!hold_) {
      throw TableError(kKind, path_, n, line(n - 1), "t_s",
                       fmt::format("the table ends at t = {:g} s, before the run does "
                                   "(termination.t_final_s = {:g} s); set "
                                   "aero.load_history.extrapolate = \"hold\" to hold its last row",
                                   history_.back(), t1));
    }
    hold_from_s_ = history_.back();
  }
}

AeroSample LoadHistorySource::Evaluate(const AeroQuery& query) const {
  AeroSample s;
  // Held outside the table's times ("hold"); with "error" the run lies inside,
  // and an integrator's step a little past the end continues the end polynomial.
  const double t = hold_ ? std::clamp(query.t_s, history_.front(), history_.back()) : query.t_s;
  s.extrapolated = query.t_s < history_.front() || query.t_s > history_.back();
  s.coefficients = BodyCoefficientsFromLoads(history_.At(t), kind_, frame_, reference_,
                                             query.q_psf, query.R_BF, query.R_BP);
  return s;
}

std::string LoadHistorySource::Describe() const {
  std::string held;
  if (!std::isnan(hold_from_s_)) {
    held = fmt::format("; loads held at the last row's from t = {:g} s", hold_from_s_);
  } else if (hold_) {
    held = "; hold beyond the table (not reached)";
  }
  const Vec3& r = frame_.moment_point_B_ft;
  return fmt::format(
      "load history '{}' ({} rows, {:g}..{:g} s, {}, {} axes, moments about ({:g}, {:g}, {:g}) ft "
      "from the cg, cubic Hermite in t{})",
      path_, history_.times().size(), history_.front(), history_.back(),
      kind_ == LoadKind::kLoads ? "loads in lb and ft-lb" : "coefficients", axes_name_, r.x(),
      r.y(), r.z(), held);
}

LoadHistoryTable LoadHistoryFromRecord(const TrajectoryRecord& record, LoadKind kind,
                                       const LoadFrame& frame, const LoadReference& ref) {
  auto column = [&](const char* name) -> const std::vector<double>& {
    const auto it = record.columns.find(name);
    if (it == record.columns.end() || it->second.size() != record.size()) {
      throw std::invalid_argument(fmt::format("the record has no full column {}", name));
    }
    return it->second;
  };
  const auto& t = column("t_s");
  const std::array<const std::vector<double>*, 6> C = {&column("CN"), &column("CY"), &column("CA"),
                                                       &column("Cl"), &column("Cm"), &column("Cn")};
  const auto &q = column("q_psf"), &nu = column("nu_deg"), &eta = column("eta_deg"),
             &omega = column("omega_deg"), &psi_p = column("psi_p_deg"),
             &theta_p = column("theta_p_deg"), &phi_p = column("phi_p_deg");
  LoadHistoryTable out;
  out.kind = kind;
  for (const std::size_t i : SampledPoints(record)) {
    if (!out.t_s.empty() && t[i] < out.t_s.back()) {
      throw std::invalid_argument(fmt::format("the record's t_s decreases at point {}", i + 1));
    }
    if (!out.t_s.empty() && t[i] == out.t_s.back()) {  // a repeated time: the later point wins
      out.t_s.pop_back();
      for (auto& c : out.components) c.pop_back();
    }
    const Mat3 R_BF = Tme(DegToRad(nu[i]), DegToRad(eta[i]), DegToRad(omega[i]), Sequence::kPitchYawRoll);
    const Mat3 R_BP = Tme(DegToRad(psi_p[i]), DegToRad(theta_p[i]), DegToRad(phi_p[i]), Sequence::kEuler);
    const Coefficients c{(*C[0])[i], (*C[1])[i], (*C[2])[i], (*C[3])[i], (*C[4])[i], (*C[5])[i]};
    const LoadComponents row = LoadsFromBodyCoefficients(c, kind, frame, ref, q[i], R_BF, R_BP);
    out.t_s.push_back(t[i]);
    for (std::size_t k = 0; k < 6; ++k) out.components[k].push_back(row[k]);
  }
  return out;
}

}  // namespace storesep::core
