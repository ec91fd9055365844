#pragma once
// CVODE (SUNDIALS 6.4) behind the trajectory integrator interface: the
// independent cross-check of the Adams-Moulton scheme (Vol. II Section 3.8,
// DESIGN.md section 8). It integrates the identical right-hand side
// (IntegratedSystem::Derivative) with the aero source sampled at every
// evaluation (no extrapolation), by variable-order, variable-step Adams
// (orders 1-12, fixed-point iteration) or BDF (orders 1-5, Newton iteration
// with a dense difference-quotient Jacobian), to the relative and absolute
// tolerances of the deck (docs/crosscheck.md).
//
// Points it returns (Step):
// * data points on the Adams-Moulton data grid: t0 + n (dt/2) with n from an
//   integer counter, at 0, Delta t/2, Delta t, 3 Delta t/2, 2 Delta t, then
//   every Delta t = K_int dt (docs/integration.md), so that the two integrators'
//   records share their times bit for bit;
// * event points: where an event function of IntegratedSystem::Events changes
//   sign (CVodeRootInit), located to CVODE's root tolerance (about
//   100 u (|t| + |h|), u the unit round-off). An event function that is exactly
//   t - t_e (independent of the state, unit slope in t: thrust onset, ejector
//   time cutoffs, ramp start, time breakpoints) is not left to root finding:
//   CVODE's stop time is set just below t_e so that no evaluation of the
//   right-hand side lies at or after t_e, and the point is returned at t_e
//   exactly (at the first double at which the event function is >= 0).
//
// After an event point (and whenever the event functions' values at the
// current point change between two Steps, i.e. Simulation latched module flags)
// the next Step re-initialises CVODE (CVodeReInit) from the current point: no
// step uses history from before the discontinuity.
#include <cstdint>
#include <memory>
#include <string>

#include "storesep/core/config.hpp"
#include "storesep/core/integrator.hpp"

namespace storesep::core {

struct CvodeOptions {
  /// kCvodeAdams or kCvodeBdf.
  IntegratorMethod method = IntegratorMethod::kCvodeAdams;
  /// CVODE's local error test: the weighted RMS norm of the local error
  /// estimate, weights 1 / (rtol |P_i| + atol), must be <= 1.
  double rtol = 1e-10;
  double atol = 1e-12;  ///< in each state's own unit (ft, ft/s, rad/s, 1)
  double dt_s = 0.001;  ///< delta t of the Adams-Moulton run whose data grid is followed
  int kint = 1;         ///< K_int of that run: data cycle = kint * dt_s
  /// Internal steps allowed between two returned points; beyond it Step throws
  /// (CV_TOO_MUCH_WORK) with the time reached.
  long max_steps = 50000;
  /// Empty if valid, else what is wrong.
  std::string Validate() const;
};

class CvodeIntegrator final : public TrajectoryIntegrator {
 public:
  /// Starts at (t0, P0): samples the source there (the first data point).
  /// Throws std::invalid_argument for invalid options, std::runtime_error if
  /// SUNDIALS cannot be set up (the flag name says why).
  CvodeIntegrator(IntegratedSystem* system, const CvodeOptions& options, double t0,
                  const StateVector& P0);
  /// Continues from a snapshot written by Save. This is a cold restart:
  /// CVODE starts afresh at the saved (t, P) with order 1 and a new initial
  /// step, so the continued run agrees with the uninterrupted one to the
  /// tolerances, not bit for bit. The output grid continues exactly. Throws
  /// std::runtime_error for a snapshot that is not a CVODE integrator state.
  CvodeIntegrator(IntegratedSystem* system, const StateSnapshot& snapshot);
  ~CvodeIntegrator() override;
  CvodeIntegrator(const CvodeIntegrator&) = delete;
  CvodeIntegrator& operator=(const CvodeIntegrator&) = delete;

