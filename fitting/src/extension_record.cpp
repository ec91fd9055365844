// The combined record of an extension (extension.hpp,
// internal/extension_stages.hpp; docs/file-formats.md, "the extension's
// record"): the captive's header and tables plus /handoff, /segments and
// /band, the captive's points and rows, then the extension's.
#include <fmt/core.h>

#include <initializer_list>
#include <limits>

#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting::internal {

namespace {

core::TrajectoryPoint PointOf(const core::TrajectoryRecord& record, std::size_t row) {
  core::TrajectoryPoint p;
  for (std::size_t c = 0; c < core::kNumColumns; ++c) {
    const auto it = record.columns.find(std::string(core::kColumns[c].name));
    p.values[c] = it == record.columns.end() ? std::numeric_limits<double>::quiet_NaN()
                                             : it->second.at(row);
  }
  p.source = record.sources.at(row);
  return p;
}

std::vector<core::AuxColumn> Columns(std::initializer_list<std::array<const char*, 3>> list) {
  std::vector<core::AuxColumn> out;
  for (const auto& c : list) out.push_back({c[0], c[1], c[2]});
  return out;
}

/// The /handoff table's columns: one row, the hand-off state.
std::vector<core::AuxColumn> HandOffColumns() {
  std::vector<core::AuxColumn> handoff_columns =
      Columns({{"t_s", "s", "hand-off time (last captive point)"},
               {"points", "1", "measured points the bias is estimated from"},
               {"t_first_s", "s", "time of the first of them"},
               {"fade_length_ft", "ft", "L_fade: bias weight exp(-d / L_fade)"}});
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("bias_{}", c), "1", "carried bias: weight x mean (posterior mean)"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("sigma_{}", c), "1", "standard deviation of the carried bias"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("mean_{}", c), "1", "mean of measured minus model over the points"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back({fmt::format("se_{}", c), "1", "standard error of that mean"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back({fmt::format("weight_{}", c), "1",
                               "tau^2 / (tau^2 + se^2), tau the model's own error; 1: no prior"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("induced_{}", c), "1",
         "the readings' induced-attitude error: model at the CTS's attitude to the wind minus "
         "at the store's (0: not a CTS's readings)"});
  }
  return handoff_columns;
}

/// The /band table's columns: t_s, then per band quantity its 2.5, 50 and
/// 97.5 % percentiles.
std::vector<core::AuxColumn> BandColumns() {
  std::vector<core::AuxColumn> band_columns = Columns({{"t_s", "s", "time"}});
  for (const char* q : kBandQuantities) {
    const std::string name(q);
    const std::string stem = name.substr(0, name.rfind('_'));
    const std::string unit = name.substr(name.rfind('_') + 1);
    band_columns.push_back({stem + "_p025_" + unit, unit, "2.5 % percentile of the ensemble"});
    band_columns.push_back({stem + "_p50_" + unit, unit, "median of the ensemble"});
    band_columns.push_back({stem + "_p975_" + unit, unit, "97.5 % percentile of the ensemble"});
  }
  return band_columns;
}

}  // namespace

CombinedRecordLayout MakeCombinedLayout(const core::TrajectoryRecord& captive, double t_handoff_s,
                                        const std::string& extension_source, bool coverage) {
  CombinedRecordLayout out;
  core::RecordHeader& header = out.header;
  header = captive.header;
  header.title = captive.header.title + " + extension";
  header.aero_source = fmt::format("until t = {:.4f} s: {}; then: {}", t_handoff_s,
                                   captive.header.aero_source, extension_source);
  header.aux_tables.clear();
  for (const auto& [name, table] : captive.aux) {
    core::AuxTableSpec spec{name, table.description, {}};
    for (const std::string& c : table.column_names) {
      const auto u = table.units.find(c);
      spec.columns.push_back({c, u == table.units.end() ? "1" : u->second, ""});
    }
    header.aux_tables.push_back(spec);
    out.captive_aux.push_back(name);
  }
  out.handoff_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"handoff", "hand-off correction of the extension (docs/extension.md)", HandOffColumns()});
  out.segments_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"segments", "segments of the combined record: 0 captive, 1 extension",
       Columns({{"segment", "1", "0 captive (rig), 1 extension"},
                {"t_start_s", "s", "first point"},
                {"t_end_s", "s", "last point"},
                {"termination", "1", "TerminationKind of the segment (docs/file-formats.md)"},
                {"points", "1", "points of the segment"}})});
  out.band_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"band", "uncertainty band of the extension (95 %), ensemble percentiles", BandColumns()});
  if (coverage) {
    std::vector<core::AuxColumn> columns = Columns({{"t_s", "s", "time"}});
    for (std::size_t d = 0; d < 6; ++d) {
      const std::string unit = d < 3 ? "ft" : "deg";
      columns.push_back({fmt::format("{}_excursion_{}", kCoverageCoordinates[d], unit), unit,
                         "beyond the model grid's pose box (pylon axes); 0: inside"});
    }
    out.has_coverage = true;
    out.coverage_table = header.aux_tables.size();
    header.aux_tables.push_back(
        {"coverage", "the extension against the model grid's coverage (docs/extension.md)",
         columns});
  }
  return out;
}

