// Mode "model" of the captive loop (issue 17): the fitted model plus the
// readings' bias between rig points. docs/rig.md, "Model prediction".
#include "storesep/rig/model_captive.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <initializer_list>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "captive_internal.hpp"
#include "storesep/core/snapshot_codec.hpp"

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

/// Grid spacings beyond the grid's pose box from which the model is taken
/// to extrapolate (PredictionModel::GridExcursion): a store within one
/// spacing of the box is as near the data as a point between two stations.
constexpr double kOutsideGrid = 1.0;

/// Readings the bias line is fitted to: the last good ones (1968 Section
/// 3.3 fits its line through two; more average the scatter down).
constexpr std::size_t kBiasWindow = 4;

/// The bias line b(t) = a + c (t - t_j), per coefficient, with its
/// covariance (coefficient units; c per s).
struct BiasLine {
  double t_j = 0.0;
  std::array<double, 6> a{}, c{};
  std::array<double, 6> var_a{}, cov_ac{}, var_c{};
  core::Coefficients At(double t) const {
    std::array<double, 6> out{};
    for (std::size_t k = 0; k < 6; ++k) out[k] = a[k] + c[k] * (t - t_j);
    return core::Coefficients::FromArray(out);
  }
  /// Variance of the line at t, coefficient k.
  double Variance(std::size_t k, double t) const {
    const double d = t - t_j;
    return var_a[k] + 2.0 * d * cov_ac[k] + d * d * var_c[k];
  }
};

/// The model plus the bias line in force between rig points.
class BiasedModelAero final : public core::AeroSource {
 public:
  BiasedModelAero(const core::AeroSource& model, std::string describe)
      : model_(model), describe_(std::move(describe)) {}
  void Set(const BiasLine& line) { line_ = line; }
  core::Coefficients Bias(double t) const { return line_.At(t); }
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroSample s = model_.Evaluate(q);
    s.coefficients = s.coefficients + line_.At(q.t_s);
    return s;
  }
  std::string Label() const override { return "model+bias"; }
  std::string Describe() const override { return describe_; }

 private:
  const core::AeroSource& model_;
  std::string describe_;
  BiasLine line_;
};

/// One bias reading: reading minus model at the store state q.
struct BiasReading {
  core::AeroQuery q;
  core::Coefficients bias;
};

/// The bias estimate between rig points: a weighted least-squares line over
/// the last kBiasWindow readings (1968 Section 3.3's Eqs. 1-2 use the last
/// two; Eq. 3 after a miss puts the missed reading in), each weighted by
/// 1 / (scatter^2 + the model's error change from its pose to the last
/// one's), so a reading whose pose the model's error has moved away from
/// counts less. Why not the two-point line: its slope extrapolates the
/// readings' scatter (1-sigma sqrt(2) s at one interval's lever), which on
/// the sample installation made the intervals grow by ~1.3x only and put a
/// reading's C_l scatter into 0.43 deg of roll at 1 s; why not a constant
/// (measured: 11 points, 1.4 deg of roll): near carriage the model's error
/// changes faster than its fit's error estimate says, and only a line
/// follows it (docs/rig.md, "Model prediction").
struct BiasState {
  double t_j = 0.0;
  core::AeroQuery q_j;                ///< the store at the last good reading
  std::vector<BiasReading> readings;  ///< the window, oldest first; the last good one last
  BiasLine line;
  std::int64_t cap_steps = 1;  ///< the longest interval now, steps (halved by a miss)
  core::TrajectoryPoint last;  ///< the last recorded (good) point
  core::Coefficients Sigma() const {
    std::array<double, 6> out{};
    for (std::size_t k = 0; k < 6; ++k) out[k] = std::sqrt(line.Variance(k, t_j));
    return core::Coefficients::FromArray(out);
  }
};

