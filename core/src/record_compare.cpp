// Record comparison (`storesep compare`) and the Vol. II Table 1 summary.
#include "storesep/core/record_compare.hpp"

#include "storesep/core/csv_table.hpp"
#include "storesep/core/json.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string_view>

namespace storesep::core {

namespace {

/// |x - y| with the non-finite rules of ColumnDeviation.
double Deviation(double x, double y) {
  if (x == y) return 0.0;  // also equal infinities
  if (std::isnan(x) && std::isnan(y)) return 0.0;
  if (!std::isfinite(x) || !std::isfinite(y)) return std::numeric_limits<double>::infinity();
  return std::abs(x - y);
}

const std::vector<double>& Times(const TrajectoryRecord& record, std::string_view which) {
  const auto it = record.columns.find("t_s");
  if (it == record.columns.end()) {
    throw std::invalid_argument(fmt::format("compare: record {} has no t_s column", which));
  }
  const std::vector<double>& t = it->second;
  if (t.empty())
    throw std::invalid_argument(fmt::format("compare: record {} has no points", which));
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (!(t[i] >= t[i - 1])) {
      throw std::invalid_argument(
          fmt::format("compare: record {} is not in time order: t_s = {} s at point {} after {} s",
                      which, t[i], i + 1, t[i - 1]));
    }
  }
  return t;
}

/// Numeric column names in the record's order (column_names first, then any
/// column the map holds that column_names does not list, alphabetically).
std::vector<std::string> NumericColumns(const TrajectoryRecord& record) {
  std::vector<std::string> names;
  for (const std::string& name : record.column_names) {
    if (record.columns.count(name) != 0) names.push_back(name);
  }
  for (const auto& [name, values] : record.columns) {
    if (std::find(names.begin(), names.end(), name) == names.end()) names.push_back(name);
  }
  return names;
}

std::optional<std::string> UnitOf(const TrajectoryRecord& record, const std::string& column) {
  const auto it = record.units.find(column);
  if (it == record.units.end()) return std::nullopt;
  return it->second;
}

}  // namespace

