#pragma once
// Rig setups built in code for the rig tests (independent of the TOML reader),
// after data/rig/vt_finned_store.toml: the 2000-lb finned store at 1/20 scale
// on a 0.40-in. balance.
#include <cmath>
#include <string>

#include "storesep/rig/setup.hpp"

namespace storesep::testing {

/// The sample installation: straight sting on the 0-in. roll mechanism.
inline rig::RigSetup SampleSetup() {
  rig::RigSetup s;
  s.title = "test installation";
  s.store = {2.182, 1.667, 1.667, 1.667, 4.65, 10.0, 1.667};
  s.model.scale = 0.05;
  s.model.x_bf_in = 3.2;
  s.model.weight_lb = 0.45;
  s.model.weight_normal_lb = s.model.weight_side_lb = s.model.weight_axial_lb = 0.45;
  s.model.xbar_m_in = s.model.xbar_n_in = 0.35;
  s.balance.x_m_ec_in = 0.0;
  s.balance.x_n_ec_in = 0.0;
  s.sting.roll_mechanism_offset_in = 0.0;
  s.sting.roll_face_in = 4.0;
  s.sting.knuckle_in = 12.0;
  s.sting.bend_to_balance_face_in = 6.0;
  s.sting.radius_in = 0.2;
  s.touch.rig = {-8.0, 2.0, -6.0, 0.0, 0.0, 0.0};
  return s;
}

/// A deflecting sting: constants typical of a 0.40-in. balance on a long sting.
inline rig::DeflectionConstants SampleDeflection() {
  rig::DeflectionConstants k;
  k.k_alpha_N_deg_per_lb = 0.05;
  k.k_alpha_m_deg_per_inlb = 0.01;
  k.k_psi_Y_deg_per_lb = 0.05;
  k.k_psi_n_deg_per_inlb = 0.01;
  k.k_phi_l_deg_per_inlb = 0.02;
  k.k_Y_Y_in_per_lb = 0.004;
  k.k_Y_n_in_per_inlb = 0.001;
  k.k_Z_N_in_per_lb = 0.004;
  k.k_Z_m_in_per_inlb = 0.001;
  return k;
}

}  // namespace storesep::testing