/// The weighted least-squares line through `readings` about t_j: the normal
/// equations per coefficient, their inverse the covariance. One reading (or
/// readings at one time) gives a constant.
BiasLine FitBiasLine(const PredictionModel& model, const std::vector<BiasReading>& readings,
                     double t_j, const core::AeroQuery& q_ref) {
  BiasLine line;
  line.t_j = t_j;
  const auto r = model.ReadingSigma().ToArray();
  for (std::size_t k = 0; k < 6; ++k) {
    double sw = 0.0, swt = 0.0, swtt = 0.0, swy = 0.0, swty = 0.0;
    for (const BiasReading& b : readings) {
      const double ch = model.ErrorChangeSigma(b.q, q_ref).ToArray()[k];
      const double w = 1.0 / (r[k] * r[k] + ch * ch);
      const double d = b.q.t_s - t_j, y = b.bias.ToArray()[k];
      sw += w, swt += w * d, swtt += w * d * d, swy += w * y, swty += w * d * y;
    }
    const double det = sw * swtt - swt * swt;
    if (det > 1e-12 * sw * swtt && readings.size() > 1) {
      line.a[k] = (swtt * swy - swt * swty) / det;
      line.c[k] = (sw * swty - swt * swy) / det;
      line.var_a[k] = swtt / det, line.cov_ac[k] = -swt / det, line.var_c[k] = sw / det;
    } else {
      line.a[k] = swy / sw, line.var_a[k] = 1.0 / sw;
    }
  }
  return line;
}

/// 1-sigma of (reading - prediction) at `q`, per coefficient: the new
/// reading's scatter, the line's at t, and the model's error change since q_j.
core::Coefficients PredictionSigma(const PredictionModel& model, const BiasState& s,
                                   const core::AeroQuery& q) {
  const auto r = model.ReadingSigma().ToArray();
  const auto ch = model.ErrorChangeSigma(s.q_j, q).ToArray();
  std::array<double, 6> out{};
  for (std::size_t k = 0; k < 6; ++k)
    out[k] = std::sqrt(r[k] * r[k] + s.line.Variance(k, q.t_s) + ch[k] * ch[k]);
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
    // Beyond its grid's data the model extrapolates and its error estimate
    // bounds nothing: the rig measures at the data cycle, as the fixed cycle.
    if (n >= record_every && run.options.model->GridExcursion(q) > kOutsideGrid) return true;
    const core::Coefficients sigma = PredictionSigma(*run.options.model, s, q);
    if (LeavesBand(sigma, pc)) return true;
    if (n % record_every == 0) {
      Pending p{sim->CurrentPoint(), BiasRow(t, kSourceModel, aero.Bias(t), sigma)};
      pending->push_back(std::move(p));
    }
  }
}

/// A reading within the band (or at the shortest interval): the held model
/// points and the rig point are recorded, the bias estimate takes the
/// reading.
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
  s->readings.push_back({q, bias_read});
  if (s->readings.size() > kBiasWindow) s->readings.erase(s->readings.begin());
  s->line = FitBiasLine(*run.options.model, s->readings, t, q);
  s->t_j = t, s->q_j = q;
  s->last = sim->CurrentPoint();
  s->last.source = "rig";
  run.early.Append(s->last);
  run.early.AppendAux(1, BiasRow(t, kSourceRig, s->line.At(t), s->Sigma()));
  if (run.options.progress) run.options.progress(t, run.cfg.termination.t_final_s);
  s->cap_steps = max_steps;
}

/// A miss (1968 Section 3.3): the interval is discarded and flown again
/// from the last good point with the line fitted through the missed reading
/// too (Eq. 3's line through it) and at most half the interval. The missed
/// reading stays out of the window: the good point flown next replaces it.
void RejectReading(CaptiveRun& run, Measurement& m, BiasState* s,
                   const core::Coefficients& bias_read, const core::AeroQuery& q,
                   std::int64_t flown_steps) {
  RejectRow(run, m);
  std::vector<BiasReading> with_miss = s->readings;
  with_miss.push_back({q, bias_read});
  if (with_miss.size() > kBiasWindow) with_miss.erase(with_miss.begin());
  s->line = FitBiasLine(*run.options.model, with_miss, s->t_j, s->q_j);
  s->cap_steps = std::max<std::int64_t>(flown_steps / 2, 1);
}

