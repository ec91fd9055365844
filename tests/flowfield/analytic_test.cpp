// The virtual tunnel's analytic fields (analytic.hpp): the documented
// formulas, decay and steep near-carriage gradients, two different shapes,
// attitude dependence, and the TOML loader's errors.
#include "storesep/flowfield/analytic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "support/compare.hpp"

namespace storesep::flowfield {
namespace {

namespace fs = std::filesystem;
using core::DegToRad;
using core::Mat3;
using core::Vec3;
using storesep::testing::kRoundoff;

const std::string kConfig = std::string(STORESEP_DATA_DIR) + "/flowfield/virtual_tunnel.toml";

const AnalyticFieldConfig& Config() {
  static const AnalyticFieldConfig c = LoadAnalyticFieldConfig(kConfig);
  return c;
}

TEST(AnalyticFieldTest, ConfigLoadsBothFieldsAndTheFreeStream) {
  const AnalyticFieldConfig& c = Config();
  ASSERT_EQ(c.fields.size(), 2u);
  ASSERT_TRUE(std::holds_alternative<WingPylonParams>(c.fields.at("wing_pylon")));
  ASSERT_TRUE(std::holds_alternative<FuselageTangentParams>(c.fields.at("fuselage_tangent")));
  EXPECT_DOUBLE_EQ(c.conditions.mach, 0.95);
  EXPECT_DOUBLE_EQ(c.free_stream.crossflow_normal, 3.0);
  const auto& w = std::get<WingPylonParams>(c.fields.at("wing_pylon"));
  EXPECT_DOUBLE_EQ(w.upwash_carriage_deg, 4.0);
  // Slopes default to the free stream's linear slopes at the conditions' Mach.
  EXPECT_DOUBLE_EQ(w.slopes.normal_alpha_per_rad, 6.0);
  EXPECT_DOUBLE_EQ(w.slopes.yaw_beta_per_rad, 2.5);
}

TEST(AnalyticFieldTest, WingPylonAtCarriageIsEquations4And5) {
  const auto field = MakeAnalyticField(Config(), "wing_pylon");
  const auto& p = static_cast<const WingPylonField&>(*field).params();
  const core::Coefficients c = field->Interference(Vec3::Zero(), Mat3::Identity());
  const double da = DegToRad(p.upwash_carriage_deg), db = DegToRad(p.sidewash_carriage_deg);
  // At carriage D = E = X = Y = 1: dCN = C_Na da, dCm = C_ma da + dCm_c, ...
  EXPECT_NEAR(c.CN, 6.0 * da, kRoundoff);
  EXPECT_NEAR(c.Cm, -2.5 * da + p.dpitch_carriage, kRoundoff);
  EXPECT_NEAR(c.CY, -6.0 * db, kRoundoff);
  EXPECT_NEAR(c.Cn, 2.5 * db + p.dyaw_carriage, kRoundoff);
  EXPECT_NEAR(c.Cl, p.droll_carriage, kRoundoff);
  EXPECT_NEAR(c.CA, p.daxial_carriage, kRoundoff);
}

TEST(AnalyticFieldTest, FieldsDecayWithDistanceAndAreSteepNearCarriage) {
  for (const char* name : {"wing_pylon", "fuselage_tangent"}) {
    const auto field = MakeAnalyticField(Config(), name);
    auto C = [&](double z) {
      const auto a = field->Interference(Vec3(0.0, 0.3, z), Mat3::Identity()).ToArray();
      return Eigen::Map<const Eigen::Matrix<double, 6, 1>>(a.data()).eval();
    };
    const double near = C(0.0).cwiseAbs().maxCoeff();
    EXPECT_GT(near, 0.05) << name;
    // Far below the aircraft the interference vanishes: 1 / z^2 for the flow
    // angles, exponentially for the moments.
    EXPECT_LT(C(40.0).cwiseAbs().maxCoeff(), 0.05 * near) << name;
    EXPECT_LT(C(200.0).cwiseAbs().maxCoeff(), 0.002 * near) << name;
    // Fig. 5b: the incremental pitching moment changes fastest at carriage.
    const double h = 1e-4;
    const double slope0 = std::abs(C(h)(4) - C(-h)(4)) / (2 * h);
    const double slope6 = std::abs(C(6.0 + h)(4) - C(6.0 - h)(4)) / (2 * h);
    EXPECT_GT(slope0, 0.1) << name;
    EXPECT_GT(slope0, 5.0 * slope6) << name;
  }
}

TEST(AnalyticFieldTest, TheTwoShapesDiffer) {
  const auto wing = MakeAnalyticField(Config(), "wing_pylon");
  const auto fus = MakeAnalyticField(Config(), "fuselage_tangent");
  // Upwash under the wing, blockage downwash under the fuselage.
  EXPECT_GT(wing->Increments(Vec3::Zero()).dalpha_P_rad, 0.0);
  EXPECT_LT(fus->Increments(Vec3(-2.0, 0.0, 0.0)).dalpha_P_rad, 0.0);
  // The fuselage field is mirror-symmetric in y (sidewash odd, upwash even);
  // the wing pylon's is not.
  const FieldIncrements fp = fus->Increments(Vec3(0.0, 0.8, 1.0)),
                        fm = fus->Increments(Vec3(0.0, -0.8, 1.0));
  EXPECT_NEAR(fp.dalpha_P_rad, fm.dalpha_P_rad, kRoundoff);
  EXPECT_NEAR(fp.dbeta_P_rad, -fm.dbeta_P_rad, kRoundoff);
  EXPECT_GT(std::abs(fp.dbeta_P_rad), 1e-3);
  const FieldIncrements wp = wing->Increments(Vec3(0.0, 0.8, 1.0)),
                        wm = wing->Increments(Vec3(0.0, -0.8, 1.0));
  EXPECT_GT(std::abs(wp.dbeta_P_rad + wm.dbeta_P_rad), 1e-3);
}

TEST(AnalyticFieldTest, FuselageShockIsASteepSmoothStep) {
  const auto field = MakeAnalyticField(Config(), "fuselage_tangent");
  const auto& p = static_cast<const FuselageTangentField&>(*field).params();
  // Along x at z = 1 ft the shock sits at x_s - z cot(mu).
  const double z = 1.0, xs = p.shock_x_ft - z / std::tan(DegToRad(p.shock_angle_deg));
  auto cm = [&](double x) { return field->Increments(Vec3(x, 0.0, z)).dmoment_P.y(); };
  const double step = cm(xs - 5 * p.shock_width_ft) - cm(xs + 5 * p.shock_width_ft);
  const double decay = 1.0 / (1.0 + (z / p.shock_decay_ft) * (z / p.shock_decay_ft));
  EXPECT_NEAR(step, p.shock_dpitch * decay, 2e-3);
  // Steepest at the shock: slope = step / (2 w) there.
  const double h = 1e-5;
  // dS/dx = -sech^2(0) / (2 w) at the shock.
  EXPECT_NEAR((cm(xs + h) - cm(xs - h)) / (2 * h), -p.shock_dpitch * decay / (2 * p.shock_width_ft),
              1e-6);
}

TEST(AnalyticFieldTest, RollingTheStoreRotatesTheFlowAnglesIntoBodyAxes) {
  const auto field = MakeAnalyticField(Config(), "wing_pylon");
  const Vec3 p(0.2, 0.1, 0.5);
  const FieldIncrements inc = field->Increments(p);
  // Rolled 90 deg right: the upwash appears as sideslip, the sidewash as -alpha.
  const Mat3 R_BP = core::Tme(0.0, 0.0, DegToRad(90.0), core::Sequence::kEuler);
  const core::Coefficients c = field->Interference(p, R_BP);
  EXPECT_NEAR(c.CY, -6.0 * inc.dalpha_P_rad, 1e-12);
  EXPECT_NEAR(c.CN, 6.0 * -inc.dbeta_P_rad, 1e-12);
  // And the pylon-axis moment vector rotates with it: Cm_P appears about -Z_B.
  EXPECT_NEAR(c.Cn, 2.5 * inc.dalpha_P_rad - inc.dmoment_P.y(), 1e-12);
}

TEST(AnalyticFieldTest, StaticAnglesFollowTheAircraftAlphaAndIncidence) {
  FlowConditions c;
  c.aircraft_alpha_deg = 2.0;
  c.incidence_pitch_deg = 1.0;
  double a = 0, b = 0;
  c.StaticAngles(Mat3::Identity(), &a, &b);
  EXPECT_NEAR(a, DegToRad(3.0), kRoundoff);
  EXPECT_NEAR(b, 0.0, kRoundoff);
  // Store yawed 4 deg nose right relative to the pylon: beta = -4 deg.
  c.StaticAngles(core::Tme(DegToRad(4.0), 0.0, 0.0, core::Sequence::kEuler), &a, &b);
  EXPECT_NEAR(core::RadToDeg(b), -4.0 * std::cos(DegToRad(3.0)), 1e-3);
}

TEST(AnalyticFieldTest, AeroSourceIsFreeStreamPlusField) {
  FlowFieldSourceSpec spec;
  spec.field_config = kConfig;
  spec.field = "fuselage_tangent";
  const auto source = MakeFlowFieldAeroSource(spec);
  EXPECT_EQ(source->Label(), "model");
  core::AeroQuery q;
  q.mach = 0.95;
  q.alpha_rad = DegToRad(3.0);
  q.beta_rad = DegToRad(-1.0);
  q.p_cg_P_ft = Vec3(0.5, 0.2, 1.5);
  q.R_BP = core::Tme(0.05, 0.1, 0.2, core::Sequence::kEuler);
  const core::AeroSample s = source->Evaluate(q);
  const FinnedStoreFreeStream fs(Config().free_stream);
  const auto field = MakeAnalyticField(Config(), "fuselage_tangent");
  const core::Coefficients expected = fs.Evaluate(q.alpha_rad, q.beta_rad, q.mach).coefficients +
                                      field->Interference(q.p_cg_P_ft, q.R_BP);
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      Eigen::Map<const Eigen::Matrix<double, 6, 1>>(s.coefficients.ToArray().data()),
      Eigen::Map<const Eigen::Matrix<double, 6, 1>>(expected.ToArray().data()), kRoundoff));
  EXPECT_FALSE(s.extrapolated);
  // "none": the free stream alone.
  spec.field = "none";
  const core::AeroSample f = MakeFlowFieldAeroSource(spec)->Evaluate(q);
  EXPECT_EQ(f.coefficients.CN, fs.Evaluate(q.alpha_rad, q.beta_rad, q.mach).coefficients.CN);
}

