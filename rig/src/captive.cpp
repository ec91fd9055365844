// Captive trajectories: the fixed data cycle through core::Simulation, and the
// 1968 coefficient prediction with its own driver. docs/rig.md, "Captive runs".
#include "storesep/rig/captive.hpp"

#include "captive_internal.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string_view>
#include <vector>
#include <stdexcept>

#include "storesep/core/model.hpp"
#include "storesep/core/snapshot_codec.hpp"
#include "storesep/core/units.hpp"
#include "storesep/core/version.hpp"

namespace storesep::rig {

namespace {

/// The 1968 straight-line prediction, C(t) = C_j + K (t - t_j) (Eqs. 1-2),
/// as an aero source for continuous sampling.
class PredictedAero final : public core::AeroSource {
 public:
  explicit PredictedAero(std::string describe) : describe_(std::move(describe)) {}
  void Set(double t_j, const core::Coefficients& c_j, const core::Coefficients& slope) {
    t_j_ = t_j;
    c_j_ = c_j;
    slope_ = slope;
  }
  core::Coefficients At(double t) const { return c_j_ + (t - t_j_) * slope_; }
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroSample s;
    s.coefficients = At(q.t_s);
    return s;
  }
  std::string Label() const override { return "rig"; }
  std::string Describe() const override { return describe_; }

 private:
  std::string describe_;
  double t_j_ = 0.0;
  core::Coefficients c_j_, slope_;
};

std::vector<std::pair<std::string, std::string>> RigSettings(const RigSetup& s,
                                                             const std::string& url) {
  const PredictionConfig& p = s.loop.prediction;
  std::vector<std::pair<std::string, std::string>> v = {
      {"rig_url", url},
      {"rig_setup", s.path},
      {"rig_kinematics", KinematicsModeName(s.loop.kinematics)},
      {"rig_prediction", PredictionModeName(p.mode)},
      {"rig_noroll", std::to_string(s.loop.noroll)},
      {"rig_ip_mode", std::to_string(static_cast<int>(s.loop.ip_mode))},
  };
  if (p.mode != PredictionMode::kFixed) {
    v.emplace_back("prediction_band", fmt::format("{}", fmt::join(p.band, " ")));
    v.emplace_back("prediction_initial_interval_s", fmt::format("{:.17g}", p.initial_interval_s));
    v.emplace_back("prediction_max_interval_s", fmt::format("{:.17g}", p.max_interval_s));
    v.emplace_back("prediction_min_interval_s", fmt::format("{:.17g}", p.min_interval_s));
    v.emplace_back("prediction_hits_to_double", std::to_string(p.hits_to_double));
  }
  if (p.mode == PredictionMode::kModel) {
    v.emplace_back("prediction_model_max_interval_s", fmt::format("{:.17g}", p.model_max_interval_s));
    v.emplace_back("prediction_model_straight_moves", p.model_straight_moves ? "true" : "false");
  }
  return v;
}

}  // namespace

