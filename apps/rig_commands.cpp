// storesep rigd, captive and grid: wiring of storesep::rig (docs/rig.md).
#include "cli_support.hpp"
#include "commands.hpp"
#include "rig_commands.hpp"

#include <fmt/core.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "storesep/core/deck.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/summary_json.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/record_resume.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/core/step_choice.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/rig/captive.hpp"
#include "storesep/rig/grid.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/transport.hpp"
#include "storesep/rig/virtual_tunnel.hpp"

namespace storesep::apps {

namespace {


// Signals: rigd stops its server; captive and grid ask the operator control
// to terminate before the next move (a clean end, exit code 1).
std::atomic<rig::RigServer*> g_server{nullptr};
rig::OperatorControl g_operator;

extern "C" void OnStopSignal(int) {
  if (rig::RigServer* s = g_server.load()) s->Stop();
}
extern "C" void OnTerminateSignal(int) { g_operator.terminate.store(true); }
// DAP pause and continue (Vol. II Section 3.1): SIGUSR1 pauses before the next
// move, SIGUSR2 continues.
extern "C" void OnPauseSignal(int) { g_operator.pause.store(true); }
extern "C" void OnContinueSignal(int) { g_operator.pause.store(false); }

void InstallOperatorSignals() {
  std::signal(SIGINT, OnTerminateSignal);
  std::signal(SIGTERM, OnTerminateSignal);
  std::signal(SIGUSR1, OnPauseSignal);
  std::signal(SIGUSR2, OnContinueSignal);
  std::signal(SIGPIPE, SIG_IGN);
}

/// A rig connection and whatever it needs to stay alive (an in-process tunnel).
struct Connection {
  std::unique_ptr<rig::VirtualTunnel> tunnel;
  std::unique_ptr<rig::RigClient> client;
  rig::RigSetup setup;
};

/// Resolves URL and setup. Bad input (URL, files) throws std::invalid_argument
/// or rig::SetupError; a TCP connection that fails is reported as a rig fault
/// by the caller (TransportError).
Connection Connect(const std::string& url_text, const std::string& setup_path,
                   const std::string& token_file) {
  const rig::RigUrl url = rig::ParseRigUrl(url_text);
  Connection c;
  if (url.kind == rig::RigUrl::Kind::kSim) {
    const rig::VirtualTunnelConfig vt = rig::LoadVirtualTunnel(url.config_path);
    c.setup = setup_path.empty() ? vt.setup : rig::LoadRigSetup(setup_path);
    c.tunnel = std::make_unique<rig::VirtualTunnel>(vt);
    c.client = std::make_unique<rig::RigClient>(
        rig::ConnectInProcess(c.tunnel.get(), url.timeout_s, url_text));
    return c;
  }
  if (setup_path.empty()) {
    throw std::invalid_argument(
        fmt::format("rig URL '{}': a TCP rig needs the installation the facility computer knows: "
                    "--setup SETUP.toml",
                    url_text));
  }
  c.setup = rig::LoadRigSetup(setup_path);
  const std::string token = rig::ResolveToken(token_file);
  c.client =
      std::make_unique<rig::RigClient>(rig::ConnectTcp(url.host, url.port, url.timeout_s), token);
  return c;
}

/// Misses over the trajectory's rig points (hits plus misses); 0 without any.
double MissShare(const rig::CaptiveResult& r) {
  const auto n = r.prediction_hits + r.prediction_misses;
  return n > 0 ? static_cast<double>(r.prediction_misses) / static_cast<double>(n) : 0.0;
}

/// termination {kind, reason, t_s} with `normal` (docs/cli.md "run").
core::Json TerminationSummary(const core::Termination& t) {
  core::Json o = core::TerminationJson(t);
  o["normal"] = core::IsNormalTermination(t.kind);
  return o;
}

/// `captive --json` (docs/rig.md); `last` is {} before the first point.
std::string CaptiveJson(const rig::CaptiveResult& r, rig::PredictionMode mode,
                        const std::string& record) {
  return core::JsonText(
             {{"termination", TerminationSummary(r.termination)},
              {"points", r.points},
              {"passes", r.passes},
              {"rig", r.rig_name},
              {"rig_points", r.rig_points},
              {"moves", r.moves},
              {"repositions", r.repositions},
              {"rig_time_s", r.rig_time_s},
              {"tunnel_minutes", r.rig_time_s / 60.0},
              {"prediction",
               {{"mode", rig::PredictionModeName(mode)},
                {"hits", r.prediction_hits},
                {"misses", r.prediction_misses},
                {"miss_share", MissShare(r)}}},
              {"record", record},
              {"last", r.has_last ? core::PointJson(r.last) : core::Json::object()}}) +
         "\n";
}

/// `grid --json` (docs/rig.md); `output` is "" when nothing was written.
std::string GridJson(const rig::GridResult& r, const std::string& output,
                     const std::string& record) {
  return core::JsonText({{"complete", r.complete},
                         {"reason", r.reason},
                         {"points", r.set.points.size()},
                         {"rig_points", r.rig_points},
                         {"moves", r.moves},
                         {"rig_time_s", r.rig_time_s},
                         {"tunnel_minutes", r.rig_time_s / 60.0},
                         {"output", r.set.points.empty() ? "" : output},
                         {"record", record}}) +
         "\n";
}

/// A model file as the captive loop's PredictionModel (rig does not depend
/// on fitting: DESIGN.md section 1; rig/model_captive.hpp).
class FittedPredictionModel final : public rig::PredictionModel {
 public:
  explicit FittedPredictionModel(const std::string& path)
      : path_(path),
        file_(fitting::ReadModelFile(path)),
        aero_(fitting::MakeFittedAeroSource(file_, "model")) {}
  const core::AeroSource& aero() const override { return *aero_; }
  core::Coefficients ErrorChangeSigma(const core::AeroQuery& from,
                                      const core::AeroQuery& to) const override {
    return fitting::ModelErrorChangeSigma(
        file_, flowfield::StorePose::FromMatrix(from.p_cg_P_ft, from.R_BP),
        flowfield::StorePose::FromMatrix(to.p_cg_P_ft, to.R_BP));
  }
  double GridExcursion(const core::AeroQuery& q) const override {
    return fitting::GridExcursion(file_, flowfield::StorePose::FromMatrix(q.p_cg_P_ft, q.R_BP));
  }
  core::Coefficients ReadingSigma() const override {
    std::array<double, 6> s{};
    for (std::size_t k = 0; k < 6; ++k) s[k] = file_.fit.stats[k].noise_sigma;
    return core::Coefficients::FromArray(s);
  }
  double mach() const override { return file_.fit.model->mach(); }
  std::string installation() const override { return file_.grid_configuration; }
  std::string path() const override { return path_; }