void AppendCoverageRows(core::RecordSink& sink, const CombinedRecordLayout& layout,
                        const TrajectoryCoverage& coverage) {
  if (!layout.has_coverage) return;
  for (std::size_t k = 0; k < coverage.t_s.size(); ++k) {
    std::vector<double> row = {coverage.t_s[k]};
    for (std::size_t d = 0; d < 6; ++d) row.push_back(coverage.excursion[d][k]);
    sink.AppendAux(layout.coverage_table, row);
  }
}

void BeginCombinedRecord(core::RecordSink& sink, const CombinedRecordLayout& layout,
                         const core::TrajectoryRecord& captive, const ExtensionResult& result) {
  sink.Begin(layout.header);
  for (std::size_t a = 0; a < layout.captive_aux.size(); ++a) {
    const core::AuxTable& table = captive.aux.at(layout.captive_aux[a]);
    for (std::size_t r = 0; r < table.rows; ++r) {
      std::vector<double> row;
      for (const std::string& c : table.column_names) row.push_back(table.columns.at(c).at(r));
      sink.AppendAux(a, row);
    }
  }
  for (std::size_t r = 0; r < captive.size(); ++r) sink.Append(PointOf(captive, r));
  std::vector<double> row = {result.handoff_t_s, static_cast<double>(result.bias.points),
                             result.bias.t_first_s, result.fade_length_ft};
  for (const core::Coefficients* v :
       {&result.bias.bias, &result.bias.sigma, &result.bias.mean, &result.bias.standard_error,
        &result.bias.weight, &result.induced_attitude_error})
    for (const double x : v->ToArray()) row.push_back(x);
  sink.AppendAux(layout.handoff_table, row);
}

void AppendBandRows(core::RecordSink& sink, const CombinedRecordLayout& layout,
                    const ExtensionBand& band) {
  for (std::size_t j = 0; j < band.t_s.size(); ++j) {
    std::vector<double> row = {band.t_s[j]};
    for (std::size_t q = 0; q < 6; ++q) {
      row.push_back(band.lo[q][j]);
      row.push_back(band.median[q][j]);
      row.push_back(band.hi[q][j]);
    }
    sink.AppendAux(layout.band_table, row);
  }
}

void FinishCombinedRecord(core::RecordSink& sink, const CombinedRecordLayout& layout,
                          const core::TrajectoryRecord& captive, const ExtensionResult& result,
                          const core::StateSnapshot& snapshot) {
  sink.AppendAux(layout.segments_table,
                 {0.0, At(captive, "t_s", 0), result.handoff_t_s,
                  static_cast<double>(captive.termination.kind),
                  static_cast<double>(captive.size())});
  sink.AppendAux(layout.segments_table,
                 {1.0, result.handoff_t_s, result.termination.t_s,
                  static_cast<double>(result.termination.kind),
                  static_cast<double>(result.extended_points)});
  core::Termination combined = result.termination;
  combined.reason = fmt::format("captive: {}; extension: {}", captive.termination.reason,
                                result.termination.reason);
  sink.Finish(combined, snapshot);
}

}  // namespace storesep::fitting::internal
