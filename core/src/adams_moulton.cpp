#include "storesep/core/adams_moulton.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include <fmt/core.h>

namespace storesep::core {

namespace {

// x - x is 0 for a finite x and NaN for an infinite or NaN one, so the sum is
// 0 exactly when every element is finite: one vectorised pass, where Eigen's
// allFinite compares element by element (a fifth of the integrator's own
// instructions per step, measured with callgrind).
bool AllFinite(const StateVector& v) { return (v - v).sum() == 0.0; }
/// The same for the six coefficients, without the branch per coefficient of
/// Coefficients::AllFinite.
bool AllFinite(const Coefficients& c) {
  const double even = (c.CN - c.CN) + (c.CA - c.CA) + (c.Cm - c.Cm);
  const double odd = (c.CY - c.CY) + (c.Cl - c.Cl) + (c.Cn - c.Cn);
  return even + odd == 0.0;
}

std::vector<double> ToVector(const Coefficients& c) {
  const auto a = c.ToArray();
  return {a.begin(), a.end()};
}

}  // namespace

std::string AdamsMoultonOptions::Validate() const {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    return fmt::format("integration step dt_s must be positive and finite (got {})", dt_s);
  }
  if (kint < 1 || (kint != 1 && kint % 2 != 0)) {
    return fmt::format("K_int must be 1 or an even number (Vol. II Fig. 13), got {}", kint);
  }
  return {};
}

AdamsMoultonIntegrator::AdamsMoultonIntegrator(IntegratedSystem* system,
                                               const AdamsMoultonOptions& options, double t0,
                                               const StateVector& P0)
    : system_(system), sampling_(options.sampling), locate_events_(options.locate_events), t0_(t0) {
  if (const std::string why = options.Validate(); !why.empty()) throw std::invalid_argument(why);
  tick_s_ = 0.5 * options.dt_s;
  step_ticks_ = 2;
  data_ticks_ = step_ticks_ * options.kint;
  // The first data point is at release.
  const AeroSample s = system_->Sample(t0_, P0);
  P_[p_].v = P0;
  C_ = s.coefficients;
  extrapolated_ = s.extrapolated;
  system_->Derivative(t0_, P_[p_].v, C_, &history_[0].f);
  history_[0].tick = 0;
  history_count_ = 1;
  last_derivative_at_current_ = true;
  Push(&extrapolator_, 0, C_);
  Push(&tunnel_, 0, C_);
  data_count_ = 1;
  last_data_tick_ = 0;
  next_data_tick_ = data_ticks_ / 2;  // half data cycles first, Section 3.3
}

void AdamsMoultonIntegrator::CoefficientStack::Push(std::int64_t tick, double t,
                                                    const Coefficients& c) {
  // Newest first: (C)_i, (C)_i-1, (C)_i-2, ... as the report's stacks.
  head = head == 0 ? kStack - 1 : head - 1;
  for (const std::size_t slot : {head, head + kStack}) {
    CoefficientValue& v = slots[slot];
    v.tick = tick;
    v.t = t;
    v.c = c;
  }
  if (count < kStack) ++count;
  const CoefficientStack& s = *this;
  if (count == 2) d_linear = s[0].t - s[1].t;
  if (count < 3) return;
  // y - x is exactly -(x - y) in IEEE arithmetic, so three differences give
  // all three denominators bit for bit as the Lagrange form writes them.
  const double d01 = s[0].t - s[1].t, d02 = s[0].t - s[2].t, d12 = s[1].t - s[2].t;
  d0 = d01 * d02;     // (t0 - t1)(t0 - t2)
  d1 = -(d01 * d12);  // (t1 - t0)(t1 - t2)
  d2 = d02 * d12;     // (t2 - t0)(t2 - t1)
}

bool AdamsMoultonIntegrator::CoefficientStack::Has(std::int64_t tick) const {
  for (int i = 0; i < count; ++i) {
    if ((*this)[i].tick == tick) return true;
  }
  return false;
}

