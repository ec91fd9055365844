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

}  // namespace storesep::testing
