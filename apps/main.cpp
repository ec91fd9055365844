// storesep command line (DESIGN.md section 4): argument handling only.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "extension_commands.hpp"
#include "plan_grid_command.hpp"
#include "fit_commands.hpp"
#include "rig_commands.hpp"
#include "sweep_commands.hpp"
#include "storesep/core/version.hpp"

int main(int argc, char** argv) {
  using namespace storesep::apps;
  CLI::App app{"storesep: store-separation trajectories (AEDC captive-trajectory method)"};
  app.set_version_flag("--version", storesep::core::BuildVersion());
  app.require_subcommand(1);

  RunArgs run;
  auto* run_cmd = app.add_subcommand("run", "trajectory against the aero source named in the deck");
  run_cmd->add_option("decks", run.decks, "deck files, merged in order")->required()->check(CLI::ExistingFile);
  auto* run_output = run_cmd->add_option("-o,--output", run.output_h5, "HDF5 trajectory record to write");
  run_cmd->add_option("--csv", run.output_csv, "also write a CSV export");
  run_cmd->add_flag("--json", run.json, "machine-readable summary on stdout");
  run_cmd->add_option("--resume", run.resume, "continue this killed run's record from its last good point (instead of -o)")
      ->check(CLI::ExistingFile)->excludes(run_output);

  std::vector<std::string> deck_files;
  auto* deck_cmd = app.add_subcommand("deck", "print the merged deck and the staging calculations");
  deck_cmd->add_option("decks", deck_files, "deck files, merged in order")->required()->check(CLI::ExistingFile);

  CompareArgs compare;
  auto* compare_cmd = app.add_subcommand("compare", "deviation between two trajectories on common times");
  compare_cmd->add_option("a", compare.a, "reference record")->required()->check(CLI::ExistingFile);
  compare_cmd->add_option("b", compare.b, "compared record")->required()->check(CLI::ExistingFile);
  compare_cmd->add_option("--csv-frame", compare.csv_frame, "frame of a .csv trajectory's x_ft..phi_deg "
                          "(flight, pylon, aircraft or earth)")->capture_default_str()
      ->check(CLI::IsMember({"flight", "pylon", "aircraft", "earth"}));
  compare_cmd->add_flag("--json", compare.json, "machine-readable output on stdout");
  LoadsArgs loads;
  auto* loads_cmd = app.add_subcommand("loads", "a record's aerodynamic loads as a load-history table");
  loads_cmd->add_option("record", loads.record, "trajectory record")->required()->check(CLI::ExistingFile);
  loads_cmd->add_option("-o,--output", loads.output, "table to write (.csv or .h5)")->required();
  loads_cmd->add_option("--axes", loads.axes, "axes of the components")->capture_default_str()
      ->check(CLI::IsMember({"body", "flight", "pylon", "rotated"}));
  loads_cmd->add_option("--rotation-from-flight-deg", loads.rotation_from_flight_deg,
                        "rotated axes: nu, eta, omega from the flight axes, deg")->expected(3);
  loads_cmd->add_option("--moment-point-ft", loads.moment_point_ft,
                        "moment point from the cg, body axes, ft")->expected(3)->capture_default_str();
  loads_cmd->add_flag("--dimensional", loads.dimensional, "forces in lb and moments in ft-lb (default: coefficients)");

  std::string show_record;
  auto* show_cmd = app.add_subcommand("show", "standard tabulated summary of a record (Vol. II Table 1)");
  show_cmd->add_option("record", show_record, "trajectory record")->required()->check(CLI::ExistingFile);

  CrosscheckArgs crosscheck;
  auto* crosscheck_cmd = app.add_subcommand(
      "crosscheck", "the trajectory by Adams-Moulton and by CVODE; deviations per state against a budget");
  crosscheck_cmd->add_option("inputs", crosscheck.inputs, "deck files merged in order, or one record (.h5)")
      ->required()->check(CLI::ExistingFile);
  crosscheck_cmd->add_flag("--json", crosscheck.json, "machine-readable output on stdout");
  crosscheck_cmd->add_flag("--study", crosscheck.study, "convergence study: Adams-Moulton at dt, dt/2, dt/4, dt/8");
  crosscheck_cmd->add_option("--scatter", crosscheck.scatter, "data scatter on each force and moment coefficient")
      ->capture_default_str()->check(CLI::PositiveNumber);
  crosscheck_cmd->add_option("--rtol", crosscheck.rtol, "CVODE reference relative tolerance")
      ->capture_default_str()->check(CLI::Range(1e-14, 1e-3));

  DemoArgs demo;
  auto* demo_cmd = app.add_subcommand("demo", "the main job end to end on the built-in virtual tunnel");
  demo_cmd->add_option("--out", demo.out_dir, "output folder")->capture_default_str();
  demo_cmd->add_flag("--json", demo.json, "machine-readable summary on stdout");

  RigdArgs rigd;
  auto* rigd_cmd = app.add_subcommand("rigd", "the virtual tunnel as a rig server (protocol v1 on loopback)");
  rigd_cmd->add_option("config", rigd.config, "virtual-tunnel file (data/rig/*.toml)")->required()->check(CLI::ExistingFile);
  rigd_cmd->add_option("--port", rigd.port, "TCP port; 0 picks a free one (printed)")->capture_default_str()
      ->check(CLI::Range(0, 65535));
  rigd_cmd->add_option("--host", rigd.host, "IPv4 address to listen on (not loopback: needs a token or --insecure)")
      ->capture_default_str();
  rigd_cmd->add_option("--time-scale", rigd.time_scale, "real seconds per rig second (default: the file's)")
      ->check(CLI::NonNegativeNumber);
  rigd_cmd->add_option("--idle-timeout", rigd.idle_timeout_s,
                       "seconds without a request before the rig is stopped and freed")->capture_default_str();
  rigd_cmd->add_option("--token-file", rigd.token_file,
                       "file holding the shared token every hello must carry (default: $STORESEP_RIG_TOKEN)");
  rigd_cmd->add_flag("--insecure", rigd.insecure, "allow a --host other than loopback without a token");

  CaptiveArgs captive;
  auto* captive_cmd = app.add_subcommand("captive", "closed-loop captive trajectory on a rig");
  captive_cmd->add_option("decks", captive.decks, "deck files, merged in order")->required()->check(CLI::ExistingFile);
  captive_cmd->add_option("--rig", captive.rig, "sim:CONFIG.toml or tcp://HOST:PORT[?timeout_s=T]")->required();
  auto* captive_output = captive_cmd->add_option("-o,--output", captive.output_h5, "HDF5 trajectory record to write");
  captive_cmd->add_option("--resume", captive.resume, "continue this killed run's record from its last good point, the rig moved back there first (instead of -o)")
      ->check(CLI::ExistingFile)->excludes(captive_output);
  captive_cmd->add_option("--csv", captive.output_csv, "also write a CSV export");
  captive_cmd->add_option("--setup", captive.setup, "rig setup file (needed for tcp:// rigs)")->check(CLI::ExistingFile);
  captive_cmd->add_option("--model", captive.model, "fitted model file: prediction mode model (issue 17)");
  captive_cmd->add_option("--prediction", captive.prediction, "fixed (the deck's data cycle), adaptive (1968) or model")
      ->check(CLI::IsMember({"fixed", "adaptive", "model"}));
  captive_cmd->add_option("--kinematics", captive.kinematics, "exact or report (App. K as written)")
      ->check(CLI::IsMember({"exact", "report"}));
  captive_cmd->add_option("--token-file", captive.token_file,
                          "file holding a tcp:// rig's shared token (default: $STORESEP_RIG_TOKEN)");
  captive_cmd->add_flag("--json", captive.json, "machine-readable summary on stdout");

  GridArgs grid;
  auto* grid_cmd = app.add_subcommand("grid", "grid or free-air test on a rig, reduced to a grid set");
  grid_cmd->add_option("schedules", grid.schedules, "grid schedule files, run in order")->required()->check(CLI::ExistingFile);
  grid_cmd->add_option("--rig", grid.rig, "sim:CONFIG.toml or tcp://HOST:PORT[?timeout_s=T]")->required();
  grid_cmd->add_option("-o,--output", grid.output, "grid set to write (.h5 or .csv)")->required();
  grid_cmd->add_option("--setup", grid.setup, "rig setup file (needed for tcp:// rigs)")->check(CLI::ExistingFile);
  grid_cmd->add_option("--record", grid.record, "HDF5 record of every rig point (default: OUTPUT with .rig.h5)");
  grid_cmd->add_option("--token-file", grid.token_file,
                       "file holding a tcp:// rig's shared token (default: $STORESEP_RIG_TOKEN)");
  grid_cmd->add_flag("--json", grid.json, "machine-readable summary on stdout");

  FitArgs fit;
  auto* fit_cmd = app.add_subcommand("fit", "fit an interference flow-field model to a grid set");
  fit_cmd->add_option("grid", fit.grids, "grid sets (.h5 or .csv), total or interference coefficients; several are "
                      "fitted together")->required();
  fit_cmd->add_option("--freestream", fit.free_stream, "free-air grid set (embedded in the model file)")->required();
  fit_cmd->add_option("-o,--output", fit.output, "model file to write")->required();
  fit_cmd->add_option("--family", fit.family, "model family")->capture_default_str();
  fit_cmd->add_option("--free-stream-axes", fit.free_stream_axes, "alpha_beta or cruciform")->capture_default_str();
  fit_cmd->add_option("--free-stream-smoothing", fit.free_stream_smoothing, "on or off: smooth the free-air readings "
                      "(least-squares surface, leave-one-out) before tabulating; alpha_beta tables")->capture_default_str();
  fit_cmd->add_option("--loss", fit.loss, "huber, cauchy or least_squares")->capture_default_str();
  fit_cmd->add_option("--folds", fit.folds, "k of k-fold cross-validation (0: none)")->capture_default_str()
      ->check(CLI::Range(0, 50));
  fit_cmd->add_option("--time-budget", fit.time_budget_s, "seconds for the selection of basis size, decay length "
                      "and regularisation by cross-validation (default: its own, 30 s at most)")->check(CLI::NonNegativeNumber);
  fit_cmd->add_option("--max-memory-mb", fit.max_memory_mb, "bounded work: the memory the fit's estimate "
                      "(design matrix and Grams) may reach, MiB")->capture_default_str();
  fit_cmd->add_option("--max-grid-points", fit.max_grid_points, "bounded work: the points each grid "
                      "file may hold")->capture_default_str()->check(CLI::PositiveNumber);
  fit_cmd->add_flag("--json", fit.json, "machine-readable summary on stdout");

  ExtendArgs extend;
  auto* extend_cmd = app.add_subcommand("extend", "continue a foreshortened captive trajectory with a fitted model");
  extend_cmd->add_option("captive", extend.captive, "captive record (storesep captive)")->required()->check(CLI::ExistingFile);
  extend_cmd->add_option("--model", extend.model, "model file (storesep fit)")->check(CLI::ExistingFile);
  extend_cmd->add_option("--aero", extend.aero_decks, "instead of --model: decks whose aero source to fly "
                         "(tabulated model, analytic field); the trajectory stays the captive's")->check(CLI::ExistingFile);
  extend_cmd->add_option("--until", extend.until_s, "end time, s (default: the deck's t_final_s)")->check(CLI::PositiveNumber);
  extend_cmd->add_option("-o,--output", extend.output_h5, "combined HDF5 record to write")->required();
  extend_cmd->add_option("--csv", extend.output_csv, "also write a CSV export");
  extend_cmd->add_option("--ensemble", extend.ensemble, "members of the uncertainty ensemble (0: no band)")
      ->capture_default_str()->check(CLI::Range(0, 100000));
  extend_cmd->add_option("--seed", extend.seed, "seed of the ensemble's draws")->capture_default_str();
  extend_cmd->add_option("--handoff-points", extend.handoff_points, "measured points the hand-off bias is estimated from")
      ->capture_default_str()->check(CLI::Range(2, 1000));
  extend_cmd->add_option("--fade-length", extend.fade_length_ft, "L_fade of the bias, ft (default: the store reference length l1)")
      ->check(CLI::PositiveNumber);
  extend_cmd->add_option("--attitude-sigma", extend.attitude_sigma_deg, "band: standard deviation of a constant "
                         "error of the rig data's attitude to the wind (positioning accuracy), deg")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  extend_cmd->add_option("--position-sigma", extend.position_sigma_ft, "band: standard deviation of a constant "
                         "error of the rig data's position (position readout accuracy), ft full scale")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  extend_cmd->add_option("--roll-sigma", extend.roll_sigma_deg, "band: standard deviation of a constant "
                         "error of the rig data's roll (roll readout accuracy), deg")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  extend_cmd->add_flag("--no-captive-refly", extend.no_captive_refly, "band: every member starts from the "
                       "recorded hand-off state (default: re-flies the captive segment with the readings' scatter)");
  extend_cmd->add_flag("--no-induced-attitude", extend.no_induced_attitude, "take the rig readings as if at the "
                       "store's attitude relative to the aircraft (default: at its attitude to the wind, App. J)");
  extend_cmd->add_flag("--no-free-stream-samples", extend.no_free_stream_samples, "band: every member keeps the "
                       "model file's free-stream table (default: tables rebuilt from the free-air readings with "
                       "their scatter)");
  extend_cmd->add_flag("--no-model-form", extend.no_model_form, "band: no draw of the model file's "
                       "model-form error (default: each member draws its error field, docs/extension.md)");
  extend_cmd->add_flag("--no-bias", extend.no_bias, "no hand-off correction");
  extend_cmd->add_flag("--free-stream-only", extend.free_stream_only, "fly the model file's free stream alone (comparison)");
  extend_cmd->add_option("--threads", extend.threads, "threads for the ensemble (0: all cores)")->capture_default_str()
      ->check(CLI::Range(0, 1024));
  extend_cmd->add_flag("--json", extend.json, "machine-readable summary on stdout");

  PlanGridArgs plan_grid;
  auto* plan_cmd = app.add_subcommand("plan-grid", "grid schedule where new data would narrow an extension's band most");
  plan_cmd->add_option("record", plan_grid.record, "extension record (storesep extend, with its band)")->required()->check(CLI::ExistingFile);
  plan_cmd->add_option("--model", plan_grid.model, "the model file the extension flew")->required()->check(CLI::ExistingFile);
  plan_cmd->add_option("-o,--output", plan_grid.output, "grid schedule to write (TOML, pylon axes)")->required();
  plan_cmd->add_option("--rig", plan_grid.rig, "rig setup (FILE or sim:FILE): points within its travel");
  plan_cmd->add_option("--budget", plan_grid.budget, "grid points to plan (>= 1)")->capture_default_str();
  plan_cmd->add_flag("--json", plan_grid.json, "machine-readable summary on stdout");

  PlotArgs plot;
  auto* plot_cmd = app.add_subcommand("plot", "trajectory figure (SVG) of one or more records");
  plot_cmd->add_option("records", plot.records, "trajectory records, overlaid (or one sweep result: its envelope)")->required()->check(CLI::ExistingFile);
  plot_cmd->add_option("-o,--output", plot.output, "figure to write (.svg)")->required();
  plot_cmd->add_option("--title", plot.title, "figure title");

  SweepArgs sweep;
  auto* sweep_cmd = app.add_subcommand("sweep", "release-envelope or Monte Carlo study (threads; ranks under mpirun)");
  sweep_cmd->add_option("study", sweep.study, "study file (docs/sweep.md)")->required()->check(CLI::ExistingFile);
  sweep_cmd->add_option("-o,--output", sweep.output, "result file (HDF5); resumes from OUTPUT.journal")->required();
  sweep_cmd->add_option("--threads", sweep.threads, "threads per rank (0: the node's cores shared among its ranks)")
      ->capture_default_str()->check(CLI::Range(0, 1024));
  sweep_cmd->add_flag("--json", sweep.json, "machine-readable summary on stdout");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // usage errors are exit code 2 (DESIGN.md section 4)
  }
  try {
    if (*run_cmd) return RunCommand(run);
    if (*deck_cmd) return DeckCommand(deck_files);
    if (*compare_cmd) return CompareCommand(compare);
    if (*show_cmd) return ShowCommand(show_record);
    if (*loads_cmd) return LoadsCommand(loads);
    if (*crosscheck_cmd) return CrosscheckCommand(crosscheck);
    if (*demo_cmd) return DemoCommand(demo);
    if (*rigd_cmd) return RigdCommand(rigd);
    if (*captive_cmd) return CaptiveCommand(captive);
    if (*grid_cmd) return GridCommand(grid);
    if (*sweep_cmd) return SweepCommand(sweep);
    if (*fit_cmd) return FitCommand(fit);
    if (*extend_cmd) return ExtendCommand(extend);
    if (*plot_cmd) return PlotCommand(plot);
    if (*plan_cmd) return PlanGridCommand(plan_grid);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "storesep: %s\n", e.what());
    return 1;
  }
  return 2;
}
