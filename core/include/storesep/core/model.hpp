#pragma once
#include <cmath>
// The trajectory generation equations of Vol. II for one run: the staging and
// once-only calculations (App. A), then, at every evaluation, the conversion
// (App. C), offset-coefficient (D), total-coefficient (E), thrust (F), ejector
// (G), full-scale force and moment (H) and dynamics (I, free and staged) modules,
// and the output processing (J). Pure functions of (t, P, coefficients, module
// flags): flags change only in Commit, at accepted integration points.
#include <optional>
#include <utility>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/atmosphere.hpp"
#include "storesep/core/coefficients.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/modules.hpp"
#include "storesep/core/state.hpp"
#include "storesep/core/trajectory_point.hpp"

namespace storesep::core {

/// Module flags and timers, latched at accepted points only, so that predictor
/// and Runge-Kutta stage evaluations never change them.
struct ModuleFlags {
  bool ejector1_cut = false;  ///< E1FLAG: forward ejector has reached its cutoff
  bool ejector2_cut = false;  ///< E2FLAG
  /// Trajectory time at which Z_L,C first reached Z_L (THRUST = 3), s.
  std::optional<double> lanyard_pull_s;
  /// The restraint in force now (MOTION): the deck's option, a rail's
  /// translate-only phase before X_P,1, and kFree after release (App. I C6).
  MotionOption motion = MotionOption::kFree;
  /// Time the rail's forward hook left the rail (X_P,1), s.
  std::optional<double> initial_release_s;
  /// Time the restraint ended, s.
  std::optional<double> release_s;
  /// Transient, not saved: an integrator is stepping up to an event located
  /// inside its step (IntegratedSystem::HoldSwitches). Switches keep the side
  /// they had: an ejector piston not yet cut keeps its force past the stroke
  /// cut-off, and switches in time (a time cut-off, thrust onset, the force
  /// polynomials' time breakpoints) are taken at hold_t_s, so that the step
  /// up to the event integrates one smooth right-hand side.
  bool hold_switches = false;
  double hold_t_s = 0.0;  ///< while held: the time whose side the time switches keep, s
};

/// Conversion-module results (App. C) at one state.
struct Kinematics {
  Vec3 v_cg_B;      ///< (u, v, w), ft/s
  Vec3 p_cg_I;      ///< (X_I, Y_I, Z_I), ft
  Vec3 w_IB_B;      ///< (p, q, r), rad/s
  Mat3 R_BI;        ///< TOBODY
  Vec3 v_cg_I;      ///< (Xdot_I, Ydot_I, Zdot_I), ft/s
  Vec3 W_B;         ///< (Wbar_X, Wbar_Y, Wbar_Z), weight in body axes, lb
  Vec3 v_air_B;     ///< (V_X, V_Y, V_Z): store velocity relative to the air, body axes, ft/s
  double U_R = 0.0; ///< |v_air_B|, ft/s
  double q_A = 0.0; ///< 0.5 rho_A U_R^2, psf
  /// alpha_s = atan(V_Z / V_X), rad: formed where asked (Query, FillPoint), not
  /// by every conversion, since the trajectory equations do not use it.
  double alpha() const { return Atan2(v_air_B.z(), v_air_B.x()); }
  /// beta_s = asin(V_Y / U_R), rad.
  double beta() const { return std::asin(v_air_B.y() / U_R); }
  double theta_p = 0.0;  ///< theta_p = q_p t, aircraft pitch since release, rad
  Mat3 R_BF;        ///< flight to body ([EE] of App. I)
  Vec3 p_cg_NF;     ///< (X_C, Y_C, Z_C): cg from the flight-axis origin, nonrotating flight axes, ft
  Vec3 p_cg_F;      ///< (X, Y, Z): the same in flight axes, ft
  // BPYLON, the pylon-axis position and the lanyard length are formed where
  // asked (TrajectoryModel::R_BP, p_cg_P, LanyardLength), not by every
  // conversion: a free-flight derivative needs at most BPYLON's first row,
  // for the ejector strokes.
};

/// Modules D-I results at one evaluation.
struct Loads {
  Coefficients total;   ///< C_*,T (App. E)
  double F_E1_lb = 0.0, F_E2_lb = 0.0;  ///< ejector forces (App. G)
  double stroke1 = 0.0, stroke2 = 0.0;  ///< Z_1E, Z_2E, ft
  double F_TX_lb = 0.0;                 ///< thrust (App. F)
  Vec3 F_B = Vec3::Zero();              ///< (F_X, F_Y, F_Z), lb (App. H)
  Vec3 M_B = Vec3::Zero();              ///< (M_X, M_Y, M_Z), ft-lb about the cg
  Vec3 R_B = Vec3::Zero();              ///< (R_X, R_Y, R_Z), restraint force, lb (App. I C4)
  Vec3 R_M_B = Vec3::Zero();            ///< (R_l, R_m, R_n), restraint moment, ft-lb
};

class TrajectoryModel {
 public:
  /// Staging and once-only calculations (App. A). Throws std::invalid_argument
  /// for a configuration ValidateRunConfig rejects. `overrides` substitute
  /// test-peculiar modules for the standard ones (modules.hpp).
  explicit TrajectoryModel(const RunConfig& config, ModuleOverrides overrides = {});

