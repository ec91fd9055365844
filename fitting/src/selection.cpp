#include "storesep/fitting/selection.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <nlopt.hpp>
#include <stdexcept>

namespace storesep::fitting {

bool SelectionOptions::IsValid(std::string* why) const {
  auto no = [&](const std::string& w) {
    if (why) *why = w;
    return false;
  };
  if (!(time_budget_s > 0.0)) return no("time_budget_s must be > 0");
  if (max_evaluations < 3) return no("max_evaluations must be >= 3");
  if (!(min_decay_length_ft > 0.0) || !(max_decay_length_ft > min_decay_length_ft))
    return no("need 0 < min_decay_length_ft < max_decay_length_ft");
  if (!(min_regularisation > 0.0) || !(max_regularisation > min_regularisation))
    return no("need 0 < min_regularisation < max_regularisation");
  return true;
}

SelectionResult SelectHyperParameters(const flowfield::GridSet& set, const FitOptions& base,
                                      const SelectionOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("selection options: " + why);
  if (base.cv_folds < 2) throw std::invalid_argument("selection needs cv_folds >= 2");
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  FitOptions trial = base;
  trial.compute_covariance = false;
  // The search is over L and lambda of the base's basis, by robust Ceres
  // fits: the closed-form basis selection is not run under it.
  trial.select_basis = false;
  // The search reports its own progress (fraction of the time budget).
  trial.progress = nullptr;
  auto report = [&](int evaluations, double best) {
    if (base.progress)
      base.progress(std::min(1.0, elapsed() / o.time_budget_s),
                    fmt::format("selection: {} CV fits, best score {:.3f}", evaluations, best));
  };
  report(0, std::numeric_limits<double>::quiet_NaN());
  // Coefficients are weighed by the base fit's noise so that each counts alike.
  const FitResult first = FitInterference(set, trial);
  std::array<double, 6> scale;
  for (int c = 0; c < 6; ++c) scale[c] = std::max(first.stats[c].noise_sigma, 1e-12);
  auto score = [&](const FitResult& r) {
    double s = 0;
    for (int c = 0; c < 6; ++c) s += r.stats[c].cv_rms / scale[c];
    return s / 6.0;
  };
  SelectionResult result;
  result.best = base;
  result.best_score = score(first);
  result.evaluations = 1;

  struct Context {
    const flowfield::GridSet* set;
    FitOptions trial;
    SelectionResult* result;
    const SelectionOptions* o;
    std::function<double(const FitResult&)> score_of;
    std::function<double()> seconds;
    std::function<void(int, double)> report;
    bool out_of_time = false;
  } ctx{&set, trial, &result, &o, score, elapsed, report};

  nlopt::opt opt(nlopt::LN_BOBYQA, 2);
  opt.set_lower_bounds({std::log10(o.min_decay_length_ft), std::log10(o.min_regularisation)});
  opt.set_upper_bounds({std::log10(o.max_decay_length_ft), std::log10(o.max_regularisation)});
  opt.set_maxeval(o.max_evaluations - 1);
  opt.set_maxtime(o.time_budget_s);
  opt.set_xtol_abs(0.02);  // 5 % in L and lambda: below the CV error's resolution
  opt.set_initial_step({0.3, 1.0});
  opt.set_min_objective(
      [](const std::vector<double>& x, std::vector<double>&, void* data) -> double {
        auto* c = static_cast<Context*>(data);
        if (c->seconds() > c->o->time_budget_s) {
          c->out_of_time = true;
          throw nlopt::forced_stop();
        }
        c->trial.decay_length_ft = std::pow(10.0, x[0]);
        c->trial.regularisation = std::pow(10.0, x[1]);
        const double s = c->score_of(FitInterference(*c->set, c->trial));
        ++c->result->evaluations;
        if (s < c->result->best_score) {
          c->result->best_score = s;
          c->result->best.decay_length_ft = c->trial.decay_length_ft;
          c->result->best.regularisation = c->trial.regularisation;
        }
        c->report(c->result->evaluations, c->result->best_score);
        return s;
      },
      &ctx);
  std::vector<double> x = {
      std::log10(std::clamp(base.decay_length_ft, o.min_decay_length_ft, o.max_decay_length_ft)),
      std::log10(std::clamp(std::max(base.regularisation, o.min_regularisation),
                            o.min_regularisation, o.max_regularisation))};
  double f = 0;
  try {
    const nlopt::result r = opt.optimize(x, f);
    result.termination = fmt::format("nlopt result {}", static_cast<int>(r));
  } catch (const nlopt::forced_stop&) {
    result.termination = "time budget";
  } catch (const std::exception& e) {
    // NLopt rethrows a roundoff-limited stop as an exception; the best point stands.
    result.termination = ctx.out_of_time ? "time budget" : std::string("nlopt: ") + e.what();
  }
  if (ctx.out_of_time) result.termination = "time budget";
  result.seconds = elapsed();
  return result;
}

}  // namespace storesep::fitting
