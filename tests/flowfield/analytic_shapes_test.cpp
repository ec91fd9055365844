// The issue-15 analytic fields (analytic.hpp, analytic_shapes.cpp): each
// shape's formula against an independent hand evaluation or a limiting case
// (the vortex's circulation and far-field 1/r law, the cruciform terms' 90-deg
// period, the shock's step), the held-out field finite and smooth, and the
// loader's errors for the new keys.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "support/compare.hpp"

namespace storesep::flowfield {
namespace {

namespace fs = std::filesystem;
using core::DegToRad;
using core::Mat3;
using core::Vec3;
using storesep::testing::kRoundoff;

const std::string kConfig = std::string(STORESEP_DATA_DIR) + "/flowfield/issue15_fields.toml";
const std::string kHeldOut = std::string(STORESEP_DATA_DIR) + "/flowfield/held_out.toml";

const AnalyticFieldConfig& Config() {
  static const AnalyticFieldConfig c = LoadAnalyticFieldConfig(kConfig);
  return c;
}

Eigen::Matrix<double, 6, 1> V(const core::Coefficients& c) {
  return Eigen::Map<const Eigen::Matrix<double, 6, 1>>(c.ToArray().data());
}

Mat3 Attitude(double psi_deg, double theta_deg, double phi_deg) {
  return core::Tme(DegToRad(psi_deg), DegToRad(theta_deg), DegToRad(phi_deg),
                   core::Sequence::kEuler);
}

fs::path WriteConfig(const std::string& name, const std::string& text) {
  const fs::path path = fs::temp_directory_path() / ("storesep_shapes_" + name + ".toml");
  std::ofstream(path) << text;
  return path;
}

TEST(AnalyticShapesTest, ConfigsLoadTheFourShapes) {
  const AnalyticFieldConfig& c = Config();
  ASSERT_EQ(c.fields.size(), 3u);
  EXPECT_TRUE(std::holds_alternative<VortexParams>(c.fields.at("vortex")));
  EXPECT_TRUE(std::holds_alternative<CruciformRollParams>(c.fields.at("cruciform_roll")));
  EXPECT_TRUE(std::holds_alternative<ShockLineParams>(c.fields.at("shock_line")));
  const AnalyticFieldConfig h = LoadAnalyticFieldConfig(kHeldOut);
  ASSERT_EQ(h.fields.size(), 1u);
  EXPECT_TRUE(std::holds_alternative<WakeDeficitParams>(h.fields.at("wake_deficit")));
  // The factory builds each shape's class.
  EXPECT_NE(dynamic_cast<const VortexField*>(MakeAnalyticField(c, "vortex").get()), nullptr);
  EXPECT_NE(dynamic_cast<const CruciformRollField*>(MakeAnalyticField(c, "cruciform_roll").get()),
            nullptr);
  EXPECT_NE(dynamic_cast<const ShockLineField*>(MakeAnalyticField(c, "shock_line").get()), nullptr);
  EXPECT_NE(dynamic_cast<const WakeDeficitField*>(MakeAnalyticField(h, "wake_deficit").get()),
            nullptr);
}

// ---------------------------------------------------------------------------
// vortex

struct Swirl {
  double vy, vz;  ///< perturbation velocity / U, Y_P and Z_P
};
Swirl SwirlAt(const AnalyticField& f, const Vec3& p) {
  const FieldIncrements inc = f.Increments(p);
  return {-inc.dbeta_P_rad, -inc.dalpha_P_rad};  // dalpha = -v_z, dbeta = -v_y
}

TEST(AnalyticShapesTest, VortexSwirlFallsAsOneOverRWithItsCirculation) {
  const auto field = MakeAnalyticField(Config(), "vortex");
  const VortexParams& p = static_cast<const VortexField&>(*field).params();
  const double G = p.circulation_ft, rc = p.core_radius_ft;
  // Far field (exp(-s) below 1e-40): speed G / (2 pi r), tangential, for any
  // direction from the axis; the relative error is the core's exp(-s).
  for (const double r : {10.0, 20.0, 40.0}) {
    for (const double t_deg : {0.0, 70.0, 135.0, 250.0}) {
      const double ry = r * std::cos(DegToRad(t_deg)), rz = r * std::sin(DegToRad(t_deg));
      const Swirl v = SwirlAt(*field, Vec3(0.3, p.vortex_y_ft + ry, p.vortex_z_ft + rz));
      EXPECT_NEAR(std::hypot(v.vy, v.vz) * 2.0 * std::numbers::pi * r / G, 1.0, 1e-12) << r;
      EXPECT_NEAR(v.vy * ry + v.vz * rz, 0.0, 1e-14) << "not tangential at r " << r;
      // Right-handed about +X_P: e_X x r.
      EXPECT_GT(G * (ry * v.vz - rz * v.vy), 0.0);
    }
  }
  // Circulation round circles of radius R: G (1 - exp(-R^2 / rc^2))
  // (trapezoid rule on a periodic integrand: exact to round-off with 64 points).
  for (const double R : {0.3 * rc, rc, 2.5 * rc}) {
    constexpr int kN = 64;
    double circulation = 0.0;
    for (int k = 0; k < kN; ++k) {
      const double t = 2.0 * std::numbers::pi * k / kN;
      const double ry = R * std::cos(t), rz = R * std::sin(t);
      const Swirl v = SwirlAt(*field, Vec3(0.0, p.vortex_y_ft + ry, p.vortex_z_ft + rz));
      circulation += (v.vy * -rz + v.vz * ry) * 2.0 * std::numbers::pi / kN;  // v . dl
    }
    EXPECT_NEAR(circulation, G * (1.0 - std::exp(-R * R / (rc * rc))), 1e-12) << R;
  }
  // Solid-body rotation on the axis: speed / r -> G / (2 pi rc^2).
  const double r = 1e-5 * rc;
  const Swirl v = SwirlAt(*field, Vec3(0.0, p.vortex_y_ft + r, p.vortex_z_ft));
  EXPECT_NEAR(std::hypot(v.vy, v.vz) / r, G / (2.0 * std::numbers::pi * rc * rc), 1e-9);
}

TEST(AnalyticShapesTest, VortexAtAPointByHand) {
  const auto field = MakeAnalyticField(Config(), "vortex");
  const VortexParams& p = static_cast<const VortexField&>(*field).params();
  // y = 0.5, z = 6 ft: r = (0.5 - y_v, 6 - z_v).
  const double ry = 0.5 - p.vortex_y_ft, rz = 6.0 - p.vortex_z_ft, r2 = ry * ry + rz * rz;
  const double rc2 = p.core_radius_ft * p.core_radius_ft;
  const double K = p.circulation_ft / (2.0 * std::numbers::pi * r2) * (1.0 - std::exp(-r2 / rc2));
  const double H =
      (p.vortex_y_ft * p.vortex_y_ft + p.vortex_z_ft * p.vortex_z_ft + rc2) / (r2 + rc2);
  const double da = -K * ry, db = K * rz;
  const core::Coefficients c = field->Interference(Vec3(-0.7, 0.5, 6.0), Mat3::Identity());
  EXPECT_NEAR(c.CN, p.slopes.normal_alpha_per_rad * da, 1e-14);
  EXPECT_NEAR(c.CY, p.slopes.side_beta_per_rad * db, 1e-14);
  EXPECT_NEAR(c.Cm, p.slopes.pitch_alpha_per_rad * da + p.dpitch_vortex * H, 1e-14);
  EXPECT_NEAR(c.Cn, p.slopes.yaw_beta_per_rad * db + p.dyaw_vortex * H, 1e-14);
  EXPECT_NEAR(c.Cl, p.droll_vortex * H, 1e-14);
  EXPECT_EQ(c.CA, 0.0);
  // The moments are the configured increments at carriage.
  const FieldIncrements at_carriage = field->Increments(Vec3::Zero());
  EXPECT_NEAR(at_carriage.dmoment_P.x(), p.droll_vortex, kRoundoff);
  // Independent of x (a line vortex along X_P).
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      V(field->Interference(Vec3(3.0, 0.5, 6.0), Mat3::Identity())), V(c), 0.0));
}

