#include "storesep/core/cvode_integrator.hpp"

#include <cvode/cvode.h>
#include <fmt/core.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

namespace storesep::core {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kEpsilon = std::numeric_limits<double>::epsilon();

/// Intervals at most this long (relative to max(1, |t|)) are not handed to
/// CVODE, which refuses an output time within two round-offs of the current
/// time (CV_TOO_CLOSE); the point is reached by one Euler step instead, whose
/// error (interval^2 |Pddot| / 2, below 1e-28 |Pddot|) is far below round-off.
constexpr double kTinyInterval = 8.0 * kEpsilon;

/// Offset in time, s, at which an event function is probed for the form
/// t - t_e (the slope test divides by the offset actually represented,
/// (t + kProbeDt) - t).
constexpr double kProbeDt = 1.0 / 1024.0;

/// Non-finite right-hand sides tolerated within one Step before CVODE is told
/// the failure is unrecoverable (each retry cuts the step by at least 4).
constexpr int kMaxNonFinite = 30;

/// How far below a located root the re-integration stops (relative to
/// max(1, |t|)), s: far more than CVODE's root tolerance (100 u (|t| + |h|))
/// and than the time equivalent of its local error, so that no evaluation of
/// the re-integration reaches the event; small enough that following the
/// pre-event derivative across it (error tau^2 |Pddot| / 2, below 1e-16 in
/// the states) is exact to round-off.
constexpr double kRewindMargin = 1e-9;

std::string FlagName(long flag) {
  char* name = CVodeGetReturnFlagName(flag);  // allocated with malloc by SUNDIALS
  std::string out = name ? name : fmt::format("flag {}", flag);
  std::free(name);
  return out;
}

const char* MethodKey(IntegratorMethod m) { return IntegratorMethodName(m); }

}  // namespace

// ---------------------------------------------------------------------------
// SUNDIALS objects and the C callbacks.

struct CvodeIntegrator::Sundials {
  IntegratedSystem* system = nullptr;
  SUNContext ctx = nullptr;
  N_Vector y = nullptr;
  N_Vector dky = nullptr;
  void* mem = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  SUNNonlinearSolver NLS = nullptr;
  int event_count = 0;
  std::vector<double> g_end;    ///< event functions at the last returned point, before Commit
  std::vector<double> g_probe;  ///< scratch, sized once
  std::vector<double> g_probe2;
  std::vector<double> g_probe3;
  std::vector<double> time_candidates;  ///< FindTimeEvent: t - g of each t - t_e function
  std::vector<int> roots_found;         ///< CVodeGetRootInfo: +1 rising, -1 falling, 0 not found
  bool g_end_valid = false;
  std::int64_t rhs_count = 0;
  bool nonfinite = false;    ///< the right-hand side or an event function was non-finite
  int nonfinite_count = 0;   ///< non-finite right-hand sides in this Step
  bool abort = false;        ///< a callback failed for good: end the CVode call
  std::exception_ptr error;  ///< an exception the system raised inside a callback
  std::string message;       ///< CVODE's last error or warning message

  ~Sundials() {
    if (mem) CVodeFree(&mem);
    if (NLS) SUNNonlinSolFree(NLS);
    if (LS) SUNLinSolFree(LS);
    if (A) SUNMatDestroy(A);
    if (dky) N_VDestroy(dky);
    if (y) N_VDestroy(y);
    if (ctx) SUNContext_Free(&ctx);
  }

  static Eigen::Map<StateVector> View(N_Vector v) {
    return Eigen::Map<StateVector>(N_VGetArrayPointer(v));
  }

