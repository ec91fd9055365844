// The flow-field aero source (flow_field_source.hpp) through the trajectory
// core: a run against a tabulated model sampled from an analytic field
// converges to the run against the field as the tables are refined; a run
// that leaves the grid is flagged point by point and in its summary; the
// factory; no allocation in Evaluate.
#include "storesep/flowfield/flow_field_source.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "support/allocation_counter.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "storesep/flowfield/synthetic.hpp"
#include "support/configs.hpp"
#include "support/run.hpp"

namespace storesep::flowfield {
namespace {

using core::Column;
using core::DegToRad;

const std::string kData = STORESEP_DATA_DIR;
const std::string kConfig = kData + "/flowfield/virtual_tunnel.toml";

const AnalyticFieldConfig& Config() {
  static const AnalyticFieldConfig c = LoadAnalyticFieldConfig(kConfig);
  return c;
}

/// The 2000-lb store of tests/support/configs.hpp pushed off by the sample
/// deck's ejectors (2400 lb forward, 9600 lb aft, 0.33-ft stroke), with the
/// deck's damping, sampling the source at every evaluation (a model-driven run).
core::RunConfig SampleStoreRun(double t_final_s) {
  core::RunConfig c = storesep::testing::TwoThousandPoundStore();
  c.store.clp_per_rad = -4.0;
  c.store.cmq_per_rad = -40.0;
  c.store.cnr_per_rad = -40.0;
  c.ejector.mode = core::EjectMode::kStroke;
  c.ejector.x_fe_ft = 3.41;
  c.ejector.dx_ae_ft = 1.65;
  c.ejector.forward.poly1_lb = {2400.0, 0, 0, 0, 0, 0};
  c.ejector.forward.cutoff = 0.33;
  c.ejector.aft.poly1_lb = {9600.0, 0, 0, 0, 0, 0};
  c.ejector.aft.cutoff = 0.33;
  c.integration.sampling = core::Sampling::kContinuous;
  c.termination.t_final_s = t_final_s;
  return c;
}

std::vector<double> Nodes(double a, double b, double h) {
  std::vector<double> v;
  const int n = static_cast<int>(std::lround((b - a) / h));
  for (int i = 0; i <= n; ++i) v.push_back(a + (b - a) * i / n);
  return v;
}

/// Largest difference of the trajectory states between two runs at common points:
/// position (ft) and attitude (deg) relative to the pylon axes.
struct Deviation {
  double position_ft = 0.0, attitude_deg = 0.0;
};
Deviation Compare(const std::vector<core::TrajectoryPoint>& a,
                  const std::vector<core::TrajectoryPoint>& b) {
  EXPECT_EQ(a.size(), b.size());
  Deviation d;
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    for (Column c : {Column::kXP, Column::kYP, Column::kZP})
      d.position_ft = std::max(d.position_ft, std::abs(a[i][c] - b[i][c]));
    for (Column c : {Column::kPsiP, Column::kThetaP, Column::kPhiP})
      d.attitude_deg = std::max(d.attitude_deg, std::abs(a[i][c] - b[i][c]));
  }
  return d;
}

// The acceptance test of the tabulated model: refine both tables (free stream
// in alpha, beta; interference over the pose axes) by halving the spacing and
// the trajectory converges to the analytic field's. Measured rates (fitted):
// 3.7 under the wing pylon, 4.1 at the fuselage station (the interpolant is
// third order; the trajectory integrates the coefficient error, whose sign
// alternates within cells, and gains a little).
struct ConvergenceCase {
  const char* field;
  /// Pose nodes at refinement s = 1, 1/2, 1/4, ...
  std::array<std::vector<double>, 6> (*nodes)(double s);
  int levels;
  /// Levels before this are pre-asymptotic (the field's steepest feature not
  /// yet resolved) and are printed but not judged.
  int first_judged;
};

// Under the wing pylon the release is fully 6-DOF: all six pose axes, the
// position ones refined (the attitude dependence is trigonometric and small
// angles are interpolated far more accurately than the position).
std::array<std::vector<double>, 6> WingPylonNodes(double s) {
  return {Nodes(-1.0, 0.5, 0.5 * s), Nodes(-0.25, 0.25, 0.25 * s), Nodes(-1.0, 7.0, 0.5 * s),
          Nodes(-2.0, 2.0, 2.0),     Nodes(-2.0, 2.0, 2.0),        Nodes(-2.0, 6.0, 2.0)};
}
// At the fuselage-tangent station the release is symmetric (y, yaw and roll
// stay exactly 0), so a plane-of-symmetry grid serves: x, z and pitch, all
// refined. The shock (0.3 ft wide) is resolved from level 1 on.
std::array<std::vector<double>, 6> FuselageNodes(double s) {
  return {Nodes(-1.0, 0.5, 0.5 * s), {0.0}, Nodes(-1.0, 7.0, 0.5 * s), {0.0},
          Nodes(-3.0, 1.0, 2.0 * s), {0.0}};
}

class TrajectoryConvergenceTest : public ::testing::TestWithParam<ConvergenceCase> {};

TEST_P(TrajectoryConvergenceTest, TrajectoryOnRefinedTablesConvergesToTheAnalyticField) {
  const ConvergenceCase& c = GetParam();
  const core::RunConfig run = SampleStoreRun(0.4);
  auto free_stream = std::make_shared<FinnedStoreFreeStream>(Config().free_stream);
  std::shared_ptr<const AnalyticField> field = MakeAnalyticField(Config(), c.field);
  const FlowFieldAeroSource truth(free_stream, field);
  const auto reference = storesep::testing::RunAll(run, truth);
  ASSERT_GT(reference.back()[Column::kZP], 5.0);

  std::vector<Deviation> dev;
  for (int level = 0; level < c.levels; ++level) {
    const double s = std::ldexp(1.0, -level);  // 1, 1/2, 1/4, ...
    auto interference = std::make_shared<TabulatedInterference>(TabulatedInterference::Sample(
        c.nodes(s), 0.95,
        [&](const StorePose& p) { return field->Interference(p.p_cg_P_ft, p.R_BP); }));
    auto table = std::make_shared<FreeStreamTable>(FreeStreamTable::Sample(
        *free_stream, Nodes(-4.0, 6.0, 1.0 * s), Nodes(-3.0, 3.0, 1.0 * s), {0.95}));
    const FlowFieldAeroSource model(table, interference);
    core::RunSummary summary;
    const auto points = storesep::testing::RunAll(run, model, &summary);
    // The tables cover the whole trajectory: no point extrapolated.
    EXPECT_TRUE(std::isnan(summary.first_extrapolated_t_s))
        << "level " << level << " left its tables";
    dev.push_back(Compare(points, reference));
  }
  for (std::size_t k = 0; k < dev.size(); ++k) {
    std::printf("  %s level %zu: max deviation %.3e ft, %.3e deg", c.field, k, dev[k].position_ft,
                dev[k].attitude_deg);
    if (k > 0) {
      std::printf("; rates %.2f, %.2f", std::log2(dev[k - 1].position_ft / dev[k].position_ft),
                  std::log2(dev[k - 1].attitude_deg / dev[k].attitude_deg));
    }
    std::printf("\n");
  }
  // Single steps scatter where the trajectory crosses a steep feature (the
  // maximum deviation moves, errors of either sign partly cancel), so the
  // rate is the least-squares slope of log2(deviation) over the judged
  // levels; every step must still reduce the deviation.
  auto fitted = [&](double Deviation::*m) {
    double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
    for (int k = c.first_judged; k < c.levels; ++k) {
      const double y = -std::log2(dev[k].*m);
      sx += k;
      sy += y;
      sxx += double(k) * k;
      sxy += k * y;
      ++n;
    }
    return (n * sxy - sx * sy) / (n * sxx - sx * sx);
  };
  const double rate_position = fitted(&Deviation::position_ft),
               rate_attitude = fitted(&Deviation::attitude_deg);
  std::printf("  %s fitted rates: position %.2f, attitude %.2f\n", c.field, rate_position,
              rate_attitude);
  RecordProperty("rate_position", std::to_string(rate_position));
  RecordProperty("rate_attitude", std::to_string(rate_attitude));
  // At least the interpolant's third order, less a margin.
  EXPECT_GT(rate_position, 2.7);
  EXPECT_GT(rate_attitude, 2.7);
  for (int k = c.first_judged + 1; k < c.levels; ++k) {
    EXPECT_LT(dev[k].position_ft, 0.5 * dev[k - 1].position_ft) << "level " << k;
    EXPECT_LT(dev[k].attitude_deg, 0.5 * dev[k - 1].attitude_deg) << "level " << k;
  }
  EXPECT_LT(dev.back().position_ft, 1e-4);
  EXPECT_LT(dev.back().attitude_deg, 1e-3);
}

INSTANTIATE_TEST_SUITE_P(BothFields, TrajectoryConvergenceTest,
                         ::testing::Values(ConvergenceCase{"wing_pylon", WingPylonNodes, 3, 0},
                                           ConvergenceCase{"fuselage_tangent", FuselageNodes, 5,
                                                           1}),
                         [](const auto& info) { return std::string(info.param.field); });

// A run that leaves the grid: every point past the grid's last z station is
// flagged in the record's `extrapolated` column, and the summary says when.
TEST(FlowFieldSourceTest, LeavingTheGridIsFlaggedInTheRecordAndTheSummary) {
  const core::RunConfig run = SampleStoreRun(0.4);
  auto free_stream = std::make_shared<FinnedStoreFreeStream>(Config().free_stream);
  std::shared_ptr<const AnalyticField> field = MakeAnalyticField(Config(), "wing_pylon");
  constexpr double kZMax = 2.0;
  const std::array<std::vector<double>, 6> nodes = {
      Nodes(-1.0, 0.5, 0.5), Nodes(-0.25, 0.25, 0.25), Nodes(-0.5, kZMax, 0.25),
      Nodes(-2.0, 2.0, 2.0), Nodes(-2.0, 2.0, 2.0),    Nodes(-2.0, 6.0, 2.0)};
  auto interference = std::make_shared<TabulatedInterference>(TabulatedInterference::Sample(
      nodes, 0.95, [&](const StorePose& p) { return field->Interference(p.p_cg_P_ft, p.R_BP); }));
  const FlowFieldAeroSource model(free_stream, interference);

  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / "storesep_flowfield_leaves_grid.h5";
  core::RunSummary summary;
  {
    core::Simulation sim(run, model);
    auto sink = core::MakeHdf5RecordWriter(path.string());
    summary = sim.Run(sink.get(), core::RecordHeader{});
  }
  const core::TrajectoryRecord record = core::ReadTrajectoryRecord(path.string());
  const auto& t = record.column("t_s");
  const auto& z = record.column("z_p_ft");
  const auto& flag = record.column("extrapolated");
  ASSERT_GT(z.back(), kZMax + 1.0);
  double first = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < t.size(); ++i) {
    // Flagged exactly where the cg is below the grid (the small attitude
    // stays inside its axes).
    EXPECT_EQ(flag[i], z[i] > kZMax + 1e-6 ? 1.0 : 0.0) << "t = " << t[i] << ", z_p = " << z[i];
    if (flag[i] == 1.0 && std::isnan(first)) first = t[i];
  }
  EXPECT_DOUBLE_EQ(summary.first_extrapolated_t_s, first);
  std::printf("  left the grid (z_p > %.1f ft) at t = %.3f s; %s\n", kZMax, first,
              record.header.aero_source.c_str());
  std::filesystem::remove(path);
}