namespace internal {

bool EndReached(const core::Simulation& sim, const core::RunConfig& c, core::Termination* out) {
  const double t = sim.t();
  const core::TerminationConfig& tc = c.termination;
  if (tc.max_miss_distance_ft) {
    const double d = sim.model().Convert(t, sim.P()).p_cg_F.norm();
    if (d >= *tc.max_miss_distance_ft) {
      *out = {core::TerminationKind::kMissDistance,
              fmt::format("miss distance {:.3f} ft reached the bound {:.3f} ft at t = {:.4f} s", d,
                          *tc.max_miss_distance_ft, t),
              t};
      return true;
    }
  }
  if (tc.max_attitude_deg) {
    const core::EulerAngles a = core::EulerFromMatrix(sim.model().R_BP(sim.model().Convert(t, sim.P())));
    const double pitch = core::RadToDeg(a.theta), yaw = core::RadToDeg(a.psi);
    if (std::abs(pitch) >= *tc.max_attitude_deg || std::abs(yaw) >= *tc.max_attitude_deg) {
      const bool is_pitch = std::abs(pitch) >= std::abs(yaw);
      *out = {
          core::TerminationKind::kAttitudeBound,
          fmt::format(
              "{} {:+.2f} deg relative to the pylon passed the bound {:.2f} deg at t = {:.4f} s",
              is_pitch ? "pitch" : "yaw", is_pitch ? pitch : yaw, *tc.max_attitude_deg, t),
          t};
      return true;
    }
  }
  if (t >= tc.t_final_s - 0.25 * sim.integrator().tick_s()) {
    *out = {core::TerminationKind::kEndTime, fmt::format("end time {:.4f} s reached", t), t};
    return true;
  }
  return false;
}

void Fill(CaptiveResult* r, const RigSession& s) {
  r->rig_points = s.points();
  r->moves = s.moves();
  r->repositions = s.repositions();
  r->rig_time_s = s.rig_time_s();
  r->rig_name = s.rig_name();
  r->max_roll_error_deg = s.max_roll_error_deg();
}

core::Termination Aborted(const std::string& why, double t_s) {
  return core::Termination{core::TerminationKind::kAborted, why, t_s};
}

core::Termination NonFinite(double t_j_s) {
  return {core::TerminationKind::kNonFinite,
          fmt::format("the state became non-finite after t = {:.4f} s; the last finite point is kept",
                      t_j_s),
          t_j_s};
}

core::AeroQuery QueryNow(const core::Simulation& sim) {
  const double t = sim.t();
  return sim.model().Query(t, sim.model().Convert(t, sim.P()));
}

void AcceptRow(CaptiveRun& run, core::Simulation* sim, Measurement& m) {
  m.row.accepted = true;
  run.session.WriteRow(m.row);
  ++run.result.prediction_hits;
  if (m.roll_override_rad) {
    core::AeroSample reset;
    reset.roll_override_rad = m.roll_override_rad;
    sim->ApplyCorrection(reset);
  }
}

void RejectRow(CaptiveRun& run, Measurement& m) {
  m.row.accepted = false;
  m.row.event = RigEvent::kPredictionMiss;
  run.session.WriteRow(m.row);
  ++run.result.prediction_misses;
}

void CaptiveRun::Finish(const core::Termination& t, const core::StateSnapshot& snapshot) {
  result.termination = t;
  result.points = early.points();
  Fill(&result, session);
  early.Finish(t, snapshot);
}

void CaptiveRun::LeaveUnfinished(const core::Termination& t) {
  result.termination = t;
  result.points = early.points();
  Fill(&result, session);
}

void CaptiveRun::FinishBeforeFirstPoint(const core::SourceFault& fault, double t0_s,
                                        const char* where) {
  Finish(Aborted(fmt::format("{} ({}; no trajectory point)", fault.what(), where), t0_s), {});
}

bool ReturnToLastPoint(CaptiveRun& run, const core::Simulation& sim) {
  try {
    run.session.ReturnToLastPoint(run.session.TargetPose(QueryNow(sim)), sim.t());
  } catch (const core::SourceFault& fault) {
    run.LeaveUnfinished(Aborted(
        fmt::format("{} (while resuming at t = {:.4f} s; the record is as it was)", fault.what(),
                    sim.t()),
        sim.t()));
    return false;
  }
  return true;
}

}  // namespace internal

