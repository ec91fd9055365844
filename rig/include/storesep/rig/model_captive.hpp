#pragma once
// Model-in-the-loop captive trajectories (issue 17; docs/rig.md, "Model
// prediction"). Between rig points the trajectory flies on a fitted
// flow-field model plus the bias of the rig's readings so far, extrapolated
// as the 1968 report extrapolates coefficients (seeds/001 Section 3.3, Eqs.
// 1-3, applied to the bias); the next rig point is taken when the predicted
// uncertainty of (reading - prediction) would leave the report's acceptance
// band, and a reading outside the band is the report's miss (back up to the
// last good point and fly again).
//
// storesep::rig does not depend on storesep::fitting (DESIGN.md section 1:
// rig and fitting both sit on flowfield): the model comes in through the
// PredictionModel interface below, which apps/ implements over a model file.
#include <string>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/rig/setup.hpp"

namespace storesep::rig {

/// A fitted model as the captive loop uses it.
class PredictionModel {
 public:
  virtual ~PredictionModel() = default;
  /// Total coefficients (free stream plus interference) at a store state.
  virtual const core::AeroSource& aero() const = 0;
  /// 1-sigma of the change of the model's own error between two store
  /// states, per coefficient: what a bias measured at `from` does not know
  /// at `to` (the model-form error where the fit gives one, with its
  /// correlation over the pose).
  virtual core::Coefficients ErrorChangeSigma(const core::AeroQuery& from,
                                              const core::AeroQuery& to) const = 0;
  /// How far the store lies beyond the grid's data, in grid spacings (0
  /// inside): beyond one the model extrapolates and the loop measures at the
  /// data cycle.
  virtual double GridExcursion(const core::AeroQuery& q) const = 0;
  /// 1-sigma scatter of one reading, per coefficient (the fit's noise
  /// estimate of a grid measured on the same installation).
  virtual core::Coefficients ReadingSigma() const = 0;
  /// Mach number of the grid the model was fitted to.
  virtual double mach() const = 0;
  /// The installation the grid was measured on (the setup file's title, as
  /// `storesep grid` writes it); empty if the model file does not say.
  virtual std::string installation() const = 0;
  /// The model file, for messages and the record.
  virtual std::string path() const = 0;
};

/// A model for another Mach number (beyond the setup's mach_tolerance) or
/// another installation (setup title; the store is part of it: a grid is
/// reduced with the installation's store reference, which the deck must
/// match) throws SetupError naming the model file, the setup and what
/// differs. A model file that does not say its installation is refused too.
void CheckModelAgainstRun(const PredictionModel& model, const core::RunConfig& config,
                          const RigSetup& setup);

}  // namespace storesep::rig
