// Grid sets: columns, errors, validation, coverage, and the HDF5 and CSV forms.
// The file layouts are specified in docs/file-formats.md ("Grid sets"); keep
// the two in agreement.
#include "storesep/flowfield/grid_set.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

#include "storesep/core/csv_table.hpp"
#include "storesep/core/hdf5_probe.hpp"
#include "storesep/core/hdf5_util.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/json.hpp"

namespace storesep::flowfield {

namespace internal = core::hdf5;

namespace {

constexpr std::string_view kFormatName = "storesep-grid";
constexpr std::int64_t kFormatVersion = 1;
/// Elements per chunk of the compressed /points datasets.
constexpr hsize_t kChunkElements = 4096;

std::string RowText(std::size_t row, std::size_t line) {
  if (row == 0) {
    return line > 0 ? fmt::format("row 0 (header, line {})", line)
                    : std::string("row 0 (whole file)");
  }
  return line > 0 ? fmt::format("row {} (line {})", row, line) : fmt::format("row {}", row);
}

std::string ColumnText(const std::string& column) {
  return column.empty() ? std::string("all columns") : fmt::format("column '{}'", column);
}

/// The field of a column (double for reals, std::int64_t for run and ndx), for
/// const and non-const points alike.
template <typename Point>
auto& RealRef(Point& p, GridColumn c) {
  switch (c) {
    case GridColumn::kX:
      return p.x_ft;
    case GridColumn::kY:
      return p.y_ft;
    case GridColumn::kZ:
      return p.z_ft;
    case GridColumn::kDpsi:
      return p.dpsi_deg;
    case GridColumn::kDtheta:
      return p.dtheta_deg;
    case GridColumn::kDphi:
      return p.dphi_deg;
    case GridColumn::kAlpha:
      return p.alpha_deg;
    case GridColumn::kBeta:
      return p.beta_deg;
    case GridColumn::kCN:
      return p.coefficients.CN;
    case GridColumn::kCY:
      return p.coefficients.CY;
    case GridColumn::kCA:
      return p.coefficients.CA;
    case GridColumn::kCl:
      return p.coefficients.Cl;
    case GridColumn::kCm:
      return p.coefficients.Cm;
    case GridColumn::kCn:
      return p.coefficients.Cn;
    case GridColumn::kMach:
      return p.mach;
    case GridColumn::kQ:
      return p.q_psf;
    default:
      break;
  }
  throw std::logic_error("grid column is not real-valued");
}

template <typename Point>
auto& IntRef(Point& p, GridColumn c) {
  if (c == GridColumn::kRun) return p.run;
  if (c == GridColumn::kNdx) return p.ndx;
  throw std::logic_error("grid column is not integer-valued");
}

bool IsIntegerColumn(GridColumn c) { return c == GridColumn::kRun || c == GridColumn::kNdx; }

GridColumn ColumnAt(std::size_t i) { return static_cast<GridColumn>(static_cast<int>(i)); }

constexpr std::array<GridColumn, 6> kCoefficientColumns = {GridColumn::kCN, GridColumn::kCY,
                                                           GridColumn::kCA, GridColumn::kCl,
                                                           GridColumn::kCm, GridColumn::kCn};

GridAxisSystem ParseAxisSystem(const std::string& text, const std::string& path, std::size_t line,
                               const std::string& key) {
  for (GridAxisSystem a :
       {GridAxisSystem::kPylon, GridAxisSystem::kFlight, GridAxisSystem::kAircraft}) {
    if (text == GridAxisSystemName(a)) return a;
  }
  throw GridError(
      path, 0, line, key,
      fmt::format("'{}' is not an axis system (expected pylon, flight or aircraft)", text));
}

GridContent ParseContent(const std::string& text, const std::string& path, std::size_t line,
                         const std::string& key) {
  for (GridContent c : {GridContent::kCoefficients, GridContent::kInterference}) {
    if (text == GridContentName(c)) return c;
  }
  throw GridError(
      path, 0, line, key,
      fmt::format("'{}' is not a grid content (expected coefficients or interference)", text));
}

std::string_view Trim(std::string_view s) { return core::TrimCsvField(s); }
bool ParseDouble(std::string_view text, double* out) { return core::ParseCsvNumber(text, out); }

// ---------------------------------------------------------------------------
// HDF5 error factories.

internal::Checker WriteChecker(const std::string& path) {
  return internal::Checker(path, "writing", [path](const std::string& message) {
    throw std::runtime_error(fmt::format("grid file '{}': {}", path, message));
  });
}

internal::Checker ReadChecker(const std::string& path, std::string column = {}) {
  return internal::Checker(path, "reading", [path, column](const std::string& message) {
    throw GridError(path, 0, 0, column, message);
  });
}

// ---------------------------------------------------------------------------
// CSV quoting of metadata strings: core::JsonQuoted writes them.

/// Parses a metadata value: a JSON string (what core::JsonQuoted writes), or
/// the raw trimmed text if it does not start with a quote.
bool UnquoteString(std::string_view text, std::string* out) {
  if (text.empty() || text.front() != '"') {
    *out = std::string(text);
    return true;
  }
  const core::Json quoted = core::Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!quoted.is_string()) return false;
  *out = quoted.get<std::string>();
  return true;
}

bool ParseBool(std::string_view text, bool* out) {
  if (text == "true" || text == "1") {
    *out = true;
    return true;
  }
  if (text == "false" || text == "0") {
    *out = false;
    return true;
  }
  return false;
}

}  // namespace