void CheckDeckAgainstSetup(const core::RunConfig& c, const std::string& deck_name,
                           const RigSetup& s) {
  std::vector<std::string> problems;
  auto same = [&](double deck, double setup, const char* deck_key, const char* setup_key) {
    if (std::abs(deck - setup) > 1e-9 * std::max(1.0, std::abs(deck))) {
      problems.push_back(fmt::format("{} = {} in {} but {} = {} in {}", deck_key, deck, deck_name,
                                     setup_key, setup, s.path));
    }
  };
  same(c.store.ref_area_ft2, s.store.ref_area_ft2, "store.ref_area_ft2",
       "store_reference.ref_area_ft2");
  same(c.store.l1_ft, s.store.l1_ft, "store.l1_ft", "store_reference.l1_ft");
  same(c.store.l2_ft, s.store.l2_ft, "store.l2_ft", "store_reference.l2_ft");
  same(c.store.l3_ft, s.store.l3_ft, "store.l3_ft", "store_reference.l3_ft");
  same(c.store.x_cg_ft, s.store.x_cg_ft, "store.x_cg_ft", "store_reference.x_cg_ft");
  same(c.store.length_ft, s.store.length_ft, "store.length_ft", "store_reference.length_ft");
  if (std::abs(c.flight.aircraft_alpha_deg - s.touch.alpha_deg) > 0.01) {
    problems.push_back(
        fmt::format("flight.aircraft_alpha_deg = {} in {} but the touch point was recorded at "
                    "touch_point.alpha_deg = {} in {}",
                    c.flight.aircraft_alpha_deg, deck_name, s.touch.alpha_deg, s.path));
  }
  if (!c.initial.postlaunch) {
    const core::TrajectoryModel model(c);
    const CtsKinematics kin(s);
    const ModelPose touch = kin.Forward(ToPose(s.touch.rig), {});
    const double err = core::RadToDeg(RotationAngle(model.R_BI0(), touch.R_BR));
    if (err > 1.0) {
      problems.push_back(fmt::format(
          "the carriage attitude of {} (aircraft alpha + incidence) differs by {:.2f} deg from the "
          "store's "
          "attitude at the touch point of {}; the touch point must be recorded at carriage",
          deck_name, err, s.path));
    }
  }
  if (!problems.empty()) {
    std::string all;
    for (const std::string& p : problems) all += (all.empty() ? "" : "\n") + p;
    throw SetupError(all);
  }
}

RigSetup ApplyDeckRigChoices(const RigSetup& setup, const core::RigRunConfig& deck,
                             const std::string& deck_name) {
  RigSetup s = setup;
  LoopConfig& loop = s.loop;
  // The deck validated the values (core::ValidateRunConfig); unknown names
  // cannot reach here from a deck, but can from a RunConfig built in code.
  std::vector<std::string> problems;
  if (const auto mode = KinematicsModeFromName(deck.kinematics)) {
    loop.kinematics = *mode;
  } else if (!deck.kinematics.empty()) {
    problems.push_back(
        fmt::format("rig.kinematics must be 'exact' or 'report' (got '{}')", deck.kinematics));
  }
  if (deck.noroll) loop.noroll = *deck.noroll;
  if (deck.ip_mode) {
    if (*deck.ip_mode >= 1 && *deck.ip_mode <= 4) {
      loop.ip_mode = static_cast<IpMode>(*deck.ip_mode);
    } else {
      problems.push_back(fmt::format("rig.ip_mode must be 1, 2, 3 or 4 (got {})", *deck.ip_mode));
    }
  }
  const core::RigRunConfig::Prediction& dp = deck.prediction;
  PredictionConfig& p = loop.prediction;
  if (const auto mode = PredictionModeFromName(dp.mode)) {
    p.mode = *mode;
  } else if (!dp.mode.empty()) {
    problems.push_back(
        fmt::format("rig.prediction.mode must be 'fixed', 'adaptive' or 'model' (got '{}')", dp.mode));
  }
  if (dp.band) p.band = *dp.band;
  if (dp.initial_interval_s) p.initial_interval_s = *dp.initial_interval_s;
  if (dp.max_interval_s) p.max_interval_s = *dp.max_interval_s;
  if (dp.min_interval_s) p.min_interval_s = *dp.min_interval_s;
  if (dp.hits_to_double) p.hits_to_double = *dp.hits_to_double;
  for (const std::string& problem : ValidateRigSetup(s)) problems.push_back(problem);
  if (!problems.empty()) {
    std::string all;
    for (const std::string& problem : problems) {
      all += fmt::format("{}{}: [rig] over the setup {}: {}", all.empty() ? "" : "\n", deck_name,
                         s.path, problem);
    }
    throw SetupError(all);
  }
  return s;
}