 private:
  std::string path_;
  fitting::ModelFile file_;
  std::unique_ptr<flowfield::FlowFieldAeroSource> aero_;
};

}  // namespace

int RigdCommand(const RigdArgs& args) {
  rig::VirtualTunnelConfig vt;
  try {
    vt = rig::LoadVirtualTunnel(args.config);
    if (args.time_scale >= 0.0) vt.time_scale = args.time_scale;
  } catch (const rig::SetupError& e) {
    return BadInput(e.what());
  }
  std::unique_ptr<rig::VirtualTunnel> tunnel;
  try {
    tunnel = std::make_unique<rig::VirtualTunnel>(vt);
  } catch (const rig::SetupError& e) {
    return BadInput(e.what());
  }
  rig::SessionOptions session;
  try {
    session.idle_timeout_s = args.idle_timeout_s;
    session.Validate();
    session.token = rig::ResolveToken(args.token_file);
  } catch (const std::invalid_argument& e) {
    return BadInput(e.what());
  }
  // Anyone who can reach a non-loopback address could move the rig.
  if (session.token.empty() && !args.insecure && !rig::IsLoopbackHost(args.host)) {
    return BadInput(fmt::format(
        "--host {} is not a loopback address and rigd has no token: give one (--token-file PATH "
        "or {}) or --insecure to serve the rig to anyone who can reach it",
        args.host, rig::kTokenEnvironmentVariable));
  }
  std::unique_ptr<rig::RigServer> server;
  try {
    server = std::make_unique<rig::RigServer>(tunnel.get(), args.host, args.port, session);
  } catch (const std::runtime_error& e) {
    return BadInput(e.what());
  }
  g_server.store(server.get());
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGTERM, OnStopSignal);
  std::signal(SIGPIPE, SIG_IGN);
  std::printf("rigd: %s listening on %s:%d (protocol 1; field %s; idle timeout %.6g s; %s)\n",
              vt.name.c_str(), args.host.c_str(), server->port(), tunnel->DescribeField().c_str(),
              session.idle_timeout_s, session.token.empty() ? "no token" : "token required");
  std::fflush(stdout);
  server->Serve();
  g_server.store(nullptr);
  const rig::VirtualTunnel::Stats s = tunnel->stats();
  std::printf(
      "rigd: stopped after %lld requests (%lld bad), %lld moves, %lld readings, %.1f s of rig "
      "time\n",
      static_cast<long long>(s.requests), static_cast<long long>(s.bad_requests),
      static_cast<long long>(s.moves), static_cast<long long>(s.reads), s.rig_time_s);
  return kExitOk;
}

