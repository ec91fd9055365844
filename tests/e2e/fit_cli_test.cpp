// End-to-end tests of `storesep fit` (issue 6): a fit of a small synthetic
// grid writes a self-contained model file whose --json summary reports, per
// coefficient, the RMS residual, the cross-validated RMS, the noise estimate
// and the outliers; a deck that names the model file runs against it; bad
// input (missing file, a grid given as the free stream, free-air data given
// as the grid) exits with code 2 naming the file, writing nothing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include "storesep/flowfield/grid_set.hpp"
#include "support/cli.hpp"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using storesep::testing::Storesep;

const std::string kData = STORESEP_DATA_DIR;
const std::string kFreeAir = kData + "/grids/finned_store_free_air.h5";

class FitCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("storesep-fit-cli-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  /// The shipped wing/pylon grid (total coefficients, scatter sigma CN 0.010,
  /// docs/flowfield.md) cut to zero yaw and roll and z <= 4 ft: 3 x 3 x 7 x 5
  /// = 315 points, a fit of a second or so.
  std::string SmallGrid() const {
    storesep::flowfield::GridSet g =
        storesep::flowfield::ReadGridSet(kData + "/grids/wing_pylon_grid.h5");
    std::erase_if(g.points, [](const storesep::flowfield::GridPoint& p) {
      return p.dpsi_deg != 0.0 || p.dphi_deg != 0.0 || p.z_ft > 4.0;
    });
    storesep::flowfield::WriteGridSet(g, Path("grid.h5"));
    return Path("grid.h5");
  }
  fs::path dir_;
};

/// The number after "key": inside the JSON object of coefficient `c` (-1 if
/// there is none).
double JsonField(const std::string& json, const std::string& c, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + c + "\":\\{([^}]*)"))) return -1.0;
  const std::string object = m[1];
  if (!std::regex_search(object, m, std::regex("\"" + key + "\":([-0-9.eE+]+)"))) return -1.0;
  return std::stod(m[1]);
}

TEST_F(FitCliTest, FitWritesAModelThatADeckRunsAgainst) {
  const auto r = Storesep("fit " + SmallGrid() + " --freestream " + kFreeAir + " -o " +
                          Path("model.h5") + " --folds 3 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"family\":\"direct-expansion\""));
  EXPECT_THAT(r.output, HasSubstr("\"points\":315"));
  // Per coefficient: the four statistics, finite. The noise estimate of CN
  // within 25 % of the injected 0.010 (its sampling error with ~150 degrees
  // of freedom is ~6 %; the rest allows for model error on so small a grid),
  // and the CV error at least the noise (held-out points carry it).
  for (const char* c : {"CN", "CY", "CA", "Cl", "Cm", "Cn"}) {
    EXPECT_GT(JsonField(r.output, c, "rms_residual"), 0.0) << c << "\n" << r.output;
    EXPECT_GT(JsonField(r.output, c, "cv_rms"), 0.0) << c;
    EXPECT_GT(JsonField(r.output, c, "noise_sigma"), 0.0) << c;
    EXPECT_THAT(r.output, HasSubstr("\"" + std::string(c) + "\":{\"rms_residual\""));
  }
  EXPECT_NEAR(JsonField(r.output, "CN", "noise_sigma"), 0.010, 0.0025) << r.output;
  EXPECT_GE(JsonField(r.output, "CN", "cv_rms"), JsonField(r.output, "CN", "noise_sigma"));
  EXPECT_THAT(r.output, HasSubstr("\"outliers\":["));

  // A deck names the model file (relative to the deck) as its aero source.
  std::ofstream(Path("fitted.toml")) << "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\n"
                                        "model = \"fitted\"\nmodel_file = \"model.h5\"\n";
  const auto run = Storesep("run " + kData + "/decks/finned_store_2000lb.toml " +
                            Path("fitted.toml") + " -o " + Path("run.h5") + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr("\"kind\":\"end_time\""));
  EXPECT_TRUE(fs::exists(Path("run.h5")));
}

TEST_F(FitCliTest, BadInputExitsTwoNamingTheFile) {
  const std::string grid = SmallGrid();
  const std::string out = Path("model.h5");
  // Missing grid file.
  auto r = Storesep("fit " + Path("missing.h5") + " --freestream " + kFreeAir + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("missing.h5"));
  // A grid with the aircraft given as the free stream.
  r = Storesep("fit " + grid + " --freestream " + grid + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("grid.h5"));
  EXPECT_THAT(r.output, HasSubstr("not a free-air set"));
  // Free-air data given as the grid.
  r = Storesep("fit " + kFreeAir + " --freestream " + kFreeAir + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("finned_store_free_air.h5"));
  EXPECT_THAT(r.output, HasSubstr("free-air set"));
  // Not a grid file at all.
  std::ofstream(Path("junk.h5")) << "not hdf5";
  r = Storesep("fit " + Path("junk.h5") + " --freestream " + kFreeAir + " -o " + out);
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("junk.h5"));
  EXPECT_FALSE(fs::exists(out));
  // An unknown family is a usage error.
  r = Storesep("fit " + grid + " --freestream " + kFreeAir + " -o " + out + " --family spline");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("spline"));
  // A deck naming a model file that is not one.
  std::ofstream(Path("bad.toml")) << "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\n"
                                     "model = \"fitted\"\nmodel_file = \"grid.h5\"\n";
  r = Storesep("run " + kData + "/decks/finned_store_2000lb.toml " + Path("bad.toml") + " -o " +
               Path("run.h5"));
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("grid.h5"));
  EXPECT_FALSE(fs::exists(Path("run.h5")));
}

}  // namespace