  /// Advances to the next data point or event point, whichever comes first.
  /// Returns kNonFinite (nothing changes) if the right-hand side became
  /// non-finite and CVODE could not step past it. Throws std::runtime_error
  /// naming the SUNDIALS flag (CV_TOO_MUCH_WORK, CV_CONV_FAILURE, ...), the
  /// time reached and CVODE's own message for any other failure; rethrows an
  /// exception raised by the system (an aero source fault) unchanged.
  StepStatus Step() override;

  double t() const override { return t_; }
  const StateVector& P() const override { return P_; }
  const Coefficients& C() const override { return C_; }
  bool extrapolated() const override { return extrapolated_; }
  bool at_data_point() const override { return at_data_; }
  /// CVODE's internal steps so far, summed over re-initialisations.
  std::int64_t pass() const override;
  /// Size of CVODE's last internal step, s.
  double dt() const override { return last_step_s_; }
  double tick_s() const override { return tick_s_; }
  void Save(StateSnapshot* snapshot) const override;

  /// The current point is an event point (a root or a time event).
  bool at_event() const { return at_event_; }
  /// Derivative of CVODE's interpolating polynomial at the current point:
  /// at an event point, the left limit of Pdot (before the discontinuity).
  const StateVector& Pdot_left() const { return Pdot_left_; }
  /// At an event point: Pdot there with the module flags still as they were
  /// before the point (Simulation commits after Step returns). It differs from
  /// the post-commit Pdot where part of the jump waits for a flag latched at
  /// Commit (a restraint release), and equals it where the right-hand side
  /// itself switches (an ejector force that is zero past the cutoff stroke).
  const StateVector& Pdot_event() const { return Pdot_event_; }
  /// Right-hand-side evaluations made by CVODE (including Jacobian difference
  /// quotients for BDF), summed over re-initialisations.
  std::int64_t rhs_evaluations() const;
  /// Event points returned so far.
  std::int64_t events() const { return event_count_; }
  /// CVODE re-initialisations so far.
  std::int64_t restarts() const { return restart_count_; }
  IntegratorMethod method() const { return options_.method; }

 private:
  struct Sundials;  // SUNDIALS objects and callbacks, core/src/cvode_integrator.cpp

  void Setup();
  void Restart();
  void FindTimeEvent();
  StepStatus Finish(double t, const StateVector& P, bool data, bool event);
  /// CVode towards t_target: its flag (>= 0), or -1 if the right-hand side
  /// became non-finite; throws for any other failure.
  int Advance(double t_target, double* tret);
  /// Re-integrates the interval [t_a, t_r] that ended at a root so that no
  /// step straddles the jump, and returns the event point.
  StepStatus ResolveRoot(double t_a, const StateVector& P_a, double t_r, double t_data);
  bool EventsChanged();
  double TickTime(std::int64_t tick) const { return t0_ + static_cast<double>(tick) * tick_s_; }

  IntegratedSystem* system_;
  CvodeOptions options_;
  double t0_ = 0.0;
  double tick_s_ = 0.0;
  std::int64_t data_ticks_ = 2;  ///< Delta t in ticks
  std::int64_t data_count_ = 0;
  std::int64_t last_data_tick_ = 0;
  std::int64_t next_data_tick_ = 0;
  double t_ = 0.0;
  StateVector P_ = StateVector::Zero();
  StateVector Pdot_left_ = StateVector::Zero();
  StateVector Pdot_event_ = StateVector::Zero();
  Coefficients C_;
  bool extrapolated_ = false;
  bool at_data_ = true;
  bool at_event_ = false;
  bool needs_restart_ = true;
  double last_step_s_ = 0.0;
  /// The next event time of a t - t_e event function, or +infinity.
  double time_event_s_ = 0.0;
  std::int64_t steps_before_ = 0;  ///< internal steps before the last re-initialisation
  std::int64_t rhs_before_ = 0;
  std::int64_t event_count_ = 0;
  std::int64_t restart_count_ = 0;
  std::unique_ptr<Sundials> s_;
};

}  // namespace storesep::core