/// What a captive run needs before the rig is touched.
struct CaptiveInputs {
  core::Deck deck;
  rig::RigSetup setup;
  std::unique_ptr<FittedPredictionModel> model;
  std::string token;  ///< a tcp:// rig's shared token (empty: none)
};

/// Reads the decks, the setup, the flags over the deck's rig choices, the
/// model and the token, and chooses dt for a tolerance. Throws core::DeckError,
/// rig::SetupError, std::invalid_argument or std::runtime_error for bad input.
CaptiveInputs ReadCaptiveInputs(const CaptiveArgs& args) {
  CaptiveInputs in;
  in.deck = core::LoadDecks(args.decks);
  const rig::RigUrl url = rig::ParseRigUrl(args.rig);
  if (url.kind == rig::RigUrl::Kind::kTcp) in.token = rig::ResolveToken(args.token_file);
  // Setup first (bad input before anything connects or is written): --setup,
  // else the deck's rig.setup, else the sim: file's own.
  const std::string setup_path = !args.setup.empty() ? args.setup : in.deck.config.rig.setup;
  if (!setup_path.empty()) {
    in.setup = rig::LoadRigSetup(setup_path);
  } else if (url.kind == rig::RigUrl::Kind::kSim) {
    in.setup = rig::LoadVirtualTunnel(url.config_path).setup;
  } else {
    throw std::invalid_argument(
        fmt::format("rig URL '{}': a TCP rig needs the installation the facility computer knows: "
                    "--setup SETUP.toml or the deck's rig.setup",
                    args.rig));
  }
  // The command line overrides the deck's [rig] choices, which override the
  // setup's; RunCaptive applies config.rig.
  if (!args.prediction.empty()) {
    if (!rig::PredictionModeFromName(args.prediction)) {
      throw std::invalid_argument("--prediction must be fixed, adaptive or model");
    }
    in.deck.config.rig.prediction.mode = args.prediction;
  }
  if (!args.model.empty()) {
    if (!args.prediction.empty() && args.prediction != "model")
      throw std::invalid_argument("--model flies mode model; --prediction " + args.prediction +
                                  " contradicts it");
    in.deck.config.rig.prediction.mode = "model";
    in.deck.config.rig.prediction.model_file = args.model;
  }
  if (!args.kinematics.empty()) {
    if (!rig::KinematicsModeFromName(args.kinematics)) {
      throw std::invalid_argument("--kinematics must be exact or report");
    }
    in.deck.config.rig.kinematics = args.kinematics;
  }
  in.setup = rig::ApplyDeckRigChoices(in.setup, in.deck.config.rig, args.decks.back());
  rig::CheckDeckAgainstSetup(in.deck.config, args.decks.back(), in.setup);
  if (in.setup.loop.prediction.mode == rig::PredictionMode::kModel) {
    const std::string& model_file = in.deck.config.rig.prediction.model_file;
    if (model_file.empty())
      throw std::invalid_argument(
          "rig.prediction.mode = \"model\" needs a model file: --model MODEL.h5 or the deck's "
          "rig.prediction.model_file");
    in.model = std::make_unique<FittedPredictionModel>(model_file);
    rig::CheckModelAgainstRun(*in.model, in.deck.config, in.setup);
  }
  // A tolerance chooses dt only, the rig's data cycle held; its pilots fly
  // the deck's own aero source as a stand-in for the rig (docs/integration.md).
  if (in.deck.config.integration.tolerance_ft || in.deck.config.integration.tolerance_deg) {
    const std::unique_ptr<core::AeroSource> stand_in = MakeAeroSource(in.deck.config);
    in.deck.config = core::ApplyTolerance(in.deck.config, *stand_in, true);
  }
  return in;
}

