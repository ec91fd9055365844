// The SUNDIALS cross-check (docs/crosscheck.md).
#include "storesep/core/crosscheck.hpp"

#include "storesep/core/json.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "storesep/core/cvode_integrator.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/summary_json.hpp"
#include "storesep/core/units.hpp"
#include "run_series.hpp"
#include "storesep/core/step_choice.hpp"

namespace storesep::core {

namespace {

using namespace series;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The reference run's own accuracy relative to rtol (CVODE's global error is
/// typically 10-100 times its local tolerance), and the comparison's floor
/// relative to the state whatever rtol (measured: the pivot sample deck at
/// 2.5e-10 ft of 4 ft for every dt <= 2 ms and rtol 1e-11 .. 1e-14, the
/// event's location and a thousand steps' round-off): errors below
/// max(kReferenceAccuracy rtol, kComparisonFloor) max(1, |state|) are not
/// resolved, so no order of convergence is reported from them.
constexpr double kReferenceAccuracy = 100.0;
constexpr double kComparisonFloor = 1e-10;

constexpr std::array<const char*, 6> kMeasuredColumns = {"CN_x", "CY_x", "CA_x",
                                                         "Cl_x", "Cm_x", "Cn_x"};

std::string_view ColumnName(Column c) { return kColumns[static_cast<std::size_t>(c)].name; }
std::string_view ColumnUnit(Column c) { return kColumns[static_cast<std::size_t>(c)].unit; }

Series FromRecord(const TrajectoryRecord& r, const std::string& name) {
  Series s;
  auto column = [&](std::string_view c) -> const std::vector<double>& {
    const auto it = r.columns.find(std::string(c));
    if (it == r.columns.end()) {
      throw std::invalid_argument(fmt::format("record {} has no {} column", name, c));
    }
    return it->second;
  };
  s.t = column("t_s");
  std::array<const std::vector<double>*, kStates> cols{};
  for (std::size_t k = 0; k < kStates; ++k) {
    cols[k] = &column(ColumnName(kCrosscheckStates[k]));
    if (cols[k]->size() != s.t.size()) {
      throw std::invalid_argument(fmt::format("record {}: column {} has {} values for {} times",
                                              name, ColumnName(kCrosscheckStates[k]),
                                              cols[k]->size(), s.t.size()));
    }
  }
  s.x.resize(s.t.size());
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    for (std::size_t k = 0; k < kStates; ++k) s.x[i][k] = (*cols[k])[i];
  }
  for (std::size_t i = 1; i < s.t.size(); ++i) {
    if (!(s.t[i] >= s.t[i - 1])) {
      throw std::invalid_argument(
          fmt::format("record {} is not in time order: t_s = {} s at point {} after {} s", name,
                      s.t[i], i + 1, s.t[i - 1]));
    }
  }
  return s;
}

/// A CVODE run driven through Simulation::Run, probing every event point: the
/// jump in Pdot there and a snapshot to restart from.
struct EventProbe {
  double t_s = 0.0;
  StateVector jump = StateVector::Zero();  ///< Pdot after - Pdot before the event
  /// Pdot at the event before the commit - Pdot after it: the part of the
  /// jump that waits for a flag latched at the accepted point.
  StateVector at_commit = StateVector::Zero();
  StateSnapshot snapshot;
};

struct ProbedRun {
  Series series;
  std::vector<EventProbe> events;
  IntegrationWork work;
};

class ProbeSink final : public RecordSink {
 public:
  explicit ProbeSink(Simulation* sim) : sim_(sim) {}
  void Begin(const RecordHeader&) override {}
  void Append(const TrajectoryPoint& point) override {
    points.push_back(point);
    const auto* cvode = dynamic_cast<const CvodeIntegrator*>(&sim_->integrator());
    if (cvode == nullptr || !cvode->at_event()) return;
    // Called by Run right after the step that reached the event and the
    // commit that latched the module flags: the right-hand side now is the
    // post-event one; CVODE's interpolant gives the pre-event derivative.
    EventProbe e;
    e.t_s = sim_->t();
    StateVector after;
    sim_->Derivative(sim_->t(), sim_->P(), sim_->integrator().C(), &after);
    e.jump = after - cvode->Pdot_left();
    e.at_commit = after - cvode->Pdot_event();
    sim_->Save(&e.snapshot);
    events.push_back(std::move(e));
  }
  void Finish(const Termination& t, const StateSnapshot&) override { termination = t; }

  std::vector<TrajectoryPoint> points;
  std::vector<EventProbe> events;
  Termination termination;