// ---------------------------------------------------------------------------

TEST(FlowFieldSourceTest, FactoryBuildsTheTabulatedModelFromTheShippedData) {
  FlowFieldSourceSpec spec;
  spec.kind = FlowFieldSourceSpec::Kind::kTabulated;
  spec.free_stream = kData + "/grids/finned_store_free_air.h5";
  spec.interference_grid = kData + "/grids/wing_pylon_interference.h5";
  const auto from_interference = MakeFlowFieldAeroSource(spec);
  spec.interference_grid = kData + "/grids/wing_pylon_grid.h5";  // reduced on load
  const auto from_grid = MakeFlowFieldAeroSource(spec);
  EXPECT_EQ(from_interference->Label(), "model");
  spec.kind = FlowFieldSourceSpec::Kind::kAnalytic;
  spec.field_config = kConfig;
  spec.field = "wing_pylon";
  const auto truth = MakeFlowFieldAeroSource(spec);

  // At a grid node the tabulated model returns the measured point (free-air
  // table + interference = the grid's value), which is the truth plus the
  // synthetic scatter of the grid point: within 4 sigma (CN sigma 0.01).
  core::AeroQuery q;
  q.mach = 0.95;
  q.p_cg_P_ft = core::Vec3(0.0, 0.0, 1.0);
  q.R_BP = core::Tme(0.0, DegToRad(5.0), 0.0, core::Sequence::kEuler);
  q.alpha_rad = DegToRad(5.0);
  const core::AeroSample a = from_interference->Evaluate(q), b = from_grid->Evaluate(q),
                         c = truth->Evaluate(q);
  EXPECT_FALSE(a.extrapolated);
  EXPECT_EQ(a.coefficients.CN, b.coefficients.CN);
  EXPECT_EQ(a.coefficients.Cm, b.coefficients.Cm);
  EXPECT_NEAR(a.coefficients.CN, c.coefficients.CN, 0.04);
  EXPECT_NEAR(a.coefficients.Cm, c.coefficients.Cm, 0.04);
  EXPECT_NE(from_interference->Describe().find("tabulated interference"), std::string::npos);
}

