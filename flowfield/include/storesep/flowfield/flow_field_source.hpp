#pragma once
// The flow-field aero source (Vol. I Section 3.4): total store coefficients =
// free-stream coefficients at the store's attitude to the relative wind +
// interference coefficients at its position and attitude relative to the
// aircraft. Implements storesep::core::AeroSource, so the trajectory core runs
// against a tabulated or analytic flow field with no change to core.
#include <memory>
#include <string>

#include "storesep/core/aero_source.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::flowfield {

class FlowFieldAeroSource final : public core::AeroSource {
 public:
  /// `interference` may be null (free stream only: a free-air trajectory).
  /// Throws std::invalid_argument if `free_stream` is null.
  FlowFieldAeroSource(std::shared_ptr<const FreeStreamModel> free_stream,
                      std::shared_ptr<const InterferenceModel> interference,
                      std::string label = "model");

  /// free_stream(alpha_s, beta_s, M) + interference(p_cg_P, R_BP, M), from the
  /// AeroQuery fields p_cg_P_ft, R_BP, alpha_rad, beta_rad and mach;
  /// extrapolated if either part left its data. Does not allocate.
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return label_; }
  std::string Describe() const override;

  /// The two parts separately (for tests, fitting and diagnostics).
  FreeStreamSample FreeStream(const core::AeroQuery& query) const;
  InterferenceSample Interference(const core::AeroQuery& query) const;

  const FreeStreamModel& free_stream() const { return *free_stream_; }
  const InterferenceModel* interference() const { return interference_.get(); }

 private:
  std::shared_ptr<const FreeStreamModel> free_stream_;
  std::shared_ptr<const InterferenceModel> interference_;
  std::string label_;
};

/// The closed-form source of an analytic-field config: its free stream plus
/// the field `name` ("none": the free stream alone). Throws FieldConfigError
/// if the config has no such field.
std::unique_ptr<FlowFieldAeroSource> MakeAnalyticAeroSource(const AnalyticFieldConfig& config,
                                                            const std::string& name);

/// What a deck names as a flow-field aero source (deck keys proposed in
/// docs/flowfield.md, "Deck keys"). Paths are used as given (the deck loader
/// resolves them against the deck's folder).
struct FlowFieldSourceSpec {
  enum class Kind {
    kAnalytic,   ///< a closed-form field of an analytic-field config file
    kTabulated,  ///< an interference grid file plus a free-air (free-stream) file
  };
  Kind kind = Kind::kAnalytic;

  // kAnalytic
  std::string field_config;  ///< data/flowfield/*.toml
  /// [fields.NAME] of that file; "none": the free stream alone.
  std::string field = "wing_pylon";

  // kTabulated
  /// An interference set (content = interference) in pylon axes, structured
  /// over the pose axes; a grid set of total coefficients is reduced with the
  /// free stream below on load. Empty: the free stream alone.
  std::string interference_grid;
  std::string free_stream;  ///< a free-air grid set (.h5 or .csv)
  FreeStreamTableOptions free_stream_options;
  TabulatedInterferenceOptions interference_options;
  GridPointLimit grid_limit;  ///< each of the two files
};

/// Builds the source a spec names. Throws GridError for a grid file that is
/// missing, malformed or unusable (not structured, not free air, grid points
/// whose alpha, beta or Mach lie outside the free-air data when a grid of
/// total coefficients is reduced on load, ...), and FieldConfigError for an
/// analytic-field config that is (both are bad input: exit code 2 in the
/// CLI); std::invalid_argument for a spec without the files its kind needs.
std::unique_ptr<core::AeroSource> MakeFlowFieldAeroSource(const FlowFieldSourceSpec& spec);

}  // namespace storesep::flowfield