 private:
  Simulation* sim_;
};

ProbedRun RunReference(const RunConfig& config, const AeroSource& aero) {
  Simulation sim(config, aero);
  ProbeSink sink(&sim);
  const RunSummary summary = sim.Run(&sink, RecordHeader{});
  ProbedRun r;
  r.series = FromPoints(sink.points);
  r.events = std::move(sink.events);
  r.work = WorkOf(sim, summary);
  return r;
}

/// Largest deviation per state over the common times.
StateArray MaxEffect(const Series& a, const Series& b) { return Compare(a, b).max; }

/// Per coefficient, the largest change of each state when that coefficient
/// is raised by `scatter` (CVODE runs with the reference settings).
std::array<StateArray, 6> ScatterEffects(const RunConfig& reference, const AeroSource& aero,
                                         const Series& nominal, double scatter) {
  RunConfig c = reference;
  c.integration.record_every_step = false;  // data points suffice for the comparison
  std::array<StateArray, 6> effects{};
  for (int k = 0; k < 6; ++k) {
    std::array<double, 6> d{};
    d[static_cast<std::size_t>(k)] = scatter;
    const OffsetAeroSource perturbed(aero, Coefficients::FromArray(d));
    effects[static_cast<std::size_t>(k)] = MaxEffect(RunSeries(c, perturbed), nominal);
  }
  return effects;
}

/// Fraction of an integration step of the old derivative that the
/// Adams-Moulton corrector carries past a jump in the step after it: 15/24,
/// its weight on the three past derivatives (19 - 5 + 1 of 24) for a jump at
/// the start of the step. Over the next steps this settles to at most 1/2,
/// Section 3.8's "one-half integration time increment"; the allowance covers
/// the first point after the jump too (docs/crosscheck.md).
constexpr double kStepFraction = 15.0 / 24.0;

/// Step-function allowance: for each event, the state is offset by
///   dP = (15/24) dt (Pdot_before - Pdot_after) + dt (Pdot_uncommitted - Pdot_after),
/// the old derivative carried past the discontinuity by the multistep
/// formula, plus a full step (the worst case) of the part of the jump that
/// Adams-Moulton applies only at the first accepted point after the criterion
/// (a flag latched at Commit), and the run continued from there; the largest
/// change of each state, summed over the events (no cancellation).
StateArray StepAllowance(const RunConfig& reference, const AeroSource& aero,
                         const ProbedRun& nominal, double dt_s) {
  StateArray total{};
  RunConfig c = reference;
  c.integration.record_every_step = false;
  for (const EventProbe& e : nominal.events) {
    StateSnapshot snap = e.snapshot;
    auto it = snap.reals.find("cvode.P");
    if (it == snap.reals.end() || it->second.size() != kStateSize) {
      throw std::logic_error("crosscheck: event snapshot lacks cvode.P");
    }
    for (int i = 0; i < kStateSize; ++i) {
      it->second[static_cast<std::size_t>(i)] -=
          kStepFraction * dt_s * e.jump(i) + dt_s * e.at_commit(i);
    }
    Simulation sim(c, aero, snap);
    PointSink sink;
    sim.Run(&sink, RecordHeader{}, /*record_first=*/true);
    const StateArray effect = MaxEffect(FromPoints(sink.points), nominal.series);
    for (std::size_t k = 0; k < kStates; ++k) total[k] += effect[k];
  }
  return total;
}

std::vector<CrosscheckEvent> EventsOf(const ProbedRun& run) {
  std::vector<CrosscheckEvent> out;
  for (const EventProbe& e : run.events) {
    CrosscheckEvent ev;
    ev.t_s = e.t_s;
    ev.accel_jump_fps2 = e.jump.segment<3>(state::kU).norm();
    ev.angular_accel_jump_degps2 = e.jump.segment<3>(state::kP).norm() * kDegPerRad;
    // Applied at the commit: a tenth or more of the jump waited for it.
    ev.applied_at_commit = e.at_commit.cwiseAbs().maxCoeff() > 0.1 * e.jump.cwiseAbs().maxCoeff();
    out.push_back(ev);
  }
  return out;
}

/// Fills states[], common points and the verdict from the comparison and the budget terms.
/// kReferenceAccuracy rtol max(1, max |x|) per state over the reference run.
StateArray ReferenceAccuracy(const Series& reference, double rtol) {
  StateArray scale{};
  for (const StateArray& x : reference.x) {
    for (std::size_t k = 0; k < kStates; ++k) {
      if (std::isfinite(x[k])) scale[k] = std::max(scale[k], std::abs(x[k]));
    }
  }
  const double relative = std::max(kReferenceAccuracy * rtol, kComparisonFloor);
  for (double& v : scale) v = relative * std::max(1.0, v);
  return scale;
}

void FillStates(CrosscheckReport* report, const Comparison& cmp, const StateArray& scatter_effect,
                const StateArray& step_allowance, const StateArray& interpolation_effect,
                const StateArray& reference_accuracy) {
  report->common_points = cmp.n;
  report->t_first_s = cmp.t_first;
  report->t_last_s = cmp.t_last;
  report->states.clear();
  bool all = cmp.n > 0;
  for (std::size_t k = 0; k < kStates; ++k) {
    StateDeviation s;
    s.state = kCrosscheckStates[k];
    s.column = std::string(ColumnName(s.state));
    s.unit = std::string(ColumnUnit(s.state));
    s.max_abs = cmp.max[k];
    s.t_at_max_s = cmp.t_at_max[k];
    s.final_abs = cmp.last[k];
    s.scatter_effect = scatter_effect[k];
    s.step_allowance = step_allowance[k];
    s.interpolation_effect = interpolation_effect[k];
    s.reference_accuracy = reference_accuracy[k];
    s.floor = CrosscheckBudgetFloor(s.state);
    s.budget = std::max(s.floor, report->budget_fraction * s.scatter_effect + s.step_allowance);
    s.within_budget = std::isfinite(s.max_abs) && s.max_abs <= s.budget;
    all = all && s.within_budget;
    report->states.push_back(s);
  }
  report->within_budget = all;
}

StateArray RssOver(const std::array<StateArray, 6>& effects) {
  StateArray out{};
  for (std::size_t k = 0; k < kStates; ++k) {
    double sum = 0.0;
    for (const StateArray& e : effects) sum += e[k] * e[k];
    out[k] = std::sqrt(sum);
  }
  return out;
}

std::string ReferenceDescription(const CrosscheckOptions& o) {
  return fmt::format("{}, rtol {:g}, atol {:g}, source sampled at every evaluation",
                     IntegratorMethodName(o.reference), o.rtol, o.atol);
}

const char* SamplingText(Sampling s) {
  return s == Sampling::kContinuous ? "continuous" : "data_cycle";
}

ToleranceCheck CheckTolerance(const IntegrationConfig& asked, const IntegrationConfig& chosen,
                              const Comparison& against) {
  constexpr double kNone = std::numeric_limits<double>::infinity();
  ToleranceCheck t;
  t.tolerance_ft = asked.tolerance_ft.value_or(kNone);
  t.tolerance_deg = asked.tolerance_deg.value_or(kNone);
  t.dt_s = chosen.dt_s;
  t.kint = chosen.kint;
  if (chosen.chosen) {
    t.order = chosen.chosen->order;
    t.predicted_ft = chosen.chosen->predicted_ft;
    t.predicted_deg = chosen.chosen->predicted_deg;
  }
  const PositionAttitude final = Summed(against.last), largest = Summed(against.max);
  t.final_ft = final.ft;
  t.final_deg = final.deg;
  t.max_ft = largest.ft;
  t.max_deg = largest.deg;
  t.holds = against.n > 0 && t.final_ft <= t.tolerance_ft && t.final_deg <= t.tolerance_deg;
  return t;
}

RunConfig ReferenceConfig(const RunConfig& config, const CrosscheckOptions& o) {
  RunConfig r = config;
  r.integration.method = o.reference;
  r.integration.rtol = o.rtol;
  r.integration.atol = o.atol;
  r.integration.record_every_step = true;  // event points reach the probe
  return r;
}

std::string IntegratorSetting(const RecordHeader& h, const std::string& key) {
  for (const auto& [k, v] : h.integrator) {
    if (k == key) return v;
  }
  return {};
}

}  // namespace

