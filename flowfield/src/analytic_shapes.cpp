// The issue-15 analytic fields (analytic.hpp; docs/flowfield.md, "Shape
// `vortex`" and after): shapes that the fitted model family cannot represent
// exactly.
#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "analytic_internal.hpp"
#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"

namespace storesep::flowfield {

using core::DegToRad;
using core::Mat3;
using core::Vec3;
using internal::Decay;
using internal::DecaySlope;
using internal::Lateral;
using internal::NearDecay;

// ---------------------------------------------------------------------------
// vortex

VortexField::VortexField(std::string name, const VortexParams& params)
    : AnalyticField(std::move(name), params.slopes),
      p_(params),
      r0_squared_(params.vortex_y_ft * params.vortex_y_ft +
                  params.vortex_z_ft * params.vortex_z_ft) {}

FieldIncrements VortexField::Increments(const Vec3& p) const {
  const double ry = p.y() - p_.vortex_y_ft, rz = p.z() - p_.vortex_z_ft;
  const double r2 = ry * ry + rz * rz;
  const double rc2 = p_.core_radius_ft * p_.core_radius_ft;
  const double s = r2 / rc2;
  // (1 - exp(-s)) / s, written with expm1 so that it tends to 1 on the axis.
  const double core = s > 1e-12 ? -std::expm1(-s) / s : 1.0 - 0.5 * s;
  const double K = p_.circulation_ft / (2.0 * std::numbers::pi * rc2) * core;
  const double H = (r0_squared_ + rc2) / (r2 + rc2);
  FieldIncrements f;
  f.dalpha_P_rad = -K * ry;  // -v_z, v = K (-r_z, r_y)
  f.dbeta_P_rad = K * rz;    // -v_y
  f.dmoment_P = H * Vec3(p_.droll_vortex, p_.dpitch_vortex, p_.dyaw_vortex);
  return f;
}

std::string VortexField::Describe() const {
  return fmt::format(
      "analytic trailing-vortex field '{}': circulation/U {:g} ft at y {:g}, z {:g} ft, "
      "Lamb-Oseen core {:g} ft (synthetic)",
      name(), p_.circulation_ft, p_.vortex_y_ft, p_.vortex_z_ft, p_.core_radius_ft);
}

// ---------------------------------------------------------------------------
// cruciform_roll

CruciformRollField::CruciformRollField(std::string name, const CruciformRollParams& params)
    : AnalyticField(std::move(name), params.slopes), p_(params) {}

FieldIncrements CruciformRollField::Increments(const Vec3& p) const {
  const double y = p.y(), z = p.z();
  const double Y = Lateral(y, p_.spanwise_length_ft);
  const double E = NearDecay(z, p_.moment_decay_ft);
  FieldIncrements f;
  f.dalpha_P_rad =
      DegToRad(p_.upwash_carriage_deg) * Decay(z, p_.wing_height_ft, p_.upwash_decay_ft) * Y;
  f.dbeta_P_rad =
      DegToRad(p_.sidewash_carriage_deg + p_.sidewash_gradient_deg * y / p_.spanwise_length_ft) *
      Decay(z, p_.wing_height_ft, p_.sidewash_decay_ft) * Y;
  f.dmoment_P = E * Y * Vec3(p_.droll_carriage, p_.dpitch_carriage, p_.dyaw_carriage);
  return f;
}

core::Coefficients CruciformRollField::RollTerms(const Vec3& p, double phi) const {
  const double y = p.y(), z = p.z();
  const double dalpha = Increments(p).dalpha_P_rad;
  // g = l_f d(dbeta_P)/dz.
  const double g =
      p_.fin_span_ft *
      DegToRad(p_.sidewash_carriage_deg + p_.sidewash_gradient_deg * y / p_.spanwise_length_ft) *
      DecaySlope(z, p_.wing_height_ft, p_.sidewash_decay_ft) * Lateral(y, p_.spanwise_length_ft);
  const double s4 = std::sin(4.0 * phi), c4 = std::cos(4.0 * phi);
  const double s2 = std::sin(2.0 * phi), s2sq = s2 * s2;
  core::Coefficients c;
  c.Cl = p_.roll_divergence * s4 * NearDecay(z, p_.roll_divergence_decay_ft) +
         p_.roll_gradient * c4 * g;
  c.CN = p_.normal_roll4 * s2sq * dalpha;
  c.Cm = p_.pitch_roll4 * s2sq * dalpha;
  c.CY = p_.side_roll4 * s4 * dalpha;
  c.Cn = p_.yaw_roll4 * s4 * dalpha;
  return c;
}

core::Coefficients CruciformRollField::Interference(const Vec3& p, const Mat3& R_BP) const {
  return AnalyticField::Interference(p, R_BP) + RollTerms(p, core::EulerFromMatrix(R_BP).phi);
}

std::string CruciformRollField::Describe() const {
  return fmt::format(
      "analytic cruciform roll-coupled field '{}': upwash {:g} deg at carriage, roll "
      "divergence C_l4 {:g}, fin-gradient C_lg {:g}, 4-phi couplings {:g}/{:g}/{:g}/{:g} "
      "(synthetic)",
      name(), p_.upwash_carriage_deg, p_.roll_divergence, p_.roll_gradient, p_.normal_roll4,
      p_.pitch_roll4, p_.side_roll4, p_.yaw_roll4);
}

// ---------------------------------------------------------------------------
// shock_line

ShockLineField::ShockLineField(std::string name, const ShockLineParams& params)
    : AnalyticField(std::move(name), params.slopes),
      p_(params),
      sin_mu_(std::sin(DegToRad(params.shock_angle_deg))),
      cos_mu_(std::cos(DegToRad(params.shock_angle_deg))) {}

FieldIncrements ShockLineField::Increments(const Vec3& p) const {
  const double x = p.x(), y = p.y(), z = p.z();
  const double d = (x - p_.shock_x_ft) * sin_mu_ + (z - p_.shock_z_ft) * cos_mu_;
  const double S = 0.5 * (1.0 - std::tanh(d / p_.shock_width_ft)) * Lateral(y, p_.shock_span_ft);
  FieldIncrements f;
  f.dalpha_P_rad =
      DegToRad(p_.upwash_carriage_deg) * Decay(z, p_.wing_height_ft, p_.upwash_decay_ft) +
      DegToRad(p_.shock_dalpha_deg) * S;
  f.dmoment_P =
      Vec3(0.0, p_.dpitch_carriage * NearDecay(z, p_.dpitch_decay_ft) + p_.shock_dpitch * S, 0.0);
  f.daxial = p_.shock_daxial * S;
  return f;
}

std::string ShockLineField::Describe() const {
  return fmt::format(
      "analytic shock-line field '{}': front through x {:g}, z {:g} ft inclined {:g} deg (width "
      "{:g} ft), steps {:g} deg, dCm {:g} (synthetic)",
      name(), p_.shock_x_ft, p_.shock_z_ft, p_.shock_angle_deg, p_.shock_width_ft,
      p_.shock_dalpha_deg, p_.shock_dpitch);
}

// ---------------------------------------------------------------------------
// wake_deficit

WakeDeficitField::WakeDeficitField(std::string name, const WakeDeficitParams& params)
    : AnalyticField(std::move(name), params.slopes), p_(params) {}

namespace {
/// G = exp(-((y - y_w)^2 + (z - z_w)^2) / b^2).
double WakeShape(const Vec3& p, const WakeDeficitParams& w) {
  const double dy = p.y() - w.wake_y_ft, dz = p.z() - w.wake_z_ft;
  return std::exp(-(dy * dy + dz * dz) / (w.wake_radius_ft * w.wake_radius_ft));
}
}  // namespace

double WakeDeficitField::Deficit(const Vec3& p) const { return p_.wake_deficit * WakeShape(p, p_); }

FieldIncrements WakeDeficitField::Increments(const Vec3& p) const {
  const double z = p.z();
  const double G = WakeShape(p, p_);
  FieldIncrements f;
  f.dalpha_P_rad = DegToRad(p_.upwash_carriage_deg) *
                   Decay(z, p_.wing_height_ft, p_.upwash_decay_ft) *
                   (1.0 - z / p_.upwash_reversal_ft);
  f.dbeta_P_rad = DegToRad(p_.wake_sidewash_deg) * ((p.y() - p_.wake_y_ft) / p_.wake_radius_ft) * G;
  f.dmoment_P = Vec3(0.0, p_.dpitch_carriage * NearDecay(z, p_.dpitch_decay_ft), 0.0);
  f.daxial = -p_.wake_deficit * G * p_.wake_axial;
  return f;
}

core::Coefficients WakeDeficitField::Interference(const Vec3& p, const Mat3& R_BP) const {
  core::Coefficients c = AnalyticField::Interference(p, R_BP);
  const double delta = Deficit(p);
  const Vec3 nu = R_BP.col(0);  // X_P in body axes: the store's attitude to the pylon axes
  const FieldSlopes& k = slopes();
  c.CN -= delta * k.normal_alpha_per_rad * nu.z();
  c.Cm -= delta * k.pitch_alpha_per_rad * nu.z();
  c.CY -= delta * k.side_beta_per_rad * nu.y();
  c.Cn -= delta * k.yaw_beta_per_rad * nu.y();
  return c;
}

std::string WakeDeficitField::Describe() const {
  return fmt::format(
      "analytic wake-deficit field '{}': wake at y {:g}, z {:g} ft, radius {:g} ft, deficit {:g}; "
      "upwash {:g} deg reversing at z {:g} ft (synthetic)",
      name(), p_.wake_y_ft, p_.wake_z_ft, p_.wake_radius_ft, p_.wake_deficit,
      p_.upwash_carriage_deg, p_.upwash_reversal_ft);
}

}  // namespace storesep::flowfield
