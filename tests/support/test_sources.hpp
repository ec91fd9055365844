#pragma once
// Aero sources used only by tests.
#include <cmath>
#include <string>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/frames.hpp"

namespace storesep::testing {

/// Returns zero coefficients everywhere: free flight under gravity, ejectors, thrust.
class ZeroAero final : public core::AeroSource {
 public:
  core::AeroSample Evaluate(const core::AeroQuery&) const override { return {}; }
  std::string Describe() const override { return "zero aerodynamics"; }
};

/// Prescribes the pitching moment from the state so that the exact pitch motion
/// is known: M_Y = I_YY k (theta - theta_ref), with theta the Euler pitch
/// relative to the pylon axes, so theta'' = k (theta - theta_ref). The
/// coefficient divides by the q_A the core passes, making the moment exact
/// whatever the dynamic pressure does.
class PrescribedPitchAero final : public core::AeroSource {
 public:
  PrescribedPitchAero(double iyy_slugft2, double area_ft2, double l1_ft, double k_per_s2,
                      double theta_ref_rad)
      : iyy_(iyy_slugft2), area_(area_ft2), l1_(l1_ft), k_(k_per_s2), ref_(theta_ref_rad) {}
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    const double theta = core::EulerFromMatrix(q.R_BP).theta;
    core::AeroSample s;
    s.coefficients.Cm = iyy_ * k_ * (theta - ref_) / (q.q_psf * area_ * l1_);
    return s;
  }
  std::string Describe() const override { return "prescribed pitching moment (test)"; }

 private:
  double iyy_, area_, l1_, k_, ref_;
};

}  // namespace storesep::testing
