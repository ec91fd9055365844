#include "storesep/core/config.hpp"

#include "storesep/core/step_choice.hpp"

#include <fmt/core.h>

#include <Eigen/Dense>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

#include "storesep/core/atmosphere.hpp"
#include "storesep/core/step_choice.hpp"

namespace storesep::core {
namespace {

// Collects one message per problem, each starting with the deck key so that a
// deck can map it back to the file and line that set the key (deck.cpp).
class Checker {
 public:
  explicit Checker(std::vector<std::string>* out) : out_(out) {}

  void Add(std::string_view key, std::string_view what) {
    out_->push_back(fmt::format("{} {}", key, what));
  }

  // True if v is finite; otherwise records "KEY must be finite (got nan)".
  bool Finite(std::string_view key, double v) {
    if (std::isfinite(v)) return true;
    Add(key, fmt::format("must be finite (got {})", v));
    return false;
  }

  void FiniteArray(std::string_view key, const double* v, int n) {
    // The element's key is formatted only for a problem: a Simulation
    // validates its config, and a sweep builds thousands.
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(v[i])) Finite(fmt::format("{}[{}]", key, i), v[i]);
    }
  }

  bool Positive(std::string_view key, double v) {
    if (!Finite(key, v)) return false;
    if (v > 0.0) return true;
    Add(key, fmt::format("must be > 0 (got {})", v));
    return false;
  }

  void NonNegative(std::string_view key, double v) {
    if (Finite(key, v) && v < 0.0) Add(key, fmt::format("must be >= 0 (got {})", v));
  }

  void InRange(std::string_view key, double v, double lo, double hi, std::string_view why) {
    if (Finite(key, v) && (v < lo || v > hi)) {
      Add(key, fmt::format("must be within [{}, {}]{} (got {})", lo, hi, why, v));
    }
  }

 private:
  std::vector<std::string>* out_;
};

const char* PistonCutoffKey(EjectMode mode, bool forward) {
  if (mode == EjectMode::kTime) {
    return forward ? "ejector.forward.cutoff_s" : "ejector.aft.cutoff_s";
  }
  return forward ? "ejector.forward.cutoff_ft" : "ejector.aft.cutoff_ft";
}

const char* PistonBreakpointKey(EjectMode mode, bool forward) {
  if (mode == EjectMode::kStroke) {
    return forward ? "ejector.forward.breakpoint_ft" : "ejector.aft.breakpoint_ft";
  }
  return forward ? "ejector.forward.breakpoint_s" : "ejector.aft.breakpoint_s";
}

void CheckStore(const StoreConfig& s, Checker& c) {
  c.Positive("store.weight_lb", s.weight_lb);
  const bool diagonal_ok = c.Positive("store.ixx_slugft2", s.ixx_slugft2) &
                           c.Positive("store.iyy_slugft2", s.iyy_slugft2) &
                           c.Positive("store.izz_slugft2", s.izz_slugft2);
  const bool products_ok = c.Finite("store.ixy_slugft2", s.ixy_slugft2) &
                           c.Finite("store.ixz_slugft2", s.ixz_slugft2) &
                           c.Finite("store.iyz_slugft2", s.iyz_slugft2);
  if (diagonal_ok && products_ok) {
    // App. A-3 inertia matrix, products of inertia negated off the diagonal.
    Eigen::Matrix3d I;
    I << s.ixx_slugft2, -s.ixy_slugft2, -s.ixz_slugft2,  //
        -s.ixy_slugft2, s.iyy_slugft2, -s.iyz_slugft2,   //
        -s.ixz_slugft2, -s.iyz_slugft2, s.izz_slugft2;
    const Eigen::Vector3d principal =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(I).eigenvalues();
    if (!(principal.minCoeff() > 0.0)) {
      c.Add("store.ixx_slugft2",
            fmt::format("store inertia matrix is not positive definite (principal moments {:.6g}, "
                        "{:.6g}, {:.6g} slug-ft2; [I] holds -I_XY, -I_XZ, -I_YZ off the diagonal, "
                        "App. A-3)",
                        principal(0), principal(1), principal(2)));
    }
  }
  c.Finite("store.x_cg_ft", s.x_cg_ft);
  c.Positive("store.length_ft", s.length_ft);
  c.Positive("store.ref_area_ft2", s.ref_area_ft2);
  c.Positive("store.l1_ft", s.l1_ft);
  c.Positive("store.l2_ft", s.l2_ft);
  c.Positive("store.l3_ft", s.l3_ft);
  c.Finite("store.clp_per_rad", s.clp_per_rad);
  c.Finite("store.cmq_per_rad", s.cmq_per_rad);
  c.Finite("store.cnr_per_rad", s.cnr_per_rad);
  c.Finite("store.dx_m_cg_ft", s.dx_m_cg_ft);
  c.Finite("store.dx_n_cg_ft", s.dx_n_cg_ft);
}