  static int Rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* user) {
    auto* s = static_cast<Sundials*>(user);
    ++s->rhs_count;
    try {
      const StateVector P = View(y);
      StateVector f;
      if (P.allFinite()) {
        // Continuous sampling: the source at this very state, then the equations.
        const AeroSample sample = s->system->Sample(t, P);
        s->system->Derivative(t, P, sample.coefficients, &f);
      }
      if (!P.allFinite() || !f.allFinite()) {
        // Recoverable at first (CVODE retries with a smaller step: a trial
        // step may have left the region where the equations are defined),
        // unrecoverable once it keeps happening within one Step.
        s->nonfinite = true;
        if (++s->nonfinite_count <= kMaxNonFinite) return 1;
        s->abort = true;
        return -1;
      }
      View(ydot) = f;
      return 0;
    } catch (...) {
      s->error = std::current_exception();
      s->abort = true;
      return -1;  // unrecoverable; Step rethrows
    }
  }

  static int Roots(sunrealtype t, N_Vector y, sunrealtype* g, void* user) {
    auto* s = static_cast<Sundials*>(user);
    // CVODE 6.4 retries a step whose right-hand side failed (even with a
    // negative return) with ever smaller steps; the root function, called
    // after each successful step, ends the integration instead.
    if (s->abort) return -1;
    try {
      const StateVector P = View(y);
      s->system->Events(t, P, g);
      for (int i = 0; i < s->event_count; ++i) {
        if (!std::isfinite(g[i])) {
          s->nonfinite = true;
          return -1;
        }
      }
      return 0;
    } catch (...) {
      s->error = std::current_exception();
      return -1;
    }
  }

  static void ErrorHandler(int /*code*/, const char* /*module*/, const char* /*function*/,
                           char* msg, void* user) {
    // Keep the message for the exception Step throws; print nothing (a library
    // does not write to stderr).
    static_cast<Sundials*>(user)->message = msg ? msg : "";
  }

  /// Throws std::runtime_error naming the failed set-up call and its flag.
  void Check(int flag, const char* call) const {
    if (flag >= 0) return;
    throw std::runtime_error(fmt::format("CVODE set-up failed: {} returned {}{}", call,
                                         FlagName(flag),
                                         message.empty() ? "" : " (" + message + ")"));
  }
};

// ---------------------------------------------------------------------------

std::string CvodeOptions::Validate() const {
  if (method != IntegratorMethod::kCvodeAdams && method != IntegratorMethod::kCvodeBdf) {
    return fmt::format("CVODE integrates with cvode_adams or cvode_bdf, not {}",
                       IntegratorMethodName(method));
  }
  if (!(rtol > 0.0 && rtol < 1.0)) {
    return fmt::format("integration.rtol must be in (0, 1) (got {})", rtol);
  }
  if (!(atol > 0.0) || !std::isfinite(atol)) {
    return fmt::format("integration.atol must be positive and finite (got {})", atol);
  }
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    return fmt::format("integration step dt_s must be positive and finite (got {})", dt_s);
  }
  if (kint < 1 || (kint != 1 && kint % 2 != 0)) {
    return fmt::format("K_int must be 1 or an even number (Vol. II Fig. 13), got {}", kint);
  }
  if (max_steps < 1) return fmt::format("max_steps must be >= 1 (got {})", max_steps);
  return {};
}

CvodeIntegrator::CvodeIntegrator(IntegratedSystem* system, const CvodeOptions& options, double t0,
                                 const StateVector& P0)
    : system_(system), options_(options), t0_(t0) {
  if (const std::string why = options.Validate(); !why.empty()) throw std::invalid_argument(why);
  tick_s_ = 0.5 * options.dt_s;
  data_ticks_ = 2 * static_cast<std::int64_t>(options.kint);
  t_ = t0;
  P_ = P0;
  // The first data point is at release, as for Adams-Moulton.
  const AeroSample sample = system_->Sample(t0, P0);
  C_ = sample.coefficients;
  extrapolated_ = sample.extrapolated;
  data_count_ = 1;
  last_data_tick_ = 0;
  next_data_tick_ = data_ticks_ / 2;  // half data cycles first (docs/integration.md)
  at_data_ = true;
  Setup();
}

