// Grid and free-air tests (Vol. II Section 4). docs/rig.md, "Grid runs".
#include "storesep/rig/grid.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "storesep/core/input_file.hpp"
#include "storesep/core/units.hpp"
#include "storesep/core/version.hpp"

namespace storesep::rig {

using core::DegToRad;
using core::RadToDeg;

namespace {

int LineOf(const toml::node& n) { return static_cast<int>(n.source().begin.line); }

/// A number or an array of numbers.
std::vector<double> Values(const toml::table& t, const char* key, const std::string& where,
                           std::vector<std::string>* problems) {
  const toml::node* n = t.get(key);
  if (!n) return {0.0};
  if (n->is_number()) return {n->value<double>().value()};
  if (const toml::array* a = n->as_array()) {
    std::vector<double> v;
    for (const toml::node& e : *a) {
      if (!e.is_number() || !std::isfinite(e.value<double>().value())) {
        problems->push_back(
            fmt::format("{}: {}: every element must be a finite number", where, key));
        return {0.0};
      }
      v.push_back(e.value<double>().value());
    }
    if (v.empty()) problems->push_back(fmt::format("{}: {}: empty list", where, key));
    return v.empty() ? std::vector<double>{0.0} : v;
  }
  problems->push_back(
      fmt::format("{}:{}: {}: must be a number or an array of numbers", where, LineOf(*n), key));
  return {0.0};
}

}  // namespace

GridSchedule LoadGridSchedule(const std::string& path) {
  if (const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes))
    throw SetupError(fmt::format("{}: {}", path, *problem));
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw SetupError(
        fmt::format("{}:{}: TOML syntax error: {}", path, e.source().begin.line, e.description()));
  }
  GridSchedule g;
  g.path = path;
  std::vector<std::string> problems;
  static const std::set<std::string> kTop = {"title", "axes", "free_air", "sweep", "point"};
  for (const auto& [k, v] : root) {
    if (kTop.count(std::string(k.str())) == 0) {
      problems.push_back(fmt::format("{}:{}: {}: unknown key", path, LineOf(v), k.str()));
    }
  }
  g.title = root["title"].value_or(std::string(std::filesystem::path(path).stem().string()));
  const std::string axes = root["axes"].value_or(std::string("pylon"));
  if (axes == "pylon") {
    g.axes = flowfield::GridAxisSystem::kPylon;
  } else if (axes == "flight") {
    g.axes = flowfield::GridAxisSystem::kFlight;
  } else if (axes == "aircraft") {
    g.axes = flowfield::GridAxisSystem::kAircraft;
  } else {
    problems.push_back(
        fmt::format("{}: axes: '{}' is not \"pylon\", \"flight\" or \"aircraft\"", path, axes));
  }
  g.free_air = root["free_air"].value_or(false);
  if (g.free_air && g.axes != flowfield::GridAxisSystem::kFlight) {
    // Free air: attitudes are to the wind (flight axes); there is no aircraft.
    g.axes = flowfield::GridAxisSystem::kFlight;
  }
  static const std::set<std::string> kEntry = {"run",      "x_ft",       "y_ft",    "z_ft",
                                               "dpsi_deg", "dtheta_deg", "dphi_deg"};
  std::int64_t next_run = 1;
  auto entries = [&](const char* key, bool product) {
    const toml::node* n = root.get(key);
    if (!n) return;
    const toml::array* a = n->as_array();
    if (!a || !a->is_array_of_tables()) {
      problems.push_back(
          fmt::format("{}:{}: {}: must be [[{}]] tables", path, LineOf(*n), key, key));
      return;
    }
    for (std::size_t i = 0; i < a->size(); ++i) {
      const toml::table& t = *(*a)[i].as_table();
      const std::string where = fmt::format("{}: {}[{}]", path, key, i);
      for (const auto& [k, v] : t) {
        if (kEntry.count(std::string(k.str())) == 0) {
          problems.push_back(
              fmt::format("{}:{}: {}[{}].{}: unknown key", path, LineOf(v), key, i, k.str()));
        }
      }
      const std::int64_t run = t["run"].value_or(next_run);
      next_run = std::max(next_run, run + 1);
      const std::vector<double> x = Values(t, "x_ft", where, &problems),
                                y = Values(t, "y_ft", where, &problems),
                                z = Values(t, "z_ft", where, &problems),
                                psi = Values(t, "dpsi_deg", where, &problems),
                                theta = Values(t, "dtheta_deg", where, &problems),
                                phi = Values(t, "dphi_deg", where, &problems);
      if (!product && (x.size() > 1 || y.size() > 1 || z.size() > 1 || psi.size() > 1 ||
                       theta.size() > 1 || phi.size() > 1)) {
        problems.push_back(
            fmt::format("{}: a [[point]] takes single numbers; use [[sweep]] for lists", where));
      }
      std::int64_t ndx = 0;
      for (const GridPosition& p : g.points) {
        if (p.run == run) ndx = std::max(ndx, p.ndx);
      }
      // Cartesian product, the last axis (roll) varying fastest.
      for (double a0 : x)
        for (double a1 : y)
          for (double a2 : z)
            for (double a3 : psi)
              for (double a4 : theta)
                for (double a5 : phi) {
                  g.points.push_back({a0, a1, a2, a3, a4, a5, run, ++ndx});
                }
    }
  };
  entries("sweep", true);
  entries("point", false);
  if (g.points.empty() && problems.empty())
    problems.push_back(fmt::format("{}: no [[sweep]] or [[point]]", path));
  if (!problems.empty()) {
    std::string all;
    for (const std::string& p : problems) all += (all.empty() ? "" : "\n") + p;
    throw SetupError(all);
  }
  return g;
}