// ---------------------------------------------------------------------------

double CrosscheckBudgetFloor(Column state) {
  const std::string_view unit = ColumnUnit(state);
  if (unit == "ft") return 1e-6;
  if (unit == "deg") return 1e-5;
  if (unit == "ft/s") return 1e-5;
  return 1e-4;  // deg/s
}

std::string CrosscheckOptions::Validate() const {
  if (!(scatter > 0.0) || !std::isfinite(scatter)) {
    return fmt::format("scatter must be positive and finite (got {})", scatter);
  }
  if (reference != IntegratorMethod::kCvodeAdams && reference != IntegratorMethod::kCvodeBdf) {
    return fmt::format("the reference integrator must be cvode_adams or cvode_bdf (got {})",
                       IntegratorMethodName(reference));
  }
  if (!(rtol > 0.0 && rtol < 1.0)) return fmt::format("rtol must be in (0, 1) (got {})", rtol);
  if (!(atol > 0.0) || !std::isfinite(atol)) {
    return fmt::format("atol must be positive and finite (got {})", atol);
  }
  if (!(budget_fraction > 0.0) || !std::isfinite(budget_fraction)) {
    return fmt::format("budget_fraction must be positive (got {})", budget_fraction);
  }
  if (study_levels < 0 || study_levels > 8) {
    return fmt::format("study_levels must be 0-8 (got {})", study_levels);
  }
  return {};
}

AeroSample OffsetAeroSource::Evaluate(const AeroQuery& query) const {
  AeroSample s = base_.Evaluate(query);
  s.coefficients = s.coefficients + offset_;
  return s;
}

std::string OffsetAeroSource::Describe() const {
  return fmt::format("{} + offset (CN {:g}, CY {:g}, CA {:g}, Cl {:g}, Cm {:g}, Cn {:g})",
                     base_.Describe(), offset_.CN, offset_.CY, offset_.CA, offset_.Cl, offset_.Cm,
                     offset_.Cn);
}