// ---------------------------------------------------------------------------
// cruciform_roll

TEST(AnalyticShapesTest, CruciformRollTermsRepeatEvery90DegOfRoll) {
  const auto field = MakeAnalyticField(Config(), "cruciform_roll");
  const auto& f = static_cast<const CruciformRollField&>(*field);
  const Vec3 p(0.3, 0.4, 1.2);
  for (const double phi_deg : {-37.0, 0.0, 5.0, 17.0, 61.0}) {
    const double phi = DegToRad(phi_deg);
    const core::Coefficients a = f.RollTerms(p, phi);
    for (const int k : {-2, -1, 1, 2, 3}) {
      EXPECT_TRUE(storesep::testing::CompareMatrices(
          V(f.RollTerms(p, phi + k * std::numbers::pi / 2.0)), V(a), 1e-15))
          << phi_deg << " + " << 90 * k;
    }
    // Mirror: the sin 4 phi terms (Cl's divergence, CY, Cn) are odd, the rest even.
    const core::Coefficients m = f.RollTerms(p, -phi);
    EXPECT_NEAR(m.CY, -a.CY, 1e-15);
    EXPECT_NEAR(m.Cn, -a.Cn, 1e-15);
    EXPECT_NEAR(m.CN, a.CN, 1e-15);
    EXPECT_NEAR(m.Cm, a.Cm, 1e-15);
  }
  // Not 45-deg periodic: the terms are not a rotation's 2-phi harmonics only.
  EXPECT_GT(std::abs(f.RollTerms(p, DegToRad(10.0)).Cl - f.RollTerms(p, DegToRad(55.0)).Cl), 1e-3);
}

