// Interference coefficients (interference.hpp): the reduction grid minus free
// stream, the tabulated interference model over the pose axes, and its
// documented behaviour outside the grid.
#include "storesep/flowfield/interference.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"
#include "support/compare.hpp"

namespace storesep::flowfield {
namespace {

using core::DegToRad;
using core::Mat3;
using core::Vec3;
using storesep::testing::kRoundoff;
using Vec6 = Eigen::Matrix<double, 6, 1>;

Vec6 V(const core::Coefficients& c) {
  const auto a = c.ToArray();
  return Eigen::Map<const Vec6>(a.data());
}

const AnalyticFieldConfig& Config() {
  static const AnalyticFieldConfig c =
      LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) + "/flowfield/virtual_tunnel.toml");
  return c;
}

/// A pose grid: x, y, z (ft), dpsi, dtheta, dphi (deg).
std::array<std::vector<double>, 6> SmallSchedule() {
  return {std::vector<double>{-1.0, 0.0, 1.0},          std::vector<double>{0.0, 0.5},
          std::vector<double>{0.0, 0.5, 1.0, 2.0, 3.0}, std::vector<double>{-5.0, 0.0, 5.0},
          std::vector<double>{-6.0, 0.0, 6.0, 12.0},    std::vector<double>{0.0}};
}

struct Fixture {
  FinnedStoreFreeStream fs{Config().free_stream};
  std::unique_ptr<AnalyticField> field = MakeAnalyticField(Config(), "wing_pylon");
  GridSet grid =
      SampleGrid(fs, *field, Config().conditions, SmallSchedule(), ScatterSigma::None(), 1, "test");
};

TEST(InterferenceTest, ReductionRecoversTheTrueInterference) {
  Fixture f;
  const InterferenceReduction r = ComputeInterference(f.grid, f.fs);
  EXPECT_EQ(r.interference.metadata.content, GridContent::kInterference);
  EXPECT_NE(r.interference.metadata.description.find("grid minus free stream"), std::string::npos);
  EXPECT_TRUE(r.extrapolated_rows.empty());
  double err = 0.0;
  for (const GridPoint& p : r.interference.points) {
    const StorePose pose =
        StorePose::FromGrid(p.x_ft, p.y_ft, p.z_ft, p.dpsi_deg, p.dtheta_deg, p.dphi_deg);
    err = std::max(err, (V(p.coefficients) - V(f.field->Interference(pose.p_cg_P_ft, pose.R_BP)))
                            .cwiseAbs()
                            .maxCoeff());
  }
  EXPECT_LT(err, kRoundoff);
  // A free-air table whose nodes hold the grid's static alpha and beta does the same.
  const StandardSchedules s = StandardSyntheticSchedules();
  const GridSet free_air = SampleFreeAir(
      f.fs, Config().conditions, AlphaBetaProduct(s.free_air_alpha_deg, s.free_air_beta_deg),
      {0.95}, ScatterSigma::None(), 2, "test");
  const InterferenceReduction t =
      ComputeInterference(f.grid, FreeStreamTable::FromFreeAir(free_air));
  for (std::size_t i = 0; i < t.interference.points.size(); ++i) {
    const GridPoint& p = f.grid.points[i];
    if (std::fmod(p.dtheta_deg, 5.0) != 0.0) continue;  // 6 and 12 deg are not table nodes
    EXPECT_TRUE(storesep::testing::CompareMatrices(
        V(t.interference.points[i].coefficients), V(r.interference.points[i].coefficients), 1e-12));
  }
  EXPECT_THROW(ComputeInterference(free_air, f.fs), std::invalid_argument);
  EXPECT_THROW(ComputeInterference(r.interference, f.fs), std::invalid_argument);
}