RecordComparison CompareRecords(const TrajectoryRecord& a, const TrajectoryRecord& b,
                                double time_tolerance_s) {
  if (!(time_tolerance_s >= 0.0)) {
    throw std::invalid_argument(
        fmt::format("compare: time tolerance must be >= 0 s, got {}", time_tolerance_s));
  }
  const std::vector<double>& ta = Times(a, "a");
  const std::vector<double>& tb = Times(b, "b");

  // Pairs (index in a, index in b) on common times; both are in time order, so
  // one merge pass finds them.
  std::vector<std::size_t> index_a;
  std::vector<std::size_t> index_b;
  for (std::size_t i = 0, j = 0; i < ta.size() && j < tb.size();) {
    if (std::abs(ta[i] - tb[j]) <= time_tolerance_s) {
      index_a.push_back(i++);
      index_b.push_back(j++);
    } else if (ta[i] < tb[j]) {
      ++i;
    } else {
      ++j;
    }
  }

  RecordComparison result;
  // For interpolation: a's point i lies in b's segment [segment[k], segment[k]+1]
  // at fraction weight[k] (weight 0 at the last point of b).
  std::vector<std::size_t> segment;
  std::vector<double> weight;
  if (index_a.empty()) {
    result.interpolated = true;
    for (std::size_t i = 0; i < ta.size(); ++i) {
      if (ta[i] < tb.front() || ta[i] > tb.back()) continue;
      // tb[j] <= ta[i] < tb[j + 1], so the segment has nonzero length.
      const auto upper = std::upper_bound(tb.begin(), tb.end(), ta[i]);
      const std::size_t j = static_cast<std::size_t>(std::distance(tb.begin(), upper)) - 1;
      index_a.push_back(i);
      segment.push_back(j);
      weight.push_back(j + 1 < tb.size() ? (ta[i] - tb[j]) / (tb[j + 1] - tb[j]) : 0.0);
    }
  }
  if (index_a.empty()) {
    throw std::invalid_argument(fmt::format(
        "compare: the records do not overlap in time: a spans t = {} to {} s, b spans {} to {} s",
        ta.front(), ta.back(), tb.front(), tb.back()));
  }
  result.common_points = index_a.size();
  result.t_first_s = ta[index_a.front()];
  result.t_last_s = ta[index_a.back()];

  const std::vector<std::string> names_a = NumericColumns(a);
  const std::vector<std::string> names_b = NumericColumns(b);
  for (const std::string& name : names_b) {
    if (a.columns.count(name) == 0) result.only_in_b.push_back(name);
  }
  for (const std::string& name : names_a) {
    const auto in_b = b.columns.find(name);
    if (in_b == b.columns.end()) {
      result.only_in_a.push_back(name);
      continue;
    }
    if (name == "t_s") continue;  // matched by construction
    const std::vector<double>& va = a.columns.at(name);
    const std::vector<double>& vb = in_b->second;
    if (va.size() != ta.size() || vb.size() != tb.size()) {
      throw std::invalid_argument(fmt::format(
          "compare: column {} has {} and {} values but the records have {} and {} points", name,
          va.size(), vb.size(), ta.size(), tb.size()));
    }
    const std::optional<std::string> unit_a = UnitOf(a, name);
    const std::optional<std::string> unit_b = UnitOf(b, name);
    if (unit_a && unit_b && *unit_a != *unit_b) {
      throw std::invalid_argument(fmt::format("compare: column {} is in '{}' in a but in '{}' in b",
                                              name, *unit_a, *unit_b));
    }

    ColumnDeviation dev;
    dev.column = name;
    dev.unit = unit_a ? *unit_a : unit_b.value_or("");
    dev.t_at_max_s = result.t_first_s;
    double sum_squares = 0.0;
    for (std::size_t k = 0; k < index_a.size(); ++k) {
      double value_b;
      if (result.interpolated) {
        const std::size_t j = segment[k];
        value_b = weight[k] == 0.0 ? vb[j] : vb[j] + (vb[j + 1] - vb[j]) * weight[k];
      } else {
        value_b = vb[index_b[k]];
      }
      const double d = Deviation(va[index_a[k]], value_b);
      if (d > dev.max_abs) {
        dev.max_abs = d;
        dev.t_at_max_s = ta[index_a[k]];
      }
      sum_squares += d * d;
      dev.final_abs = d;
    }
    dev.rms = std::sqrt(sum_squares / static_cast<double>(index_a.size()));
    result.columns.push_back(std::move(dev));
  }
  return result;
}

std::string FormatComparisonTable(const RecordComparison& comparison) {
  std::string out = fmt::format("compared {} points, t = {} to {} s{}\n", comparison.common_points,
                                comparison.t_first_s, comparison.t_last_s,
                                comparison.interpolated
                                    ? " (no common times: b interpolated linearly onto a's times)"
                                    : " (common times)");
  out += fmt::format("{:<18} {:<6} {:>14} {:>14} {:>14} {:>14}\n", "column", "unit", "max |a-b|",
                     "t at max, s", "final |a-b|", "rms");
  for (const ColumnDeviation& dev : comparison.columns) {
    out += fmt::format("{:<18} {:<6} {:>14.6e} {:>14.6g} {:>14.6e} {:>14.6e}\n", dev.column,
                       dev.unit, dev.max_abs, dev.t_at_max_s, dev.final_abs, dev.rms);
  }
  auto list = [&out](std::string_view label, const std::vector<std::string>& names) {
    if (names.empty()) return;
    out += label;
    for (std::size_t i = 0; i < names.size(); ++i) out += (i == 0 ? " " : ", ") + names[i];
    out += '\n';
  };
  list("only in a:", comparison.only_in_a);
  list("only in b:", comparison.only_in_b);
  return out;
}