  double t0() const { return t0_; }
  const RunConfig& config() const { return config_; }
  const FreeStream& free_stream() const { return free_stream_; }
  double mass_slug() const { return mass_; }
  const Mat3& inertia() const { return inertia_; }
  const Mat3& R_BI0() const { return R_BI0_; }
  /// Pitch rate of the flight axes in a pull-up or push-over, q_p, rad/s.
  double q_p() const { return q_p_; }

  /// Initial integrator outputs P1..P21 (App. A-3).
  StateVector InitialState() const;
  /// Module flags at release: the deck's restraint in force.
  ModuleFlags InitialFlags() const;

  /// Conversion module (App. C).
  Kinematics Convert(double t, const StateVector& P) const;
  /// The same into *k (a caller that keeps the results saves their copy).
  void Convert(double t, const StateVector& P, Kinematics* k) const;

  /// BPYLON, pylon to body (App. I): R_BP = R_BF R_PF^T.
  Mat3 R_BP(const Kinematics& k) const { return k.R_BF * R_PF_.transpose(); }
  /// (X_P, Y_P, Z_P): the cg from its carriage position in pylon axes, ft.
  Vec3 p_cg_P(const Kinematics& k) const { return R_PF_ * k.p_cg_F; }
  /// Z_L,C (App. C): lanyard attachment distance, ft.
  double LanyardLength(const Kinematics& k) const;

  /// What the aero source is asked at this state.
  AeroQuery Query(double t, const Kinematics& k) const;

  /// Modules D through I: the integrator inputs Pdot for given "x" (measured,
  /// extrapolated or model) coefficients Cx. Does not allocate.
  void Derivative(double t, const StateVector& P, const Coefficients& Cx, const ModuleFlags& flags,
                  StateVector* Pdot, Loads* loads = nullptr) const;
  /// The same from the conversion-module results of that state (saves a
  /// Convert when the caller has them).
  void Derivative(double t, const Kinematics& k, const Coefficients& Cx, const ModuleFlags& flags,
                  StateVector* Pdot, Loads* loads = nullptr) const;

  /// Latches module flags at an accepted point: ejector cutoff by stroke, the
  /// lanyard pull (App. F, G), and the release criteria of the MOTION table
  /// (App. I) followed by the termination equations (C6).
  void Commit(double t, const StateVector& P, const Coefficients& Cx, ModuleFlags* flags) const;
  /// The same from the conversion-module results k of that state.
  void Commit(double t, const Kinematics& k, const Coefficients& Cx, ModuleFlags* flags) const;
  /// False once Commit has nothing left to latch (ejectors cut or not cut by
  /// stroke, lanyard pulled or not used, restraint released): then Commit
  /// returns at once and needs no conversion-module results.
  bool CanLatch(const ModuleFlags& flags) const {
    return flags.motion != MotionOption::kFree || StrokeCutoffPending(flags) ||
           LanyardPending(flags);
  }

  /// Number of event functions (fixed).
  static constexpr int kEventCount = 11;
  /// Functions of (t, P) that change sign where the right-hand side jumps,
  /// given the flags latched so far (IntegratedSystem::Events): ejector
  /// breakpoints and cutoffs (App. G), thrust onset and breakpoint (App. F),
  /// the lanyard pull, the ramp axial-force start (App. D), and the restraint
  /// release criteria (App. I). Events that cannot happen any more are 1.
  void Events(double t, const StateVector& P, const Coefficients& Cx, const ModuleFlags& flags,
              double* g) const;
  /// The same from the state's conversion-module results (no conversion).
  void Events(double t, const Kinematics& k, const Coefficients& Cx, const ModuleFlags& flags,
              double* g) const;
  /// False once no event function can change sign after t any more (every
  /// one of them 1 or past its root for good): a cheap test, so that an
  /// integrator checks the events only while one can still happen.
  bool EventsPending(double t, const ModuleFlags& flags) const;

  /// Output processing (App. J, Section 3.6): every record column at an accepted point.
  void FillPoint(double t, const StateVector& P, const Coefficients& Cx, const ModuleFlags& flags,
                 TrajectoryPoint* point) const;

