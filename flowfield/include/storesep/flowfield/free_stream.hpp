#pragma once
// Free-stream (isolated store) aerodynamics: the part of the total coefficients
// that depends only on the store's attitude to the relative wind and on Mach
// (Vol. I Section 3.4). Tables are built from free-air grid sets; a closed-form
// model of the sample finned store lives in analytic.hpp.
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "storesep/core/coefficients.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/interpolation.hpp"

namespace storesep::flowfield {

struct FreeStreamSample {
  core::Coefficients coefficients;  ///< body axes, Vol. II signs
  bool extrapolated = false;        ///< outside the data the model was built from
};

class FreeStreamModel {
 public:
  virtual ~FreeStreamModel() = default;
  /// Coefficients of the isolated store at angle of attack alpha_s and
  /// sideslip beta_s (rad, App. C definitions) and Mach. Must not allocate.
  virtual FreeStreamSample Evaluate(double alpha_rad, double beta_rad, double mach) const = 0;
  virtual std::string Describe() const = 0;
};

// ---------------------------------------------------------------------------
// Aeroballistic (total-angle) axes, as in core's record columns
// alpha_total_deg, phi_aero_deg, CN_ab, ...: rotate the body axes about X_B by
// the aerodynamic roll angle phi_a so that the crossflow lies in the X-Z plane.

struct AeroballisticAngles {
  double alpha_total_rad = 0.0;  ///< alpha_t = acos(cos alpha cos beta), in [0, pi]
  double phi_aero_rad = 0.0;     ///< phi_a = atan2(sin beta, sin alpha cos beta), in (-pi, pi]
};
AeroballisticAngles ToAeroballistic(double alpha_rad, double beta_rad);
/// (alpha_s, beta_s) of a total angle and roll angle (the inverse of ToAeroballistic).
void FromAeroballistic(double alpha_total_rad, double phi_aero_rad, double* alpha_rad,
                       double* beta_rad);

/// Body-axis coefficients to aeroballistic ones (CN', CY', CA, Cl, Cm', Cn' in
/// the Coefficients slots CN, CY, CA, Cl, Cm, Cn):
///   CN' = CN cos phi - CY sin phi,  CY' = CY cos phi + CN sin phi,
///   Cm' = Cm cos phi - r Cn sin phi, Cn' = Cm sin phi / r + Cn cos phi,  r = l2 / l1.
core::Coefficients BodyToAeroballistic(const core::Coefficients& body, double phi_aero_rad,
                                       double l2_over_l1 = 1.0);
core::Coefficients AeroballisticToBody(const core::Coefficients& ab, double phi_aero_rad,
                                       double l2_over_l1 = 1.0);

// ---------------------------------------------------------------------------
// Tables.

enum class FreeStreamAxes {
  /// Coefficients against alpha_s, beta_s (deg) and Mach, body axes.
  kAlphaBeta,
  /// Cruciform store: aeroballistic coefficients against the total angle of
  /// attack alpha_t (deg, from 0) and the aerodynamic roll angle phi_a over
  /// [0, 45] deg and Mach, with the cruciform symmetry used explicitly:
  /// period 90 deg in phi_a and mirror planes at phi_a = 0 and 45 deg (CY',
  /// Cl, Cn' odd, the rest even), and the continuation through alpha_t = 0
  /// (CN', CY', Cm', Cn' odd in alpha_t, CA and Cl even). Odd components are
  /// set to 0 on the planes where symmetry requires it, and at alpha_t = 0
  /// every coefficient but CA is 0 (a symmetric, uncanted store).
  kCruciform,
};

/// Which beta-parity the smoothing surface of a coefficient may have (a
/// symmetric store: CN, CA, Cm even in beta; CY, Cl, Cn odd).
enum class FreeStreamSymmetry {
  /// Candidates with and without the coefficient's physical parity; leave-one-
  /// out chooses (the parity is kept only where the data show it).
  kDetect,
  /// Only the physical parity (the store is known to be symmetric).
  kImpose,
  /// No parity: the full tensor surface.
  kNone,
};

struct FreeStreamTableOptions {
  FreeStreamAxes axes = FreeStreamAxes::kAlphaBeta;
  /// Smoothing of the node values before tabulating (kAlphaBeta only): per
  /// coefficient and per Mach, the readings are replaced by the linear least-
  /// squares fit of the tensor Legendre surface
  ///   sum_{i <= n_a, j in J} c_ij P_i(a') P_j(b'),  a' = alpha mapped onto
  ///   [-1, 1], b' = beta / max|beta|,
  /// with J = {0..n_b} or, for a parity, its even or odd members, and per
  /// axis a ridge penalty lambda n_axis sum_k (k (k + 1))^2 c_k^2 (lambda in
  /// {0, 1e-6, ..., 1}); n_a, n_b (each <= smoothing_max_degree and < the
  /// axis's node count), the parity and the two lambdas are chosen by minimum
  /// leave-one-out error, computed in closed
  /// form from the hat-matrix diagonal (PRESS = sum (r_i / (1 - h_ii))^2;
  /// candidates with some h_ii = 1, i.e. interpolating, are excluded). The
  /// Hermite table is then built on the smoothed node values (same cost, C1).
  /// Off: the table interpolates the readings (the results before smoothing
  /// existed, bit for bit).
  bool smoothing = false;
  /// Largest polynomial degree per axis of the smoothing surface.
  int smoothing_max_degree = 8;
  FreeStreamSymmetry smoothing_symmetry = FreeStreamSymmetry::kDetect;
  /// If the table has one Mach number: a query farther than this from it is
  /// flagged extrapolated (the table is held). Multiple Mach numbers are
  /// interpolated and held (flagged) outside their range.
  double mach_tolerance = 0.005;
  /// An axis with a single node (e.g. beta = 0 only): queries farther than this
  /// (deg) from it are flagged extrapolated.
  double unswept_angle_tolerance_deg = 0.01;
  /// l2 / l1, used by the cruciform rotation of the moments (1 for the sample store).
  double l2_over_l1 = 1.0;
  double node_tolerance = kDefaultNodeTolerance;
};

/// What the smoothing chose and estimated (FreeStreamTableOptions::smoothing).
struct FreeStreamSmoothing {
  bool done = false;  ///< the node values were smoothed
  /// Per coefficient (CN, CY, CA, Cl, Cm, Cn): the scatter of the readings,
  /// sqrt(sum RSS / sum (n - p)) pooled over the Mach numbers (residual RMS
  /// with the degrees-of-freedom correction; n readings, p parameters per
  /// Mach). The free-air data's measurement noise.
  std::array<double, 6> noise_sigma{};
  /// Per coefficient: the RMS standard error of the smoothed node values,
  /// noise_sigma sqrt(sum p / sum n) (the mean hat-matrix diagonal): the
  /// uncertainty of the smoothed free stream itself, if the surface is right.
  std::array<double, 6> value_sigma{};
  /// Per Mach node and coefficient: the chosen degrees, parity (0 none,
  /// +1 even, -1 odd in beta) and the leave-one-out RMS.
  struct Choice {
    int alpha_degree = 0, beta_degree = 0, parity = 0;
    double loo_rms = 0.0;
    double alpha_ridge = 0.0, beta_ridge = 0.0;  ///< the ridge weights lambda (0: none)
    double dof = 0.0;                            ///< tr H, the effective parameter count
  };
  std::vector<std::array<Choice, 6>> choices;
  /// One line per coefficient: degrees, parity, noise and value sigma.
  std::string Report() const;
};

/// Interpolated free-stream coefficients (interpolation.hpp: C1, third order),
/// held at the table's boundary and flagged extrapolated outside it.
class FreeStreamTable final : public FreeStreamModel {
 public:
  /// From a free-air grid set (metadata.free_air must be true, content
  /// coefficients). kAlphaBeta: the points must be a structured product grid
  /// in (alpha_deg, beta_deg, mach). kCruciform: the points with alpha_t > 0
  /// must be a product grid in (alpha_t, phi_a, mach) with phi_a nodes in
  /// [0, 45] deg including both ends; points at alpha_t = 0 (any roll) are
  /// averaged. Throws GridError (path `name`, row, column) otherwise.
  static FreeStreamTable FromFreeAir(const GridSet& free_air,
                                     const FreeStreamTableOptions& options = {},
                                     const std::string& name = "free-air set");

