#pragma once
// The one interface through which the trajectory core sees aerodynamics
// (DESIGN.md section 1): given the store's state relative to the aircraft and
// the flight conditions, return the six body-axis coefficients. A CTS rig, a
// tabulated or fitted flow-field model and the closed-form test fields all
// implement it, so the same core runs against any of them.
#include <optional>
#include <stdexcept>
#include <string>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/frames.hpp"

namespace storesep::core {

/// Where the store is and how it moves, as an aero source needs it.
struct AeroQuery {
  double t_s = 0.0;    ///< trajectory time from release
  double mach = 0.0;   ///< flight Mach number M_B
  double q_psf = 0.0;  ///< q_A, dynamic pressure on the store's total velocity (App. C)
  double U_R_fps = 0.0;  ///< U_R, store speed relative to the air
  double alpha_rad = 0.0;  ///< alpha_s, store angle of attack (App. C)
  double beta_rad = 0.0;   ///< beta_s, store sideslip angle (App. C)
  Vec3 w_B_radps = Vec3::Zero();  ///< (p, q, r), body rates
  /// Store cg displacement from its carriage position (the pylon-axis origin),
  /// expressed in pylon axes: (X_P, Y_P, Z_P), ft full scale.
  Vec3 p_cg_P_ft = Vec3::Zero();
  /// The same displacement expressed in flight axes (X_F, Y_F, Z_F), ft.
  Vec3 p_cg_F_ft = Vec3::Zero();
  /// Store attitude relative to the pylon axes: v_B = R_BP v_P (BPYLON of App. I).
  Mat3 R_BP = Mat3::Identity();
  /// Store attitude relative to the flight axes ([EE] of App. I) and to the
  /// inertial axes (TOBODY), and the cg velocity in inertial axes: what a rig
  /// needs for the attitude to the wind with induced angles (App. J).
  Mat3 R_BF = Mat3::Identity();
  Mat3 R_BI = Mat3::Identity();
  Vec3 v_cg_I_fps = Vec3::Zero();
  double U_A_fps = 0.0;  ///< aircraft speed U_A
};

/// What an aero source returns.
struct AeroSample {
  /// Coefficients about the store cg, body axes ("measured" in the report's
  /// sense: the core adds offsets and damping, App. D and E).
  Coefficients coefficients;
  /// True if the source had to go beyond the data it was built from (outside a
  /// grid); the point is flagged in the record.
  bool extrapolated = false;
  /// A state correction for a source that measures where the store really is:
  /// the store's roll omega_I (pitch-yaw-roll sequence of TOBODY, Fig. C-2:
  /// omega_I = atan2(-TOBODY(3,2), TOBODY(2,2))) is to be set to this value,
  /// rad. Vol. II App. L: a nonrolling sting cannot set the simulated roll, so
  /// the simulated roll is set equal to the model's actual roll. The
  /// Adams-Moulton integrator applies it at data points after its start
  /// (passes > 5, App. L's "NPASS <= 5" bypass), before the derivative there,
  /// by rolling TOBODY about X_B (P11, P12, P14, P15, P17, P18 change; the
  /// velocities, rates and history are kept: docs/integration.md, "State
  /// corrections"). It is ignored at every other evaluation and by CVODE.
  std::optional<double> roll_override_rad;
};

/// Thrown by AeroSource::Evaluate when the source cannot give coefficients at
/// a state and the run must stop there: a rig limit reached before a move, a
/// store ground, an e-stop, a lost connection. Simulation::Run ends the run
/// cleanly at the last accepted point with TerminationKind::kAborted and this
/// message as the reason.
class SourceFault : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class AeroSource {
 public:
  virtual ~AeroSource() = default;
  /// Coefficients at the queried state. A model must not allocate: it is
  /// called in the integration loop. Throws SourceFault for a fault the run
  /// cannot continue from.
  virtual AeroSample Evaluate(const AeroQuery& query) const = 0;
  /// Per-point `source` label in records: "model", "rig", "extension", ...
  virtual std::string Label() const { return "model"; }
  /// One line describing the source for run summaries.
  virtual std::string Describe() const = 0;
};

}  // namespace storesep::core
