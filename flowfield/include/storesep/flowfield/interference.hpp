#pragma once
// Interference aerodynamics (Vol. I Section 3.4, the interference coefficient
// method): the increment the aircraft's flow field adds to the free-stream
// coefficients, a function of the store's position and attitude relative to
// the aircraft. Reduction from grid data (grid minus free stream at the same
// store attitude) and the tabulated interference model.
#include <array>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "storesep/core/coefficients.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/interpolation.hpp"

namespace storesep::flowfield {

/// The store's pose relative to the aircraft, as the interference models take it.
struct StorePose {
  /// Store cg displacement from carriage in pylon axes (X_P, Y_P, Z_P), ft.
  core::Vec3 p_cg_P_ft = core::Vec3::Zero();
  /// Attitude relative to the pylon axes: v_B = R_BP v_P (BPYLON).
  core::Mat3 R_BP = core::Mat3::Identity();
  /// Euler yaw, pitch, roll of R_BP (EulerFromMatrix), rad: the grid's
  /// dpsi, dtheta, dphi.
  core::EulerAngles euler_rad;

  /// From a position and attitude matrix (computes the Euler angles).
  static StorePose FromMatrix(const core::Vec3& p_cg_P_ft, const core::Mat3& R_BP);
  /// From a grid point's columns (pylon axes assumed): angles in deg.
  static StorePose FromGrid(double x_ft, double y_ft, double z_ft, double dpsi_deg,
                            double dtheta_deg, double dphi_deg);
};

struct InterferenceSample {
  core::Coefficients coefficients;  ///< Delta C, body axes
  bool extrapolated = false;        ///< outside the data the model was built from
};

class InterferenceModel {
 public:
  virtual ~InterferenceModel() = default;
  /// Interference coefficients at `pose` and Mach. Must not allocate.
  virtual InterferenceSample Evaluate(const StorePose& pose, double mach) const = 0;
  virtual std::string Describe() const = 0;
};

// ---------------------------------------------------------------------------
// Reduction.

struct InterferenceReduction {
  GridSet interference;  ///< content = interference, same points and metadata otherwise
  /// Rows (1-based) whose (alpha, beta, Mach) lay outside the free-stream
  /// model's data (its value was held there); their interference is suspect.
  std::vector<std::size_t> extrapolated_rows;
};

/// Interference coefficients of a grid set: each point's coefficients minus
/// the free-stream coefficients at the same store alpha, beta and Mach (the
/// point's own columns), stored as a grid set of their own (content =
/// interference; description says what was subtracted). Throws
/// std::invalid_argument for a free-air set or one that is already interference.
InterferenceReduction ComputeInterference(const GridSet& grid, const FreeStreamModel& free_stream);

/// The same grid expressed in pylon axes, given the rotation R_PG from the
/// grid's axes (flight or aircraft) into pylon axes (all share the carriage
/// origin): p_P = R_PG p_G, R_BP = R_BG R_PG^T, angles re-extracted. A product
/// grid generally stops being one under a rotation.
GridSet ToPylonAxes(const GridSet& grid, const core::Mat3& R_PG);

// ---------------------------------------------------------------------------
// The tabulated interference model.

/// Behaviour outside the grid (docs/flowfield.md, "Outside the grid"). Axis
/// order is that of kPoseAxes: x, y, z (ft), dpsi, dtheta, dphi (deg).
struct TabulatedInterferenceOptions {
  /// Per swept axis: past the grid's last node the interference is the value
  /// at the nearest boundary point (each coordinate clamped into its range)
  /// times SmoothFade(d / fade_distance), d the distance beyond the boundary,
  /// so it reaches zero fade_distance beyond the grid. +inf: hold the boundary
  /// value for ever. Defaults: position fades to zero over 5 ft (3 store
  /// diameters), attitude is held.
  std::array<double, 6> fade_distance = {5.0, 5.0, 5.0, kHold, kHold, kHold};
  /// Per unswept axis (one node): a query farther than this from the node is
  /// flagged extrapolated (the interference is taken as independent of that
  /// coordinate, i.e. held). ft, ft, ft, deg, deg, deg.
  std::array<double, 6> unswept_tolerance = {0.05, 0.05, 0.05, 0.5, 0.5, 0.5};
  /// A query whose Mach differs from the grid's (metadata) by more than this is
  /// flagged extrapolated (the interference is held).
  double mach_tolerance = 0.005;
  double node_tolerance = kDefaultNodeTolerance;

  static constexpr double kHold = std::numeric_limits<double>::infinity();
};

/// C1 tensor-product interpolation (interpolation.hpp) of interference
/// coefficients over the swept pose axes of a structured pylon-axis grid.
class TabulatedInterference final : public InterferenceModel {
 public:
  /// From an interference set (content = interference) in pylon axes whose
  /// points are a structured product grid over the pose axes. Throws GridError
  /// (path `name`) otherwise.
  TabulatedInterference(const GridSet& interference,
                        const TabulatedInterferenceOptions& options = {},
                        const std::string& name = "interference set");

  /// A model on the product of the given nodes (ft, deg; a single node makes an
  /// axis unswept) with values from `interference(pose)`. For tests and for
  /// tables sampled from closed forms.
  template <typename Fn>
  static TabulatedInterference Sample(const std::array<std::vector<double>, 6>& nodes, double mach,
                                      Fn&& interference,
                                      const TabulatedInterferenceOptions& options = {});

  InterferenceSample Evaluate(const StorePose& pose, double mach) const override;
  std::string Describe() const override;

  /// Node values of the six pose axes (one value for an unswept axis).
  const std::array<std::vector<double>, 6>& nodes() const { return nodes_; }
  const TabulatedInterferenceOptions& options() const { return options_; }
  double mach() const { return mach_; }

 private:
  TabulatedInterference() = default;
  void Build(std::vector<TensorTable::Values> values);

  TabulatedInterferenceOptions options_;
  std::array<std::vector<double>, 6> nodes_;
  std::array<bool, 6> swept_{};
  TensorTable table_;
  double mach_ = 0.0;
  std::string source_;
};

template <typename Fn>
TabulatedInterference TabulatedInterference::Sample(const std::array<std::vector<double>, 6>& nodes,
                                                    double mach, Fn&& interference,
                                                    const TabulatedInterferenceOptions& options) {
  TabulatedInterference t;
  t.options_ = options;
  t.nodes_ = nodes;
  t.mach_ = mach;
  t.source_ = "sampled from a function";
  std::size_t total = 1;
  for (const auto& n : nodes) total *= n.size();
  std::vector<TensorTable::Values> values;
  values.reserve(total);
  std::array<std::size_t, 6> idx{};
  for (std::size_t c = 0; c < total; ++c) {
    const StorePose pose =
        StorePose::FromGrid(nodes[0][idx[0]], nodes[1][idx[1]], nodes[2][idx[2]], nodes[3][idx[3]],
                            nodes[4][idx[4]], nodes[5][idx[5]]);
    const core::Coefficients v = interference(pose);
    values.push_back(v.ToArray());
    for (int d = 5; d >= 0; --d) {
      if (++idx[d] < nodes[d].size()) break;
      idx[d] = 0;
    }
  }
  t.Build(std::move(values));
  return t;
}

}  // namespace storesep::flowfield