/// The writer that continues a killed captive run's record (captive
/// --resume), after checking that the decks and rig choices given are the
/// record's. Throws core::ResumeError (NothingToResume for a finished record).
static std::unique_ptr<core::RecordSink> ResumeCaptiveRecord(const CaptiveArgs& args,
                                                      const CaptiveInputs& in,
                                                      const rig::CaptiveOptions& options,
                                                      core::ResumableRecord* resumable) {
  *resumable = core::ReadForResume(args.resume);
  const core::RecordHeader header =
      rig::CaptiveRecordHeader(in.deck.config, in.deck.merged_toml, in.setup, options);
  core::RequireSameRun(args.resume, resumable->record.header, header);
  return core::ResumeHdf5RecordWriter(args.resume, header, *resumable, 0.0);
}

int CaptiveCommand(const CaptiveArgs& args) {
  CaptiveInputs in;
  try {
    in = ReadCaptiveInputs(args);
  } catch (const core::DeckError& e) {
    return BadInput(e.what());
  } catch (const rig::SetupError& e) {
    return BadInput(e.what());
  } catch (const std::invalid_argument& e) {
    return BadInput(e.what());
  } catch (const std::runtime_error& e) {  // a model file that cannot be read
    return BadInput(e.what());
  }

  const std::string& record = args.resume.empty() ? args.output_h5 : args.resume;
  if (record.empty()) return BadInput("captive: give -o OUT.h5, or --resume REC.h5");
  if (!args.resume.empty() && !args.output_csv.empty()) {
    return BadInput("--csv cannot go with --resume (the export would lack the first part)");
  }
  Progress progress;
  rig::CaptiveOptions options;
  options.url = args.rig;
  options.control = &g_operator;
  options.progress = [&](double t, double tf) { progress(t, tf); };
  options.model = in.model.get();

  // The record exists before the rig is touched (a bad path fails here), and
  // every point reaches the disk as it is written (flush interval 0), so a
  // killed run keeps all of them.
  std::unique_ptr<core::RecordSink> h5;
  std::unique_ptr<core::RecordSink> csv;
  std::unique_ptr<core::BegunSink> begun;
  core::ResumableRecord resumable;
  core::MultiSink sinks;
  try {
    if (args.resume.empty()) {
      h5 = core::MakeHdf5RecordWriter(args.output_h5, 0.0);
      sinks.Add(h5.get());
    } else {
      h5 = ResumeCaptiveRecord(args, in, options, &resumable);
      begun = std::make_unique<core::BegunSink>(h5.get());
      sinks.Add(begun.get());
      options.resume = &resumable.snapshot;
      options.resumed_points = resumable.points;
    }
    if (!args.output_csv.empty()) {
      csv = core::MakeCsvRecordWriter(args.output_csv);
      sinks.Add(csv.get());
    }
  } catch (const core::NothingToResume& e) {
    std::printf("%s\n", e.what());
    return kExitOk;
  } catch (const std::runtime_error& e) {  // ResumeError too
    return BadInput(e.what());
  } catch (const std::invalid_argument& e) {
    return BadInput(e.what());
  }

  std::unique_ptr<rig::RigClient> client;
  std::unique_ptr<rig::VirtualTunnel> tunnel;
  std::string connect_error;
  try {
    const rig::RigUrl url = rig::ParseRigUrl(args.rig);
    if (url.kind == rig::RigUrl::Kind::kSim) {
      tunnel = std::make_unique<rig::VirtualTunnel>(rig::LoadVirtualTunnel(url.config_path));
      client = std::make_unique<rig::RigClient>(
          rig::ConnectInProcess(tunnel.get(), url.timeout_s, args.rig));
    } else {
      client = std::make_unique<rig::RigClient>(rig::ConnectTcp(url.host, url.port, url.timeout_s),
                                                in.token);
    }
  } catch (const rig::SetupError& e) {
    return BadInput(e.what());
  } catch (const rig::TransportError& e) {
    connect_error = e.what();
  }
  if (!client && !args.resume.empty()) {
    // The record stays as it was (resumable): closing the writer clears its
    // SWMR marks without finishing it.
    std::fprintf(stderr, "storesep: rig connection failed; %s is unchanged: %s\n", record.c_str(),
                 connect_error.c_str());
    return kExitAbnormal;
  }
  if (!client) {
    // A rig that cannot be reached is a rig fault: write the record saying so.
    core::RecordHeader header;
    header.title = in.deck.config.title;
    header.deck_text = in.deck.merged_toml;
    header.aero_source = fmt::format("CTS rig at {} (not reached)", args.rig);
    header.aux_tables.push_back(rig::RigTableSpec());
    sinks.Begin(header);
    const core::Termination t{
        core::TerminationKind::kAborted,
        fmt::format("rig connection failed before the run: {}", connect_error), 0.0};
    sinks.Finish(t, {});
    std::fprintf(stderr, "storesep: %s\n", t.reason.c_str());
    if (args.json) {
      const core::Json summary = {
          {"termination", TerminationSummary(t)}, {"points", 0}, {"record", record}};
      std::fputs((core::JsonText(summary) + "\n").c_str(), stdout);
    }
    return kExitAbnormal;
  }

  InstallOperatorSignals();
  rig::CaptiveResult r;
  try {
    r = rig::RunCaptive(in.deck.config, in.deck.merged_toml, in.setup, std::move(client), &sinks,
                        options);
  } catch (const std::invalid_argument& e) {
    return BadInput(e.what());
  }
  const bool normal = core::IsNormalTermination(r.termination.kind);
  if (args.json) {
    std::fputs(CaptiveJson(r, in.setup.loop.prediction.mode, record).c_str(), stdout);
  } else {
    if (in.setup.loop.prediction.mode != rig::PredictionMode::kFixed) {
      std::printf("  prediction %s: %lld hits, %lld misses (%.0f %% of the trajectory's rig points)\n",
                  rig::PredictionModeName(in.setup.loop.prediction.mode),
                  static_cast<long long>(r.prediction_hits),
                  static_cast<long long>(r.prediction_misses), 100.0 * MissShare(r));
    }
    std::printf(
        "%s\n  %zu trajectory points, %lld rig points (%lld moves, %lld repositions), %.1f min of "
        "tunnel "
        "time on %s -> %s\n",
        r.termination.reason.c_str(), r.points, static_cast<long long>(r.rig_points),
        static_cast<long long>(r.moves), static_cast<long long>(r.repositions), r.rig_time_s / 60.0,
        r.rig_name.empty() ? args.rig.c_str() : r.rig_name.c_str(), record.c_str());
  }
  return normal ? kExitOk : kExitAbnormal;
}

