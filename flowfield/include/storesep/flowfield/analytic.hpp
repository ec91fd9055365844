#pragma once
// The virtual tunnel's analytic flow fields (for the simulated rig of the CTS
// issue and for tests): a closed-form free-stream model of the sample finned
// store and closed-form aircraft interference fields of six shapes. Formulas
// and parameters: docs/flowfield.md, "Analytic fields"; parameters are read
// from TOML (data/flowfield/*.toml) by LoadAnalyticFieldConfig.
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <variant>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::flowfield {

/// Test conditions an analytic field stands for (the grid-test metadata).
struct FlowConditions {
  std::string aircraft_configuration = "analytic aircraft";
  double mach = 0.95;
  double aircraft_alpha_deg = 0.0;   ///< alpha of the aircraft to the flight path
  double incidence_pitch_deg = 0.0;  ///< I_P, store pitch incidence at carriage
  double incidence_yaw_deg = 0.0;    ///< I_Y
  double q_psf = 500.0;              ///< dynamic pressure written into synthetic grids

  /// Flight to pylon axes: TME(alpha_A + I_P, I_Y, 0, pitch-yaw-roll), as the
  /// core builds R_PF with no aircraft sideslip (App. A, App. G Section C).
  core::Mat3 R_PF() const;
  /// Store alpha_s, beta_s (rad) of a static store at attitude R_BP (no store
  /// motion: the relative wind is along +X_F, App. C with v_cg = 0).
  void StaticAngles(const core::Mat3& R_BP, double* alpha_rad, double* beta_rad) const;
};

// ---------------------------------------------------------------------------
// Free stream: the sample finned store (2000 lb, d = 1.667 ft, A = 2.182 ft^2,
// l1 = l2 = l3 = 1.667 ft; data/decks/finned_store_2000lb.toml).

/// Parameters of FinnedStoreFreeStream (synthetic, not measured data).
struct FinnedStoreParams {
  double normal_alpha_per_rad = 6.0;  ///< C_N_alpha at mach_ref
  double pitch_alpha_per_rad = -2.5;  ///< C_m_alpha at mach_ref (about the cg, on l1)
  double crossflow_normal = 3.0;      ///< C_Dc: crossflow-drag normal force, referred to A
  double crossflow_pitch = -1.0;      ///< C_mc: its moment about the cg (centre aft of the cg)
  double axial0 = 0.30;               ///< C_A0 at mach_ref
  double axial_alpha2 = -0.15;        ///< C_A2: C_A = C_A0 + C_A2 sin^2 alpha_t
  double induced_roll = 0.01;  ///< C_l4: cruciform induced roll, C_l4 sin^2 alpha_t sin 4 phi_a
  double crossflow_smoothing_deg = 5.0;  ///< kappa = sin(this): regularises |sin alpha_t| at 0
  double mach_ref = 0.95;
  double normal_alpha_per_mach = 1.0;  ///< d C_N_alpha / d M
  double pitch_alpha_per_mach = -1.5;  ///< d C_m_alpha / d M
  double axial0_per_mach = 0.6;        ///< d C_A0 / d M
};

/// Closed-form free-stream coefficients, non-linear at large angles
/// (slender-body lift plus Allen-Perkins crossflow; docs/flowfield.md). With
/// nu = (cos a cos b, sin b, sin a cos b), s^2 = nu_y^2 + nu_z^2 = sin^2 alpha_t,
/// nu_c = sqrt(s^2 + kappa^2) - kappa (|sin alpha_t| made smooth at 0) and
/// dM = M - mach_ref:
///   f_N = (C_Na + C_Na,M dM) nu_x + C_Dc nu_c,  f_m = (C_ma + C_ma,M dM) nu_x + C_mc nu_c
///   C_N = f_N nu_z,  C_Y = -f_N nu_y,  C_m = f_m nu_z,  C_n = -f_m nu_y
///   C_A = C_A0 + C_A0,M dM + C_A2 s^2
///   C_l = C_l4 4 nu_y nu_z (nu_z^2 - nu_y^2) / (s^2 + kappa^2)
/// so that in aeroballistic axes C_N' = f_N sin alpha_t, C_m' = f_m sin alpha_t
/// (C_N' = C_Na sin a cos a + C_Dc sin^2 a for a large against kappa). Smooth
/// (C-infinity) everywhere; cruciform-symmetric. Never extrapolates.
class FinnedStoreFreeStream final : public FreeStreamModel {
 public:
  explicit FinnedStoreFreeStream(const FinnedStoreParams& params = {});
  FreeStreamSample Evaluate(double alpha_rad, double beta_rad, double mach) const override;
  std::string Describe() const override;
  const FinnedStoreParams& params() const { return p_; }

 private:
  FinnedStoreParams p_;
  double kappa_ = 0.0;
};

// ---------------------------------------------------------------------------
// Interference fields.

/// The Eqs. 4-5 slopes through which a field's flow angles act on the store.
struct FieldSlopes {
  double normal_alpha_per_rad = 6.0;  ///< C_N_alpha
  double pitch_alpha_per_rad = -2.5;  ///< C_m_alpha
  double side_beta_per_rad = -6.0;    ///< C_Y_beta
  double yaw_beta_per_rad = 2.5;      ///< C_n_beta
};

/// What a field is at one cg position, in pylon axes.
struct FieldIncrements {
  double dalpha_P_rad = 0.0;  ///< incremental angle of attack (upwash), Delta alpha_s of Eq. 4
  double dbeta_P_rad = 0.0;   ///< incremental sideslip (sidewash)
  /// Incremental moment coefficients (Cl, Cm, Cn) as a vector in pylon axes
  /// (flow curvature, Delta C_m of Eq. 5); l1 = l2 = l3.
  core::Vec3 dmoment_P = core::Vec3::Zero();
  double daxial = 0.0;  ///< incremental axial-force coefficient
};

/// A closed-form interference field: the Vol. I Eqs. 4-5 form generalised to
/// six components and any attitude. With w_B = R_BP (0, dbeta_P, dalpha_P)
/// (the flow-angle increment rotated into body axes) and m_B = R_BP dmoment_P:
///   dCN = C_Na w_B.z,  dCm = C_ma w_B.z + m_B.y,
///   dCY = C_Yb w_B.y,  dCn = C_nb w_B.y + m_B.z,
///   dCl = m_B.x,       dCA = daxial.
/// A function of the pose only (as the interference coefficient method
/// assumes), smooth, and never extrapolated. A shape whose interference
/// depends on the attitude beyond this form (CruciformRollField,
/// WakeDeficitField) overrides Interference and adds its terms to this one.
class AnalyticField : public InterferenceModel {
 public:
  AnalyticField(std::string name, const FieldSlopes& slopes)
      : name_(std::move(name)), slopes_(slopes) {}
  /// Flow angles and moment increments at a cg position (pylon axes, ft).
  virtual FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const = 0;
  /// The true interference coefficients at a pose (for fitting and tests):
  /// the common form above unless a shape says otherwise. Must not allocate.
  virtual core::Coefficients Interference(const core::Vec3& p_cg_P_ft,
                                          const core::Mat3& R_BP) const;
  InterferenceSample Evaluate(const StorePose& pose, double mach) const override;
  const std::string& name() const { return name_; }
  const FieldSlopes& slopes() const { return slopes_; }

 private:
  std::string name_;
  FieldSlopes slopes_;
};

/// Shape "wing_pylon": a store under a wing pylon (Vol. I Fig. 5). With
/// D(z; L) = (z0^2 + L^2) / ((z + z0)^2 + L^2), Y(y) = 1 / (1 + (y / l_y)^2),
/// X(x; a) = 1 + a tanh(x / l_x), E(z; lam) = 2 / (1 + exp(z / lam)):
///   dalpha_P = eps_u D(z; L_u) X(x; a_u) Y(y)
///   dbeta_P  = (eps_s + eps_sy y / l_y) D(z; L_s) X(x; a_s) Y(y)
///   dmoment_P = (dCl_c E(z; lam_l) Y, dCm_c E(z; lam_m) X(x; a_m) Y, dCn_c E(z; lam_n) Y)
///   daxial = dCA_c E(z; lam_A)
struct WingPylonParams {
  double upwash_carriage_deg = 4.0;     ///< eps_u
  double sidewash_carriage_deg = -1.5;  ///< eps_s
  double sidewash_gradient_deg = 1.0;   ///< eps_sy, per l_y of lateral offset
  double wing_height_ft = 1.0;          ///< z0: wing surface above carriage (origin of the decay)
  double upwash_decay_ft = 2.5;         ///< L_u
  double sidewash_decay_ft = 2.0;       ///< L_s
  double chordwise_length_ft = 3.0;     ///< l_x
  double upwash_chordwise = 0.3;        ///< a_u
  double sidewash_chordwise = -0.2;     ///< a_s
  double spanwise_length_ft = 3.0;      ///< l_y
  double dpitch_carriage = 0.30;        ///< dCm_c
  double dpitch_decay_ft = 0.6;         ///< lam_m
  double dpitch_chordwise = 0.2;        ///< a_m
  double dyaw_carriage = -0.10;         ///< dCn_c
  double dyaw_decay_ft = 0.6;           ///< lam_n
  double droll_carriage = 0.02;         ///< dCl_c
  double droll_decay_ft = 0.8;          ///< lam_l
  double daxial_carriage = -0.05;       ///< dCA_c
  double daxial_decay_ft = 1.0;         ///< lam_A
  FieldSlopes slopes;
};

class WingPylonField final : public AnalyticField {
 public:
  WingPylonField(std::string name, const WingPylonParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  std::string Describe() const override;
  const WingPylonParams& params() const { return p_; }

 private:
  WingPylonParams p_;
};

/// Shape "fuselage_tangent": a store at a fuselage-tangent station below a
/// circular fuselage of radius R with its axis at (y_f, z_f): the 2-D doublet
/// of the crossflow sin(eps_c) past the fuselage (potential flow), a
/// chordwise factor, and an oblique shock crossing the store positions.
/// With r = (y - y_f, z - z_f), e = (0, -1) (the crossflow, upward):
///   v = sin(eps_c) R^2 [e / |r|^2 - 2 (e . r) r / |r|^4]   (perturbation / U)
///   S = 1/2 [1 - tanh((x - x_s + z cot mu) / w)] / (1 + (z / L_sh)^2)
///   dalpha_P = -v_z X(x; a_f) + eps_sh S,   dbeta_P = -v_y X(x; a_f)
///   dmoment_P = (dCl_c E(z; lam_l) T(y), dCm_c E(z; lam_m) + dCm_sh S, dCn_c E(z; lam_n) T(y))
///   daxial = dCA_c E(z; lam_A),  T(y) = tanh(y / l_lat)
/// (|r| is held at >= R inside the fuselage, where the field has no meaning.)
struct FuselageTangentParams {
  double fuselage_radius_ft = 2.5;   ///< R
  double fuselage_axis_y_ft = 0.0;   ///< y_f
  double fuselage_axis_z_ft = -3.4;  ///< z_f (negative: above carriage)
  double crossflow_deg = 6.0;        ///< eps_c
  double chordwise_length_ft = 4.0;  ///< l_x
  double chordwise = 0.4;            ///< a_f
  double lateral_length_ft = 1.5;    ///< l_lat
  double dpitch_carriage = -0.20;    ///< dCm_c
  double dpitch_decay_ft = 0.5;
  double dyaw_carriage = 0.08;  ///< dCn_c
  double dyaw_decay_ft = 0.5;
  double droll_carriage = 0.03;  ///< dCl_c
  double droll_decay_ft = 0.7;
  double daxial_carriage = 0.04;  ///< dCA_c
  double daxial_decay_ft = 1.0;
  double shock_x_ft = 1.5;        ///< x_s: shock station at carriage depth
  double shock_angle_deg = 60.0;  ///< mu: inclination of the shock to the X axis
  double shock_width_ft = 0.3;    ///< w
  double shock_decay_ft = 6.0;    ///< L_sh
  double shock_dalpha_deg = 2.5;  ///< eps_sh: flow deflection behind the shock
  double shock_dpitch = -0.15;    ///< dCm_sh
  FieldSlopes slopes;
};

class FuselageTangentField final : public AnalyticField {
 public:
  FuselageTangentField(std::string name, const FuselageTangentParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  std::string Describe() const override;
  const FuselageTangentParams& params() const { return p_; }

 private:
  FuselageTangentParams p_;
  double sin_crossflow_ = 0.0, cot_mu_ = 0.0;
};

// ---------------------------------------------------------------------------
// Issue-15 fields (data/flowfield/issue15_fields.toml, held_out.toml): fields
// that the fitted model family of fitting/ (docs/fitting.md) cannot represent
// exactly, for testing the extension's band where the fit extrapolates.
// docs/flowfield.md, "Shape `vortex`" and after.

/// Shape "vortex": a trailing line vortex along X_P (from a wing tip or a
/// pylon edge) at (y_v, z_v), circulation Gamma / U = G (ft, positive right-
/// handed about +X_P) and a Lamb-Oseen core of radius r_c. With
/// r = (y - y_v, z - z_v), s = |r|^2 / r_c^2,
///   K = G / (2 pi r_c^2) (1 - exp(-s)) / s        (= G / (2 pi |r|^2) (1 - exp(-s)))
///   v = K (-r_z, r_y)                             (perturbation velocity / U, Y_P and Z_P)
///   dalpha_P = -v_z = -K r_y,   dbeta_P = -v_y = K r_z
///   H = (r_0^2 + r_c^2) / (|r|^2 + r_c^2)         (r_0 = |r| at carriage: 1 there)
///   dmoment_P = (dCl_v H, dCm_v H, dCn_v H),   daxial = 0
/// Far from the core the swirl speed is G / (2 pi |r|) (about 1/r: it persists
/// far below a grid), and the circulation round a circle of radius R is
/// G (1 - exp(-R^2 / r_c^2)).
struct VortexParams {
  double circulation_ft = 3.0;  ///< G = Gamma / U, ft
  double vortex_y_ft = 4.0;     ///< y_v (positive: outboard to the right)
  double vortex_z_ft = -1.0;    ///< z_v (negative: above carriage)
  double core_radius_ft = 1.0;  ///< r_c
  double droll_vortex = 0.01;   ///< dCl_v at carriage
  double dpitch_vortex = 0.05;  ///< dCm_v at carriage
  double dyaw_vortex = -0.03;   ///< dCn_v at carriage
  FieldSlopes slopes;
};

class VortexField final : public AnalyticField {
 public:
  VortexField(std::string name, const VortexParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  std::string Describe() const override;
  const VortexParams& params() const { return p_; }

 private:
  VortexParams p_;
  double r0_squared_ = 0.0;  ///< |r|^2 at carriage, ft^2
};

/// Shape "cruciform_roll": a cruciform store under a pylon whose fins respond
/// to the local flow depending on their roll angle phi (the Euler roll of
/// R_BP), terms that the rotation of the flow angles by R_BP does not give.
/// The base flow, in the common form (D, Y, E as for "wing_pylon"):
///   dalpha_P = eps_u D(z; L_u) Y(y),  dbeta_P = (eps_s + eps_sy y / l_y) D(z; L_s) Y(y)
///   dmoment_P = (dCl_c E(z; lam), dCm_c E(z; lam), dCn_c E(z; lam)) Y(y)
/// plus, in body axes, with g = l_f d(dbeta_P)/dz (the sidewash's vertical
/// gradient across the fin span l_f, rad):
///   dCl += C_l4 sin 4phi E(z; lam_phi) + C_lg cos 4phi g
///   dCN += C_N4 sin^2 2phi dalpha_P,   dCm += C_m4 sin^2 2phi dalpha_P
///   dCY += C_Y4 sin 4phi dalpha_P,     dCn += C_n4 sin 4phi dalpha_P
/// Every added term repeats every 90 deg of roll (a cruciform store); at
/// phi = 0 only C_lg g remains. C_l4 > 0: a rolling moment that grows with
/// roll (up to 22.5 deg), steep near carriage.
struct CruciformRollParams {
  double upwash_carriage_deg = 3.0;       ///< eps_u
  double sidewash_carriage_deg = -1.0;    ///< eps_s
  double sidewash_gradient_deg = 0.5;     ///< eps_sy, per l_y
  double wing_height_ft = 1.0;            ///< z0
  double upwash_decay_ft = 2.5;           ///< L_u
  double sidewash_decay_ft = 2.0;         ///< L_s
  double spanwise_length_ft = 3.0;        ///< l_y
  double dpitch_carriage = 0.20;          ///< dCm_c
  double dyaw_carriage = -0.05;           ///< dCn_c
  double droll_carriage = 0.01;           ///< dCl_c
  double moment_decay_ft = 0.7;           ///< lam
  double fin_span_ft = 1.667;             ///< l_f
  double roll_divergence = 0.04;          ///< C_l4
  double roll_divergence_decay_ft = 3.0;  ///< lam_phi
  double roll_gradient = 0.3;             ///< C_lg
  double normal_roll4 = 1.5;              ///< C_N4 (per rad of upwash)
  double pitch_roll4 = -1.0;              ///< C_m4
  double side_roll4 = 2.0;                ///< C_Y4
  double yaw_roll4 = -1.0;                ///< C_n4
  FieldSlopes slopes;
};

class CruciformRollField final : public AnalyticField {
 public:
  CruciformRollField(std::string name, const CruciformRollParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  /// The common form plus RollTerms at the pose's roll angle.
  core::Coefficients Interference(const core::Vec3& p_cg_P_ft,
                                  const core::Mat3& R_BP) const override;
  /// The roll-coupled terms alone (body axes) at a position and roll angle phi (rad).
  core::Coefficients RollTerms(const core::Vec3& p_cg_P_ft, double phi_rad) const;
  std::string Describe() const override;
  const CruciformRollParams& params() const { return p_; }

 private:
  CruciformRollParams p_;
};

/// Shape "shock_line": a steep Cm and CN change across an oblique shock-like
/// front in the X-Z plane, on a weak carriage field. The front is the line
/// through (x_s, z_s) inclined mu to the X axis, running aft as it goes down:
///   d = (x - x_s) sin mu + (z - z_s) cos mu        (signed normal distance, ft)
///   S = 1/2 [1 - tanh(d / w)] / (1 + (y / l_y)^2)  (1 behind the front: aft and above)
///   dalpha_P = eps_u D(z; L_u) + eps_sh S,   dbeta_P = 0
///   dmoment_P = (0, dCm_c E(z; lam_m) + dCm_sh S, 0),   daxial = dCA_sh S
/// The step does not decay along the front. Across it (y = 0) CN changes by
/// C_Na eps_sh and Cm by C_ma eps_sh + dCm_sh (zero attitude), over a normal
/// width of about 2 w.
struct ShockLineParams {
  double upwash_carriage_deg = 2.0;  ///< eps_u
  double wing_height_ft = 1.0;       ///< z0
  double upwash_decay_ft = 2.5;      ///< L_u
  double dpitch_carriage = 0.15;     ///< dCm_c
  double dpitch_decay_ft = 0.6;      ///< lam_m
  double shock_x_ft = 0.0;           ///< x_s
  double shock_z_ft = 6.0;           ///< z_s
  double shock_angle_deg = 60.0;     ///< mu
  double shock_width_ft = 0.1;       ///< w
  double shock_span_ft = 6.0;        ///< l_y
  double shock_dalpha_deg = 2.0;     ///< eps_sh
  double shock_dpitch = -0.25;       ///< dCm_sh
  double shock_daxial = 0.05;        ///< dCA_sh
  FieldSlopes slopes;
};

class ShockLineField final : public AnalyticField {
 public:
  ShockLineField(std::string name, const ShockLineParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  std::string Describe() const override;
  const ShockLineParams& params() const { return p_; }

 private:
  ShockLineParams p_;
  double sin_mu_ = 0.0, cos_mu_ = 0.0;
};

/// Shape "wake_deficit" (held out from all tuning, issue 15;
/// data/flowfield/held_out.toml): a wake below the grid, a round region of
/// reduced dynamic pressure centred at (y_w, z_w) of radius b, with
/// entrainment sidewash across it, on an upwash that changes sign at z_r.
/// With G = exp(-((y - y_w)^2 + (z - z_w)^2) / b^2) and delta = delta_0 G:
///   dalpha_P = eps_u D(z; L_u) (1 - z / z_r),   dbeta_P = eps_w ((y - y_w) / b) G
///   dmoment_P = (0, dCm_c E(z; lam_m), 0),       daxial = -delta C_A0
/// plus the deficit's loss of the store's own static coefficients, with
/// nu = R_BP (1, 0, 0) (the X_P axis in body axes):
///   dCN += -delta C_Na nu_z,  dCm += -delta C_ma nu_z
///   dCY += -delta C_Yb nu_y,  dCn += -delta C_nb nu_y
struct WakeDeficitParams {
  double upwash_carriage_deg = 2.5;  ///< eps_u
  double wing_height_ft = 1.0;       ///< z0
  double upwash_decay_ft = 3.0;      ///< L_u
  double upwash_reversal_ft = 7.0;   ///< z_r: the upwash turns to downwash below this depth
  double dpitch_carriage = 0.2;      ///< dCm_c
  double dpitch_decay_ft = 0.6;      ///< lam_m
  double wake_y_ft = 1.5;            ///< y_w
  double wake_z_ft = 12.0;           ///< z_w
  double wake_radius_ft = 4.0;       ///< b
  double wake_deficit = 0.15;        ///< delta_0: 1 - q_local / q at the wake centre
  double wake_sidewash_deg = -2.0;   ///< eps_w
  double wake_axial = 0.30;          ///< C_A0 of the deficit term
  FieldSlopes slopes;
};

class WakeDeficitField final : public AnalyticField {
 public:
  WakeDeficitField(std::string name, const WakeDeficitParams& params);
  FieldIncrements Increments(const core::Vec3& p_cg_P_ft) const override;
  /// The common form plus the deficit's attitude-dependent terms.
  core::Coefficients Interference(const core::Vec3& p_cg_P_ft,
                                  const core::Mat3& R_BP) const override;
  /// delta at a position (0 .. delta_0).
  double Deficit(const core::Vec3& p_cg_P_ft) const;
  std::string Describe() const override;
  const WakeDeficitParams& params() const { return p_; }

 private:
  WakeDeficitParams p_;
};

// ---------------------------------------------------------------------------
// TOML configuration (data/flowfield/*.toml).

/// A configuration error: names the file, the key (dotted path) and the line.
class FieldConfigError : public std::runtime_error {
 public:
  FieldConfigError(std::string path, std::string key, int line, const std::string& detail);
  const std::string& path() const { return path_; }
  const std::string& key() const { return key_; }
  int line() const { return line_; }

 private:
  std::string path_;
  std::string key_;
  int line_;
};

using FieldParams = std::variant<WingPylonParams, FuselageTangentParams, VortexParams,
                                 CruciformRollParams, ShockLineParams, WakeDeficitParams>;

struct AnalyticFieldConfig {
  std::string path;
  FlowConditions conditions;
  FinnedStoreParams free_stream;
  /// Fields by name ([fields.NAME] tables), each with its shape's parameters.
  std::map<std::string, FieldParams> fields;
};

/// Reads [conditions], [free_stream] and [fields.NAME] (shape = "wing_pylon",
/// "fuselage_tangent", "vortex", "cruciform_roll", "shock_line" or
/// "wake_deficit"). Every key is optional (the defaults above); an unknown
/// key, a wrong type or an impossible value (a length <= 0) is a
/// FieldConfigError naming the file, the key and the line. A field's Eqs. 4-5
/// slopes default to the free-stream model's linear slopes at the
/// conditions' Mach.
AnalyticFieldConfig LoadAnalyticFieldConfig(const std::string& path);

/// The named field of a configuration; FieldConfigError (naming the file and
/// the fields it has) if there is none.
std::unique_ptr<AnalyticField> MakeAnalyticField(const AnalyticFieldConfig& config,
                                                 const std::string& name);

}  // namespace storesep::flowfield
