// The model file (model_file.hpp): a fitted model written to HDF5 and read
// back evaluates bit for bit the same, with its covariance, coverage,
// statistics, outliers and options; a file of another format is refused
// with a message naming it.
#include "storesep/fitting/model_file.hpp"

#include <gtest/gtest.h>

#include <filesystem>

#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {
namespace {

TEST(ModelFileTest, RoundTripsTheModelBitForBit) {
  const auto config = flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) +
                                                         "/flowfield/virtual_tunnel.toml");
  const flowfield::FinnedStoreFreeStream fs(config.free_stream);
  const auto field = flowfield::MakeAnalyticField(config, "wing_pylon");
  // A tiny grid (2 x 6 x 3 = 36 points, 24 parameters): quick, not accurate.
  const std::array<std::vector<double>, 6> nodes = {
      std::vector<double>{-1.0, 1.0}, std::vector<double>{0.0},
      std::vector<double>{0.0, 0.5, 1.0, 2.0, 3.0, 4.0}, std::vector<double>{0.0},
      std::vector<double>{-10.0, 0.0, 10.0}, std::vector<double>{0.0}};
  const auto grid = flowfield::SampleGrid(fs, *field, config.conditions, nodes,
                                          flowfield::ScatterSigma{}, 5, "model file test");
  FitOptions o;
  o.cv_folds = 0;
  o.z_terms = 3;
  const FitResult r = FitInterferenceModel(grid, fs, o);
  const std::string path =
      (std::filesystem::temp_directory_path() / "storesep_fitting_model.h5").string();
  WriteModelHdf5(r, o, path);
  FitOptions back_options;
  const FitResult back = ReadModelHdf5(path, &back_options);
  for (int c = 0; c < 6; ++c) {
    EXPECT_EQ(back.model->parameters()[c], r.model->parameters()[c]);
    EXPECT_EQ(back.model->covariance()[c], r.model->covariance()[c]);
    EXPECT_EQ(back.stats[c].noise_sigma, r.stats[c].noise_sigma);
  }
  EXPECT_EQ(back.outliers.size(), r.outliers.size());
  EXPECT_EQ(back.points, r.points);
  EXPECT_EQ(back_options.z_terms, 3);
  EXPECT_EQ(back_options.cv_folds, 0);
  const auto pose = flowfield::StorePose::FromGrid(0.2, 0.0, 1.7, 0.0, 3.0, 0.0);
  const auto a = r.model->Evaluate(pose, 0.95), b = back.model->Evaluate(pose, 0.95);
  EXPECT_EQ(a.coefficients.ToArray(), b.coefficients.ToArray());
  EXPECT_EQ(r.model->Sigma(pose).ToArray(), back.model->Sigma(pose).ToArray());
  EXPECT_EQ(back.model->coverage().max, r.model->coverage().max);

  // A grid file is not a model file.
  const std::string grid_path = std::string(STORESEP_DATA_DIR) + "/grids/wing_pylon_grid.h5";
  try {
    ReadModelHdf5(grid_path);
    FAIL() << "a grid file was read as a model";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("wing_pylon_grid.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("format"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace storesep::fitting