std::vector<std::size_t> SampledPoints(const TrajectoryRecord& record) {
  const auto t = record.columns.find("t_s");
  if (t == record.columns.end()) return {};
  const std::string method = IntegratorSetting(record.header, "method");
  const bool every_point =
      method.rfind("cvode", 0) == 0 || IntegratorSetting(record.header, "sampling") == "continuous";
  const auto data = record.columns.find("data_point");
  std::vector<std::size_t> points;
  for (std::size_t i = 0; i < t->second.size(); ++i) {
    if (!every_point && data != record.columns.end() && data->second.size() == t->second.size() &&
        data->second[i] == 0.0) {
      continue;
    }
    if (std::isfinite(t->second[i])) points.push_back(i);
  }
  return points;
}

namespace {

/// The knots of a record's coefficient history: the points where the source
/// was sampled, the later of two at one time.
HermiteHistory RecordKnots(const TrajectoryRecord& record) {
  auto column = [&](const std::string& name) -> const std::vector<double>& {
    const auto it = record.columns.find(name);
    if (it == record.columns.end()) {
      throw std::invalid_argument("record coefficient history: the record has no " + name +
                                  " column");
    }
    return it->second;
  };
  const std::vector<double>& t = column("t_s");
  std::array<const std::vector<double>*, 6> c{};
  for (std::size_t k = 0; k < 6; ++k) {
    c[k] = &column(kMeasuredColumns[k]);
    if (c[k]->size() != t.size()) {
      throw std::invalid_argument(std::string("record coefficient history: column ") +
                                  kMeasuredColumns[k] + " and t_s differ in length");
    }
  }
  std::vector<double> knots_t;
  std::array<std::vector<double>, 6> knots_c;
  for (const std::size_t i : SampledPoints(record)) {
    if (!knots_t.empty() && t[i] < knots_t.back()) {
      throw std::invalid_argument(
          fmt::format("record coefficient history: t_s decreases at point {} ({} s after {} s)",
                      i + 1, t[i], knots_t.back()));
    }
    if (!knots_t.empty() && t[i] == knots_t.back()) {  // a repeated time: the later point wins
      for (std::size_t k = 0; k < 6; ++k) knots_c[k].back() = (*c[k])[i];
      continue;
    }
    knots_t.push_back(t[i]);
    for (std::size_t k = 0; k < 6; ++k) knots_c[k].push_back((*c[k])[i]);
  }
  if (knots_t.size() < 2) {
    throw std::invalid_argument(fmt::format(
        "record coefficient history: {} sampled point(s); at least 2 are needed", knots_t.size()));
  }
  for (std::size_t k = 0; k < 6; ++k) {
    for (std::size_t i = 0; i < knots_t.size(); ++i) {
      if (!std::isfinite(knots_c[k][i])) {
        throw std::invalid_argument(
            fmt::format("record coefficient history: {} is not finite at t = {} s",
                        kMeasuredColumns[k], knots_t[i]));
      }
    }
  }
  return HermiteHistory(std::move(knots_t), std::move(knots_c));
}

}  // namespace

RecordCoefficientSource::RecordCoefficientSource(const TrajectoryRecord& record)
    : history_(RecordKnots(record)), title_(record.header.title) {}

Coefficients RecordCoefficientSource::At(double t) const {
  return Coefficients::FromArray(history_.At(t));
}

AeroSample RecordCoefficientSource::Evaluate(const AeroQuery& query) const {
  AeroSample s;
  s.coefficients = At(query.t_s);
  // Beyond the recorded times (by more than the time-matching tolerance).
  s.extrapolated =
      query.t_s < history_.front() - kTimeMatch_s || query.t_s > history_.back() + kTimeMatch_s;
  return s;
}

std::string RecordCoefficientSource::Describe() const {
  return fmt::format("coefficient history of record '{}' ({} points, cubic Hermite in t)", title_,
                     knots());
}

void RecordCoefficientSource::LeaveOneOut(std::array<double, 6>* residual,
                                          std::array<double, 6>* at) const {
  residual->fill(0.0);
  at->fill(kNaN);
  const std::vector<double>& t = history_.times();
  const std::size_t n = t.size();
  if (n < 4) return;
  for (std::size_t k = 0; k < 6; ++k) {
    const std::vector<double>& c = history_.channel(k);
    for (std::size_t i = 1; i + 1 < n; ++i) {
      // Slopes at i-1 and i+1 from parabolas that skip knot i (n >= 4 leaves
      // three other knots for each).
      const std::size_t l = i - 1, r = i + 1;
      const double ml = l >= 1 ? ParabolaSlope(t[l - 1], c[l - 1], t[l], c[l], t[r], c[r], t[l])
                               : ParabolaSlope(t[l], c[l], t[r], c[r], t[r + 1], c[r + 1], t[l]);
      const double mr = r + 1 < n ? ParabolaSlope(t[l], c[l], t[r], c[r], t[r + 1], c[r + 1], t[r])
                                  : ParabolaSlope(t[l - 1], c[l - 1], t[l], c[l], t[r], c[r], t[r]);
      const double predicted = HermiteCubic(t[l], c[l], ml, t[r], c[r], mr, t[i]);
      const double d = std::abs(c[i] - predicted);
      if (d > (*residual)[k]) {
        (*residual)[k] = d;
        (*at)[k] = t[i];
      }
    }
  }
}

