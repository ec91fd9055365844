// Grid and free-air tests on the virtual tunnel (Vol. II Section 4).
#include "storesep/rig/grid.hpp"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "rig/rig_support.hpp"
#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"

namespace storesep::rig {
namespace {

using ::testing::HasSubstr;

std::string Write(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("storesep-rig-grid-" + name);
  std::ofstream(path) << text;
  return path.string();
}

GridResult RunOnTunnel(const VirtualTunnelConfig& vt, const std::vector<GridSchedule>& schedules,
                       VirtualTunnel** out = nullptr) {
  static std::vector<std::unique_ptr<VirtualTunnel>> keep;
  keep.push_back(std::make_unique<VirtualTunnel>(vt));
  if (out) *out = keep.back().get();
  RigSession session(
      vt.setup, std::make_unique<RigClient>(ConnectInProcess(keep.back().get(), 5.0, "sim:test")),
      nullptr, 0);
  return RunGrid(schedules, &session, "sim:test");
}

TEST(GridSchedule, SweepsArePointsInOrder) {
  const std::string path = Write("s.toml", R"(
title = "test"
axes = "pylon"
[[sweep]]
run = 3
z_ft = [0.5, 1.0]
dtheta_deg = [-2.0, 0.0, 2.0]
[[point]]
x_ft = 0.1
z_ft = 2.0
)");
  const GridSchedule g = LoadGridSchedule(path);
  ASSERT_EQ(g.points.size(), 7u);
  EXPECT_EQ(g.points[0].run, 3);
  EXPECT_EQ(g.points[0].ndx, 1);
  EXPECT_EQ(g.points[1].dtheta_deg, 0.0);  // the last axis varies fastest
  EXPECT_EQ(g.points[3].z_ft, 1.0);
  EXPECT_EQ(g.points[5].ndx, 6);
  EXPECT_EQ(g.points[6].run, 4);  // the next run number
  EXPECT_EQ(g.points[6].ndx, 1);
  try {
    LoadGridSchedule(Write("bad.toml", "axes = \"wing\"\n[[sweep]]\nz_ft = [1, \"a\"]\nqq = 1\n"));
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr("axes: 'wing' is not"));
    EXPECT_THAT(e.what(), HasSubstr("z_ft: every element must be a finite number"));
    EXPECT_THAT(e.what(), HasSubstr("sweep[0].qq: unknown key"));
  }
}

TEST(GridSchedule, AxesConversionsRoundTrip) {
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  const CtsKinematics kin(vt.setup);
  ModelPose carriage = kin.Forward(ToPose(vt.setup.touch.rig), {});
  carriage.R_BR =
      core::Tme(core::DegToRad(2.0), core::DegToRad(1.0), 0.0, core::Sequence::kPitchYawRoll);
  for (auto axes : {flowfield::GridAxisSystem::kPylon, flowfield::GridAxisSystem::kFlight,
                    flowfield::GridAxisSystem::kAircraft}) {
    const Mat3 R = GridAxesFromFlight(axes, carriage, 4.0);
    const GridPosition g{0.3, -0.2, 1.5, 3.0, -5.0, 20.0, 1, 1};
    const flowfield::GridPoint back = RigToGrid(GridToRig(g, R, carriage, 0.6, Vec3(0, 0.1, 0.2)),
                                                R, carriage, 0.6, Vec3(0, 0.1, 0.2));
    EXPECT_NEAR(back.x_ft, g.x_ft, 1e-12);
    EXPECT_NEAR(back.z_ft, g.z_ft, 1e-12);
    EXPECT_NEAR(back.dpsi_deg, g.dpsi_deg, 1e-10);
    EXPECT_NEAR(back.dtheta_deg, g.dtheta_deg, 1e-10);
    EXPECT_NEAR(back.dphi_deg, g.dphi_deg, 1e-10);
  }
}

TEST(Grid, PylonAxisGridReproducesTheAnalyticFieldWithinTheScatter) {
  // Scatter on (sigma 0.01 lb: sigma C_N = 0.0037), exact positioning so the
  // reported pose is the true one, deflections on.
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.drives.positioning_error = false;
  const GridSchedule schedule = LoadGridSchedule(testing::RigData("grid_pylon.toml"));
  const GridResult r = RunOnTunnel(vt, {schedule});
  ASSERT_TRUE(r.complete) << r.reason;
  ASSERT_EQ(r.set.points.size(), schedule.points.size());
  EXPECT_EQ(r.set.metadata.axis_system, flowfield::GridAxisSystem::kPylon);
  EXPECT_TRUE(r.set.metadata.synthetic);
  EXPECT_FALSE(r.set.metadata.free_air);
  const auto field = testing::MakeField("wing_pylon");
  flowfield::FlowConditions fc;
  // Each point's coefficients against the field at the point's recorded pose.
  const BalanceReduction red(vt.setup);
  const double qa = vt.conditions.q_psf * red.area_m_ft2();
  const std::array<double, 6> sigma = {0.01 / qa,
                                       0.01 / qa,
                                       0.005 / qa,
                                       0.002 / (qa * red.l3_m_in()),
                                       0.01 / (qa * red.l1_m_in()),
                                       0.01 / (qa * red.l2_m_in())};
  std::array<double, 6> worst{}, sum2{};
  for (const flowfield::GridPoint& p : r.set.points) {
    core::AeroQuery q;
    q.mach = p.mach;
    q.p_cg_P_ft = Vec3(p.x_ft, p.y_ft, p.z_ft);
    q.R_BP = core::Tme(core::DegToRad(p.dpsi_deg), core::DegToRad(p.dtheta_deg),
                       core::DegToRad(p.dphi_deg), core::Sequence::kEuler);
    q.alpha_rad = core::DegToRad(p.alpha_deg);
    q.beta_rad = core::DegToRad(p.beta_deg);
    const auto want = field->Evaluate(q).coefficients.ToArray();
    const auto got = p.coefficients.ToArray();
    for (std::size_t k = 0; k < 6; ++k) {
      const double z = (got[k] - want[k]) / sigma[k];
      worst[k] = std::max(worst[k], std::abs(z));
      sum2[k] += z * z;
    }
  }
  const double n = static_cast<double>(r.set.points.size());
  for (std::size_t k = 0; k < 6; ++k) {
    // Gaussian scatter: |z| < 4.5 at every one of ~60 points (p ~ 4e-4), and
    // the RMS near 1 (a bias or a wrong reduction would push it far out).
    EXPECT_LT(worst[k], 4.5) << core::kCoefficientNames[k];
    EXPECT_NEAR(std::sqrt(sum2[k] / n), 1.0, 0.35) << core::kCoefficientNames[k];
    RecordProperty(fmt::format("{}_rms_sigma", core::kCoefficientNames[k]),
                   fmt::format("{:.2f}", std::sqrt(sum2[k] / n)));
  }
  (void)fc;
}

TEST(Grid, FreeAirScheduleReproducesTheFreeStreamModel) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.setup.tunnel.aircraft.clear();  // no aircraft model in the tunnel
  vt.field_name = "none";
  vt.drives.positioning_error = false;
  vt.scatter_sigma = {};
  const GridSchedule schedule = LoadGridSchedule(testing::RigData("free_air.toml"));
  ASSERT_TRUE(schedule.free_air);
  const GridResult r = RunOnTunnel(vt, {schedule});
  ASSERT_TRUE(r.complete) << r.reason;
  EXPECT_TRUE(r.set.metadata.free_air);
  EXPECT_EQ(r.set.metadata.axis_system, flowfield::GridAxisSystem::kFlight);
  const flowfield::FinnedStoreFreeStream free_stream(
      flowfield::LoadAnalyticFieldConfig(testing::FieldConfig()).free_stream);
  double worst = 0.0;
  for (const flowfield::GridPoint& p : r.set.points) {
    const auto want =
        free_stream.Evaluate(core::DegToRad(p.alpha_deg), core::DegToRad(p.beta_deg), p.mach)
            .coefficients.ToArray();
    const auto got = p.coefficients.ToArray();
    for (std::size_t k = 0; k < 6; ++k) worst = std::max(worst, std::abs(got[k] - want[k]));
  }
  // No scatter: the reduction inverts the tunnel's synthesis to round-off.
  EXPECT_LT(worst, 1e-12);
  // The grid's attitudes are the model's (with deflections), close to the schedule's.
  EXPECT_NEAR(r.set.points.back().dtheta_deg, schedule.points.back().dtheta_deg, 0.5);
  RecordProperty("worst", fmt::format("{:.2e}", worst));
}

TEST(Grid, AFaultEndsTheGridWithThePointsSoFar) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.faults.spike_at_read = 8;
  vt.faults.spike = {0, 0, 0, 0, 40.0, 0};
  VirtualTunnel* tunnel = nullptr;
  const GridResult r =
      RunOnTunnel(vt, {LoadGridSchedule(testing::RigData("grid_pylon.toml"))}, &tunnel);
  EXPECT_FALSE(r.complete);
  EXPECT_THAT(r.reason, HasSubstr("balance static limit: M_m"));
  EXPECT_THAT(r.reason, HasSubstr("at grid point run 1 ndx 7"));
  EXPECT_EQ(r.set.points.size(), 6u);  // station keeping was the first reading
}

}  // namespace
}  // namespace storesep::rig