core::Termination StopAtLastGood(const core::SourceFault& fault, double t_j) {
  return Aborted(
      fmt::format("{} (after t = {:.4f} s; the last good point is kept)", fault.what(), t_j), t_j);
}

/// Names the model prediction's keys in a snapshot lacking them.
constexpr std::string_view kBiasOwner = "the model prediction's";

/// An AeroQuery's fields as one array (scalars, then the vectors and
/// matrices column-major), for the snapshot: the bias window's poses weight
/// the line fitted after a resume exactly as they did before the kill.
constexpr std::size_t kQueryValues = 7 + 4 * 3 + 3 * 9;

std::vector<double> QueryValues(const core::AeroQuery& q) {
  std::vector<double> v = {q.t_s, q.mach, q.q_psf, q.U_R_fps, q.alpha_rad, q.beta_rad, q.U_A_fps};
  for (const core::Vec3* x : {&q.w_B_radps, &q.p_cg_P_ft, &q.p_cg_F_ft, &q.v_cg_I_fps})
    v.insert(v.end(), x->data(), x->data() + 3);
  for (const core::Mat3* m : {&q.R_BP, &q.R_BF, &q.R_BI}) v.insert(v.end(), m->data(), m->data() + 9);
  return v;
}

core::AeroQuery QueryFrom(const double* v) {
  core::AeroQuery q;
  for (double* x : {&q.t_s, &q.mach, &q.q_psf, &q.U_R_fps, &q.alpha_rad, &q.beta_rad, &q.U_A_fps})
    *x = *v++;
  for (core::Vec3* x : {&q.w_B_radps, &q.p_cg_P_ft, &q.p_cg_F_ft, &q.v_cg_I_fps}) {
    std::copy(v, v + 3, x->data());
    v += 3;
  }
  for (core::Mat3* m : {&q.R_BP, &q.R_BF, &q.R_BI}) {
    std::copy(v, v + 9, m->data());
    v += 9;
  }
  return q;
}

std::vector<double> Concatenated(std::initializer_list<const std::array<double, 6>*> parts) {
  std::vector<double> v;
  for (const auto* p : parts) v.insert(v.end(), p->begin(), p->end());
  return v;
}

/// The estimator's state at a good rig point and the counts into a
/// snapshot, beside the Simulation's (the window of readings with their
/// poses, the line in force, the interval cap, the last point).
void SaveBiasState(const BiasState& s, const CaptiveResult& r, core::StateSnapshot* snap) {
  snap->reals["bias.t_j_s"] = {s.t_j};
  snap->reals["bias.q_j"] = QueryValues(s.q_j);
  std::vector<double> queries, biases;
  for (const BiasReading& b : s.readings) {
    const std::vector<double> q = QueryValues(b.q);
    queries.insert(queries.end(), q.begin(), q.end());
    const auto c = b.bias.ToArray();
    biases.insert(biases.end(), c.begin(), c.end());
  }
  snap->reals["bias.reading_queries"] = std::move(queries);
  snap->reals["bias.readings"] = std::move(biases);
  const BiasLine& l = s.line;
  snap->reals["bias.line_t_j_s"] = {l.t_j};
  snap->reals["bias.line"] = Concatenated({&l.a, &l.c, &l.var_a, &l.cov_ac, &l.var_c});
  snap->reals["bias.last_point"] = {s.last.values.begin(), s.last.values.end()};
  snap->integers["bias.cap_steps"] = s.cap_steps;
  snap->integers["bias.hits"] = r.prediction_hits;
  snap->integers["bias.misses"] = r.prediction_misses;
}