void CheckFlight(const FlightConfig& f, Checker& c) {
  if (c.Positive("flight.mach", f.mach) && f.mach > 5.0) {
    c.Add("flight.mach", fmt::format("must be <= 5 (got {})", f.mach));
  }
  c.InRange("flight.altitude_ft", f.altitude_ft, 0.0, kAtmosphereCeiling_ft,
            " ft, the App. A standard-atmosphere fit");
  c.InRange("flight.dive_deg", f.dive_deg, -90.0, 90.0, " deg");
  c.InRange("flight.bank_deg", f.bank_deg, -180.0, 180.0, " deg");
  c.Finite("flight.aircraft_alpha_deg", f.aircraft_alpha_deg);
  c.Finite("flight.aircraft_beta_deg", f.aircraft_beta_deg);
  // A circular flight path at constant speed; beyond about 9 g no aircraft flies one.
  c.InRange("flight.load_factor", f.load_factor, -3.0, 9.0, " g");
}

void CheckStaging(const StagingConfig& s, const EjectorConfig& e, Checker& c) {
  c.FiniteArray("staging.center_to_cg_ft", s.center_to_cg_ft.data(), 3);
  if (s.pitch_release_deg) c.Positive("staging.pitch_release_deg", *s.pitch_release_deg);
  const int m = static_cast<int>(s.motion);
  if (m >= 4 && m <= 7) {  // rails (App. I, MOTION table)
    const bool x2_ok = c.Positive("staging.rail_x2_ft", s.rail_x2_ft);
    if (m != 4 && c.Positive("staging.rail_x1_ft", s.rail_x1_ft) && x2_ok &&
        !(s.rail_x1_ft < s.rail_x2_ft)) {
      c.Add("staging.rail_x1_ft",
            fmt::format("must be < staging.rail_x2_ft = {} ft (the translate-only phase ends "
                        "before the aft hook leaves) (got {})",
                        s.rail_x2_ft, s.rail_x1_ft));
    }
  } else {
    c.Finite("staging.rail_x1_ft", s.rail_x1_ft);
    c.Finite("staging.rail_x2_ft", s.rail_x2_ft);
  }
  if (s.motion == MotionOption::kEjectorPlane && e.mode == EjectMode::kNone) {
    c.Add("staging.motion",
          "ejector_plane restrains the store while the ejectors act, but ejector.mode is 'none'");
  }
}

void CheckThrust(const ThrustConfig& t, Checker& c) {
  c.FiniteArray("thrust.poly1_lb", t.poly1_lb.data(), 6);
  c.FiniteArray("thrust.poly2_lb", t.poly2_lb.data(), 6);
  if (t.breakpoint_s) c.Finite("thrust.breakpoint_s", *t.breakpoint_s);
  c.NonNegative("thrust.delay_s", t.delay_s);
  c.Finite("thrust.lanyard_length_ft", t.lanyard_length_ft);
  c.Finite("thrust.jet_damping_roll_fts", t.jet_damping_roll_fts);
  c.Finite("thrust.jet_damping_pitch_fts", t.jet_damping_pitch_fts);
  c.Finite("thrust.jet_damping_yaw_fts", t.jet_damping_yaw_fts);
}