TEST(AnalyticShapesTest, CruciformRollTermsByHandAndOnTopOfTheCommonForm) {
  const auto field = MakeAnalyticField(Config(), "cruciform_roll");
  const auto& f = static_cast<const CruciformRollField&>(*field);
  const CruciformRollParams& p = f.params();
  const Vec3 pos(-0.4, 0.6, 1.5);
  // g = l_f d(dbeta_P)/dz, by a central difference (error O(h^2) ~ 1e-11).
  const double h = 1e-4;
  const double g = p.fin_span_ft *
                   (f.Increments(pos + Vec3(0, 0, h)).dbeta_P_rad -
                    f.Increments(pos - Vec3(0, 0, h)).dbeta_P_rad) /
                   (2.0 * h);
  const double da = f.Increments(pos).dalpha_P_rad;
  const double E_phi = 2.0 / (1.0 + std::exp(pos.z() / p.roll_divergence_decay_ft));
  const double phi = DegToRad(7.0);
  const core::Coefficients c = f.RollTerms(pos, phi);
  EXPECT_NEAR(
      c.Cl, p.roll_divergence * std::sin(4 * phi) * E_phi + p.roll_gradient * std::cos(4 * phi) * g,
      1e-10);
  EXPECT_NEAR(c.CN, p.normal_roll4 * std::pow(std::sin(2 * phi), 2) * da, 1e-15);
  EXPECT_NEAR(c.CY, p.side_roll4 * std::sin(4 * phi) * da, 1e-15);
  EXPECT_EQ(c.CA, 0.0);
  // At zero roll only the fins' gradient term remains.
  const core::Coefficients c0 = f.RollTerms(pos, 0.0);
  EXPECT_NEAR(c0.Cl, p.roll_gradient * g, 1e-10);
  EXPECT_EQ(c0.CN, 0.0);
  EXPECT_EQ(c0.CY, 0.0);
  // The interference is the common form plus the terms at the pose's roll.
  const Mat3 R_BP = Attitude(2.0, 5.0, 7.0);
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      V(f.Interference(pos, R_BP)), V(f.AnalyticField::Interference(pos, R_BP) + c), 1e-14));
  // ... through the InterferenceModel interface too.
  EXPECT_TRUE(storesep::testing::CompareMatrices(
      V(f.Evaluate(StorePose::FromMatrix(pos, R_BP), 0.95).coefficients),
      V(f.Interference(pos, R_BP)), 0.0));
  // The rolling moment grows with roll (C_l4 > 0) up to 22.5 deg.
  double last = f.RollTerms(pos, 0.0).Cl;
  for (double deg = 2.0; deg <= 20.0; deg += 2.0) {
    const double now = f.RollTerms(pos, DegToRad(deg)).Cl;
    EXPECT_GT(now, last) << deg;
    last = now;
  }
}