CvodeIntegrator::CvodeIntegrator(IntegratedSystem* system, const StateSnapshot& snap)
    : system_(system) {
  auto real = [&](const std::string& key) -> const std::vector<double>& {
    const auto it = snap.reals.find(key);
    if (it == snap.reals.end() || it->second.empty()) {
      throw std::runtime_error("snapshot lacks " + key);
    }
    return it->second;
  };
  auto integer = [&](const std::string& key) {
    const auto it = snap.integers.find(key);
    if (it == snap.integers.end()) throw std::runtime_error("snapshot lacks " + key);
    return it->second;
  };
  const auto method = snap.strings.find("cvode.method");
  if (method == snap.strings.end()) {
    throw std::runtime_error("snapshot is not a CVODE integrator state (no cvode.method)");
  }
  if (method->second == MethodKey(IntegratorMethod::kCvodeAdams)) {
    options_.method = IntegratorMethod::kCvodeAdams;
  } else if (method->second == MethodKey(IntegratorMethod::kCvodeBdf)) {
    options_.method = IntegratorMethod::kCvodeBdf;
  } else {
    throw std::runtime_error("snapshot cvode.method '" + method->second + "' is unknown");
  }
  options_.rtol = real("cvode.rtol").at(0);
  options_.atol = real("cvode.atol").at(0);
  options_.dt_s = real("cvode.dt_s").at(0);
  options_.kint = static_cast<int>(integer("cvode.kint"));
  options_.max_steps = static_cast<long>(integer("cvode.max_steps"));
  if (const std::string why = options_.Validate(); !why.empty()) {
    throw std::runtime_error("snapshot holds invalid CVODE settings: " + why);
  }
  t0_ = real("cvode.t0_s").at(0);
  tick_s_ = real("cvode.tick_s").at(0);
  data_ticks_ = integer("cvode.data_ticks");
  data_count_ = integer("cvode.data_count");
  last_data_tick_ = integer("cvode.last_data_tick");
  next_data_tick_ = integer("cvode.next_data_tick");
  t_ = real("cvode.t_s").at(0);
  at_data_ = integer("cvode.at_data_point") != 0;
  at_event_ = integer("cvode.at_event") != 0;
  extrapolated_ = integer("cvode.extrapolated") != 0;
  steps_before_ = integer("cvode.steps");
  rhs_before_ = integer("cvode.rhs_evaluations");
  event_count_ = integer("cvode.events");
  last_step_s_ = real("cvode.last_step_s").at(0);
  const auto& P = real("cvode.P");
  if (P.size() != kStateSize) throw std::runtime_error("snapshot cvode.P has the wrong size");
  P_ = Eigen::Map<const StateVector>(P.data());
  const auto& C = real("cvode.C");
  if (C.size() != Coefficients::kSize) {
    throw std::runtime_error("snapshot cvode.C has the wrong size");
  }
  C_ = Coefficients{C[0], C[1], C[2], C[3], C[4], C[5]};
  Setup();
}

CvodeIntegrator::~CvodeIntegrator() = default;

void CvodeIntegrator::Setup() {
  s_ = std::make_unique<Sundials>();
  Sundials& s = *s_;
  s.system = system_;
  s.event_count = system_->EventCount();
  s.g_end.assign(static_cast<std::size_t>(s.event_count), 0.0);
  s.g_probe.assign(s.g_end.size(), 0.0);
  s.g_probe2.assign(s.g_end.size(), 0.0);
  s.g_probe3.assign(s.g_end.size(), 0.0);
  s.roots_found.assign(s.g_end.size(), 0);
  s.time_candidates.assign(s.g_end.size(), kInfinity);

  if (SUNContext_Create(nullptr, &s.ctx) != 0 || s.ctx == nullptr) {
    throw std::runtime_error("CVODE set-up failed: SUNContext_Create");
  }
  s.y = N_VNew_Serial(kStateSize, s.ctx);
  s.dky = N_VNew_Serial(kStateSize, s.ctx);
  if (!s.y || !s.dky) throw std::runtime_error("CVODE set-up failed: N_VNew_Serial");
  Sundials::View(s.y) = P_;

  const bool bdf = options_.method == IntegratorMethod::kCvodeBdf;
  s.mem = CVodeCreate(bdf ? CV_BDF : CV_ADAMS, s.ctx);
  if (!s.mem) throw std::runtime_error("CVODE set-up failed: CVodeCreate");
  s.Check(CVodeSetErrHandlerFn(s.mem, &Sundials::ErrorHandler, &s), "CVodeSetErrHandlerFn");
  s.Check(CVodeInit(s.mem, &Sundials::Rhs, t_, s.y), "CVodeInit");
  s.Check(CVodeSetUserData(s.mem, &s), "CVodeSetUserData");
  s.Check(CVodeSStolerances(s.mem, options_.rtol, options_.atol), "CVodeSStolerances");
  s.Check(CVodeSetMaxNumSteps(s.mem, options_.max_steps), "CVodeSetMaxNumSteps");
  if (bdf) {
    // BDF: Newton iteration (CVODE's default nonlinear solver) on a dense
    // matrix with CVODE's difference-quotient Jacobian.
    s.A = SUNDenseMatrix(kStateSize, kStateSize, s.ctx);
    if (!s.A) throw std::runtime_error("CVODE set-up failed: SUNDenseMatrix");
    s.LS = SUNLinSol_Dense(s.y, s.A, s.ctx);
    if (!s.LS) throw std::runtime_error("CVODE set-up failed: SUNLinSol_Dense");
    s.Check(CVodeSetLinearSolver(s.mem, s.LS, s.A), "CVodeSetLinearSolver");
  } else {
    // Adams: fixed-point (functional) iteration, no Jacobian. The trajectory
    // equations are not stiff at the steps Adams takes (docs/crosscheck.md),
    // so the corrector converges in one or two iterations; Newton would add
    // a 21-evaluation difference-quotient Jacobian at every setup.
    s.NLS = SUNNonlinSol_FixedPoint(s.y, 0, s.ctx);
    if (!s.NLS) throw std::runtime_error("CVODE set-up failed: SUNNonlinSol_FixedPoint");
    s.Check(CVodeSetNonlinearSolver(s.mem, s.NLS), "CVodeSetNonlinearSolver");
  }
  if (s.event_count > 0) {
    s.Check(CVodeRootInit(s.mem, s.event_count, &Sundials::Roots), "CVodeRootInit");
    // Event functions that are constant (events that cannot happen any more)
    // are expected; do not warn about them.
    s.Check(CVodeSetNoInactiveRootWarn(s.mem), "CVodeSetNoInactiveRootWarn");
  }
  needs_restart_ = true;
}