 private:
  Loads ComputeLoads(double t, const Kinematics& k, const Coefficients& Cx,
                     const ModuleFlags& flags) const;
  /// Z_1E, Z_2E, ft: App. G Section C's (body direction), or the contact
  /// points' travel along the fixed line (carriage direction).
  std::pair<double, double> EjectorStrokes(const Kinematics& k) const;
  /// An ejector may still be cut off by its stroke (Commit latches E1FLAG, E2FLAG).
  bool StrokeCutoffPending(const ModuleFlags& flags) const {
    const EjectMode mode = config_.ejector.mode;
    return !overrides_.ejector &&
           (mode == EjectMode::kStroke || mode == EjectMode::kTimeForceStrokeCutoff) &&
           !(flags.ejector1_cut && flags.ejector2_cut);
  }
  /// The lanyard pull is still to be latched (THRUST = 3).
  bool LanyardPending(const ModuleFlags& flags) const {
    return config_.thrust.mode == ThrustMode::kLanyardThenTime && !flags.lanyard_pull_s;
  }
  /// Whether an ejector still pushes at (t, strokes) given the flags (App. G cutoffs).
  bool EjectorActive(int piston, double t, double stroke, const ModuleFlags& flags) const;
  /// Hook (rotation center) displacement from carriage, pylon axes, ft.
  Vec3 HookDisplacement_P(const Kinematics& k) const;
  /// Restrained dynamics (App. I B-C) into loads and the accelerations.
  void Restrain(const Kinematics& k, MotionOption motion, Loads* L, Vec3* a_cg_B, Vec3* wdot_B,
                Vec3* a_hook_B) const;
  /// The restraint in force at this state: the latched one, unless this state
  /// already meets its release criterion (the MOTION table), exactly as the
  /// ejector cutoff is a rule of the state. If restrained, fills the reactions
  /// into L and the accelerations. Commit latches what this returns.
  MotionOption MotionInForce(double t, const Kinematics& k, const ModuleFlags& flags, Loads* L,
                             Vec3* a_cg_B, Vec3* wdot_B, Vec3* a_hook_B) const;

  RunConfig config_;
  ModuleOverrides overrides_;
  FreeStream free_stream_;
  double t0_ = 0.0;
  double mass_ = 0.0;   ///< m = Wt / 32.174, slug
  Mat3 inertia_;        ///< [I] about the cg (App. A), slug-ft^2
  Mat3 inertia_inv_;    ///< [I]^-1
  double moment_shift_m_ = 0.0;  ///< Delta X_m,cg / l_1
  double moment_shift_n_ = 0.0;  ///< Delta X_n,cg / l_2
  Vec3 W_I_;            ///< (W'_X, W'_Y, W'_Z), weight in inertial axes, lb
  double a_zp_ = 0.0;   ///< a_Z,p = (1 - N_Z) 32.174, aircraft acceleration along Z_F, ft/s^2
  double q_p_ = 0.0;    ///< q_p = -a_Z,p / U_A, rad/s
  Mat3 R_BC_;           ///< store attitude at carriage relative to the flight axes
  Mat3 R_BI0_;          ///< TOBODY_o: the initial attitude (carriage, or postlaunch input)
  Mat3 R_PF_;           ///< flight to pylon axes (fixed to the aircraft)
  Mat3 R_AF_;           ///< flight to aircraft axes
  Mat3 R_EI_;           ///< inertial to earth axes
  double nu0_ = 0.0, eta0_ = 0.0;  ///< carriage pitch and yaw to the flight path, rad
  double x_e1_ft_ = 0.0;  ///< X_E1 = X_cg - X_FE
  double x_e2_ft_ = 0.0;  ///< X_E2 = X_E1 - Delta X_AE
  double ejector_roll_ = 0.0;  ///< I_R + omega_m, rad
  double sin_ejector_roll_ = 0.0, cos_ejector_roll_ = 1.0;
  double sin_omega_m_ = 0.0, cos_omega_m_ = 0.0;
  /// Carriage direction: the pistons' line of action, a unit vector in pylon
  /// axes (the store's Z_B at carriage rolled by omega_m).
  Vec3 ejector_line_P_ = Vec3::UnitZ();
  /// Carriage direction: the contact points (X_E1, 0, 0), (X_E2, 0, 0) of body
  /// axes at carriage, relative to the carriage cg, pylon axes, ft.
  Vec3 piston1_P0_ = Vec3::Zero(), piston2_P0_ = Vec3::Zero();
  Vec3 lanyard_store_B_;     ///< store attachment relative to the cg, body axes, ft
  Vec3 lanyard_aircraft_F_;  ///< aircraft attachment relative to the carriage cg, flight axes, ft
  Vec3 nose_B_, tail_B_;     ///< nose and tail relative to the cg, body axes, ft
  Vec3 r_o_B_;               ///< (X_o, Y_o, Z_o): rotation center to cg, ft
};

}  // namespace storesep::core
