#include "storesep/core/step_choice.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "run_series.hpp"

namespace storesep::core {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// The predicted error at the chosen dt is the tolerance over this.
constexpr double kSafety = 2.0;
constexpr int kLevels = kPilotLevels;
constexpr double kCoarsest_s = kCoarsestPilotStep_s;

using Errors = series::PositionAttitude;

/// The largest deviations between two levels (series::Summed of the maxima).
Errors Between(const series::Series& coarse, const series::Series& fine) {
  return series::Summed(series::Compare(coarse, fine).max);
}

/// Observed order from two successive differences, limited to [1, 4]: none
/// is taken as better than the scheme's (a higher one, from cancellation or
/// before the asymptotic range, would make Richardson's estimate d / (2^p - 1)
/// too small), nor below 1 (the estimate is then the difference itself).
double Order(double d_coarse, double d_fine) {
  if (!(d_fine > 0.0) || !(d_coarse > 0.0)) return 4.0;
  return std::clamp(std::log2(d_coarse / d_fine), 1.0, 4.0);
}

struct Tolerance {
  double ft = 0.0, deg = 0.0;
  bool Within(const Errors& e) const { return kSafety * e.ft <= ft && kSafety * e.deg <= deg; }
};

/// One pilot run of `config` at dt and K_int: its points; an abnormal end is
/// the tolerance's error.
series::Series Pilot(const RunConfig& config, const AeroSource& aero, double dt, int kint) {
  RunConfig c = config;
  c.integration.tolerance_ft.reset();
  c.integration.tolerance_deg.reset();
  c.integration.dt_s = dt;
  c.integration.kint = kint;
  c.integration.record_every_step = false;
  IntegrationWork work;
  series::Series points = series::RunSeries(c, aero, &work);
  if (!IsNormalTermination(work.termination.kind)) {
    throw std::invalid_argument(fmt::format(
        "integration.tolerance_ft: the pilot run at dt = {:g} s ended: {}", dt,
        work.termination.reason));
  }
  return points;
}

/// The step a tolerance allows, before rounding: from level j's step hj,
/// whose error bound is `bound`, up to `ratio` times it, the error growing
/// with the local orders q.
struct Allowed {
  double hj = 0.0, ratio = 1.0;
  Errors bound;
  double q_ft = 4.0, q_deg = 4.0;
  /// The bound's prediction at dt >= hj.
  Errors At(double dt) const {
    const double r = std::max(dt / hj, 1.0);
    return {bound.ft * std::pow(r, q_ft), bound.deg * std::pow(r, q_deg)};
  }
};

/// Given the finest level's error e_k (within tolerance) and the differences
/// of successive levels (diff[i] between levels i-1 and i): every level's
/// error bounded by e_k plus the differences up to it (the triangle
/// inequality); the coarsest level within tolerance, and between it and the
/// next coarser one the error interpolated with their local order, so that no
/// error is extrapolated beyond a measured level.
Allowed Pick(const std::vector<Errors>& diff, const Errors& e_k, const Tolerance& tol,
             const std::vector<double>& pilot_dt_s) {
  const int k = static_cast<int>(diff.size()) - 1;
  std::vector<Errors> bound(static_cast<std::size_t>(k) + 1);
  bound[k] = e_k;
  for (int j = k - 1; j >= 0; --j) {
    bound[j] = {bound[j + 1].ft + diff[j + 1].ft, bound[j + 1].deg + diff[j + 1].deg};
  }
  int j = k;
  while (j > 0 && tol.Within(bound[j - 1])) --j;
  Allowed a;
  a.hj = pilot_dt_s[j];
  a.bound = bound[j];
  if (j > 0) {
    const auto local = [](double coarse, double fine) {
      return fine > 0.0 && coarse > fine ? std::log2(coarse / fine) : 4.0;
    };
    a.q_ft = local(bound[j - 1].ft, bound[j].ft);
    a.q_deg = local(bound[j - 1].deg, bound[j].deg);
    const auto grow = [](double e, double t, double q) {
      return e > 0.0 ? std::pow(t / (kSafety * e), 1.0 / q) : std::numeric_limits<double>::infinity();
    };
    a.ratio = std::min({grow(bound[j].ft, tol.ft, a.q_ft), grow(bound[j].deg, tol.deg, a.q_deg), 2.0});
  }
  return a;
}

}  // namespace

