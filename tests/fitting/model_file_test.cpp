// The model file (model_file.hpp): a fitted model written to HDF5 with the
// free-air data it was reduced with and read back evaluates bit for bit the
// same, interference and total coefficients, with its covariance, coverage,
// statistics, outliers and options; a file of another format, or one with a
// dataset missing, is refused with a message naming the file and the dataset.
#include "storesep/fitting/model_file.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <filesystem>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {
namespace {

const std::string kFreeAir = std::string(STORESEP_DATA_DIR) + "/grids/finned_store_free_air.h5";

struct Written {
  FitResult fit;
  FitOptions options;
  std::shared_ptr<const flowfield::FreeStreamTable> table;
  std::string path;
};

/// A tiny grid (2 x 6 x 3 = 36 points, 24 parameters): quick, not accurate,
/// reduced with the shipped free-air set's table and written with it.
const Written& Model() {
  static const Written w = [] {
    Written out;
    const auto config = flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) +
                                                           "/flowfield/virtual_tunnel.toml");
    const flowfield::FinnedStoreFreeStream fs(config.free_stream);
    const auto field = flowfield::MakeAnalyticField(config, "wing_pylon");
    const std::array<std::vector<double>, 6> nodes = {
        std::vector<double>{-1.0, 1.0}, std::vector<double>{0.0},
        std::vector<double>{0.0, 0.5, 1.0, 2.0, 3.0, 4.0}, std::vector<double>{0.0},
        std::vector<double>{-10.0, 0.0, 10.0}, std::vector<double>{0.0}};
    const auto grid = flowfield::SampleGrid(fs, *field, config.conditions, nodes,
                                            flowfield::ScatterSigma{}, 5, "model file test");
    const flowfield::GridSet free_air = flowfield::ReadGridSet(kFreeAir);
    out.table = std::make_shared<flowfield::FreeStreamTable>(
        flowfield::FreeStreamTable::FromFreeAir(free_air));
    out.options.cv_folds = 0;
    out.options.z_terms = 3;
    out.fit = FitInterferenceModel(grid, *out.table, out.options);
    out.path = (std::filesystem::temp_directory_path() / "storesep_fitting_model.h5").string();
    WriteModelFile(out.path, out.fit, out.options, free_air);
    return out;
  }();
  return w;
}

TEST(ModelFileTest, RoundTripsTheModelAndItsFreeStreamBitForBit) {
  const Written& w = Model();
  const ModelFile back = ReadModelFile(w.path);
  const FitResult& r = w.fit;
  for (int c = 0; c < 6; ++c) {
    EXPECT_EQ(back.fit.model->parameters()[c], r.model->parameters()[c]);
    EXPECT_EQ(back.fit.model->covariance()[c], r.model->covariance()[c]);
    EXPECT_EQ(back.fit.stats[c].noise_sigma, r.stats[c].noise_sigma);
  }
  EXPECT_EQ(back.fit.outliers.size(), r.outliers.size());
  EXPECT_EQ(back.fit.points, r.points);
  EXPECT_EQ(back.options.z_terms, 3);
  EXPECT_EQ(back.options.cv_folds, 0);
  const auto pose = flowfield::StorePose::FromGrid(0.2, 0.0, 1.7, 0.0, 3.0, 0.0);
  const auto a = r.model->Evaluate(pose, 0.95), b = back.fit.model->Evaluate(pose, 0.95);
  EXPECT_EQ(a.coefficients.ToArray(), b.coefficients.ToArray());
  EXPECT_EQ(r.model->Sigma(pose).ToArray(), back.fit.model->Sigma(pose).ToArray());
  EXPECT_EQ(back.fit.model->coverage().max, r.model->coverage().max);
  ASSERT_NE(back.free_stream, nullptr);
  EXPECT_EQ(back.free_air.points.size(), 975u);  // the shipped set (docs/flowfield.md)
  EXPECT_TRUE(back.free_air.metadata.synthetic);
  // The embedded free stream is the table the grid was reduced with.
  for (const auto& [alpha_deg, beta_deg] : {std::pair{3.0, -2.0}, std::pair{27.5, 12.0}}) {
    const double al = core::DegToRad(alpha_deg), be = core::DegToRad(beta_deg);
    EXPECT_EQ(back.free_stream->Evaluate(al, be, 0.95).coefficients.ToArray(),
              w.table->Evaluate(al, be, 0.95).coefficients.ToArray());
  }
  // The aero source: total = free stream + interference, at the query's
  // attitude to the wind and pose relative to the pylon.
  const auto source = MakeFittedAeroSource(back, "fitted");
  core::AeroQuery q;
  q.p_cg_P_ft = pose.p_cg_P_ft;
  q.R_BP = pose.R_BP;
  q.alpha_rad = core::DegToRad(4.0);
  q.beta_rad = core::DegToRad(-1.0);
  q.mach = 0.95;
  const auto total = source->Evaluate(q).coefficients.ToArray();
  const auto free = w.table->Evaluate(q.alpha_rad, q.beta_rad, 0.95).coefficients.ToArray();
  for (int c = 0; c < 6; ++c) EXPECT_EQ(total[c], free[c] + a.coefficients.ToArray()[c]);
  EXPECT_EQ(source->Label(), "fitted");
}