Mat3 GridAxesFromFlight(flowfield::GridAxisSystem axes, const ModelPose& carriage,
                        double alpha_deg) {
  switch (axes) {
    case flowfield::GridAxisSystem::kPylon: {
      const core::PitchYawRoll a = core::PitchYawRollFromMatrix(carriage.R_BR);
      return core::Tme(a.nu, a.eta, 0.0, core::Sequence::kPitchYawRoll);
    }
    case flowfield::GridAxisSystem::kAircraft:
      return core::Tme(DegToRad(alpha_deg), 0.0, 0.0, core::Sequence::kPitchYawRoll);
    case flowfield::GridAxisSystem::kFlight:
      break;
  }
  return Mat3::Identity();
}

ModelPose GridToRig(const GridPosition& g, const Mat3& R_GF, const ModelPose& carriage,
                    double scale, const Vec3& box) {
  ModelPose p;
  const Vec3 p_F = R_GF.transpose() * Vec3(g.x_ft, g.y_ft, g.z_ft);
  p.p_cg_R_in = carriage.p_cg_R_in + scale * p_F + box;
  const Mat3 R_BG = core::Tme(DegToRad(g.dpsi_deg), DegToRad(g.dtheta_deg), DegToRad(g.dphi_deg),
                              core::Sequence::kEuler);
  p.R_BR = R_BG * R_GF;  // rig axes are the flight axes
  return p;
}

flowfield::GridPoint RigToGrid(const ModelPose& pose, const Mat3& R_GF, const ModelPose& carriage,
                               double scale, const Vec3& box) {
  flowfield::GridPoint g;
  const Vec3 p_G = R_GF * ((pose.p_cg_R_in - carriage.p_cg_R_in - box) / scale);
  g.x_ft = p_G.x();
  g.y_ft = p_G.y();
  g.z_ft = p_G.z();
  const core::EulerAngles e = core::EulerFromMatrix(pose.R_BR * R_GF.transpose());
  g.dpsi_deg = RadToDeg(e.psi);
  g.dtheta_deg = RadToDeg(e.theta);
  g.dphi_deg = RadToDeg(e.phi);
  const Vec3 v = pose.R_BR * Vec3::UnitX();  // relative wind direction, body axes
  g.alpha_deg = RadToDeg(std::atan2(v.z(), v.x()));
  g.beta_deg = RadToDeg(std::asin(std::clamp(v.y(), -1.0, 1.0)));
  return g;
}

GridReach::GridReach(const RigSetup& setup)
    : setup_(setup),
      kin_(setup),
      touch_(RunTouchJob(setup, kin_, BalanceReduction(setup))),
      R_GF_(GridAxesFromFlight(flowfield::GridAxisSystem::kPylon, touch_.carriage,
                               setup.touch.alpha_deg)) {}

std::optional<std::string> GridReach::Check(const GridPosition& g) const {
  const Vec3 box(0.0, setup_.touch.box_dy_in, setup_.touch.box_dz_in);
  const ModelPose target = GridToRig(g, R_GF_, touch_.carriage, 12.0 * setup_.model.scale, box);
  const std::array<double, 6> c =
      ToCoordinates(kin_.InverseExact(target, touch_.deflections)).ToArray();
  const TravelLimits& limits = setup_.limits;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (!std::isfinite(c[i]) || c[i] > limits.positive[i] || c[i] < limits.negative[i])
      return fmt::format("{} {:.2f} outside its travel [{:g}, {:g}]", kAxisNames[i], c[i],
                         limits.negative[i], limits.positive[i]);
  }
  return std::nullopt;
}

