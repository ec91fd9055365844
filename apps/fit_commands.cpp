#include "fit_commands.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include <fmt/core.h>
#include <fmt/ranges.h>

#include "cli_support.hpp"
#include "storesep/core/json.hpp"
#include "storesep/fitting/fit.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"

namespace storesep::apps {

namespace {

constexpr std::array<const char*, 6> kAxes = {"x_ft", "y_ft", "z_ft",
                                              "dpsi_deg", "dtheta_deg", "dphi_deg"};

const char* GrowthSourceName(fitting::GrowthSource g) {
  switch (g) {
    case fitting::GrowthSource::kHeldOutBlocks: return "held-out blocks";
    case fitting::GrowthSource::kRotationBound: return "rotation bound (axis not swept)";
    case fitting::GrowthSource::kPositionAxes: return "swept position axes (axis not swept)";
    case fitting::GrowthSource::kNone: return "none";
  }
  return "none";
}

/// Six numbers keyed by `names` (the coefficients or the pose axes).
template <typename Names>
core::Json Keyed(const Names& names, const std::array<double, 6>& v) {
  core::Json o = core::Json::object();
  for (std::size_t k = 0; k < 6; ++k) o[std::string(names[k])] = v[k];
  return o;
}

/// Per coefficient, a table per pose axis.
core::Json PerCoefficientPerAxis(const std::array<std::array<double, 6>, 6>& table) {
  core::Json o = core::Json::object();
  for (std::size_t c = 0; c < 6; ++c) {
    o[std::string(core::kCoefficientNames[c])] = Keyed(kAxes, table[c]);
  }
  return o;
}

/// `model_form`: the error model (docs/fitting.md, "Model-form error"), null
/// without one.
core::Json ModelFormJson(const fitting::FitResult& r) {
  const fitting::ModelFormError& m = r.model_form;
  if (m.empty()) return nullptr;
  core::Json source = core::Json::object();
  for (std::size_t d = 0; d < 6; ++d) source[std::string(kAxes[d])] = GrowthSourceName(m.source[d]);
  core::Json held_out = core::Json::array();
  for (const fitting::HeldOutBlock& b : r.held_out) {
    held_out.push_back({{"axis", kAxes[b.axis]},
                        {"side", b.side < 0 ? "low" : "high"},
                        {"stations", b.stations},
                        {"points", b.points},
                        {"mean_distance", b.mean_distance},
                        {"rms", Keyed(core::kCoefficientNames, b.rms)}});
  }
  return {{"inside", Keyed(core::kCoefficientNames, m.inside)},
          {"growth", PerCoefficientPerAxis(m.growth)},
          {"cap", PerCoefficientPerAxis(m.cap)},
          {"source", source},
          {"resolution", Keyed(kAxes, m.resolution)},
          {"correlation_length", Keyed(kAxes, m.correlation_length)},
          {"support_points", m.support.size()},
          {"held_out", held_out}};
}

core::Json SelectionJson(const fitting::FitResult& r) {
  if (!r.selection.done) return nullptr;
  return {{"candidates", r.selection.candidates},
          {"seconds", r.selection.seconds},
          {"score", r.selection.score},
          {"termination", r.selection.termination},
          {"chosen", r.selection.chosen}};
}

core::Json CoefficientsJson(const fitting::FitResult& r) {
  core::Json o = core::Json::object();
  for (int c = 0; c < 6; ++c) {
    const auto& st = r.stats[c];
    core::Json outliers = core::Json::array();
    for (const auto& out : r.outliers) {
      if (out.coefficient != c) continue;
      outliers.push_back(
          {{"row", out.row}, {"residual", out.residual}, {"residual_sigmas", out.residual_sigmas}});
    }
    o[std::string(core::kCoefficientNames[c])] = {{"rms_residual", st.rms_residual},
                                                  {"cv_rms", st.cv_rms},  // null without CV
                                                  {"noise_sigma", st.noise_sigma},
                                                  {"model_error", st.model_error},
                                                  {"misfit_kept", st.misfit_kept},
                                                  {"misfit_max", st.misfit_max},
                                                  {"outliers", outliers}};
  }
  return o;
}

std::string Json(const fitting::FitResult& r, const fitting::FitOptions& o, const FitArgs& a) {
  return core::JsonText({{"model", a.output},
                         {"family", a.family},
                         {"points", r.points},
                         {"parameters_per_coefficient", r.parameters_per_coefficient},
                         {"fit_seconds", r.fit_seconds},
                         {"decay_length_ft", r.model->basis().decay_length_ft},
                         {"regularisation", r.regularisation},
                         {"cv_folds", o.cv_folds},
                         {"basis", r.model->Describe()},
                         {"selection", SelectionJson(r)},
                         {"coefficients", CoefficientsJson(r)},
                         {"model_form", ModelFormJson(r)}}) +
         "\n";
}

std::string Text(const fitting::FitResult& r, const fitting::FitOptions& o, const FitArgs& a) {
  std::string s = fmt::format(
      "{} model -> {}\n  {} points, {} parameters per coefficient, fit {:.2f} s; decay length "
      "{:.3g} ft, regularisation {:.3g}, {}-fold cross-validation\n",
      a.family, a.output, r.points, r.parameters_per_coefficient, r.fit_seconds,
      r.model->basis().decay_length_ft, r.regularisation, o.cv_folds);
  if (r.selection.done)
    s += fmt::format("  basis selection: {} candidates in {:.1f} s ({}), score {:.3f}: {}\n",
                     r.selection.candidates, r.selection.seconds, r.selection.termination,
                     r.selection.score, r.selection.chosen);
  s += "  coefficient   rms residual   cv rms     noise sigma   model error   outliers   "
       "misfit kept\n";
  for (int c = 0; c < 6; ++c) {
    const auto& st = r.stats[c];
    s += fmt::format("  {:<11} {:>12.5f} {:>10.5f} {:>13.5f} {:>13.5f} {:>10} {:>13}\n",
                     core::kCoefficientNames[c], st.rms_residual, st.cv_rms, st.noise_sigma,
                     st.model_error, st.outliers, st.misfit_kept);
  }
  s += fmt::format("  outliers: beyond {:g} sigma of the noise and of the local model-form misfit "
                   "their neighbours share; \"misfit kept\": beyond {:g} sigma of the noise "
                   "alone, kept as the model family's misfit\n",
                   o.outlier_threshold_sigma, o.outlier_threshold_sigma);
  if (!r.model_form.empty()) {
    const fitting::ModelFormError& m = r.model_form;
    s += "  model-form error growth away from the data (per ft or deg; source):\n";
    s += "  coefficient";
    for (const char* ax : kAxes) s += fmt::format(" {:>11}", ax);
    s += "\n";
    for (int c = 0; c < 6; ++c) {
      s += fmt::format("  {:<11}", core::kCoefficientNames[c]);
      for (int d = 0; d < 6; ++d) s += fmt::format(" {:>11.5f}", m.growth[c][d]);
      s += "\n";
    }
    s += "  source:    ";
    for (int d = 0; d < 6; ++d)
      s += fmt::format(" {:>11}", m.source[d] == fitting::GrowthSource::kHeldOutBlocks ? "held out"
                                  : m.source[d] == fitting::GrowthSource::kRotationBound ? "rotation"
                                  : m.source[d] == fitting::GrowthSource::kPositionAxes ? "position"
                                                                                       : "none");
    s += "\n";
  }
  for (const auto& out : r.outliers)
    s += fmt::format("  outlier: row {} {} residual {:+.5f} ({:+.1f} sigma)\n", out.row,
                     core::kCoefficientNames[out.coefficient], out.residual, out.residual_sigmas);
  return s;
}

int FitBadInput(const std::string& message) { return BadInput("fit: " + message); }

/// One grid set of pylon-axis grid data (not free air), read from
/// `paths`: a second set's points are appended with their run numbers after
/// the first's (so that runs stay distinct); every set must hold the same
/// content (total or interference coefficients) at the same Mach (within
/// 0.005). Throws GridError naming the file.
flowfield::GridSet ReadGrids(const std::vector<std::string>& paths,
                              const flowfield::GridPointLimit& limit) {
  flowfield::GridSet out;
  for (const std::string& path : paths) {
    flowfield::GridSet g = flowfield::ReadGridSet(path, limit);
    if (g.metadata.free_air)
      throw flowfield::GridError(path, 0, 0, "free_air",
                                 "is a free-air set: a model is fitted to grid data with the "
                                 "aircraft present");
    if (g.metadata.axis_system != flowfield::GridAxisSystem::kPylon)
      throw flowfield::GridError(
          path, 0, 0, "axis_system",
          fmt::format("is in {} axes; the model is fitted in pylon axes",
                      flowfield::GridAxisSystemName(g.metadata.axis_system)));
    if (&path == &paths.front()) {
      out = std::move(g);
      continue;
    }
    if (g.metadata.content != out.metadata.content ||
        std::abs(g.metadata.mach - out.metadata.mach) > 0.005)
      throw flowfield::GridError(
          path, 0, 0, g.metadata.content != out.metadata.content ? "content" : "mach",
          fmt::format("differs from '{}' ({}, Mach {:g} against {}, Mach {:g}): grids fitted "
                      "together must hold the same content at one Mach",
                      paths.front(), flowfield::GridContentName(g.metadata.content),
                      g.metadata.mach, flowfield::GridContentName(out.metadata.content),
                      out.metadata.mach));
    std::int64_t runs = 0;
    for (const auto& p : out.points) runs = std::max(runs, p.run);
    for (flowfield::GridPoint& p : g.points) {
      p.run += runs;
      out.points.push_back(p);
    }
    out.metadata.description += "; + " + path;
  }
  return out;
}

}  // namespace

int FitCommand(const FitArgs& a) {
  if (a.family != "direct-expansion")
    return FitBadInput(fmt::format("unknown --family '{}'; this build fits: direct-expansion",
                                a.family));
  fitting::FitOptions options;
  options.cv_folds = a.folds;
  options.max_memory_mb = a.max_memory_mb;
  if (a.loss == "huber") {
    options.loss = fitting::Loss::kHuber;
  } else if (a.loss == "cauchy") {
    options.loss = fitting::Loss::kCauchy;
  } else if (a.loss == "least_squares") {
    options.loss = fitting::Loss::kLeastSquares;
  } else {
    return FitBadInput(fmt::format("--loss '{}': expected huber, cauchy or least_squares", a.loss));
  }
  if (a.time_budget_s > 0.0 && a.folds < 2)
    return FitBadInput("--time-budget selects by cross-validation: it needs --folds >= 2");
  std::string why;
  if (!options.IsValid(&why)) return FitBadInput(why);
  flowfield::FreeStreamTableOptions table_options;
  if (a.free_stream_axes == "cruciform") {
    table_options.axes = flowfield::FreeStreamAxes::kCruciform;
  } else if (a.free_stream_axes != "alpha_beta") {
    return FitBadInput(fmt::format("--free-stream-axes '{}': expected alpha_beta or cruciform",
                                a.free_stream_axes));
  }

  if (a.free_stream_smoothing != "on" && a.free_stream_smoothing != "off")
    return FitBadInput(
        fmt::format("--free-stream-smoothing '{}': expected on or off", a.free_stream_smoothing));
  // Smoothing is implemented for alpha_beta tables (a cruciform table averages by its symmetry).
  table_options.smoothing =
      a.free_stream_smoothing == "on" && table_options.axes == flowfield::FreeStreamAxes::kAlphaBeta;

  // Inputs: every failure here is bad input, named by file (exit 2), and
  // nothing is written.
  flowfield::GridSet free_air, grid, interference;
  std::shared_ptr<const flowfield::FreeStreamTable> table;
  try {
    const flowfield::GridPointLimit limit{a.max_grid_points, "--max-grid-points"};
    free_air = flowfield::ReadGridSet(a.free_stream, limit);
    if (!free_air.metadata.free_air)
      throw flowfield::GridError(a.free_stream, 0, 0, "free_air",
                                 "is not a free-air set (--freestream needs free-stream data)");
    table = std::make_shared<flowfield::FreeStreamTable>(
        flowfield::FreeStreamTable::FromFreeAir(free_air, table_options, a.free_stream));
    grid = ReadGrids(a.grids, limit);
    if (grid.metadata.content == flowfield::GridContent::kInterference) {
      interference = std::move(grid);
    } else {
      flowfield::InterferenceReduction reduction = flowfield::ComputeInterference(grid, *table);
      if (!reduction.extrapolated_rows.empty()) {
        const std::size_t row = reduction.extrapolated_rows.front();
        throw flowfield::GridError(
            a.grids.front(), row, 0, "alpha_deg",
            fmt::format("{} rows lie outside the free-air set '{}' (alpha, beta or Mach): the "
                        "interference cannot be reduced there",
                        reduction.extrapolated_rows.size(), a.free_stream));
      }
      interference = std::move(reduction.interference);
    }
  } catch (const std::runtime_error& e) {  // GridError, HDF5 and CSV failures
    return FitBadInput(e.what());
  }

  Progress progress;
  options.progress = [&](double f, const std::string& stage) {
    progress(fmt::format("fit: {:3.0f} %  {:<60}", 100.0 * f, stage));
  };
  fitting::FitResult result;
  try {
    // The basis selection (closed-form ridge cross-validation, NLopt over
    // the decay length and lambda) runs by default; --time-budget is its
    // budget.
    if (a.time_budget_s > 0.0) options.selection_time_budget_s = a.time_budget_s;
    result = fitting::FitInterference(interference, options);
    progress.Done();
  } catch (const std::invalid_argument& e) {  // e.g. fewer points than parameters
    return FitBadInput(fmt::format("'{}': {}", fmt::join(a.grids, "', '"), e.what()));
  } catch (const std::runtime_error& e) {
    std::fprintf(stderr, "storesep: fit: %s\n", e.what());
    return kExitAbnormal;
  }
  try {
    fitting::WriteModelFile(a.output, result, options, free_air, table_options,
                            interference.metadata.aircraft_configuration);
  } catch (const std::runtime_error& e) {
    return FitBadInput(e.what());  // an output path that cannot be written
  }
  std::fputs((a.json ? Json(result, options, a) : Text(result, options, a)).c_str(), stdout);
  if (!a.json) std::fputs(table->smoothing().Report().c_str(), stdout);
  return kExitOk;
}

}  // namespace storesep::apps