/// The inverse of SaveBiasState.
void RestoreBiasState(const core::StateSnapshot& snap, BiasState* s, CaptiveResult* r) {
  s->t_j = core::SnapshotReals(snap, "bias.t_j_s", 1, kBiasOwner)[0];
  s->q_j = QueryFrom(core::SnapshotReals(snap, "bias.q_j", kQueryValues, kBiasOwner).data());
  const auto& queries = core::SnapshotReals(snap, "bias.reading_queries", 0, kBiasOwner);
  const auto& biases = core::SnapshotReals(snap, "bias.readings", 0, kBiasOwner);
  const std::size_t n = biases.size() / 6;
  if (n == 0 || n > kBiasWindow || biases.size() != 6 * n || queries.size() != kQueryValues * n)
    throw std::runtime_error(fmt::format(
        "snapshot's bias.readings and bias.reading_queries hold {} and {} values: not 1 to {} "
        "readings of the model prediction's",
        biases.size(), queries.size(), kBiasWindow));
  s->readings.clear();
  for (std::size_t i = 0; i < n; ++i) {
    std::array<double, 6> c{};
    std::copy_n(biases.begin() + static_cast<std::ptrdiff_t>(6 * i), 6, c.begin());
    s->readings.push_back(
        {QueryFrom(queries.data() + kQueryValues * i), core::Coefficients::FromArray(c)});
  }
  BiasLine& l = s->line;
  l.t_j = core::SnapshotReals(snap, "bias.line_t_j_s", 1, kBiasOwner)[0];
  const auto& line = core::SnapshotReals(snap, "bias.line", 30, kBiasOwner);
  auto it = line.begin();
  for (std::array<double, 6>* part : {&l.a, &l.c, &l.var_a, &l.cov_ac, &l.var_c}) {
    std::copy_n(it, 6, part->begin());
    it += 6;
  }
  const auto& last = core::SnapshotReals(snap, "bias.last_point", core::kNumColumns, kBiasOwner);
  std::copy(last.begin(), last.end(), s->last.values.begin());
  s->last.source = "rig";
  s->cap_steps = core::SnapshotInteger(snap, "bias.cap_steps", kBiasOwner);
  r->prediction_hits = core::SnapshotInteger(snap, "bias.hits", kBiasOwner);
  r->prediction_misses = core::SnapshotInteger(snap, "bias.misses", kBiasOwner);
}

/// After a good rig point is in the record: its snapshot (the Simulation's
/// at `last_good`, the estimator's, the session's), from which a run killed
/// later resumes (docs/file-formats.md, "Per-point snapshots").
void RecordRigPointSnapshot(CaptiveRun& run, const BiasState& s,
                            const core::StateSnapshot& last_good) {
  core::StateSnapshot snap = last_good;
  SaveBiasState(s, run.result, &snap);
  run.early.AppendSnapshot(snap);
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

namespace {

/// The intervals of the setup in integration steps: the longest, the first,
/// and the data cycle at which model points are recorded (K_int steps).
struct ModelIntervals {
  std::int64_t max_steps = 1;
  std::int64_t initial_steps = 1;
  int record_every = 1;
};

ModelIntervals IntervalsOf(const CaptiveRun& run) {
  const PredictionConfig& pc = run.setup.loop.prediction;
  const double dt = run.cfg.integration.dt_s;
  auto steps_of = [&](double interval) {
    return std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(interval / dt)));
  };
  ModelIntervals iv;
  iv.max_steps = steps_of(pc.model_max_interval_s);
  iv.initial_steps = std::min(iv.max_steps, steps_of(pc.initial_interval_s));
  iv.record_every = std::max(1, run.data_cycle_steps);
  return iv;
}

