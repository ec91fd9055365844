// Mode "model" of the captive loop (issue 17): the fitted model plus the
// readings' bias between rig points. docs/rig.md, "Model prediction".
#include "storesep/rig/model_captive.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <vector>

#include "captive_internal.hpp"

namespace storesep::rig {

void CheckModelAgainstRun(const PredictionModel& model, const core::RunConfig& config,
                          const RigSetup& setup) {
  std::vector<std::string> problems;
  if (std::abs(model.mach() - config.flight.mach) > setup.loop.mach_tolerance) {
    problems.push_back(fmt::format(
        "model file {}: fitted to a grid at Mach {:.3f}, but the deck flies Mach {:.3f} "
        "(flight.mach; tolerance {:.3f})",
        model.path(), model.mach(), config.flight.mach, setup.loop.mach_tolerance));
  }
  if (model.installation().empty()) {
    problems.push_back(fmt::format(
        "model file {}: does not say which installation its grid was measured on "
        "(grid/configuration); fit it again from a storesep grid set",
        model.path()));
  } else if (model.installation() != setup.title) {
    problems.push_back(fmt::format(
        "model file {}: its grid was measured on the installation '{}', but the setup {} is '{}' "
        "(another store or installation)",
        model.path(), model.installation(), setup.path, setup.title));
  }
  if (!problems.empty()) {
    std::string all;
    for (const std::string& p : problems) all += (all.empty() ? "" : "\n") + p;
    throw SetupError(all);
  }
}

namespace internal {

namespace {

/// Decision P1's band is about three standard deviations of the prediction
/// error (1968 Section 3.3: "miss about ten percent of the points"); the next
/// rig point is taken where the predicted sigma times this reaches the band.
constexpr double kBandSigmas = 3.0;

/// The model plus the bias b(t) = b_j + K (t - t_j): the 1968 line (Eqs. 1-2)
/// applied to the bias of the readings instead of the coefficients.
class BiasedModelAero final : public core::AeroSource {
 public:
  BiasedModelAero(const core::AeroSource& model, std::string describe)
      : model_(model), describe_(std::move(describe)) {}
  void Set(double t_j, const core::Coefficients& b_j, const core::Coefficients& slope) {
    t_j_ = t_j, b_j_ = b_j, slope_ = slope;
  }
  core::Coefficients Bias(double t) const { return b_j_ + (t - t_j_) * slope_; }
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroSample s = model_.Evaluate(q);
    s.coefficients = s.coefficients + Bias(q.t_s);
    return s;
  }
  std::string Label() const override { return "model+bias"; }
  std::string Describe() const override { return describe_; }

