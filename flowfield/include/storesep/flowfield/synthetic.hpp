#pragma once
// Synthetic grid and free-air sets sampled from the analytic fields with
// balance-like scatter: what data/grids/ holds (made by
// flowfield/tools/make_synthetic_data.cpp) and what tests build in memory.
#include <array>
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/grid_set.hpp"

namespace storesep::flowfield {

/// Standard deviation of the Gaussian scatter added to each coefficient.
/// Defaults: balance-like scatter for a 0.05-scale store model (a few tenths
/// of a percent of full-scale balance capacity).
struct ScatterSigma {
  double CN = 0.010, CY = 0.010, CA = 0.005, Cl = 0.002, Cm = 0.010, Cn = 0.010;
  static ScatterSigma None() { return {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; }
};

/// Standard normal deviates, reproducible on every platform: std::mt19937_64
/// (fully specified by the standard) and the Box-Muller transform written out
/// here (std::normal_distribution is implementation-defined).
class GaussianNoise {
 public:
  explicit GaussianNoise(std::uint64_t seed) : engine_(seed) {}
  double Next();

 private:
  double Uniform();  ///< in (0, 1)
  std::mt19937_64 engine_;
  bool have_spare_ = false;
  double spare_ = 0.0;
};

/// A grid test of a static store at every pose of the product of `nodes`
/// (pose axes x, y, z in ft and dpsi, dtheta, dphi in deg, pylon axes):
/// coefficients = free stream at the pose's static alpha, beta
/// (FlowConditions::StaticAngles) + the field's interference + scatter. Runs
/// are z sweeps: one run per combination of the other axes, ndx = 1.. along z.
/// Metadata: synthetic, pylon axes, the conditions' configuration, alpha and Mach.
GridSet SampleGrid(const FreeStreamModel& free_stream, const AnalyticField& field,
                   const FlowConditions& conditions,
                   const std::array<std::vector<double>, 6>& nodes, const ScatterSigma& sigma,
                   std::uint64_t seed, const std::string& description);

/// A free-air test at the given (alpha_deg, beta_deg) pairs and Mach numbers
/// (every pair at every Mach): coefficients = free stream + scatter. The
/// attitude columns hold the store's attitude to the wind (flight axes):
/// dpsi = -beta, dtheta = alpha, dphi = 0, which give exactly that alpha and
/// beta. Runs are alpha sweeps.
GridSet SampleFreeAir(const FreeStreamModel& free_stream, const FlowConditions& conditions,
                      const std::vector<std::pair<double, double>>& alpha_beta_deg,
                      const std::vector<double>& mach, const ScatterSigma& sigma,
                      std::uint64_t seed, const std::string& description);
/// The product of alpha and beta nodes, alpha varying fastest.
std::vector<std::pair<double, double>> AlphaBetaProduct(const std::vector<double>& alpha_deg,
                                                        const std::vector<double>& beta_deg);

/// The schedules of the sets shipped in data/grids/.
struct StandardSchedules {
  std::array<std::vector<double>, 6> grid;  ///< pose nodes of the grid sets
  std::vector<double> free_air_alpha_deg, free_air_beta_deg, free_air_mach;
};
StandardSchedules StandardSyntheticSchedules();

/// Everything make_synthetic_data writes, made in memory.
struct SyntheticData {
  GridSet free_air;
  std::map<std::string, GridSet> grids;         ///< by field name
  std::map<std::string, GridSet> interference;  ///< grid minus the free-air table, by field name
};
/// The data of data/grids/ from an analytic-field config: the free-air set
/// (seed), then each field's grid set (seed + 1, seed + 2, ... in name order)
/// and its interference set (grid minus the free-stream table of the free-air
/// set, as a user's reduction would do it).
SyntheticData MakeSyntheticData(const AnalyticFieldConfig& config, std::uint64_t seed,
                                const ScatterSigma& sigma = {});

}  // namespace storesep::flowfield
