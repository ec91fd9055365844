// storesep demo: the main job end to end on the built-in virtual tunnel
// (docs/demo.md). Wiring only: each step is the subcommand a user would run,
// on the inputs built into the program (demo_inputs.hpp), into one folder.
#include <fmt/core.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>

#include "cli_support.hpp"
#include "commands.hpp"
#include "demo_inputs.hpp"
#include "extension_commands.hpp"
#include "fit_commands.hpp"
#include "rig_commands.hpp"
#include "storesep/core/json.hpp"
#include "storesep/core/record.hpp"
#include "storesep/fitting/extension.hpp"

namespace storesep::apps {

namespace {

namespace fs = std::filesystem;

/// Runs `step` with its stdout sent to /dev/null if `quiet` (the --json
/// summary must be the only thing on stdout); returns its exit code.
int Step(bool quiet, const std::string& title, const std::function<int()>& step) {
  if (!quiet) std::printf("\n== %s\n", title.c_str());
  std::fflush(stdout);
  int saved = -1;
  if (quiet) {
    saved = dup(STDOUT_FILENO);
    std::FILE* null = std::fopen("/dev/null", "w");
    dup2(fileno(null), STDOUT_FILENO);
    std::fclose(null);
  }
  const int code = step();
  std::fflush(stdout);
  if (quiet) {
    dup2(saved, STDOUT_FILENO);
    close(saved);
  }
  return code;
}

core::Json AccuracyJson(const fitting::ExtensionAccuracy& a) {
  return {{"t_s", a.t_end_s},
          {"position_error_ft", a.position_error_ft},
          {"peak_attitude_error_deg", a.peak_attitude_error_deg},
          {"band_coverage", a.band_coverage_all}};
}

}  // namespace

int DemoCommand(const DemoArgs& args) {
  const fs::path out = args.out_dir;
  const fs::path inputs = out / "inputs";
  for (const DemoInput& in : kDemoInputs) {
    const fs::path p = inputs / in.path;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << in.text;
  }
  auto input = [&](const char* rel) { return (inputs / rel).string(); };
  auto output = [&](const char* name) { return (out / name).string(); };
  const bool quiet = args.json;
  if (!quiet) {
    std::printf("storesep demo: the 2000-lb finned store under the wing pylon of the virtual "
                "4T tunnel (synthetic), inputs in %s\n",
                inputs.string().c_str());
  }
  auto failed = [&](const char* what, int code) {
    std::fprintf(stderr, "storesep demo: %s failed (exit code %d)\n", what, code);
    return code == 2 ? 2 : 1;
  };

  GridArgs free_air;
  free_air.schedules = {input("rig/free_air_demo.toml")};
  free_air.rig = "sim:" + input("rig/vt_demo_free_air.toml");
  free_air.output = output("free_air.h5");
  if (const int c = Step(quiet, "1/7 free-air test (no aircraft in the tunnel)",
                         [&] { return GridCommand(free_air); })) {
    return failed("the free-air test", c);
  }
  GridArgs grid;
  grid.schedules = {input("rig/grid_demo.toml")};
  grid.rig = "sim:" + input("rig/vt_demo.toml");
  grid.output = output("grid.h5");
  if (const int c = Step(quiet, "2/7 grid test under the wing pylon",
                         [&] { return GridCommand(grid); })) {
    return failed("the grid test", c);
  }
  FitArgs fit;
  fit.grids = {grid.output};
  fit.free_stream = free_air.output;
  fit.output = output("model.h5");
  if (const int c = Step(quiet, "3/7 fit of the interference model (Ceres)",
                         [&] { return FitCommand(fit); })) {
    return failed("the fit", c);
  }
  CaptiveArgs captive;
  captive.decks = {input("decks/finned_store_2000lb.toml")};
  captive.rig = "sim:" + input("rig/vt_demo.toml");
  captive.output_h5 = output("captive.h5");
  // Exit code 1 is the expected end: the rig cuts the trajectory short.
  if (const int c = Step(quiet, "4/7 captive trajectory on the rig (4T limits)",
                         [&] { return CaptiveCommand(captive); });
      c == 2) {
    return failed("the captive trajectory", c);
  }
  ExtendArgs extend;
  extend.captive = captive.output_h5;
  extend.model = fit.output;
  extend.until_s = 1.0;
  // The demo installation's potentiometers read within 0.2 % of full-scale
  // travel (data/rig/vt_demo.toml, positioning_error), in the band as 3
  // sigma: 0.18 deg of the 90-deg pitch and yaw travel for the rig data's
  // attitude to the wind, 0.06 in. of the 30-in. lateral and vertical
  // travel (0.1 ft full scale at 1/20) for their position, 1.44 deg of the
  // 720-deg roll travel for their roll.
  extend.attitude_sigma_deg = 0.06;
  extend.position_sigma_ft = 0.033;
  extend.roll_sigma_deg = 0.48;
  extend.output_h5 = output("extension.h5");
  if (const int c = Step(quiet, "5/7 extension to 1 s with the fitted model",
                         [&] { return ExtendCommand(extend); }); c == 2) {
    return failed("the extension", c);
  }
  ExtendArgs free_stream = extend;
  free_stream.free_stream_only = true;
  free_stream.no_bias = true;
  free_stream.ensemble = 0;
  free_stream.output_h5 = output("extension_free_stream.h5");
  if (const int c = Step(quiet, "5/7 (comparison) extension with free-stream aerodynamics only",
                         [&] { return ExtendCommand(free_stream); }); c == 2) {
    return failed("the free-stream extension", c);
  }
  RunArgs reference;
  reference.decks = {input("decks/finned_store_2000lb.toml"), input("decks/wing_pylon_field.toml")};
  reference.output_h5 = output("reference.h5");
  if (const int c = Step(quiet, "6/7 reference trajectory against the tunnel's true flow field",
                         [&] { return RunCommand(reference); }); c == 2) {
    return failed("the reference trajectory", c);
  }
  ExtendArgs continued;
  continued.captive = captive.output_h5;
  continued.aero_decks = reference.decks;
  continued.until_s = 1.0;
  continued.no_bias = true;
  continued.ensemble = 0;
  continued.output_h5 = output("reference_from_handoff.h5");
  if (const int c = Step(quiet, "6/7 (comparison) the true field from the hand-off state",
                         [&] { return ExtendCommand(continued); }); c == 2) {
    return failed("the continued reference", c);
  }
  PlotArgs plot;
  plot.records = {reference.output_h5, continued.output_h5, extend.output_h5,
                  free_stream.output_h5};
  plot.output = output("trajectory.svg");
  plot.title = "demo: captive trajectory cut short, extended with the fitted model";
  if (const int c = Step(quiet, "7/7 plot", [&] { return PlotCommand(plot); })) {
    return failed("the plot", c);
  }

  // The table: read back what the steps wrote.
  const core::TrajectoryRecord ext = core::ReadTrajectoryRecord(extend.output_h5);
  const core::TrajectoryRecord fs_ext = core::ReadTrajectoryRecord(free_stream.output_h5);
  const core::TrajectoryRecord ref = core::ReadTrajectoryRecord(reference.output_h5);
  const core::TrajectoryRecord cont = core::ReadTrajectoryRecord(continued.output_h5);
  const core::TrajectoryRecord cap = core::ReadTrajectoryRecord(captive.output_h5);
  const double t_handoff = cap.column("t_s").back();
  const fitting::ExtensionAccuracy model_ref = fitting::CompareWithReference(ext, ref, t_handoff);
  const fitting::ExtensionAccuracy fs_ref = fitting::CompareWithReference(fs_ext, ref, t_handoff);
  const fitting::ExtensionAccuracy model_cont = fitting::CompareWithReference(ext, cont, t_handoff);
  const fitting::ExtensionAccuracy fs_cont = fitting::CompareWithReference(fs_ext, cont, t_handoff);
  const core::AuxTable& band = ext.aux.at("band");
  std::array<double, 6> spread{};
  for (std::size_t q = 0; q < 6; ++q) {
    const std::string name(fitting::kBandQuantities[q]);
    const std::string stem = name.substr(0, name.rfind('_'));
    const std::string unit = name.substr(name.rfind('_') + 1);
    spread[q] = band.rows ? band.column(stem + "_p975_" + unit).back() -
                                band.column(stem + "_p025_" + unit).back()
                          : std::nan("");
  }
  if (args.json) {
    core::Json width = core::Json::object();
    for (std::size_t q = 0; q < 6; ++q) width[fitting::kBandQuantities[q]] = spread[q];
    const std::string s =
        core::JsonText({{"captive", {{"t_stop_s", t_handoff}, {"reason", cap.termination.reason}}},
                        {"extension_vs_reference", AccuracyJson(model_ref)},
                        {"free_stream_vs_reference", AccuracyJson(fs_ref)},
                        {"extension_vs_continuation", AccuracyJson(model_cont)},
                        {"free_stream_vs_continuation", AccuracyJson(fs_cont)},
                        {"band_width_95_at_end", width},
                        {"out", out.string()}}) +
        "\n";
    std::fputs(s.c_str(), stdout);
    return 0;
  }
  std::printf("\n== summary\n");
  std::printf("captive run stopped at t = %.3f s: %s\n", t_handoff, cap.termination.reason.c_str());
  std::printf("extension to t = %.3f s (%s)\n\n", model_ref.t_end_s,
              ext.termination.reason.c_str());
  std::printf("  %-46s %14s %16s\n", "error at the end", "cg position, ft", "peak attitude, deg");
  auto row = [](const char* what, const fitting::ExtensionAccuracy& a) {
    std::printf("  %-46s %14.4f %16.3f\n", what, a.position_error_ft, a.peak_attitude_error_deg);
  };
  row("fitted model vs reference (true field)", model_ref);
  row("free stream only vs reference", fs_ref);
  row("fitted model vs true field from the hand-off", model_cont);
  row("free stream only vs true field from the hand-off", fs_cont);
  std::printf("\n  95 %% band width at t = %.3f s:", model_ref.t_end_s);
  for (std::size_t q = 0; q < 6; ++q) {
    std::printf(" %s %.3f", fitting::kBandQuantities[q], spread[q]);
  }
  std::printf("\n  the reference lies inside the band for %.0f %% of the extended time (all six "
              "quantities at once; x y z psi theta phi:",
              100.0 * model_ref.band_coverage_all);
  for (const double c : model_ref.band_coverage) std::printf(" %.0f", 100.0 * c);
  std::printf(" %%)\n");
  std::printf("\nrecords and the figure (trajectory.svg) are in %s\n", out.string().c_str());
  return 0;
}

}  // namespace storesep::apps