int GridCommand(const GridArgs& args) {
  std::vector<rig::GridSchedule> schedules;
  Connection conn;
  try {
    for (const std::string& s : args.schedules) schedules.push_back(rig::LoadGridSchedule(s));
    conn = Connect(args.rig, args.setup, args.token_file);
  } catch (const rig::SetupError& e) {
    return BadInput(e.what());
  } catch (const std::invalid_argument& e) {
    return BadInput(e.what());
  } catch (const rig::TransportError& e) {
    std::fprintf(stderr, "storesep: %s\n", e.what());
    return kExitAbnormal;
  }
  // Every rig point reaches the rig record as it happens (flush interval 0):
  // a killed grid run keeps its points.
  std::string record_path = args.record;
  if (record_path.empty()) {
    std::filesystem::path p(args.output);
    p.replace_extension(".rig.h5");
    record_path = p.string();
  }
  std::unique_ptr<core::RecordSink> record;
  try {
    record = core::MakeHdf5RecordWriter(record_path, 0.0);
  } catch (const std::runtime_error& e) {
    return BadInput(e.what());
  }
  record->Begin(rig::GridRecordHeader(schedules, conn.setup, args.rig));
  InstallOperatorSignals();
  rig::RigSession session(conn.setup, std::move(conn.client), record.get(), 0);
  session.set_operator(&g_operator);
  rig::GridResult r;
  try {
    r = rig::RunGrid(schedules, &session, args.rig);
  } catch (const rig::SetupError& e) {
    record->Finish({core::TerminationKind::kAborted, e.what(), 0.0}, {});
    return BadInput(e.what());
  }
  record->Finish(rig::GridTermination(r), {});
  if (!r.set.points.empty()) {
    try {
      flowfield::ValidateGridSet(&r.set, args.output);
      flowfield::WriteGridSet(r.set, args.output);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "storesep: writing the grid set: %s\n", e.what());
      return kExitAbnormal;
    }
  }
  if (args.json) {
    std::fputs(GridJson(r, args.output, record_path).c_str(), stdout);
  } else {
    std::printf(
        "%s\n  %zu grid points, %lld rig points, %.1f min of tunnel time -> %s (rig "
        "points: %s)\n",
        r.complete ? "grid complete" : r.reason.c_str(), r.set.points.size(),
        static_cast<long long>(r.rig_points), r.rig_time_s / 60.0,
        r.set.points.empty() ? "(nothing written)" : args.output.c_str(), record_path.c_str());
  }
  return r.complete ? kExitOk : kExitAbnormal;
}

}  // namespace storesep::apps