TEST(InterferenceTest, TabulatedModelIsExactAtNodesAndCloseBetween) {
  Fixture f;
  const TabulatedInterference model(ComputeInterference(f.grid, f.fs).interference);
  EXPECT_EQ(model.nodes()[2].size(), 5u);
  for (const GridPoint& p : f.grid.points) {
    const StorePose pose =
        StorePose::FromGrid(p.x_ft, p.y_ft, p.z_ft, p.dpsi_deg, p.dtheta_deg, p.dphi_deg);
    const InterferenceSample s = model.Evaluate(pose, 0.95);
    EXPECT_FALSE(s.extrapolated);
    EXPECT_TRUE(storesep::testing::CompareMatrices(
        V(s.coefficients), V(f.field->Interference(pose.p_cg_P_ft, pose.R_BP)), 1e-12));
  }
  // Between nodes, on this coarse grid, within a few hundredths of the
  // interference's size (the steep near-carriage moment dominates).
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double err = 0.0;
  for (int k = 0; k < 500; ++k) {
    const StorePose pose = StorePose::FromGrid(-1 + 2 * u(rng), 0.5 * u(rng), 3 * u(rng),
                                               -5 + 10 * u(rng), -6 + 18 * u(rng), 0.0);
    err = std::max(err, (V(model.Evaluate(pose, 0.95).coefficients) -
                         V(f.field->Interference(pose.p_cg_P_ft, pose.R_BP)))
                            .cwiseAbs()
                            .maxCoeff());
  }
  EXPECT_LT(err, 0.03);
}