void CheckEjector(const EjectorConfig& e, Checker& c) {
  c.Finite("ejector.x_fe_ft", e.x_fe_ft);
  c.Finite("ejector.dx_ae_ft", e.dx_ae_ft);
  c.Finite("ejector.omega_m_deg", e.omega_m_deg);
  for (const bool forward : {true, false}) {
    const EjectorPiston& piston = forward ? e.forward : e.aft;
    const std::string prefix = forward ? "ejector.forward" : "ejector.aft";
    c.FiniteArray(prefix + ".poly1_lb", piston.poly1_lb.data(), 6);
    c.FiniteArray(prefix + ".poly2_lb", piston.poly2_lb.data(), 6);
    if (piston.breakpoint) c.Finite(PistonBreakpointKey(e.mode, forward), *piston.breakpoint);
    if (e.mode == EjectMode::kNone) {
      c.Finite(PistonCutoffKey(e.mode, forward), piston.cutoff);
    } else {
      c.Positive(PistonCutoffKey(e.mode, forward), piston.cutoff);
    }
  }
}

void CheckIntegration(const IntegrationConfig& i, Checker& c) {
  // CVODE tolerances (checked whatever the method, so that a deck switched to
  // CVODE later, or by `storesep crosscheck`, is already valid).
  if (c.Positive("integration.rtol", i.rtol) && !(i.rtol < 1.0)) {
    c.Add("integration.rtol", fmt::format("must be < 1 (got {})", i.rtol));
  }
  c.Positive("integration.atol", i.atol);
  if (c.Positive("integration.dt_s", i.dt_s) && i.dt_s > 0.1) {
    c.Add("integration.dt_s", fmt::format("must be <= 0.1 s (got {})", i.dt_s));
  }
  if (i.kint < 1) {
    c.Add("integration.kint", fmt::format("must be >= 1 (got {})", i.kint));
  } else if (i.kint != 1 && i.kint % 2 != 0) {
    c.Add("integration.kint",
          fmt::format("must be 1 or even (Vol. II Fig. 13: integrations per data cycle, if not 1, "
                      "must be an even number) (got {})",
                      i.kint));
  }
  // The choice's error estimate resolves about 1e-10 of the state
  // (docs/integration.md, "The step chosen by a tolerance").
  const auto tolerance = [&](const char* key, const std::optional<double>& v, double lo,
                             double hi) {
    if (!v || !c.Positive(key, *v)) return;
    if (*v < lo || *v > hi) c.Add(key, fmt::format("must be in [{:g}, {:g}] (got {:g})", lo, hi, *v));
    if (i.method != IntegratorMethod::kAdamsMoulton) {
      c.Add(key, "chooses the Adams-Moulton step; CVODE is set by integration.rtol");
    } else if (i.step != StepOption::kNone) {
      c.Add(key, "chooses one dt for the whole run, which STEP would double: set integration.step = \"none\"");
    }
  };
  tolerance("integration.tolerance_ft", i.tolerance_ft, 1e-8, 1.0);
  tolerance("integration.tolerance_deg", i.tolerance_deg, 1e-7, 10.0);
  if (i.step == StepOption::kNone) {
    c.Finite("integration.zstep_ft", i.zstep_ft);
  } else if (c.Finite("integration.zstep_ft", i.zstep_ft) && !(i.zstep_ft > 0.0)) {
    c.Add("integration.zstep_ft",
          fmt::format("must be > 0 when integration.step is not 'none' (got {})", i.zstep_ft));
  }
}