int AdamsMoultonIntegrator::FindSlot(std::int64_t tick) const {
  const int n = std::min(history_count_, kHistory);
  for (int back = 0; back < n; ++back) {
    const int slot = head(history_count_, back);
    if (history_[slot].tick == tick) return slot;
    if (history_[slot].tick < tick) break;
  }
  return -1;
}

const StateVector* AdamsMoultonIntegrator::FindDerivative(std::int64_t tick) const {
  const int slot = FindSlot(tick);
  return slot < 0 ? nullptr : &history_[slot].f;
}

Coefficients AdamsMoultonIntegrator::Extrapolate(const CoefficientStack& stack, double t) {
  // Quadratic extrapolation through the newest three values at their actual
  // times (Fig. 12; the report's special constants for passes 4 and 5 are this
  // Lagrange form for the uneven spacing of the start). Fewer values at the
  // start: linear through two, constant through one. The denominators
  // (t0 - t1)(t0 - t2), ... are the stack's, formed by its Push.
  if (stack.count == 1) return stack[0].c;
  const double t0 = stack[0].t, t1 = stack[1].t;
  if (stack.count == 2) {
    const double w0 = (t - t1) / stack.d_linear;
    return w0 * stack[0].c + (1.0 - w0) * stack[1].c;
  }
  const double t2 = stack[2].t;
  const double w0 = (t - t1) * (t - t2) / stack.d0;
  const double w1 = (t - t0) * (t - t2) / stack.d1;
  const double w2 = (t - t0) * (t - t1) / stack.d2;
  return w0 * stack[0].c + w1 * stack[1].c + w2 * stack[2].c;
}

Coefficients AdamsMoultonIntegrator::StageCoefficients(double t, const StateVector& P) {
  if (sampling_ == Sampling::kContinuous) return system_->Sample(t, P).coefficients;
  return Extrapolate(extrapolator_, t);
}

Coefficients AdamsMoultonIntegrator::EventCoefficients(double t, const StateVector& P) {
  return system_->EventsUseCoefficients() ? StageCoefficients(t, P) : Coefficients{};
}

StepStatus AdamsMoultonIntegrator::Step() {
  // Passes 1-4: RK half steps; pass 5: RK full step; then Adams-Moulton (Fig. 11).
  if (npass_ < 4) return RungeKutta(step_ticks_ / 2);
  if (npass_ == 4) return RungeKutta(step_ticks_);
  return AdamsMoulton();
}

StepStatus AdamsMoultonIntegrator::RungeKutta(std::int64_t h_ticks) {
  const double h = static_cast<double>(h_ticks) * tick_s_;
  last_derivative_at_current_ = false;
  Aligned(&spare()) = RungeKuttaPart(t(), P_[p_].v, history_[head(history_count_, 0)].f, h);
  return Accept(tick_ + h_ticks);
}

