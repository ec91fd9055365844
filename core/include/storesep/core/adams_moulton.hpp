#pragma once
// Integration and extrapolation of Vol. II Section 3.5 (Figs. 11-14), rebuilt
// from the text because the flow diagrams did not survive OCR (docs/integration.md):
//
// * Runge-Kutta start: passes 1-4 advance half steps (delta t / 2), pass 5 a full
//   step; the derivative history then holds f at t, t - dt, t - 2 dt, t - 3 dt and
//   the fourth-order Adams-Bashforth predictor / Adams-Moulton corrector takes
//   over: two evaluations of the trajectory equations per step.
// * Evaluations after a time advance (predictor point, RK stages) use quadratic
//   extrapolation (Fig. 12) of the last three accepted coefficient values, with
//   their actual (at first uneven) time spacing.
// * Multiple-pass integration (Fig. 13): the aero source is sampled at data
//   points, every K_int integrations (half data cycles for the first four,
//   mirroring the RK start); accepted points in between get pseudo data, a
//   quadratic extrapolation of the tunnel data file (last three data points).
// * STEP (Fig. 14): the data cycle (and the integration step) can be doubled
//   once the derivative, extrapolator and tunnel-data stacks hold values at
//   the doubled spacing.
//
// Time is kept as an integer count of ticks of delta t_o / 2 so that data
// points fall exactly on integration points.
#include <array>
#include <cstdint>
#include <limits>

#include "storesep/core/config.hpp"
#include "storesep/core/integrator.hpp"

namespace storesep::core {

struct AdamsMoultonOptions {
  double dt_s = 0.001;  ///< delta t, integration time increment at start
  int kint = 1;         ///< K_int, integrations per data cycle: 1 or even
  Sampling sampling = Sampling::kDataCycle;
  /// An Adams-Moulton step across which an event function changes sign (an
  /// ejector's stroke cut-off, thrust onset, a lanyard pull: the right-hand
  /// side jumps) is taken again as two Runge-Kutta part steps split at the
  /// event, the module flags latched there, and the derivative history
  /// rebuilt on the post-event solution, so that the scheme stays fourth
  /// order (docs/integration.md, "Events inside a step"). False: the report's scheme, flags latched at the next
  /// integration point (the trajectory then jumps by up to one step of the
  /// discontinuity when an input moves the event past a point).
  bool locate_events = true;
  /// Empty if valid, else what is wrong.
  std::string Validate() const;
};

class AdamsMoultonIntegrator final : public TrajectoryIntegrator {
 public:
  /// Starts at (t0, P0): samples the source there (the first data point) and
  /// evaluates the first derivative. Throws std::invalid_argument for invalid options.
  AdamsMoultonIntegrator(IntegratedSystem* system, const AdamsMoultonOptions& options, double t0,
                         const StateVector& P0);

  /// Restores an integrator from a snapshot written by Save: continues exactly
  /// as the saved one would have.
  AdamsMoultonIntegrator(IntegratedSystem* system, const StateSnapshot& snapshot);

  /// One integration pass. On kNonFinite nothing changes: the integrator stays
  /// at its last good point.
  StepStatus Step() override;

  double t() const override { return t0_ + static_cast<double>(tick_) * tick_s_; }
  const StateVector& P() const override { return P_[p_].v; }
  const StateVector& Pdot() const { return history_[head(history_count_, 0)].f; }
  const Coefficients& C() const override { return C_; }
  bool extrapolated() const override { return extrapolated_; }
  bool at_data_point() const override { return tick_ == last_data_tick_; }
  std::int64_t pass() const override { return npass_; }
  double dt() const override { return static_cast<double>(step_ticks_) * tick_s_; }
  int kint() const { return static_cast<int>(data_ticks_ / step_ticks_); }
  double data_cycle() const { return static_cast<double>(data_ticks_) * tick_s_; }
  /// Time resolution of the integrator's clock (half the initial step), s.
  double tick_s() const override { return tick_s_; }

