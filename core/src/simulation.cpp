#include "storesep/core/simulation.hpp"

#include <cmath>
#include <numbers>

#include <fmt/core.h>

#include "storesep/core/units.hpp"

namespace storesep::core {

namespace {

const char* SamplingName(Sampling s) {
  return s == Sampling::kContinuous ? "continuous" : "data_cycle";
}

const char* StepName(StepOption s) {
  switch (s) {
    case StepOption::kNone: return "none";
    case StepOption::kDoubleBoth: return "double_both";
    case StepOption::kDoubleDataCycle: return "double_data_cycle";
  }
  return "?";
}

}  // namespace

std::vector<std::pair<std::string, std::string>> IntegratorSettings(const RunConfig& c) {
  const IntegrationConfig& i = c.integration;
  std::vector<std::pair<std::string, std::string>> settings = {
      {"method", IntegratorMethodName(i.method)},
      {"dt_s", fmt::format("{:.17g}", i.dt_s)},
      {"kint", std::to_string(i.kint)},
      {"data_cycle_s", fmt::format("{:.17g}", i.dt_s * i.kint)},
      {"sampling", SamplingName(i.sampling)},
      {"step", StepName(i.step)},
      {"zstep_ft", fmt::format("{:.17g}", i.zstep_ft)},
      {"record_every_step", i.record_every_step ? "true" : "false"},
      {"locate_events", i.locate_events ? "true" : "false"},
  };
  if (i.tolerance_ft) settings.emplace_back("tolerance_ft", fmt::format("{:.17g}", *i.tolerance_ft));
  if (i.tolerance_deg) settings.emplace_back("tolerance_deg", fmt::format("{:.17g}", *i.tolerance_deg));
  if (i.chosen) {
    settings.emplace_back("dt_chosen_by", i.chosen->data_cycle_held ? "tolerance (data cycle held)"
                                                                    : "tolerance");
    settings.emplace_back("observed_order", fmt::format("{:.3g}", i.chosen->order));
    settings.emplace_back("predicted_error_ft", fmt::format("{:.3g}", i.chosen->predicted_ft));
    settings.emplace_back("predicted_error_deg", fmt::format("{:.3g}", i.chosen->predicted_deg));
    settings.emplace_back("finest_pilot_dt_s", fmt::format("{:.17g}", i.chosen->finest_pilot_s));
  }
  return settings;
}

Simulation::Simulation(const RunConfig& config, const AeroSource& aero, ModuleOverrides overrides)
    : model_(config, std::move(overrides)), aero_(aero), label_(aero.Label()) {
  flags_ = model_.InitialFlags();
  integrator_ = MakeIntegrator(this, config.integration, model_.t0(), model_.InitialState());
  t_end_s_ = config.termination.t_final_s - 0.25 * integrator_->tick_s();
  has_bounds_ = config.termination.max_miss_distance_ft || config.termination.max_attitude_deg;
  NoteCurrentPoint();
  if (model_.CanLatch(flags_)) model_.Commit(t(), CurrentKinematics(), integrator_->C(), &flags_);
}

Simulation::Simulation(const RunConfig& config, const AeroSource& aero,
                       const StateSnapshot& snapshot, ModuleOverrides overrides)
    : model_(config, std::move(overrides)), aero_(aero), label_(aero.Label()) {
  integrator_ = RestoreIntegrator(this, snapshot);
  t_end_s_ = config.termination.t_final_s - 0.25 * integrator_->tick_s();
  has_bounds_ = config.termination.max_miss_distance_ft || config.termination.max_attitude_deg;
  auto integer = [&](const char* key) {
    const auto it = snapshot.integers.find(key);
    if (it == snapshot.integers.end()) throw std::runtime_error(std::string("snapshot lacks ") + key);
    return it->second;
  };
  flags_.ejector1_cut = integer("flags.ejector1_cut") != 0;
  flags_.ejector2_cut = integer("flags.ejector2_cut") != 0;
  auto optional_time = [&](const char* key) -> std::optional<double> {
    const auto it = snapshot.reals.find(key);
    if (it == snapshot.reals.end() || it->second.empty() || std::isnan(it->second.front())) {
      return std::nullopt;
    }
    return it->second.front();
  };
  flags_.lanyard_pull_s = optional_time("flags.lanyard_pull_s");
  flags_.initial_release_s = optional_time("flags.initial_release_s");
  flags_.release_s = optional_time("flags.release_s");
  flags_.motion = static_cast<MotionOption>(integer("flags.motion"));
  step_done_ = integer("flags.step_done") != 0;
}

void Simulation::Derivative(double t, const StateVector& P, const Coefficients& Cx,
                            StateVector* Pdot) {
  ++summary_.derivative_evaluations;
  current_k_ = nullptr;
  current_pending_ = false;
  if (t == sampled_t_ && P == sampled_P_) {
    derivative_k_ = &sampled_k_;
  } else {
    model_.Convert(t, P, &converted_k_);
    derivative_k_ = &converted_k_;
  }
  model_.Derivative(t, *derivative_k_, Cx, flags_, Pdot);
}

AeroSample Simulation::Sample(double t, const StateVector& P) {
  ++summary_.aero_samples;
  current_k_ = nullptr;
  current_pending_ = false;
  derivative_k_ = nullptr;
  sampled_t_ = t;
  sampled_P_ = P;
  model_.Convert(t, P, &sampled_k_);
  return aero_.Evaluate(model_.Query(t, sampled_k_));
}

bool Simulation::CorrectState(double /*t*/, const AeroSample& sample, StateVector* P,
                              StateVector* const* history, int n) {
  if (!sample.roll_override_rad) return false;
  // P10..P18 hold TOBODY column by column (state.hpp), Eigen's layout.
  Eigen::Map<Mat3> R_BI(P->data() + state::kTobody);
  // Fig. C-2: omega_I = atan2(-TOBODY(3,2), TOBODY(2,2)). TME(nu, eta, omega, 1)
  // = R_x(omega) R_z(eta) R_y(nu), so setting omega_I to the override while
  // keeping nu_I, eta_I is a roll about X_B by the difference.
  const double omega_I = std::atan2(-R_BI(2, 1), R_BI(1, 1));
  const double d_omega =
      std::remainder(*sample.roll_override_rad - omega_I, 2.0 * std::numbers::pi);
  if (d_omega == 0.0) return false;
  const Mat3 R_x = Tme(0.0, 0.0, d_omega, Sequence::kPitchYawRoll);
  const Mat3 corrected = R_x * R_BI;
  R_BI = corrected;
  // d/dt (R_x TOBODY(t)) = R_x dTOBODY/dt: the history of the rolled past,
  // which passes through the corrected state. Kept as it was, the history's
  // TOBODY rows would belong to the unrolled trajectory and the next steps
  // would leave TOBODY non-orthonormal (4e-5 after 1 s in the test case).
  for (int i = 0; i < n; ++i) {
    Eigen::Map<Mat3> dR_BI(history[i]->data() + state::kTobody);
    const Mat3 rolled = R_x * dR_BI;
    dR_BI = rolled;
  }
  return true;
}

bool Simulation::ApplyCorrection(const AeroSample& sample) {
  if (!integrator_->CorrectCurrent(sample)) return false;
  NoteCurrentPoint();
  if (model_.CanLatch(flags_)) model_.Commit(t(), CurrentKinematics(), integrator_->C(), &flags_);
  return true;
}

bool Simulation::EventsUseCoefficients() const {
  // Only the pivot's reaction criterion (App. I) depends on the loads, hence
  // on the coefficients.
  return IsPivot(flags_.motion);
}

void Simulation::Events(double t, const StateVector& P, double* g) {
  const Coefficients C = EventsUseCoefficients() ? Sample(t, P).coefficients : Coefficients{};
  model_.Events(t, P, C, flags_, g);
}

void Simulation::Events(double t, const StateVector& P, const Coefficients& Cx, double* g) {
  model_.Events(t, P, Cx, flags_, g);
}

bool Simulation::EventsAtLastDerivative(double t, const Coefficients& Cx, double* g) {
  if (!derivative_k_) return false;
  model_.Events(t, *derivative_k_, Cx, flags_, g);
  return true;
}

void Simulation::Latch(double t, const StateVector& P, const Coefficients& Cx) {
  model_.Commit(t, P, Cx, &flags_);
}

bool Simulation::Step() {
  if (integrator_->Step() != StepStatus::kOk) return false;
  NoteCurrentPoint();
  if (model_.CanLatch(flags_)) model_.Commit(t(), CurrentKinematics(), integrator_->C(), &flags_);
  if (flags_.initial_release_s) summary_.initial_release_s = *flags_.initial_release_s;
  if (flags_.release_s) summary_.release_s = *flags_.release_s;
  if (std::isnan(summary_.first_extrapolated_t_s) && integrator_->extrapolated()) {
    summary_.first_extrapolated_t_s = t();
  }
  // Fig. 14: double the data cycle (and integration) interval once the
  // lanyard length reaches ZSTEP and the stacks allow it.
  const IntegrationConfig& ic = model_.config().integration;
  if (ic.step != StepOption::kNone && !step_done_ && integrator_->at_data_point()) {
    const bool both = ic.step == StepOption::kDoubleBoth;
    if (model_.LanyardLength(CurrentKinematics()) >= ic.zstep_ft && integrator_->CanDouble(both)) {
      integrator_->Double(both);
      step_done_ = true;
      summary_.step_doubled_at_s = t();
    }
  }
  return true;
}

TrajectoryPoint Simulation::CurrentPoint() const {
  TrajectoryPoint pt;
  model_.FillPoint(t(), P(), integrator_->C(), flags_, &pt);
  pt[Column::kPass] = static_cast<double>(integrator_->pass());
  pt[Column::kDataPoint] = integrator_->at_data_point() ? 1.0 : 0.0;
  pt[Column::kExtrapolated] = integrator_->extrapolated() ? 1.0 : 0.0;
  pt[Column::kDt] = integrator_->dt();
  pt.source = label_;
  return pt;
}

const Kinematics& Simulation::CurrentKinematics() const {
  if (current_pending_) {
    current_pending_ = false;
    if (integrator_->last_derivative_at_current()) current_k_ = derivative_k_;
  }
  if (!current_k_) {
    model_.Convert(t(), P(), &current_converted_k_);
    current_k_ = &current_converted_k_;
  }
  return *current_k_;
}

bool Simulation::CheckTermination(Termination* out) const {
  const TerminationConfig& tc = model_.config().termination;
  const double t = this->t();
  if (tc.max_miss_distance_ft) {
    const double d = CurrentKinematics().p_cg_F.norm();
    if (d >= *tc.max_miss_distance_ft) {
      *out = {TerminationKind::kMissDistance,
              fmt::format("miss distance {:.3f} ft reached the bound {:.3f} ft at t = {:.4f} s", d,
                          *tc.max_miss_distance_ft, t),
              t};
      return true;
    }
  }
  if (tc.max_attitude_deg) {
    const EulerAngles a = EulerFromMatrix(model_.R_BP(CurrentKinematics()));
    const double pitch = RadToDeg(a.theta), yaw = RadToDeg(a.psi);
    if (std::abs(pitch) >= *tc.max_attitude_deg || std::abs(yaw) >= *tc.max_attitude_deg) {
      const bool is_pitch = std::abs(pitch) >= std::abs(yaw);
      *out = {TerminationKind::kAttitudeBound,
              fmt::format("{} {:+.2f} deg relative to the pylon passed the bound {:.2f} deg at t = "
                          "{:.4f} s",
                          is_pitch ? "pitch" : "yaw", is_pitch ? pitch : yaw,
                          *tc.max_attitude_deg, t),
              t};
      return true;
    }
  }
  // Within a quarter tick of t_final: the clock is exact in ticks.
  if (t >= t_end_s_) {
    *out = {TerminationKind::kEndTime, fmt::format("end time {:.4f} s reached", t), t};
    return true;
  }
  return false;
}

RunSummary Simulation::Run(RecordSink* sink, RecordHeader header, bool record_first) {
  if (sink) {
    // Only a sink reads the header: a run without one (a benchmark, a sweep's
    // probe) formats nothing.
    if (header.integrator.empty()) header.integrator = IntegratorSettings(model_.config());
    if (header.aero_source.empty()) header.aero_source = aero_.Describe();
    sink->Begin(header);
  }
  const bool every = model_.config().integration.record_every_step;
  StateSnapshot snapshot;
  auto record = [&] {
    if (!sink) return;
    sink->Append(CurrentPoint());
    snapshot = {};
    Save(&snapshot);
    sink->AppendSnapshot(snapshot);
    ++summary_.points;
    if (progress_) progress_(t(), model_.config().termination.t_final_s);
  };
  if (record_first) record();
  Termination end;
  bool recorded_last = record_first;
  while (!Ended(&end)) {
    bool ok = false;
    try {
      ok = Step();
    } catch (const SourceFault& fault) {
      // The integrator commits nothing before its samples succeed: the state
      // is still the last accepted point.
      end = {TerminationKind::kAborted,
             fmt::format("{} (after t = {:.4f} s; the last good point is kept)", fault.what(), t()),
             t()};
      break;
    }
    if (!ok) {
      end = {TerminationKind::kNonFinite,
             fmt::format("the state became non-finite after t = {:.4f} s; the last finite point "
                         "is kept",
                         t()),
             t()};
      break;
    }
    if (!sink) continue;  // nothing to record
    recorded_last = every || integrator_->at_data_point();
    if (recorded_last) record();
  }
  if (!recorded_last) record();
  summary_.passes = integrator_->pass();
  summary_.termination = end;
  if (sink) {
    snapshot = {};
    Save(&snapshot);
    sink->Finish(end, snapshot);
  }
  return summary_;
}

void Simulation::Save(StateSnapshot* s) const {
  integrator_->Save(s);
  s->integers["flags.ejector1_cut"] = flags_.ejector1_cut ? 1 : 0;
  s->integers["flags.ejector2_cut"] = flags_.ejector2_cut ? 1 : 0;
  // Times as one-element arrays, NaN for "not yet".
  const double nan = std::numeric_limits<double>::quiet_NaN();
  s->reals["flags.lanyard_pull_s"] = {flags_.lanyard_pull_s.value_or(nan)};
  s->reals["flags.initial_release_s"] = {flags_.initial_release_s.value_or(nan)};
  s->reals["flags.release_s"] = {flags_.release_s.value_or(nan)};
  s->integers["flags.motion"] = static_cast<std::int64_t>(flags_.motion);
  s->integers["flags.step_done"] = step_done_ ? 1 : 0;
  s->strings["source_label"] = label_;
}

}  // namespace storesep::core