// ---------------------------------------------------------------------------

const std::array<GridColumnInfo, kNumGridColumns> kGridColumns = {{
    {"x_ft", "ft", "store cg displacement from carriage, X of the grid's axes", false},
    {"y_ft", "ft", "store cg displacement from carriage, Y", false},
    {"z_ft", "ft", "store cg displacement from carriage, Z (down)", false},
    {"dpsi_deg", "deg", "Euler yaw of the store relative to the grid's axes", false},
    {"dtheta_deg", "deg", "Euler pitch of the store relative to the grid's axes", false},
    {"dphi_deg", "deg", "Euler roll of the store relative to the grid's axes", false},
    {"alpha_deg", "deg", "store angle of attack alpha_s", false},
    {"beta_deg", "deg", "store sideslip angle beta_s", false},
    {"CN", "1", "normal-force coefficient, along -Z_B", false},
    {"CY", "1", "side-force coefficient, along +Y_B", false},
    {"CA", "1", "axial-force coefficient, along -X_B", false},
    {"Cl", "1", "rolling-moment coefficient about +X_B (on l3)", false},
    {"Cm", "1", "pitching-moment coefficient about +Y_B (on l1)", false},
    {"Cn", "1", "yawing-moment coefficient about +Z_B (on l2)", false},
    {"mach", "1", "free-stream Mach number", false},
    {"q_psf", "psf", "free-stream dynamic pressure", false},
    {"run", "1", "run number", true},
    {"ndx", "1", "point index within the run", true},
}};

double GridValue(const GridPoint& p, GridColumn c) {
  if (IsIntegerColumn(c)) return static_cast<double>(IntRef(p, c));
  return RealRef(p, c);
}

const char* GridAxisSystemName(GridAxisSystem axes) {
  switch (axes) {
    case GridAxisSystem::kPylon:
      return "pylon";
    case GridAxisSystem::kFlight:
      return "flight";
    case GridAxisSystem::kAircraft:
      return "aircraft";
  }
  return "?";
}

const char* GridContentName(GridContent content) {
  switch (content) {
    case GridContent::kCoefficients:
      return "coefficients";
    case GridContent::kInterference:
      return "interference";
  }
  return "?";
}

GridError::GridError(std::string path, std::size_t row, std::size_t line, std::string column,
                     const std::string& detail)
    : std::runtime_error(fmt::format("grid file '{}': {}, {}: {}", path, RowText(row, line),
                                     ColumnText(column), detail)),
      path_(std::move(path)),
      row_(row),
      line_(line),
      column_(std::move(column)),
      detail_(detail) {}

GridColumn ColumnOf(GridAxis axis) {
  switch (axis) {
    case GridAxis::kX:
      return GridColumn::kX;
    case GridAxis::kY:
      return GridColumn::kY;
    case GridAxis::kZ:
      return GridColumn::kZ;
    case GridAxis::kDpsi:
      return GridColumn::kDpsi;
    case GridAxis::kDtheta:
      return GridColumn::kDtheta;
    case GridAxis::kDphi:
      return GridColumn::kDphi;
    case GridAxis::kAlpha:
      return GridColumn::kAlpha;
    case GridAxis::kBeta:
      return GridColumn::kBeta;
    case GridAxis::kMach:
      return GridColumn::kMach;
  }
  return GridColumn::kX;
}

double AxisValue(const GridPoint& p, GridAxis axis) { return GridValue(p, ColumnOf(axis)); }

// ---------------------------------------------------------------------------
// Validation.