std::int64_t CvodeIntegrator::pass() const {
  long nst = 0;
  if (s_ && s_->mem) CVodeGetNumSteps(s_->mem, &nst);
  return steps_before_ + nst;
}

std::int64_t CvodeIntegrator::rhs_evaluations() const {
  return rhs_before_ + (s_ ? s_->rhs_count : 0);
}

bool CvodeIntegrator::EventsChanged() {
  Sundials& s = *s_;
  if (s.event_count == 0 || !s.g_end_valid) return false;
  system_->Events(t_, P_, s.g_probe.data());
  for (int i = 0; i < s.event_count; ++i) {
    // Exact comparison: the same pure function at the same (t, P) gives the
    // same value unless the module flags it depends on changed.
    if (s.g_probe[static_cast<std::size_t>(i)] != s.g_end[static_cast<std::size_t>(i)]) return true;
  }
  return false;
}

void CvodeIntegrator::Restart() {
  Sundials& s = *s_;
  long nst = 0;
  s.Check(CVodeGetNumSteps(s.mem, &nst), "CVodeGetNumSteps");
  steps_before_ += nst;
  Sundials::View(s.y) = P_;
  s.Check(CVodeReInit(s.mem, t_, s.y), "CVodeReInit");
  FindTimeEvent();
  // Always set a stop time: just below the next time event, else none in
  // reach (a stop time left over from before the restart must not act).
  const double tstop = std::isfinite(time_event_s_) ? std::nextafter(time_event_s_, -kInfinity)
                                                    : std::numeric_limits<double>::max();
  s.Check(CVodeSetStopTime(s.mem, tstop), "CVodeSetStopTime");
  needs_restart_ = false;
  ++restart_count_;
}

