#pragma once
// The SUNDIALS cross-check of the Adams-Moulton integrator (Vol. II Section
// 3.8; DESIGN.md sections 4 and 8; docs/crosscheck.md): the same trajectory
// integrated by Adams-Moulton as configured and by CVODE at tight tolerance on
// the same output times, the deviation per state, and whether it is within a
// budget derived from the effect of normal data scatter. Also the record
// cross-check (a recorded trajectory re-integrated by CVODE from its own
// coefficient history) and the convergence study (Adams-Moulton at dt, dt/2,
// dt/4, ... against CVODE).
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/time_history.hpp"
#include "storesep/core/trajectory_point.hpp"

namespace storesep::core {

/// The twelve compared states, record columns: x, y, z (flight axes, ft),
/// psi, theta, phi (Euler angles to the flight axes, deg), u, v, w (body axes,
/// ft/s), p, q, r (body rates, deg/s).
inline constexpr std::array<Column, 12> kCrosscheckStates = {
    Column::kX, Column::kY, Column::kZ, Column::kPsi, Column::kTheta, Column::kPhi,
    Column::kU, Column::kV, Column::kW, Column::kP,   Column::kQ,     Column::kR};

/// Absolute budget floor of a state in its column's unit: 1e-6 ft, 1e-5 deg,
/// 1e-5 ft/s, 1e-4 deg/s (docs/crosscheck.md: below the Adams-Moulton
/// truncation error of any case at dt = 1 ms and below what a rig measures,
/// above the CVODE reference's own error at rtol 1e-10).
double CrosscheckBudgetFloor(Column state);

struct CrosscheckOptions {
  /// Normal data scatter, added in turn to each of the six force and moment
  /// coefficients (CN, CY, CA, Cl, Cm, Cn) in the sensitivity runs.
  double scatter = 0.005;
  /// Reference integrator: kCvodeAdams or kCvodeBdf.
  IntegratorMethod reference = IntegratorMethod::kCvodeAdams;
  double rtol = 1e-10;  ///< reference relative tolerance
  double atol = 1e-12;  ///< reference absolute tolerance
  /// Budget = max(floor, budget_fraction * scatter effect + step allowance):
  /// Section 3.8, integration error at least ten times below the scatter's effect.
  double budget_fraction = 0.1;
  /// Convergence study: Adams-Moulton at dt / 2^j, j = 0 .. study_levels - 1,
  /// with the data cycle held (K_int doubled with each halving). 0: no study.
  int study_levels = 0;
  /// Empty if valid, else what is wrong (naming the option).
  std::string Validate() const;
};

/// A discontinuity of the reference run: an event point where CVODE stopped.
struct CrosscheckEvent {
  double t_s = 0.0;
  /// |jump| in (udot, vdot, wdot), ft/s^2, and in (pdot, qdot, rdot), deg/s^2.
  double accel_jump_fps2 = 0.0;
  double angular_accel_jump_degps2 = 0.0;
  /// Part of the jump takes effect only when Simulation commits the point
  /// (a flag latched at the accepted point after the criterion: a restraint
  /// release, the lanyard pull), so Adams-Moulton applies it up to one step late.
  bool applied_at_commit = false;
};

/// One state compared (in the column's unit).
struct StateDeviation {
  Column state = Column::kX;
  std::string column;       ///< record column name, e.g. "z_ft"
  std::string unit;         ///< "ft", "deg", "ft/s", "deg/s"
  double max_abs = 0.0;     ///< max over the compared points of |checked - reference|
  double t_at_max_s = 0.0;  ///< time of the first point where max_abs occurs
  double final_abs = 0.0;   ///< |checked - reference| at the last compared point
  /// E_scatter: root-sum-square over the six coefficients of the largest
  /// change of the state over the run when that coefficient is raised by the scatter.
  double scatter_effect = 0.0;
  /// E_step: allowance for the discontinuities, the largest change of the
  /// state when the state at each event is offset by 15/24 of an integration
  /// step times the jump in its derivative (Section 3.8's half step, and the
  /// Adams-Moulton corrector's 15/24 at the first point after the jump), plus
  /// one step times the part of the jump that waits for the commit
  /// (docs/crosscheck.md); summed over the events.
  double step_allowance = 0.0;
  /// Record check only: estimate of the state change the interpolation of the
  /// coefficient history can cause (information; not part of the budget).
  double interpolation_effect = 0.0;
  /// What the reference itself resolves: 100 rtol max(1, max |state|)
  /// (CVODE's global error is typically 10-100 times its local tolerance);
  /// deviations below it are not attributable to the checked integrator.
  double reference_accuracy = 0.0;
  double floor = 0.0;          ///< CrosscheckBudgetFloor(state)
  double budget = 0.0;         ///< max(floor, budget_fraction * scatter_effect + step_allowance)
  bool within_budget = false;  ///< max_abs <= budget (false for a non-finite deviation)
};

/// Convergence study: the checked integrator at successively halved steps.
struct ConvergenceLevel {
  double dt_s = 0.0;
  int kint = 1;
  std::size_t common_points = 0;
  std::array<double, kCrosscheckStates.size()> max_abs{};  ///< per state, against the reference
};

struct ConvergenceStudy {
  std::vector<ConvergenceLevel> levels;
  /// observed_order[j][s] = log2(max_abs at level j / at level j+1); NaN where
  /// the finer error is at the reference's own accuracy (no order to observe).
  std::vector<std::array<double, kCrosscheckStates.size()>> observed_order;
};

/// The interpolation of a record's coefficient history (record check).
struct CoefficientInterpolation {
  std::string method;     ///< one line naming the interpolant and its error order
  std::size_t knots = 0;  ///< recorded points used
  /// Per coefficient (CN_x .. Cn_x): the largest leave-one-out residual (the
  /// knot's value minus the interpolant built without it) and its time.
  std::array<double, 6> leave_one_out{};
  std::array<double, 6> leave_one_out_t_s{};
};

/// Work done by one integration.
struct IntegrationWork {
  std::string method;                ///< "adams_moulton", "cvode_adams", "cvode_bdf", "record"
  std::int64_t rhs_evaluations = 0;  ///< evaluations of the trajectory equations
  std::int64_t steps = 0;            ///< integration passes / CVODE internal steps
  Termination termination;
};

/// A deck with integration.tolerance_ft / tolerance_deg: the chosen step and
/// its claim checked against the reference (rtol at most 1e-12).
struct ToleranceCheck {
  double tolerance_ft = 0.0, tolerance_deg = 0.0;  ///< +inf where not set
  double dt_s = 0.0;
  int kint = 1;
  double order = 0.0, predicted_ft = 0.0, predicted_deg = 0.0;
  double final_ft = 0.0, final_deg = 0.0;  ///< |deviation| at the last common point
  double max_ft = 0.0, max_deg = 0.0;      ///< largest over the run
  bool holds = false;  ///< final_ft <= tolerance_ft and final_deg <= tolerance_deg
};

struct CrosscheckReport {
  bool record_mode = false;  ///< false: deck (AM against CVODE); true: record against CVODE
  std::string title;
  std::string checked_description;    ///< e.g. "adams_moulton, dt 0.001 s, K_int 10, data_cycle"
  std::string reference_description;  ///< e.g. "cvode_adams, rtol 1e-10, atol 1e-12"
  IntegrationWork checked;
  IntegrationWork reference;
  double scatter = 0.0;
  double budget_fraction = 0.1;
  double dt_s =
      0.0;  ///< the checked run's integration step (the step allowance's half step is dt/2)
  std::size_t common_points = 0;
  double t_first_s = 0.0;
  double t_last_s = 0.0;
  std::vector<CrosscheckEvent> events;
  std::vector<StateDeviation> states;  ///< in kCrosscheckStates order
  /// Every state within budget, points compared, and the runs ended normally
  /// (deck mode: both; record mode: the re-integration).
  bool within_budget = false;
  std::optional<ConvergenceStudy> study;
  std::optional<ToleranceCheck> tolerance;
  std::optional<CoefficientInterpolation> interpolation;  ///< record mode
};

/// Cross-checks `config` against `aero`: Adams-Moulton with the deck's dt_s,
/// K_int, sampling and STEP (whatever integration.method says), and the
/// reference CVODE run with the aero source sampled at every evaluation, on
/// the Adams-Moulton data grid; six CVODE sensitivity runs for the scatter
/// effect, one CVODE run per event for the step allowance, and the study if
/// options.study_levels > 1. `aero` must not depend on call history.
/// @throws std::invalid_argument for invalid options or configuration,
/// std::runtime_error if an integration fails (CVODE's flag and time in the message).
CrosscheckReport CrosscheckRun(const RunConfig& config, const AeroSource& aero,
                               const CrosscheckOptions& options);

/// Re-integrates a recorded trajectory with CVODE from the deck stored in it
/// (ParseDeckString on header.deck_text) and its own coefficient history
/// (RecordCoefficientSource), output at every integration step of the deck's
/// dt, and compares the recorded states against it with the same budget
/// (sensitivity and step-allowance runs use the record's coefficients).
/// `record_name` names the record in messages. options.study_levels is ignored.
/// @throws std::invalid_argument (deck or record unusable: the message says
/// why), std::runtime_error if the integration fails.
CrosscheckReport CrosscheckRecord(const TrajectoryRecord& record, const std::string& record_name,
                                  const CrosscheckOptions& options);

/// Fixed-width text: a header (what was checked against what, scatter, events,
/// compared points), one table row per state (max, time of max, final, scatter
/// effect x fraction, step allowance, budget, verdict), the verdict line, and
/// the study table if present.
std::string FormatCrosscheckText(const CrosscheckReport& report);

/// The report as one JSON object (docs/crosscheck.md): numbers with 17
/// significant digits, non-finite numbers as null.
std::string CrosscheckJson(const CrosscheckReport& report);

/// An aero source plus a constant coefficient offset (the sensitivity runs).
class OffsetAeroSource final : public AeroSource {
 public:
  /// `base` must outlive this source.
  OffsetAeroSource(const AeroSource& base, const Coefficients& offset)
      : base_(base), offset_(offset) {}
  AeroSample Evaluate(const AeroQuery& query) const override;
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override;