void ValidateGridSet(GridSet* set, const std::string& path, std::span<const std::size_t> lines) {
  auto line_of = [&](std::size_t i) -> std::size_t { return i < lines.size() ? lines[i] : 0; };
  if (set->points.empty()) {
    throw GridError(path, 0, line_of(0), "", "the set is empty: no points");
  }
  // The metadata a model carries on (its Mach, the aircraft's incidence): a
  // NaN here fitted to a model with Mach NaN (issue 18). 0: not stated (a
  // CSV set may leave it out).
  const GridMetadata& m = set->metadata;
  if (!(m.mach >= 0.0 && m.mach <= 5.0)) {
    throw GridError(path, 0, 0, "mach",
                    fmt::format("must be a free-stream Mach number in [0, 5], 0 if not stated "
                                "(got {:.6g})",
                                m.mach));
  }
  if (!std::isfinite(m.aircraft_alpha_deg)) {
    throw GridError(path, 0, 0, "aircraft_alpha_deg",
                    fmt::format("must be finite (got {:.6g})", m.aircraft_alpha_deg));
  }
  for (std::size_t i = 0; i < set->points.size(); ++i) {
    for (std::size_t c = 0; c < kNumGridColumns; ++c) {
      const GridColumn col = ColumnAt(c);
      if (IsIntegerColumn(col)) continue;
      const double v = GridValue(set->points[i], col);
      if (!std::isfinite(v)) {
        throw GridError(path, i + 1, line_of(i), std::string(kGridColumns[c].name),
                        std::isnan(v) ? "value is NaN" : "value is infinite");
      }
      if (col == GridColumn::kMach && !(v > 0.0 && v <= 5.0)) {
        throw GridError(path, i + 1, line_of(i), "mach",
                        fmt::format("must be a Mach number in (0, 5] (got {:.6g})", v));
      }
    }
  }
  // Duplicates: the same independent variables (position, attitude, alpha,
  // beta, Mach), compared exactly.
  std::vector<std::size_t> order(set->points.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  auto key = [&](std::size_t i) {
    const GridPoint& p = set->points[i];
    return std::array<double, kNumGridAxes>{p.x_ft,      p.y_ft,       p.z_ft,
                                            p.dpsi_deg,  p.dtheta_deg, p.dphi_deg,
                                            p.alpha_deg, p.beta_deg,   p.mach};
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  std::vector<bool> drop(set->points.size(), false);
  for (std::size_t k = 1; k < order.size(); ++k) {
    // `first` is the earliest row of a run of equal keys (stable sort keeps file order).
    std::size_t j = k;
    while (j > 0 && key(order[j - 1]) == key(order[k])) --j;
    if (j == k) continue;
    const std::size_t first = order[j], later = order[k];
    const core::Coefficients& a = set->points[first].coefficients;
    const core::Coefficients& b = set->points[later].coefficients;
    const auto av = a.ToArray(), bv = b.ToArray();
    for (std::size_t c = 0; c < av.size(); ++c) {
      if (av[c] != bv[c]) {
        throw GridError(
            path, later + 1, line_of(later),
            std::string(kGridColumns[static_cast<std::size_t>(kCoefficientColumns[c])].name),
            fmt::format(
                "point contradicts row {}{}: same position, attitude, alpha, beta and Mach, "
                "but {} = {:.17g} there and {:.17g} here",
                first + 1, line_of(first) > 0 ? fmt::format(" (line {})", line_of(first)) : "",
                core::kCoefficientNames[c], av[c], bv[c]));
      }
    }
    drop[later] = true;
    set->notes.push_back(fmt::format(
        "row {} repeats row {} exactly (same position, attitude and coefficients): merged",
        later + 1, first + 1));
  }
  if (std::find(drop.begin(), drop.end(), true) != drop.end()) {
    std::vector<GridPoint> kept;
    kept.reserve(set->points.size());
    for (std::size_t i = 0; i < set->points.size(); ++i) {
      if (!drop[i]) kept.push_back(set->points[i]);
    }
    set->points = std::move(kept);
  }
}

// ---------------------------------------------------------------------------
// Coverage.

int FindNode(std::span<const double> nodes, double value, double tolerance) {
  const auto it = std::lower_bound(nodes.begin(), nodes.end(), value - tolerance);
  if (it != nodes.end() && std::abs(*it - value) <= tolerance) {
    return static_cast<int>(it - nodes.begin());
  }
  return -1;
}

std::vector<GridAxis> GridCoverage::swept_structure_axes() const {
  std::vector<GridAxis> out;
  for (GridAxis a : structure_axes) {
    if (axis(a).swept()) out.push_back(a);
  }
  return out;
}

std::string GridCoverage::Report() const {
  std::ostringstream os;
  os << points << " points\n";
  for (const AxisCoverage& a : axes) {
    os << fmt::format("  {:<11} {:>10.4g} .. {:<10.4g} {:>4} node{}{}\n", a.name, a.min, a.max,
                      a.nodes.size(), a.nodes.size() == 1 ? " " : "s", a.swept() ? "  swept" : "");
  }
  std::vector<std::string> names;
  for (GridAxis a : swept_structure_axes()) names.push_back(axis(a).name);
  os << fmt::format("swept: {}\n", names.empty() ? std::string("none")
                                                 : fmt::format("{}", fmt::join(names, ", ")));
  if (structured) {
    os << "structured product grid:";
    for (GridAxis a : swept_structure_axes()) {
      os << fmt::format("\n  {} = [{:g}]", axis(a).name, fmt::join(axis(a).nodes, ", "));
    }
    os << '\n';
  } else {
    os << "not a structured product grid: " << structure_problem << '\n';
  }
  return os.str();
}

GridCoverage Coverage(const GridSet& set, double node_tolerance) {
  if (set.metadata.free_air) return Coverage(set, kFreeAirAxes, node_tolerance);
  return Coverage(set, kPoseAxes, node_tolerance);
}

GridCoverage Coverage(const GridSet& set, std::span<const GridAxis> structure_axes,
                      double node_tolerance) {
  GridCoverage cov;
  cov.points = set.points.size();
  cov.structure_axes.assign(structure_axes.begin(), structure_axes.end());
  for (std::size_t a = 0; a < kNumGridAxes; ++a) {
    const GridAxis axis = static_cast<GridAxis>(a);
    AxisCoverage ac;
    ac.axis = axis;
    ac.name = std::string(kGridColumns[static_cast<std::size_t>(ColumnOf(axis))].name);
    std::vector<double> values;
    values.reserve(set.points.size());
    for (const GridPoint& p : set.points) values.push_back(AxisValue(p, axis));
    std::sort(values.begin(), values.end());
    if (!values.empty()) {
      ac.min = values.front();
      ac.max = values.back();
    }
    for (double v : values) {
      if (ac.nodes.empty() || v - ac.nodes.back() > node_tolerance) ac.nodes.push_back(v);
    }
    cov.axes.push_back(std::move(ac));
  }
  // Product-grid test: every point maps to one cell of the node product, and
  // every cell is taken exactly once.
  const std::vector<GridAxis> swept = cov.swept_structure_axes();
  std::size_t cells = 1;
  bool too_big = false;
  for (GridAxis a : swept) {
    cells *= cov.axis(a).nodes.size();
    if (cells > 100'000'000) too_big = true;
  }
  if (set.points.empty()) {
    cov.structure_problem = "no points";
    return cov;
  }
  if (too_big) {
    cov.structure_problem = "the node product exceeds 1e8 combinations";
    return cov;
  }
  if (cells != set.points.size()) {
    cov.structure_problem = fmt::format(
        "{} points but the swept axes' node product has {} combinations", set.points.size(), cells);
  }
  std::vector<std::uint32_t> taken(cells, 0);
  std::vector<std::size_t> first_row(cells, 0);
  for (std::size_t i = 0; i < set.points.size(); ++i) {
    std::size_t index = 0;
    for (GridAxis a : swept) {
      const auto& nodes = cov.axis(a).nodes;
      const int k = FindNode(nodes, AxisValue(set.points[i], a), node_tolerance);
      index = index * nodes.size() + static_cast<std::size_t>(std::max(k, 0));
    }
    if (taken[index]++ == 0) {
      first_row[index] = i;
    } else if (cov.structure_problem.empty()) {
      cov.structure_problem = fmt::format(
          "rows {} and {} are the same combination of the swept axes", first_row[index] + 1, i + 1);
    }
  }
  for (std::size_t index = 0; index < cells; ++index) {
    if (taken[index] != 0) continue;
    // Name the missing combination.
    std::vector<std::string> parts;
    std::size_t rest = index;
    for (std::size_t k = swept.size(); k-- > 0;) {
      const auto& nodes = cov.axis(swept[k]).nodes;
      parts.insert(parts.begin(),
                   fmt::format("{} = {:g}", cov.axis(swept[k]).name, nodes[rest % nodes.size()]));
      rest /= nodes.size();
    }
    cov.structure_problem = fmt::format("combination {} is missing", fmt::join(parts, ", "));
    break;
  }
  cov.structured = cov.structure_problem.empty();
  return cov;
}

// ---------------------------------------------------------------------------
// HDF5.

void WriteGridHdf5(const GridSet& set, const std::string& path) {
  internal::QuietHdf5Errors quiet;
  const internal::Checker c = WriteChecker(path);
  // No object timestamps anywhere: the same set always makes the same bytes.
  internal::Handle fcpl =
      internal::Plist(H5Pcreate(H5P_FILE_CREATE), c, "creating file creation properties");
  c(H5Pset_obj_track_times(fcpl.get(), 0), "switching timestamps off");
  const internal::Handle fapl = internal::ChecksummedFormatAccess(c);
  internal::Handle file = internal::File(
      H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()), c, "creating the file");
  const hid_t root = file.get();
  const GridMetadata& m = set.metadata;
  internal::WriteStringAttribute(root, "format", std::string(kFormatName), c);
  internal::WriteInt64Attribute(root, "format_version", kFormatVersion, c);
  internal::WriteStringAttribute(root, "aircraft_configuration", m.aircraft_configuration, c);
  internal::WriteDoubleAttribute(root, "aircraft_alpha_deg", m.aircraft_alpha_deg, c);
  internal::WriteDoubleAttribute(root, "mach", m.mach, c);
  internal::WriteStringAttribute(root, "axis_system", GridAxisSystemName(m.axis_system), c);
  internal::WriteInt64Attribute(root, "synthetic", m.synthetic ? 1 : 0, c);
  internal::WriteInt64Attribute(root, "free_air", m.free_air ? 1 : 0, c);
  internal::WriteStringAttribute(root, "content", GridContentName(m.content), c);
  internal::WriteStringAttribute(root, "description", m.description, c);

  // Group keeping its links in creation order, so /points lists columns in file order.
  internal::Handle gcpl =
      internal::Plist(H5Pcreate(H5P_GROUP_CREATE), c, "creating group properties");
  c(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
    "tracking link creation order");
  c(H5Pset_obj_track_times(gcpl.get(), 0), "switching timestamps off");
  internal::Handle group = internal::Group(
      H5Gcreate2(root, "points", H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), c, "creating /points");

  const hsize_t n = set.points.size();
  // Lossless compression (shuffle + deflate) where the library has it: the
  // position and attitude columns repeat a few node values and shrink a lot.
  const bool deflate =
      H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0 && H5Zfilter_avail(H5Z_FILTER_SHUFFLE) > 0;
  internal::Handle dcpl =
      internal::Plist(H5Pcreate(H5P_DATASET_CREATE), c, "creating dataset properties");
  c(H5Pset_obj_track_times(dcpl.get(), 0), "switching timestamps off");
  if (deflate && n > 0) {
    const hsize_t chunk = std::min<hsize_t>(n, kChunkElements);
    c(H5Pset_chunk(dcpl.get(), 1, &chunk), "setting the chunk size");
    c(H5Pset_shuffle(dcpl.get()), "setting the shuffle filter");
    c(H5Pset_deflate(dcpl.get(), 6), "setting the deflate filter");
  }
  internal::Handle space =
      internal::Space(H5Screate_simple(1, &n, nullptr), c, "creating a dataspace");
  std::vector<double> reals(n);
  std::vector<std::int64_t> ints(n);
  for (std::size_t col = 0; col < kNumGridColumns; ++col) {
    const GridColumnInfo& info = kGridColumns[col];
    const std::string op = fmt::format("writing /points/{}", info.name);
    const bool integer = info.integer;
    internal::Handle dataset =
        internal::Dataset(H5Dcreate2(group.get(), std::string(info.name).c_str(),
                                     integer ? H5T_STD_I64LE : H5T_IEEE_F64LE, space.get(),
                                     H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                          c, op);
    if (n > 0) {
      if (integer) {
        for (std::size_t i = 0; i < n; ++i) ints[i] = IntRef(set.points[i], ColumnAt(col));
        c(H5Dwrite(dataset.get(), H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, ints.data()),
          op);
      } else {
        for (std::size_t i = 0; i < n; ++i) reals[i] = GridValue(set.points[i], ColumnAt(col));
        c(H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, reals.data()),
          op);
      }
    }
    internal::WriteStringAttribute(dataset.get(), "units", std::string(info.unit), c);
    internal::WriteStringAttribute(dataset.get(), "description", std::string(info.description), c);
    dataset.Close(c, op);
  }
  group.Close(c, "closing /points");
  file.Close(c, "closing the file");
}

namespace {

/// A set with more points than `limit` allows: `points` counted so far (a
/// CSV row, at `line`) or the file's extent (HDF5, `line` 0).
GridError TooManyPoints(const std::string& path, std::size_t points, std::size_t line,
                        const GridPointLimit& limit) {
  return GridError(path, line ? points : 0, line, "",
                   fmt::format("{} {} points, more than {} = {} (raise it to read this set)",
                               line ? "at least" : "holds", points, limit.key, limit.max_points));
}

/// Values of the 1-D dataset `name` (any rank: all its elements), read from its dataspace
/// before anything is allocated.
std::size_t ColumnExtent(hid_t group, const std::string& name, const internal::Checker& c) {
  const internal::Handle dataset =
      internal::Dataset(H5Dopen2(group, name.c_str(), H5P_DEFAULT), c, "opening");
  const internal::Handle space = internal::Space(H5Dget_space(dataset.get()), c, "reading the extent");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) c.Refuse("its extent cannot be read");
  return static_cast<std::size_t>(n);
}

}  // namespace