std::string ComparisonJson(const RecordComparison& comparison) {
  Json columns = Json::array();
  for (const ColumnDeviation& dev : comparison.columns) {
    columns.push_back({{"column", dev.column},
                       {"unit", dev.unit},
                       {"max_abs", dev.max_abs},
                       {"t_at_max_s", dev.t_at_max_s},
                       {"final_abs", dev.final_abs},
                       {"rms", dev.rms}});
  }
  return JsonText({{"common_points", comparison.common_points},
                   {"t_first_s", comparison.t_first_s},
                   {"t_last_s", comparison.t_last_s},
                   {"interpolated", comparison.interpolated},
                   {"columns", columns},
                   {"only_in_a", comparison.only_in_a},
                   {"only_in_b", comparison.only_in_b}});
}

namespace {

/// One printed column of the Table 1 summary.
struct SummaryColumn {
  std::string_view column;  ///< record column name
  std::string_view symbol;  ///< first header line (the report's symbol)
  std::string_view unit;    ///< second header line
  int decimals;
};

constexpr int kSummaryWidth = 10;

// Block 1: cg position and Euler attitude in flight axes, then pylon axes
// (Table 1 and its "pylon axis positions and orientations" part).
constexpr SummaryColumn kPositionBlock[] = {
    {"x_ft", "X_F", "ft", 3},
    {"y_ft", "Y_F", "ft", 3},
    {"z_ft", "Z_F", "ft", 3},
    {"psi_deg", "psi", "deg", 2},
    {"theta_deg", "theta", "deg", 2},
    {"phi_deg", "phi", "deg", 2},
    {"x_p_ft", "X_P", "ft", 3},
    {"y_p_ft", "Y_P", "ft", 3},
    {"z_p_ft", "Z_P", "ft", 3},
    {"psi_p_deg", "dpsi", "deg", 2},
    {"theta_p_deg", "dtheta", "deg", 2},
    {"phi_p_deg", "dphi", "deg", 2},
};
// Block 2: body-axis velocities and rates, store angles of attack and sideslip.
constexpr SummaryColumn kMotionBlock[] = {
    {"u_fps", "u", "ft/s", 2},          {"v_fps", "v", "ft/s", 2},
    {"w_fps", "w", "ft/s", 2},          {"p_degps", "p", "deg/s", 2},
    {"q_degps", "q", "deg/s", 2},       {"r_degps", "r", "deg/s", 2},
    {"alpha_deg", "alpha_s", "deg", 2}, {"beta_deg", "beta_s", "deg", 2},
};
// Block 3: the total coefficients used at the point.
constexpr SummaryColumn kCoefficientBlock[] = {
    {"CN", "C_N", "", 4}, {"CY", "C_Y", "", 4}, {"CA", "C_A", "", 4},
    {"Cl", "C_l", "", 4}, {"Cm", "C_m", "", 4}, {"Cn", "C_n", "", 4},
};

template <std::size_t N>
void AppendSummaryBlock(std::string& out, const TrajectoryRecord& record, std::string_view title,
                        const SummaryColumn (&columns)[N], bool with_source) {
  const std::vector<double>* t = nullptr;
  if (const auto it = record.columns.find("t_s"); it != record.columns.end()) t = &it->second;
  std::array<const std::vector<double>*, N> values{};
  for (std::size_t c = 0; c < N; ++c) {
    const auto it = record.columns.find(std::string(columns[c].column));
    values[c] = it != record.columns.end() ? &it->second : nullptr;
  }
  auto cell = [](const std::vector<double>* column, std::size_t i, int decimals) {
    if (column == nullptr || i >= column->size()) return fmt::format("{:>{}}", "-", kSummaryWidth);
    return fmt::format("{:>{}.{}f}", (*column)[i], kSummaryWidth, decimals);
  };

  out += fmt::format("\n{}\n", title);
  std::string symbols = fmt::format("{:>6}{:>{}}", "PN", "t", kSummaryWidth);
  std::string units = fmt::format("{:>6}{:>{}}", "", "s", kSummaryWidth);
  for (const SummaryColumn& column : columns) {
    symbols += fmt::format("{:>{}}", column.symbol, kSummaryWidth);
    units += fmt::format("{:>{}}", column.unit, kSummaryWidth);
  }
  if (with_source) symbols += "  source";
  units.erase(units.find_last_not_of(' ') + 1);  // the coefficients have no unit
  out += symbols + '\n';
  out += units + '\n';
  for (std::size_t i = 0; i < record.size(); ++i) {
    out += fmt::format("{:>6}", i + 1);
    out += cell(t, i, 4);
    for (std::size_t c = 0; c < N; ++c) out += cell(values[c], i, columns[c].decimals);
    if (with_source) out += "  " + record.sources[i];
    out += '\n';
  }
}

}  // namespace

