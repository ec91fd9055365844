#pragma once
// The Adams-Moulton step chosen by a tolerance (issue 16; docs/integration.md,
// "The step chosen by a tolerance"). Pilot runs of the same deck and source at
// halving steps measure the error model e(dt) = C dt^p: the differences of
// successive levels give the observed order p and, by Richardson's estimate,
// the error of the finest level, e_k = d_k / (2^p - 1). The chosen dt is the
// largest, between the pilots' coarsest and finest, whose predicted error
// is half the tolerance.
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"

namespace storesep::core {

/// Coarsest pilot step of a model-driven run, s: fine enough that the
/// sample decks' events (ejector strokes of about 50 ms) are resolved.
inline constexpr double kCoarsestPilotStep_s = 0.016;
/// Pilot levels at most: the finest is the coarsest / 2^(kPilotLevels - 1).
inline constexpr int kPilotLevels = 10;

struct StepChoice {
  double dt_s = 0.0;
  int kint = 1;
  IntegrationConfig::Chosen chosen;
  /// Per pilot level: dt, and the estimated largest error of the level (ft,
  /// deg; NaN for the first two, before an order is observed).
  std::vector<double> pilot_dt_s, pilot_error_ft, pilot_error_deg;
};

/// With integration.tolerance_ft or tolerance_deg set: the step that keeps
/// the run's largest position and attitude error within them. A model-driven
/// run chooses its data cycle with it (kint 1: a data point at every step); a
/// CTS run (`hold_data_cycle`) keeps its data cycle, dt * kint, and chooses
/// only dt (kint 1 or even). Throws std::invalid_argument naming the key if
/// the tolerance is not met by the finest pilot (dt of the coarsest / 512)
/// or a pilot ends abnormally. Precondition: a valid config with a tolerance.
StepChoice ChooseStep(const RunConfig& config, const AeroSource& aero, bool hold_data_cycle);

/// The config with the choice's dt, kint and figures.
RunConfig WithStep(const RunConfig& config, const StepChoice& choice);

/// WithStep(config, ChooseStep(...)) where a tolerance is set, else config.
RunConfig ApplyTolerance(const RunConfig& config, const AeroSource& aero, bool hold_data_cycle);

}  // namespace storesep::core