void CvodeIntegrator::FindTimeEvent() {
  // Event functions of the form t - t_e: independent of the state (the same
  // value at a perturbed state) and of unit slope in t. Their event time is
  // known in advance, so CVODE is stopped just below it instead of stepping
  // across the jump and locating it afterwards.
  Sundials& s = *s_;
  time_event_s_ = kInfinity;
  if (s.event_count == 0) return;
  std::vector<double>& g0 = s.g_probe;
  std::vector<double>& g1 = s.g_probe2;
  std::vector<double>& g2 = s.g_probe3;
  system_->Events(t_, P_, g0.data());
  const double t1 = t_ + kProbeDt;
  const double dt = t1 - t_;
  system_->Events(t1, P_, g1.data());
  // A state perturbed in every component group: velocities, positions, rates,
  // attitude (a small rotation, so TOBODY stays orthonormal), hook velocities.
  StateVector Pp = P_;
  Pp.segment<3>(state::kU) += Vec3(0.37, -0.23, 0.41);
  Pp.segment<3>(state::kXI) += Vec3(0.0123, -0.0171, 0.0219);
  Pp.segment<3>(state::kP) += Vec3(0.011, -0.013, 0.017);
  const Mat3 R_BI = Eigen::Map<const Mat3>(P_.data() + state::kTobody);
  const Mat3 turn = Eigen::AngleAxisd(0.01, Vec3(1.0, 2.0, 3.0).normalized()).toRotationMatrix();
  Eigen::Map<Mat3>(Pp.data() + state::kTobody) = turn * R_BI;
  Pp.segment<3>(state::kUHook) += Vec3(0.1, -0.2, 0.3);
  system_->Events(t_, Pp, g2.data());

  // First classify every function (g1 is reused below), then refine.
  std::vector<double>& candidate = s.time_candidates;
  for (int i = 0; i < s.event_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const bool state_free = g2[k] == g0[k];
    const bool unit_slope = std::abs((g1[k] - g0[k]) - dt) <= 1e-6 * dt;
    candidate[k] = state_free && unit_slope && g0[k] < 0.0 ? t_ - g0[k] : kInfinity;
  }
  for (std::size_t k = 0; k < candidate.size(); ++k) {
    if (!std::isfinite(candidate[k])) continue;
    // t_e: the first double at which the function is >= 0, found from
    // t - g by a few ulp steps (the subtraction rounds).
    double te = candidate[k];
    bool found = false;
    for (int n = 0; n < 64; ++n) {
      system_->Events(te, P_, g1.data());
      if (g1[k] >= 0.0) {
        found = true;
        break;
      }
      te = std::nextafter(te, kInfinity);
    }
    if (!found) continue;  // not exactly t - t_e: left to root finding
    for (int n = 0; n < 64; ++n) {
      const double before = std::nextafter(te, -kInfinity);
      system_->Events(before, P_, g1.data());
      if (g1[k] < 0.0) break;
      te = before;
    }
    if (te > t_) time_event_s_ = std::min(time_event_s_, te);
  }
}

StepStatus CvodeIntegrator::Step() {
  Sundials& s = *s_;
  if (needs_restart_ || EventsChanged()) Restart();

  const double t_data = TickTime(next_data_tick_);
  const bool to_time_event = time_event_s_ <= t_data;
  const double t_target = to_time_event ? std::nextafter(time_event_s_, -kInfinity) : t_data;
  const double t_report = to_time_event ? time_event_s_ : t_data;

  if (t_target - t_ <= kTinyInterval * std::max(1.0, std::abs(t_))) {
    // Too short an interval for CVODE: one Euler step of the right-hand side.
    const AeroSample sample = system_->Sample(t_, P_);
    StateVector f;
    system_->Derivative(t_, P_, sample.coefficients, &f);
    ++s.rhs_count;
    if (!f.allFinite()) return StepStatus::kNonFinite;
    Pdot_left_ = f;
    const StateVector P = P_ + (t_report - t_) * f;
    return Finish(t_report, P, t_report == t_data, to_time_event);
  }

  const double t_a = t_;
  const StateVector P_a = P_;
  sunrealtype tret = t_;
  const int flag = Advance(t_target, &tret);
  if (flag < 0) return StepStatus::kNonFinite;

  double h = 0.0;
  if (CVodeGetLastStep(s.mem, &h) == CV_SUCCESS && h != 0.0) last_step_s_ = h;
  s.Check(CVodeGetDky(s.mem, tret, 1, s.dky), "CVodeGetDky");
  Pdot_left_ = Sundials::View(s.dky);
  StateVector P = Sundials::View(s.y);

  if (flag == CV_ROOT_RETURN) {
    if (to_time_event && tret == t_target) {  // a root exactly at the time event's stop
      P += (t_report - tret) * Pdot_left_;
      return Finish(t_report, P, t_report == t_data, true);
    }
    return ResolveRoot(t_a, P_a, tret, t_data);
  }
  if (to_time_event) {
    // Stopped one ulp below the event time: the point is reported at the event
    // time itself, moved along the pre-event derivative.
    P += (t_report - tret) * Pdot_left_;
    return Finish(t_report, P, t_report == t_data, true);
  }
  return Finish(t_data, P, true, false);
}