/// Bounded work (issue 18): a run's steps within termination.max_steps and
/// its record points within termination.max_points, known before it starts
/// (RunWorkBound).
void CheckBoundedWork(const RunConfig& config, Checker& c) {
  const TerminationConfig& term = config.termination;
  if (term.max_steps < 1)
    c.Add("termination.max_steps", fmt::format("must be >= 1 (got {})", term.max_steps));
  if (term.max_points < 1)
    c.Add("termination.max_points", fmt::format("must be >= 1 (got {})", term.max_points));
  if (term.max_steps < 1 || term.max_points < 1) return;
  const std::optional<RunWork> work = RunWorkBound(config);
  if (!work) return;  // reported by their own checks
  const std::string from =
      fmt::format("{:.6g} s from initial.t_s = {:.6g} s at {} = {:.6g} s", term.t_final_s,
                  config.initial.t_s, work->step_chosen ? "the finest pilot step" : "integration.dt_s",
                  work->dt_s);
  if (work->steps > term.max_steps) {
    c.Add("termination.t_final_s",
          fmt::format(
              "{} is {:.6g} steps, more than termination.max_steps = {} (raise it to run this)",
              from, work->steps, term.max_steps));
    return;
  }
  if (work->points > term.max_points) {
    c.Add("termination.t_final_s",
          fmt::format(
              "{}{} is {:.6g} record points, more than termination.max_points = {} (raise it "
              "to run this)",
              from,
              work->steps_per_point > 1 ? fmt::format(", {} steps a point", work->steps_per_point)
                                        : "",
              work->points, term.max_points));
  }
}

}  // namespace

std::optional<RunWork> RunWorkBound(const RunConfig& config) {
  const IntegrationConfig& i = config.integration;
  const bool chosen = i.tolerance_ft || i.tolerance_deg;
  // With a tolerance the step is chosen by pilot runs down to the finest pilot
  // step (core/step_choice.hpp), which bounds both (a point at every step).
  const double dt = chosen ? kCoarsestPilotStep_s / (1 << (kPilotLevels - 1)) : i.dt_s;
  const double span = config.termination.t_final_s - config.initial.t_s;
  if (!std::isfinite(span) || !(span > 0.0) || !(dt > 0.0) || i.kint < 1) return std::nullopt;
  RunWork w;
  w.step_chosen = chosen;
  w.dt_s = dt;
  w.steps = span / dt;
  w.steps_per_point = chosen || i.record_every_step ? 1 : i.kint;
  w.points = w.steps / w.steps_per_point;
  return w;
}

