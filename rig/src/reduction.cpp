#include "storesep/rig/reduction.hpp"

#include <fmt/format.h>

#include <cmath>

#include "number_format.hpp"

namespace storesep::rig {

BalanceReduction::BalanceReduction(const RigSetup& s)
    : model_(s.model), static_limit_(s.balance.static_limit) {
  const double lk = s.model.scale * s.model.scale_change;
  area_m_ = s.store.ref_area_ft2 * lk * lk;  // A_m = A (lambda^2) (k_lambda)^2
  l1_m_ = s.store.l1_ft * 12.0 * lk;
  l2_m_ = s.store.l2_ft * 12.0 * lk;
  l3_m_ = s.store.l3_ft * 12.0 * lk;  // l_3,m (App. A writes l_3,m = l_2,m; we keep l_3)
  const double x_m = s.store.x_cg_ft * 12.0 * lk;
  x_mt_ = s.model.x_bf_in + s.balance.x_m_ec_in - x_m;
  x_nt_ = s.model.x_bf_in + s.balance.x_n_ec_in - x_m;
  y_m_ = s.model.y_m_in;
  z_m_ = s.model.z_m_in;
}

Loads6 BalanceReduction::StaticTares(const core::Mat3& R_BR) const {
  const core::Vec3 g = R_BR * core::Vec3::UnitZ();  // (AAA, BBB, CCC)
  const double AAA = g.x(), BBB = g.y();
  const double CCC = model_.weight_zeroed ? g.z() - 1.0 : g.z();
  const ModelConfig& m = model_;
  Loads6 t;
  t.FN_lb = -CCC * m.weight_normal_lb;
  t.FY_lb = BBB * m.weight_side_lb;
  t.FA_lb = -AAA * m.weight_axial_lb;
  t.Ml_inlb = CCC * m.ybar_in * m.weight_normal_lb - BBB * m.zbar_in * m.weight_side_lb;
  t.Mm_inlb = AAA * m.zbar_in * m.weight_axial_lb - CCC * m.xbar_m_in * m.weight_normal_lb;
  t.Mn_inlb = BBB * m.xbar_n_in * m.weight_side_lb - AAA * m.ybar_in * m.weight_axial_lb;
  return t;
}

Loads6 BalanceReduction::NetLoads(const Loads6& gross, const core::Mat3& R_BR) const {
  const Loads6 st = StaticTares(R_BR);
  Loads6 n;
  n.FN_lb = gross.FN_lb - st.FN_lb;
  n.FY_lb = gross.FY_lb - st.FY_lb;
  n.FA_lb = gross.FA_lb - st.FA_lb;  // F_A,t
  n.Ml_inlb = gross.Ml_inlb - st.Ml_inlb + y_m_ * n.FN_lb + z_m_ * n.FY_lb;
  n.Mm_inlb = gross.Mm_inlb - st.Mm_inlb - x_mt_ * n.FN_lb + z_m_ * n.FA_lb;
  n.Mn_inlb = gross.Mn_inlb - st.Mn_inlb - x_nt_ * n.FY_lb - y_m_ * n.FA_lb;
  return n;
}

core::Coefficients BalanceReduction::Coefficients(const Loads6& gross, const core::Mat3& R_BR,
                                                  double q_psf) const {
  const Loads6 n = NetLoads(gross, R_BR);
  const double qa = q_psf * area_m_;
  core::Coefficients c;
  c.CN = n.FN_lb / qa;
  c.CY = n.FY_lb / qa;
  c.CA = n.FA_lb / qa;
  c.Cl = n.Ml_inlb / (qa * l3_m_);
  c.Cm = n.Mm_inlb / (qa * l1_m_);
  c.Cn = n.Mn_inlb / (qa * l2_m_);
  return c;
}

Loads6 BalanceReduction::GrossLoads(const core::Coefficients& C, const core::Mat3& R_BR,
                                    double q_psf) const {
  const double qa = q_psf * area_m_;
  Loads6 n;  // net, moments about the cg
  n.FN_lb = C.CN * qa;
  n.FY_lb = C.CY * qa;
  n.FA_lb = C.CA * qa;
  n.Ml_inlb = C.Cl * qa * l3_m_;
  n.Mm_inlb = C.Cm * qa * l1_m_;
  n.Mn_inlb = C.Cn * qa * l2_m_;
  const Loads6 st = StaticTares(R_BR);
  Loads6 g;
  g.FN_lb = n.FN_lb + st.FN_lb;
  g.FY_lb = n.FY_lb + st.FY_lb;
  g.FA_lb = n.FA_lb + st.FA_lb;
  // Undo the transfer to the cg: moments about the balance electrical centre.
  g.Ml_inlb = n.Ml_inlb + st.Ml_inlb - y_m_ * n.FN_lb - z_m_ * n.FY_lb;
  g.Mm_inlb = n.Mm_inlb + st.Mm_inlb + x_mt_ * n.FN_lb - z_m_ * n.FA_lb;
  g.Mn_inlb = n.Mn_inlb + st.Mn_inlb + x_nt_ * n.FY_lb + y_m_ * n.FA_lb;
  return g;
}

std::optional<std::string> BalanceReduction::StaticLimitExceeded(const Loads6& gross) const {
  static constexpr const char* kNames[] = {"F_N", "F_Y", "F_A", "M_l", "M_m", "M_n"};
  static constexpr const char* kUnits[] = {"lb", "lb", "lb", "in.-lb", "in.-lb", "in.-lb"};
  const auto g = gross.ToArray();
  const auto lim = static_limit_.ToArray();
  for (std::size_t i = 0; i < 6; ++i) {
    if (!(std::abs(g[i]) <= lim[i])) {
      return fmt::format("balance static limit: {} {} {} beyond the limit {} {}", kNames[i],
                         internal::Signed(g[i], 3), kUnits[i], internal::Unsigned(lim[i], 3),
                         kUnits[i]);
    }
  }
  return std::nullopt;
}

}  // namespace storesep::rig