StepStatus AdamsMoultonIntegrator::AdamsMoulton() {
  const double h = dt();
  // f at t, t - dt, t - 2 dt, t - 3 dt: the newest four entries, except just
  // after STEP doubled dt (then the history holds them further apart).
  const Derivative& d0 = history_[head(history_count_, 0)];
  const Derivative& d1 = history_[head(history_count_, 1)];
  const Derivative& d2 = history_[head(history_count_, 2)];
  const Derivative& d3 = history_[head(history_count_, 3)];
  const StateVector *f0 = &d0.f, *f1 = &d1.f, *f2 = &d2.f, *f3 = &d3.f;
  if (history_count_ < 4 || d0.tick != tick_ || d1.tick != tick_ - step_ticks_ ||
      d2.tick != tick_ - 2 * step_ticks_ || d3.tick != tick_ - 3 * step_ticks_) {
    f0 = FindDerivative(tick_);
    f1 = FindDerivative(tick_ - step_ticks_);
    f2 = FindDerivative(tick_ - 2 * step_ticks_);
    f3 = FindDerivative(tick_ - 3 * step_ticks_);
  }
  // Broken invariant, not a user error: the start and STEP keep this history.
  if (!f0 || !f1 || !f2 || !f3) {
    throw std::logic_error("Adams-Moulton derivative history incomplete at t = " +
                           std::to_string(t()));
  }
  const StateVector& P = P_[p_].v;
  // Predictor (fourth-order Adams-Bashforth), into the spare buffer: the
  // corrector overwrites it.
  StateVector& next = spare();
  Aligned(&next) = P + (h / 24.0) * (55.0 * *f0 - 59.0 * *f1 + 37.0 * *f2 - 9.0 * *f3);
  const double t_next = t() + h;
  StateVector fp;
  last_derivative_at_current_ = false;
  const Coefficients C_next = StageCoefficients(t_next, next);
  system_->Derivative(t_next, next, C_next, &fp);
  // Events (locate_events): the event functions at the predicted state, from
  // the predictor derivative's own conversion, against those of the step
  // before (at its predicted state; evaluated afresh after a split, a
  // correction or a restore). A sign change: the step is split at the event.
  // (Nothing of this runs once no event can happen any more.)
  bool check = false, event = false;
  if (locate_events_) {
    const int m = system_->EventCount();
    check = m > 0 && system_->EventsPending(t());
    if (check) {
      if (m > kMaxEvents) throw std::logic_error("Adams-Moulton: more event functions than it checks");
      double* g_next = events_[events_slot_ ^ 1].data();
      if (!system_->EventsAtLastDerivative(t_next, C_next, g_next)) {
        system_->Events(t_next, next, C_next, g_next);
      }
      double* g_now = events_[events_slot_].data();
      if (events_tick_ != tick_) system_->Events(t(), P, C_, g_now);
      for (int i = 0; i < m && !event; ++i) event = (g_now[i] < 0.0) != (g_next[i] < 0.0);
    } else {
      events_tick_ = -1;
    }
  }
  // Corrector (fourth-order Adams-Moulton).
  Aligned(&next) = P + (h / 24.0) * (9.0 * fp + 19.0 * *f0 - 5.0 * *f1 + *f2);
  if (check) {
    const bool split = event && SplitAtEvent(h, &next, events_[events_slot_].data());
    events_slot_ ^= 1;
    events_tick_ = split ? -1 : tick_ + step_ticks_;
  }
  return Accept(tick_ + step_ticks_);
}

StateVector AdamsMoultonIntegrator::RungeKuttaPart(double t, const StateVector& P,
                                                   const StateVector& f, double h) {
  StateVector k2, k3, k4;
  const StateVector P2 = P + 0.5 * h * f;
  system_->Derivative(t + 0.5 * h, P2, StageCoefficients(t + 0.5 * h, P2), &k2);
  const StateVector P3 = P + 0.5 * h * k2;
  system_->Derivative(t + 0.5 * h, P3, StageCoefficients(t + 0.5 * h, P3), &k3);
  const StateVector P4 = P + h * k3;
  system_->Derivative(t + h, P4, StageCoefficients(t + h, P4), &k4);
  return P + (h / 6.0) * (f + 2.0 * k2 + 2.0 * k3 + k4);
}

