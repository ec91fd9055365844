// Captive trajectories: the fixed data cycle through core::Simulation, and the
// 1968 coefficient prediction with its own driver. docs/rig.md, "Captive runs".
#include "storesep/rig/captive.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <limits>

#include "storesep/core/model.hpp"
#include "storesep/core/units.hpp"
#include "storesep/core/version.hpp"

namespace storesep::rig {

namespace {

/// Lets the captive runner begin the record before the Simulation exists
/// (the Reset CTS and Set CTS to IP rows go in first); the Simulation's own
/// Begin is then ignored.
class EarlySink final : public core::RecordSink {
 public:
  explicit EarlySink(core::RecordSink* inner) : inner_(inner) {}
  void Begin(const core::RecordHeader& header) override {
    if (begun_) return;
    begun_ = true;
    if (inner_) inner_->Begin(header);
  }
  void Append(const core::TrajectoryPoint& point) override {
    ++points_;
    if (inner_) inner_->Append(point);
  }
  void Finish(const core::Termination& t, const core::StateSnapshot& s) override {
    if (inner_) inner_->Finish(t, s);
  }
  void AppendAux(std::size_t table, const std::vector<double>& row) override {
    if (inner_) inner_->AppendAux(table, row);
  }
  std::size_t points() const { return points_; }

 private:
  core::RecordSink* inner_;
  bool begun_ = false;
  std::size_t points_ = 0;
};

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
  if (p.mode == PredictionMode::kAdaptive) {
    v.emplace_back("prediction_band", fmt::format("{}", fmt::join(p.band, " ")));
    v.emplace_back("prediction_initial_interval_s", fmt::format("{:.17g}", p.initial_interval_s));
    v.emplace_back("prediction_max_interval_s", fmt::format("{:.17g}", p.max_interval_s));
    v.emplace_back("prediction_min_interval_s", fmt::format("{:.17g}", p.min_interval_s));
    v.emplace_back("prediction_hits_to_double", std::to_string(p.hits_to_double));
  }
  return v;
}

/// The core's end checks (Simulation::CheckTermination) for the adaptive
/// driver, which steps the Simulation itself.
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

}  // namespace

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
        fmt::format("rig.prediction.mode must be 'fixed' or 'adaptive' (got '{}')", dp.mode));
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

