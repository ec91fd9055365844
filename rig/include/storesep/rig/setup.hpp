#pragma once
// A CTS test installation as the facility computer knows it (Vol. II App. A
// "CTS rig physical parameters", Section 3.7, App. B, App. L) and the virtual
// tunnel that simulates one. Both are read from one TOML file (data/rig/*.toml,
// keys in docs/rig.md): the client reads the installation tables, the virtual
// tunnel also reads [virtual_tunnel]. Lengths are model-scale inches, angles
// degrees (interface units); the kinematics converts once.
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "storesep/rig/types.hpp"

namespace storesep::rig {

/// A mistake in a rig setup or virtual-tunnel file: "FILE:LINE: KEY: what".
/// The CLI maps it to exit code 2.
class SetupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Full-scale store reference quantities the reduction and the virtual tunnel
/// need; a captive run checks them against the deck (the deck is the source of
/// truth for the trajectory, this copy lets a rig run without one).
struct StoreReference {
  double ref_area_ft2 = 0.0;  ///< A
  double l1_ft = 0.0;         ///< l_1, pitching-moment reference length
  double l2_ft = 0.0;         ///< l_2
  double l3_ft = 0.0;         ///< l_3
  double x_cg_ft = 0.0;       ///< X_cg, nose to cg
  double length_ft = 0.0;     ///< nose to base
  double diameter_ft = 0.0;   ///< body diameter (clearance geometry)
};

/// The store model on its balance (App. A, Fig. A-1; App. B static tares).
struct ModelConfig {
  double scale = 0.05;            ///< lambda, model scale
  double scale_change = 1.0;      ///< k_lambda (normally 1)
  double x_bf_in = 0.0;           ///< X_BF, model nose to balance face, in.
  double y_m_in = 0.0;            ///< Y_m, balance axis to the (reference) cg, +Y_B, in.
  double z_m_in = 0.0;            ///< Z_m, balance axis to the cg, +Z_B, in.
  double weight_lb = 0.0;         ///< model weight; W_N = W_Y = W_A unless given
  double weight_normal_lb = 0.0;  ///< W_N (set from weight_lb if absent)
  double weight_side_lb = 0.0;    ///< W_Y
  double weight_axial_lb = 0.0;   ///< W_A
  /// x-bar_m, x-bar_n, y-bar, z-bar: balance electrical centre to the model
  /// mass centre, +X_B, +Y_B, +Z_B, in.
  double xbar_m_in = 0.0, xbar_n_in = 0.0, ybar_in = 0.0, zbar_in = 0.0;
  /// delta R_1 = delta R_5 = 0: the balance was zeroed with the model on it at
  /// zero attitude, so the normal weight at zero attitude is already out
  /// (App. B: CCC = CCC - 1).
  bool weight_zeroed = false;
};

/// The balance (App. B; Section 3.1 static and dynamic limits).
struct BalanceConfig {
  std::string name = "balance";
  double x_m_ec_in = 0.0;  ///< X_m,ec: balance face to electrical centre, pitch plane, +aft, in.
  double x_n_ec_in = 0.0;  ///< X_n,ec: the same, yaw plane
  Loads6 static_limit{1e9, 1e9, 1e9, 1e9, 1e9, 1e9};   ///< |gross load| allowed (static)
  Loads6 dynamic_limit{1e9, 1e9, 1e9, 1e9, 1e9, 1e9};  ///< peak unsteady load (rig flag)
};

/// Deflection constants of the sting/balance (App. B, Fig. B-1), body planes
/// (nomenclature): positive for a sting that yields the way the load pushes.
struct DeflectionConstants {
  double k_alpha_N_deg_per_lb = 0.0;    ///< K_alpha,N: pitch per normal force
  double k_alpha_m_deg_per_inlb = 0.0;  ///< K_alpha,m: pitch per pitching moment
  double k_psi_Y_deg_per_lb = 0.0;      ///< K_psi,Y: yaw per side force
  double k_psi_n_deg_per_inlb = 0.0;    ///< K_psi,n: yaw per yawing moment
  double k_phi_l_deg_per_inlb = 0.0;    ///< K_phi,l: roll per rolling moment
  double k_Y_Y_in_per_lb = 0.0;         ///< K_Y,Y: lateral per side force
  double k_Y_n_in_per_inlb = 0.0;       ///< K_Y,n: lateral per yawing moment
  double k_Z_N_in_per_lb = 0.0;         ///< K_Z,N: vertical (up) per normal force
  double k_Z_m_in_per_inlb = 0.0;       ///< K_Z,m: vertical (up) per pitching moment
  bool AllZero() const;
};

/// The CTS head, roll mechanism and sting (Vol. II Section 2.2.2, Figs. 4-5,
/// App. A Fig. A-2), as storesep rebuilds the geometry (docs/rig.md,
/// "Kinematics"): pitch centre, yaw centre a_py ahead of it on the pitched
/// axis, roll axis along the yawed head axis offset upward by the roll
/// mechanism's offset, the sting from the roll face to the knuckle on the roll
/// axis, the prebend at the knuckle, and on to the balance face.
struct StingConfig {
  std::string name = "sting";
  double roll_mechanism_offset_in = 0.0;  ///< 0, 3 or 6 in. (Fig. 4): roll axis above the head axis
  double roll_axis_lateral_in = 0.0;      ///< roll axis to the right of the head axis (normally 0)
  double pitch_to_yaw_in = 3.0;           ///< pitch centre to yaw centre along the pitched axis
  double roll_face_in = 4.0;  ///< yaw centre to the roll face (sting root) along the roll axis
  double knuckle_in = 12.0;   ///< yaw centre to the knuckle (bend) along the roll axis
  double bend_to_balance_face_in = 8.0;  ///< knuckle to the balance face along the balance axis
  double prebend_pitch_deg = 0.0;        ///< theta_S, prebend in the pitch plane (nose up +)
  double prebend_yaw_deg = 0.0;          ///< psi_S, prebend in the yaw plane (nose right +)
  double radius_in = 0.2;                ///< sting radius (clearance geometry)
  DeflectionConstants deflection;
  bool nonrolling = false;  ///< nonrolling sting hardware (Fig. 5): roll cannot be set
};

/// Section 3.7 table: normal operational travel limits and position
/// tolerances, in RigCoordinates order (in., deg).
struct TravelLimits {
  std::array<double, 6> positive = {16.9, 14.8, 14.7, 43.0, 44.5, 359.0};
  std::array<double, 6> negative = {-17.7, -14.7, -14.8, -44.3, -44.1, -359.0};
  std::array<double, 6> tolerance = {0.05, 0.05, 0.05, 0.15, 0.15, 1.0};
  /// Design travel (Section 2.2.2): +-18, +-15, +-15 in., +-45, +-45, +-360 deg.
  std::array<double, 6> design = {18.0, 15.0, 15.0, 45.0, 45.0, 360.0};
};

/// The touch point (Section 2.2.7, 3.7): the rig coordinates recorded with the
/// store at carriage (air off), the aircraft angle of attack then, and the
/// constant box inputs Delta Y_c, Delta Z_c.
struct TouchPoint {
  RigCoordinates rig;
  double alpha_deg = 0.0;  ///< alpha_TP (the report's sign: alpha = -alpha_TP; here alpha itself)
  double box_dy_in = 0.0;  ///< Delta Y_c
  double box_dz_in = 0.0;  ///< Delta Z_c
};

/// An axis-aligned box of the aircraft model in its pylon axes at carriage
/// (origin the store cg at carriage, X forward along the store, Y right, Z
/// down), model-scale inches.
struct Box {
  std::string name;
  std::array<double, 3> min_in{};
  std::array<double, 3> max_in{};
};

/// Test section and aircraft geometry used for clearance (client) and contact
/// (virtual tunnel).
struct TunnelGeometry {
  double wall_half_width_in = 24.0;   ///< 4-ft square test section: walls at |Y_R| = 24 in.
  double wall_half_height_in = 24.0;  ///< |Z_R| = 24 in.
  /// Tunnel-axis position of the rig-axes origin is the centreline: the walls
  /// are at these distances from it.
  double nose_wall_clearance_in = 2.0;  ///< Section 3.7: abort if the nose comes closer
  double sting_clearance_in = 0.10;     ///< stop before a move that brings the sting this close
  double touch_distance_in = 0.03;      ///< touch wire / optical sensor range
  std::vector<Box> aircraft;            ///< empty: free air
};

/// How the closed loop runs (Fig. 8, Section 3.7, App. L, 1968 Section 3.3).
enum class KinematicsMode {
  kExact,   ///< exact inverse of the physical chain, exact attitude to the wind
  kReport,  ///< App. J angles and App. K Sections A-B as written
};
enum class IpMode {
  kSensorSteps = 1,      ///< small steps from station keeping until the touch sensor signals
  kCalibratedSteps = 2,  ///< small steps to the calibrated coordinates
  kOneMotion = 3,        ///< one motion, with sting deflections
  kManual = 4,           ///< the operator placed it: check only
};
enum class PredictionMode {
  kFixed,     ///< the fixed data cycle of the deck (K_int integrations)
  kAdaptive,  ///< 1968 Section 3.3: linear prediction, acceptance band, adaptive interval
  /// Issue 17: a fitted model plus the readings' bias between rig points, the
  /// next point when the bias's uncertainty would leave the band (model_captive.hpp).
  kModel,
};

struct PredictionConfig {
  PredictionMode mode = PredictionMode::kFixed;
  /// Acceptance band per coefficient (CN, CY, CA, Cl, Cm, Cn): a measured
  /// value within this of the prediction is a hit.
  std::array<double, 6> band = {0.02, 0.02, 0.02, 0.005, 0.02, 0.02};
  double initial_interval_s = 0.01;  ///< Delta T_p at the start
  double max_interval_s = 0.08;      ///< upper bound (enough points along the trajectory)
  /// Lower bound; 0 means the integration step (the 1968 rule). A miss at the
  /// lower bound is accepted and flagged (the band is below the repeatability).
  double min_interval_s = 0.0;
  int hits_to_double = 6;  ///< consecutive hits before the interval doubles
  /// Mode "model": the longest interval between rig points, s. The model
  /// carries the trajectory between them, so it is longer than the 1968
  /// line's max_interval_s; points come sooner when the bias's uncertainty
  /// says so (model_captive.hpp).
  double model_max_interval_s = 0.25;
  /// Mode "model": every move one straight-line move in rig coordinates, all
  /// drives together (protocol move "path": "straight", for a rig whose
  /// hello offers it), instead of the max_step_deg / max_step_in staging: the
  /// staging exists because independent drives wander off the straight path
  /// (Section 2.2.3); a coordinated path needs none. The intermediate poses
  /// the staging would send are still checked before the move; the rig
  /// charges one move (the slowest drive) and one settle. docs/rig.md,
  /// "Model prediction".
  bool model_straight_moves = false;
};

struct LoopConfig {
  KinematicsMode kinematics = KinematicsMode::kExact;
  /// Section 3.3 deflection-change check: reposition when the deflections of
  /// the new loads differ from those positioned with by more than this
  /// (in., deg pitch/yaw, deg roll).
  double deflection_change_in = 0.05;
  double deflection_change_deg = 0.15;
  double deflection_change_roll_deg = 1.0;
  int max_repositions = 4;  ///< per point, for tolerance and deflection changes
  /// A move that changes any angle by more than max_step_deg or any linear
  /// coordinate by more than max_step_in is made as a series of smaller moves
  /// (linear in rig coordinates): the drives run independently at different
  /// speeds, so a large move wanders off the straight path (Section 2.2.3).
  /// 0: no staging.
  double max_step_deg = 0.5;
  double max_step_in = 0.5;
  double critical_moment_inlb = 900.0;  ///< Section 3.3, about the CTS pitch and yaw gears
  /// The more stringent check for the 0- and 6-in. roll mechanisms (Ref. 2,
  /// not in the report): bending moment at the sting root; 0 = none.
  double roll_mechanism_moment_inlb = 0.0;
  int noroll = 0;  ///< App. L NOROLL 0-3
  IpMode ip_mode = IpMode::kOneMotion;
  std::array<double, 3> station_keeping_offset_in = {0.0, 0.0, 1.0};  ///< from carriage, rig axes
  double ip_step_in = 0.1;                                            ///< step of IP modes 1 and 2
  double mach_tolerance = 0.005;  ///< deck Mach against tunnel Mach
  PredictionConfig prediction;
};

/// Everything the facility computer knows about the installation.
struct RigSetup {
  std::string path;  ///< file it came from
  std::string title;
  bool synthetic = true;
  StoreReference store;
  ModelConfig model;
  BalanceConfig balance;
  StingConfig sting;
  TravelLimits limits;
  TouchPoint touch;
  TunnelGeometry tunnel;
  LoopConfig loop;
};

// ---------------------------------------------------------------------------
// The virtual tunnel (simulated 4T with its CTS).

struct TunnelConditions {
  double mach = 0.95;
  double q_psf = 500.0;
  double p_psf = 791.0;    ///< free-stream static pressure
  double T_R = 460.0;      ///< free-stream static temperature, deg R
  double alpha_deg = 0.0;  ///< aircraft model angle of attack (main pitch sector)
};

/// Drives (Section 2.2.2-2.2.3).
struct DriveConfig {
  /// Maximum velocity per axis, in./s and deg/s; vertical down and up differ.
  std::array<double, 6> velocity = {1.7, 0.5, 1.1, 2.0, 2.0, 55.0};
  double vertical_up_velocity = 2.2;
  double spinup_s = 0.1;            ///< motors come up to speed in about 0.1 s
  double proportional_band = 0.04;  ///< full speed above 4 % of full-scale travel error
  double threshold = 0.0005;        ///< no movement below 0.05 % of full-scale error
  double settle_s = 1.0;            ///< after arrival, before data
  double dwell_s = 1.5;             ///< data acquisition (read)
  double set_alpha_s = 10.0;        ///< main pitch sector move
  /// Positioning error: the controller stops within the threshold of the
  /// command (seeded uniform), and the potentiometer reading differs from the
  /// true position by a smooth error of this amplitude (fraction of
  /// full-scale travel; Section 2.2.3: < 0.2 %). Off: exact positioning.
  bool positioning_error = false;
  double readout_error = 0.002;
};

/// Fault injection (each 0 = never). Request, move and read numbers count
/// from 1 over the tunnel's life.
struct FaultConfig {
  int disconnect_at_request = 0;  ///< close the connection instead of answering
  int drop_reply_at_request = 0;  ///< never answer (the client times out)
  int delay_at_request = 0;       ///< answer late by delay_s (real time)
  double delay_s = 0.0;
  int malformed_reply_at_request = 0;  ///< answer with a line that is not JSON
  int spike_at_read = 0;               ///< add `spike` to the balance loads of that read
  Loads6 spike;
  int estop_at_move = 0;          ///< the operator presses e-stop during that move
  int stall_from_move = 0;        ///< from that move on, `stall_axis` stops short by stall_offset
  int stall_axis = 3;             ///< RigCoordinates index (3 = pitch)
  double stall_offset = 0.5;      ///< in. or deg
  bool dynamic_overload = false;  ///< report balance_dynamic from spike_at_read on
};

struct VirtualTunnelConfig {
  RigSetup setup;  ///< the installation as built (the truth the tunnel simulates)
  std::string name = "virtual 4T";
  TunnelConditions conditions;
  DriveConfig drives;
  /// The analytic field (docs/flowfield.md): config file (relative paths
  /// resolved against this file's folder) and field name ("none": free stream only).
  std::string field_config;
  std::string field_name = "wing_pylon";
  /// Balance scatter: standard deviation of each gross load, lb and in.-lb.
  Loads6 scatter_sigma;
  std::uint64_t seed = 1;
  /// How the move and reading noise is drawn (docs/rig.md, "noise keys"):
  /// keyed on (seed, command, repeat), so that a resumed run meets the
  /// uninterrupted run's noise (`noise = "keyed"`, the default), or in
  /// sequence from one generator as before issue 18 (`"sequential"`: the
  /// realizations the figures measured before then came from).
  bool sequential_noise = false;
  double time_scale = 0.0;  ///< real seconds slept per rig second (0: none)
  /// The true carriage is this far from where the touch point puts it (what
  /// the box inputs correct), rig axes, in.
  std::array<double, 3> true_carriage_offset_in = {0.0, 0.0, 0.0};
  FaultConfig faults;
};

/// Reads the installation tables of a rig setup or virtual-tunnel file
/// ([virtual_tunnel] is ignored). Throws SetupError naming file, line and key
/// for an unknown key, a wrong type, a missing required key or an impossible
/// value.
RigSetup LoadRigSetup(const std::string& path);
/// Reads a virtual-tunnel file: the installation plus [virtual_tunnel].
VirtualTunnelConfig LoadVirtualTunnel(const std::string& path);

/// Problems of a setup (empty: fine), each "KEY: what".
std::vector<std::string> ValidateRigSetup(const RigSetup& setup);

const char* KinematicsModeName(KinematicsMode m);  ///< "exact", "report"
const char* PredictionModeName(PredictionMode m);  ///< "fixed", "adaptive", "model"
/// The mode a name stands for (the names above); nullopt for another name.
std::optional<KinematicsMode> KinematicsModeFromName(std::string_view name);
std::optional<PredictionMode> PredictionModeFromName(std::string_view name);

}  // namespace storesep::rig