bool AdamsMoultonIntegrator::SplitAtEvent(double h, StateVector* next, const double* g_start) {
  constexpr int kMaxSplits = 4;  // events located in one step; more are latched at its end
  const int m = system_->EventCount();
  const Derivative& newest = history_[head(history_count_, 0)];
  if (newest.tick != tick_) return false;  // no derivative at the current point
  const double t0 = t(), t_end = t0 + h;
  const StateVector P0 = P_[p_].v;
  const StateVector f0 = newest.f;
  // Event functions at the part's start (the current point first) and at
  // the step's end as the part's right-hand side reaches it, with the
  // switches held on their side at the part's start and the stages'
  // coefficients (StageCoefficients: sampled where the run samples
  // continuously, a model; extrapolated with data-cycle sampling, where a rig
  // would be asked to move).
  std::array<double, kMaxEvents> ga{}, gb{}, g{};
  std::copy(g_start, g_start + m, ga.begin());
  double ta = t0;
  StateVector Pa = P0, fa = f0, Pb;
  int splits = 0;
  for (;; ++splits) {
    system_->HoldSwitches(true, ta);
    Pb = RungeKuttaPart(ta, Pa, fa, t_end - ta);
    system_->Events(t_end, Pb, EventCoefficients(t_end, Pb), gb.data());
    system_->HoldSwitches(false, ta);
    int which = -1;
    double first = 2.0;  // fraction of the part at which the first sign change lies (linear)
    for (int i = 0; i < m; ++i) {
      if ((ga[i] < 0.0) == (gb[i] < 0.0)) continue;
      const double at = ga[i] / (ga[i] - gb[i]);
      if (at < first) first = at, which = i;
    }
    if (which < 0 || splits == kMaxSplits) break;
    // The part step's length s hr with g_which at its end on gb's side, s
    // as small as that allows: Illinois regula falsi on [lo, hi], each trial
    // one Runge-Kutta part step from the part's start, the switches held (a
    // self-switching force would otherwise switch at a stage, by an amount
    // that jumps as the root moves past the stage). A located event within
    // 1e-9 of the part (1e-12 s at dt = 1 ms).
    const double hr = t_end - ta;
    const bool crossed_negative = gb[which] < 0.0;
    double lo = 0.0, hi = 1.0, g_lo = ga[which], g_hi = gb[which];
    StateVector P_hi = Pb;
    int kept = 0;  // +1: hi moved last, -1: lo moved last
    system_->HoldSwitches(true, ta);
    for (int it = 0; it < 40 && hi - lo > 1e-9; ++it) {
      double s = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
      if (!(s > lo && s < hi)) s = 0.5 * (lo + hi);
      const StateVector Ps = RungeKuttaPart(ta, Pa, fa, s * hr);
      system_->Events(ta + s * hr, Ps, EventCoefficients(ta + s * hr, Ps), g.data());
      if ((g[which] < 0.0) == crossed_negative) {
        hi = s, g_hi = g[which], P_hi = Ps;
        if (kept == 1) g_lo *= 0.5;
        kept = 1;
      } else {
        lo = s, g_lo = g[which];
        if (kept == -1) g_hi *= 0.5;
        kept = -1;
      }
    }
    system_->HoldSwitches(false, ta);
    // Latch at the event; the rest of the step starts there on the new
    // right-hand side.
    ta += hi * hr;
    const Coefficients Ca = StageCoefficients(ta, P_hi);
    system_->Latch(ta, P_hi, Ca);
    Pa = P_hi;
    system_->Derivative(ta, Pa, Ca, &fa);
    system_->Events(ta, Pa, Ca, ga.data());
  }
  if (splits == 0) return false;  // the Runge-Kutta step did not see the predictor's event
  *next = Pb;
  RebuildHistory(ta, Pa, fa);
  last_derivative_at_current_ = false;
  return true;
}

