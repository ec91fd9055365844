#include "plan_grid_command.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <optional>
#include <stdexcept>

#include "cli_support.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/record.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/grid_plan.hpp"
#include "storesep/fitting/model_file.hpp"
#include "storesep/rig/grid.hpp"
#include "storesep/rig/setup.hpp"

namespace storesep::apps {

namespace {

constexpr std::array<const char*, 6> kPoseColumns = {"x_p_ft",    "y_p_ft",      "z_p_ft",
                                                     "psi_p_deg", "theta_p_deg", "phi_p_deg"};

/// The extended points' poses (pylon axes) and the band's half-widths at
/// their times, per coordinate (the band's x .. phi taken for the pylon
/// axes' x .. dphi: they differ by the carriage incidence only).
struct ExtensionPath {
  std::vector<double> t_s;
  std::vector<fitting::PoseVector> pose, half_width;
};

ExtensionPath PathOf(const core::TrajectoryRecord& r, const std::string& path) {
  const auto band_it = r.aux.find("band");
  if (band_it == r.aux.end() || band_it->second.rows == 0)
    throw std::invalid_argument(fmt::format(
        "{}: the record has no extension band (/band): plan-grid needs `storesep extend` with "
        "--ensemble > 0 first",
        path));
  const core::AuxTable& band = band_it->second;
  const std::vector<double>& bt = band.column("t_s");
  ExtensionPath out;
  const std::vector<double>& t = r.column("t_s");
  for (std::size_t i = 0; i < r.size(); ++i) {
    if (r.sources.at(i) != "extension") continue;
    out.t_s.push_back(t[i]);
    fitting::PoseVector q{}, h{};
    const std::size_t j = std::min<std::size_t>(
        static_cast<std::size_t>(std::lower_bound(bt.begin(), bt.end(), t[i] - 1e-9) - bt.begin()),
        bt.size() - 1);
    for (std::size_t d = 0; d < 6; ++d) {
      q[d] = r.column(kPoseColumns[d]).at(i);
      const std::string name = fitting::kBandQuantities[d];
      const std::string stem = name.substr(0, name.rfind('_')), unit = name.substr(name.rfind('_') + 1);
      h[d] = 0.5 * (band.column(stem + "_p975_" + unit).at(j) - band.column(stem + "_p025_" + unit).at(j));
    }
    out.pose.push_back(q);
    out.half_width.push_back(h);
  }
  if (out.pose.empty())
    throw std::invalid_argument(
        fmt::format("{}: the record has no extended points (source \"extension\")", path));
  return out;
}

rig::GridPosition PositionOf(const fitting::PoseVector& q) {
  rig::GridPosition g;
  g.x_ft = q[0], g.y_ft = q[1], g.z_ft = q[2];
  g.dpsi_deg = q[3], g.dtheta_deg = q[4], g.dphi_deg = q[5];
  return g;
}

std::string Schedule(const fitting::GridPlan& plan, const PlanGridArgs& a) {
  std::string s = fmt::format(
      "# Grid plan of `storesep plan-grid` (docs/extension.md, \"Planning the next grid\"):\n"
      "# the poses (pylon axes, full scale) where new grid data would lower the extension's\n"
      "# model-form error most, largest expected reduction first. Record {}, model {}.\n"
      "# Run it with storesep grid, fit both grids together, extend again.\n",
      a.record, a.model);
  s += fmt::format("title = \"plan-grid: {} points for {}\"\naxes = \"pylon\"\n",
                   plan.points.size(), a.record);
  for (const fitting::PlannedPoint& p : plan.points) {
    s += fmt::format(
        "\n[[point]]   # from t = {:.3f} s, expected reduction {:.4g}\nrun = 1\nx_ft = {:.3f}\n"
        "y_ft = {:.3f}\nz_ft = {:.3f}\ndpsi_deg = {:.2f}\ndtheta_deg = {:.2f}\ndphi_deg = {:.2f}\n",
        p.t_s, p.gain, p.pose[0], p.pose[1], p.pose[2], p.pose[3], p.pose[4], p.pose[5]);
  }
  return s;
}

}  // namespace

int PlanGridCommand(const PlanGridArgs& a) {
  if (a.budget < 1) return BadInput(fmt::format("plan-grid: --budget {} must be >= 1", a.budget));
  ExtensionPath path;
  fitting::ModelFile model;
  std::optional<rig::RigSetup> setup;
  try {
    path = PathOf(core::ReadTrajectoryRecord(a.record), a.record);
    model = fitting::ReadModelFile(a.model);
    if (model.fit.model_form.empty())
      throw std::invalid_argument(fmt::format(
          "{}: the model file holds no model-form error (written before it was estimated, or "
          "fitted without cross-validation): fit again",
          a.model));
    if (!a.rig.empty()) setup = rig::LoadRigSetup(a.rig.rfind("sim:", 0) == 0 ? a.rig.substr(4) : a.rig);
  } catch (const std::exception& e) {
    return BadInput(fmt::format("plan-grid: {}", e.what()));
  }
  fitting::GridPlanOptions options;
  options.budget = a.budget;
  std::optional<rig::GridReach> reach;
  std::string first_refusal;
  if (setup) {
    reach.emplace(*setup);
    options.reachable = [&](const fitting::PoseVector& q) {
      const std::optional<std::string> why = reach->Check(PositionOf(q));
      if (why && first_refusal.empty()) first_refusal = *why;
      return !why;
    };
  }
  const fitting::GridPlan plan =
      fitting::PlanGrid(path.t_s, path.pose, path.half_width, model.fit.model_form, options);
  if (plan.points.empty()) {
    return BadInput(
        plan.unreachable == plan.candidates
            ? fmt::format("plan-grid: the rig setup '{}' cannot reach any of the {} candidate "
                          "poses along the extension (e.g. {})",
                          a.rig, plan.candidates, first_refusal)
            : fmt::format("plan-grid: no candidate pose lowers the model-form error along the "
                          "extension of {} (it stays inside the grid's data)",
                          a.record));
  }
  std::ofstream out(a.output);
  out << Schedule(plan, a);
  if (!out) return BadInput(fmt::format("plan-grid: {}: cannot write the schedule", a.output));
  const double reduction = plan.variance_before > 0.0 ? 1.0 - plan.variance_after / plan.variance_before : 0.0;
  if (a.json) {
    const std::string s = core::JsonText({{"schedule", a.output},
                                          {"points", plan.points.size()},
                                          {"candidates", plan.candidates},
                                          {"unreachable", plan.unreachable},
                                          {"variance_before", plan.variance_before},
                                          {"variance_after", plan.variance_after}}) +
                          "\n";
    std::fputs(s.c_str(), stdout);
  } else {
    std::printf("%zu grid points -> %s (of %d candidates along the extension, %d beyond the rig's "
                "travel); the extension's model-form variance (normalised) %.4g -> %.4g, %.0f %% "
                "lower if the model then matched the new data\n",
                plan.points.size(), a.output.c_str(), plan.candidates, plan.unreachable,
                plan.variance_before, plan.variance_after, 100.0 * reduction);
  }
  return kExitOk;
}

}  // namespace storesep::apps