GridResult RunGrid(const std::vector<GridSchedule>& schedules, RigSession* session,
                   const std::string& url) {
  GridResult out;
  const RigSetup& setup = session->setup();
  const double scale = 12.0 * setup.model.scale;
  const Vec3 box(0.0, setup.touch.box_dy_in, setup.touch.box_dz_in);
  flowfield::GridSet& set = out.set;
  set.metadata.synthetic = setup.synthetic;
  set.metadata.content = flowfield::GridContent::kCoefficients;
  auto done = [&](bool complete, const std::string& reason) {
    out.complete = complete;
    out.reason = reason;
    out.rig_points = session->points();
    out.moves = session->moves();
    out.rig_time_s = session->rig_time_s();
  };
  try {
    session->Connect();
    session->CheckConditions(session->conditions().mach, setup.touch.alpha_deg);
    session->ResetCts();
  } catch (const core::SourceFault& f) {
    done(false, f.what());
    return out;
  }
  const protocol::Conditions& c = session->conditions();
  set.metadata.mach = c.mach;
  set.metadata.aircraft_alpha_deg = c.alpha_deg;
  std::string titles;
  std::int64_t run_base = 0;
  for (const GridSchedule& sched : schedules) {
    if (!schedules.empty() && &sched == &schedules.front()) {
      set.metadata.axis_system = sched.axes;
      set.metadata.free_air = sched.free_air;
    } else if (sched.axes != set.metadata.axis_system || sched.free_air != set.metadata.free_air) {
      throw SetupError(
          fmt::format("{}: every schedule of one grid run must use the same axes and free-air "
                      "setting as the first ({})",
                      sched.path, schedules.front().path));
    }
    titles += (titles.empty() ? "" : "; ") + sched.title;
    const Mat3 R_GF = GridAxesFromFlight(sched.axes, session->carriage(), c.alpha_deg);
    std::int64_t max_run = 0;
    for (const GridPosition& p : sched.points) {
      session->set_grid_label(
          fmt::format("grid point run {} ndx {} ({})", run_base + p.run, p.ndx, sched.path));
      const ModelPose target = GridToRig(p, R_GF, session->carriage(), scale, box);
      Measurement m;
      try {
        m = session->MeasurePose(target, RigEvent::kGrid, 0.0);
      } catch (const core::SourceFault& f) {
        session->set_grid_label("");
        done(false, f.what());
        return out;
      }
      flowfield::GridPoint g = RigToGrid(m.pose_estimate, R_GF, session->carriage(), scale, box);
      g.coefficients = m.coefficients;
      g.mach = c.mach;
      g.q_psf = c.q_psf;
      g.run = run_base + p.run;
      g.ndx = p.ndx;
      set.points.push_back(g);
      max_run = std::max(max_run, p.run);
    }
    run_base += max_run;
  }
  session->set_grid_label("");
  set.metadata.aircraft_configuration = setup.title;
  set.metadata.description = fmt::format(
      "{} test on the CTS rig '{}' at {} (setup {}): {}; {} points; positions and attitudes are "
      "the model's "
      "actual pose from the rig as set plus the sting deflections; coefficients about the store "
      "cg, body "
      "axes (Vol. II App. B)",
      set.metadata.free_air ? "free-air" : "grid", session->rig_name(), url, setup.path, titles,
      set.points.size());
  done(true, "");
  return out;
}

core::RecordHeader GridRecordHeader(const std::vector<GridSchedule>& schedules,
                                    const RigSetup& setup, const std::string& url) {
  core::RecordHeader h;
  std::string titles, text;
  for (const GridSchedule& sched : schedules) {
    titles += (titles.empty() ? "" : "; ") + sched.title;
    std::ifstream in(sched.path, std::ios::binary);
    std::ostringstream body;
    body << in.rdbuf();
    text += fmt::format("# grid schedule {}\n{}\n", sched.path, body.str());
  }
  h.title = "grid test: " + titles;
  h.deck_text = text;
  h.build_version = core::BuildVersion();
  h.aero_source = fmt::format("CTS rig at {} ({} kinematics, setup {}); grid test, no trajectory",
                              url, KinematicsModeName(setup.loop.kinematics), setup.path);
  h.integrator = {{"rig_url", url},
                  {"rig_setup", setup.path},
                  {"rig_kinematics", KinematicsModeName(setup.loop.kinematics)},
                  {"rig_ip_mode", std::to_string(static_cast<int>(setup.loop.ip_mode))}};
  h.aux_tables.push_back(RigTableSpec());
  return h;
}

core::Termination GridTermination(const GridResult& r) {
  if (r.complete) {
    return {
        core::TerminationKind::kEndTime,
        fmt::format("grid complete: {} points, {} rig points", r.set.points.size(), r.rig_points),
        0.0};
  }
  return {core::TerminationKind::kAborted,
          fmt::format("{} (after {} grid points; they are kept)", r.reason, r.set.points.size()),
          0.0};
}

}  // namespace storesep::rig