/// The record's termination says what the run cost (issue 17).
void FinishModelRun(CaptiveRun& run, const BiasState& s, core::Termination end,
                    const core::StateSnapshot& last_good) {
  run.result.last = s.last;
  run.result.passes = static_cast<std::int64_t>(s.last[core::Column::kPass]);
  run.result.has_last = true;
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

/// The loop from the last good rig point to the end: fly on the model plus
/// the bias until its uncertainty leaves the band, measure, take the reading
/// (and its snapshot) or fly the interval again.
void FlyModel(CaptiveRun& run, BiasState& s, BiasedModelAero& aero,
              std::unique_ptr<core::Simulation> sim, core::StateSnapshot& last_good) {
  const core::RunConfig& cfg = run.cfg;
  const PredictionModel& model = *run.options.model;
  const PredictionConfig& pc = run.setup.loop.prediction;
  const double dt = cfg.integration.dt_s;
  const ModelIntervals iv = IntervalsOf(run);
  std::vector<Pending> pending;
  core::Termination end;
  for (;;) {
    if (EndReached(*sim, cfg, &end)) break;
    if (!FlyUntilUncertain(run, sim.get(), aero, s, iv.record_every, &pending)) {
      end = NonFinite(s.t_j);
      break;
    }
    const double t = sim->t();
    const std::int64_t flown = std::llround((t - s.t_j) / dt);
    const core::AeroQuery q = QueryNow(*sim);
    Measurement m;
    try {
      m = run.session.MeasureAt(q, /*defer_row=*/true);
    } catch (const PoseLimitStop& limit) {
      // The fixed cycle stops at the first data point beyond a limit; so
      // does this loop: it measures nearer, halving the interval down to
      // the data cycle, and stops there.
      if (flown > iv.record_every) {
        s.cap_steps = std::max<std::int64_t>(flown / 2, iv.record_every);
        pending.clear();
        sim = std::make_unique<core::Simulation>(cfg, aero, last_good);
        continue;
      }
      end = StopAtLastGood(limit, s.t_j);
      break;
    } catch (const core::SourceFault& fault) {
      end = StopAtLastGood(fault, s.t_j);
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
      AcceptReading(run, sim.get(), m, &s, bias_read, q, &pending, iv.max_steps);
      aero.Set(s.line);
      sim->Save(&last_good);
      RecordRigPointSnapshot(run, s, last_good);
    } else {
      RejectReading(run, m, &s, bias_read, q, flown);
      pending.clear();
      aero.Set(s.line);
      sim = std::make_unique<core::Simulation>(cfg, aero, last_good);
    }
  }
  FinishModelRun(run, s, end, last_good);
}

}  // namespace

void RunModelPrediction(CaptiveRun& run, const core::AeroQuery& q0) {
  const PredictionModel& model = *run.options.model;
  Measurement first;
  try {
    first = run.session.MeasureAt(q0);
  } catch (const core::SourceFault& fault) {
    run.FinishBeforeFirstPoint(fault, q0.t_s, "at the first point");
    return;
  }
  BiasState s;
  s.t_j = q0.t_s, s.q_j = q0;
  s.readings.push_back({q0, first.coefficients - model.aero().Evaluate(q0).coefficients});
  s.line = FitBiasLine(model, s.readings, s.t_j, q0);
  s.cap_steps = IntervalsOf(run).initial_steps;
  BiasedModelAero aero(model.aero(), run.header.aero_source);
  aero.Set(s.line);
  auto sim = std::make_unique<core::Simulation>(run.cfg, aero);
  s.last = sim->CurrentPoint();
  s.last.source = "rig";
  run.early.Append(s.last);
  run.early.AppendAux(1, BiasRow(s.t_j, kSourceRig, s.line.At(s.t_j), s.Sigma()));
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  RecordRigPointSnapshot(run, s, last_good);
  FlyModel(run, s, aero, std::move(sim), last_good);
}

void ResumeModelPrediction(CaptiveRun& run) {
  const core::StateSnapshot& resume = *run.options.resume;
  BiasState s;
  RestoreBiasState(resume, &s, &run.result);
  BiasedModelAero aero(run.options.model->aero(), run.header.aero_source);
  aero.Set(s.line);
  auto sim = std::make_unique<core::Simulation>(run.cfg, aero, resume);
  if (!ReturnToLastPoint(run, *sim)) return;
  core::StateSnapshot last_good;
  sim->Save(&last_good);
  FlyModel(run, s, aero, std::move(sim), last_good);
}

}  // namespace internal
}  // namespace storesep::rig