// ---------------------------------------------------------------------------
// shock_line

TEST(AnalyticShapesTest, ShockLineStepAcrossTheObliqueFront) {
  // The step alone: no carriage field.
  const fs::path path =
      WriteConfig("shock",
                  "[fields.s]\nshape = \"shock_line\"\nupwash_carriage_deg = 0.0\n"
                  "dpitch_carriage = 0.0\nshock_x_ft = 0.5\nshock_z_ft = 6.0\n"
                  "shock_angle_deg = 50.0\nshock_width_ft = 0.1\nshock_span_ft = 4.0\n"
                  "shock_dalpha_deg = 2.0\nshock_dpitch = -0.25\nshock_daxial = 0.05\n");
  const AnalyticFieldConfig cfg = LoadAnalyticFieldConfig(path.string());
  const auto field = MakeAnalyticField(cfg, "s");
  const ShockLineParams& p = static_cast<const ShockLineField&>(*field).params();
  const double mu = DegToRad(p.shock_angle_deg);
  const Vec3 normal(std::sin(mu), 0.0, std::cos(mu));  // towards d > 0: ahead of the front
  const Vec3 along(-std::cos(mu), 0.0, std::sin(mu));  // down the front, running aft
  for (const double s : {-3.0, 0.0, 2.0, 8.0}) {
    const Vec3 on = Vec3(p.shock_x_ft, 0.0, p.shock_z_ft) + s * along;
    // On the front S = 1/2; 10 widths either side S = 1 (behind) and 0 to
    // within 1 - tanh(10) = 4e-9.
    const core::Coefficients mid = field->Interference(on, Mat3::Identity());
    const core::Coefficients behind =
        field->Interference(on - 10.0 * p.shock_width_ft * normal, Mat3::Identity());
    const core::Coefficients ahead =
        field->Interference(on + 10.0 * p.shock_width_ft * normal, Mat3::Identity());
    const double da = DegToRad(p.shock_dalpha_deg);
    constexpr double kTail = 1e-8;  // 2 (1 - tanh 10) times the largest step
    EXPECT_NEAR(behind.CN - ahead.CN, p.slopes.normal_alpha_per_rad * da, kTail) << s;
    EXPECT_NEAR(behind.Cm - ahead.Cm, p.slopes.pitch_alpha_per_rad * da + p.shock_dpitch, kTail);
    EXPECT_NEAR(behind.CA - ahead.CA, p.shock_daxial, kTail);
    EXPECT_NEAR(mid.CN, 0.5 * p.slopes.normal_alpha_per_rad * da, 1e-14);
    EXPECT_NEAR(ahead.CN, 0.0, kTail);
    // One width ahead: S = (1 - tanh 1) / 2.
    const core::Coefficients w1 =
        field->Interference(on + p.shock_width_ft * normal, Mat3::Identity());
    EXPECT_NEAR(w1.Cm,
                0.5 * (1.0 - std::tanh(1.0)) * (p.slopes.pitch_alpha_per_rad * da + p.shock_dpitch),
                1e-14);
  }
  // Laterally the step falls as 1 / (1 + (y / l_y)^2).
  const Vec3 behind(p.shock_x_ft - 2.0, p.shock_span_ft, p.shock_z_ft);
  EXPECT_NEAR(field->Interference(behind, Mat3::Identity()).CA, 0.5 * p.shock_daxial, 1e-12);
}

// ---------------------------------------------------------------------------
// wake_deficit (held out: only finite and smooth, and its formula at a point)