void AdamsMoultonIntegrator::RebuildHistory(double t_event, const StateVector& P_event,
                                            const StateVector& f_event) {
  // The next predictors reach back to t, t - dt and t - 2 dt. Their
  // derivatives must lie on the post-event solution continued backwards, not
  // on the pre-event branch: shifted by one constant they would miss its kink
  // (the velocity differs by delta_a (t_k - t_e)) and the scheme would be
  // second order through the event. So the history is rebuilt by classical
  // Runge-Kutta part steps backwards from the event (switches held on their
  // new side), and the older entries are dropped (STEP waits for new ones).
  system_->HoldSwitches(true, t_event);
  double t_back = t_event;
  StateVector P = P_event, f = f_event;
  for (int k = 0; k < 3; ++k) {
    const std::int64_t tick = tick_ - k * step_ticks_;
    const double t_k = TickTime(tick);
    P = RungeKuttaPart(t_back, P, f, t_k - t_back);
    system_->Derivative(t_k, P, StageCoefficients(t_k, P), &f);
    t_back = t_k;
    const int slot = FindSlot(tick);
    // Broken invariant: the Adams-Moulton step just taken read these three.
    if (slot < 0) throw std::logic_error("Adams-Moulton derivative history incomplete at an event");
    history_[slot].f = f;
  }
  system_->HoldSwitches(false, t_event);
  const std::int64_t oldest_kept = tick_ - 2 * step_ticks_;
  const int n = std::min(history_count_, kHistory);
  for (int back = 0; back < n; ++back) {
    Derivative& d = history_[head(history_count_, back)];
    if (d.tick < oldest_kept) d.tick = kDropped;
  }
}

StepStatus AdamsMoultonIntegrator::Accept(std::int64_t tick) {
  // The integrated state, corrected in place if a sample corrects it: the
  // spare buffer becomes the current point only if the step is accepted.
  StateVector& P = spare();
  if (!AllFinite(P)) return StepStatus::kNonFinite;
  const double t = TickTime(tick);
  const bool data = tick == next_data_tick_;
  Coefficients C;
  bool extrapolated = extrapolated_;
  if (data || sampling_ == Sampling::kContinuous) {
    const AeroSample s = system_->Sample(t, P);
    C = s.coefficients;
    extrapolated = s.extrapolated;
    // A data point's state correction (App. L: the simulated roll set to the
    // model's, "just after input processing"), before the derivative at this
    // point, so that the derivative is the corrected state's. This point is
    // pass npass_ + 1; none during the start.
    if (data && npass_ >= kStartPasses && s.roll_override_rad) Correct(t, s, &P);
  } else {
    C = Extrapolate(tunnel_, t);  // pseudo data, Fig. 13
  }
  if (!AllFinite(C)) return StepStatus::kNonFinite;
  // Straight into the ring, in a slot that is not one of the kHistory newest.
  Derivative& newest = history_[next_slot(history_count_)];
  system_->Derivative(t, P, C, &newest.f);
  if (!AllFinite(newest.f)) return StepStatus::kNonFinite;

  tick_ = tick;
  p_ ^= 1;
  last_derivative_at_current_ = true;
  C_ = C;
  extrapolated_ = extrapolated;
  newest.tick = tick;
  ++history_count_;
  extrapolator_.Push(tick, t, C);
  if (data) {
    tunnel_.Push(tick, t, C);
    ++data_count_;
    last_data_tick_ = tick;
    next_data_tick_ = tick + (data_count_ <= 4 ? data_ticks_ / 2 : data_ticks_);
  }
  ++npass_;
  return StepStatus::kOk;
}

bool AdamsMoultonIntegrator::Correct(double t, const AeroSample& sample, StateVector* P) {
  events_tick_ = -1;  // a corrected state: its event functions afresh
  std::array<StateVector*, kHistory> history{};
  const int n = std::min(history_count_, kHistory);
  for (int back = 0; back < n; ++back) {
    history[static_cast<std::size_t>(back)] = &history_[head(history_count_, back)].f;
  }
  return system_->CorrectState(t, sample, P, history.data(), n);
}

bool AdamsMoultonIntegrator::CorrectCurrent(const AeroSample& sample) {
  if (npass_ <= kStartPasses) return false;  // the current point is pass npass_
  // The current derivative is evaluated again below; everything else is
  // corrected in place, so work on copies until the derivative is finite.
  const std::array<Derivative, kHistorySlots> saved = history_;
  StateVector& P = spare();
  P = P_[p_].v;
  if (!Correct(t(), sample, &P)) return false;
  StateVector f;
  last_derivative_at_current_ = false;
  system_->Derivative(t(), P, C_, &f);
  if (!AllFinite(f)) {
    history_ = saved;  // nothing changes
    return false;
  }
  p_ ^= 1;
  last_derivative_at_current_ = true;
  history_[head(history_count_, 0)].f = f;
  return true;
}