 private:
  const core::AeroSource& model_;
  std::string describe_;
  double t_j_ = 0.0;
  core::Coefficients b_j_, slope_;
};

/// The bias estimate between rig points: the last good reading (t_j, q_j,
/// b_j) and the one before, the slope and the interval it was measured over.
struct BiasState {
  double t_j = 0.0, t_jm1 = std::numeric_limits<double>::quiet_NaN();
  core::AeroQuery q_j;
  core::Coefficients b_j, b_jm1, slope;
  double slope_interval_s = 0.0;  ///< 0: no slope yet (the first interval holds b_0)
  std::int64_t cap_steps = 1;     ///< the longest interval now, steps (halved by a miss)
  int misses_in_row = 0;
  core::TrajectoryPoint last;  ///< the last recorded (good) point
};

/// 1-sigma of (reading - prediction) at `q`, per coefficient: the new
/// reading's scatter and the bias's (one reading), the slope's (two readings,
/// extrapolated over t - t_j), and the model's error change since q_j.
core::Coefficients PredictionSigma(const PredictionModel& model, const BiasState& s,
                                   const core::AeroQuery& q) {
  const auto r = model.ReadingSigma().ToArray();
  const auto ch = model.ErrorChangeSigma(s.q_j, q).ToArray();
  const double lever = s.slope_interval_s > 0.0 ? (q.t_s - s.t_j) / s.slope_interval_s : 0.0;
  std::array<double, 6> out{};
  for (std::size_t k = 0; k < 6; ++k)
    out[k] = std::sqrt(2.0 * r[k] * r[k] * (1.0 + lever * lever) + ch[k] * ch[k]);
  return core::Coefficients::FromArray(out);
}

bool LeavesBand(const core::Coefficients& sigma, const PredictionConfig& pc) {
  const auto a = sigma.ToArray();
  for (std::size_t k = 0; k < 6; ++k)
    if (kBandSigmas * a[k] > pc.band[k]) return true;
  return false;
}

/// A trajectory point and its /model_bias row, held until the interval is accepted.
struct Pending {
  core::TrajectoryPoint point;
  std::vector<double> bias_row;
};

std::vector<double> BiasRow(double t_s, int source, const core::Coefficients& bias,
                            const core::Coefficients& sigma) {
  std::vector<double> row = {t_s, static_cast<double>(source)};
  for (double v : bias.ToArray()) row.push_back(v);
  for (double v : sigma.ToArray()) row.push_back(v);
  return row;
}

/// /model_bias's `source` column.
constexpr int kSourceRig = 1;    ///< a rig reading
constexpr int kSourceModel = 2;  ///< the model plus the bias in force

/// Flies from the last good point until the bias's uncertainty would leave
/// the band, the interval cap or t_final; every `record_every` steps a
/// model point is held in `pending`. False if the state became non-finite.
bool FlyUntilUncertain(CaptiveRun& run, core::Simulation* sim, const BiasedModelAero& aero,
                       const BiasState& s, int record_every, std::vector<Pending>* pending) {
  const core::RunConfig& cfg = run.cfg;
  const PredictionConfig& pc = run.setup.loop.prediction;
  const double dt = cfg.integration.dt_s;
  const double quarter_tick = 0.25 * sim->integrator().tick_s();
  for (std::int64_t n = 1;; ++n) {
    const double t_target = s.t_j + static_cast<double>(n) * dt;
    while (sim->t() < t_target - quarter_tick)
      if (!sim->Step()) return false;
    const double t = sim->t();
    if (n >= s.cap_steps || t >= cfg.termination.t_final_s - quarter_tick) return true;
    const core::AeroQuery q = QueryNow(*sim);
    const core::Coefficients sigma = PredictionSigma(*run.options.model, s, q);
    if (LeavesBand(sigma, pc)) return true;
    if (n % record_every == 0) {
      Pending p{sim->CurrentPoint(), BiasRow(t, kSourceModel, aero.Bias(t), sigma)};
      pending->push_back(std::move(p));
    }
  }
}

/// A reading within the band (or at the shortest interval): the held model
/// points and the rig point are recorded, the bias restarts from the reading
/// (Eq. 2) with the slope of this interval (Eq. 1).
void AcceptReading(CaptiveRun& run, core::Simulation* sim, Measurement& m, BiasState* s,
                   const core::Coefficients& bias_read, const core::AeroQuery& q,
                   std::vector<Pending>* pending, std::int64_t max_steps) {
  AcceptRow(run, sim, m);
  for (const Pending& p : *pending) {
    run.early.Append(p.point);
    run.early.AppendAux(1, p.bias_row);
  }
  pending->clear();
  const double t = sim->t();
  s->last = sim->CurrentPoint();
  s->last.source = "rig";
  run.early.Append(s->last);
  run.early.AppendAux(1, BiasRow(t, kSourceRig, bias_read, run.options.model->ReadingSigma()));
  if (run.options.progress) run.options.progress(t, run.cfg.termination.t_final_s);
  s->slope = (1.0 / (t - s->t_j)) * (bias_read - s->b_j);
  s->slope_interval_s = t - s->t_j;
  s->t_jm1 = s->t_j, s->b_jm1 = s->b_j;
  s->t_j = t, s->q_j = q, s->b_j = bias_read;
  s->misses_in_row = 0;
  s->cap_steps = max_steps;
}

/// A miss (1968 Section 3.3): the interval is discarded and flown again
/// from the last good point with the bias line through the missed reading
/// (Eq. 3 after a first miss, Eq. 1 after more) and at most half the interval.
void RejectReading(CaptiveRun& run, Measurement& m, BiasState* s,
                   const core::Coefficients& bias_read, double t, std::int64_t flown_steps) {
  RejectRow(run, m);
  if (s->misses_in_row == 0 && std::isfinite(s->t_jm1)) {
    s->slope = (1.0 / (t - s->t_jm1)) * (bias_read - s->b_jm1);
    s->slope_interval_s = t - s->t_jm1;
  } else {
    s->slope = (1.0 / (t - s->t_j)) * (bias_read - s->b_j);
    s->slope_interval_s = t - s->t_j;
  }
  ++s->misses_in_row;
  s->cap_steps = std::max<std::int64_t>(flown_steps / 2, 1);
}

}  // namespace

core::AuxTableSpec ModelBiasTableSpec() {
  core::AuxTableSpec spec;
  spec.name = "model_bias";
  spec.description =
      "model prediction (issue 17): per trajectory point its source (1 rig reading, 2 fitted model "
      "plus bias) and the bias in force (reading minus model) with its 1-sigma";
  spec.columns.push_back({"t_s", "s", "trajectory time"});
  spec.columns.push_back({"source", "1", "1 rig reading, 2 model plus bias"});
  for (const char* c : core::kCoefficientNames)
    spec.columns.push_back({fmt::format("bias_{}", c), "1", "bias in force, reading minus model"});
  for (const char* c : core::kCoefficientNames)
    spec.columns.push_back({fmt::format("bias_sigma_{}", c), "1", "1-sigma of the bias"});
  return spec;
}

void RunModelPrediction(CaptiveRun& run, const core::AeroQuery& q0) {
  const core::RunConfig& cfg = run.cfg;
  const PredictionModel& model = *run.options.model;
  const PredictionConfig& pc = run.setup.loop.prediction;
  const double dt = cfg.integration.dt_s;
  auto steps_of = [&](double interval) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(interval / dt)));
  };
  const std::int64_t max_steps = steps_of(pc.model_max_interval_s);
  // Model points are recorded at the deck's data cycle (K_int steps).
  const int record_every = std::max(1, run.data_cycle_steps);
  Measurement first;
  try {
    first = run.session.MeasureAt(q0);
  } catch (const core::SourceFault& fault) {
    run.FinishBeforeFirstPoint(fault, q0.t_s, "at the first point");
    return;
  }
  BiasState s;
  s.t_j = q0.t_s, s.q_j = q0;
  s.b_j = first.coefficients - model.aero().Evaluate(q0).coefficients;
  s.cap_steps = std::min(max_steps, steps_of(pc.initial_interval_s));  // no slope yet
  BiasedModelAero aero(model.aero(), run.header.aero_source);
  aero.Set(s.t_j, s.b_j, s.slope);
  auto sim = std::make_unique<core::Simulation>(cfg, aero);
  s.last = sim->CurrentPoint();
  s.last.source = "rig";
  run.early.Append(s.last);
  run.early.AppendAux(1, BiasRow(s.t_j, kSourceRig, s.b_j, model.ReadingSigma()));
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  std::vector<Pending> pending;
  core::Termination end;
  for (;;) {
    if (EndReached(*sim, cfg, &end)) break;
    if (!FlyUntilUncertain(run, sim.get(), aero, s, record_every, &pending)) {
      end = NonFinite(s.t_j);
      break;
    }
    const double t = sim->t();
    const std::int64_t flown = std::llround((t - s.t_j) / dt);
    const core::AeroQuery q = QueryNow(*sim);
    Measurement m;
    try {
      m = run.session.MeasureAt(q, /*defer_row=*/true);
    } catch (const core::SourceFault& fault) {
      end = Aborted(
          fmt::format("{} (after t = {:.4f} s; the last good point is kept)", fault.what(), s.t_j),
          s.t_j);
      break;
    }
    const core::Coefficients c_model = model.aero().Evaluate(q).coefficients;
    const core::Coefficients c_pred = c_model + aero.Bias(t);
    const core::Coefficients bias_read = m.coefficients - c_model;
    const auto cm = m.coefficients.ToArray(), cp = c_pred.ToArray();
    bool hit = true;
    for (std::size_t k = 0; k < 6; ++k) hit = hit && std::abs(cm[k] - cp[k]) <= pc.band[k];
    m.row.predicted = c_pred;
    if (hit || flown <= 1) {  // at the integration step the point is taken (1968)
      AcceptReading(run, sim.get(), m, &s, bias_read, q, &pending, max_steps);
      aero.Set(s.t_j, s.b_j, s.slope);
      sim->Save(&last_good);
    } else {
      RejectReading(run, m, &s, bias_read, t, flown);
      pending.clear();
      aero.Set(s.t_j, s.b_j, s.slope);
      sim = std::make_unique<core::Simulation>(cfg, aero, last_good);
    }
  }
  run.result.last = s.last;
  run.result.passes = static_cast<std::int64_t>(s.last[core::Column::kPass]);
  run.result.has_last = true;
  // The record's termination says what the run cost (issue 17).
  const RigSession& session = run.session;
  const std::int64_t trajectory_points = run.result.prediction_hits + run.result.prediction_misses;
  end.reason += fmt::format(
      "; {} rig points ({} on the trajectory, {} misses: {:.0f} %), {} moves, {:.2f} tunnel "
      "minutes",
      session.points(), trajectory_points + 1, run.result.prediction_misses,
      trajectory_points > 0 ? 100.0 * static_cast<double>(run.result.prediction_misses) /
                                  static_cast<double>(trajectory_points)
                            : 0.0,
      session.moves(), session.rig_time_s() / 60.0);
  run.Finish(end, last_good);
}

}  // namespace internal
}  // namespace storesep::rig
