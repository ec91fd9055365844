// Rig setup and virtual-tunnel files.
#include "storesep/rig/setup.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "rig/rig_support.hpp"

namespace storesep::rig {
namespace {

using ::testing::HasSubstr;

std::string Write(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("storesep-rig-setup-" + name);
  std::ofstream(path) << text;
  return path.string();
}

std::string Sample() {
  std::ifstream in(testing::RigData("vt_finned_store.toml"));
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(Setup, SampleFilesLoad) {
  const VirtualTunnelConfig vt = LoadVirtualTunnel(testing::RigData("vt_finned_store.toml"));
  EXPECT_EQ(vt.setup.sting.roll_mechanism_offset_in, 0.0);
  EXPECT_EQ(vt.setup.tunnel.aircraft.size(), 3u);
  EXPECT_EQ(vt.setup.limits.positive[3], 43.0);  // Section 3.7: pitch +43.0 deg
  EXPECT_EQ(vt.setup.limits.negative[2], -14.8);
  EXPECT_TRUE(vt.drives.positioning_error);
  EXPECT_THAT(vt.field_config, HasSubstr("flowfield/virtual_tunnel.toml"));
  const VirtualTunnelConfig ideal = LoadVirtualTunnel(testing::RigData("vt_ideal.toml"));
  EXPECT_TRUE(ideal.setup.sting.deflection.AllZero());
  EXPECT_EQ(ideal.scatter_sigma.FN_lb, 0.0);
  EXPECT_GT(ideal.setup.limits.positive[0], 1e5);
  // The client's view ignores [virtual_tunnel].
  const RigSetup s = LoadRigSetup(testing::RigData("vt_finned_store.toml"));
  EXPECT_EQ(s.touch.rig.z_in, -6.0);
  EXPECT_EQ(s.balance.static_limit.Mm_inlb, 15.0);
}

TEST(Setup, MistakesNameFileLineAndKey) {
  std::string text = Sample();
  text.replace(text.find("x_bf_in = 2.6"), 13, "x_bf_in = \"2.6\"");
  text.replace(text.find("radius_in = 0.2"), 15, "radius_inn = 0.2");
  const std::string path = Write("bad.toml", text);
  try {
    LoadVirtualTunnel(path);
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr(path + ":24: model.x_bf_in: must be a number"));
    EXPECT_THAT(e.what(), HasSubstr("sting.radius_inn: unknown key"));
  }
  // Impossible values and missing tables.
  std::string t2 = Sample();
  t2.replace(t2.find("scale = 0.05"), 12, "scale = -0.05");
  try {
    LoadRigSetup(Write("bad2.toml", t2));
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr("model.scale must be > 0"));
  }
  try {
    LoadRigSetup(Write("empty.toml", "title = \"x\"\n"));
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr("store_reference: required table is missing"));
  }
  // Mode names: the known ones read, another is named with its key.
  std::string t3 = Sample();
  t3.replace(t3.find("kinematics = \"exact\""), 20, "kinematics = \"report\"");
  t3.replace(t3.find("mode = \"fixed\""), 14, "mode = \"adaptive\"");
  const RigSetup modes = LoadRigSetup(Write("modes.toml", t3));
  EXPECT_EQ(modes.loop.kinematics, KinematicsMode::kReport);
  EXPECT_EQ(modes.loop.prediction.mode, PredictionMode::kAdaptive);
  t3.replace(t3.find("kinematics = \"report\""), 21, "kinematics = \"exakt\"");
  try {
    LoadRigSetup(Write("bad3.toml", t3));
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr("loop.kinematics: 'exakt' is not \"exact\" or \"report\""));
  }
  EXPECT_THROW(LoadRigSetup("/no/such/file.toml"), SetupError);
  try {
    LoadRigSetup(Write("syntax.toml", "title = \n"));
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(e.what(), HasSubstr("TOML syntax error"));
  }
}

}  // namespace
}  // namespace storesep::rig