  /// Fig. 14: true if the data cycle (and with `both` the integration step)
  /// may be doubled now: at a data point, after the start, with the stacks
  /// holding values at the doubled spacing.
  bool CanDouble(bool both) const override;
  /// Doubles the data cycle, and the integration step too if `both`.
  /// Precondition: CanDouble(both).
  void Double(bool both) override;

  /// The state correction at the current point (after the start only): the
  /// state and the older history are corrected, the derivative at the point
  /// evaluated again at the corrected state with the current coefficients.
  bool CorrectCurrent(const AeroSample& sample) override;

  /// Everything needed to continue exactly, under keys "am.*".
  void Save(StateSnapshot* snapshot) const override;

  /// True: every accepted point's derivative is the last evaluation of the
  /// step that accepted it (or of CorrectCurrent), at exactly (t(), P()).
  bool last_derivative_at_current() const override { return last_derivative_at_current_; }

 private:
  static constexpr int kHistory = 16;  ///< derivative history depth (>= 7 at even spacing)
  /// Slots of the derivative ring: twice the depth, so that the slot a step
  /// evaluates its derivative into is never one of the kHistory newest, which
  /// stay intact if the step fails.
  static constexpr int kHistorySlots = 2 * kHistory;
  static constexpr int kStack = 5;     ///< extrapolator / tunnel-data stack depth
  /// Passes of the Runge-Kutta start (1-4 half steps, 5 a full step). State
  /// corrections are not applied to them (App. L: "If (NPASS <= 5)" bypass).
  static constexpr std::int64_t kStartPasses = 5;

  struct Derivative {
    std::int64_t tick = 0;
    StateVector f;
  };
  struct CoefficientValue {
    std::int64_t tick = 0;
    double t = 0.0;  ///< TickTime(tick), s
    Coefficients c;
  };
  /// One of the report's stacks, newest first ((C)_i, (C)_i-1, ...). Each
  /// entry is stored twice in a ring of 2 kStack slots, so that a push writes
  /// one entry instead of moving the others and entry i is slots[head + i].
  /// Push also forms the Lagrange denominators of the newest three values
  /// (Extrapolate), once per push rather than once per extrapolation.
  struct CoefficientStack {
    std::array<CoefficientValue, 2 * kStack> slots{};
    std::size_t head = 0;  ///< unsigned, so that slots[head + i] folds to one base address
    int count = 0;
    double d_linear = 0.0;          ///< t0 - t1, while count is 2
    double d0 = 0.0, d1 = 0.0, d2 = 0.0;  ///< (t0 - t1)(t0 - t2), (t1 - t0)(t1 - t2), (t2 - t0)(t2 - t1)
    const CoefficientValue& operator[](int i) const {
      return slots[head + static_cast<std::size_t>(i)];
    }
    void Push(std::int64_t tick, double t, const Coefficients& c);
    bool Has(std::int64_t tick) const;
  };