TEST(FlowFieldSourceTest, FactoryErrorsNameTheFile) {
  FlowFieldSourceSpec spec;
  spec.kind = FlowFieldSourceSpec::Kind::kTabulated;
  spec.free_stream = kData + "/grids/wing_pylon_grid.h5";  // not free air
  try {
    MakeFlowFieldAeroSource(spec);
    FAIL() << "no error";
  } catch (const GridError& e) {
    EXPECT_EQ(e.path(), spec.free_stream);
    EXPECT_NE(std::string(e.what()).find("not a free-air set"), std::string::npos) << e.what();
  }
  spec.free_stream = kData + "/grids/finned_store_free_air.h5";
  spec.interference_grid = kData + "/grids/no_such_grid.h5";
  EXPECT_THROW(MakeFlowFieldAeroSource(spec), GridError);
  spec.interference_grid = spec.free_stream;
  EXPECT_THROW(MakeFlowFieldAeroSource(spec), GridError);
  FlowFieldSourceSpec analytic;
  analytic.field_config = kConfig;
  analytic.field = "delta_wing";
  EXPECT_THROW(MakeFlowFieldAeroSource(analytic), FieldConfigError);
  // A grid of total coefficients whose attitudes the free-air set does not
  // cover (alpha 95 deg > 90) cannot be reduced to interference on load.
  const auto field = MakeAnalyticField(Config(), "wing_pylon");
  const GridSet steep =
      SampleGrid(FinnedStoreFreeStream(Config().free_stream), *field, Config().conditions,
                 {std::vector<double>{0.0}, {0.0}, {0.0, 1.0}, {0.0}, {0.0, 95.0}, {0.0}},
                 ScatterSigma::None(), 1, "steep");
  const std::string path =
      (std::filesystem::temp_directory_path() / "storesep_flowfield_steep.csv").string();
  WriteGridCsv(steep, path);
  spec.interference_grid = path;
  try {
    MakeFlowFieldAeroSource(spec);
    FAIL() << "no error";
  } catch (const GridError& e) {
    EXPECT_EQ(e.path(), path);
    EXPECT_EQ(e.row(), 3u);  // dtheta 95 deg, z = 0: the first such row
    EXPECT_NE(std::string(e.what()).find("outside the free-air set"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

TEST(FlowFieldSourceTest, EvaluateDoesNotAllocate) {
  FlowFieldSourceSpec spec;
  spec.kind = FlowFieldSourceSpec::Kind::kTabulated;
  spec.free_stream = kData + "/grids/finned_store_free_air.h5";
  spec.interference_grid = kData + "/grids/wing_pylon_interference.h5";
  const auto tabulated = MakeFlowFieldAeroSource(spec);
  spec.kind = FlowFieldSourceSpec::Kind::kAnalytic;
  spec.field_config = kConfig;
  spec.field = "fuselage_tangent";
  const auto analytic = MakeFlowFieldAeroSource(spec);
  core::AeroQuery q;
  q.mach = 0.95;
  q.alpha_rad = 0.05;
  q.beta_rad = -0.02;
  q.p_cg_P_ft = core::Vec3(0.3, 0.1, 2.5);
  q.R_BP = core::Tme(0.02, 0.04, 0.01, core::Sequence::kEuler);
  double sink = 0.0;
  storesep::testing::StartCountingAllocations();
  for (int i = 0; i < 100; ++i) {
    q.p_cg_P_ft.z() = 0.1 * i;  // inside and outside the grid
    sink += tabulated->Evaluate(q).coefficients.CN + analytic->Evaluate(q).coefficients.Cm;
  }
  EXPECT_EQ(storesep::testing::StopCountingAllocations(), 0);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace storesep::flowfield