GridSet ReadGridHdf5(const std::string& path, const GridPointLimit& limit) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) throw GridError(path, 0, 0, "", "no such file");
  if (fs::is_directory(status)) throw GridError(path, 0, 0, "", "is a directory");
  if (fs::file_size(path, ec) == 0) throw GridError(path, 0, 0, "", "the file is empty (0 bytes)");
  if (const auto problem = core::InputFileProblem(path)) throw GridError(path, 0, 0, "", *problem);
  internal::QuietHdf5Errors quiet;
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw GridError(path, 0, 0, "", "not an HDF5 file");
  }
  if (const auto problem = core::hdf5::Hdf5StructureProblem(path))
    throw GridError(path, 0, 0, "", *problem);
  const internal::Checker c = ReadChecker(path);
  internal::Handle file =
      internal::File(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), c, "opening for reading");
  const hid_t root = file.get();
  auto require_attribute = [&](const char* name) {
    if (!internal::HasAttribute(root, name, c)) {
      throw GridError(path, 0, 0, name, fmt::format("root attribute '{}' is missing", name));
    }
  };
  require_attribute("format");
  const std::string format = internal::ReadStringAttribute(root, "format", c);
  if (format != kFormatName) {
    throw GridError(
        path, 0, 0, "format",
        fmt::format("not a storesep grid set (format = '{}', expected '{}')", format, kFormatName));
  }
  require_attribute("format_version");
  const std::int64_t version = internal::ReadInt64Attribute(root, "format_version", c);
  if (version != kFormatVersion) {
    throw GridError(
        path, 0, 0, "format_version",
        fmt::format("format_version {}, but this build reads version {}", version, kFormatVersion));
  }
  GridSet set;
  GridMetadata& m = set.metadata;
  for (const char* name : {"aircraft_configuration", "aircraft_alpha_deg", "mach", "axis_system",
                           "synthetic", "free_air", "content", "description"}) {
    require_attribute(name);
  }
  m.aircraft_configuration = internal::ReadStringAttribute(root, "aircraft_configuration", c);
  m.aircraft_alpha_deg = internal::ReadDoubleAttribute(root, "aircraft_alpha_deg", c);
  m.mach = internal::ReadDoubleAttribute(root, "mach", c);
  m.axis_system = ParseAxisSystem(internal::ReadStringAttribute(root, "axis_system", c), path, 0,
                                  "axis_system");
  m.synthetic = internal::ReadInt64Attribute(root, "synthetic", c) != 0;
  m.free_air = internal::ReadInt64Attribute(root, "free_air", c) != 0;
  m.content = ParseContent(internal::ReadStringAttribute(root, "content", c), path, 0, "content");
  m.description = internal::ReadStringAttribute(root, "description", c);

  if (!internal::HasLink(root, "points", c))
    throw GridError(path, 0, 0, "", "group /points is missing");
  internal::Handle group =
      internal::Group(H5Gopen2(root, "points", H5P_DEFAULT), c, "opening /points");
  std::size_t n = 0;
  bool have_n = false;
  std::string n_column;
  std::vector<std::vector<double>> reals(kNumGridColumns);
  std::vector<std::vector<std::int64_t>> ints(kNumGridColumns);
  for (std::size_t col = 0; col < kNumGridColumns; ++col) {
    const std::string name(kGridColumns[col].name);
    const internal::Checker cc = ReadChecker(path, name);
    if (!internal::HasLink(group.get(), name.c_str(), cc)) {
      throw GridError(path, 0, 0, name,
                      fmt::format("required column missing (no dataset /points/{})", name));
    }
    const std::size_t extent = ColumnExtent(group.get(), name, cc);
    if (extent > limit.max_points) throw TooManyPoints(path, extent, 0, limit);
    // Integer columns as reals: exact up to 2^53, and written as reals by
    // other tools; each value checked to be whole.
    const std::vector<double> v = internal::ReadNumericDataset<double>(group.get(), name, cc);
    if (!have_n) {
      n = v.size();
      have_n = true;
      n_column = name;
    } else if (v.size() != n) {
      throw GridError(path, std::min(v.size(), n) + 1, 0, name,
                      fmt::format("column has {} values but '{}' has {}", v.size(), n_column, n));
    }
    if (kGridColumns[col].integer) {
      constexpr double kExact = 9007199254740991.0;  // 2^53 - 1
      for (const double x : v)
        ints[col].push_back(static_cast<std::int64_t>(internal::RequireWhole(x, name, -kExact, kExact, cc)));
    } else {
      reals[col] = v;
    }
  }
  {
    // Datasets in /points that are not grid columns are kept out, with a note.
    std::vector<std::string> names;
    if (!internal::ListNames(group.get(), true, H5_INDEX_NAME, &names)) H5Eclear2(H5E_DEFAULT);
    for (const std::string& name : names) {
      const bool known = std::any_of(kGridColumns.begin(), kGridColumns.end(),
                                     [&](const GridColumnInfo& info) { return info.name == name; });
      if (!known)
        set.notes.push_back(fmt::format("dataset /points/{} is not a grid column: ignored", name));
    }
  }
  set.points.resize(n);
  for (std::size_t col = 0; col < kNumGridColumns; ++col) {
    const GridColumn gc = ColumnAt(col);
    for (std::size_t i = 0; i < n; ++i) {
      if (kGridColumns[col].integer) {
        IntRef(set.points[i], gc) = ints[col][i];
      } else {
        RealRef(set.points[i], gc) = reals[col][i];
      }
    }
  }
  group.Close(c, "closing /points");
  file.Close(c, "closing the file");
  ValidateGridSet(&set, path);
  return set;
}

