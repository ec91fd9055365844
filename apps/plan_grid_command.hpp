#pragma once
// storesep plan-grid (issue 15, point 4; docs/extension.md, "Planning the
// next grid"): a grid schedule of the poses where new data would shrink an
// extension's band most, by the model's own model-form error.
#include <string>

namespace storesep::apps {

struct PlanGridArgs {
  std::string record;  ///< an extension's combined record (with /band)
  std::string model;   ///< the model file the extension flew
  std::string output;  ///< the schedule to write (TOML)
  std::string rig;     ///< rig setup (FILE or sim:FILE) whose travel the points must fit; empty: none
  int budget = 40;
  bool json = false;
};

int PlanGridCommand(const PlanGridArgs& args);

}  // namespace storesep::apps