std::vector<std::string> ValidateRunConfig(const RunConfig& config) {
  std::vector<std::string> problems;
  Checker c(&problems);
  if (config.title.find('\0') != std::string::npos)
    c.Add("title", "must not hold a NUL character (records store it as an HDF5 string)");
  CheckStore(config.store, c);
  CheckFlight(config.flight, c);

  const CarriageConfig& carriage = config.carriage;
  c.Finite("carriage.incidence_pitch_deg", carriage.incidence_pitch_deg);
  c.Finite("carriage.incidence_yaw_deg", carriage.incidence_yaw_deg);
  c.Finite("carriage.incidence_roll_deg", carriage.incidence_roll_deg);

  const InitialConfig& initial = config.initial;
  const bool t0_ok = c.Finite("initial.t_s", initial.t_s);
  c.Finite("initial.u_fps", initial.u_fps);
  c.Finite("initial.v_fps", initial.v_fps);
  c.Finite("initial.w_fps", initial.w_fps);
  c.Finite("initial.p_degps", initial.p_degps);
  c.Finite("initial.q_degps", initial.q_degps);
  c.Finite("initial.r_degps", initial.r_degps);
  c.Finite("initial.x_ft", initial.x_ft);
  c.Finite("initial.y_ft", initial.y_ft);
  c.Finite("initial.z_ft", initial.z_ft);
  c.Finite("initial.nu_deg", initial.nu_deg);
  c.Finite("initial.eta_deg", initial.eta_deg);
  c.Finite("initial.omega_deg", initial.omega_deg);

  const OffsetConfig& o = config.offsets;
  c.Finite("offsets.normal", o.normal);
  c.Finite("offsets.side", o.side);
  c.Finite("offsets.axial", o.axial);
  c.Finite("offsets.roll", o.roll);
  c.Finite("offsets.pitch", o.pitch);
  c.Finite("offsets.yaw", o.yaw);
  c.Finite("offsets.axial_ramp_per_s", o.axial_ramp_per_s);
  c.Finite("offsets.axial_ramp_delay_s", o.axial_ramp_delay_s);
  if (o.axial_max) c.Finite("offsets.axial_max", *o.axial_max);

  CheckThrust(config.thrust, c);
  CheckEjector(config.ejector, c);
  c.FiniteArray("lanyard.store_point_ft", config.lanyard.store_point_B_ft.data(), 3);
  c.FiniteArray("lanyard.aircraft_point_ft", config.lanyard.aircraft_point_B_ft.data(), 3);
  CheckStaging(config.staging, config.ejector, c);
  CheckIntegration(config.integration, c);

  const TerminationConfig& term = config.termination;
  if (c.Finite("termination.t_final_s", term.t_final_s) && t0_ok &&
      !(term.t_final_s > initial.t_s)) {
    c.Add("termination.t_final_s",
          fmt::format("must be > initial.t_s = {} s (got {})", initial.t_s, term.t_final_s));
  }
  CheckBoundedWork(config, c);
  if (term.max_miss_distance_ft) {
    c.Positive("termination.max_miss_distance_ft", *term.max_miss_distance_ft);
  }
  if (term.max_attitude_deg) c.Positive("termination.max_attitude_deg", *term.max_attitude_deg);

  const std::string& source = config.aero.source;
  if (source != "closed_form" && source != "flowfield" && source != "load_history") {
    c.Add("aero.source", fmt::format("must be 'closed_form', 'flowfield' or 'load_history' (got '{}')",
                                     source));
  }
  const ClosedFormAeroConfig& a = config.aero.closed_form;
  c.Finite("aero.closed_form.normal0", a.normal0);
  c.Finite("aero.closed_form.side0", a.side0);
  c.Finite("aero.closed_form.axial0", a.axial0);
  c.Finite("aero.closed_form.roll0", a.roll0);
  c.Finite("aero.closed_form.pitch0", a.pitch0);
  c.Finite("aero.closed_form.yaw0", a.yaw0);
  c.Finite("aero.closed_form.normal_alpha_per_rad", a.normal_alpha_per_rad);
  c.Finite("aero.closed_form.pitch_alpha_per_rad", a.pitch_alpha_per_rad);
  c.Finite("aero.closed_form.side_beta_per_rad", a.side_beta_per_rad);
  c.Finite("aero.closed_form.yaw_beta_per_rad", a.yaw_beta_per_rad);
  c.Finite("aero.closed_form.roll_beta_per_rad", a.roll_beta_per_rad);
  c.Finite("aero.closed_form.dalpha_carriage_deg", a.dalpha_carriage_deg);
  c.Finite("aero.closed_form.dbeta_carriage_deg", a.dbeta_carriage_deg);
  c.Finite("aero.closed_form.dpitch_carriage", a.dpitch_carriage);
  c.Finite("aero.closed_form.dyaw_carriage", a.dyaw_carriage);
  c.Positive("aero.closed_form.decay_length_ft", a.decay_length_ft);
  const FlowFieldAeroConfig& ff = config.aero.flowfield;
  if (ff.model != "analytic" && ff.model != "tabulated" && ff.model != "fitted") {
    c.Add("aero.flowfield.model",
          fmt::format("must be 'analytic', 'tabulated' or 'fitted' (got '{}')", ff.model));
  }
  if (ff.free_stream_axes != "alpha_beta" && ff.free_stream_axes != "cruciform") {
    c.Add("aero.flowfield.free_stream_axes",
          fmt::format("must be 'alpha_beta' or 'cruciform' (got '{}')", ff.free_stream_axes));
  }
  c.Positive("aero.flowfield.fade_length_ft", ff.fade_length_ft);
  if (ff.max_grid_points < 1)
    c.Add("aero.flowfield.max_grid_points", fmt::format("must be >= 1 (got {})", ff.max_grid_points));
  if (config.aero.source == "flowfield") {
    if (ff.model == "analytic" && ff.field_config.empty()) {
      c.Add("aero.flowfield.field_config", "must name the analytic-field config file (TOML)");
    }
    if (ff.model == "tabulated" && ff.free_stream.empty()) {
      c.Add("aero.flowfield.free_stream", "must name the free-air grid set file");
    }
    if (ff.model == "fitted" && ff.model_file.empty()) {
      c.Add("aero.flowfield.model_file", "must name the model file (storesep fit)");
    }
  }
  const LoadHistoryAeroConfig& lh = config.aero.load_history;
  if (lh.extrapolate != "error" && lh.extrapolate != "hold") {
    c.Add("aero.load_history.extrapolate",
          fmt::format("must be 'error' or 'hold' (got '{}')", lh.extrapolate));
  }
  if (lh.rotation_from_flight_deg) {
    c.FiniteArray("aero.load_history.rotation_from_flight_deg", lh.rotation_from_flight_deg->data(), 3);
  }
  if (lh.moment_point_ft) c.FiniteArray("aero.load_history.moment_point_ft", lh.moment_point_ft->data(), 3);
  if (source == "load_history") {
    if (lh.file.empty()) c.Add("aero.load_history.file", "must name the load-history table (CSV or HDF5)");
    if (lh.axes != "body" && lh.axes != "flight" && lh.axes != "pylon" && lh.axes != "rotated") {
      c.Add("aero.load_history.axes",
            fmt::format("must declare the table's axes: 'body', 'flight', 'pylon' or 'rotated' "
                        "(got '{}')", lh.axes));
    }
    if (lh.axes == "rotated" && !lh.rotation_from_flight_deg) {
      c.Add("aero.load_history.rotation_from_flight_deg",
            "must give (nu, eta, omega) of the table's axes from the flight axes, deg, when axes "
            "is 'rotated'");
    }
    if (lh.axes != "rotated" && lh.rotation_from_flight_deg) {
      c.Add("aero.load_history.rotation_from_flight_deg",
            fmt::format("applies to axes 'rotated' only (axes is '{}')", lh.axes));
    }
    if (!lh.moment_point_ft) {
      c.Add("aero.load_history.moment_point_ft",
            "must declare the point the table's moments are about: from the store cg, body axes, "
            "ft ([0, 0, 0] for the cg)");
    }
  }
  // [rig]: only the values a deck may give; what they mean is storesep::rig's.
  const RigRunConfig& rig = config.rig;
  if (!rig.kinematics.empty() && rig.kinematics != "exact" && rig.kinematics != "report") {
    c.Add("rig.kinematics", fmt::format("must be 'exact' or 'report' (got '{}')", rig.kinematics));
  }
  if (rig.noroll && (*rig.noroll < 0 || *rig.noroll > 3)) {
    c.Add("rig.noroll", fmt::format("must be 0, 1, 2 or 3 (App. L NOROLL; got {})", *rig.noroll));
  }
  if (rig.ip_mode && (*rig.ip_mode < 1 || *rig.ip_mode > 4)) {
    c.Add("rig.ip_mode", fmt::format("must be 1, 2, 3 or 4 (got {})", *rig.ip_mode));
  }
  const RigRunConfig::Prediction& rp = rig.prediction;
  if (!rp.mode.empty() && rp.mode != "fixed" && rp.mode != "adaptive" && rp.mode != "model") {
    c.Add("rig.prediction.mode",
          fmt::format("must be 'fixed', 'adaptive' or 'model' (got '{}')", rp.mode));
  }
  if (rp.band) {
    for (std::size_t i = 0; i < rp.band->size(); ++i) {
      c.Positive(fmt::format("rig.prediction.band[{}]", i), (*rp.band)[i]);
    }
  }
  if (rp.initial_interval_s) c.Positive("rig.prediction.initial_interval_s", *rp.initial_interval_s);
  if (rp.max_interval_s) c.Positive("rig.prediction.max_interval_s", *rp.max_interval_s);
  if (rp.min_interval_s) c.NonNegative("rig.prediction.min_interval_s", *rp.min_interval_s);
  if (rp.hits_to_double && *rp.hits_to_double < 1) {
    c.Add("rig.prediction.hits_to_double", fmt::format("must be >= 1 (got {})", *rp.hits_to_double));
  }
  return problems;
}

}  // namespace storesep::core