CaptiveResult RunCaptive(const core::RunConfig& config, const std::string& deck_toml,
                         const RigSetup& installation, std::unique_ptr<RigClient> client,
                         core::RecordSink* sink, const CaptiveOptions& options) {
  const RigSetup setup = ApplyDeckRigChoices(installation, config.rig, "the deck");
  if (setup.loop.noroll >= 1 &&
      config.integration.method != core::IntegratorMethod::kAdamsMoulton) {
    throw std::invalid_argument(fmt::format(
        "NOROLL {} resets the simulated roll at data points (App. L), which the Adams-Moulton "
        "integrator does; integration.method = {} cannot",
        setup.loop.noroll, core::IntegratorMethodName(config.integration.method)));
  }
  const bool adaptive = setup.loop.prediction.mode == PredictionMode::kAdaptive;
  core::RunConfig cfg = config;
  if (adaptive) {
    // The prediction line is evaluated at every evaluation of the equations.
    cfg.integration.sampling = core::Sampling::kContinuous;
    cfg.integration.kint = 1;
    cfg.integration.step = core::StepOption::kNone;
  } else {
    cfg.integration.sampling = core::Sampling::kDataCycle;
  }
  const std::vector<std::string> problems = core::ValidateRunConfig(cfg);
  if (!problems.empty())
    throw std::invalid_argument("invalid run configuration: " + problems.front());

  EarlySink early(sink);
  RigSession session(setup, std::move(client), &early, 0);
  session.set_operator(options.control);
  const core::TrajectoryModel model(cfg);

  core::RecordHeader header;
  header.title = cfg.title;
  header.deck_text = deck_toml;
  header.build_version = core::BuildVersion();
  header.integrator = core::IntegratorSettings(cfg);
  for (auto& kv : RigSettings(setup, options.url)) header.integrator.push_back(kv);
  header.aero_source = fmt::format("CTS rig at {} ({} kinematics, {} data cycle, setup {})",
                                   options.url, KinematicsModeName(setup.loop.kinematics),
                                   adaptive ? "adaptive (1968 prediction)" : "fixed", setup.path);
  header.aux_tables.push_back(RigTableSpec());
  early.Begin(header);

  CaptiveResult result;
  auto finish = [&](const core::Termination& t, const core::StateSnapshot& snap) {
    result.termination = t;
    result.points = early.points();
    Fill(&result, session);
    early.Finish(t, snap);
  };
  auto aborted = [](const std::string& why, double t) {
    return core::Termination{core::TerminationKind::kAborted, why, t};
  };

  // Open loop: connect, Reset CTS, Set CTS to IP (Section 3.1).
  const double t0 = model.t0();
  const core::AeroQuery q0 = model.Query(t0, model.Convert(t0, model.InitialState()));
  try {
    session.Connect();
    session.CheckConditions(cfg.flight.mach, cfg.flight.aircraft_alpha_deg);
    session.SetCarriageAttitude(model.R_BI0());
    session.SetInitialPosition(session.TargetPose(q0));
    session.ResetCts();
    session.SetCtsToIp();
  } catch (const core::SourceFault& fault) {
    finish(aborted(
               fmt::format("{} (before the trajectory started; no trajectory point)", fault.what()),
               t0),
           {});
    return result;
  }

  if (!adaptive) {
    // Fixed data cycle: the core samples the rig at every data point.
    RigAeroSource source(&session, options.url);
    std::unique_ptr<core::Simulation> sim;
    try {
      sim = std::make_unique<core::Simulation>(cfg, source);  // samples the rig at t0
    } catch (const core::SourceFault& fault) {
      finish(aborted(fmt::format("{} (at the first point; no trajectory point)", fault.what()), t0),
             {});
      return result;
    }
    if (options.progress) sim->SetProgress(options.progress);
    const core::RunSummary run = sim->Run(&early, header);
    result.passes = run.passes;
    result.termination = run.termination;
    result.points = early.points();
    result.last = sim->CurrentPoint();
    result.has_last = true;
    Fill(&result, session);
    return result;
  }

  // 1968 coefficient prediction.
  const PredictionConfig& pc = setup.loop.prediction;
  const double dt = cfg.integration.dt_s;
  auto steps_of = [&](double interval) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(interval / dt)));
  };
  const std::int64_t min_steps = steps_of(std::max(pc.min_interval_s, dt));
  const std::int64_t max_steps = std::max(min_steps, steps_of(pc.max_interval_s));
  std::int64_t steps = std::clamp(steps_of(pc.initial_interval_s), min_steps, max_steps);

  PredictedAero predicted(header.aero_source);
  Measurement first;
  try {
    first = session.MeasureAt(q0);
  } catch (const core::SourceFault& fault) {
    finish(aborted(fmt::format("{} (at the first point; no trajectory point)", fault.what()), t0),
           {});
    return result;
  }
  // Good points: (t_j, C_j) and the one before, (t_j-1, C_j-1).
  double t_j = t0, t_jm1 = std::numeric_limits<double>::quiet_NaN();
  core::Coefficients c_j = first.coefficients, c_jm1;
  core::Coefficients slope;  // zero: the first interval holds C_0
  predicted.Set(t_j, c_j, slope);
  auto sim = std::make_unique<core::Simulation>(cfg, predicted);
  core::TrajectoryPoint last_point = sim->CurrentPoint();
  early.Append(last_point);
  if (options.progress) options.progress(sim->t(), cfg.termination.t_final_s);
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  int hits_in_row = 0, misses_in_row = 0;
  core::Termination end;
  for (;;) {
    if (EndReached(*sim, cfg, &end)) break;
    // Integrate the prediction interval, n integration steps of dt (cut at
    // t_final). Time, not passes: the Runge-Kutta start takes half steps.
    const std::int64_t remaining = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(std::llround((cfg.termination.t_final_s - t_j) / dt)));
    const std::int64_t n = std::min(steps, remaining);
    const double t_target = t_j + static_cast<double>(n) * dt;
    const double quarter_tick = 0.25 * sim->integrator().tick_s();
    bool finite = true;
    while (finite && sim->t() < t_target - quarter_tick) finite = sim->Step();
    if (!finite) {
      end = {
          core::TerminationKind::kNonFinite,
          fmt::format(
              "the state became non-finite after t = {:.4f} s; the last finite point is kept", t_j),
          t_j};
      break;
    }
    const double t = sim->t();
    const double interval = t - t_j;
    const core::AeroQuery q = sim->model().Query(t, sim->model().Convert(t, sim->P()));
    Measurement m;
    try {
      m = session.MeasureAt(q, /*defer_row=*/true);
    } catch (const core::SourceFault& fault) {
      end = aborted(
          fmt::format("{} (after t = {:.4f} s; the last good point is kept)", fault.what(), t_j),
          t_j);
      break;
    }
    const core::Coefficients c_pred = predicted.At(t);
    const auto cm = m.coefficients.ToArray(), cp = c_pred.ToArray();
    bool hit = true;
    for (std::size_t k = 0; k < 6; ++k) hit = hit && std::abs(cm[k] - cp[k]) <= pc.band[k];
    const bool forced = !hit && n <= min_steps;  // at the lower bound the point is taken
    m.row.predicted = c_pred;
    if (hit || forced) {
      m.row.accepted = true;
      session.WriteRow(m.row);
      ++result.prediction_hits;
      if (m.roll_override_rad) {
        // NOROLL 1-3 (App. L): the simulated roll set to the model's at the
        // measured point, as the fixed data cycle does inside the integrator.
        core::AeroSample reset;
        reset.roll_override_rad = m.roll_override_rad;
        sim->ApplyCorrection(reset);
      }
      last_point = sim->CurrentPoint();
      early.Append(last_point);
      if (options.progress) options.progress(t, cfg.termination.t_final_s);
      // Eq. 1: the slope of the last interval between measured values; Eq. 2:
      // the line starts at the last measured value.
      slope = (1.0 / interval) * (m.coefficients - c_j);
      t_jm1 = t_j;
      c_jm1 = c_j;
      t_j = t;
      c_j = m.coefficients;
      predicted.Set(t_j, c_j, slope);
      misses_in_row = 0;
      if (++hits_in_row >= pc.hits_to_double) {
        steps = std::min(2 * steps, max_steps);
        hits_in_row = 0;
      }
      sim->Save(&last_good);
    } else {
      m.row.accepted = false;
      m.row.event = RigEvent::kPredictionMiss;
      session.WriteRow(m.row);
      ++result.prediction_misses;
      // The interval is discarded: integrate it again from the last good state
      // with a new line (Eq. 3 after a first miss, Eq. 1 after more) and half
      // the interval.
      if (misses_in_row == 0 && std::isfinite(t_jm1)) {
        slope = (1.0 / (t - t_jm1)) * (m.coefficients - c_jm1);
      } else {
        slope = (1.0 / interval) * (m.coefficients - c_j);
      }
      predicted.Set(t_j, c_j, slope);
      ++misses_in_row;
      hits_in_row = 0;
      steps = std::max(steps / 2, min_steps);
      sim = std::make_unique<core::Simulation>(cfg, predicted, last_good);
    }
  }
  result.passes = static_cast<std::int64_t>(last_point[core::Column::kPass]);
  result.last = last_point;
  result.has_last = true;
  finish(end, last_good);
  return result;
}

}  // namespace storesep::rig
