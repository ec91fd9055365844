#include "commands.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>

#include <fmt/core.h>

#include "cli_support.hpp"
#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/crosscheck.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/summary_json.hpp"
#include "storesep/core/load_history.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/record_compare.hpp"
#include "storesep/core/record_resume.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/step_choice.hpp"
#include "storesep/core/version.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/flowfield/flow_field_source.hpp"

namespace storesep::apps {

namespace {

using core::Column;

}  // namespace

/// The aero source a deck names. Later aero sources (flow-field models, rigs)
/// are wired here too.
/// Throws DeckError for an unknown source, flowfield::GridError,
/// flowfield::FieldConfigError or (fitted models) std::runtime_error for a
/// bad model file: all bad input.
std::unique_ptr<core::AeroSource> MakeAeroSource(const core::RunConfig& config) {
  if (config.aero.source == "closed_form") {
    return std::make_unique<core::ClosedFormAero>(config.aero.closed_form);
  }
  if (config.aero.source == "flowfield") {
    const core::FlowFieldAeroConfig& ff = config.aero.flowfield;
    if (ff.model == "fitted") {
      // A model file of `storesep fit`: fitted interference plus the free-air
      // data it was reduced with (docs/fitting.md, "Model file").
      return fitting::MakeFittedAeroSource(fitting::ReadModelFile(ff.model_file), "fitted");
    }
    flowfield::FlowFieldSourceSpec spec;
    spec.kind = ff.model == "tabulated" ? flowfield::FlowFieldSourceSpec::Kind::kTabulated
                                        : flowfield::FlowFieldSourceSpec::Kind::kAnalytic;
    spec.field_config = ff.field_config;
    spec.field = ff.field;
    spec.free_stream = ff.free_stream;
    spec.interference_grid = ff.interference_grid;
    spec.grid_limit = {static_cast<std::size_t>(ff.max_grid_points), "aero.flowfield.max_grid_points"};
    spec.free_stream_options.axes = ff.free_stream_axes == "cruciform"
                                        ? flowfield::FreeStreamAxes::kCruciform
                                        : flowfield::FreeStreamAxes::kAlphaBeta;
    for (int i = 0; i < 3; ++i) spec.interference_options.fade_distance[i] = ff.fade_length_ft;
    try {
      return flowfield::MakeFlowFieldAeroSource(spec);
    } catch (const std::invalid_argument& e) {
      throw core::DeckError({{"", 0, "aero.flowfield", e.what()}});
    }
  }
  if (config.aero.source == "load_history") {
    const std::string& file = config.aero.load_history.file;
    return std::make_unique<core::LoadHistorySource>(core::ReadLoadHistory(file), file, config);
  }
  throw core::DeckError(
      {{"", 0, "aero.source",
        fmt::format("unknown aero source '{}'; this build knows: closed_form, flowfield, "
                    "load_history",
                    config.aero.source)}});
}

namespace {


struct RunResult {
  core::RunSummary summary;
  core::TrajectoryPoint last;
  core::RunConfig config;  ///< as run (the step a tolerance chose)
};

/// Flush the HDF5 file at least every 0.1 s of wall time: a killed run keeps
/// all but the last fraction of a second of points (docs/file-formats.md).
constexpr double kRunFlushInterval_s = 0.1;

core::RecordHeader RunHeader(const core::Deck& deck, const core::AeroSource& aero) {
  core::RecordHeader header;
  header.title = deck.config.title;
  header.deck_text = deck.merged_toml;
  header.build_version = core::BuildVersion();
  header.integrator = core::IntegratorSettings(deck.config);
  header.aero_source = aero.Describe();
  return header;
}

/// One trajectory from a loaded deck into the given files.
RunResult RunDeck(const core::Deck& deck, const core::AeroSource& aero, const std::string& h5,
                 const std::string& csv) {
  core::Simulation sim(deck.config, aero);
  Progress progress;
  sim.SetProgress([&](double t, double tf) { progress(t, tf); });
  core::MultiSink sinks;
  const auto h5_sink = core::MakeHdf5RecordWriter(h5, kRunFlushInterval_s);
  sinks.Add(h5_sink.get());
  std::unique_ptr<core::RecordSink> csv_sink;
  if (!csv.empty()) {
    csv_sink = core::MakeCsvRecordWriter(csv);
    sinks.Add(csv_sink.get());
  }
  RunResult r;
  r.summary = sim.Run(&sinks, RunHeader(deck, aero));
  r.last = sim.CurrentPoint();
  r.config = deck.config;
  return r;
}

/// The rest of a killed run, from its record's last resumable point, into
/// the same record (docs/cli.md, "Resuming a run"). Throws core::ResumeError.
RunResult ResumeDeck(const core::Deck& deck, const core::AeroSource& aero,
                     const std::string& h5) {
  const core::ResumableRecord resumable = core::ReadForResume(h5);
  const core::RecordHeader header = RunHeader(deck, aero);
  core::RequireSameRun(h5, resumable.record.header, header);
  core::Simulation sim(deck.config, aero, resumable.snapshot);
  Progress progress;
  sim.SetProgress([&](double t, double tf) { progress(t, tf); });
  const auto h5_sink = core::ResumeHdf5RecordWriter(h5, header, resumable, kRunFlushInterval_s);
  core::BegunSink begun(h5_sink.get());
  RunResult r;
  r.summary = sim.Run(&begun, header, /*record_first=*/false);
  r.summary.points += resumable.points;
  r.last = sim.CurrentPoint();
  r.config = deck.config;
  return r;
}

std::string SummaryText(const RunResult& r, const std::string& h5) {
  const core::TrajectoryPoint& p = r.last;
  std::string text = fmt::format(
      "{}\n  {} points, {} integration passes, {} aero samples -> {}\n"
      "  at t = {:.4f} s: x {:+.3f} y {:+.3f} z {:+.3f} ft, psi {:+.2f} theta {:+.2f} phi {:+.2f} "
      "deg\n",
      r.summary.termination.reason, r.summary.points, r.summary.passes, r.summary.aero_samples, h5,
      p[Column::kT], p[Column::kX], p[Column::kY], p[Column::kZ], p[Column::kPsi],
      p[Column::kTheta], p[Column::kPhi]);
  if (const auto& chosen = r.config.integration.chosen) {
    text += fmt::format(
        "  dt {:.6g} s chosen by the tolerance (pilots to dt {:.3g} s, order {:.2f}): predicted "
        "error {:.2g} ft, {:.2g} deg\n",
        r.config.integration.dt_s, chosen->finest_pilot_s, chosen->order, chosen->predicted_ft,
        chosen->predicted_deg);
  }
  if (!std::isnan(r.summary.initial_release_s)) {
    text += fmt::format("  forward hook off the rail (X_P,1) at t = {:.4f} s\n",
                        r.summary.initial_release_s);
  }
  if (!std::isnan(r.summary.release_s)) {
    text += fmt::format("  restraint released at t = {:.4f} s\n", r.summary.release_s);
  }
  if (!std::isnan(r.summary.first_extrapolated_t_s)) {
    text += fmt::format(
        "  the aero source left its data from t = {:.4f} s (points flagged `extrapolated`)\n",
        r.summary.first_extrapolated_t_s);
  }
  return text;
}

/// docs/cli.md "run": a time that did not happen (NaN) is null.
std::string SummaryJson(const RunResult& r, const std::string& h5) {
  const core::RunSummary& s = r.summary;
  core::Json termination = core::TerminationJson(s.termination);
  termination["normal"] = core::IsNormalTermination(s.termination.kind);
  return core::JsonText({{"termination", termination},
                         {"points", s.points},
                         {"passes", s.passes},
                         {"aero_samples", s.aero_samples},
                         {"record", h5},
                         {"initial_release_s", s.initial_release_s},
                         {"release_s", s.release_s},
                         {"left_data_at_s", s.first_extrapolated_t_s},
                         {"last", core::PointJson(r.last)}}) +
         "\n";
}

int BadInput(const std::exception& e) { return apps::BadInput(std::string(e.what())); }

}  // namespace

int RunCommand(const RunArgs& args) {
  core::Deck deck;
  std::unique_ptr<core::AeroSource> aero;
  try {
    deck = core::LoadDecks(args.decks);
    aero = MakeAeroSource(deck.config);  // fails before any file is written
    deck.config = core::ApplyTolerance(deck.config, *aero, false);
  } catch (const std::runtime_error& e) {  // DeckError, GridError, FieldConfigError
    return BadInput(e);
  } catch (const std::invalid_argument& e) {  // a tolerance the pilots cannot meet
    return BadInput(e);
  }
  if (!args.resume.empty() && !args.output_csv.empty()) {
    return apps::BadInput("--csv cannot go with --resume (the export would lack the first part)");
  }
  const std::string& h5 = args.resume.empty() ? args.output_h5 : args.resume;
  if (h5.empty()) return apps::BadInput("run: give -o OUT.h5, or --resume REC.h5");
  RunResult r;
  try {
    r = args.resume.empty() ? RunDeck(deck, *aero, h5, args.output_csv)
                            : ResumeDeck(deck, *aero, h5);
  } catch (const core::NothingToResume& e) {
    std::fprintf(stdout, "%s\n", e.what());
    return kExitOk;
  } catch (const core::ResumeError& e) {
    return BadInput(e);
  } catch (const core::DeckError& e) {
    return BadInput(e);
  }
  if (args.json) {
    std::fputs(SummaryJson(r, h5).c_str(), stdout);
  } else {
    std::fputs(SummaryText(r, h5).c_str(), stdout);
  }
  return core::IsNormalTermination(r.summary.termination.kind) ? kExitOk : kExitAbnormal;
}

int DeckCommand(const std::vector<std::string>& decks) {
  try {
    const core::Deck deck = core::LoadDecks(decks);
    // The aero source built as `run` builds it, so that a deck `deck` accepts
    // is one `run` accepts (its files found and read; issue 18).
    (void)MakeAeroSource(deck.config);
    std::fputs(core::FormatDeckReport(deck).c_str(), stdout);
  } catch (const core::DeckError& e) {
    return BadInput(e);
  } catch (const std::runtime_error& e) {  // GridError, FieldConfigError, model files
    return BadInput(e);
  } catch (const std::invalid_argument& e) {
    return BadInput(e);
  }
  return kExitOk;
}

int CompareCommand(const CompareArgs& args) {
  try {
    const auto read = [&](const std::string& path) {
      const bool csv = path.size() > 4 && path.compare(path.size() - 4, 4, ".csv") == 0;
      return csv ? core::TrajectoryFromCsv(path, args.csv_frame) : core::ReadTrajectoryRecord(path);
    };
    const core::TrajectoryRecord a = read(args.a);
    const core::TrajectoryRecord b = read(args.b);
    const core::RecordComparison c = core::CompareRecords(a, b);
    std::fputs((args.json ? core::ComparisonJson(c) + "\n" : core::FormatComparisonTable(c)).c_str(),
               stdout);
  } catch (const std::invalid_argument& e) {
    return BadInput(e);
  } catch (const std::runtime_error& e) {
    return BadInput(e);
  }
  return kExitOk;
}

int LoadsCommand(const LoadsArgs& args) {
  core::LoadHistoryTable table;
  std::vector<std::string> comment;
  try {
    const core::TrajectoryRecord record = core::ReadTrajectoryRecord(args.record);
    const core::RunConfig config = core::ParseDeckString(record.header.deck_text, args.record).config;
    core::LoadHistoryAeroConfig declared;
    declared.axes = args.axes;
    // CLI11 has checked the counts (three numbers each).
    if (args.axes == "rotated") {
      if (args.rotation_from_flight_deg.empty()) {
        throw std::invalid_argument("--axes rotated needs --rotation-from-flight-deg NU ETA OMEGA");
      }
      declared.rotation_from_flight_deg = {args.rotation_from_flight_deg[0],
                                           args.rotation_from_flight_deg[1],
                                           args.rotation_from_flight_deg[2]};
    } else if (!args.rotation_from_flight_deg.empty()) {
      throw std::invalid_argument("--rotation-from-flight-deg applies to --axes rotated only");
    }
    declared.moment_point_ft = {args.moment_point_ft[0], args.moment_point_ft[1],
                                args.moment_point_ft[2]};
    const core::LoadReference ref{config.store.ref_area_ft2, config.store.l1_ft, config.store.l2_ft,
                                  config.store.l3_ft};
    table = core::LoadHistoryFromRecord(
        record, args.dimensional ? core::LoadKind::kLoads : core::LoadKind::kCoefficients,
        core::LoadFrameFromConfig(declared), ref);
    if (table.t_s.size() < 2) throw std::invalid_argument("the record has fewer than 2 sampled points");
    comment = {
        fmt::format("load history of record '{}' ({}): the total aerodynamic loads at its {} "
                    "sampled points", args.record, record.header.title, table.t_s.size()),
        fmt::format("{} in {} axes about the point ({:g}, {:g}, {:g}) ft from the cg (body axes)",
                    args.dimensional ? "forces lb, moments ft-lb" : "coefficients", args.axes,
                    args.moment_point_ft[0], args.moment_point_ft[1], args.moment_point_ft[2]),
        "replay with: [aero] source = \"load_history\", [aero.load_history] file, and",
        fmt::format("  axes = \"{}\"{}, moment_point_ft = [{:g}, {:g}, {:g}]", args.axes,
                    declared.rotation_from_flight_deg
                        ? fmt::format(", rotation_from_flight_deg = [{:g}, {:g}, {:g}]",
                                      (*declared.rotation_from_flight_deg)[0],
                                      (*declared.rotation_from_flight_deg)[1],
                                      (*declared.rotation_from_flight_deg)[2])
                        : std::string(),
                    args.moment_point_ft[0], args.moment_point_ft[1], args.moment_point_ft[2]),
        "  (the loads hold the damping and offsets the run applied: set the deck's damping "
        "derivatives and offsets to 0)"};
  } catch (const std::exception& e) {  // unreadable record, bad options
    return BadInput(e);
  }
  core::WriteLoadHistory(table, args.output, comment);
  std::printf("%zu rows, %.6g..%.6g s -> %s\n", table.t_s.size(), table.t_s.front(),
              table.t_s.back(), args.output.c_str());
  return kExitOk;
}

int ShowCommand(const std::string& record) {
  try {
    std::fputs(core::FormatTable1Summary(core::ReadTrajectoryRecord(record)).c_str(), stdout);
  } catch (const std::runtime_error& e) {
    return BadInput(e);
  }
  return kExitOk;
}

int CrosscheckCommand(const CrosscheckArgs& args) {
  const auto is_record = [](const std::string& f) {
    return f.size() > 3 && f.compare(f.size() - 3, 3, ".h5") == 0;
  };
  const bool record = std::any_of(args.inputs.begin(), args.inputs.end(), is_record);
  if (record && args.inputs.size() != 1) {
    std::fprintf(stderr, "storesep: crosscheck takes decks or one record (.h5), not both\n");
    return kExitBadInput;
  }
  if (record && args.study) {
    std::fprintf(stderr, "storesep: --study applies to decks, not to a record\n");
    return kExitBadInput;
  }
  core::CrosscheckOptions options;
  options.scatter = args.scatter;
  options.rtol = args.rtol;
  options.study_levels = args.study ? 4 : 0;
  // Reading the inputs: any failure is bad input (exit 2).
  std::optional<core::TrajectoryRecord> rec;
  std::optional<core::Deck> deck;
  std::unique_ptr<core::AeroSource> aero;
  try {
    if (record) {
      rec = core::ReadTrajectoryRecord(args.inputs.front());
    } else {
      deck = core::LoadDecks(args.inputs);
      aero = MakeAeroSource(deck->config);
    }
  } catch (const std::runtime_error& e) {  // DeckError, unreadable record
    return BadInput(e);
  }
  core::CrosscheckReport report;
  try {
    report = record ? core::CrosscheckRecord(*rec, args.inputs.front(), options)
                    : core::CrosscheckRun(deck->config, *aero, options);
  } catch (const std::invalid_argument& e) {  // an unusable deck or record, bad options
    return BadInput(e);
  } catch (const std::runtime_error& e) {  // an integration failed
    std::fprintf(stderr, "storesep: crosscheck: %s\n", e.what());
    return kExitAbnormal;
  }
  if (args.json) {
    std::fputs((core::CrosscheckJson(report) + "\n").c_str(), stdout);
  } else {
    std::fputs(core::FormatCrosscheckText(report).c_str(), stdout);
  }
  return report.within_budget ? kExitOk : kExitAbnormal;
}

}  // namespace storesep::apps
