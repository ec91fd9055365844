#pragma once
// The trajectory generation equations of Vol. II for one run: the staging and
// once-only calculations (App. A), then, at every evaluation, the conversion
// (App. C), offset-coefficient (D), total-coefficient (E), thrust (F), ejector
// (G), full-scale force and moment (H) and dynamics (I) modules, and the
// output processing (J). Pure functions of (t, P, coefficients, module flags):
// flags change only in Commit, at accepted integration points.
#include <optional>
#include <utility>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/atmosphere.hpp"
#include "storesep/core/coefficients.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/state.hpp"
#include "storesep/core/trajectory_point.hpp"

namespace storesep::core {

/// Module flags and timers (E1FLAG, E2FLAG, the lanyard pull time), latched at
/// accepted points only, so that predictor and Runge-Kutta stage evaluations
/// never change them.
struct ModuleFlags {
  bool ejector1_cut = false;  ///< E1FLAG: forward ejector has reached its cutoff
  bool ejector2_cut = false;  ///< E2FLAG
  /// Trajectory time at which Z_L,C first reached Z_L (THRUST = 3), s.
  std::optional<double> lanyard_pull_s;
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
  double alpha = 0.0;  ///< alpha_s = atan(V_Z / V_X), rad
  double beta = 0.0;   ///< beta_s = asin(V_Y / U_R), rad
  Mat3 R_BP;        ///< BPYLON: pylon to body
  Vec3 p_cg_F;      ///< cg displacement from the flight-axis origin, flight axes, ft
  Vec3 p_cg_P;      ///< the same in pylon axes, ft
  double lanyard_ft = 0.0;  ///< Z_L,C
};

/// Modules D-H results at one evaluation.
struct Loads {
  Coefficients total;   ///< C_*,T (App. E)
  double F_E1_lb = 0.0, F_E2_lb = 0.0;  ///< ejector forces (App. G)
  double stroke1 = 0.0, stroke2 = 0.0;  ///< Z_1E, Z_2E, ft
  double F_TX_lb = 0.0;                 ///< thrust (App. F)
  Vec3 F_B = Vec3::Zero();              ///< (F_X, F_Y, F_Z), lb (App. H)
  Vec3 M_B = Vec3::Zero();              ///< (M_X, M_Y, M_Z), ft-lb about the cg
};

class TrajectoryModel {
 public:
  /// Staging and once-only calculations (App. A). Throws std::invalid_argument
  /// for a configuration ValidateRunConfig rejects.
  explicit TrajectoryModel(const RunConfig& config);

  double t0() const { return t0_; }
  const RunConfig& config() const { return config_; }
  const FreeStream& free_stream() const { return free_stream_; }
  double mass_slug() const { return mass_; }
  const Mat3& inertia() const { return inertia_; }
  const Mat3& R_BI0() const { return R_BI0_; }

  /// Initial integrator outputs P1..P21 (App. A-3).
  StateVector InitialState() const;

  /// Conversion module (App. C).
  Kinematics Convert(double t, const StateVector& P) const;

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
  /// lanyard pull (App. F, G).
  void Commit(double t, const StateVector& P, ModuleFlags* flags) const;

  /// Number of event functions (fixed per configuration).
  static constexpr int kEventCount = 8;
  /// Functions of (t, P) that change sign where the right-hand side jumps,
  /// given the flags latched so far (IntegratedSystem::Events): ejector
  /// breakpoints and cutoffs (App. G), thrust onset and breakpoint (App. F),
  /// the lanyard pull, the ramp axial-force start (App. D). Events that cannot
  /// happen any more are a constant 1.
  void Events(double t, const StateVector& P, const ModuleFlags& flags, double* g) const;

  /// Output processing (App. J, Section 3.6): every record column at an accepted point.
  void FillPoint(double t, const StateVector& P, const Coefficients& Cx, const ModuleFlags& flags,
                 TrajectoryPoint* point) const;

 private:
  Loads ComputeLoads(double t, const Kinematics& k, const Coefficients& Cx,
                     const ModuleFlags& flags) const;
  /// Z_1E, Z_2E of App. G Section C, ft.
  std::pair<double, double> EjectorStrokes(const Kinematics& k) const;

  RunConfig config_;
  FreeStream free_stream_;
  double t0_ = 0.0;
  double mass_ = 0.0;   ///< m = Wt / 32.174, slug
  Mat3 inertia_;        ///< [I] about the cg (App. A), slug-ft^2
  Mat3 inertia_inv_;    ///< [I]^-1
  Vec3 W_I_;            ///< (W'_X, W'_Y, W'_Z), weight in inertial axes, lb
  Mat3 R_BI0_;          ///< TOBODY_o, the carriage attitude
  Mat3 R_PI_;           ///< inertial (= flight, unaccelerated) to pylon axes
  Mat3 R_AI_;           ///< inertial to aircraft axes
  Mat3 R_EI_;           ///< inertial to earth axes
  double x_e1_ft_ = 0.0;  ///< X_E1 = X_cg - X_FE
  double x_e2_ft_ = 0.0;  ///< X_E2 = X_E1 - Delta X_AE
  double ejector_roll_ = 0.0;  ///< I_R + omega_m, rad
  double sin_omega_m_ = 0.0, cos_omega_m_ = 0.0;
  Vec3 lanyard_store_B_;     ///< store attachment relative to the cg, body axes, ft
  Vec3 lanyard_aircraft_I_;  ///< aircraft attachment relative to the carriage cg, inertial, ft
  Vec3 nose_B_, tail_B_;     ///< nose and tail relative to the cg, body axes, ft
};

}  // namespace storesep::core