// ---------------------------------------------------------------------------

CrosscheckReport CrosscheckRun(const RunConfig& deck_config, const AeroSource& aero,
                               const CrosscheckOptions& given) {
  if (const std::string why = given.Validate(); !why.empty()) {
    throw std::invalid_argument("crosscheck: " + why);
  }
  const IntegrationConfig& asked = deck_config.integration;
  const bool tolerance = asked.tolerance_ft || asked.tolerance_deg;
  // A tolerance's claim is against a reference at rtol 1e-12 (issue 16).
  CrosscheckOptions options = given;
  if (tolerance) options.rtol = std::min(options.rtol, 1e-12);
  RunConfig config = ApplyTolerance(deck_config, aero, false);
  config.integration.tolerance_ft.reset();  // checked here; the runs below are plain
  config.integration.tolerance_deg.reset();
  CrosscheckReport report;
  report.title = config.title;
  report.scatter = options.scatter;
  report.budget_fraction = options.budget_fraction;
  const IntegrationConfig& ic = config.integration;
  report.dt_s = ic.dt_s;

  RunConfig checked = config;
  checked.integration.method = IntegratorMethod::kAdamsMoulton;
  report.checked_description = fmt::format("adams_moulton, dt {:g} s, K_int {}, sampling {}",
                                           ic.dt_s, ic.kint, SamplingText(ic.sampling));
  const Series am = RunSeries(checked, aero, &report.checked);

  const RunConfig reference = ReferenceConfig(config, options);
  report.reference_description = ReferenceDescription(options);
  const ProbedRun ref = RunReference(reference, aero);
  report.reference = ref.work;
  report.events = EventsOf(ref);

  const std::array<StateArray, 6> effects =
      ScatterEffects(reference, aero, ref.series, options.scatter);
  const StateArray step = StepAllowance(reference, aero, ref, ic.dt_s);
  const StateArray accuracy = ReferenceAccuracy(ref.series, options.rtol);
  const Comparison against = Compare(am, ref.series);
  FillStates(&report, against, RssOver(effects), step, StateArray{}, accuracy);
  if (tolerance) report.tolerance = CheckTolerance(asked, config.integration, against);
  // A run that ended abnormally (non-finite, aborted) was not checked over
  // its whole length: not within budget whatever its points say.
  if (!IsNormalTermination(report.checked.termination.kind) ||
      !IsNormalTermination(report.reference.termination.kind)) {
    report.within_budget = false;
  }

  if (options.study_levels > 1) {
    ConvergenceStudy study;
    for (int j = 0; j < options.study_levels; ++j) {
      RunConfig c = checked;
      c.integration.dt_s = ic.dt_s / static_cast<double>(1 << j);
      c.integration.kint = ic.kint * (1 << j);  // the data cycle is held
      const Comparison cmp = Compare(RunSeries(c, aero), ref.series);
      ConvergenceLevel level;
      level.dt_s = c.integration.dt_s;
      level.kint = c.integration.kint;
      level.common_points = cmp.n;
      level.max_abs = cmp.max;
      study.levels.push_back(level);
    }
    for (std::size_t j = 0; j + 1 < study.levels.size(); ++j) {
      StateArray order{};
      for (std::size_t k = 0; k < kStates; ++k) {
        const double coarse = study.levels[j].max_abs[k], fine = study.levels[j + 1].max_abs[k];
        const double resolved = accuracy[k];
        order[k] = fine > resolved && coarse > resolved && std::isfinite(coarse)
                       ? std::log2(coarse / fine)
                       : kNaN;
      }
      study.observed_order.push_back(order);
    }
    report.study = std::move(study);
  }
  return report;
}