// The model-form error (issue 15) is written and read back bit for bit; a
// file without it (fitted without cross-validation, or written before it was
// estimated) reads with an empty one.
TEST(ModelFileTest, RoundTripsTheModelFormErrorAndReadsFilesWithoutIt) {
  const Written& w = Model();
  EXPECT_TRUE(ReadModelFile(w.path).fit.model_form.empty());
  FitResult with = w.fit;
  ModelFormError& m = with.model_form;
  m.inside = {0.001, 0.002, 0.0, 0.0, 0.003, 0.0};
  for (int c = 0; c < 6; ++c)
    for (int d = 0; d < 6; ++d) m.growth[c][d] = 0.001 * (c + 1) * (d + 1), m.cap[c][d] = 0.1;
  m.deep = {0.01, 0.02, 0.0, 0.0, 0.01, 0.0};
  m.z_deepest_ft = 4.0, m.z_reference_ft = -0.5;
  m.source = {GrowthSource::kHeldOutBlocks, GrowthSource::kPositionAxes,
              GrowthSource::kHeldOutBlocks, GrowthSource::kRotationBound,
              GrowthSource::kHeldOutBlocks, GrowthSource::kRotationBound};
  m.resolution = {1.0, 0.0, 0.25, 0.0, 5.0, 0.0};
  m.correlation_length = {2.0, 1.0, 4.0, 10.0, 20.0, 10.0};
  m.support = {{-1, 0, 0, 0, -10, 0}, {1, 0, 4, 0, 10, 0}};
  const std::string path =
      (std::filesystem::temp_directory_path() / "storesep_fitting_model_form.h5").string();
  WriteModelFile(path, with, w.options, flowfield::ReadGridSet(kFreeAir));
  const ModelFormError back = ReadModelFile(path).fit.model_form;
  EXPECT_EQ(back.inside, m.inside);
  EXPECT_EQ(back.growth, m.growth);
  EXPECT_EQ(back.cap, m.cap);
  EXPECT_EQ(back.deep, m.deep);
  EXPECT_EQ(back.source, m.source);
  EXPECT_EQ(back.resolution, m.resolution);
  EXPECT_EQ(back.correlation_length, m.correlation_length);
  EXPECT_EQ(back.support, m.support);
  const PoseVector q = {0.3, 0.2, 9.0, 2.0, 15.0, 7.0};
  EXPECT_EQ(back.Sigma(q).ToArray(), m.Sigma(q).ToArray());
}

