#pragma once
// Closed-form aero source for tests and examples: constant coefficients, linear
// derivatives in alpha and beta, plus the Vol. I flow-field increments (Eqs. 4-5):
//   C_N = C_N0 + C_N_alpha (alpha_s + Delta alpha_s)
//   C_m = C_m0 + C_m_alpha (alpha_s + Delta alpha_s) + Delta C_m
//   C_Y = C_Y0 + C_Y_beta (beta_s + Delta beta_s)
//   C_n = C_n0 + C_n_beta (beta_s + Delta beta_s) + Delta C_n
//   C_l = C_l0 + C_l_beta beta_s,   C_A = C_A0
// with each increment at carriage times g(Z_P) = 1 / (1 + (Z_P / L)^2), a
// smooth decay with the distance Z_P below carriage (pylon axes).
#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"

namespace storesep::core {

class ClosedFormAero final : public AeroSource {
 public:
  explicit ClosedFormAero(const ClosedFormAeroConfig& config);
  AeroSample Evaluate(const AeroQuery& query) const override;
  std::string Describe() const override;

 private:
  ClosedFormAeroConfig c_;
  double dalpha_rad_ = 0.0;
  double dbeta_rad_ = 0.0;
};

}  // namespace storesep::core