CrosscheckReport CrosscheckRecord(const TrajectoryRecord& record, const std::string& record_name,
                                  const CrosscheckOptions& options) {
  if (const std::string why = options.Validate(); !why.empty()) {
    throw std::invalid_argument("crosscheck: " + why);
  }
  if (record.header.deck_text.empty()) {
    throw std::invalid_argument("record " + record_name + " holds no deck");
  }
  Deck deck;
  try {
    deck = ParseDeckString(record.header.deck_text, record_name + " (stored deck)");
  } catch (const DeckError& e) {
    throw std::invalid_argument(std::string("the deck stored in the record is not valid: ") +
                                e.what());
  }
  // The step the run took: a tolerance's choice (step_choice.hpp) is in the
  // record's integrator settings, not in its deck.
  const std::string dt_taken = IntegratorSetting(record.header, "dt_s");
  const std::string kint_taken = IntegratorSetting(record.header, "kint");
  if (!dt_taken.empty() && !kint_taken.empty()) {
    try {
      deck.config.integration.dt_s = std::stod(dt_taken);
      deck.config.integration.kint = std::stoi(kint_taken);
    } catch (const std::exception&) {
      throw std::invalid_argument("record " + record_name + ": its integrator setting dt_s '" +
                                  dt_taken + "' or kint '" + kint_taken + "' is not a number");
    }
  }
  deck.config.integration.tolerance_ft.reset();
  deck.config.integration.tolerance_deg.reset();
  const Series recorded = FromRecord(record, record_name);
  if (recorded.t.size() < 2) {
    throw std::invalid_argument("record " + record_name + " has fewer than 2 points");
  }
  const RecordCoefficientSource source(record);

  CrosscheckReport report;
  report.record_mode = true;
  report.title = record.header.title.empty() ? deck.config.title : record.header.title;
  report.scatter = options.scatter;
  report.budget_fraction = options.budget_fraction;
  report.dt_s = deck.config.integration.dt_s;
  const std::string method = IntegratorSetting(record.header, "method");
  report.checked_description = fmt::format(
      "record {}: {}, dt {} s, K_int {}, sampling {}", record_name, method.empty() ? "?" : method,
      IntegratorSetting(record.header, "dt_s"), IntegratorSetting(record.header, "kint"),
      IntegratorSetting(record.header, "sampling"));
  report.checked.method = method.empty() ? "record" : method;
  report.checked.termination = record.termination;
  if (const auto it = record.columns.find("pass");
      it != record.columns.end() && !it->second.empty()) {
    report.checked.steps = static_cast<std::int64_t>(it->second.back());
  }

  RunConfig reference = ReferenceConfig(deck.config, options);
  // Output at every integration step of the recorded run (the kint = 1 grid
  // holds every point an Adams-Moulton run records), up to the last recorded time.
  reference.integration.kint = 1;
  reference.integration.step = StepOption::kNone;
  const double t_last = recorded.t.back();
  if (t_last > reference.initial.t_s) {
    reference.termination.t_final_s = std::min(reference.termination.t_final_s, t_last);
  }
  report.reference_description =
      ReferenceDescription(options) + "; coefficients " + source.Describe();
  const ProbedRun ref = RunReference(reference, source);
  report.reference = ref.work;
  report.events = EventsOf(ref);

  const std::array<StateArray, 6> effects =
      ScatterEffects(reference, source, ref.series, options.scatter);
  const StateArray step = StepAllowance(reference, source, ref, report.dt_s);

  CoefficientInterpolation interp;
  interp.method =
      "piecewise cubic Hermite in t, knot slopes from the parabola through each knot and its "
      "neighbours; error about h^3 max|C'''| / 60 (h^3 max|C'''| / 15 in the end intervals)";
  interp.knots = source.knots();
  source.LeaveOneOut(&interp.leave_one_out, &interp.leave_one_out_t_s);
  // State effect of the interpolation error: each coefficient's error taken as
  // its leave-one-out residual / 8 (the h^3 ratio between the doubled knot
  // spacing of leave-one-out and the spacing used; an overestimate, since the
  // error changes sign between knots and averages out) and propagated linearly
  // through that coefficient's scatter sensitivity; root-sum-square.
  StateArray interpolation_effect{};
  for (std::size_t s = 0; s < kStates; ++s) {
    double sum = 0.0;
    for (std::size_t k = 0; k < 6; ++k) {
      const double e = effects[k][s] * (interp.leave_one_out[k] / 8.0) / options.scatter;
      sum += e * e;
    }
    interpolation_effect[s] = std::sqrt(sum);
  }
  report.interpolation = interp;
  FillStates(&report, Compare(recorded, ref.series), RssOver(effects), step, interpolation_effect,
             ReferenceAccuracy(ref.series, options.rtol));
  // The record itself may have ended abnormally (a captive run stopped by the
  // rig): that is what it recorded. The re-integration must not.
  if (!IsNormalTermination(report.reference.termination.kind)) report.within_budget = false;
  return report;
}

// ---------------------------------------------------------------------------
// Output.

namespace {

std::string Sci(double v) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:.3e}", v);
}

Json WorkJson(const IntegrationWork& w, const std::string& description) {
  return {{"description", description},
          {"method", w.method},
          {"rhs_evaluations", w.rhs_evaluations},
          {"steps", w.steps},
          {"termination", TerminationJson(w.termination)}};
}

Json StateJson(const StateDeviation& s) {
  return {{"column", s.column},
          {"unit", s.unit},
          {"max_abs", s.max_abs},
          {"t_at_max_s", s.t_at_max_s},
          {"final_abs", s.final_abs},
          {"scatter_effect", s.scatter_effect},
          {"step_allowance", s.step_allowance},
          {"interpolation_effect", s.interpolation_effect},
          {"reference_accuracy", s.reference_accuracy},
          {"floor", s.floor},
          {"budget", s.budget},
          {"within_budget", s.within_budget}};
}