  static_assert((kHistorySlots & (kHistorySlots - 1)) == 0, "head() masks by kHistorySlots - 1");
  /// Slot of the entry `back` places before the newest (0 <= back < count):
  /// a mask, not a signed %, since this runs several times a step.
  static int head(int count, int back) { return (count - 1 - back) & (kHistorySlots - 1); }
  /// The slot the next accepted point's derivative goes to.
  static int next_slot(int count) { return count & (kHistorySlots - 1); }
  /// IntegratedSystem::CorrectState with the whole derivative history; true if P changed.
  bool Correct(double t, const AeroSample& sample, StateVector* P);
  const StateVector* FindDerivative(std::int64_t tick) const;
  /// The ring slot of the history entry at `tick`, -1 if none.
  int FindSlot(std::int64_t tick) const;
  /// After a located event at (t_event, P_event) with derivative f_event
  /// (the new right-hand side): the history entries at t, t - dt, t - 2 dt
  /// rebuilt on the post-event solution, older ones dropped.
  void RebuildHistory(double t_event, const StateVector& P_event, const StateVector& f_event);
  /// Tick of a dropped history entry: older than any, found by no search.
  static constexpr std::int64_t kDropped = std::numeric_limits<std::int64_t>::min();
  Coefficients StageCoefficients(double t, const StateVector& P);
  /// The coefficients the event functions at (t, P) need: StageCoefficients,
  /// or none (nothing sampled) where they depend on none.
  Coefficients EventCoefficients(double t, const StateVector& P);
  static Coefficients Extrapolate(const CoefficientStack& stack, double t);
  StepStatus RungeKutta(std::int64_t h_ticks);
  StepStatus AdamsMoulton();
  /// One classical Runge-Kutta step of h (s, any length) from (t, P) with
  /// derivative f there; stage coefficients as StageCoefficients. The start's
  /// passes (RungeKutta) and the part steps of SplitAtEvent.
  StateVector RungeKuttaPart(double t, const StateVector& P, const StateVector& f, double h);
  /// locate_events: the step to t + h is taken again as Runge-Kutta part
  /// steps split at the events in it (latched there), starting from the
  /// event functions `g_start` at the current point; `next` becomes its end
  /// and the derivative history moves onto the new right-hand side. True if
  /// an event was located.
  bool SplitAtEvent(double h, StateVector* next, const double* g_start);
  static constexpr int kMaxEvents = 32;  ///< event functions the check handles
  /// Accepts the integrated state the caller left in the spare state buffer.
  StepStatus Accept(std::int64_t tick);
  void Push(CoefficientStack* stack, std::int64_t tick, const Coefficients& c) const {
    stack->Push(tick, TickTime(tick), c);
  }
  double TickTime(std::int64_t tick) const { return t0_ + static_cast<double>(tick) * tick_s_; }
  /// The state buffer that is not the current point: where a step puts its
  /// result, made current by flipping p_ once the step is accepted.
  StateVector& spare() { return P_[p_ ^ 1].v; }
  /// A buffer of P_ as Eigen's aligned map: an assignment through it unrolls
  /// with aligned stores, where one into the member as a StateVector (a type
  /// Eigen does not align) peels and loops at run time (about 50 more
  /// instructions per assignment, callgrind).
  static Eigen::Map<StateVector, Eigen::Aligned16> Aligned(StateVector* v) {
    return Eigen::Map<StateVector, Eigen::Aligned16>(v->data());
  }

  IntegratedSystem* system_;
  Sampling sampling_ = Sampling::kDataCycle;
  bool locate_events_ = true;
  /// Event functions at the last step's predicted state (events_[events_slot_])
  /// and the next step's (the other), and the tick the former stand for
  /// (-1: evaluate afresh). Not saved: a restored run evaluates them.
  std::array<std::array<double, kMaxEvents>, 2> events_{};
  int events_slot_ = 0;
  std::int64_t events_tick_ = -1;
  double t0_ = 0.0;
  double tick_s_ = 0.0;
  std::int64_t tick_ = 0;
  std::int64_t step_ticks_ = 2;   ///< delta t in ticks
  std::int64_t data_ticks_ = 2;   ///< Delta t (data cycle) in ticks
  std::int64_t npass_ = 0;        ///< NPASS
  std::int64_t data_count_ = 0;   ///< data points taken
  std::int64_t last_data_tick_ = 0;
  std::int64_t next_data_tick_ = 0;
  /// A state on a 16-byte boundary (see Aligned).
  struct alignas(16) AlignedState {
    StateVector v = StateVector::Zero();
  };
  static_assert(sizeof(AlignedState) % 16 == 0, "both buffers of P_ on 16-byte boundaries");
  std::array<AlignedState, 2> P_{};  ///< the current point P_[p_] and the spare buffer
  int p_ = 0;
  Coefficients C_;
  bool extrapolated_ = false;
  bool last_derivative_at_current_ = false;
  std::array<Derivative, kHistorySlots> history_{};
  int history_count_ = 0;
  CoefficientStack extrapolator_;  ///< Section 3.3 extrapolator file
  CoefficientStack tunnel_;        ///< Section 3.3 tunnel data file
};

}  // namespace storesep::core