namespace {

using internal::CaptiveRun;

/// The run configuration a driver needs: the 1968 and model predictions are
/// evaluated at every evaluation of the equations (continuous sampling, one
/// integration per pass, no STEP); the fixed cycle samples at data points.
core::RunConfig DriverConfig(const core::RunConfig& config, const RigSetup& setup) {
  if (setup.loop.noroll >= 1 &&
      config.integration.method != core::IntegratorMethod::kAdamsMoulton) {
    throw std::invalid_argument(fmt::format(
        "NOROLL {} resets the simulated roll at data points (App. L), which the Adams-Moulton "
        "integrator does; integration.method = {} cannot",
        setup.loop.noroll, core::IntegratorMethodName(config.integration.method)));
  }
  core::RunConfig cfg = config;
  if (setup.loop.prediction.mode != PredictionMode::kFixed) {
    cfg.integration.sampling = core::Sampling::kContinuous;
    cfg.integration.kint = 1;
    cfg.integration.step = core::StepOption::kNone;
  } else {
    cfg.integration.sampling = core::Sampling::kDataCycle;
  }
  const std::vector<std::string> problems = core::ValidateRunConfig(cfg);
  if (!problems.empty())
    throw std::invalid_argument("invalid run configuration: " + problems.front());
  return cfg;
}

const char* DataCycleName(PredictionMode m) {
  switch (m) {
    case PredictionMode::kFixed: return "fixed";
    case PredictionMode::kAdaptive: return "adaptive (1968 prediction)";
    case PredictionMode::kModel: return "model prediction (fitted model plus bias)";
  }
  return "fixed";
}

core::RecordHeader CaptiveHeader(const core::RunConfig& cfg, const std::string& deck_toml,
                                 const RigSetup& setup, const CaptiveOptions& options) {
  core::RecordHeader header;
  header.title = cfg.title;
  header.deck_text = deck_toml;
  header.build_version = core::BuildVersion();
  header.integrator = core::IntegratorSettings(cfg);
  for (auto& kv : RigSettings(setup, options.url)) header.integrator.push_back(kv);
  const PredictionMode mode = setup.loop.prediction.mode;
  header.aero_source = fmt::format("CTS rig at {} ({} kinematics, {} data cycle, setup {}{})",
                                   options.url, KinematicsModeName(setup.loop.kinematics),
                                   DataCycleName(mode), setup.path,
                                   mode == PredictionMode::kModel && options.model
                                       ? ", model " + options.model->path()
                                       : std::string());
  if (mode == PredictionMode::kModel && options.model)
    header.integrator.emplace_back("prediction_model_file", options.model->path());
  header.aux_tables.push_back(RigTableSpec());
  if (mode == PredictionMode::kModel) header.aux_tables.push_back(internal::ModelBiasTableSpec());
  return header;
}

/// Open loop: connect, Reset CTS, Set CTS to IP (Section 3.1). False (the
/// run finished with the fault) if the rig failed.
bool OpenLoop(CaptiveRun& run, const core::TrajectoryModel& model, const core::AeroQuery& q0) {
  try {
    run.session.Connect();
    run.session.CheckConditions(run.cfg.flight.mach, run.cfg.flight.aircraft_alpha_deg);
    run.session.SetCarriageAttitude(model.R_BI0());
    run.session.SetInitialPosition(run.session.TargetPose(q0));
    run.session.ResetCts();
    run.session.SetCtsToIp();
  } catch (const core::SourceFault& fault) {
    run.FinishBeforeFirstPoint(fault, model.t0(), "before the trajectory started");
    return false;
  }
  return true;
}

/// A resumed run reconnected: the tunnel's conditions checked and the
/// carriage attitude set as at the start, the session's state restored (no
/// Reset CTS or Set CTS to IP: the trajectory is under way). False (the
/// record left unfinished, resumable) if the rig failed.
bool ReopenLoop(CaptiveRun& run, const core::TrajectoryModel& model,
                const core::StateSnapshot& resume) {
  run.session.Restore(resume);
  try {
    run.session.Connect();
    run.session.CheckConditions(run.cfg.flight.mach, run.cfg.flight.aircraft_alpha_deg);
    run.session.SetCarriageAttitude(model.R_BI0());
  } catch (const core::SourceFault& fault) {
    run.LeaveUnfinished(internal::Aborted(
        fmt::format("{} (while resuming; the record is as it was)", fault.what()), model.t0()));
    return false;
  }
  return true;
}

/// Fixed data cycle: the core samples the rig at every data point.
void RunFixedCycle(CaptiveRun& run) {
  RigAeroSource source(&run.session, run.options.url);
  const core::StateSnapshot* resume = run.options.resume;
  std::unique_ptr<core::Simulation> sim;
  try {
    // A fresh run samples the rig at t0; a resumed one has that point's state.
    sim = resume ? std::make_unique<core::Simulation>(run.cfg, source, *resume)
                 : std::make_unique<core::Simulation>(run.cfg, source);
  } catch (const core::SourceFault& fault) {
    run.FinishBeforeFirstPoint(fault, core::TrajectoryModel(run.cfg).t0(), "at the first point");
    return;
  }
  if (resume && !internal::ReturnToLastPoint(run, *sim)) return;
  if (run.options.progress) sim->SetProgress(run.options.progress);
  const core::RunSummary summary = sim->Run(&run.early, run.header, /*record_first=*/!resume);
  run.result.passes = summary.passes;
  run.result.termination = summary.termination;
  run.result.points = run.early.points();
  run.result.last = sim->CurrentPoint();
  run.result.has_last = true;
  internal::Fill(&run.result, run.session);
}

/// Names the prediction's keys in a snapshot lacking them.
constexpr std::string_view kLineOwner = "the 1968 prediction's";

/// The 1968 prediction's state between rig points: the last two good points
/// (Eqs. 1-3) and the interval in integration steps.
struct LineState {
  double t_j = 0.0, t_jm1 = std::numeric_limits<double>::quiet_NaN();
  core::Coefficients c_j, c_jm1, slope;
  std::int64_t steps = 1, min_steps = 1, max_steps = 1;
  int hits_in_row = 0, misses_in_row = 0;
  core::TrajectoryPoint last;  ///< the last recorded (good) point
};

/// Integrates from the last good point to t_j + n dt (cut at t_final); false
/// if the state became non-finite. Time, not passes: the Runge-Kutta start
/// takes half steps.
bool FlyInterval(core::Simulation* sim, const core::RunConfig& cfg, double t_j,
                 std::int64_t steps) {
  const double dt = cfg.integration.dt_s;
  const std::int64_t remaining = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::llround((cfg.termination.t_final_s - t_j) / dt)));
  const double t_target = t_j + static_cast<double>(std::min(steps, remaining)) * dt;
  const double quarter_tick = 0.25 * sim->integrator().tick_s();
  bool finite = true;
  while (finite && sim->t() < t_target - quarter_tick) finite = sim->Step();
  return finite;
}