int CvodeIntegrator::Advance(double t_target, double* tret) {
  Sundials& s = *s_;
  s.nonfinite = false;
  s.nonfinite_count = 0;
  s.abort = false;
  s.error = nullptr;
  s.message.clear();
  const int flag = CVode(s.mem, t_target, s.y, tret, CV_NORMAL);
  if (flag >= 0) return flag;
  needs_restart_ = true;  // CVODE's internal state is past the last good point
  if (s.error) {
    const std::exception_ptr e = s.error;
    s.error = nullptr;
    std::rethrow_exception(e);
  }
  const bool rhs_failure = flag == CV_RHSFUNC_FAIL || flag == CV_FIRST_RHSFUNC_ERR ||
                           flag == CV_REPTD_RHSFUNC_ERR || flag == CV_UNREC_RHSFUNC_ERR ||
                           flag == CV_RTFUNC_FAIL || flag == CV_CONV_FAILURE ||
                           flag == CV_ERR_FAILURE || flag == CV_TOO_MUCH_WORK;
  if (s.nonfinite && rhs_failure) return -1;
  sunrealtype t_reached = t_;
  CVodeGetCurrentTime(s.mem, &t_reached);
  std::string hint;
  switch (flag) {
    case CV_TOO_MUCH_WORK:
      hint = fmt::format(
          "; more than {} internal steps between two output points: the right-hand side may "
          "jump where no event function says so, or the motion is stiff (try "
          "integration.method = \"cvode_bdf\")",
          options_.max_steps);
      break;
    case CV_TOO_MUCH_ACC:
      hint = fmt::format(
          "; integration.rtol = {} / atol = {} ask for more than double "
          "precision can deliver",
          options_.rtol, options_.atol);
      break;
    case CV_ERR_FAILURE:
    case CV_CONV_FAILURE:
      hint =
          "; repeated error-test or convergence failures: the right-hand side may be "
          "discontinuous where no event function says so";
      break;
    default:
      break;
  }
  throw std::runtime_error(fmt::format(
      "CVODE ({}) failed integrating from t = {:.9g} s towards {:.9g} s: {} at t = {:.9g} s{}{}",
      IntegratorMethodName(options_.method), t_, t_target, FlagName(flag), t_reached,
      s.message.empty() ? "" : " (" + s.message + ")", hint));
}

StepStatus CvodeIntegrator::ResolveRoot(double t_a, const StateVector& P_a, double t_r,
                                        double t_data) {
  // CVODE located a root at t_r, but the step that found it may have
  // straddled the jump: a model may switch its right-hand side where the
  // event function changes sign (a piston force that is zero once the stroke
  // reaches the cutoff), not only when Commit latches a flag. So the interval
  // is integrated again from the Step's start to just below the root, where
  // every evaluation is on the pre-event side, and the event functions' sign
  // change is then located along the pre-event derivative.
  Sundials& s = *s_;
  s.Check(CVodeGetRootInfo(s.mem, s.roots_found.data()), "CVodeGetRootInfo");
  double t_stop = t_a;
  StateVector P_stop = P_a;
  for (int attempt = 0;; ++attempt) {
    t_stop = t_r - kRewindMargin * std::max(1.0, std::abs(t_r));
    if (t_stop - t_a <= kTinyInterval * std::max(1.0, std::abs(t_a))) {
      t_stop = t_a;  // the root is at the start of the interval
      P_stop = P_a;
      break;
    }
    long nst = 0;
    s.Check(CVodeGetNumSteps(s.mem, &nst), "CVodeGetNumSteps");
    steps_before_ += nst;
    Sundials::View(s.y) = P_a;
    s.Check(CVodeReInit(s.mem, t_a, s.y), "CVodeReInit");
    ++restart_count_;
    s.Check(CVodeSetStopTime(s.mem, t_stop), "CVodeSetStopTime");
    sunrealtype tret = t_a;
    const int flag = Advance(t_stop, &tret);
    if (flag < 0) return StepStatus::kNonFinite;
    P_stop = Sundials::View(s.y);
    if (flag == CV_ROOT_RETURN && tret < t_stop) {
      // The re-integrated trajectory meets an event earlier: locate that one.
      s.Check(CVodeGetRootInfo(s.mem, s.roots_found.data()), "CVodeGetRootInfo");
      t_r = tret;
      if (attempt < 3) continue;
      t_stop = tret;  // give up refining (never seen): take CVODE's point
    }
    break;
  }
  // The pre-event derivative, and the first time along it at which every
  // event function that fired has changed sign.
  StateVector f;
  const AeroSample sample = system_->Sample(t_stop, P_stop);
  system_->Derivative(t_stop, P_stop, sample.coefficients, &f);
  ++s.rhs_count;
  if (!f.allFinite()) {
    needs_restart_ = true;
    return StepStatus::kNonFinite;
  }
  auto crossed = [&](double tau) {
    system_->Events(t_stop + tau, P_stop + tau * f, s.g_probe.data());
    for (std::size_t k = 0; k < s.roots_found.size(); ++k) {
      if (s.roots_found[k] > 0 && s.g_probe[k] < 0.0) return false;
      if (s.roots_found[k] < 0 && s.g_probe[k] > 0.0) return false;
    }
    return true;
  };
  double lo = 0.0;
  double hi = std::max(t_r - t_stop, kTinyInterval * std::max(1.0, std::abs(t_stop)));
  if (crossed(0.0)) {
    hi = 0.0;
  } else {
    bool bracketed = crossed(hi);
    for (int n = 0; n < 40 && !bracketed; ++n) {
      lo = hi;
      hi *= 2.0;
      bracketed = crossed(hi);
    }
    if (bracketed) {
      for (int n = 0; n < 200; ++n) {
        const double mid = 0.5 * (lo + hi);
        if (!(mid > lo && mid < hi)) break;  // resolved to the last bit
        (crossed(mid) ? hi : lo) = mid;
      }
    } else {
      hi = t_r - t_stop;  // not found along the line (never seen): CVODE's root time
    }
  }
  Pdot_left_ = f;
  const double t_event = t_stop + hi;
  if (t_event > t_data) {
    // The data point lies between the stop and the crossing (within the
    // rewind margin of it): report the data point; the event follows next.
    const StepStatus status = Finish(t_data, P_stop + (t_data - t_stop) * f, true, false);
    needs_restart_ = true;
    return status;
  }
  return Finish(t_event, P_stop + hi * f, t_event == t_data, true);
}

