// The synthetic data of data/grids/ (synthetic.hpp, made by
// storesep_make_synthetic_data): labelled synthetic, structured, reproduced
// bit for bit by the library from the config and seed in its description, and
// scattered with the stated sigma.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "storesep/flowfield/interference.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::flowfield {
namespace {

const std::string kData = STORESEP_DATA_DIR;
constexpr std::uint64_t kSeed = 20240605;  // the tool's default, named in each file's description

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

::testing::AssertionResult SamePoints(const GridSet& a, const GridSet& b) {
  if (a.points.size() != b.points.size()) return ::testing::AssertionFailure() << "sizes differ";
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    for (std::size_t c = 0; c < kNumGridColumns; ++c) {
      const auto col = static_cast<GridColumn>(c);
      if (!SameBits(GridValue(a.points[i], col), GridValue(b.points[i], col))) {
        return ::testing::AssertionFailure()
               << "row " << i + 1 << " column " << kGridColumns[c].name;
      }
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(SyntheticDataTest, ShippedSetsAreLabelledSyntheticAndStructured) {
  const GridSet free_air = ReadGridSet(kData + "/grids/finned_store_free_air.h5");
  EXPECT_TRUE(free_air.metadata.synthetic);
  EXPECT_TRUE(free_air.metadata.free_air);
  EXPECT_NE(free_air.metadata.description.find("synthetic"), std::string::npos);
  EXPECT_NE(free_air.metadata.description.find("seed 20240605"), std::string::npos);
  EXPECT_TRUE(Coverage(free_air).structured);
  for (const char* name : {"wing_pylon", "fuselage_tangent"}) {
    for (const char* kind : {"_grid.h5", "_interference.h5"}) {
      const GridSet g = ReadGridSet(kData + "/grids/" + name + kind);
      EXPECT_TRUE(g.metadata.synthetic) << name << kind;
      EXPECT_FALSE(g.metadata.free_air);
      EXPECT_EQ(g.metadata.axis_system, GridAxisSystem::kPylon);
      EXPECT_EQ(g.metadata.content, std::string(kind) == "_grid.h5" ? GridContent::kCoefficients
                                                                    : GridContent::kInterference);
      EXPECT_NE(g.metadata.description.find(name), std::string::npos);
      const GridCoverage cov = Coverage(g);
      EXPECT_TRUE(cov.structured) << cov.structure_problem;
      EXPECT_EQ(cov.swept_structure_axes().size(), 6u);
    }
  }
}

TEST(SyntheticDataTest, TheLibraryReproducesTheShippedFilesBitForBit) {
  // The config path as the tool was given it (docs/flowfield.md) is part of
  // the description; the points must be identical.
  const AnalyticFieldConfig config =
      LoadAnalyticFieldConfig(kData + "/flowfield/virtual_tunnel.toml");
  const SyntheticData data = MakeSyntheticData(config, kSeed);
  EXPECT_TRUE(SamePoints(data.free_air, ReadGridSet(kData + "/grids/finned_store_free_air.h5")));
  for (const auto& [name, grid] : data.grids) {
    EXPECT_TRUE(SamePoints(grid, ReadGridSet(kData + "/grids/" + name + "_grid.h5"))) << name;
    EXPECT_TRUE(SamePoints(data.interference.at(name),
                           ReadGridSet(kData + "/grids/" + name + "_interference.h5")))
        << name;
  }
}

TEST(SyntheticDataTest, ScatterHasTheStatedSigma) {
  const AnalyticFieldConfig config =
      LoadAnalyticFieldConfig(kData + "/flowfield/virtual_tunnel.toml");
  const GridSet grid = ReadGridSet(kData + "/grids/wing_pylon_grid.h5");
  const FinnedStoreFreeStream fs(config.free_stream);
  const auto field = MakeAnalyticField(config, "wing_pylon");
  std::array<double, 6> sum2{};
  for (const GridPoint& p : grid.points) {
    const StorePose pose =
        StorePose::FromGrid(p.x_ft, p.y_ft, p.z_ft, p.dpsi_deg, p.dtheta_deg, p.dphi_deg);
    double a = 0, b = 0;
    config.conditions.StaticAngles(pose.R_BP, &a, &b);
    const auto truth =
        (fs.Evaluate(a, b, p.mach).coefficients + field->Interference(pose.p_cg_P_ft, pose.R_BP))
            .ToArray();
    const auto got = p.coefficients.ToArray();
    for (int c = 0; c < 6; ++c) sum2[c] += (got[c] - truth[c]) * (got[c] - truth[c]);
  }
  const ScatterSigma s;
  const std::array<double, 6> sigma = {s.CN, s.CY, s.CA, s.Cl, s.Cm, s.Cn};
  for (int c = 0; c < 6; ++c) {
    const double rms = std::sqrt(sum2[c] / grid.points.size());
    // 1080 samples: the sample sigma is within 3 standard errors (3 / sqrt(2 n) = 6.5 %).
    EXPECT_NEAR(rms / sigma[c], 1.0, 0.065) << core::kCoefficientNames[c];
  }
}

TEST(SyntheticDataTest, GaussianNoiseIsReproducibleAndStandard) {
  GaussianNoise a(42), b(42);
  double sum = 0, sum2 = 0;
  constexpr int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = a.Next();
    ASSERT_EQ(x, b.Next());
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.01);    // 4.5 standard errors
  EXPECT_NEAR(sum2 / n, 1.0, 0.015);  // 4.7 standard errors
}

}  // namespace
}  // namespace storesep::flowfield