// ---------------------------------------------------------------------------
// CSV.

void WriteGridCsv(const GridSet& set, const std::string& path) {
  std::ofstream out(path, std::ios::out | std::ios::trunc | std::ios::binary);
  if (!out) {
    throw std::runtime_error(
        fmt::format("grid file '{}': cannot open for writing: {}", path, std::strerror(errno)));
  }
  const GridMetadata& m = set.metadata;
  fmt::memory_buffer buf;
  auto line = [&](const std::string& text) {
    buf.append(text.data(), text.data() + text.size());
    buf.push_back('\n');
  };
  line(fmt::format("# format = {}", core::JsonQuoted(std::string(kFormatName))));
  line(fmt::format("# format_version = {}", kFormatVersion));
  line(fmt::format("# aircraft_configuration = {}", core::JsonQuoted(m.aircraft_configuration)));
  line(fmt::format("# aircraft_alpha_deg = {:.17g}", m.aircraft_alpha_deg));
  line(fmt::format("# mach = {:.17g}", m.mach));
  line(fmt::format("# axis_system = {}", core::JsonQuoted(GridAxisSystemName(m.axis_system))));
  line(fmt::format("# synthetic = {}", m.synthetic ? "true" : "false"));
  line(fmt::format("# free_air = {}", m.free_air ? "true" : "false"));
  line(fmt::format("# content = {}", core::JsonQuoted(GridContentName(m.content))));
  line(fmt::format("# description = {}", core::JsonQuoted(m.description)));
  for (std::size_t col = 0; col < kNumGridColumns; ++col) {
    if (col > 0) buf.push_back(',');
    fmt::format_to(std::back_inserter(buf), "{}", kGridColumns[col].name);
  }
  buf.push_back('\n');
  for (const GridPoint& p : set.points) {
    for (std::size_t col = 0; col < kNumGridColumns; ++col) {
      if (col > 0) buf.push_back(',');
      const GridColumn gc = ColumnAt(col);
      if (kGridColumns[col].integer) {
        fmt::format_to(std::back_inserter(buf), "{}", IntRef(p, gc));
      } else {
        // 17 significant digits: every double parses back to the same bits.
        fmt::format_to(std::back_inserter(buf), "{:.17g}", GridValue(p, gc));
      }
    }
    buf.push_back('\n');
  }
  out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
  out.close();
  if (!out) {
    throw std::runtime_error(
        fmt::format("grid file '{}': writing failed: {}", path, std::strerror(errno)));
  }
}

