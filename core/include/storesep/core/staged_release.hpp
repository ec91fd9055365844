#pragma once
// Restrained (staged) motion of Vol. II App. I, Sections B1-C5: pivot, rail and
// ejector-plane restraints (the MOTION options of Fig. I-3).
//
// The report writes a closed form for each option (reaction moments B4A-B6C,
// rail translation C1, restrained rotational and translational dynamics C2-C3,
// reaction forces C4-C5, ejector plane C5C), each derived from the rigid-body
// equations about a rotation center of Vol. I App. A-C. storesep solves those
// same equations as one linear system per evaluation: Newton-Euler about the
// cg with the reaction force applied at the rotation center O, plus the
// option's constraints on O's acceleration and on the angular acceleration.
// For the cases the closed forms cover (their restrictions Y_o = 0 for a pivot,
// Z_o = 0 for a side rail, principal axes for the ejector plane) the solution
// is theirs; tests/core/staged_release_test.cpp checks it against B4A and the
// reaction forces of C4. Outside those restrictions it stays exact where the
// closed forms are not defined. docs/equations.md, "Staged release".
#include "storesep/core/config.hpp"
#include "storesep/core/frames.hpp"

namespace storesep::core {

/// The accelerations and reactions of a restrained store, body axes.
struct RestraintSolution {
  Vec3 a_cg_B = Vec3::Zero();  ///< inertial acceleration of the cg, ft/s^2
  Vec3 wdot_B = Vec3::Zero();  ///< (pdot, qdot, rdot), rad/s^2
  Vec3 R_B = Vec3::Zero();     ///< (R_X, R_Y, R_Z), reaction force at O, lb
  Vec3 R_M_B = Vec3::Zero();   ///< (R_l, R_m, R_n), reaction moment, ft-lb
  Vec3 a_O_B = Vec3::Zero();   ///< inertial acceleration of the rotation center, ft/s^2
};

struct RestraintInputs {
  MotionOption motion = MotionOption::kFree;
  double mass_slug = 0.0;
  Mat3 inertia = Mat3::Identity();  ///< [I] about the cg, slug-ft^2
  Vec3 r_o_B = Vec3::Zero();        ///< (X_o, Y_o, Z_o): rotation center to cg, ft
  Vec3 w_B = Vec3::Zero();          ///< (p, q, r), rad/s
  Vec3 F_B = Vec3::Zero();          ///< applied forces at the cg (App. H), lb
  Vec3 M_B = Vec3::Zero();          ///< applied moments about the cg (App. H), ft-lb
  /// Required acceleration of the rotation center from the aircraft's motion
  /// (App. I Section B2: [EE] (0, 0, a_Z,p)), ft/s^2.
  Vec3 a_aircraft_B = Vec3::Zero();
  Mat3 R_BP = Mat3::Identity();  ///< BPYLON: the rail lies along X_P
  Mat3 R_BE = Mat3::Identity();  ///< ejector to body ([EBODY] of C5C): the plane is X_E-Z_E
};

/// Solves the restrained equations of motion for one evaluation. Does not
/// allocate. Precondition: motion != kFree.
RestraintSolution SolveRestrainedMotion(const RestraintInputs& in);

}  // namespace storesep::core