  /// Samples `model` on the product of the given nodes (deg; for kCruciform
  /// the first two are alpha_t from 0 and phi_a over [0, 45]). For tests and
  /// for tables made from closed forms.
  static FreeStreamTable Sample(const FreeStreamModel& model, std::vector<double> first_deg,
                                std::vector<double> second_deg, std::vector<double> mach,
                                const FreeStreamTableOptions& options = {});

  FreeStreamSample Evaluate(double alpha_rad, double beta_rad, double mach) const override;
  std::string Describe() const override;

  const FreeStreamTableOptions& options() const { return options_; }
  /// What the smoothing did (done = false when options().smoothing is off).
  const FreeStreamSmoothing& smoothing() const { return smoothing_; }
  /// Node values of the three axes as given (without the cruciform ghost nodes).
  const std::vector<double>& first_nodes_deg() const { return nodes_[0]; }
  const std::vector<double>& second_nodes_deg() const { return nodes_[1]; }
  const std::vector<double>& mach_nodes() const { return nodes_[2]; }

 private:
  FreeStreamTable() = default;
  /// values[i][j][k] over nodes_[0] x nodes_[1] x nodes_[2] (body axes for
  /// kAlphaBeta, aeroballistic for kCruciform).
  void Build(std::vector<TensorTable::Values> values);

  /// Replaces the kAlphaBeta node values by their smoothed ones (options_).
  void Smooth(std::vector<TensorTable::Values>* values);

  FreeStreamTableOptions options_;
  FreeStreamSmoothing smoothing_;
  std::array<std::vector<double>, 3> nodes_;
  /// Which of the three axes are in the table (more than one node, or always
  /// for the cruciform angles).
  std::array<bool, 3> in_table_{};
  TensorTable table_;
  std::string source_;
};

}  // namespace storesep::flowfield