bool AdamsMoultonIntegrator::CanDouble(bool both) const {
  if (npass_ < 5 || !at_data_point() || data_count_ < 5) return false;
  const std::int64_t new_step = both ? 2 * step_ticks_ : step_ticks_;
  // Derivative history for the predictor at the new step.
  for (int k = 0; k < 4; ++k) {
    if (!FindDerivative(tick_ - k * new_step)) return false;
  }
  for (int k = 0; k < 3; ++k) {
    if (!extrapolator_.Has(tick_ - k * new_step)) return false;
    if (!tunnel_.Has(tick_ - k * 2 * data_ticks_)) return false;
  }
  return true;
}

void AdamsMoultonIntegrator::Double(bool both) {
  if (!CanDouble(both)) throw std::logic_error("STEP: interval doubled before the stacks allow it");
  if (both) step_ticks_ *= 2;
  // Keep only the stack entries on the doubled spacing, newest first.
  auto prune = [](CoefficientStack* stack, std::int64_t now, std::int64_t spacing) {
    std::array<CoefficientValue, kStack> kept{};
    int n = 0;
    for (int i = 0; i < stack->count; ++i) {
      if ((now - (*stack)[i].tick) % spacing == 0) kept[static_cast<std::size_t>(n++)] = (*stack)[i];
    }
    *stack = CoefficientStack{};
    for (int i = n - 1; i >= 0; --i) {
      const CoefficientValue& v = kept[static_cast<std::size_t>(i)];
      stack->Push(v.tick, v.t, v.c);
    }
  };
  prune(&extrapolator_, tick_, step_ticks_);
  prune(&tunnel_, tick_, 2 * data_ticks_);
  data_ticks_ *= 2;
  next_data_tick_ = tick_ + data_ticks_;
}

void AdamsMoultonIntegrator::Save(StateSnapshot* s) const {
  s->strings["am.method"] = "adams-moulton";
  s->strings["am.sampling"] = sampling_ == Sampling::kContinuous ? "continuous" : "data_cycle";
  s->reals["am.t0_s"] = {t0_};
  s->reals["am.tick_s"] = {tick_s_};
  s->integers["am.tick"] = tick_;
  s->integers["am.step_ticks"] = step_ticks_;
  s->integers["am.data_ticks"] = data_ticks_;
  s->integers["am.npass"] = npass_;
  s->integers["am.data_count"] = data_count_;
  s->integers["am.last_data_tick"] = last_data_tick_;
  s->integers["am.next_data_tick"] = next_data_tick_;
  s->integers["am.extrapolated"] = extrapolated_ ? 1 : 0;
  s->integers["am.locate_events"] = locate_events_ ? 1 : 0;
  s->reals["am.P"] = std::vector<double>(P().data(), P().data() + kStateSize);
  s->reals["am.C"] = ToVector(C_);
  // Derivative history, oldest first: ticks and f rows.
  const int n = std::min(history_count_, kHistory);
  std::vector<double> ticks, f;
  for (int back = n - 1; back >= 0; --back) {
    const Derivative& d = history_[head(history_count_, back)];
    if (d.tick == kDropped) continue;
    ticks.push_back(static_cast<double>(d.tick));
    f.insert(f.end(), d.f.data(), d.f.data() + kStateSize);
  }
  s->reals["am.history_ticks"] = ticks;
  s->reals["am.history_f"] = f;
  auto save_stack = [&](const char* name, const CoefficientStack& st) {
    std::vector<double> t, c;
    for (int i = 0; i < st.count; ++i) {
      t.push_back(static_cast<double>(st[i].tick));
      const auto a = st[i].c.ToArray();
      c.insert(c.end(), a.begin(), a.end());
    }
    s->reals[std::string(name) + "_ticks"] = t;
    s->reals[std::string(name) + "_C"] = c;
  };
  save_stack("am.extrapolator", extrapolator_);
  save_stack("am.tunnel", tunnel_);
}

