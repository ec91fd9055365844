#pragma once
// Everything a trajectory run needs, as plain value types. Decks (deck.hpp)
// fill these; the deck reference in docs/deck-reference.md names the key, unit
// and report symbol of every field. Units are the reports' (ft, lb, slug, s,
// psf); angles are degrees here because these structs mirror the deck, and are
// converted to radians once, when a TrajectoryModel is built.
#include <array>
#include <optional>
#include <string>
#include <vector>

namespace storesep::core {

/// Fifth-degree polynomial sum_{n=0..5} c_n x^n (App. F and G curve fits).
using Poly5 = std::array<double, 6>;

inline double EvaluatePoly5(const Poly5& c, double x) {
  return ((((c[5] * x + c[4]) * x + c[3]) * x + c[2]) * x + c[1]) * x + c[0];
}

/// Store physical and mass properties, full scale (Vol. II Section 5.2).
struct StoreConfig {
  std::string name = "store";
  double weight_lb = 0.0;     ///< Wt
  double ixx_slugft2 = 0.0;   ///< I_XX
  double iyy_slugft2 = 0.0;   ///< I_YY
  double izz_slugft2 = 0.0;   ///< I_ZZ
  double ixy_slugft2 = 0.0;   ///< I_XY (the inertia matrix holds -I_XY, App. A)
  double ixz_slugft2 = 0.0;   ///< I_XZ
  double iyz_slugft2 = 0.0;   ///< I_YZ
  double x_cg_ft = 0.0;       ///< X_cg, nose to cg along the store axis
  double length_ft = 0.0;     ///< store length, nose to tail (nose/tail output)
  double ref_area_ft2 = 0.0;  ///< A
  double l1_ft = 0.0;         ///< l_1, pitching-moment reference length
  double l2_ft = 0.0;         ///< l_2, yawing-moment reference length
  double l3_ft = 0.0;         ///< l_3, rolling-moment reference length
  double clp_per_rad = 0.0;   ///< C_l_p, roll damping
  double cmq_per_rad = 0.0;   ///< C_m_q, pitch damping
  double cnr_per_rad = 0.0;   ///< C_n_r, yaw damping
  /// Delta X_m,cg and Delta X_n,cg: cg to the pitching- and yawing-moment
  /// reference centers, +X_B (App. A). Moments are taken about these points.
  double dx_m_cg_ft = 0.0;
  double dx_n_cg_ft = 0.0;
};

/// Simulated flight (App. A, Section 5.2: h, N_Z, gamma, phi_A/C).
struct FlightConfig {
  double mach = 0.0;          ///< M_B
  double altitude_ft = 0.0;   ///< h
  double dive_deg = 0.0;      ///< gamma, positive for decreasing altitude
  double bank_deg = 0.0;      ///< phi_A/C, positive clockwise looking upstream
  double aircraft_alpha_deg = 0.0;  ///< alpha of the aircraft to the flight path
  double aircraft_beta_deg = 0.0;   ///< beta of the aircraft
  /// N_Z, aircraft g-loading: 1 is unaccelerated flight, > 1 a pull-up, < 1 a
  /// push-over, flown as a circular flight path at constant speed (App. A, Fig. 10).
  double load_factor = 1.0;
};

/// Store attitude at carriage relative to the aircraft axes (I_P, I_Y, I_R of
/// App. A): pitch, yaw, roll in the pitch-yaw-roll sequence.
struct CarriageConfig {
  double incidence_pitch_deg = 0.0;
  double incidence_yaw_deg = 0.0;
  double incidence_roll_deg = 0.0;
};

/// Initial conditions (App. A, POST). A launch trajectory starts from carriage;
/// a postlaunch one from a given time, position, attitude and velocities.
struct InitialConfig {
  bool postlaunch = false;  ///< POST != 0
  double t_s = 0.0;  ///< t_o
  /// X_I,o, Y_I,o, Z_I,o: cg position relative to carriage, inertial axes (postlaunch), ft.
  double x_ft = 0.0, y_ft = 0.0, z_ft = 0.0;
  /// nu_I,o, eta_I,o, omega_I,o: pitch-yaw-roll attitude to the inertial axes (postlaunch), deg.
  double nu_deg = 0.0, eta_deg = 0.0, omega_deg = 0.0;
  // u_o, v_o, w_o and p_o, q_o, r_o: body-axis velocities and rates.
  double u_fps = 0.0;
  double v_fps = 0.0;
  double w_fps = 0.0;
  double p_degps = 0.0;
  double q_degps = 0.0;
  double r_degps = 0.0;
};

/// App. D: constant offset coefficients and the ramp axial force.
struct OffsetConfig {
  double normal = 0.0;   ///< (C_N,o)_o
  double side = 0.0;     ///< (C_Y,o)_o
  double axial = 0.0;    ///< (C_A,o)_o
  double roll = 0.0;     ///< (C_l,o)_o
  double pitch = 0.0;    ///< (C_m,o)_o
  double yaw = 0.0;      ///< (C_n,o)_o
  double axial_ramp_per_s = 0.0;   ///< dC_A,o/dt
  double axial_ramp_delay_s = 0.0; ///< t_COF
  std::optional<double> axial_max; ///< (C_A,o)_max, the ramp's ceiling
};

/// App. F thrust options (THRUST).
enum class ThrustMode { kNone = 0, kNoDelay = 1, kTimeDelay = 2, kLanyardThenTime = 3 };

struct ThrustConfig {
  ThrustMode mode = ThrustMode::kNone;
  Poly5 poly1_lb{};             ///< a_n, F_T,X against t_t for t_t < t_2
  Poly5 poly2_lb{};             ///< b_n, for t_t >= t_2
  std::optional<double> breakpoint_s;  ///< t_2 (none: poly1 throughout)
  double delay_s = 0.0;         ///< t_D
  double lanyard_length_ft = 0.0;  ///< Z_L (THRUST = 3)
  double jet_damping_roll_fts = 0.0;   ///< C_jd_l
  double jet_damping_pitch_fts = 0.0;  ///< C_jd_m
  double jet_damping_yaw_fts = 0.0;    ///< C_jd_n
};

/// App. G ejector options (EJECT).
enum class EjectMode {
  kNone = 0,
  kTime = 1,              ///< forces and cutoff functions of time
  kStroke = 2,            ///< forces and cutoff functions of stroke
  kTimeForceStrokeCutoff = 3,  ///< forces of time, cutoff by stroke
};

struct EjectorPiston {
  Poly5 poly1_lb{};  ///< c_n (forward) or e_n (aft)
  Poly5 poly2_lb{};  ///< d_n (forward) or f_n (aft)
  std::optional<double> breakpoint;  ///< C_1B / C_2B, s or ft as the mode says
  double cutoff = 0.0;  ///< Z_E1 / Z_E2: stroke length (ft) or time of action (s)
};

/// Line of action of the ejector forces (docs/equations.md, "Ejector force
/// direction").
enum class EjectorDirection {
  /// Resolved in body axes (App. G, Section D): the force tilts with the store,
  /// the stroke is App. G Section C's.
  kBody = 0,
  /// Fixed in pylon axes along the store's carriage Z_B (rolled by omega_m),
  /// the piston sitting on the rack; the moment is that of the force at the
  /// piston's contact point on the store about the moving cg, and the stroke is
  /// the contact point's travel along the line.
  kCarriage = 1,
};

struct EjectorConfig {
  EjectMode mode = EjectMode::kNone;
  EjectorDirection direction = EjectorDirection::kBody;
  double x_fe_ft = 0.0;    ///< X_FE, nose to the forward piston
  double dx_ae_ft = 0.0;   ///< Delta X_AE, forward to aft piston
  double omega_m_deg = 0.0;  ///< omega_m, ejector force angle from the X_B-Z_B plane
  EjectorPiston forward;
  EjectorPiston aft;
};

/// Staged separation options (App. I, Fig. I-3, the MOTION table).
enum class MotionOption {
  kFree = 0,               ///< unrestricted
  kPivotPitch = 1,         ///< pivot: pitch only
  kPivotPitchYaw = 2,      ///< pivot: pitch and yaw
  kPivotPitchYawRoll = 3,  ///< pivot: pitch, yaw and roll
  kRailTranslate = 4,      ///< rail: translate only
  kRailPitch = 5,          ///< rail: translate and pitch (side rail)
  kRailYaw = 6,            ///< rail: translate and yaw (bottom rail)
  kRailPitchYaw = 7,       ///< rail: translate, pitch and yaw
  kEjectorPlane = 8,       ///< translate and rotate in the plane of the ejectors while they act
};

inline bool IsPivot(MotionOption m) {
  return m == MotionOption::kPivotPitch || m == MotionOption::kPivotPitchYaw ||
         m == MotionOption::kPivotPitchYawRoll;
}
inline bool IsRail(MotionOption m) {
  return m == MotionOption::kRailTranslate || m == MotionOption::kRailPitch ||
         m == MotionOption::kRailYaw || m == MotionOption::kRailPitchYaw;
}

struct StagingConfig {
  MotionOption motion = MotionOption::kFree;
  /// X_o, Y_o, Z_o: rotation center (pivot, hook) to the store cg, body axes, ft.
  std::array<double, 3> center_to_cg_ft{};
  /// Delta theta_R: pivot pitch travel at which the pivot releases, deg (none: reaction criterion only).
  std::optional<double> pitch_release_deg;
  double rail_x1_ft = 0.0;  ///< X_P,1: hook travel along the rail in translate-only mode
  double rail_x2_ft = 0.0;  ///< X_P,2: hook travel at which the aft hook leaves the rail
};

/// Lanyard attachment points (App. C), used for Z_L,C (THRUST = 3, STEP).
struct LanyardConfig {
  /// Store attachment point relative to the store cg, body axes (-X_o, -Y_o, -Z_o of App. C).
  std::array<double, 3> store_point_B_ft{};
  /// Aircraft attachment point relative to the store cg at carriage, carriage
  /// body axes (-X_1, -Y_1, -Z_1 of App. C).
  std::array<double, 3> aircraft_point_B_ft{};
};

/// How the aero source is sampled by the integrator (Section 3.5).
enum class Sampling {
  /// Every evaluation of the trajectory equations calls the source (RK stages,
  /// predictor and corrector): a model-driven run with no extrapolation.
  kContinuous,
  /// The source is called once per data cycle of K_int integrations, at the
  /// accepted point; predictor and RK stages use quadratic extrapolation
  /// (Fig. 12) and in-between points pseudo data (Fig. 13): what a rig does.
  kDataCycle,
};

/// Fig. 14 data cycle/integration interval increase option (STEP).
enum class StepOption { kNone = 0, kDoubleBoth = 1, kDoubleDataCycle = 2 };

/// Which integrator a run uses (Adams-Moulton is the report's; CVODE cross-checks it).
enum class IntegratorMethod { kAdamsMoulton, kCvodeAdams, kCvodeBdf };

struct IntegrationConfig {
  IntegratorMethod method = IntegratorMethod::kAdamsMoulton;
  double rtol = 1e-10;   ///< CVODE relative tolerance
  double atol = 1e-12;   ///< CVODE absolute tolerance (all states, their own units)
  double dt_s = 0.001;   ///< delta t, integration time increment
  int kint = 1;          ///< K_int, integrations per data cycle (even if not 1)
  Sampling sampling = Sampling::kDataCycle;
  StepOption step = StepOption::kNone;
  double zstep_ft = 0.0;  ///< ZSTEP, lanyard length at which STEP acts
  bool record_every_step = false;  ///< record every integration pass, not only data points
  /// Adams-Moulton: split a step at an event inside it (AdamsMoultonOptions::locate_events).
  bool locate_events = true;
  /// The step chosen by a tolerance (step_choice.hpp): the largest error in
  /// position (ft) and attitude (deg) against the converged solution that
  /// the run may have; dt_s (and kint) are then chosen, not read.
  std::optional<double> tolerance_ft;
  std::optional<double> tolerance_deg;
  /// Set by the choice, recorded with the integrator settings.
  struct Chosen {
    double order = 0.0;             ///< observed order of the pilot runs
    double predicted_ft = 0.0;      ///< estimated largest position error at the chosen dt
    double predicted_deg = 0.0;     ///< the same in attitude
    double finest_pilot_s = 0.0;    ///< the finest pilot's dt
    bool data_cycle_held = false;   ///< a CTS run: only dt was chosen
  };
  std::optional<Chosen> chosen;
};

struct TerminationConfig {
  double t_final_s = 1.0;
  /// Bounded work: the integration steps a run may take, (t_final - t_0) /
  /// dt, checked before it starts (issue 18). Raise it for a longer run.
  int max_steps = 2'000'000;
  /// Bounded work: the points a run's record may hold, (t_final - t_0) / the
  /// data cycle (dt_s * kint, or dt_s with record_every_step), checked before
  /// it starts: it bounds the record's memory and file size.
  int max_points = 1'000'000;
  /// Stop when the cg is this far from its carriage position, ft (none: no bound).
  std::optional<double> max_miss_distance_ft;
  /// Stop when |pitch| or |yaw| relative to the pylon axes exceeds this, deg.
  std::optional<double> max_attitude_deg;
};

/// Closed-form aero source (linear derivatives plus Vol. I flow-field
/// increments, Eqs. 4-5); see closed_form_aero.hpp.
struct ClosedFormAeroConfig {
  // Constant parts of C_N, C_Y, C_A, C_l, C_m, C_n.
  double normal0 = 0.0, side0 = 0.0, axial0 = 0.0, roll0 = 0.0, pitch0 = 0.0, yaw0 = 0.0;
  double normal_alpha_per_rad = 0.0;  ///< C_N_alpha
  double pitch_alpha_per_rad = 0.0;   ///< C_m_alpha
  double side_beta_per_rad = 0.0;     ///< C_Y_beta
  double yaw_beta_per_rad = 0.0;      ///< C_n_beta
  double roll_beta_per_rad = 0.0;     ///< C_l_beta
  /// Vol. I flow-field increments (Eqs. 4-5): Delta alpha_s, Delta beta_s (deg)
  /// and Delta C_m, Delta C_n at carriage, decaying as 1 / (1 + (Z_P / L)^2).
  double dalpha_carriage_deg = 0.0;
  double dbeta_carriage_deg = 0.0;
  double dpitch_carriage = 0.0;
  double dyaw_carriage = 0.0;
  double decay_length_ft = 1.0;  ///< L
};

/// The points a grid file may hold unless raised (aero.flowfield.max_grid_points,
/// `fit --max-grid-points`): bounded work, issue 18.
inline constexpr int kDefaultMaxGridPoints = 1'000'000;

/// A flow-field model (storesep::flowfield): file paths and names only, so
/// that the core stays free of grid files. Relative paths in a deck are
/// resolved against the folder of the deck file that sets them.
struct FlowFieldAeroConfig {
  std::string model = "analytic";  ///< "analytic", "tabulated" or "fitted"
  std::string field_config;        ///< analytic: the virtual-tunnel field config (TOML)
  std::string field = "wing_pylon";  ///< analytic: [fields.NAME] of it, or "none"
  std::string free_stream;         ///< tabulated: the free-air grid set
  std::string interference_grid;   ///< tabulated: the interference grid set ("" free stream only)
  std::string free_stream_axes = "alpha_beta";  ///< tabulated: or "cruciform"
  double fade_length_ft = 5.0;     ///< tabulated: out-of-grid fade of the position axes
  std::string model_file;          ///< fitted: a model file of `storesep fit` (docs/fitting.md)
  /// Bounded work (issue 18): the points a grid file named here may hold
  /// (each of free_stream and interference_grid); a larger one is refused
  /// as it is read, before its points are allocated.
  int max_grid_points = kDefaultMaxGridPoints;
};

/// A load history: forces and moments (or coefficients) against time, from
/// CFD or flight test, replayed as the aero source (docs/load-history.md).
/// The declarations of frame and moment point are required: a table without
/// them cannot be converted to body-axis coefficients about the cg.
struct LoadHistoryAeroConfig {
  std::string file;  ///< CSV or HDF5 table (relative to the deck that names it)
  /// Axes the table's components are in: "body", "flight", "pylon" or
  /// "rotated" (the axes TME(nu, eta, omega, 1) from the flight axes).
  std::string axes;
  /// rotated: (nu, eta, omega) of the table's axes from the flight axes, deg.
  std::optional<std::array<double, 3>> rotation_from_flight_deg;
  /// The point the table's moments are about, from the store cg, body axes, ft.
  std::optional<std::array<double, 3>> moment_point_ft;
  /// Beyond the table's last time: "error" (the run is refused) or "hold"
  /// (the last row's loads, the points flagged extrapolated).
  std::string extrapolate = "error";
};

struct AeroConfig {
  std::string source = "closed_form";  ///< which aero source the deck names
  ClosedFormAeroConfig closed_form;
  FlowFieldAeroConfig flowfield;
  LoadHistoryAeroConfig load_history;
};

/// Per-trajectory choices for a run on a CTS rig: the [rig] and
/// [rig.prediction] deck tables. The core carries them as plain values and
/// never acts on them; storesep::rig interprets them (docs/rig.md, "Deck
/// keys"). An empty string or an unset optional leaves the value of the rig
/// setup file (the installation); command-line flags override both.
struct RigRunConfig {
  std::string setup;       ///< the installation (rig setup TOML); relative to the deck
  std::string kinematics;  ///< "exact" or "report" (App. K)
  std::optional<int> noroll;   ///< NOROLL 0-3 (App. L)
  std::optional<int> ip_mode;  ///< Set CTS to IP mode 1-4 (Section 2.2.7)
  /// The 1968 coefficient prediction (seeds/001 Section 3.3).
  struct Prediction {
    /// "fixed" (the deck's data cycle), "adaptive" (the 1968 line) or "model"
    /// (a fitted model plus the readings' bias between rig points, issue 17).
    std::string mode;
    /// The model file of mode "model" (storesep fit); relative to the deck.
    std::string model_file;
    /// Acceptance band per coefficient C_N, C_Y, C_A, C_l, C_m, C_n.
    std::optional<std::array<double, 6>> band;
    std::optional<double> initial_interval_s;  ///< Delta T_p at the start, s
    std::optional<double> max_interval_s;      ///< upper bound, s
    std::optional<double> min_interval_s;      ///< lower bound, s (0: the integration step)
    std::optional<int> hits_to_double;         ///< consecutive hits before the interval doubles
  } prediction;
};

struct RunConfig {
  std::string title;
  StoreConfig store;
  FlightConfig flight;
  CarriageConfig carriage;
  InitialConfig initial;
  OffsetConfig offsets;
  ThrustConfig thrust;
  EjectorConfig ejector;
  LanyardConfig lanyard;
  StagingConfig staging;
  IntegrationConfig integration;
  TerminationConfig termination;
  AeroConfig aero;
  RigRunConfig rig;
};

/// Checks physical possibility and consistency. Returns one message per
/// problem, each naming the deck key (e.g. "store.weight_lb must be > 0 (got -5)").
/// A run's work known before it starts (issue 18, bounded work): its steps
/// from initial.t_s to t_final_s at dt_s (with a tolerance, at the finest
/// pilot step, which bounds the step chosen) and its record points (a point
/// every kint steps; every step with record_every_step or a tolerance).
struct RunWork {
  bool step_chosen = false;  ///< a tolerance: dt_s is the finest pilot step
  double dt_s = 0.0;
  double steps = 0.0;
  int steps_per_point = 1;
  double points = 0.0;  ///< after the first point
};
/// nullopt when t_final_s, initial.t_s, dt_s or kint cannot give one
/// (ValidateRunConfig says why).
std::optional<RunWork> RunWorkBound(const RunConfig& config);

std::vector<std::string> ValidateRunConfig(const RunConfig& config);

}  // namespace storesep::core