// ---------------------------------------------------------------------------
// The loader's errors name the file, the key and the line.

fs::path WriteConfig(const std::string& name, const std::string& text) {
  const fs::path path = fs::temp_directory_path() / ("storesep_flowfield_" + name + ".toml");
  std::ofstream(path) << text;
  return path;
}

::testing::AssertionResult ConfigError(const std::string& text, const std::string& key, int line,
                                       const std::string& detail) {
  const fs::path path = WriteConfig(key.empty() ? "parse" : key, text);
  try {
    LoadAnalyticFieldConfig(path.string());
  } catch (const FieldConfigError& e) {
    const std::string what = e.what();
    if (e.path() != path.string() || e.key() != key || e.line() != line ||
        what.find(detail) == std::string::npos || what.find(path.string()) == std::string::npos) {
      return ::testing::AssertionFailure()
             << "wrong error: " << what << " (key '" << e.key() << "', line " << e.line() << ")";
    }
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "no error";
}

TEST(AnalyticFieldTest, ConfigErrorsNameFileKeyAndLine) {
  EXPECT_TRUE(
      ConfigError("[conditions]\nmach = 0.95\nmahc = 1.0\n", "conditions.mahc", 3, "unknown key"));
  EXPECT_TRUE(ConfigError("[free_stream]\naxial0 = \"0.3\"\n", "free_stream.axial0", 2,
                          "expected a number, got a string"));
  EXPECT_TRUE(ConfigError("[fields.w]\nshape = \"wing_pylon\"\n\nupwash_decay_ft = -2.0\n",
                          "fields.w.upwash_decay_ft", 4, "must be > 0"));
  EXPECT_TRUE(ConfigError("[fields.w]\nshape = \"delta_wing\"\n", "fields.w.shape", 2,
                          "unknown shape 'delta_wing'"));
  EXPECT_TRUE(
      ConfigError("[fields.w]\nupwash_carriage_deg = 1.0\n", "fields.w.shape", 1, "missing"));
  EXPECT_TRUE(ConfigError("[tunnel]\nq = 1\n", "tunnel", 1, "unknown key"));
  EXPECT_TRUE(ConfigError("[conditions]\nmach = = 0.9\n", "", 2, ""));
  try {
    MakeAnalyticField(Config(), "wing");
    FAIL() << "no error";
  } catch (const FieldConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("the file has: fuselage_tangent, wing_pylon"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace storesep::flowfield