/// A hit (or a miss at the lower bound): the point is taken, the next line
/// starts there (Eq. 2) with the slope of this interval (Eq. 1).
void AcceptLinePoint(CaptiveRun& run, core::Simulation* sim, Measurement& m, LineState* s,
                     const PredictionConfig& pc) {
  internal::AcceptRow(run, sim, m);
  const double t = sim->t();
  s->last = sim->CurrentPoint();
  s->slope = (1.0 / (t - s->t_j)) * (m.coefficients - s->c_j);
  s->t_jm1 = s->t_j;
  s->c_jm1 = s->c_j;
  s->t_j = t;
  s->c_j = m.coefficients;
  s->misses_in_row = 0;
  if (++s->hits_in_row >= pc.hits_to_double) {
    s->steps = std::min(2 * s->steps, s->max_steps);
    s->hits_in_row = 0;
  }
}

/// A miss: the interval is discarded and integrated again from the last good
/// state with a new line (Eq. 3 after a first miss, Eq. 1 after more) and
/// half the interval.
void RejectLinePoint(CaptiveRun& run, double t, Measurement& m, LineState* s) {
  internal::RejectRow(run, m);
  if (s->misses_in_row == 0 && std::isfinite(s->t_jm1)) {
    s->slope = (1.0 / (t - s->t_jm1)) * (m.coefficients - s->c_jm1);
  } else {
    s->slope = (1.0 / (t - s->t_j)) * (m.coefficients - s->c_j);
  }
  ++s->misses_in_row;
  s->hits_in_row = 0;
  s->steps = std::max(s->steps / 2, s->min_steps);
}

