#pragma once
// One output point of a trajectory (Vol. II App. J and Section 3.6), as a fixed
// table of named columns. The column list below is the single definition used
// by the HDF5 record, the CSV export, `compare` and `show`: a column's name
// carries its unit (DESIGN.md section 5), and its unit is also stored as an
// HDF5 `units` attribute.
#include <array>
#include <cstddef>
#include <string_view>

namespace storesep::core {

// X(id, name, unit, description). The first 21 (plus `source`) are the CSV
// columns DESIGN.md section 5 requires, in that order.
#define STORESEP_TRAJECTORY_COLUMNS(X)                                                        \
  X(kT, "t_s", "s", "trajectory time from release")                                          \
  X(kX, "x_ft", "ft", "cg displacement from the flight-axis origin, X_F")                    \
  X(kY, "y_ft", "ft", "cg displacement, Y_F")                                                \
  X(kZ, "z_ft", "ft", "cg displacement, Z_F")                                                \
  X(kPsi, "psi_deg", "deg", "Euler yaw of the store relative to the flight axes")            \
  X(kTheta, "theta_deg", "deg", "Euler pitch relative to the flight axes")                   \
  X(kPhi, "phi_deg", "deg", "Euler roll relative to the flight axes")                        \
  X(kU, "u_fps", "ft/s", "cg velocity along X_B relative to the flight-axis origin")         \
  X(kV, "v_fps", "ft/s", "cg velocity along Y_B")                                            \
  X(kW, "w_fps", "ft/s", "cg velocity along Z_B")                                            \
  X(kP, "p_degps", "deg/s", "body roll rate")                                                \
  X(kQ, "q_degps", "deg/s", "body pitch rate")                                               \
  X(kR, "r_degps", "deg/s", "body yaw rate")                                                 \
  X(kAlpha, "alpha_deg", "deg", "store angle of attack alpha_s")                             \
  X(kBeta, "beta_deg", "deg", "store sideslip angle beta_s")                                 \
  X(kCN, "CN", "1", "total normal-force coefficient C_N,T (App. E)")                         \
  X(kCY, "CY", "1", "total side-force coefficient C_Y,T")                                    \
  X(kCA, "CA", "1", "total axial-force coefficient C_A,T")                                   \
  X(kCl, "Cl", "1", "total rolling-moment coefficient C_l,T (on l3)")                        \
  X(kCm, "Cm", "1", "total pitching-moment coefficient C_m,T (on l1)")                       \
  X(kCn, "Cn", "1", "total yawing-moment coefficient C_n,T (on l2)")                         \
  X(kPass, "pass", "1", "integrator pass counter NPASS")                                     \
  X(kDataPoint, "data_point", "1", "1 where the aero source was sampled (data cycle)")       \
  X(kExtrapolated, "extrapolated", "1", "1 where the aero source left its data")             \
  X(kDt, "dt_s", "s", "integration time increment in force")                                 \
  X(kCNx, "CN_x", "1", "measured (or model) C_N,x before offsets and damping")               \
  X(kCYx, "CY_x", "1", "C_Y,x")                                                              \
  X(kCAx, "CA_x", "1", "C_A,x")                                                              \
  X(kClx, "Cl_x", "1", "C_l,x")                                                              \
  X(kCmx, "Cm_x", "1", "C_m,x")                                                              \
  X(kCnx, "Cn_x", "1", "C_n,x")                                                              \
  X(kQA, "q_psf", "psf", "dynamic pressure on the store's total velocity q_A")               \
  X(kUR, "U_R_fps", "ft/s", "store speed relative to the air U_R")                           \
  X(kXI, "x_i_ft", "ft", "cg position in inertial axes X_I")                                 \
  X(kYI, "y_i_ft", "ft", "Y_I")                                                              \
  X(kZI, "z_i_ft", "ft", "Z_I")                                                              \
  X(kXNF, "x_nf_ft", "ft", "cg displacement in nonrotating flight axes")                     \
  X(kYNF, "y_nf_ft", "ft", "nonrotating flight axes, Y")                                     \
  X(kZNF, "z_nf_ft", "ft", "nonrotating flight axes, Z")                                     \
  X(kXP, "x_p_ft", "ft", "cg displacement in pylon axes X_P")                                \
  X(kYP, "y_p_ft", "ft", "Y_P")                                                              \
  X(kZP, "z_p_ft", "ft", "Z_P")                                                              \
  X(kPsiP, "psi_p_deg", "deg", "Euler yaw relative to the pylon axes (Delta psi)")           \
  X(kThetaP, "theta_p_deg", "deg", "Euler pitch relative to the pylon axes (Delta theta)")   \
  X(kPhiP, "phi_p_deg", "deg", "Euler roll relative to the pylon axes (Delta phi)")          \
  X(kXA, "x_a_ft", "ft", "cg displacement in aircraft axes X_A")                             \
  X(kYA, "y_a_ft", "ft", "Y_A")                                                              \
  X(kZA, "z_a_ft", "ft", "Z_A")                                                              \
  X(kPsiA, "psi_a_deg", "deg", "Euler yaw relative to the aircraft axes")                    \
  X(kThetaA, "theta_a_deg", "deg", "Euler pitch relative to the aircraft axes")              \
  X(kPhiA, "phi_a_deg", "deg", "Euler roll relative to the aircraft axes")                   \
  X(kXE, "x_e_ft", "ft", "cg displacement from the release point, earth axes (north-level)") \
  X(kYE, "y_e_ft", "ft", "earth axes, Y")                                                    \
  X(kZE, "z_e_ft", "ft", "earth axes, Z (down)")                                             \
  X(kPsiE, "psi_e_deg", "deg", "Euler yaw relative to the earth axes")                       \
  X(kThetaE, "theta_e_deg", "deg", "Euler pitch relative to the earth axes")                 \
  X(kPhiE, "phi_e_deg", "deg", "Euler roll relative to the earth axes")                      \
  X(kNu, "nu_deg", "deg", "pitch-yaw-roll pitch relative to the flight axes")                \
  X(kEta, "eta_deg", "deg", "pitch-yaw-roll yaw relative to the flight axes")                \
  X(kOmega, "omega_deg", "deg", "pitch-yaw-roll roll relative to the flight axes")           \
  X(kNuT, "nu_t_deg", "deg", "pitch to the wind with induced-angle correction (App. J)")     \
  X(kEtaT, "eta_t_deg", "deg", "yaw to the wind with induced-angle correction (App. J)")     \
  X(kOmegaT, "omega_t_deg", "deg", "roll for the rig, omega_t = omega_I (App. J)")           \
  X(kNoseXF, "nose_x_f_ft", "ft", "store nose displacement from carriage, flight axes X")    \
  X(kNoseYF, "nose_y_f_ft", "ft", "nose displacement, flight axes Y")                        \
  X(kNoseZF, "nose_z_f_ft", "ft", "nose displacement, flight axes Z")                        \
  X(kTailXF, "tail_x_f_ft", "ft", "store tail displacement from carriage, flight axes X")    \
  X(kTailYF, "tail_y_f_ft", "ft", "tail displacement, flight axes Y")                        \
  X(kTailZF, "tail_z_f_ft", "ft", "tail displacement, flight axes Z")                        \
  X(kNoseXP, "nose_x_p_ft", "ft", "nose displacement from carriage, pylon axes X")           \
  X(kNoseYP, "nose_y_p_ft", "ft", "nose displacement, pylon axes Y")                         \
  X(kNoseZP, "nose_z_p_ft", "ft", "nose displacement, pylon axes Z")                         \
  X(kTailXP, "tail_x_p_ft", "ft", "tail displacement from carriage, pylon axes X")           \
  X(kTailYP, "tail_y_p_ft", "ft", "tail displacement, pylon axes Y")                         \
  X(kTailZP, "tail_z_p_ft", "ft", "tail displacement, pylon axes Z")                         \
  X(kCLs, "CL_s", "1", "lift coefficient, stability axes")                                   \
  X(kCDs, "CD_s", "1", "drag coefficient, stability axes")                                   \
  X(kClS, "Cl_s", "1", "rolling moment, stability axes")                                     \
  X(kCnS, "Cn_s", "1", "yawing moment, stability axes")                                      \
  X(kCLw, "CL_w", "1", "lift coefficient, wind axes")                                        \
  X(kCDw, "CD_w", "1", "drag coefficient, wind axes")                                        \
  X(kCCw, "CC_w", "1", "cross-wind force coefficient, wind axes (+ right)")                  \
  X(kAlphaTotal, "alpha_total_deg", "deg", "total angle of attack (aeroballistic)")          \
  X(kPhiAero, "phi_aero_deg", "deg", "aerodynamic roll angle (aeroballistic)")               \
  X(kCNab, "CN_ab", "1", "normal force in the total-angle plane (aeroballistic)")            \
  X(kCYab, "CY_ab", "1", "side force normal to that plane (aeroballistic)")                  \
  X(kCmAb, "Cm_ab", "1", "pitching moment in the total-angle plane (aeroballistic)")         \
  X(kCnAb, "Cn_ab", "1", "yawing moment, aeroballistic axes")                                \
  X(kFE1, "fe1_lb", "lb", "forward ejector force F_E1")                                      \
  X(kFE2, "fe2_lb", "lb", "aft ejector force F_E2")                                          \
  X(kStroke1, "stroke1_ft", "ft", "forward ejector stroke Z_1E")                             \
  X(kStroke2, "stroke2_ft", "ft", "aft ejector stroke Z_2E")                                 \
  X(kFT, "thrust_lb", "lb", "thrust force F_T,X")                                            \
  X(kLanyard, "lanyard_ft", "ft", "lanyard attachment distance Z_L,C")                       \
  X(kMotion, "motion", "1", "restraint in force (MOTION of App. I; 0 free)")                 \
  X(kRX, "R_x_lb", "lb", "restraint force R_X, body axes")                                  \
  X(kRY, "R_y_lb", "lb", "restraint force R_Y, body axes")                                  \
  X(kRZ, "R_z_lb", "lb", "restraint force R_Z, body axes")                                  \
  X(kRl, "R_l_ftlb", "ft-lb", "restraint moment R_l, body axes")                            \
  X(kRm, "R_m_ftlb", "ft-lb", "restraint moment R_m, body axes")                            \
  X(kRn, "R_n_ftlb", "ft-lb", "restraint moment R_n, body axes")                            \
  X(kRPX, "R_px_lb", "lb", "restraint force R_P,X, pylon axes")                             \
  X(kRPY, "R_py_lb", "lb", "restraint force R_P,Y, pylon axes")                             \
  X(kRPZ, "R_pz_lb", "lb", "restraint force R_P,Z, pylon axes")                             \
  X(kRPl, "R_pl_ftlb", "ft-lb", "restraint moment R_P,l, pylon axes")                       \
  X(kRPm, "R_pm_ftlb", "ft-lb", "restraint moment R_P,m, pylon axes")                       \
  X(kRPn, "R_pn_ftlb", "ft-lb", "restraint moment R_P,n, pylon axes")                       \
  X(kHookXP, "hook_x_p_ft", "ft", "hook (rotation center) displacement, pylon X (X_P,CK)")  \
  X(kHookYP, "hook_y_p_ft", "ft", "hook displacement, pylon Y")                             \
  X(kHookZP, "hook_z_p_ft", "ft", "hook displacement, pylon Z")                             \
  X(kUHook, "u_hook_fps", "ft/s", "hook velocity u_B (P19)")                                \
  X(kVHook, "v_hook_fps", "ft/s", "hook velocity v_B (P20)")                                \
  X(kWHook, "w_hook_fps", "ft/s", "hook velocity w_B (P21)")                                \
  X(kPitchTravel, "pitch_travel_deg", "deg", "pitch relative to the pylon, Delta theta_CK")  \
  X(kThetaAircraft, "theta_aircraft_deg", "deg", "flight-axis rotation theta_p (pull-up)")

enum class Column : int {
#define STORESEP_COLUMN_ENUM(id, name, unit, desc) id,
  STORESEP_TRAJECTORY_COLUMNS(STORESEP_COLUMN_ENUM)
#undef STORESEP_COLUMN_ENUM
      kCount
};

inline constexpr std::size_t kNumColumns = static_cast<std::size_t>(Column::kCount);
/// Number of leading columns that the CSV export always writes first (DESIGN.md section 5).
inline constexpr std::size_t kNumRequiredCsvColumns = static_cast<std::size_t>(Column::kCn) + 1;

struct ColumnInfo {
  std::string_view name;
  std::string_view unit;
  std::string_view description;
};

inline constexpr std::array<ColumnInfo, kNumColumns> kColumns = {{
#define STORESEP_COLUMN_INFO(id, name, unit, desc) {name, unit, desc},
    STORESEP_TRAJECTORY_COLUMNS(STORESEP_COLUMN_INFO)
#undef STORESEP_COLUMN_INFO
}};

struct TrajectoryPoint {
  std::array<double, kNumColumns> values{};
  /// Per-point source label ("model", "rig", "extension", ...). Points at a
  /// string owned by the run (no allocation per point).
  std::string_view source = "model";

  double& operator[](Column c) { return values[static_cast<std::size_t>(c)]; }
  double operator[](Column c) const { return values[static_cast<std::size_t>(c)]; }
};

}  // namespace storesep::core