StepChoice ChooseStep(const RunConfig& config, const AeroSource& aero, bool hold_data_cycle) {
  const IntegrationConfig& ic = config.integration;
  const Tolerance tol{ic.tolerance_ft.value_or(std::numeric_limits<double>::infinity()),
                      ic.tolerance_deg.value_or(std::numeric_limits<double>::infinity())};
  const double span = config.termination.t_final_s - config.initial.t_s;
  const double data_cycle = ic.dt_s * ic.kint;
  // Level k: dt = h0 / 2^k. Model-driven: h0 = span / n0, so that every
  // level lands on t_final and the coarse points are fine points bit for bit
  // (the clock's tick halves exactly); a CTS run: h0 the data cycle.
  const double h0 = hold_data_cycle ? data_cycle : span / std::ceil(span / kCoarsest_s);
  StepChoice choice;
  std::vector<series::Series> runs;
  std::vector<Errors> diff(1);
  for (int k = 0; k < kLevels; ++k) {
    const double dt_k = h0 / static_cast<double>(1 << k);
    runs.push_back(Pilot(config, aero, dt_k, hold_data_cycle ? (1 << k) : 1));
    choice.pilot_dt_s.push_back(dt_k);
    choice.pilot_error_ft.push_back(kNaN);
    choice.pilot_error_deg.push_back(kNaN);
    if (k == 0) continue;
    diff.push_back(Between(runs[k - 1], runs[k]));
    if (k == 1) continue;
    // Richardson: the finest level's error, per quantity, with its own order.
    const double p_ft = Order(diff[k - 1].ft, diff[k].ft);
    const double p_deg = Order(diff[k - 1].deg, diff[k].deg);
    const Errors e_k{diff[k].ft / (std::exp2(p_ft) - 1.0), diff[k].deg / (std::exp2(p_deg) - 1.0)};
    choice.pilot_error_ft[k] = e_k.ft;
    choice.pilot_error_deg[k] = e_k.deg;
    if (!tol.Within(e_k)) continue;
    const Allowed allowed = Pick(diff, e_k, tol, choice.pilot_dt_s);
    double dt = allowed.hj * allowed.ratio;
    if (hold_data_cycle) {
      // K_int 1 or even (Vol. II Fig. 13), dt = data cycle / K_int.
      int kint = static_cast<int>(std::ceil(data_cycle / dt - 1e-9));
      if (kint > 1 && kint % 2 != 0) ++kint;
      choice.kint = kint;
      dt = data_cycle / kint;
    } else {
      dt = span / std::ceil(span / dt - 1e-9);
      choice.kint = 1;
    }
    choice.dt_s = dt;
    const Errors predicted = allowed.At(dt);
    choice.chosen.order = std::min(p_ft, p_deg);
    choice.chosen.predicted_ft = predicted.ft;
    choice.chosen.predicted_deg = predicted.deg;
    choice.chosen.finest_pilot_s = dt_k;
    choice.chosen.data_cycle_held = hold_data_cycle;
    return choice;
  }
  const std::size_t last = choice.pilot_dt_s.size() - 1;
  throw std::invalid_argument(fmt::format(
      "integration.tolerance_ft / tolerance_deg ({:g} ft, {:g} deg) not met at dt = {:g} s, the "
      "finest pilot: its estimated error is {:.3g} ft, {:.3g} deg{}",
      tol.ft, tol.deg, choice.pilot_dt_s[last], choice.pilot_error_ft[last],
      choice.pilot_error_deg[last],
      hold_data_cycle ? " (with the data cycle held, the coefficients' extrapolation between "
                        "data points may set it)"
                      : ""));
}

RunConfig WithStep(const RunConfig& config, const StepChoice& choice) {
  RunConfig c = config;
  c.integration.dt_s = choice.dt_s;
  c.integration.kint = choice.kint;
  c.integration.chosen = choice.chosen;
  return c;
}

RunConfig ApplyTolerance(const RunConfig& config, const AeroSource& aero, bool hold_data_cycle) {
  if (!config.integration.tolerance_ft && !config.integration.tolerance_deg) return config;
  return WithStep(config, ChooseStep(config, aero, hold_data_cycle));
}

}  // namespace storesep::core