std::vector<double> CoefficientValues(const core::Coefficients& c) {
  const auto a = c.ToArray();
  return {a.begin(), a.end()};
}

core::Coefficients CoefficientsAt(const core::StateSnapshot& snap, const std::string& key) {
  const auto& v = core::SnapshotReals(snap, key, 6, kLineOwner);
  std::array<double, 6> a{};
  std::copy(v.begin(), v.end(), a.begin());
  return core::Coefficients::FromArray(a);
}

/// The prediction's state and counts into a snapshot, beside the
/// Simulation's (everything a resumed run needs to fly the same lines).
void SaveLineState(const LineState& s, const CaptiveResult& r, core::StateSnapshot* snap) {
  snap->reals["line.t_j_s"] = {s.t_j};
  snap->reals["line.t_jm1_s"] = {s.t_jm1};
  snap->reals["line.c_j"] = CoefficientValues(s.c_j);
  snap->reals["line.c_jm1"] = CoefficientValues(s.c_jm1);
  snap->reals["line.slope_per_s"] = CoefficientValues(s.slope);
  snap->reals["line.last_point"] = {s.last.values.begin(), s.last.values.end()};
  snap->integers["line.steps"] = s.steps;
  snap->integers["line.hits_in_row"] = s.hits_in_row;
  snap->integers["line.misses_in_row"] = s.misses_in_row;
  snap->integers["line.hits"] = r.prediction_hits;
  snap->integers["line.misses"] = r.prediction_misses;
}

/// The inverse of SaveLineState; the interval bounds stay the setup's.
void RestoreLineState(const core::StateSnapshot& snap, LineState* s, CaptiveResult* r) {
  s->t_j = core::SnapshotReals(snap, "line.t_j_s", 1, kLineOwner)[0];
  s->t_jm1 = core::SnapshotReals(snap, "line.t_jm1_s", 1, kLineOwner)[0];
  s->c_j = CoefficientsAt(snap, "line.c_j");
  s->c_jm1 = CoefficientsAt(snap, "line.c_jm1");
  s->slope = CoefficientsAt(snap, "line.slope_per_s");
  const auto& last = core::SnapshotReals(snap, "line.last_point", core::kNumColumns, kLineOwner);
  std::copy(last.begin(), last.end(), s->last.values.begin());
  s->steps = core::SnapshotInteger(snap, "line.steps", kLineOwner);
  s->hits_in_row = static_cast<int>(core::SnapshotInteger(snap, "line.hits_in_row", kLineOwner));
  s->misses_in_row =
      static_cast<int>(core::SnapshotInteger(snap, "line.misses_in_row", kLineOwner));
  r->prediction_hits = core::SnapshotInteger(snap, "line.hits", kLineOwner);
  r->prediction_misses = core::SnapshotInteger(snap, "line.misses", kLineOwner);
}