TEST(ModelFileTest, CarriesTheFreeStreamSmoothingAndReadsOlderFilesAsOff) {
  const Written& w = Model();
  const flowfield::GridSet free_air = flowfield::ReadGridSet(kFreeAir);
  flowfield::FreeStreamTableOptions smoothed;
  smoothed.smoothing = true;
  smoothed.smoothing_max_degree = 6;
  smoothed.smoothing_symmetry = flowfield::FreeStreamSymmetry::kImpose;
  const std::string path =
      (std::filesystem::temp_directory_path() / "storesep_fitting_smoothed.h5").string();
  WriteModelFile(path, w.fit, w.options, free_air, smoothed);
  const ModelFile back = ReadModelFile(path);
  EXPECT_TRUE(back.free_stream_options.smoothing);
  EXPECT_EQ(back.free_stream_options.smoothing_max_degree, 6);
  EXPECT_EQ(back.free_stream_options.smoothing_symmetry, flowfield::FreeStreamSymmetry::kImpose);
  // The embedded free stream is the smoothed table, bit for bit, not the plain one.
  const flowfield::FreeStreamTable direct = flowfield::FreeStreamTable::FromFreeAir(free_air, smoothed);
  const double al = core::DegToRad(3.0), be = core::DegToRad(-2.0);
  EXPECT_EQ(back.free_stream->Evaluate(al, be, 0.95).coefficients.ToArray(),
            direct.Evaluate(al, be, 0.95).coefficients.ToArray());
  EXPECT_NE(back.free_stream->Evaluate(al, be, 0.95).coefficients.ToArray(),
            w.table->Evaluate(al, be, 0.95).coefficients.ToArray());
  // A file written before the smoothing existed: 5 table options.
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  ASSERT_GE(H5Ldelete(f, "free_air/table_options", H5P_DEFAULT), 0);
  const double old_options[5] = {0.0, 0.005, 0.01, 1.0, 1e-6};
  const hsize_t dims[1] = {5};
  const hid_t space = H5Screate_simple(1, dims, nullptr);
  const hid_t ds = H5Dcreate2(f, "free_air/table_options", H5T_IEEE_F64LE, space, H5P_DEFAULT,
                              H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(ds, 0);
  ASSERT_GE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, old_options), 0);
  H5Dclose(ds);
  H5Sclose(space);
  H5Fclose(f);
  const ModelFile old = ReadModelFile(path);
  EXPECT_FALSE(old.free_stream_options.smoothing);
  EXPECT_EQ(old.free_stream->Evaluate(al, be, 0.95).coefficients.ToArray(),
            w.table->Evaluate(al, be, 0.95).coefficients.ToArray());
  std::filesystem::remove(path);
}

TEST(ModelFileTest, ForeignOrDamagedFilesAreRefusedNamingFileAndDataset) {
  // A grid file is not a model file.
  const std::string grid_path = std::string(STORESEP_DATA_DIR) + "/grids/wing_pylon_grid.h5";
  try {
    ReadModelFile(grid_path);
    FAIL() << "a grid file was read as a model";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("wing_pylon_grid.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("format"), std::string::npos) << e.what();
  }
  // A model file with its free-air data removed.
  const std::string damaged =
      (std::filesystem::temp_directory_path() / "storesep_fitting_damaged.h5").string();
  std::filesystem::copy_file(Model().path, damaged,
                             std::filesystem::copy_options::overwrite_existing);
  const hid_t f = H5Fopen(damaged.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  ASSERT_GE(H5Ldelete(f, "free_air/points", H5P_DEFAULT), 0);
  H5Fclose(f);
  try {
    ReadModelFile(damaged);
    FAIL() << "a model without its free-air data was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("storesep_fitting_damaged.h5"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("free_air/points"), std::string::npos) << e.what();
  }
  // A missing file.
  EXPECT_THROW(ReadModelFile(damaged + ".missing"), std::runtime_error);
  std::filesystem::remove(damaged);
  // Only free-air data is embedded.
  flowfield::GridSet not_free = flowfield::ReadGridSet(grid_path);
  EXPECT_THROW(WriteModelFile(damaged, Model().fit, Model().options, not_free),
               flowfield::GridError);
  EXPECT_FALSE(std::filesystem::exists(damaged));
}

}  // namespace
}  // namespace storesep::fitting
