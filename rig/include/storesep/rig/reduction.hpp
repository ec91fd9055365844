#pragma once
// Input processing (Vol. II Section 3.3, App. B): gross balance loads to net
// aerodynamic loads and coefficients about the store cg, the static weight
// tares, and the inverse (coefficients plus weight to gross loads) that the
// virtual tunnel uses to make a balance reading. Model scale: lb, in.-lb, in.
#include <optional>
#include <string>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/types.hpp"

namespace storesep::rig {

class BalanceReduction {
 public:
  /// Staging (App. A): A_m = A lambda^2 k^2 (ft^2), l_i,m = l_i 12 lambda k
  /// (in.), X_m = X_cg 12 lambda k, X_m,t = X_BF + X_m,ec - X_m,
  /// X_n,t = X_BF + X_n,ec - X_m (moments are transferred to the cg: the
  /// core applies Delta X_m,cg itself, docs/equations.md decision 5).
  explicit BalanceReduction(const RigSetup& setup);

  /// App. B static tares at model attitude R_BR (rig axes are level, so the
  /// weight is along +Z_R): (AAA, BBB, CCC) = R_BR (0, 0, 1), minus (0, 0, 1)
  /// in CCC when the balance was zeroed with the model on (weight_zeroed);
  ///   F_N,st = -CCC W_N, F_Y,st = BBB W_Y, F_A,st = -AAA W_A,
  ///   M_l,st = CCC ybar W_N - BBB zbar W_Y, M_m,st = AAA zbar W_A - CCC xbar_m W_N,
  ///   M_n,st = BBB xbar_n W_Y - AAA ybar W_A.
  Loads6 StaticTares(const core::Mat3& R_BR) const;

  /// App. B net loads: gross minus tares, moments transferred from the
  /// balance electrical centre to the cg:
  ///   M_l = M_l,g - M_l,st + Y_m F_N + Z_m F_Y
  ///   M_m = M_m,g - M_m,st - X_m,t F_N + Z_m F_A,t
  ///   M_n = M_n,g - M_n,st - X_n,t F_Y - Y_m F_A,t
  Loads6 NetLoads(const Loads6& gross, const core::Mat3& R_BR) const;

  /// Coefficients about the cg, body axes: C_N = F_N / (q A_m), ...,
  /// C_l = M_l / (q A_m l_3,m), C_m = M_m / (q A_m l_1,m), C_n = M_n / (q A_m l_2,m).
  core::Coefficients Coefficients(const Loads6& gross, const core::Mat3& R_BR, double q_psf) const;

  /// The inverse: the gross loads a balance reads for aerodynamic
  /// coefficients C (about the cg) at attitude R_BR and dynamic pressure q.
  Loads6 GrossLoads(const core::Coefficients& C, const core::Mat3& R_BR, double q_psf) const;

  /// The first balance static limit the loads exceed, as "F_N 12.30 lb beyond
  /// the static limit 10.00 lb", or nothing.
  std::optional<std::string> StaticLimitExceeded(const Loads6& gross) const;

  double area_m_ft2() const { return area_m_; }
  double l1_m_in() const { return l1_m_; }
  double l2_m_in() const { return l2_m_; }
  double l3_m_in() const { return l3_m_; }
  double x_m_t_in() const { return x_mt_; }
  double x_n_t_in() const { return x_nt_; }

 private:
  ModelConfig model_;
  Loads6 static_limit_;
  double area_m_, l1_m_, l2_m_, l3_m_;
  double x_mt_, x_nt_, y_m_, z_m_;
};

}  // namespace storesep::rig
