// storesep extend and plot: wiring of fitting::ExtendCaptive and storesep::plot
// (docs/extension.md, docs/plot.md).
#include "cli_support.hpp"
#include "extension_commands.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>

#include "commands.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/summary_json.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/plot/svg.hpp"
#include "storesep/sweep/result_file.hpp"

namespace storesep::apps {

namespace {

core::Json BiasJson(const fitting::ExtensionResult& r) {
  const auto b = r.bias.bias.ToArray(), s = r.bias.sigma.ToArray(), m = r.bias.mean.ToArray(),
             se = r.bias.standard_error.ToArray(), w = r.bias.weight.ToArray();
  core::Json o = core::Json::object();
  for (std::size_t c = 0; c < 6; ++c) {
    o[core::kCoefficientNames[c]] = {{"bias", b[c]},
                                     {"sigma", s[c]},
                                     {"mean", m[c]},
                                     {"standard_error", se[c]},
                                     {"weight", w[c]}};
  }
  return o;
}

/// The band's 95 % width at its last time, per quantity.
core::Json SpreadJson(const fitting::ExtensionBand& band) {
  core::Json o = core::Json::object();
  for (std::size_t q = 0; q < 6; ++q) {
    o[fitting::kBandQuantities[q]] =
        band.t_s.empty() ? std::nan("") : band.hi[q].back() - band.lo[q].back();
  }
  return o;
}

/// The readings' induced-attitude error at the hand-off (reading minus
/// flight), per coefficient; null when the readings were not corrected.
core::Json InducedJson(const fitting::ExtensionResult& r) {
  if (!r.induced_attitude_corrected) return nullptr;
  const auto d = r.induced_attitude_error.ToArray();
  core::Json o = core::Json::object();
  for (std::size_t c = 0; c < 6; ++c) o[core::kCoefficientNames[c]] = d[c];
  return o;
}

/// Where the nominal extension leaves the grid's box, per coordinate; null
/// without a box (an --aero source).
core::Json CoverageJson(const fitting::ExtensionResult& r) {
  if (r.coverage.t_s.empty()) return nullptr;
  core::Json o = core::Json::object();
  for (std::size_t d = 0; d < 6; ++d) {
    o[fitting::kCoverageCoordinates[d]] = {{"first_outside_t_s", r.coverage.first_outside_t_s[d]},
                                           {"max_excursion", r.coverage.max_excursion[d]},
                                           {"max_excursion_t_s", r.coverage.max_excursion_t_s[d]}};
  }
  return o;
}

std::string ExtensionJson(const fitting::ExtensionResult& r, const std::string& output) {
  const fitting::ExtensionBand& band = r.band;
  return core::JsonText({{"record", output},
                         {"coverage", CoverageJson(r)},
                         {"model_form_in_band", r.model_form_in_band},
                         {"handoff_t_s", r.handoff_t_s},
                         {"captive", core::TerminationJson(r.captive_termination)},
                         {"extension", core::TerminationJson(r.termination)},
                         {"captive_points", r.captive_points},
                         {"extended_points", r.extended_points},
                         {"handoff_bias", BiasJson(r)},
                         {"bias_points", r.bias.points},
                         {"fade_length_ft", r.fade_length_ft},
                         {"induced_attitude", InducedJson(r)},
                         {"extrapolated_from_s", r.first_extrapolated_t_s},
                         {"band",
                          {{"members", band.members},
                           {"t_s", band.t_s.empty() ? std::nan("") : band.t_s.back()},
                           {"width_95", SpreadJson(band)}}}}) +
         "\n";
}

std::string ExtensionText(const fitting::ExtensionResult& r, const ExtendArgs& args) {
  const std::string& output = args.output_h5;
  std::string text = fmt::format(
      "captive segment: {} points to t = {:.4f} s: {}\n"
      "extension: {} points: {}\n",
      r.captive_points, r.handoff_t_s, r.captive_termination.reason, r.extended_points,
      r.termination.reason);
  if (r.bias.points > 0) {
    text += fmt::format("  hand-off bias from {} measured points (t = {:.4f} .. {:.4f} s), faded "
                        "over {:.2f} ft; measured minus model, then carried (x weight):\n   ",
                        r.bias.points, r.bias.t_first_s, r.bias.t_last_s, r.fade_length_ft);
    const auto b = r.bias.bias.ToArray(), m = r.bias.mean.ToArray(),
               se = r.bias.standard_error.ToArray(), w = r.bias.weight.ToArray();
    for (std::size_t c = 0; c < 6; ++c) {
      text += fmt::format(" {} {:+.4f} +- {:.4f} -> {:+.4f} (x{:.2f})", core::kCoefficientNames[c],
                          m[c], se[c], b[c], w[c]);
      if (c == 2) text += "\n   ";
    }
    text += "\n";
  } else {
    text += "  no hand-off correction\n";
  }
  if (r.induced_attitude_corrected) {
    text += "  the rig read at the store's attitude to the wind; the model there minus at its "
            "attitude in flight (the readings' error), at the hand-off:\n   ";
    const auto d = r.induced_attitude_error.ToArray();
    for (std::size_t c = 0; c < 6; ++c) {
      text += fmt::format(" {} {:+.5f}", core::kCoefficientNames[c], d[c]);
    }
    text += "\n";
  }
  if (r.band.members > 0 && r.reading_scatter.ToArray() != std::array<double, 6>{}) {
    text += "  members re-fly the captive segment with the readings' scatter:";
    const auto sc = r.reading_scatter.ToArray();
    for (std::size_t c = 0; c < 6; ++c)
      text += fmt::format(" {} {:.4f}", core::kCoefficientNames[c], sc[c]);
    text += "\n";
  }
  if (!std::isnan(r.first_extrapolated_t_s)) {
    text += fmt::format("  the model extrapolates beyond its grid from t = {:.4f} s (points "
                        "flagged `extrapolated`)\n",
                        r.first_extrapolated_t_s);
  }
  if (!r.coverage.t_s.empty()) {
    if (std::isnan(r.coverage.FirstOutside())) {
      text += "  the extension stays inside the model grid's pose box\n";
    } else {
      text += fmt::format("  the extension leaves the model grid's pose box from t = {:.4f} s; "
                          "beyond it (pylon axes, first t, largest excursion):\n   ",
                          r.coverage.FirstOutside());
      for (std::size_t d = 0; d < 6; ++d) {
        if (std::isnan(r.coverage.first_outside_t_s[d])) continue;
        text += fmt::format(" {} from {:.3f} s by up to {:.2f} {} (t = {:.3f} s);",
                            fitting::kCoverageCoordinates[d], r.coverage.first_outside_t_s[d],
                            r.coverage.max_excursion[d], d < 3 ? "ft" : "deg",
                            r.coverage.max_excursion_t_s[d]);
      }
      text += "\n";
    }
  }
  if (r.band.members > 0 && !args.model.empty() && !args.free_stream_only) {
    text += r.model_form_in_band
                ? "  the band draws the model's model-form error (correlated along the path)\n"
            : args.no_model_form
                ? "  the band lacks the model's model-form error (--no-model-form)\n"
                : "  the band lacks the model's model-form error: the model file holds none "
                  "(written before it was estimated, or fitted without cross-validation; fit "
                  "again)\n";
  }
  if (!r.band.t_s.empty() && r.induced_attitude_corrected && args.attitude_sigma_deg == 0.0 &&
      args.position_sigma_ft == 0.0 && args.roll_sigma_deg == 0.0) {
    text += "  the band holds no readout error of the rig (--attitude-sigma, --position-sigma: "
            "docs/extension.md)\n";
  }
  if (!r.band.t_s.empty()) {
    text += fmt::format("  95 % band at t = {:.4f} s ({} members):", r.band.t_s.back(),
                        r.band.members);
    for (std::size_t q = 0; q < 6; ++q) {
      text += fmt::format(" {} {:.3f}", fitting::kBandQuantities[q],
                          r.band.hi[q].back() - r.band.lo[q].back());
    }
    text += "\n";
  }
  text += fmt::format("  combined record -> {}\n", output);
  return text;
}

}  // namespace

int ExtendCommand(const ExtendArgs& args) {
  core::TrajectoryRecord captive;
  fitting::ExtensionModel model;
  if (args.model.empty() == args.aero_decks.empty()) {
    return BadInput("extend: give either --model MODEL.h5 or --aero DECK...");
  }
  try {
    captive = core::ReadTrajectoryRecord(args.captive);
    if (!args.aero_decks.empty()) {
      // Only the decks' aero source is used; the trajectory is the captive's.
      model.source = MakeAeroSource(core::LoadDecks(args.aero_decks).config);
      model.description = model.source->Describe();
    } else {
      const fitting::ModelFile file = fitting::ReadModelFile(args.model);
      model.free_stream = file.free_stream;
      model.description = args.model;
      if (args.free_stream_only) {
        model.description += " (free stream only)";
      } else {
        model.interference = file.fit.model;
        model.model_error = file.fit.model->model_error();
        model.grid_box = file.fit.model->coverage();
        if (!args.no_model_form)
          model.model_form = std::make_shared<const fitting::ModelFormError>(file.fit.model_form);
        // A table that interpolates the free-air readings carries their
        // scatter: read on the same balance at the same dynamic pressure as
        // the grid, they scatter as the grid's do. A smoothed table carries
        // the standard error of its smoothed values.
        const auto* table = dynamic_cast<const flowfield::FreeStreamTable*>(file.free_stream.get());
        const bool smoothed = table && table->smoothing().done;
        for (std::size_t c = 0; c < 6; ++c) {
          model.free_stream_error[c] =
              smoothed ? table->smoothing().value_sigma[c] : file.fit.stats[c].noise_sigma;
        }
        // The band's split of the total into free stream and interference:
        // tables rebuilt from the free-air readings with their scatter. Each
        // is a smoothing fit, so at most 100 (members cycle through them).
        if (args.ensemble > 0 && smoothed && !args.no_free_stream_samples) {
          constexpr int kMaxFreeStreamSamples = 100;
          model.free_stream_samples = fitting::MakeFreeStreamSamples(
              file.free_air, *table, file.free_stream_options, table->smoothing().noise_sigma,
              args.seed, std::min(args.ensemble, kMaxFreeStreamSamples));
        }
        if (args.ensemble > 0) {
          for (fitting::ExpansionInterference& m :
               file.fit.model->SampleParameters(args.seed, args.ensemble)) {
            model.samples.push_back(
                std::make_shared<const fitting::ExpansionInterference>(std::move(m)));
          }
        }
      }
    }
  } catch (const std::exception& e) {
    return BadInput(e.what());
  }
  fitting::ExtensionOptions options;
  options.until_s = args.until_s;
  options.handoff_points = args.handoff_points;
  options.correct_bias = !args.no_bias;
  options.fade_length_ft = args.fade_length_ft;
  options.attitude_sigma_deg = args.attitude_sigma_deg;
  options.position_sigma_ft = args.position_sigma_ft;
  options.roll_sigma_deg = args.roll_sigma_deg;
  options.refly_captive = !args.no_captive_refly;
  options.correct_induced_attitude = !args.no_induced_attitude;
  options.ensemble = args.ensemble;
  options.seed = args.seed;
  options.threads = args.threads;
  Progress run_progress;
  Progress ensemble_progress("ensemble {:.0f} of {:.0f}");
  options.progress = [&](double t, double tf) { run_progress(t, tf); };
  options.ensemble_progress = [&](double done, double n) { ensemble_progress(done, n); };

  fitting::ExtensionResult result;
  try {
    core::MultiSink sinks;
    const auto h5 = core::MakeHdf5RecordWriter(args.output_h5, 0.1);
    sinks.Add(h5.get());
    std::unique_ptr<core::RecordSink> csv;
    if (!args.output_csv.empty()) {
      csv = core::MakeCsvRecordWriter(args.output_csv);
      sinks.Add(csv.get());
    }
    result = fitting::ExtendCaptive(captive, model, &sinks, options);
  } catch (const std::invalid_argument& e) {
    return BadInput(fmt::format("{}: {}", args.captive, e.what()));
  } catch (const core::DeckError& e) {
    return BadInput(fmt::format("{}: the stored deck: {}", args.captive, e.what()));
  }
  std::fputs((args.json ? ExtensionJson(result, args.output_h5)
                        : ExtensionText(result, args))
                 .c_str(),
             stdout);
  return core::IsNormalTermination(result.termination.kind) ? kExitOk : kExitAbnormal;
}

int PlotCommand(const PlotArgs& args) {
  const std::string ext = std::filesystem::path(args.output).extension().string();
  if (ext != ".svg") {
    return BadInput(fmt::format("{}: the figure is written as SVG; name it *.svg", args.output));
  }
  // Trajectory records overlaid, or one sweep result's envelope.
  std::vector<plot::LabelledRecord> records;
  plot::Figure figure;
  try {
    for (const std::string& path : args.records) {
      try {
        records.push_back({std::filesystem::path(path).stem().string(),
                           core::ReadTrajectoryRecord(path)});
      } catch (const std::runtime_error& not_a_record) {
        if (args.records.size() != 1) throw;
        sweep::SweepTable table;
        try {
          table = sweep::ReadSweepFile(path);
        } catch (const std::runtime_error&) {
          throw not_a_record;
        }
        figure = plot::EnvelopeFigure(table, args.title);
      }
    }
    if (!records.empty()) figure = plot::TrajectoryFigure(records, args.title);
  } catch (const std::exception& e) {
    return BadInput(e.what());
  }
  std::ofstream out(args.output);
  out << plot::RenderSvg(figure);
  if (!out) return BadInput(fmt::format("{}: cannot write the figure", args.output));
  std::printf("%zu file(s) -> %s\n", args.records.size(), args.output.c_str());
  return kExitOk;
}

}  // namespace storesep::apps