StepStatus CvodeIntegrator::Finish(double t, const StateVector& P, bool data, bool event) {
  Sundials& s = *s_;
  if (!P.allFinite()) {
    needs_restart_ = true;
    return StepStatus::kNonFinite;
  }
  const AeroSample sample = system_->Sample(t, P);
  if (!sample.coefficients.AllFinite()) {
    needs_restart_ = true;
    return StepStatus::kNonFinite;
  }
  if (event) {
    system_->Derivative(t, P, sample.coefficients, &Pdot_event_);
    ++s.rhs_count;
  }
  t_ = t;
  P_ = P;
  C_ = sample.coefficients;
  extrapolated_ = sample.extrapolated;
  at_data_ = data;
  at_event_ = event;
  if (data) {
    ++data_count_;
    last_data_tick_ = next_data_tick_;
    next_data_tick_ += data_count_ <= 4 ? data_ticks_ / 2 : data_ticks_;
  }
  if (event) {
    ++event_count_;
    needs_restart_ = true;
  }
  if (s.event_count > 0) {
    system_->Events(t_, P_, s.g_end.data());
    s.g_end_valid = true;
  }
  return StepStatus::kOk;
}

void CvodeIntegrator::Save(StateSnapshot* snap) const {
  snap->strings["cvode.method"] = MethodKey(options_.method);
  snap->reals["cvode.rtol"] = {options_.rtol};
  snap->reals["cvode.atol"] = {options_.atol};
  snap->reals["cvode.dt_s"] = {options_.dt_s};
  snap->integers["cvode.kint"] = options_.kint;
  snap->integers["cvode.max_steps"] = options_.max_steps;
  snap->reals["cvode.t0_s"] = {t0_};
  snap->reals["cvode.tick_s"] = {tick_s_};
  snap->integers["cvode.data_ticks"] = data_ticks_;
  snap->integers["cvode.data_count"] = data_count_;
  snap->integers["cvode.last_data_tick"] = last_data_tick_;
  snap->integers["cvode.next_data_tick"] = next_data_tick_;
  snap->reals["cvode.t_s"] = {t_};
  snap->integers["cvode.at_data_point"] = at_data_ ? 1 : 0;
  snap->integers["cvode.at_event"] = at_event_ ? 1 : 0;
  snap->integers["cvode.extrapolated"] = extrapolated_ ? 1 : 0;
  snap->integers["cvode.steps"] = pass();
  snap->integers["cvode.rhs_evaluations"] = rhs_evaluations();
  snap->integers["cvode.events"] = event_count_;
  snap->reals["cvode.last_step_s"] = {last_step_s_};
  snap->reals["cvode.P"] = std::vector<double>(P_.data(), P_.data() + kStateSize);
  const auto c = C_.ToArray();
  snap->reals["cvode.C"] = std::vector<double>(c.begin(), c.end());
}

}  // namespace storesep::core
