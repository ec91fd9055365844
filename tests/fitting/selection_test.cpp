// Model selection with NLopt (selection.hpp) on a small wing/pylon grid
// (x 3 nodes, z 7 stations, pitch 3 nodes: 63 points): from a poor start
// (L = 6 ft, lambda = 10) the search lowers the cross-validated score, keeps
// inside its box and its budget.
#include "storesep/fitting/selection.hpp"

#include <gtest/gtest.h>

#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {
namespace {

TEST(SelectionTest, BobyqaLowersTheCrossValidatedErrorWithinTheBudget) {
  const auto config = flowfield::LoadAnalyticFieldConfig(std::string(STORESEP_DATA_DIR) +
                                                         "/flowfield/virtual_tunnel.toml");
  const flowfield::FinnedStoreFreeStream fs(config.free_stream);
  const auto field = flowfield::MakeAnalyticField(config, "wing_pylon");
  const std::array<std::vector<double>, 6> nodes = {
      std::vector<double>{-1.0, 0.0, 1.0}, std::vector<double>{0.0},
      std::vector<double>{0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0}, std::vector<double>{0.0},
      std::vector<double>{-10.0, 0.0, 10.0}, std::vector<double>{0.0}};
  const auto grid = flowfield::ComputeInterference(
                        flowfield::SampleGrid(fs, *field, config.conditions, nodes,
                                              flowfield::ScatterSigma{}, 9, "selection test"),
                        fs)
                        .interference;
  FitOptions base;
  base.decay_length_ft = 6.0;
  base.regularisation = 10.0;
  base.z_terms = 3;
  base.compute_covariance = false;
  base.select_basis = false;  // this search is the Ceres one, on a fixed basis
  SelectionOptions so;
  so.time_budget_s = 10.0;
  so.max_evaluations = 25;
  const SelectionResult r = SelectHyperParameters(grid, base, so);
  FitOptions start = base;
  const FitResult at_start = FitInterference(grid, start);
  double start_score = 0;
  for (int c = 0; c < 6; ++c) start_score += at_start.stats[c].cv_rms / at_start.stats[c].noise_sigma;
  start_score /= 6;
  std::printf("  %d evaluations in %.2f s (%s): L %.3f ft, lambda %.3g, score %.3f (start %.3f)\n",
              r.evaluations, r.seconds, r.termination.c_str(), r.best.decay_length_ft,
              r.best.regularisation, r.best_score, start_score);
  // Measured 1.54 -> 1.44 (the scores are deterministic: a 5 % drop is the
  // search working, not round-off).
  EXPECT_LT(r.best_score, 0.95 * start_score);
  EXPECT_GE(r.best.decay_length_ft, so.min_decay_length_ft);
  EXPECT_LE(r.best.decay_length_ft, so.max_decay_length_ft);
  EXPECT_LE(r.evaluations, so.max_evaluations);
  // One evaluation past the budget at most (a fit in progress is finished).
  EXPECT_LT(r.seconds, so.time_budget_s + 5.0);
  std::string why;
  so.time_budget_s = 0.0;
  EXPECT_FALSE(so.IsValid(&why));
  EXPECT_EQ(why, "time_budget_s must be > 0");
}

}  // namespace
}  // namespace storesep::fitting
