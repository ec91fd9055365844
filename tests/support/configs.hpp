#pragma once
// Run configurations built in code for the verification tests, independent of
// the deck parser: the 2,000-lb store of Vol. II Figs. 16-19.
#include "storesep/core/config.hpp"

namespace storesep::testing {

inline core::RunConfig TwoThousandPoundStore() {
  core::RunConfig c;
  c.title = "verification store";
  c.store.weight_lb = 2000.0;
  c.store.ixx_slugft2 = 20.0;
  c.store.iyy_slugft2 = 360.0;
  c.store.izz_slugft2 = 360.0;
  c.store.x_cg_ft = 4.65;
  c.store.length_ft = 10.0;
  c.store.ref_area_ft2 = 2.182;
  c.store.l1_ft = c.store.l2_ft = c.store.l3_ft = 1.667;
  c.flight.mach = 0.95;
  c.flight.altitude_ft = 26000.0;
  c.integration.dt_s = 0.001;
  c.integration.kint = 1;
  c.termination.t_final_s = 1.0;
  return c;
}

/// The mirror image about the aircraft's plane of symmetry (X-Z): lateral
/// quantities change sign (Vol. II Section 3.8, mirror-image trajectories).
inline core::RunConfig Mirrored(core::RunConfig m) {
  m.flight.bank_deg *= -1.0;
  m.flight.aircraft_beta_deg *= -1.0;
  m.carriage.incidence_yaw_deg *= -1.0;
  m.carriage.incidence_roll_deg *= -1.0;
  m.store.ixy_slugft2 *= -1.0;
  m.store.iyz_slugft2 *= -1.0;
  m.initial.v_fps *= -1.0;
  m.initial.p_degps *= -1.0;
  m.initial.r_degps *= -1.0;
  m.initial.y_ft *= -1.0;
  m.initial.eta_deg *= -1.0;
  m.initial.omega_deg *= -1.0;
  m.ejector.omega_m_deg *= -1.0;
  m.staging.center_to_cg_ft[1] *= -1.0;
  m.lanyard.store_point_B_ft[1] *= -1.0;
  m.lanyard.aircraft_point_B_ft[1] *= -1.0;
  core::ClosedFormAeroConfig& a = m.aero.closed_form;
  a.side0 *= -1.0;
  a.yaw0 *= -1.0;
  a.roll0 *= -1.0;
  a.dbeta_carriage_deg *= -1.0;
  a.dyaw_carriage *= -1.0;
  return m;
}

}  // namespace storesep::testing
