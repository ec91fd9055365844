// storesep_make_synthetic_data: writes the synthetic data of data/grids/ from
// an analytic-field config (docs/flowfield.md, "Regenerating data/"):
//
//   storesep_make_synthetic_data --config data/flowfield/virtual_tunnel.toml
//                                --out data/grids [--seed 20240605] [--csv]
//
// writes OUT/finned_store_free_air.h5 and, for every field NAME of the config,
// OUT/NAME_grid.h5 (total coefficients) and OUT/NAME_interference.h5 (grid
// minus the free-stream table of the free-air set); with --csv also the .csv
// exports. All are labelled synthetic, with the config, seed and scatter in
// their description. Exit codes: 0 done, 2 bad arguments or config.
#include <fmt/format.h>

#include <cstdint>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>
#include <vector>

#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace {

constexpr std::uint64_t kDefaultSeed = 20240605;

int Usage(const char* message) {
  fmt::print(stderr,
             "{}\nusage: storesep_make_synthetic_data --config FIELDS.toml --out DIR [--seed N] "
             "[--csv]\n",
             message);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config_path, out_dir;
  std::uint64_t seed = kDefaultSeed;
  bool csv = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (arg == "--config") {
      const char* v = value();
      if (!v) return Usage("--config needs a file");
      config_path = v;
    } else if (arg == "--out") {
      const char* v = value();
      if (!v) return Usage("--out needs a folder");
      out_dir = v;
    } else if (arg == "--seed") {
      const char* v = value();
      char* end = nullptr;
      if (!v) return Usage("--seed needs a number");
      seed = std::strtoull(v, &end, 10);
      if (end == v || *end != '\0') return Usage("--seed needs a non-negative integer");
    } else if (arg == "--csv") {
      csv = true;
    } else if (arg == "--help" || arg == "-h") {
      Usage("writes the synthetic free-air and grid sets of data/grids/");
      return 0;
    } else {
      return Usage(fmt::format("unknown argument '{}'", arg).c_str());
    }
  }
  if (config_path.empty() || out_dir.empty()) return Usage("--config and --out are required");
  try {
    using namespace storesep::flowfield;
    const AnalyticFieldConfig config = LoadAnalyticFieldConfig(config_path);
    const SyntheticData data = MakeSyntheticData(config, seed);
    std::filesystem::create_directories(out_dir);
    auto write = [&](const GridSet& set, const std::string& stem) {
      const std::string h5 = (std::filesystem::path(out_dir) / (stem + ".h5")).string();
      WriteGridHdf5(set, h5);
      fmt::print("{}: {} points\n", h5, set.points.size());
      if (csv) {
        const std::string c = (std::filesystem::path(out_dir) / (stem + ".csv")).string();
        WriteGridCsv(set, c);
        fmt::print("{}: {} points\n", c, set.points.size());
      }
    };
    write(data.free_air, "finned_store_free_air");
    for (const auto& [name, grid] : data.grids) {
      write(grid, name + "_grid");
      write(data.interference.at(name), name + "_interference");
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "storesep_make_synthetic_data: {}\n", e.what());
    return 2;
  }
  return 0;
}