/// The interval bounds and the first interval of the setup, in steps.
LineState InitialLineState(const PredictionConfig& pc, double dt_s) {
  auto steps_of = [&](double interval) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(interval / dt_s)));
  };
  LineState s;
  s.min_steps = steps_of(std::max(pc.min_interval_s, dt_s));
  s.max_steps = std::max(s.min_steps, steps_of(pc.max_interval_s));
  s.steps = std::clamp(steps_of(pc.initial_interval_s), s.min_steps, s.max_steps);
  return s;
}

/// A good point into the record, then its snapshot (the Simulation's at
/// `last_good`, the line's, the session's): a run killed after it resumes
/// here (docs/file-formats.md, "Per-point snapshots").
void RecordLinePoint(CaptiveRun& run, const LineState& s, const core::StateSnapshot& last_good) {
  run.early.Append(s.last);
  core::StateSnapshot snap = last_good;
  SaveLineState(s, run.result, &snap);
  run.early.AppendSnapshot(snap);
  if (run.options.progress) run.options.progress(s.last[core::Column::kT], run.cfg.termination.t_final_s);
}

/// The prediction's loop from the last good point to the end: fly an
/// interval on the line, measure, take the point or fly it again.
void FlyLines(CaptiveRun& run, std::unique_ptr<core::Simulation> sim, PredictedAero& predicted,
              LineState& s, core::StateSnapshot& last_good) {
  const core::RunConfig& cfg = run.cfg;
  const PredictionConfig& pc = run.setup.loop.prediction;
  core::Termination end;
  for (;;) {
    if (internal::EndReached(*sim, cfg, &end)) break;
    if (!FlyInterval(sim.get(), cfg, s.t_j, s.steps)) {
      end = internal::NonFinite(s.t_j);
      break;
    }
    const double t = sim->t();
    const core::AeroQuery q = internal::QueryNow(*sim);
    Measurement m;
    try {
      m = run.session.MeasureAt(q, /*defer_row=*/true);
    } catch (const core::SourceFault& fault) {
      end = internal::Aborted(
          fmt::format("{} (after t = {:.4f} s; the last good point is kept)", fault.what(), s.t_j),
          s.t_j);
      break;
    }
    const core::Coefficients c_pred = predicted.At(t);
    const auto cm = m.coefficients.ToArray(), cp = c_pred.ToArray();
    bool hit = true;
    for (std::size_t k = 0; k < 6; ++k) hit = hit && std::abs(cm[k] - cp[k]) <= pc.band[k];
    m.row.predicted = c_pred;
    if (hit || s.steps <= s.min_steps) {  // at the lower bound the point is taken
      AcceptLinePoint(run, sim.get(), m, &s, pc);
      predicted.Set(s.t_j, s.c_j, s.slope);
      sim->Save(&last_good);
      RecordLinePoint(run, s, last_good);
    } else {
      RejectLinePoint(run, t, m, &s);
      predicted.Set(s.t_j, s.c_j, s.slope);
      sim = std::make_unique<core::Simulation>(cfg, predicted, last_good);
    }
  }
  run.result.last = s.last;
  run.result.passes = static_cast<std::int64_t>(s.last[core::Column::kPass]);
  run.result.has_last = true;
  run.Finish(end, last_good);
}

