#include "storesep/flowfield/interference.hpp"

#include <fmt/format.h>

#include <cmath>

#include "storesep/core/units.hpp"

namespace storesep::flowfield {

StorePose StorePose::FromMatrix(const core::Vec3& p_cg_P_ft, const core::Mat3& R_BP) {
  StorePose pose;
  pose.p_cg_P_ft = p_cg_P_ft;
  pose.R_BP = R_BP;
  pose.euler_rad = core::EulerFromMatrix(R_BP);
  return pose;
}

StorePose StorePose::FromGrid(double x_ft, double y_ft, double z_ft, double dpsi_deg,
                              double dtheta_deg, double dphi_deg) {
  StorePose pose;
  pose.p_cg_P_ft = core::Vec3(x_ft, y_ft, z_ft);
  pose.euler_rad = {core::DegToRad(dpsi_deg), core::DegToRad(dtheta_deg), core::DegToRad(dphi_deg)};
  pose.R_BP = core::Tme(pose.euler_rad.psi, pose.euler_rad.theta, pose.euler_rad.phi,
                        core::Sequence::kEuler);
  return pose;
}

InterferenceReduction ComputeInterference(const GridSet& grid, const FreeStreamModel& free_stream) {
  if (grid.metadata.free_air) {
    throw std::invalid_argument("interference reduction: the set is a free-air set (no aircraft)");
  }
  if (grid.metadata.content != GridContent::kCoefficients) {
    throw std::invalid_argument(
        "interference reduction: the set already holds interference coefficients");
  }
  InterferenceReduction out;
  out.interference = grid;
  out.interference.notes.clear();
  GridMetadata& m = out.interference.metadata;
  m.content = GridContent::kInterference;
  m.description = fmt::format(
      "interference coefficients = grid minus free stream at the point's "
      "alpha, beta and Mach; free stream: {}; grid: {}",
      free_stream.Describe(), grid.metadata.description);
  for (std::size_t i = 0; i < grid.points.size(); ++i) {
    GridPoint& p = out.interference.points[i];
    const FreeStreamSample fs =
        free_stream.Evaluate(core::DegToRad(p.alpha_deg), core::DegToRad(p.beta_deg), p.mach);
    p.coefficients = p.coefficients - fs.coefficients;
    if (fs.extrapolated) out.extrapolated_rows.push_back(i + 1);
  }
  return out;
}

GridSet ToPylonAxes(const GridSet& grid, const core::Mat3& R_PG) {
  GridSet out = grid;
  out.metadata.axis_system = GridAxisSystem::kPylon;
  for (GridPoint& p : out.points) {
    const core::Vec3 p_P = R_PG * core::Vec3(p.x_ft, p.y_ft, p.z_ft);
    const core::Mat3 R_BG = core::Tme(core::DegToRad(p.dpsi_deg), core::DegToRad(p.dtheta_deg),
                                      core::DegToRad(p.dphi_deg), core::Sequence::kEuler);
    const core::EulerAngles e = core::EulerFromMatrix(R_BG * R_PG.transpose());
    p.x_ft = p_P.x();
    p.y_ft = p_P.y();
    p.z_ft = p_P.z();
    p.dpsi_deg = core::RadToDeg(e.psi);
    p.dtheta_deg = core::RadToDeg(e.theta);
    p.dphi_deg = core::RadToDeg(e.phi);
  }
  return out;
}

// ---------------------------------------------------------------------------

TabulatedInterference::TabulatedInterference(const GridSet& set,
                                             const TabulatedInterferenceOptions& options,
                                             const std::string& name)
    : options_(options), mach_(set.metadata.mach) {
  if (set.metadata.content != GridContent::kInterference) {
    throw GridError(name, 0, 0, "content",
                    "holds total coefficients, not interference: reduce it first (grid minus free "
                    "stream, ComputeInterference)");
  }
  if (set.metadata.axis_system != GridAxisSystem::kPylon) {
    throw GridError(name, 0, 0, "axis_system",
                    fmt::format("the grid is in {} axes; the tabulated model works in pylon axes "
                                "(convert with ToPylonAxes)",
                                GridAxisSystemName(set.metadata.axis_system)));
  }
  const GridCoverage cov = Coverage(set, kPoseAxes, options.node_tolerance);
  if (!cov.structured) {
    throw GridError(
        name, 0, 0, "",
        fmt::format("not a structured product grid over the pose axes: {}", cov.structure_problem));
  }
  for (int d = 0; d < 6; ++d) nodes_[d] = cov.axis(kPoseAxes[d]).nodes;
  std::array<std::size_t, 6> stride{};
  std::size_t total = 1;
  for (int d = 5; d >= 0; --d) {
    stride[d] = total;
    total *= nodes_[d].size();
  }
  std::vector<TensorTable::Values> values(total);
  for (const GridPoint& p : set.points) {
    std::size_t index = 0;
    for (int d = 0; d < 6; ++d) {
      const int k = FindNode(nodes_[d], AxisValue(p, kPoseAxes[d]), options.node_tolerance);
      index += static_cast<std::size_t>(k) * stride[d];
    }
    values[index] = p.coefficients.ToArray();
  }
  source_ = fmt::format("'{}' ({} points{})", name, set.points.size(),
                        set.metadata.synthetic ? ", synthetic" : "");
  Build(std::move(values));
}

void TabulatedInterference::Build(std::vector<TensorTable::Values> values) {
  std::vector<HermiteAxis> axes;
  for (int d = 0; d < 6; ++d) {
    swept_[d] = nodes_[d].size() > 1;
    if (swept_[d]) axes.emplace_back(nodes_[d]);
  }
  // Dropping single-node axes leaves the row-major order unchanged.
  table_ = TensorTable(std::move(axes), std::move(values));
}

InterferenceSample TabulatedInterference::Evaluate(const StorePose& pose, double mach) const {
  const std::array<double, 6> q = {pose.p_cg_P_ft.x(),
                                   pose.p_cg_P_ft.y(),
                                   pose.p_cg_P_ft.z(),
                                   core::RadToDeg(pose.euler_rad.psi),
                                   core::RadToDeg(pose.euler_rad.theta),
                                   core::RadToDeg(pose.euler_rad.phi)};
  std::array<double, 6> x{};
  std::array<int, 6> axis_of{};
  int dims = 0;
  bool outside = false;
  for (int d = 0; d < 6; ++d) {
    if (swept_[d]) {
      axis_of[dims] = d;
      x[dims++] = q[d];
    } else if (!(std::abs(q[d] - nodes_[d].front()) <= options_.unswept_tolerance[d])) {
      outside = true;
    }
  }
  std::array<double, 6> distance{};
  const TensorTable::Values v = table_.Evaluate(
      std::span<const double>(x.data(), static_cast<std::size_t>(dims)), distance.data());
  double fade = 1.0;
  for (int k = 0; k < dims; ++k) {
    // Round-off (a node in degrees through radians and back) is not "outside".
    if (!(distance[k] <= options_.node_tolerance)) {
      outside = true;
      const double length = options_.fade_distance[axis_of[k]];
      if (std::isfinite(length)) fade *= SmoothFade(distance[k] / length);
    }
  }
  if (!(std::abs(mach - mach_) <= options_.mach_tolerance)) outside = true;
  InterferenceSample out;
  out.coefficients = fade * core::Coefficients::FromArray(v);
  out.extrapolated = outside;
  return out;
}

std::string TabulatedInterference::Describe() const {
  std::string axes;
  static constexpr std::array<const char*, 6> kNames = {"x_ft",     "y_ft",       "z_ft",
                                                        "dpsi_deg", "dtheta_deg", "dphi_deg"};
  for (int d = 0; d < 6; ++d) {
    if (!axes.empty()) axes += ", ";
    if (swept_[d]) {
      axes += fmt::format("{} {:g}..{:g} ({})", kNames[d], nodes_[d].front(), nodes_[d].back(),
                          nodes_[d].size());
    } else {
      axes += fmt::format("{} = {:g}", kNames[d], nodes_[d].front());
    }
  }
  return fmt::format(
      "tabulated interference (C1 cubic Hermite, pylon axes, Mach {:g}): {}; "
      "outside: held, position faded to 0 over {:g}/{:g}/{:g} ft; {}",
      mach_, axes, options_.fade_distance[0], options_.fade_distance[1], options_.fade_distance[2],
      source_);
}

}  // namespace storesep::flowfield