AdamsMoultonIntegrator::AdamsMoultonIntegrator(IntegratedSystem* system, const StateSnapshot& s)
    : system_(system) {
  auto real = [&](const std::string& key) -> const std::vector<double>& {
    const auto it = s.reals.find(key);
    if (it == s.reals.end()) throw std::runtime_error("snapshot lacks " + key);
    return it->second;
  };
  auto integer = [&](const std::string& key) {
    const auto it = s.integers.find(key);
    if (it == s.integers.end()) throw std::runtime_error("snapshot lacks " + key);
    return it->second;
  };
  const auto method = s.strings.find("am.method");
  if (method == s.strings.end() || method->second != "adams-moulton") {
    throw std::runtime_error("snapshot is not an Adams-Moulton integrator state");
  }
  sampling_ = s.strings.at("am.sampling") == "continuous" ? Sampling::kContinuous
                                                         : Sampling::kDataCycle;
  t0_ = real("am.t0_s").at(0);
  tick_s_ = real("am.tick_s").at(0);
  tick_ = integer("am.tick");
  step_ticks_ = integer("am.step_ticks");
  data_ticks_ = integer("am.data_ticks");
  npass_ = integer("am.npass");
  data_count_ = integer("am.data_count");
  last_data_tick_ = integer("am.last_data_tick");
  next_data_tick_ = integer("am.next_data_tick");
  extrapolated_ = integer("am.extrapolated") != 0;
  // Snapshots from before the option continue the scheme they were made with.
  const auto locate = s.integers.find("am.locate_events");
  locate_events_ = locate != s.integers.end() && locate->second != 0;
  const auto& P = real("am.P");
  if (P.size() != kStateSize) throw std::runtime_error("snapshot am.P has the wrong size");
  P_[p_].v = Eigen::Map<const StateVector>(P.data());
  const auto& C = real("am.C");
  if (C.size() != Coefficients::kSize) throw std::runtime_error("snapshot am.C has the wrong size");
  C_ = Coefficients{C[0], C[1], C[2], C[3], C[4], C[5]};
  const auto& ticks = real("am.history_ticks");
  const auto& f = real("am.history_f");
  if (f.size() != ticks.size() * kStateSize || ticks.size() > kHistory || ticks.empty()) {
    throw std::runtime_error("snapshot derivative history is malformed");
  }
  history_count_ = 0;
  for (std::size_t i = 0; i < ticks.size(); ++i) {
    history_[static_cast<std::size_t>(next_slot(history_count_))] = {
        static_cast<std::int64_t>(ticks[i]),
        Eigen::Map<const StateVector>(f.data() + i * kStateSize)};
    ++history_count_;
  }
  auto load_stack = [&](const char* name, CoefficientStack* st) {
    const auto& t = real(std::string(name) + "_ticks");
    const auto& c = real(std::string(name) + "_C");
    if (c.size() != t.size() * Coefficients::kSize || t.size() > kStack || t.empty()) {
      throw std::runtime_error(std::string("snapshot ") + name + " is malformed");
    }
    // Saved newest first; pushed oldest first.
    *st = CoefficientStack{};
    for (std::size_t i = t.size(); i-- > 0;) {
      const double* v = c.data() + i * Coefficients::kSize;
      const auto tick = static_cast<std::int64_t>(t[i]);
      st->Push(tick, TickTime(tick), Coefficients{v[0], v[1], v[2], v[3], v[4], v[5]});
    }
  };
  load_stack("am.extrapolator", &extrapolator_);
  load_stack("am.tunnel", &tunnel_);
}

}  // namespace storesep::core