TEST(AnalyticShapesTest, HeldOutFieldIsFiniteAndSmooth) {
  const AnalyticFieldConfig cfg = LoadAnalyticFieldConfig(kHeldOut);
  const auto field = MakeAnalyticField(cfg, "wake_deficit");
  // Finite over a box far beyond any trajectory, all attitudes.
  for (double x = -10.0; x <= 10.0; x += 2.5) {
    for (double y = -10.0; y <= 10.0; y += 2.5) {
      for (double z = -0.5; z <= 40.0; z += 2.5) {
        for (const double a : {-170.0, -30.0, 0.0, 19.0, 90.0}) {
          const auto c = V(field->Interference(Vec3(x, y, z), Attitude(a / 3, a / 2, a)));
          ASSERT_TRUE(c.allFinite()) << x << " " << y << " " << z << " " << a;
        }
      }
    }
  }
  // Smooth: along lines through the wake and across the upwash reversal the
  // central second difference converges as h^2 (C2 at least): halving h
  // changes it by far less than it is.
  const Mat3 R_BP = Attitude(3.0, 12.0, 6.0);
  for (const Vec3& dir : {Vec3(0, 0, 1), Vec3(0, 1, 0), Vec3(1, 1, 1).normalized()}) {
    for (const Vec3& p0 :
         {Vec3(0, 0, 3), Vec3(0.5, 1.0, 7.0), Vec3(0, 1.5, 12.0), Vec3(-1, 4, 16)}) {
      auto f = [&](double t) { return V(field->Interference(p0 + t * dir, R_BP)); };
      auto second = [&](double h) { return ((f(h) - 2.0 * f(0.0) + f(-h)) / (h * h)).eval(); };
      const auto d1 = second(1e-2), d2 = second(5e-3);
      EXPECT_LT((d1 - d2).cwiseAbs().maxCoeff(), 1e-3 * std::max(1.0, d2.cwiseAbs().maxCoeff()))
          << p0.transpose();
    }
  }
  // The deficit term at the wake centre, pitched 10 deg: -delta_0 C_Na sin(10 deg) on top.
  const auto& w = static_cast<const WakeDeficitField&>(*field);
  const Vec3 centre(0.0, w.params().wake_y_ft, w.params().wake_z_ft);
  const Mat3 pitched = Attitude(0.0, 10.0, 0.0);
  EXPECT_NEAR(w.Deficit(centre), w.params().wake_deficit, kRoundoff);
  EXPECT_NEAR(
      w.Interference(centre, pitched).CN - w.AnalyticField::Interference(centre, pitched).CN,
      -w.params().wake_deficit * w.slopes().normal_alpha_per_rad * std::sin(DegToRad(10.0)), 1e-14);
}

// ---------------------------------------------------------------------------
// Loader errors for the new shapes.

::testing::AssertionResult ConfigError(const std::string& name, const std::string& text,
                                       const std::string& key, int line,
                                       const std::string& detail) {
  const fs::path path = WriteConfig(name, text);
  try {
    LoadAnalyticFieldConfig(path.string());
  } catch (const FieldConfigError& e) {
    const std::string what = e.what();
    if (e.path() != path.string() || e.key() != key || e.line() != line ||
        what.find(detail) == std::string::npos) {
      return ::testing::AssertionFailure()
             << "wrong error: " << what << " (key '" << e.key() << "', line " << e.line() << ")";
    }
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "no error";
}

TEST(AnalyticShapesTest, ConfigErrorsNameFileKeyAndLine) {
  EXPECT_TRUE(ConfigError("unknown", "[fields.v]\nshape = \"vortex\"\ncirculation = 2.0\n",
                          "fields.v.circulation", 3, "unknown key (known here: circulation_ft"));
  EXPECT_TRUE(ConfigError("core", "[fields.v]\nshape = \"vortex\"\n\ncore_radius_ft = 0.0\n",
                          "fields.v.core_radius_ft", 4, "must be > 0 (got 0)"));
  EXPECT_TRUE(ConfigError("width", "[fields.s]\nshape = \"shock_line\"\nshock_width_ft = -0.1\n",
                          "fields.s.shock_width_ft", 3, "must be > 0"));
  EXPECT_TRUE(ConfigError("fin", "[fields.c]\nshape = \"cruciform_roll\"\nfin_span_ft = 0\n",
                          "fields.c.fin_span_ft", 3, "must be > 0"));
  EXPECT_TRUE(ConfigError("wake", "[fields.w]\nshape = \"wake_deficit\"\nwake_radius_ft = \"4\"\n",
                          "fields.w.wake_radius_ft", 3, "expected a number, got a string"));
  EXPECT_TRUE(ConfigError("shape", "[fields.w]\nshape = \"vortx\"\n", "fields.w.shape", 2,
                          "unknown shape 'vortx' (known: wing_pylon, fuselage_tangent, vortex, "
                          "cruciform_roll, shock_line, wake_deficit)"));
}

}  // namespace
}  // namespace storesep::flowfield