/// 1968 coefficient prediction (Section 3.3).
void RunLinePrediction(CaptiveRun& run, const core::AeroQuery& q0) {
  LineState s = InitialLineState(run.setup.loop.prediction, run.cfg.integration.dt_s);
  PredictedAero predicted(run.header.aero_source);
  const double t0 = q0.t_s;
  Measurement first;
  try {
    first = run.session.MeasureAt(q0);
  } catch (const core::SourceFault& fault) {
    run.FinishBeforeFirstPoint(fault, t0, "at the first point");
    return;
  }
  s.t_j = t0;
  s.c_j = first.coefficients;  // the slope is zero: the first interval holds C_0
  predicted.Set(s.t_j, s.c_j, s.slope);
  auto sim = std::make_unique<core::Simulation>(run.cfg, predicted);
  s.last = sim->CurrentPoint();
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  RecordLinePoint(run, s, last_good);
  FlyLines(run, std::move(sim), predicted, s, last_good);
}

/// A killed 1968-prediction run from its last good point's snapshot: the
/// line, the Simulation and the counts as they were there, the rig moved
/// back to that point first.
void ResumeLinePrediction(CaptiveRun& run) {
  const core::StateSnapshot& resume = *run.options.resume;
  LineState s = InitialLineState(run.setup.loop.prediction, run.cfg.integration.dt_s);
  RestoreLineState(resume, &s, &run.result);
  PredictedAero predicted(run.header.aero_source);
  predicted.Set(s.t_j, s.c_j, s.slope);
  auto sim = std::make_unique<core::Simulation>(run.cfg, predicted, resume);
  if (!internal::ReturnToLastPoint(run, *sim)) return;
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  FlyLines(run, std::move(sim), predicted, s, last_good);
}

}  // namespace

core::RecordHeader CaptiveRecordHeader(const core::RunConfig& config, const std::string& deck_toml,
                                       const RigSetup& installation,
                                       const CaptiveOptions& options) {
  const RigSetup setup = ApplyDeckRigChoices(installation, config.rig, "the deck");
  return CaptiveHeader(DriverConfig(config, setup), deck_toml, setup, options);
}

CaptiveResult RunCaptive(const core::RunConfig& config, const std::string& deck_toml,
                         const RigSetup& installation, std::unique_ptr<RigClient> client,
                         core::RecordSink* sink, const CaptiveOptions& options) {
  const RigSetup setup = ApplyDeckRigChoices(installation, config.rig, "the deck");
  const PredictionMode mode = setup.loop.prediction.mode;
  if (mode == PredictionMode::kModel) {
    if (!options.model)
      throw std::invalid_argument(
          "rig.prediction.mode = \"model\" needs a model file (--model MODEL.h5 or "
          "rig.prediction.model_file)");
    CheckModelAgainstRun(*options.model, config, setup);
  }
  const core::RunConfig cfg = DriverConfig(config, setup);
  internal::EarlySink early(sink);
  RigSession session(setup, std::move(client), &early, 0);
  session.set_operator(options.control);
  early.set_session(&session);
  early.set_points(options.resumed_points);
  const core::TrajectoryModel model(cfg);
  const core::RecordHeader header = CaptiveHeader(cfg, deck_toml, setup, options);
  early.Begin(header);
  CaptiveResult result;
  CaptiveRun run{cfg, setup, options, header, early, session, result, config.integration.kint};
  const double t0 = model.t0();
  const core::AeroQuery q0 = model.Query(t0, model.Convert(t0, model.InitialState()));
  if (options.resume) {
    if (!ReopenLoop(run, model, *options.resume)) return result;
    switch (mode) {
      case PredictionMode::kFixed: RunFixedCycle(run); break;
      case PredictionMode::kAdaptive: ResumeLinePrediction(run); break;
      case PredictionMode::kModel: internal::ResumeModelPrediction(run); break;
    }
    return result;
  }
  if (!OpenLoop(run, model, q0)) return result;
  switch (mode) {
    case PredictionMode::kFixed: RunFixedCycle(run); break;
    case PredictionMode::kAdaptive: RunLinePrediction(run, q0); break;
    case PredictionMode::kModel: internal::RunModelPrediction(run, q0); break;
  }
  return result;
}

}  // namespace storesep::rig