 private:
  const AeroSource& base_;
  Coefficients offset_;
};

/// Indices of the points of a record where its aero source was sampled: every
/// point of a CVODE record or a continuously sampled Adams-Moulton record, the
/// data points of a data-cycle one (the others hold pseudo data, Fig. 13),
/// with a finite time.
std::vector<std::size_t> SampledPoints(const TrajectoryRecord& record);

/// The coefficient history of a record as an aero source: C_x(t) from the
/// CN_x .. Cn_x columns at the points where the source was sampled (every point
/// of a CVODE record or a continuously sampled Adams-Moulton record, the data
/// points of a data-cycle one), interpolated in t by piecewise cubic Hermite
/// polynomials with the slope at each knot from the parabola through it and
/// its neighbours (one-sided at the ends). For a smooth history with knot
/// spacing h the error is about h^3 max|C'''| / 60 (third order; measured
/// 1/63 on a sine), up to h^3 max|C'''| / 15 in the first and last
/// intervals, where the slopes are one-sided; near a kink
/// (a derivative jump of size D, e.g. at an ejector cutoff) about h D / 8 over
/// the two intervals beside it. A tampered knot changes the interpolant only
/// within two intervals on either side. Outside the recorded times the end
/// polynomial continues for one knot interval (an integrator that steps a
/// little past the last time sees no kink), then its value there is held; the
/// sample is flagged extrapolated. Independent of the state.
class RecordCoefficientSource final : public AeroSource {
 public:
  /// @throws std::invalid_argument if the record lacks t_s or a C*_x column,
  /// has fewer than 2 usable points, or its times decrease.
  explicit RecordCoefficientSource(const TrajectoryRecord& record);
  AeroSample Evaluate(const AeroQuery& query) const override;
  std::string Label() const override { return "record"; }
  std::string Describe() const override;

  std::size_t knots() const { return history_.times().size(); }
  /// The interpolated coefficients at t.
  Coefficients At(double t_s) const;
  /// Per coefficient: the largest leave-one-out residual and its time.
  void LeaveOneOut(std::array<double, 6>* residual, std::array<double, 6>* t_s) const;

 private:
  HermiteHistory history_;
  std::string title_;
};

}  // namespace storesep::core
