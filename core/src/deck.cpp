#include "storesep/core/deck.hpp"

#include <fmt/core.h>
#include <toml++/toml.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "storesep/core/atmosphere.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/units.hpp"

namespace storesep::core {

std::string DeckProblem::Format() const {
  std::string out = file.empty() ? std::string() : fmt::format("{}:{}: ", file, line);
  if (!key.empty()) out += fmt::format("{}: ", key);
  return out + message;
}

namespace {

std::string JoinProblems(const std::vector<DeckProblem>& problems) {
  std::string out;
  for (const DeckProblem& p : problems) {
    if (!out.empty()) out += '\n';
    out += p.Format();
  }
  return out;
}

}  // namespace

DeckError::DeckError(std::vector<DeckProblem> problems)
    : std::runtime_error(JoinProblems(problems)), problems_(std::move(problems)) {}

namespace {

// ---------------------------------------------------------------------------
// The key schema: one row per deck key.

using Vec3Array = std::array<double, 3>;
using Coefficient6Array = std::array<double, 6>;

/// The RunConfig field a key fills; the alternative says how the key is read.
using FieldRef = std::variant<double*, std::optional<double>*, int*, std::optional<int>*, bool*,
                              std::string*, Poly5*, Vec3Array*, std::optional<Vec3Array>*,
                              std::optional<Coefficient6Array>*, ThrustMode*, EjectMode*, EjectorDirection*,
                              Sampling*, StepOption*, MotionOption*, IntegratorMethod*>;

enum class Presence {
  kDefault,      ///< absent: the RunConfig default (or the value of default_from)
  kRequired,     ///< absent: an error
  kOptional,     ///< absent: std::nullopt
  kWithEjector,  ///< required when ejector.mode is one of eject_modes
};

constexpr unsigned ModeBit(EjectMode mode) { return 1u << static_cast<int>(mode); }
/// Keys whose unit follows the ejector mode (App. G): which modes take them.
constexpr unsigned kAllEjectModes = ModeBit(EjectMode::kTime) | ModeBit(EjectMode::kStroke) |
                                    ModeBit(EjectMode::kTimeForceStrokeCutoff);
constexpr unsigned kTimeMode = ModeBit(EjectMode::kTime);
constexpr unsigned kStrokeMode = ModeBit(EjectMode::kStroke);
constexpr unsigned kStrokeCutoffModes =
    ModeBit(EjectMode::kStroke) | ModeBit(EjectMode::kTimeForceStrokeCutoff);
constexpr unsigned kTimeForceModes =
    ModeBit(EjectMode::kTime) | ModeBit(EjectMode::kTimeForceStrokeCutoff);

struct KeySpec {
  const char* path;               ///< dotted key path
  FieldRef (*field)(RunConfig&);  ///< the RunConfig field it fills
  Presence presence;
  const char* meaning;                 ///< report symbol and meaning, for messages
  const char* default_from = nullptr;  ///< key whose value is the default, if any
  unsigned eject_modes = 0;            ///< 0: any ejector mode; else the modes that take the key
};

#define STORESEP_FIELD(member) [](RunConfig& c) -> FieldRef { return &c.member; }
#define STORESEP_KEY(path, member, ...) \
  KeySpec { path, STORESEP_FIELD(member), __VA_ARGS__ }

using enum Presence;

// Keys are grouped by table, a sub-table after its parent's keys: merged_toml is
// written in this order. Adding a key is one line here (and one in
// docs/deck-reference.md, which a test checks).
// clang-format off
const std::vector<KeySpec>& Schema() {
  static const std::vector<KeySpec> schema = {
      STORESEP_KEY("title", title, kDefault, "run title"),

      STORESEP_KEY("store.name", store.name, kDefault, "store name"),
      STORESEP_KEY("store.weight_lb", store.weight_lb, kRequired, "Wt, store weight, lb"),
      STORESEP_KEY("store.ixx_slugft2", store.ixx_slugft2, kRequired, "I_XX, roll moment of inertia, slug-ft2"),
      STORESEP_KEY("store.iyy_slugft2", store.iyy_slugft2, kRequired, "I_YY, pitch moment of inertia, slug-ft2"),
      STORESEP_KEY("store.izz_slugft2", store.izz_slugft2, kRequired, "I_ZZ, yaw moment of inertia, slug-ft2"),
      STORESEP_KEY("store.ixy_slugft2", store.ixy_slugft2, kDefault, "I_XY, product of inertia, slug-ft2"),
      STORESEP_KEY("store.ixz_slugft2", store.ixz_slugft2, kDefault, "I_XZ, product of inertia, slug-ft2"),
      STORESEP_KEY("store.iyz_slugft2", store.iyz_slugft2, kDefault, "I_YZ, product of inertia, slug-ft2"),
      STORESEP_KEY("store.x_cg_ft", store.x_cg_ft, kRequired, "X_cg, nose to cg, ft"),
      STORESEP_KEY("store.length_ft", store.length_ft, kRequired, "store length, ft"),
      STORESEP_KEY("store.ref_area_ft2", store.ref_area_ft2, kRequired, "A, reference area, ft2"),
      STORESEP_KEY("store.l1_ft", store.l1_ft, kRequired, "l_1, pitching-moment reference length, ft"),
      STORESEP_KEY("store.l2_ft", store.l2_ft, kDefault, "l_2, yawing-moment reference length, ft", "store.l1_ft"),
      STORESEP_KEY("store.l3_ft", store.l3_ft, kDefault, "l_3, rolling-moment reference length, ft", "store.l2_ft"),
      STORESEP_KEY("store.clp_per_rad", store.clp_per_rad, kDefault, "C_l_p, roll damping, 1/rad"),
      STORESEP_KEY("store.cmq_per_rad", store.cmq_per_rad, kDefault, "C_m_q, pitch damping, 1/rad"),
      STORESEP_KEY("store.cnr_per_rad", store.cnr_per_rad, kDefault, "C_n_r, yaw damping, 1/rad"),
      STORESEP_KEY("store.dx_m_cg_ft", store.dx_m_cg_ft, kDefault, "Delta X_m,cg, cg to pitching-moment center, ft"),
      STORESEP_KEY("store.dx_n_cg_ft", store.dx_n_cg_ft, kDefault, "Delta X_n,cg, cg to yawing-moment center, ft"),

      STORESEP_KEY("flight.mach", flight.mach, kRequired, "M_B, flight Mach number"),
      STORESEP_KEY("flight.altitude_ft", flight.altitude_ft, kRequired, "h, simulated pressure altitude, ft"),
      STORESEP_KEY("flight.dive_deg", flight.dive_deg, kDefault, "gamma, dive angle, deg"),
      STORESEP_KEY("flight.bank_deg", flight.bank_deg, kDefault, "phi_A/C, bank angle, deg"),
      STORESEP_KEY("flight.aircraft_alpha_deg", flight.aircraft_alpha_deg, kDefault, "alpha, aircraft angle of attack, deg"),
      STORESEP_KEY("flight.aircraft_beta_deg", flight.aircraft_beta_deg, kDefault, "beta, aircraft sideslip, deg"),
      STORESEP_KEY("flight.load_factor", flight.load_factor, kDefault, "N_Z, aircraft g-loading (pull-up > 1)"),

      STORESEP_KEY("carriage.incidence_pitch_deg", carriage.incidence_pitch_deg, kDefault, "I_P, pitch incidence, deg"),
      STORESEP_KEY("carriage.incidence_yaw_deg", carriage.incidence_yaw_deg, kDefault, "I_Y, yaw incidence, deg"),
      STORESEP_KEY("carriage.incidence_roll_deg", carriage.incidence_roll_deg, kDefault, "I_R, roll incidence, deg"),

      STORESEP_KEY("initial.postlaunch", initial.postlaunch, kDefault, "POST, start from the given state"),
      STORESEP_KEY("initial.t_s", initial.t_s, kDefault, "t_o, initial time, s"),
      STORESEP_KEY("initial.x_ft", initial.x_ft, kDefault, "X_I,o, postlaunch position, ft"),
      STORESEP_KEY("initial.y_ft", initial.y_ft, kDefault, "Y_I,o, postlaunch position, ft"),
      STORESEP_KEY("initial.z_ft", initial.z_ft, kDefault, "Z_I,o, postlaunch position, ft"),
      STORESEP_KEY("initial.nu_deg", initial.nu_deg, kDefault, "nu_I,o, postlaunch pitch, deg"),
      STORESEP_KEY("initial.eta_deg", initial.eta_deg, kDefault, "eta_I,o, postlaunch yaw, deg"),
      STORESEP_KEY("initial.omega_deg", initial.omega_deg, kDefault, "omega_I,o, postlaunch roll, deg"),
      STORESEP_KEY("initial.u_fps", initial.u_fps, kDefault, "u_o, ft/s"),
      STORESEP_KEY("initial.v_fps", initial.v_fps, kDefault, "v_o, ft/s"),
      STORESEP_KEY("initial.w_fps", initial.w_fps, kDefault, "w_o, ft/s"),
      STORESEP_KEY("initial.p_degps", initial.p_degps, kDefault, "p_o, deg/s"),
      STORESEP_KEY("initial.q_degps", initial.q_degps, kDefault, "q_o, deg/s"),
      STORESEP_KEY("initial.r_degps", initial.r_degps, kDefault, "r_o, deg/s"),

      STORESEP_KEY("offsets.normal", offsets.normal, kDefault, "(C_N,o)_o"),
      STORESEP_KEY("offsets.side", offsets.side, kDefault, "(C_Y,o)_o"),
      STORESEP_KEY("offsets.axial", offsets.axial, kDefault, "(C_A,o)_o"),
      STORESEP_KEY("offsets.roll", offsets.roll, kDefault, "(C_l,o)_o"),
      STORESEP_KEY("offsets.pitch", offsets.pitch, kDefault, "(C_m,o)_o"),
      STORESEP_KEY("offsets.yaw", offsets.yaw, kDefault, "(C_n,o)_o"),
      STORESEP_KEY("offsets.axial_ramp_per_s", offsets.axial_ramp_per_s, kDefault, "dC_A,o/dt, 1/s"),
      STORESEP_KEY("offsets.axial_ramp_delay_s", offsets.axial_ramp_delay_s, kDefault, "t_COF, s"),
      STORESEP_KEY("offsets.axial_max", offsets.axial_max, kOptional, "(C_A,o)_max"),

      STORESEP_KEY("thrust.mode", thrust.mode, kDefault, "THRUST"),
      STORESEP_KEY("thrust.poly1_lb", thrust.poly1_lb, kDefault, "a_n, thrust polynomial, lb"),
      STORESEP_KEY("thrust.poly2_lb", thrust.poly2_lb, kDefault, "b_n, thrust polynomial, lb"),
      STORESEP_KEY("thrust.breakpoint_s", thrust.breakpoint_s, kOptional, "t_2, s"),
      STORESEP_KEY("thrust.delay_s", thrust.delay_s, kDefault, "t_D, s"),
      STORESEP_KEY("thrust.lanyard_length_ft", thrust.lanyard_length_ft, kDefault, "Z_L, ft"),
      STORESEP_KEY("thrust.jet_damping_roll_fts", thrust.jet_damping_roll_fts, kDefault, "C_jd_l, ft/s"),
      STORESEP_KEY("thrust.jet_damping_pitch_fts", thrust.jet_damping_pitch_fts, kDefault, "C_jd_m, ft/s"),
      STORESEP_KEY("thrust.jet_damping_yaw_fts", thrust.jet_damping_yaw_fts, kDefault, "C_jd_n, ft/s"),

      STORESEP_KEY("ejector.mode", ejector.mode, kDefault, "EJECT"),
      STORESEP_KEY("ejector.x_fe_ft", ejector.x_fe_ft, kWithEjector, "X_FE, nose to forward piston, ft", nullptr, kAllEjectModes),
      STORESEP_KEY("ejector.dx_ae_ft", ejector.dx_ae_ft, kDefault, "Delta X_AE, forward to aft piston, ft"),
      STORESEP_KEY("ejector.omega_m_deg", ejector.omega_m_deg, kDefault, "omega_m, force angle, deg"),
      STORESEP_KEY("ejector.direction", ejector.direction, kDefault, "line of action of the ejector forces"),
      STORESEP_KEY("ejector.forward.poly1_lb", ejector.forward.poly1_lb, kDefault, "c_n, forward piston force, lb"),
      STORESEP_KEY("ejector.forward.poly2_lb", ejector.forward.poly2_lb, kDefault, "d_n, forward piston force, lb"),
      STORESEP_KEY("ejector.forward.cutoff_s", ejector.forward.cutoff, kWithEjector, "Z_E1, forward piston time of action, s", nullptr, kTimeMode),
      STORESEP_KEY("ejector.forward.cutoff_ft", ejector.forward.cutoff, kWithEjector, "Z_E1, forward piston stroke length, ft", nullptr, kStrokeCutoffModes),
      STORESEP_KEY("ejector.forward.breakpoint_s", ejector.forward.breakpoint, kOptional, "C_1B, forward polynomial breakpoint, s", nullptr, kTimeForceModes),
      STORESEP_KEY("ejector.forward.breakpoint_ft", ejector.forward.breakpoint, kOptional, "C_1B, forward polynomial breakpoint, ft", nullptr, kStrokeMode),
      STORESEP_KEY("ejector.aft.poly1_lb", ejector.aft.poly1_lb, kDefault, "e_n, aft piston force, lb"),
      STORESEP_KEY("ejector.aft.poly2_lb", ejector.aft.poly2_lb, kDefault, "f_n, aft piston force, lb"),
      STORESEP_KEY("ejector.aft.cutoff_s", ejector.aft.cutoff, kWithEjector, "Z_E2, aft piston time of action, s", nullptr, kTimeMode),
      STORESEP_KEY("ejector.aft.cutoff_ft", ejector.aft.cutoff, kWithEjector, "Z_E2, aft piston stroke length, ft", nullptr, kStrokeCutoffModes),
      STORESEP_KEY("ejector.aft.breakpoint_s", ejector.aft.breakpoint, kOptional, "C_2B, aft polynomial breakpoint, s", nullptr, kTimeForceModes),
      STORESEP_KEY("ejector.aft.breakpoint_ft", ejector.aft.breakpoint, kOptional, "C_2B, aft polynomial breakpoint, ft", nullptr, kStrokeMode),

      STORESEP_KEY("lanyard.store_point_ft", lanyard.store_point_B_ft, kDefault, "(-X_o, -Y_o, -Z_o), ft"),
      STORESEP_KEY("lanyard.aircraft_point_ft", lanyard.aircraft_point_B_ft, kDefault, "(-X_1, -Y_1, -Z_1), ft"),

      STORESEP_KEY("staging.motion", staging.motion, kDefault, "MOTION, staged separation option"),
      STORESEP_KEY("staging.center_to_cg_ft", staging.center_to_cg_ft, kDefault, "(X_o, Y_o, Z_o), rotation center to cg, ft"),
      STORESEP_KEY("staging.pitch_release_deg", staging.pitch_release_deg, kOptional, "Delta theta_R, pivot release pitch travel, deg"),
      STORESEP_KEY("staging.rail_x1_ft", staging.rail_x1_ft, kDefault, "X_P,1, translate-only hook travel, ft"),
      STORESEP_KEY("staging.rail_x2_ft", staging.rail_x2_ft, kDefault, "X_P,2, hook travel to leave the rail, ft"),

      STORESEP_KEY("integration.method", integration.method, kDefault, "integrator (Adams-Moulton, or CVODE to cross-check)"),
      STORESEP_KEY("integration.rtol", integration.rtol, kDefault, "CVODE relative tolerance"),
      STORESEP_KEY("integration.atol", integration.atol, kDefault, "CVODE absolute tolerance"),
      STORESEP_KEY("integration.dt_s", integration.dt_s, kDefault, "integration time increment, s"),
      STORESEP_KEY("integration.kint", integration.kint, kDefault, "K_int, integrations per data cycle"),
      STORESEP_KEY("integration.sampling", integration.sampling, kDefault, "aero sampling"),
      STORESEP_KEY("integration.step", integration.step, kDefault, "STEP"),
      STORESEP_KEY("integration.zstep_ft", integration.zstep_ft, kDefault, "ZSTEP, ft"),
      STORESEP_KEY("integration.record_every_step", integration.record_every_step, kDefault, "record every pass"),
      STORESEP_KEY("integration.locate_events", integration.locate_events, kDefault, "split an Adams-Moulton step at an event inside it"),
      STORESEP_KEY("integration.tolerance_ft", integration.tolerance_ft, kOptional, "position error the chosen dt may give, ft"),
      STORESEP_KEY("integration.tolerance_deg", integration.tolerance_deg, kOptional, "attitude error the chosen dt may give, deg"),

      STORESEP_KEY("termination.t_final_s", termination.t_final_s, kDefault, "final time, s"),
      STORESEP_KEY("termination.max_steps", termination.max_steps, kDefault, "integration steps a run may take"),
      STORESEP_KEY("termination.max_points", termination.max_points, kDefault, "record points a run may write"),
      STORESEP_KEY("termination.max_miss_distance_ft", termination.max_miss_distance_ft, kOptional, "miss-distance bound, ft"),
      STORESEP_KEY("termination.max_attitude_deg", termination.max_attitude_deg, kOptional, "attitude bound, deg"),

      STORESEP_KEY("aero.source", aero.source, kDefault, "aero source"),
      STORESEP_KEY("aero.flowfield.model", aero.flowfield.model, kDefault, "flow-field model: analytic, tabulated or fitted"),
      STORESEP_KEY("aero.flowfield.field_config", aero.flowfield.field_config, kDefault, "analytic-field config file (TOML)"),
      STORESEP_KEY("aero.flowfield.field", aero.flowfield.field, kDefault, "analytic field name, or none"),
      STORESEP_KEY("aero.flowfield.free_stream", aero.flowfield.free_stream, kDefault, "free-air grid set file"),
      STORESEP_KEY("aero.flowfield.interference_grid", aero.flowfield.interference_grid, kDefault, "interference grid set file"),
      STORESEP_KEY("aero.flowfield.free_stream_axes", aero.flowfield.free_stream_axes, kDefault, "free-stream table axes"),
      STORESEP_KEY("aero.flowfield.fade_length_ft", aero.flowfield.fade_length_ft, kDefault, "out-of-grid fade length, ft"),
      STORESEP_KEY("aero.flowfield.model_file", aero.flowfield.model_file, kDefault, "fitted model file (storesep fit)"),
      STORESEP_KEY("aero.flowfield.max_grid_points", aero.flowfield.max_grid_points, kDefault, "points a grid file may hold"),
      STORESEP_KEY("aero.load_history.file", aero.load_history.file, kDefault, "load-history table (CSV or HDF5)"),
      STORESEP_KEY("aero.load_history.axes", aero.load_history.axes, kDefault, "axes of the table's components: body, flight, pylon or rotated"),
      STORESEP_KEY("aero.load_history.rotation_from_flight_deg", aero.load_history.rotation_from_flight_deg, kOptional, "(nu, eta, omega) of the table's axes from the flight axes, deg"),
      STORESEP_KEY("aero.load_history.moment_point_ft", aero.load_history.moment_point_ft, kOptional, "moment reference point from the cg, body axes, ft"),
      STORESEP_KEY("aero.load_history.extrapolate", aero.load_history.extrapolate, kDefault, "beyond the table: error or hold"),
      STORESEP_KEY("aero.closed_form.normal0", aero.closed_form.normal0, kDefault, "C_N constant part"),
      STORESEP_KEY("aero.closed_form.side0", aero.closed_form.side0, kDefault, "C_Y constant part"),
      STORESEP_KEY("aero.closed_form.axial0", aero.closed_form.axial0, kDefault, "C_A constant part"),
      STORESEP_KEY("aero.closed_form.roll0", aero.closed_form.roll0, kDefault, "C_l constant part"),
      STORESEP_KEY("aero.closed_form.pitch0", aero.closed_form.pitch0, kDefault, "C_m constant part"),
      STORESEP_KEY("aero.closed_form.yaw0", aero.closed_form.yaw0, kDefault, "C_n constant part"),
      STORESEP_KEY("aero.closed_form.normal_alpha_per_rad", aero.closed_form.normal_alpha_per_rad, kDefault, "C_N_alpha, 1/rad"),
      STORESEP_KEY("aero.closed_form.pitch_alpha_per_rad", aero.closed_form.pitch_alpha_per_rad, kDefault, "C_m_alpha, 1/rad"),
      STORESEP_KEY("aero.closed_form.side_beta_per_rad", aero.closed_form.side_beta_per_rad, kDefault, "C_Y_beta, 1/rad"),
      STORESEP_KEY("aero.closed_form.yaw_beta_per_rad", aero.closed_form.yaw_beta_per_rad, kDefault, "C_n_beta, 1/rad"),
      STORESEP_KEY("aero.closed_form.roll_beta_per_rad", aero.closed_form.roll_beta_per_rad, kDefault, "C_l_beta, 1/rad"),
      STORESEP_KEY("aero.closed_form.dalpha_carriage_deg", aero.closed_form.dalpha_carriage_deg, kDefault, "Delta alpha_s at carriage, deg"),
      STORESEP_KEY("aero.closed_form.dbeta_carriage_deg", aero.closed_form.dbeta_carriage_deg, kDefault, "Delta beta_s at carriage, deg"),
      STORESEP_KEY("aero.closed_form.dpitch_carriage", aero.closed_form.dpitch_carriage, kDefault, "Delta C_m at carriage"),
      STORESEP_KEY("aero.closed_form.dyaw_carriage", aero.closed_form.dyaw_carriage, kDefault, "Delta C_n at carriage"),
      STORESEP_KEY("aero.closed_form.decay_length_ft", aero.closed_form.decay_length_ft, kDefault, "L, increment decay length, ft"),

      // Carried for storesep::rig, which interprets them (docs/rig.md); unset: the rig setup's.
      STORESEP_KEY("rig.setup", rig.setup, kDefault, "rig setup file (the installation)"),
      STORESEP_KEY("rig.kinematics", rig.kinematics, kDefault, "CTS kinematics: exact or report (App. K)"),
      STORESEP_KEY("rig.noroll", rig.noroll, kOptional, "NOROLL, nonrolling-sting option 0-3 (App. L)"),
      STORESEP_KEY("rig.ip_mode", rig.ip_mode, kOptional, "Set CTS to IP mode 1-4 (Section 2.2.7)"),
      STORESEP_KEY("rig.prediction.mode", rig.prediction.mode, kDefault, "data cycle: fixed, adaptive (1968 prediction) or model (fitted model plus bias)"),
      STORESEP_KEY("rig.prediction.model_file", rig.prediction.model_file, kDefault, "model file of mode model (storesep fit)"),
      STORESEP_KEY("rig.prediction.band", rig.prediction.band, kOptional, "acceptance band per coefficient"),
      STORESEP_KEY("rig.prediction.initial_interval_s", rig.prediction.initial_interval_s, kOptional, "initial prediction interval, s"),
      STORESEP_KEY("rig.prediction.max_interval_s", rig.prediction.max_interval_s, kOptional, "largest prediction interval, s"),
      STORESEP_KEY("rig.prediction.min_interval_s", rig.prediction.min_interval_s, kOptional, "smallest prediction interval, s"),
      STORESEP_KEY("rig.prediction.hits_to_double", rig.prediction.hits_to_double, kOptional, "hits in a row before the interval doubles"),
  };
  return schema;
}
// clang-format on

#undef STORESEP_KEY
#undef STORESEP_FIELD

// Names of the enumerated keys: the string a deck writes and the report's flag
// value. A deck may give the integer flag instead where `flag` is not null.
struct EnumEntry {
  const char* name;
  int value;
};

struct EnumTable {
  std::vector<EnumEntry> names;
  const char* flag;  ///< report flag name (integers accepted), or nullptr
};

const EnumTable& EnumTableFor(const ThrustMode*) {
  static const EnumTable t{{{"none", 0}, {"no_delay", 1}, {"time_delay", 2}, {"lanyard", 3}},
                           "THRUST"};
  return t;
}
const EnumTable& EnumTableFor(const EjectMode*) {
  static const EnumTable t{
      {{"none", 0}, {"time", 1}, {"stroke", 2}, {"time_force_stroke_cutoff", 3}}, "EJECT"};
  return t;
}
const EnumTable& EnumTableFor(const EjectorDirection*) {
  static const EnumTable t{{{"body", static_cast<int>(EjectorDirection::kBody)},
                            {"carriage", static_cast<int>(EjectorDirection::kCarriage)}},
                           nullptr};
  return t;
}
const EnumTable& EnumTableFor(const Sampling*) {
  static const EnumTable t{{{"data_cycle", static_cast<int>(Sampling::kDataCycle)},
                            {"continuous", static_cast<int>(Sampling::kContinuous)}},
                           nullptr};
  return t;
}
const EnumTable& EnumTableFor(const IntegratorMethod*) {
  static const EnumTable t{{{"adams_moulton", static_cast<int>(IntegratorMethod::kAdamsMoulton)},
                            {"cvode_adams", static_cast<int>(IntegratorMethod::kCvodeAdams)},
                            {"cvode_bdf", static_cast<int>(IntegratorMethod::kCvodeBdf)}},
                           nullptr};
  return t;
}
const EnumTable& EnumTableFor(const StepOption*) {
  static const EnumTable t{{{"none", 0}, {"double_both", 1}, {"double_data_cycle", 2}}, "STEP"};
  return t;
}

const EnumTable& EnumTableFor(const MotionOption*) {
  static const EnumTable t{{{"free", 0},
                            {"pivot_pitch", 1},
                            {"pivot_pitch_yaw", 2},
                            {"pivot_pitch_yaw_roll", 3},
                            {"rail_translate", 4},
                            {"rail_pitch", 5},
                            {"rail_yaw", 6},
                            {"rail_pitch_yaw", 7},
                            {"ejector_plane", 8}},
                           "MOTION"};
  return t;
}

template <class E>
const char* EnumName(E value) {
  for (const auto& n : EnumTableFor(static_cast<const E*>(nullptr)).names) {
    if (n.value == static_cast<int>(value)) return n.name;
  }
  return "?";
}

const KeySpec* FindSpec(std::string_view path) {
  for (const KeySpec& spec : Schema()) {
    if (path == spec.path) return &spec;
  }
  return nullptr;
}

// ---------------------------------------------------------------------------
// Small helpers.

std::string JoinPath(std::string_view prefix, std::string_view key) {
  if (prefix.empty()) return std::string(key);
  return fmt::format("{}.{}", prefix, key);
}

std::string ParentPath(std::string_view path) {
  const auto dot = path.rfind('.');
  return dot == std::string_view::npos ? std::string() : std::string(path.substr(0, dot));
}

std::string LeafName(std::string_view path) {
  const auto dot = path.rfind('.');
  return std::string(dot == std::string_view::npos ? path : path.substr(dot + 1));
}

/// Optimal-string-alignment edit distance (Levenshtein plus adjacent swaps).
int EditDistance(std::string_view a, std::string_view b) {
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<int>> d(n + 1, std::vector<int>(m + 1));
  for (size_t i = 0; i <= n; ++i) d[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= m; ++j) d[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= n; ++i) {
    for (size_t j = 1; j <= m; ++j) {
      const int cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) {
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    }
  }
  return d[n][m];
}

/// Largest edit distance at which an unknown name gets a suggestion.
constexpr int kMaxSuggestionDistance = 3;

/// The closest of candidates to name within kMaxSuggestionDistance (and closer
/// than the candidate's own length, so that nothing unrelated is offered).
std::optional<std::string> Closest(std::string_view name,
                                   const std::vector<std::string>& candidates) {
  std::optional<std::string> best;
  int best_distance = kMaxSuggestionDistance + 1;
  for (const std::string& c : candidates) {
    const int d = EditDistance(name, c);
    if (d < best_distance && d < static_cast<int>(c.size())) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

std::string TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return fmt::format("a string (\"{}\")", *node.value<std::string>());
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::date:
      return "a date";
    case toml::node_type::time:
      return "a time";
    case toml::node_type::date_time:
      return "a date-time";
    default:
      return "nothing";
  }
}

int LineOf(const toml::node& node) { return static_cast<int>(node.source().begin.line); }

// ---------------------------------------------------------------------------
// Reading one value into its field. Each reader returns the problem, if any.

using ReadResult = std::optional<std::string>;

ReadResult ReadNumber(const toml::node& node, double& out) {
  if (const auto* i = node.as_integer()) {
    out = static_cast<double>(i->get());
  } else if (const auto* f = node.as_floating_point()) {
    out = f->get();
  } else {
    return fmt::format("expected a number, got {}", TypeName(node));
  }
  if (!std::isfinite(out)) return fmt::format("must be finite (got {})", out);
  return std::nullopt;
}

template <size_t N>
ReadResult ReadNumbers(const toml::node& node, std::array<double, N>& out, std::string_view what) {
  const toml::array* array = node.as_array();
  if (array == nullptr) {
    return fmt::format("expected an array of {} numbers ({}), got {}", N, what, TypeName(node));
  }
  if (array->size() != N) {
    return fmt::format("expected an array of exactly {} numbers ({}), got {} element{}", N, what,
                       array->size(), array->size() == 1 ? "" : "s");
  }
  std::string problems;
  for (size_t i = 0; i < N; ++i) {
    if (ReadResult r = ReadNumber(*array->get(i), out[i])) {
      problems += fmt::format("{}element [{}] {}", problems.empty() ? "" : "; ", i, *r);
    }
  }
  if (!problems.empty()) return problems;
  return std::nullopt;
}

template <class E>
ReadResult ReadEnum(const toml::node& node, E& out) {
  const EnumTable& table = EnumTableFor(static_cast<const E*>(nullptr));
  std::string choices;
  std::vector<std::string> names;
  for (size_t i = 0; i < table.names.size(); ++i) {
    names.push_back(table.names[i].name);
    choices += fmt::format("{}'{}'", i == 0 ? "" : (i + 1 == table.names.size() ? " or " : ", "),
                           table.names[i].name);
  }
  if (table.flag != nullptr) {
    choices += fmt::format(" (or {} 0-{})", table.flag, table.names.size() - 1);
  }
  if (const auto* s = node.as_string()) {
    for (const auto& n : table.names) {
      if (s->get() == n.name) {
        out = static_cast<E>(n.value);
        return std::nullopt;
      }
    }
    std::string message = fmt::format("expected {}, got '{}'", choices, s->get());
    if (auto near = Closest(s->get(), names)) message += fmt::format("; did you mean '{}'?", *near);
    return message;
  }
  if (const auto* i = node.as_integer(); i != nullptr && table.flag != nullptr) {
    for (const auto& n : table.names) {
      if (i->get() == n.value) {
        out = static_cast<E>(n.value);
        return std::nullopt;
      }
    }
    return fmt::format("expected {}, got {}", choices, i->get());
  }
  return fmt::format("expected {}, got {}", choices, TypeName(node));
}

ReadResult ReadValue(const toml::node& node, FieldRef field) {
  struct Reader {
    const toml::node& node;
    ReadResult operator()(double* out) const { return ReadNumber(node, *out); }
    ReadResult operator()(std::optional<double>* out) const {
      double v = 0.0;
      ReadResult r = ReadNumber(node, v);
      *out = v;
      return r;
    }
    ReadResult operator()(int* out) const {
      const auto* i = node.as_integer();
      if (i == nullptr) return fmt::format("expected an integer, got {}", TypeName(node));
      if (i->get() < std::numeric_limits<int>::min() ||
          i->get() > std::numeric_limits<int>::max()) {
        return fmt::format("integer {} is out of range", i->get());
      }
      *out = static_cast<int>(i->get());
      return std::nullopt;
    }
    ReadResult operator()(std::optional<int>* out) const {
      int v = 0;
      ReadResult r = (*this)(&v);
      if (!r) *out = v;
      return r;
    }
    ReadResult operator()(std::optional<Coefficient6Array>* out) const {
      Coefficient6Array v{};
      ReadResult r = ReadNumbers(node, v, "C_N, C_Y, C_A, C_l, C_m, C_n");
      if (!r) *out = v;
      return r;
    }
    ReadResult operator()(bool* out) const {
      const auto* b = node.as_boolean();
      if (b == nullptr)
        return fmt::format("expected a boolean (true or false), got {}", TypeName(node));
      *out = b->get();
      return std::nullopt;
    }
    ReadResult operator()(std::string* out) const {
      const auto* s = node.as_string();
      if (s == nullptr) return fmt::format("expected a string, got {}", TypeName(node));
      *out = s->get();
      return std::nullopt;
    }
    ReadResult operator()(Poly5* out) const {
      return ReadNumbers(node, *out, "polynomial coefficients c0..c5");
    }
    ReadResult operator()(Vec3Array* out) const { return ReadNumbers(node, *out, "x, y, z"); }
    ReadResult operator()(std::optional<Vec3Array>* out) const {
      Vec3Array v{};
      ReadResult r = ReadNumbers(node, v, "x, y, z");
      if (!r) *out = v;
      return r;
    }
    ReadResult operator()(ThrustMode* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(EjectMode* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(EjectorDirection* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(Sampling* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(StepOption* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(IntegratorMethod* out) const { return ReadEnum(node, *out); }
    ReadResult operator()(MotionOption* out) const { return ReadEnum(node, *out); }
  };
  return std::visit(Reader{node}, field);
}

/// Copies the value of one field into another of the same type (derived defaults).
void CopyField(FieldRef to, FieldRef from) {
  std::visit(
      [&](auto* dst) {
        using T = std::remove_pointer_t<decltype(dst)>;
        if (auto* const* src = std::get_if<T*>(&from)) *dst = **src;
      },
      to);
}

// ---------------------------------------------------------------------------
// Writing the merged document as TOML, in schema order.

std::string TomlFloat(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = fmt::format("{}", v);  // shortest representation that round-trips
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string TomlValue(const toml::node& node) {
  if (const auto* a = node.as_array()) {
    std::string out = "[";
    for (size_t i = 0; i < a->size(); ++i) {
      if (i > 0) out += ", ";
      out += TomlValue(*a->get(i));
    }
    return out + "]";
  }
  // JSON's string escapes are TOML basic-string escapes.
  if (const auto* s = node.as_string()) return JsonQuoted(s->get());
  if (const auto* i = node.as_integer()) return fmt::format("{}", i->get());
  if (const auto* f = node.as_floating_point()) return TomlFloat(f->get());
  if (const auto* b = node.as_boolean()) return b->get() ? "true" : "false";
  std::ostringstream os;  // dates and times: never valid in a deck, kept for completeness
  os << toml::toml_formatter{node};
  return os.str();
}

const toml::node* FindNode(const toml::table& root, std::string_view path) {
  const toml::node* node = &root;
  size_t start = 0;
  while (true) {
    const toml::table* table = node->as_table();
    if (table == nullptr) return nullptr;
    const size_t dot = path.find('.', start);
    const std::string_view part =
        path.substr(start, dot == std::string_view::npos ? std::string_view::npos : dot - start);
    node = table->get(part);
    if (node == nullptr) return nullptr;
    if (dot == std::string_view::npos) return node;
    start = dot + 1;
  }
}

std::string WriteMergedToml(const toml::table& root) {
  std::string out;
  std::string current_table;
  for (const KeySpec& spec : Schema()) {
    const toml::node* node = FindNode(root, spec.path);
    if (node == nullptr || node->is_table()) continue;
    const std::string table = ParentPath(spec.path);
    if (table != current_table) {
      out += fmt::format("{}[{}]\n", out.empty() ? "" : "\n", table);
      current_table = table;
    }
    out += fmt::format("{} = {}\n", LeafName(spec.path), TomlValue(*node));
  }
  return out;
}

// ---------------------------------------------------------------------------
// Loading: parse, merge with origins, fill, validate.

struct DeckSource {
  std::string name;
  std::string text;
};

struct Origin {
  std::string file;
  int line = 0;
};

class DeckBuilder {
 public:
  explicit DeckBuilder(std::vector<std::string> files) : files_(std::move(files)) {}

  void Merge(const toml::table& doc, const std::string& file) { MergeTable(root_, doc, "", file); }

  void AddProblem(std::string file, int line, std::string key, std::string message) {
    problems_.push_back({std::move(file), line, std::move(key), std::move(message)});
  }

  const std::vector<DeckProblem>& problems() const { return problems_; }

  /// Fills and validates; throws DeckError with every problem found so far.
  Deck Build() {
    FindUnknownKeys(root_, "");
    RunConfig config = Fill();
    Validate(config);
    ThrowIfProblems();
    Deck deck;
    deck.files = files_;
    deck.merged_toml = WriteMergedToml(root_);
    deck.config = std::move(config);
    return deck;
  }

  void ThrowIfProblems() {
    if (problems_.empty()) return;
    // Reading order: file by file in merge order, then by line.
    auto file_index = [&](const std::string& f) {
      const auto it = std::find(files_.begin(), files_.end(), f);
      return static_cast<size_t>(it - files_.begin());
    };
    std::stable_sort(problems_.begin(), problems_.end(),
                     [&](const DeckProblem& a, const DeckProblem& b) {
                       const size_t fa = file_index(a.file), fb = file_index(b.file);
                       if (fa != fb) return fa < fb;
                       return a.line < b.line;
                     });
    throw DeckError(problems_);
  }

 private:
  void RecordOrigins(const toml::node& node, const std::string& path, const std::string& file) {
    if (const toml::table* t = node.as_table()) {
      origins_.try_emplace(path, Origin{file, LineOf(node)});  // a table keeps its first origin
      for (auto&& [k, v] : *t) RecordOrigins(v, JoinPath(path, k.str()), file);
    } else {
      origins_[path] = Origin{file, LineOf(node)};  // a value keeps its last
    }
  }

  void MergeTable(toml::table& dst, const toml::table& src, const std::string& prefix,
                  const std::string& file) {
    for (auto&& [k, v] : src) {
      const std::string path = JoinPath(prefix, k.str());
      toml::node* existing = dst.get(k.str());
      if (existing != nullptr && existing->is_table() && v.is_table()) {
        MergeTable(*existing->as_table(), *v.as_table(), path, file);
        continue;
      }
      if (existing != nullptr && existing->is_table() != v.is_table()) {
        const Origin& before = origins_[path];
        AddProblem(
            file, LineOf(v), path,
            fmt::format("is {} here but {} in {}:{}; a key cannot be both a table and a value",
                        v.is_table() ? "a table" : "a value",
                        existing->is_table() ? "a table" : "a value", before.file, before.line));
        continue;
      }
      const auto& key = k;  // clang 14 captures no structured binding
      v.visit([&](const auto& value) { dst.insert_or_assign(key, value); });
      RecordOrigins(v, path, file);
    }
  }

  /// Where to point for a key that no deck set: the table it belongs in (the
  /// first file that opened it), else the first deck file.
  Origin Anchor(const std::string& path) const {
    for (std::string p = ParentPath(path); !p.empty(); p = ParentPath(p)) {
      if (const auto it = origins_.find(p); it != origins_.end()) return it->second;
    }
    return Origin{files_.empty() ? std::string() : files_.front(), 0};
  }

  Origin OriginOf(const std::string& path) const {
    if (const auto it = origins_.find(path); it != origins_.end()) return it->second;
    return Anchor(path);
  }

  void KeyProblem(const std::string& path, std::string message) {
    const Origin o = OriginOf(path);
    AddProblem(o.file, o.line, path, std::move(message));
    problem_keys_.insert(path);
  }

  static const std::set<std::string>& KnownTables() {
    static const std::set<std::string> tables = [] {
      std::set<std::string> t;
      for (const KeySpec& spec : Schema()) {
        for (std::string p = ParentPath(spec.path); !p.empty(); p = ParentPath(p)) t.insert(p);
      }
      return t;
    }();
    return tables;
  }

  /// Names known directly inside table `prefix`, keys and sub-tables.
  static std::vector<std::string> KnownChildren(const std::string& prefix) {
    std::vector<std::string> names;
    auto add = [&](const std::string& path) {
      if (ParentPath(path) != prefix) return;
      const std::string leaf = LeafName(path);
      if (std::find(names.begin(), names.end(), leaf) == names.end()) names.push_back(leaf);
    };
    for (const KeySpec& spec : Schema()) {
      add(spec.path);
      for (std::string p = ParentPath(spec.path); !p.empty(); p = ParentPath(p)) add(p);
    }
    return names;
  }

  std::string UnknownKeyMessage(const std::string& prefix, const std::string& name) const {
    std::string message = fmt::format("unknown key '{}'", name);
    // The right name in the wrong table ("mach" under [store]): the full path.
    for (const KeySpec& spec : Schema()) {
      if (LeafName(spec.path) == name)
        return message + fmt::format("; did you mean '{}'?", spec.path);
    }
    if (auto near = Closest(name, KnownChildren(prefix))) {
      return message + fmt::format("; did you mean '{}'?", *near);
    }
    return message +
           (prefix.empty() ? std::string(" at the top level") : fmt::format(" in [{}]", prefix));
  }

  void FindUnknownKeys(const toml::table& table, const std::string& prefix) {
    for (auto&& [k, v] : table) {
      const std::string path = JoinPath(prefix, k.str());
      if (k.str().find('.') != std::string_view::npos) {
        // A quoted key such as "store.weight_lb" = 1 is one key with a dot in
        // its name, not a path: it would otherwise be silently ignored.
        KeyProblem(path, fmt::format("unknown key \"{}\" (a quoted key is one name; write the path "
                                     "without quotes)",
                                     k.str()));
        continue;
      }
      if (FindSpec(path) != nullptr) continue;  // read (and type-checked) by Fill
      if (KnownTables().count(path) != 0) {
        if (const toml::table* sub = v.as_table()) {
          FindUnknownKeys(*sub, path);
        } else {
          KeyProblem(path, fmt::format("expected a table [{}], got {}", path, TypeName(v)));
        }
        continue;
      }
      KeyProblem(path, UnknownKeyMessage(prefix, std::string(k.str())));
    }
  }

  void ResolvePath(const std::string& key, std::string* path) const {
    if (path->empty() || std::filesystem::path(*path).is_absolute()) return;
    const Origin o = OriginOf(key);
    if (o.file.empty() || !std::filesystem::exists(o.file)) return;  // a deck held in memory
    *path = (std::filesystem::path(o.file).parent_path() / *path).lexically_normal().string();
  }

  RunConfig Fill() {
    RunConfig config;
    for (const KeySpec& spec : Schema()) {
      const toml::node* node = FindNode(root_, spec.path);
      if (node == nullptr) continue;
      set_keys_.insert(spec.path);
      if (ReadResult problem = ReadValue(*node, spec.field(config)))
        KeyProblem(spec.path, *problem);
    }
    // File paths are relative to the deck file that names them.
    ResolvePath("aero.flowfield.field_config", &config.aero.flowfield.field_config);
    ResolvePath("aero.flowfield.free_stream", &config.aero.flowfield.free_stream);
    ResolvePath("aero.flowfield.interference_grid", &config.aero.flowfield.interference_grid);
    ResolvePath("rig.setup", &config.rig.setup);
    ResolvePath("rig.prediction.model_file", &config.rig.prediction.model_file);
    ResolvePath("aero.flowfield.model_file", &config.aero.flowfield.model_file);
    ResolvePath("aero.load_history.file", &config.aero.load_history.file);
    const EjectMode mode = config.ejector.mode;
    for (const KeySpec& spec : Schema()) {
      const bool set = set_keys_.count(spec.path) != 0;
      const bool mode_takes_key = spec.eject_modes == 0 || mode == EjectMode::kNone ||
                                  (spec.eject_modes & ModeBit(mode)) != 0;
      if (set && !mode_takes_key) {
        WrongUnitForMode(config, spec, mode);
      } else if (!set && spec.presence == kRequired) {
        KeyProblem(spec.path, fmt::format("required ({}) but no deck sets it", spec.meaning));
      } else if (!set && spec.presence == kWithEjector && mode != EjectMode::kNone &&
                 (spec.eject_modes & ModeBit(mode)) != 0 && !SiblingSet(config, spec)) {
        KeyProblem(spec.path,
                   fmt::format("required when ejector.mode is '{}' ({}) but no deck sets it",
                               EnumName(mode), spec.meaning));
      } else if (!set && spec.default_from != nullptr) {
        CopyField(spec.field(config), FindSpec(spec.default_from)->field(config));
      }
    }
    return config;
  }

  /// True if another key that fills the same field as spec is set (a key in
  /// the wrong unit for the mode, reported on its own).
  bool SiblingSet(RunConfig& config, const KeySpec& spec) const {
    for (const KeySpec& other : Schema()) {
      if (&other != &spec && other.field(config) == spec.field(config) &&
          set_keys_.count(other.path)) {
        return true;
      }
    }
    return false;
  }

  void WrongUnitForMode(RunConfig& config, const KeySpec& spec, EjectMode mode) {
    std::string needed;
    for (const KeySpec& other : Schema()) {
      if (other.field(config) == spec.field(config) && (other.eject_modes & ModeBit(mode)) != 0) {
        needed = fmt::format("'{}' ({})", other.path, other.meaning);
        problem_keys_.insert(other.path);
      }
    }
    std::vector<std::string> modes;
    for (const auto& n : EnumTableFor(static_cast<const EjectMode*>(nullptr)).names) {
      if ((spec.eject_modes & (1u << n.value)) != 0) modes.push_back(fmt::format("'{}'", n.name));
    }
    std::string modes_text;
    for (size_t i = 0; i < modes.size(); ++i) modes_text += (i == 0 ? "" : " or ") + modes[i];
    KeyProblem(
        spec.path,
        fmt::format("wrong unit for ejector.mode '{}': this mode needs {} instead; '{}' is for "
                    "mode {} ({})",
                    EnumName(mode), needed.empty() ? std::string("no such key") : needed,
                    LeafName(spec.path), modes_text, spec.meaning));
  }

  void Validate(const RunConfig& config) {
    for (const std::string& message : ValidateRunConfig(config)) {
      const size_t space = message.find(' ');
      std::string key = message.substr(0, space);
      if (!key.empty() && key.back() == ':') key.pop_back();
      const std::string text = space == std::string::npos ? message : message.substr(space + 1);
      const std::string base = key.substr(0, key.find('['));
      if (problem_keys_.count(base) != 0) continue;  // already reported while reading
      const KeySpec* spec = FindSpec(base);
      // A default copied from another key (l2 = l1) is checked through that key.
      if (spec != nullptr && spec->default_from != nullptr && set_keys_.count(base) == 0) continue;
      const Origin o = OriginOf(base);
      AddProblem(o.file, o.line, key, text);
    }
  }

  std::vector<std::string> files_;
  toml::table root_;
  std::map<std::string, Origin> origins_;
  std::vector<DeckProblem> problems_;
  std::set<std::string> set_keys_;      ///< keys some deck set
  std::set<std::string> problem_keys_;  ///< keys already reported
};

/// Parses each source's TOML; throws DeckError naming every syntax error.
std::vector<toml::table> ParseSources(const std::vector<DeckSource>& sources) {
  std::vector<std::string> names;
  for (const DeckSource& s : sources) names.push_back(s.name);
  DeckBuilder builder(names);
  std::vector<toml::table> docs;
  for (const DeckSource& s : sources) {
    try {
      docs.push_back(toml::parse(s.text, s.name));
    } catch (const toml::parse_error& e) {
      builder.AddProblem(s.name, static_cast<int>(e.source().begin.line), "",
                         fmt::format("TOML syntax error: {}", e.description()));
    }
  }
  builder.ThrowIfProblems();  // nothing to merge past a syntax error
  return docs;
}

/// Merges parsed documents in order (names: the files they stand for), fills
/// and validates.
Deck BuildFromDocuments(const std::vector<std::string>& names,
                        const std::vector<const toml::table*>& docs) {
  DeckBuilder builder(names);
  for (size_t i = 0; i < docs.size(); ++i) builder.Merge(*docs[i], names[i]);
  return builder.Build();
}

Deck LoadSources(const std::vector<DeckSource>& sources) {
  if (sources.empty()) throw DeckError({{"", 0, "", "no deck files given"}});
  const std::vector<toml::table> docs = ParseSources(sources);
  std::vector<std::string> names;
  std::vector<const toml::table*> pointers;
  for (size_t i = 0; i < docs.size(); ++i) {
    names.push_back(sources[i].name);
    pointers.push_back(&docs[i]);
  }
  return BuildFromDocuments(names, pointers);
}

}  // namespace

struct ParsedDecks::Documents {
  std::vector<std::string> names;
  std::vector<toml::table> docs;
};

ParsedDecks::ParsedDecks(const std::vector<DeckText>& decks) {
  std::vector<DeckSource> sources;
  auto d = std::make_shared<Documents>();
  for (const DeckText& t : decks) {
    sources.push_back({t.name, t.text});
    d->names.push_back(t.name);
  }
  d->docs = ParseSources(sources);
  documents_ = std::move(d);
}

Deck LoadDeckTexts(const ParsedDecks& base, const DeckText& extra) {
  const ParsedDecks::Documents* d = base.documents();
  const std::vector<toml::table> more = ParseSources({{extra.name, extra.text}});
  std::vector<std::string> names;
  std::vector<const toml::table*> docs;
  if (d != nullptr) {
    names = d->names;
    for (const toml::table& t : d->docs) docs.push_back(&t);
  }
  names.push_back(extra.name);
  docs.push_back(&more.front());
  return BuildFromDocuments(names, docs);
}

Deck LoadDecks(const std::vector<std::string>& paths) {
  std::vector<DeckSource> sources;
  std::vector<DeckProblem> unreadable;
  for (const std::string& path : paths) {
    if (const auto problem = InputFileProblem(path, kMaxTextInputBytes)) {
      unreadable.push_back({path, 0, "", "deck file: " + *problem});
      continue;
    }
    std::ifstream in(path, std::ios::binary);
    if (!in) {
      unreadable.push_back({path, 0, "", "cannot read deck file"});
      continue;
    }
    std::ostringstream text;
    text << in.rdbuf();
    sources.push_back({path, text.str()});
  }
  if (!unreadable.empty()) throw DeckError(std::move(unreadable));
  return LoadSources(sources);
}

Deck ParseDeckString(const std::string& text, const std::string& name) {
  return LoadSources({{name, text}});
}

Deck LoadDeckTexts(const std::vector<DeckText>& decks) {
  std::vector<DeckSource> sources;
  sources.reserve(decks.size());
  for (const DeckText& d : decks) sources.push_back({d.name, d.text});
  return LoadSources(sources);
}

std::vector<std::string> DeckKeyPaths() {
  std::vector<std::string> paths;
  for (const KeySpec& spec : Schema()) paths.emplace_back(spec.path);
  return paths;
}

// ---------------------------------------------------------------------------
// `storesep deck` printout.

namespace {

void Heading(std::string& out, std::string_view title, char rule) {
  out += fmt::format("\n{}\n{}\n", title, std::string(title.size(), rule));
}

// One row of the tabulation: symbol, value, unit, meaning.
// Prints -0 as 0 (the negated zero products of inertia, sin(0) terms of TME).
double Tidy(double v) { return v == 0.0 ? 0.0 : v; }

void Row(std::string& out, std::string_view symbol, double value, std::string_view unit,
         std::string_view meaning) {
  out += fmt::format("  {:<10} {:>14.7g}  {:<10} {}\n", symbol, Tidy(value), unit, meaning);
}

void MatrixRows(std::string& out, const Eigen::Matrix3d& m) {
  for (int i = 0; i < 3; ++i) {
    out += fmt::format("    [ {:>14.7g} {:>14.7g} {:>14.7g} ]\n", Tidy(m(i, 0)), Tidy(m(i, 1)),
                       Tidy(m(i, 2)));
  }
}

}  // namespace

std::string FormatDeckReport(const Deck& deck) {
  const RunConfig& c = deck.config;
  std::string out;
  const std::string title =
      fmt::format("storesep deck: {}", c.title.empty() ? c.store.name : c.title);
  out += fmt::format("{}\n{}\n", title, std::string(title.size(), '='));

  Heading(out, "Input files (merged in order; later keys override earlier ones)", '-');
  for (size_t i = 0; i < deck.files.size(); ++i)
    out += fmt::format("  {}. {}\n", i + 1, deck.files[i]);

  Heading(out, "Merged deck (TOML)", '-');
  out += deck.merged_toml;

  Heading(out, "Staging calculations (Vol. II App. A-2 staging, A-3 once-only)", '-');

  out += "\nConditions at simulated altitude (App. A-3, 1975 U.S. Standard Atmosphere fit)\n";
  try {
    const FreeStream fs = StandardAtmosphere(c.flight.altitude_ft, c.flight.mach);
    Row(out, "h", fs.altitude_ft, "ft", "simulated pressure altitude");
    Row(out, "M_B", fs.mach, "", "flight Mach number");
    Row(out, "h'", fs.geopotential_km, "km",
        "geopotential altitude, 6356.766 h / (2.0855532e7 + h)");
    Row(out, "T_A", fs.T_R, "deg R", "static temperature");
    Row(out, "p_A", fs.p_psf, "psf", "static pressure");
    Row(out, "U_A", fs.U_fps, "ft/s", "aircraft velocity, 49.021 M_B sqrt(T_A)");
    Row(out, "rho_A", fs.rho_slugft3, "slug/ft3", "density, 1.4 p_A M_B^2 / U_A^2");
    Row(out, "q_A", fs.q_psf, "psf", "dynamic pressure at U_A, rho_A U_A^2 / 2");
  } catch (const std::invalid_argument& e) {
    out += fmt::format("  not available: {}\n", e.what());
  }

  const StoreConfig& s = c.store;
  const double gamma = DegToRad(c.flight.dive_deg);
  const double phi = DegToRad(c.flight.bank_deg);
  out += "\nWeight components and mass (App. A-3)\n";
  Row(out, "Wt", s.weight_lb, "lb", "store weight");
  Row(out, "gamma", c.flight.dive_deg, "deg", "dive angle");
  Row(out, "phi_A/C", c.flight.bank_deg, "deg", "bank angle");
  Row(out, "W'_X", s.weight_lb * std::sin(gamma), "lb", "Wt sin(gamma)");
  Row(out, "W'_Y", s.weight_lb * std::cos(gamma) * std::sin(phi), "lb",
      "Wt cos(gamma) sin(phi_A/C)");
  Row(out, "W'_Z", s.weight_lb * std::cos(gamma) * std::cos(phi), "lb",
      "Wt cos(gamma) cos(phi_A/C)");
  Row(out, "m", s.weight_lb / kGravity_fps2, "slug", "mass, Wt / 32.174");

  Eigen::Matrix3d I;
  I << s.ixx_slugft2, -s.ixy_slugft2, -s.ixz_slugft2,  //
      -s.ixy_slugft2, s.iyy_slugft2, -s.iyz_slugft2,   //
      -s.ixz_slugft2, -s.iyz_slugft2, s.izz_slugft2;
  out += "\nInertia matrix [I] (App. A-3; -I_XY, -I_XZ, -I_YZ off the diagonal), slug-ft2\n";
  MatrixRows(out, I);
  out += "Inverse inertia matrix [I]^-1, 1/(slug-ft2)\n";
  MatrixRows(out, I.inverse());
  const Eigen::Vector3d principal = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(I).eigenvalues();
  out += fmt::format("Principal moments of inertia, slug-ft2: {:.7g}, {:.7g}, {:.7g}\n",
                     principal(0), principal(1), principal(2));

  const EjectorConfig& e = c.ejector;
  out += fmt::format("\nEjector piston arms (App. G), EJECT = {} ({})\n", static_cast<int>(e.mode),
                     EnumName(e.mode));
  if (e.mode == EjectMode::kNone) {
    out += "  no ejectors\n";
  } else {
    const double x_e1 = s.x_cg_ft - e.x_fe_ft;
    const double x_e2 = x_e1 - e.dx_ae_ft;
    const char* cutoff_unit = e.mode == EjectMode::kTime ? "s" : "ft";
    Row(out, "X_cg", s.x_cg_ft, "ft", "nose to cg");
    Row(out, "X_FE", e.x_fe_ft, "ft", "nose to forward piston");
    Row(out, "Delta X_AE", e.dx_ae_ft, "ft", "forward to aft piston");
    Row(out, "X_E1", x_e1, "ft", "X_cg - X_FE, forward piston arm (+ forward of the cg)");
    Row(out, "X_E2", x_e2, "ft", "X_E1 - Delta X_AE, aft piston arm");
    Row(out, "omega_m", e.omega_m_deg, "deg", "ejector force angle from the X_B-Z_B plane");
    out += fmt::format("  direction: {} ({})\n", EnumName(e.direction),
                       e.direction == EjectorDirection::kBody
                           ? "forces in body axes, App. G Section D"
                           : "line of action fixed in pylon axes, stroke along it");
    // App. G: each piston's force at zero stroke (or time), from the
    // second polynomial if its breakpoint is at or below zero.
    const auto force_at_start_lb = [](const EjectorPiston& p) {
      return EvaluatePoly5(p.breakpoint && *p.breakpoint <= 0.0 ? p.poly2_lb : p.poly1_lb, 0.0);
    };
    Row(out, "F_E1,o", force_at_start_lb(e.forward), "lb",
        "forward piston force at the start of its action");
    Row(out, "F_E2,o", force_at_start_lb(e.aft), "lb", "aft piston force at the start of its action");
    Row(out, "Z_E1", e.forward.cutoff, cutoff_unit,
        e.mode == EjectMode::kTime ? "forward piston time of action"
                                   : "forward piston stroke length");
    Row(out, "Z_E2", e.aft.cutoff, cutoff_unit,
        e.mode == EjectMode::kTime ? "aft piston time of action" : "aft piston stroke length");
  }

  const double nu_deg = c.flight.aircraft_alpha_deg + c.carriage.incidence_pitch_deg;
  const double eta_deg = c.carriage.incidence_yaw_deg - c.flight.aircraft_beta_deg;
  const double omega_deg = c.carriage.incidence_roll_deg;
  out += "\nCarriage attitude (App. A-2 store initial attitude, A-3 initial TOBODY)\n";
  Row(out, "alpha", c.flight.aircraft_alpha_deg, "deg", "aircraft angle of attack");
  Row(out, "beta", c.flight.aircraft_beta_deg, "deg", "aircraft sideslip");
  Row(out, "I_P", c.carriage.incidence_pitch_deg, "deg", "pitch incidence");
  Row(out, "I_Y", c.carriage.incidence_yaw_deg, "deg", "yaw incidence");
  Row(out, "I_R", c.carriage.incidence_roll_deg, "deg", "roll incidence");
  Row(out, "nu", nu_deg, "deg", "alpha + I_P, initial store pitch relative to the flight axes");
  Row(out, "eta", eta_deg, "deg", "I_Y - beta, initial store yaw");
  Row(out, "omega", omega_deg, "deg", "I_R, initial store roll");
  out += "TOBODY_o = TME(nu, eta, omega, 1), flight to store body axes (R_BI at release)\n";
  MatrixRows(
      out, Tme(DegToRad(nu_deg), DegToRad(eta_deg), DegToRad(omega_deg), Sequence::kPitchYawRoll));

  const IntegrationConfig& in = c.integration;
  out += "\nIntegration (App. A-3 first-pass parameters)\n";
  Row(out, "dt", in.dt_s, "s", "integration time increment");
  Row(out, "K_int", in.kint, "", "integrations per data cycle");
  Row(out, "dt K_int", in.dt_s * in.kint, "s", "data cycle");
  Row(out, "t_o", c.initial.t_s, "s", "initial trajectory time");
  Row(out, "t_final", c.termination.t_final_s, "s", "final trajectory time");
  out += fmt::format("  sampling: {}; STEP = {} ({})\n", EnumName(in.sampling),
                     static_cast<int>(in.step), EnumName(in.step));
  if (in.method == IntegratorMethod::kAdamsMoulton) {
    out += fmt::format("  integrator: {}\n", EnumName(in.method));
  } else {
    out += fmt::format("  integrator: {} (rtol {:g}, atol {:g}; output on the data grid above)\n",
                       EnumName(in.method), in.rtol, in.atol);
  }
  return out;
}

}  // namespace storesep::core