TEST(InterferenceTest, TabulatedModelIsC1AcrossNodePlanes) {
  Fixture f;
  const TabulatedInterference model(ComputeInterference(f.grid, f.fs).interference);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double d = 1e-6;
  double jump = 0.0;
  for (int k = 0; k < 50; ++k) {
    // Across the interior z planes at random x, y, attitude.
    const double z = std::array{0.5, 1.0, 2.0}[k % 3];
    const double x = -1 + 2 * u(rng), y = 0.5 * u(rng), psi = -5 + 10 * u(rng),
                 theta = -6 + 18 * u(rng);
    auto C = [&](double zz) {
      return V(model.Evaluate(StorePose::FromGrid(x, y, zz, psi, theta, 0.0), 0.95).coefficients);
    };
    const Vec6 right = (C(z + d) - C(z)) / d, left = (C(z) - C(z - d)) / d;
    jump = std::max(jump, (right - left).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(jump, 1e-4);
}

TEST(InterferenceTest, OutsideTheGridPositionFadesAttitudeHoldsAndBothAreFlagged) {
  Fixture f;
  const TabulatedInterference model(ComputeInterference(f.grid, f.fs).interference);
  const double fade = model.options().fade_distance[2];
  ASSERT_EQ(fade, 5.0);
  auto at = [&](double z, double dtheta = 3.0) {
    return model.Evaluate(StorePose::FromGrid(0.2, 0.1, z, 1.0, dtheta, 0.0), 0.95);
  };
  const InterferenceSample edge = at(3.0);
  EXPECT_FALSE(edge.extrapolated);
  // Just past the boundary (beyond the 1e-6 node tolerance): flagged, value
  // continuous (the fade starts with zero slope).
  const InterferenceSample past = at(3.0 + 1e-5);
  EXPECT_TRUE(past.extrapolated);
  EXPECT_TRUE(
      storesep::testing::CompareMatrices(V(past.coefficients), V(edge.coefficients), 1e-10));
  EXPECT_FALSE(at(3.0 + 1e-9).extrapolated);  // round-off at the last node is not "outside"
  // Half the fade distance beyond: SmoothFade(0.5) = 0.5 of the boundary value; at and past it: 0.
  EXPECT_TRUE(storesep::testing::CompareMatrices(V(at(3.0 + 0.5 * fade).coefficients),
                                                 0.5 * V(edge.coefficients), 1e-14));
  EXPECT_EQ(V(at(3.0 + fade).coefficients).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(V(at(100.0).coefficients).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(at(100.0).extrapolated);
  // Above the grid (z < 0) the same rule.
  EXPECT_TRUE(storesep::testing::CompareMatrices(V(at(-0.5 * fade).coefficients),
                                                 0.5 * V(at(0.0).coefficients), 1e-14));
  // Attitude past the grid (dtheta 12 deg is the last node): held, flagged.
  const InterferenceSample held = at(1.3, 20.0);
  EXPECT_TRUE(held.extrapolated);
  EXPECT_TRUE(
      storesep::testing::CompareMatrices(V(held.coefficients), V(at(1.3, 12.0).coefficients), 0.0));
  // The unswept roll axis: within its tolerance not flagged, beyond it flagged (held).
  EXPECT_FALSE(
      model.Evaluate(StorePose::FromGrid(0.2, 0.1, 1.0, 1.0, 3.0, 0.4), 0.95).extrapolated);
  EXPECT_TRUE(model.Evaluate(StorePose::FromGrid(0.2, 0.1, 1.0, 1.0, 3.0, 2.0), 0.95).extrapolated);
  // Another Mach than the grid's: flagged.
  EXPECT_TRUE(model.Evaluate(StorePose::FromGrid(0.2, 0.1, 1.0, 1.0, 3.0, 0.0), 1.05).extrapolated);
  // Hold instead of fade, if asked.
  TabulatedInterferenceOptions hold;
  hold.fade_distance[2] = TabulatedInterferenceOptions::kHold;
  const TabulatedInterference held_model(ComputeInterference(f.grid, f.fs).interference, hold);
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      V(held_model.Evaluate(StorePose::FromGrid(0.2, 0.1, 50.0, 1.0, 3.0, 0.0), 0.95).coefficients),
      V(edge.coefficients), 0.0));
}

TEST(InterferenceTest, TabulatedModelRefusesUnusableSets) {
  Fixture f;
  GridSet interference = ComputeInterference(f.grid, f.fs).interference;
  EXPECT_THROW(TabulatedInterference(f.grid, {}, "grid.h5"), GridError);  // total coefficients
  GridSet flight = interference;
  flight.metadata.axis_system = GridAxisSystem::kFlight;
  EXPECT_THROW(TabulatedInterference(flight, {}, "flight.h5"), GridError);
  interference.points.erase(interference.points.begin() + 10);
  try {
    TabulatedInterference(interference, {}, "holey.h5");
    FAIL() << "no error";
  } catch (const GridError& e) {
    EXPECT_EQ(e.path(), "holey.h5");
    EXPECT_NE(std::string(e.what()).find("not a structured product grid"), std::string::npos)
        << e.what();
  }
}

TEST(InterferenceTest, SampledModelEqualsTheGridSetModel) {
  Fixture f;
  const TabulatedInterference from_grid(ComputeInterference(f.grid, f.fs).interference);
  const TabulatedInterference sampled = TabulatedInterference::Sample(
      SmallSchedule(), 0.95,
      [&](const StorePose& p) { return f.field->Interference(p.p_cg_P_ft, p.R_BP); });
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 4.0);
  for (int k = 0; k < 100; ++k) {
    const StorePose pose =
        StorePose::FromGrid(u(rng) * 0.4, u(rng) * 0.1, u(rng), u(rng), u(rng) * 3, 0.0);
    const InterferenceSample a = from_grid.Evaluate(pose, 0.95), b = sampled.Evaluate(pose, 0.95);
    EXPECT_TRUE(storesep::testing::CompareMatrices(V(a.coefficients), V(b.coefficients), 1e-13));
    EXPECT_EQ(a.extrapolated, b.extrapolated);
  }
}

TEST(InterferenceTest, ToPylonAxesRotatesPositionsAndAttitudes) {
  Fixture f;
  // A grid described in flight axes for a pylon pitched 3 deg nose up.
  const Mat3 R_PF = core::Tme(DegToRad(3.0), 0.0, 0.0, core::Sequence::kPitchYawRoll);
  GridSet flight = ToPylonAxes(f.grid, R_PF.transpose());  // pylon -> flight
  flight.metadata.axis_system = GridAxisSystem::kFlight;
  const GridSet back = ToPylonAxes(flight, R_PF);
  ASSERT_EQ(back.points.size(), f.grid.points.size());
  for (std::size_t i = 0; i < back.points.size(); ++i) {
    const GridPoint &a = back.points[i], &b = f.grid.points[i];
    EXPECT_NEAR(a.x_ft, b.x_ft, 1e-12);
    EXPECT_NEAR(a.z_ft, b.z_ft, 1e-12);
    EXPECT_NEAR(a.dtheta_deg, b.dtheta_deg, 1e-10);
    EXPECT_NEAR(a.dpsi_deg, b.dpsi_deg, 1e-10);
  }
  EXPECT_EQ(back.metadata.axis_system, GridAxisSystem::kPylon);
  // Pure pitch relative to the pylon (no yaw, no roll) adds the pylon's 3 deg.
  int checked = 0;
  for (std::size_t i = 0; i < flight.points.size(); ++i) {
    if (f.grid.points[i].dpsi_deg != 0.0) continue;
    EXPECT_NEAR(flight.points[i].dtheta_deg, f.grid.points[i].dtheta_deg + 3.0, 1e-10);
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

}  // namespace
}  // namespace storesep::flowfield
