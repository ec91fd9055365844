#pragma once
// storesep extend, plot and demo: wiring of fitting::ExtendCaptive, the SVG
// figures of storesep::plot and the end-to-end demo (docs/extension.md,
// docs/demo.md).
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace storesep::apps {

struct ExtendArgs {
  std::string captive;  ///< CAPTIVE.h5
  std::string model;    ///< MODEL.h5 of `storesep fit`
  /// Instead of a model file: decks whose aero source the extension flies
  /// (a tabulated model, an analytic field); the trajectory settings stay the
  /// captive record's.
  std::vector<std::string> aero_decks;
  double until_s = std::numeric_limits<double>::quiet_NaN();
  std::string output_h5;
  std::string output_csv;
  bool json = false;
  int ensemble = 100;
  std::uint64_t seed = 1;
  int handoff_points = 5;
  double fade_length_ft = std::numeric_limits<double>::quiet_NaN();
  double attitude_sigma_deg = 0.0;
  double position_sigma_ft = 0.0;  ///< band: the rig's position readout error, ft full scale
  double roll_sigma_deg = 0.0;     ///< band: the rig's roll readout error, deg
  bool no_bias = false;
  bool no_captive_refly = false;  ///< members start from the recorded hand-off state
  /// Members keep the model file's free-stream table (no resampled split).
  bool no_free_stream_samples = false;
  /// Members do not draw the model file's model-form error.
  bool no_model_form = false;
  /// The rig readings are not moved from the CTS's attitude to the wind.
  bool no_induced_attitude = false;
  bool free_stream_only = false;  ///< fly the model file's free stream alone (comparison)
  int threads = 0;
};

struct PlotArgs {
  std::vector<std::string> records;
  std::string output;  ///< FIG.svg
  std::string title;
};

struct DemoArgs {
  std::string out_dir = "demo-out";
  bool json = false;
};

/// Exit 0: the extension ended normally; 1: abnormally; 2: bad input.
int ExtendCommand(const ExtendArgs& args);
int PlotCommand(const PlotArgs& args);
/// The main job end to end on the built-in virtual tunnel (docs/demo.md).
int DemoCommand(const DemoArgs& args);

}  // namespace storesep::apps
