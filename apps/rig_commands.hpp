#pragma once
// The rig subcommands (rigd, captive, grid) as plain functions; main.cpp
// parses the arguments into these structs. Exit codes of DESIGN.md section 4:
// 0 success, 1 the run ended abnormally (a rig fault, a limit, aborted), 2 bad
// input or usage.
#include <string>
#include <vector>

namespace storesep::apps {

struct RigdArgs {
  std::string config;  ///< virtual-tunnel file
  int port = 0;        ///< 0: an ephemeral port (printed)
  std::string host = "127.0.0.1";
  double time_scale = -1.0;  ///< < 0: the file's
  /// Seconds without a request before the rig is stopped and freed.
  double idle_timeout_s = 60.0;
  std::string token_file;  ///< the shared token's file; empty: STORESEP_RIG_TOKEN, if set
  bool insecure = false;   ///< allow a non-loopback --host without a token
};

struct CaptiveArgs {
  std::vector<std::string> decks;
  std::string rig;  ///< sim:CONFIG.toml or tcp://HOST:PORT[?timeout_s=T]
  std::string output_h5;
  std::string output_csv;  ///< empty: none
  std::string setup;       ///< rig setup file (required for tcp://; overrides a sim: file's)
  std::string prediction;  ///< "", "fixed", "adaptive" or "model"
  std::string model;       ///< --model MODEL.h5: mode "model" with this file
  std::string kinematics;  ///< "", "exact" or "report"
  std::string token_file;  ///< a tcp:// rig's shared token; empty: STORESEP_RIG_TOKEN, if set
  bool json = false;
  std::string resume;  ///< a killed run's record to continue (instead of output_h5)
};

struct GridArgs {
  std::vector<std::string> schedules;
  std::string rig;
  std::string output;  ///< .h5 or .csv grid set
  /// HDF5 record of every rig point (the /rig table), written as it happens;
  /// empty: the output's path with its extension replaced by ".rig.h5".
  std::string record;
  std::string setup;
  std::string token_file;  ///< a tcp:// rig's shared token; empty: STORESEP_RIG_TOKEN, if set
  bool json = false;
};

int RigdCommand(const RigdArgs& args);
int CaptiveCommand(const CaptiveArgs& args);
int GridCommand(const GridArgs& args);

}  // namespace storesep::apps