std::string FormatTable1Summary(const TrajectoryRecord& record) {
  std::string out = "STANDARD TRAJECTORY TABULATED SUMMARY (Vol. II Table 1)\n";
  out += fmt::format("title:        {}\n", record.header.title);
  out += fmt::format("build:        {}\n", record.header.build_version);
  out += fmt::format("aero source:  {}\n", record.header.aero_source);
  out += fmt::format("termination:  {} ({}{})\n", record.termination.reason,
                     TerminationKindName(record.termination.kind),
                     record.finished ? "" : ", record not finished");
  out += fmt::format("points:       {}\n", record.size());
  AppendSummaryBlock(out, record,
                     "cg position and attitude: flight axes (X_F .. phi), pylon axes (X_P .. dphi)",
                     kPositionBlock, false);
  AppendSummaryBlock(out, record, "body-axis velocities and rates, store angles", kMotionBlock,
                     false);
  AppendSummaryBlock(out, record, "total coefficients (body axes)", kCoefficientBlock, true);
  return out;
}

TrajectoryRecord TrajectoryFromCsv(const std::string& path, const std::string& frame) {
  const char* suffix = frame == "flight"     ? ""
                       : frame == "pylon"    ? "_p"
                       : frame == "aircraft" ? "_a"
                       : frame == "earth"    ? "_e"
                                             : nullptr;
  if (suffix == nullptr) {
    throw std::invalid_argument(fmt::format("trajectory CSV frame '{}' is not one of: {}", frame,
                                            fmt::join(kCsvTrajectoryFrames, ", ")));
  }
  const CsvTable csv = ReadCsvTable(path, "trajectory CSV");
  if (csv.Find("t_s") == std::string::npos) {
    throw TableError("trajectory CSV", path, 0, csv.header_line, "t_s",
                     fmt::format("required column missing (the header has: {})",
                                 fmt::join(csv.names, ", ")));
  }
  TrajectoryRecord r;
  r.header.title = path;
  r.finished = true;
  const auto unit_of = [](std::string_view name) -> std::optional<std::string_view> {
    for (const ColumnInfo& c : kColumns) {
      if (c.name == name) return c.unit;
    }
    return std::nullopt;
  };
  for (std::size_t k = 0; k < csv.names.size(); ++k) {
    std::string name = csv.names[k];
    for (const char* stem : {"x", "y", "z", "psi", "theta", "phi"}) {
      const std::string unit = stem[0] == 'x' || stem[0] == 'y' || stem[0] == 'z' ? "_ft" : "_deg";
      if (name == std::string(stem) + unit) name = std::string(stem) + suffix + unit;
    }
    const auto unit = unit_of(name);
    if (!unit) continue;  // not a record column
    if (name != csv.names[k] && csv.Find(name) != std::string::npos) {
      throw TableError("trajectory CSV", path, 0, csv.header_line, name,
                       fmt::format("given twice: as {} in frame '{}' and by name", csv.names[k], frame));
    }
    r.column_names.push_back(name);
    r.columns[name] = csv.columns[k];
    r.units[name] = std::string(*unit);
  }
  r.sources.assign(csv.rows(), "imported");
  return r;
}

}  // namespace storesep::core
