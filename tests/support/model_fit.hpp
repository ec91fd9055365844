#pragma once
// A fitted model for mode "model" captive runs on the sample installation
// (the end-to-end tests): the free-air set, a grid measured on the virtual
// tunnel, the fit, through the storesep program.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "support/cli.hpp"

namespace storesep::testing {

/// The near-carriage sweep of data/rig/grid_finned_store.toml alone (162
/// points): a model that is quick to fit.
inline constexpr const char* kCarriageSweep =
    "title = \"carriage sweep\"\naxes = \"pylon\"\n[[sweep]]\nrun = 4\n"
    "z_ft = [1.25, 0.75]\nx_ft = [-1.0, -0.25, 0.5]\n"
    "dtheta_deg = [-4.0, 2.0, 8.0]\ndpsi_deg = [-3.0, 0.0, 3.0]\n"
    "dphi_deg = [-4.0, 2.0, 8.0]\n";

/// Fits the grid of `schedule` (measured on data/rig/vt_finned_store.toml)
/// against the free-air set (fs.h5 in `dir`, measured once) into
/// `dir`/NAME_model.h5; returns that path. A failing step is a test failure.
inline std::string FitModelInto(const std::filesystem::path& dir, const std::string& schedule,
                                const std::string& name) {
  const std::string data = STORESEP_DATA_DIR;
  const std::string fs = (dir / "fs.h5").string();
  if (!std::filesystem::exists(fs)) {
    const CliResult r = Storesep("grid " + data + "/rig/free_air_finned_store.toml --rig sim:" +
                                 data + "/rig/vt_demo_free_air.toml -o " + fs);
    EXPECT_EQ(r.exit_code, 0) << r.output;
  }
  const std::string grid = (dir / (name + "_grid.h5")).string();
  const std::string model = (dir / (name + "_model.h5")).string();
  const CliResult g =
      Storesep("grid " + schedule + " --rig sim:" + data + "/rig/vt_finned_store.toml -o " + grid);
  EXPECT_EQ(g.exit_code, 0) << g.output;
  const CliResult f = Storesep("fit " + grid + " --freestream " + fs + " -o " + model);
  EXPECT_EQ(f.exit_code, 0) << f.output;
  return model;
}

/// The carriage sweep's model, fitted into `dir`.
inline std::string FitCarriageModelInto(const std::filesystem::path& dir) {
  const std::string schedule = (dir / "carriage.toml").string();
  std::ofstream(schedule) << kCarriageSweep;
  return FitModelInto(dir, schedule, "carriage");
}

}  // namespace storesep::testing