GridSet ReadGridCsv(const std::string& path, const GridPointLimit& limit) {
  if (const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes))
    throw GridError(path, 0, 0, "", *problem);
  std::ifstream in(path, std::ios::in | std::ios::binary);
  if (!in) throw GridError(path, 0, 0, "", fmt::format("cannot open: {}", std::strerror(errno)));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseGridCsv(ss.str(), path, limit);
}

GridSet ParseGridCsv(const std::string& text, const std::string& path,
                     const GridPointLimit& limit) {
  GridSet set;
  GridMetadata& m = set.metadata;
  // Metadata keys seen, for the notes on defaults.
  std::vector<std::string> seen;
  std::vector<std::size_t> header_index;  // file column -> GridColumn index or npos
  constexpr std::size_t kIgnored = std::numeric_limits<std::size_t>::max();
  bool have_header = false;
  std::size_t header_line = 0;
  std::vector<std::size_t> lines;

  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view raw(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
    const std::string_view trimmed = Trim(raw);
    if (trimmed.empty()) continue;
    if (trimmed.front() == '#') {
      if (have_header) continue;  // comments after the header carry no metadata
      const std::string_view body = Trim(trimmed.substr(1));
      const auto eq = body.find('=');
      if (eq == std::string_view::npos) continue;  // a plain comment
      const std::string key(Trim(body.substr(0, eq)));
      const std::string_view value_text = Trim(body.substr(eq + 1));
      std::string value;
      if (!UnquoteString(value_text, &value)) {
        throw GridError(path, 0, line_no, key,
                        fmt::format("malformed quoted value {}", value_text));
      }
      auto number = [&]() {
        double v = 0.0;
        if (!ParseDouble(value, &v) || !std::isfinite(v)) {
          throw GridError(path, 0, line_no, key, fmt::format("'{}' is not a finite number", value));
        }
        return v;
      };
      auto boolean = [&]() {
        bool b = false;
        if (!ParseBool(value, &b)) {
          throw GridError(path, 0, line_no, key, fmt::format("'{}' is not true or false", value));
        }
        return b;
      };
      seen.push_back(key);
      if (key == "format") {
        if (value != kFormatName) {
          throw GridError(path, 0, line_no, key,
                          fmt::format("not a storesep grid set (format = '{}', expected '{}')",
                                      value, kFormatName));
        }
      } else if (key == "format_version") {
        if (value != std::to_string(kFormatVersion)) {
          throw GridError(path, 0, line_no, key,
                          fmt::format("format_version {}, but this build reads version {}", value,
                                      kFormatVersion));
        }
      } else if (key == "aircraft_configuration") {
        m.aircraft_configuration = value;
      } else if (key == "aircraft_alpha_deg") {
        m.aircraft_alpha_deg = number();
      } else if (key == "mach") {
        m.mach = number();
      } else if (key == "axis_system") {
        m.axis_system = ParseAxisSystem(value, path, line_no, key);
      } else if (key == "synthetic") {
        m.synthetic = boolean();
      } else if (key == "free_air") {
        m.free_air = boolean();
      } else if (key == "content") {
        m.content = ParseContent(value, path, line_no, key);
      } else if (key == "description") {
        m.description = value;
      } else {
        set.notes.push_back(
            fmt::format("line {}: metadata key '{}' is not known: ignored", line_no, key));
      }
      continue;
    }
    // Split on commas.
    std::vector<std::string_view> cells;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = trimmed.find(',', start);
      cells.push_back(Trim(trimmed.substr(
          start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }
    if (!have_header) {
      have_header = true;
      header_line = line_no;
      std::vector<bool> found(kNumGridColumns, false);
      for (std::string_view cell : cells) {
        std::size_t index = kIgnored;
        for (std::size_t col = 0; col < kNumGridColumns; ++col) {
          if (kGridColumns[col].name == cell) index = col;
        }
        if (index == kIgnored) {
          set.notes.push_back(
              fmt::format("line {}: column '{}' is not a grid column: ignored", line_no, cell));
        } else if (found[index]) {
          throw GridError(path, 0, line_no, std::string(cell),
                          "column appears twice in the header");
        } else {
          found[index] = true;
        }
        header_index.push_back(index);
      }
      for (std::size_t col = 0; col < kNumGridColumns; ++col) {
        if (!found[col]) {
          std::vector<std::string> present;
          for (std::string_view cell : cells) present.emplace_back(cell);
          throw GridError(path, 0, line_no, std::string(kGridColumns[col].name),
                          fmt::format("required column missing (the header has: {})",
                                      fmt::join(present, ", ")));
        }
      }
      continue;
    }
    const std::size_t row = set.points.size() + 1;
    if (row > limit.max_points) throw TooManyPoints(path, row, line_no, limit);
    if (cells.size() != header_index.size()) {
      const std::size_t k = std::min(cells.size(), header_index.size());
      const std::size_t index = k < header_index.size() ? header_index[k] : kIgnored;
      throw GridError(path, row, line_no,
                      index == kIgnored ? std::string() : std::string(kGridColumns[index].name),
                      fmt::format("{} fields, but the header (line {}) has {}", cells.size(),
                                  header_line, header_index.size()));
    }
    GridPoint p;
    for (std::size_t k = 0; k < cells.size(); ++k) {
      const std::size_t index = header_index[k];
      if (index == kIgnored) continue;
      const std::string column(kGridColumns[index].name);
      const std::string_view cell = cells[k];
      if (cell.empty()) throw GridError(path, row, line_no, column, "empty cell");
      double v = 0.0;
      if (!ParseDouble(cell, &v)) {
        throw GridError(path, row, line_no, column, fmt::format("'{}' is not a number", cell));
      }
      if (std::isnan(v)) throw GridError(path, row, line_no, column, "value is NaN");
      if (!std::isfinite(v)) throw GridError(path, row, line_no, column, "value is infinite");
      const GridColumn gc = ColumnAt(index);
      if (kGridColumns[index].integer) {
        if (v != std::trunc(v) || std::abs(v) >= 9e15) {
          throw GridError(path, row, line_no, column, fmt::format("'{}' is not an integer", cell));
        }
        IntRef(p, gc) = static_cast<std::int64_t>(v);
      } else {
        RealRef(p, gc) = v;
      }
    }
    set.points.push_back(p);
    lines.push_back(line_no);
  }
  if (!have_header) {
    throw GridError(path, 0, 0, "",
                    text.empty()
                        ? "the file is empty (0 bytes): expected a header line of column names"
                        : "the file is empty: no header line of column names, only comments");
  }
  if (set.points.empty()) {
    throw GridError(path, 0, header_line, "", "the file is empty: a header line but no data rows");
  }
  for (const char* key :
       {"aircraft_alpha_deg", "mach", "axis_system", "synthetic", "free_air", "content"}) {
    if (std::find(seen.begin(), seen.end(), key) == seen.end()) {
      set.notes.push_back(fmt::format("metadata '{}' absent: the default is used", key));
    }
  }
  ValidateGridSet(&set, path, lines);
  return set;
}

namespace {
std::string Extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return std::tolower(ch); });
  return ext;
}
}  // namespace

GridSet ReadGridSet(const std::string& path, const GridPointLimit& limit) {
  const std::string ext = Extension(path);
  if (ext == ".h5" || ext == ".hdf5") return ReadGridHdf5(path, limit);
  if (ext == ".csv") return ReadGridCsv(path, limit);
  throw GridError(
      path, 0, 0, "",
      fmt::format("unknown grid file extension '{}' (expected .h5, .hdf5 or .csv)", ext));
}

void WriteGridSet(const GridSet& set, const std::string& path) {
  const std::string ext = Extension(path);
  if (ext == ".h5" || ext == ".hdf5") return WriteGridHdf5(set, path);
  if (ext == ".csv") return WriteGridCsv(set, path);
  throw std::invalid_argument(fmt::format(
      "grid file '{}': unknown extension '{}' (expected .h5, .hdf5 or .csv)", path, ext));
}

}  // namespace storesep::flowfield
