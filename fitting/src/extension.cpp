// Extension of a foreshortened captive trajectory (extension.hpp,
// docs/extension.md): ExtendCaptive as the orchestration of its stages
// (internal/extension_stages.hpp): the hand-off state, the nominal
// extension, the ensemble's members, the band and the combined record.
#include "storesep/fitting/extension.hpp"

#include <fmt/core.h>

#include "storesep/core/simulation.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

namespace {

/// Feeds a run's points on to a sink that has already begun (the combined
/// record), keeping the run's own Begin and Finish.
class ContinuationSink final : public core::RecordSink {
 public:
  explicit ContinuationSink(core::RecordSink* out) : out_(out) {}
  void Begin(const core::RecordHeader&) override {}
  void Append(const core::TrajectoryPoint& point) override {
    if (out_) out_->Append(point);
    ++points_;
    using C = core::Column;
    t_.push_back(point[C::kT]);
    pose_.push_back({point[C::kXP], point[C::kYP], point[C::kZP], point[C::kPsiP],
                     point[C::kThetaP], point[C::kPhiP]});
  }
  void Finish(const core::Termination& termination, const core::StateSnapshot& snapshot) override {
    termination_ = termination;
    snapshot_ = snapshot;
  }
  std::size_t points_ = 0;
  std::vector<double> t_;
  std::vector<PoseVector> pose_;  ///< pylon axes, for the coverage report
  core::Termination termination_;
  core::StateSnapshot snapshot_;

 private:
  core::RecordSink* out_;
};

ExtensionResult ResultOf(const core::TrajectoryRecord& captive,
                         const internal::HandOffState& handoff) {
  ExtensionResult result;
  result.handoff_t_s = handoff.t_handoff_s;
  result.captive_termination = captive.termination;
  result.captive_points = captive.size();
  result.fade_length_ft = handoff.fade_length_ft;
  result.induced_attitude_corrected = handoff.induced_attitude_corrected;
  result.bias = handoff.bias;
  result.induced_attitude_error = handoff.induced_attitude_error;
  return result;
}

}  // namespace

ExtensionResult ExtendCaptive(const core::TrajectoryRecord& captive, const ExtensionModel& model,
                              core::RecordSink* sink, const ExtensionOptions& options) {
  internal::CheckInputs(captive, model);
  const internal::NominalSource nominal(model);
  const internal::HandOffState handoff =
      internal::PrepareHandOff(captive, model, nominal.get(), options);
  ExtensionResult result = ResultOf(captive, handoff);
  const HandOffCorrectedSource corrected(nominal.get(), handoff.bias.bias,
                                         handoff.handoff_p_cg_F_ft, handoff.fade_length_ft);

  const internal::CombinedRecordLayout layout = internal::MakeCombinedLayout(
      captive, handoff.t_handoff_s, fmt::format("{} ({})", corrected.Describe(), model.description),
      model.grid_box.has_value());
  if (sink) internal::BeginCombinedRecord(*sink, layout, captive, result);

  // The nominal extension, written as it goes.
  ContinuationSink forward(sink);
  internal::SeriesSink nominal_series;
  core::MultiSink both;
  both.Add(&forward);
  both.Add(&nominal_series);
  core::Simulation nominal_run(handoff.config, corrected, captive.snapshot);
  if (options.progress) nominal_run.SetProgress(options.progress);
  const core::RunSummary summary = nominal_run.Run(&both, layout.header, false);
  result.termination = summary.termination;
  result.extended_points = forward.points_;
  result.first_extrapolated_t_s = summary.first_extrapolated_t_s;
  if (model.grid_box) {
    result.coverage = CoverageOf(forward.t_, forward.pose_, *model.grid_box);
    if (sink) internal::AppendCoverageRows(*sink, layout, result.coverage);
  }
  result.model_form_in_band = internal::DrawsModelForm(model) && options.ensemble > 0;

  // The ensemble: member i flies sample i of the model (cycled if there are
  // fewer) with its own draws, from its own re-flown hand-off state.
  if (options.ensemble > 0) {
    const internal::EnsembleRun ensemble =
        internal::RunEnsemble({captive, model, nominal.get(), handoff, layout.header, options});
    result.reading_scatter = ensemble.reading_scatter;
    result.band = internal::FormBand(nominal_series.t, ensemble.series);
    if (sink) internal::AppendBandRows(*sink, layout, result.band);
  }
  if (sink) internal::FinishCombinedRecord(*sink, layout, captive, result, forward.snapshot_);
  return result;
}

}  // namespace storesep::fitting