Json ToleranceJson(const ToleranceCheck& t) {
  return {{"kint", t.kint},
          {"tolerance_ft", t.tolerance_ft},
          {"tolerance_deg", t.tolerance_deg},
          {"dt_s", t.dt_s},
          {"order", t.order},
          {"predicted_ft", t.predicted_ft},
          {"predicted_deg", t.predicted_deg},
          {"final_ft", t.final_ft},
          {"final_deg", t.final_deg},
          {"max_ft", t.max_ft},
          {"max_deg", t.max_deg},
          {"holds", t.holds}};
}

/// One number per crosschecked state, keyed by its column.
template <typename PerState>
Json PerStateJson(const PerState& values) {
  Json o = Json::object();
  for (std::size_t k = 0; k < kStates; ++k)
    o[std::string(ColumnName(kCrosscheckStates[k]))] = values[k];
  return o;
}

Json StudyJson(const ConvergenceStudy& study) {
  Json levels = Json::array();
  for (const ConvergenceLevel& l : study.levels) {
    levels.push_back({{"dt_s", l.dt_s},
                      {"kint", l.kint},
                      {"common_points", l.common_points},
                      {"max_abs", PerStateJson(l.max_abs)}});
  }
  Json orders = Json::array();
  for (const auto& order : study.observed_order) orders.push_back(PerStateJson(order));
  return {{"levels", levels}, {"observed_order", orders}};
}

Json InterpolationJson(const CoefficientInterpolation& in) {
  Json loo = Json::object();
  for (std::size_t k = 0; k < 6; ++k) {
    loo[std::string(kMeasuredColumns[k])] = {{"residual", in.leave_one_out[k]},
                                             {"t_s", in.leave_one_out_t_s[k]}};
  }
  return {{"method", in.method}, {"knots", in.knots}, {"leave_one_out", loo}};
}

}  // namespace

