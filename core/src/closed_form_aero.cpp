#include "storesep/core/closed_form_aero.hpp"

#include <fmt/core.h>

#include "storesep/core/units.hpp"

namespace storesep::core {

ClosedFormAero::ClosedFormAero(const ClosedFormAeroConfig& config)
    : c_(config),
      dalpha_rad_(DegToRad(config.dalpha_carriage_deg)),
      dbeta_rad_(DegToRad(config.dbeta_carriage_deg)) {}

AeroSample ClosedFormAero::Evaluate(const AeroQuery& q) const {
  const double z = q.p_cg_P_ft.z() / c_.decay_length_ft;
  const double g = 1.0 / (1.0 + z * z);
  const double alpha = q.alpha_rad + dalpha_rad_ * g;
  const double beta = q.beta_rad + dbeta_rad_ * g;
  AeroSample s;
  s.coefficients.CN = c_.normal0 + c_.normal_alpha_per_rad * alpha;
  s.coefficients.Cm = c_.pitch0 + c_.pitch_alpha_per_rad * alpha + c_.dpitch_carriage * g;
  s.coefficients.CY = c_.side0 + c_.side_beta_per_rad * beta;
  s.coefficients.Cn = c_.yaw0 + c_.yaw_beta_per_rad * beta + c_.dyaw_carriage * g;
  s.coefficients.Cl = c_.roll0 + c_.roll_beta_per_rad * q.beta_rad;
  s.coefficients.CA = c_.axial0;
  return s;
}

std::string ClosedFormAero::Describe() const {
  return fmt::format(
      "closed-form aerodynamics: CN_alpha {:g}, Cm_alpha {:g}, CY_beta {:g}, Cn_beta {:g} per rad, "
      "CA {:g}; flow-field increments dalpha {:g} deg, dCm {:g} at carriage, decay length {:g} ft",
      c_.normal_alpha_per_rad, c_.pitch_alpha_per_rad, c_.side_beta_per_rad, c_.yaw_beta_per_rad,
      c_.axial0, c_.dalpha_carriage_deg, c_.dpitch_carriage, c_.decay_length_ft);
}

}  // namespace storesep::core