std::string FormatCrosscheckText(const CrosscheckReport& r) {
  std::string out;
  out += fmt::format("crosscheck{}: {}\n", r.record_mode ? " (record)" : "", r.title);
  out += fmt::format("  checked:   {}\n", r.checked_description);
  if (r.checked.rhs_evaluations > 0) {
    out += fmt::format("             {} evaluations, {} passes; {}\n", r.checked.rhs_evaluations,
                       r.checked.steps, r.checked.termination.reason);
  } else {
    out += fmt::format("             {}\n", r.checked.termination.reason);
  }
  out += fmt::format("  reference: {}\n", r.reference_description);
  out += fmt::format("             {} evaluations, {} steps; {}\n", r.reference.rhs_evaluations,
                     r.reference.steps, r.reference.termination.reason);
  out += fmt::format(
      "  budget:    max(floor, {:g} x effect of scatter {:g} on each coefficient (RSS of 6 "
      "sensitivity runs) + step allowance)\n",
      r.budget_fraction, r.scatter);
  if (r.events.empty()) {
    out += "  events:    none (smooth right-hand side: no step allowance)\n";
  } else {
    out += fmt::format(
        "  events:    {} (step allowance: 15/24 of dt = {:g} s times the derivative "
        "jump, Section 3.8)\n",
        r.events.size(), r.dt_s);
    for (const CrosscheckEvent& e : r.events) {
      out += fmt::format("             t = {:.9f} s  |jump| {:.4g} ft/s^2, {:.4g} deg/s^2{}\n",
                         e.t_s, e.accel_jump_fps2, e.angular_accel_jump_degps2,
                         e.applied_at_commit ? "  (applied at the commit: + one step)" : "");
    }
  }
  if (r.interpolation) {
    const CoefficientInterpolation& in = *r.interpolation;
    out += fmt::format("  coefficients: {} knots, {}\n", in.knots, in.method);
    out += "             largest leave-one-out residual:";
    for (std::size_t k = 0; k < 6; ++k) {
      out += fmt::format(" {} {}", kMeasuredColumns[k], Sci(in.leave_one_out[k]));
    }
    out += "\n";
  }
  out += fmt::format("  compared:  {} common points, t = {:.4f} .. {:.4f} s\n\n", r.common_points,
                     r.t_first_s, r.t_last_s);
  out += fmt::format("  {:<10} {:<6} {:>10} {:>8} {:>10} {:>10} {:>10} {:>10}{}  {}\n", "state",
                     "unit", "max |dev|", "at t, s", "final", "scatter", "step", "budget",
                     r.record_mode ? fmt::format(" {:>10}", "interp.") : std::string(), "verdict");
  double worst = 0.0;
  std::string worst_state;
  for (const StateDeviation& s : r.states) {
    out += fmt::format(
        "  {:<10} {:<6} {:>10} {:>8.4f} {:>10} {:>10} {:>10} {:>10}{}  {}\n", s.column, s.unit,
        Sci(s.max_abs), s.t_at_max_s, Sci(s.final_abs), Sci(r.budget_fraction * s.scatter_effect),
        Sci(s.step_allowance), Sci(s.budget),
        r.record_mode ? fmt::format(" {:>10}", Sci(s.interpolation_effect)) : std::string(),
        s.within_budget ? "ok" : "EXCEEDED");
    const double ratio = s.budget > 0.0 ? s.max_abs / s.budget : kInf;
    if (!(ratio <= worst)) {
      worst = ratio;
      worst_state = s.column;
    }
  }
  out += "  (scatter: the fraction of the scatter effect that enters the budget)\n";
  const bool checked_ok = r.record_mode || IsNormalTermination(r.checked.termination.kind);
  if (!checked_ok || !IsNormalTermination(r.reference.termination.kind)) {
    out += fmt::format("\nNOT CHECKED OVER THE WHOLE RUN: {} run ended abnormally: {}\n",
                       checked_ok ? "the reference" : "the checked",
                       checked_ok ? r.reference.termination.reason : r.checked.termination.reason);
  }
  if (r.common_points == 0) {
    out += "\nNO COMMON POINTS: nothing was compared\n";
  } else {
    out += fmt::format("\n{}: largest max |dev| / budget = {:.3g} ({})\n",
                       r.within_budget ? "WITHIN BUDGET" : "BUDGET EXCEEDED", worst, worst_state);
  }
  if (r.tolerance) {
    const ToleranceCheck& t = *r.tolerance;
    out += fmt::format(
        "\nTolerance {:g} ft, {:g} deg: dt {:.6g} s, K_int {} chosen (pilots' order {:.2f}, "
        "predicted largest error {:.2g} ft, {:.2g} deg); against the reference: final {:.2g} ft, "
        "{:.2g} deg, largest {:.2g} ft, {:.2g} deg: {}\n",
        t.tolerance_ft, t.tolerance_deg, t.dt_s, t.kint, t.order, t.predicted_ft, t.predicted_deg,
        t.final_ft, t.final_deg, t.max_ft, t.max_deg, t.holds ? "HOLDS" : "NOT MET");
  }
  if (r.study) {
    const ConvergenceStudy& st = *r.study;
    out += "\nConvergence study: max |dev| against the reference, data cycle held\n";
    out += fmt::format("  {:<10}", "state");
    for (const ConvergenceLevel& l : st.levels)
      out += fmt::format(" {:>10}", fmt::format("dt {:g}", l.dt_s));
    for (std::size_t j = 0; j < st.observed_order.size(); ++j) {
      out += fmt::format(" {:>7}", fmt::format("p{}", j + 1));
    }
    out += "\n";
    for (std::size_t k = 0; k < kStates; ++k) {
      out += fmt::format("  {:<10}", ColumnName(kCrosscheckStates[k]));
      for (const ConvergenceLevel& l : st.levels) out += fmt::format(" {:>10}", Sci(l.max_abs[k]));
      for (const auto& order : st.observed_order) {
        out +=
            std::isnan(order[k]) ? fmt::format(" {:>7}", "-") : fmt::format(" {:>7.2f}", order[k]);
      }
      out += "\n";
    }
    out +=
        "  p_j = log2(error at level j / error at level j+1): about 4 where the scheme's\n"
        "  fourth-order truncation error dominates (smooth, and through events located\n"
        "  inside a step); about 1 where an event is latched at the next point\n"
        "  (locate_events = false); about 0 where the data-cycle extrapolation dominates\n"
        "  (sampling = data_cycle: the held data cycle, not dt, sets the error); small or\n"
        "  negative where the finer level is near the comparison's floor; - where an error\n"
        "  is below it (max(100 rtol, 1e-10) max(1, |state|), `reference_accuracy`).\n";
  }
  return out;
}

std::string CrosscheckJson(const CrosscheckReport& r) {
  Json events = Json::array();
  for (const CrosscheckEvent& e : r.events) {
    events.push_back({{"t_s", e.t_s},
                      {"accel_jump_fps2", e.accel_jump_fps2},
                      {"angular_accel_jump_degps2", e.angular_accel_jump_degps2},
                      {"applied_at_commit", e.applied_at_commit}});
  }
  Json states = Json::array();
  for (const StateDeviation& s : r.states) states.push_back(StateJson(s));
  return JsonText(
      {{"mode", r.record_mode ? "record" : "deck"},
       {"title", r.title},
       {"checked", WorkJson(r.checked, r.checked_description)},
       {"reference", WorkJson(r.reference, r.reference_description)},
       {"scatter", r.scatter},
       {"budget_fraction", r.budget_fraction},
       {"dt_s", r.dt_s},
       {"common_points", r.common_points},
       {"t_first_s", r.t_first_s},
       {"t_last_s", r.t_last_s},
       {"events", events},
       {"states", states},
       {"within_budget", r.within_budget},
       {"tolerance", r.tolerance ? ToleranceJson(*r.tolerance) : Json()},
       {"study", r.study ? StudyJson(*r.study) : Json()},
       {"interpolation", r.interpolation ? InterpolationJson(*r.interpolation) : Json()}});
}

}  // namespace storesep::core
