#pragma once
// The stages of ExtendCaptive (extension.hpp; docs/extension.md), not API:
//   hand-off state  extension_handoff.cpp  deck, end time, fade length, bias,
//                                          induced attitude at the hand-off
//   members         extension_members.cpp  one member's draws, its aero-source
//                                          chain, its captive re-fly, the
//                                          ensemble over threads
//   band            extension_band.cpp     percentiles of the members' series
//   record          extension_record.cpp   the combined record's header, aux
//                                          tables and rows
//   extension.cpp   ExtendCaptive: the orchestration of the four.
#include <algorithm>
#include <array>
#include <cassert>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/crosscheck.hpp"
#include "storesep/core/record.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/flowfield/flow_field_source.hpp"

namespace storesep::fitting::internal {

// ---- shared helpers ---------------------------------------------------------

/// The measured coefficients' columns of a record, CN .. Cn order.
inline constexpr std::array<const char*, 6> kMeasured = {"CN_x", "CY_x", "CA_x",
                                                         "Cl_x", "Cm_x", "Cn_x"};

inline double At(const core::TrajectoryRecord& record, const char* column, std::size_t row) {
  return record.column(column).at(row);
}

/// Whether the point was a rig's reading: in a record extended before, the
/// extension's points are the model's (source "extension"), not the CTS's.
inline bool ReadByRig(const core::TrajectoryRecord& record, std::size_t row) {
  return record.sources.at(row) == "rig";
}

/// A member's own noise stream: SplitMix64 of (seed, member) so that the band
/// does not depend on the number of threads.
std::uint64_t MemberSeed(std::uint64_t seed, int member);

/// Linear interpolation of (t, y) at time s (held at the ends; t ascending,
/// not empty): numbers, or anything with + and a scalar product
/// (core::Coefficients).
template <typename V>
V Interpolate(const std::vector<double>& t, const std::vector<V>& y, double s) {
  assert(!t.empty() && t.size() == y.size());
  if (s <= t.front()) return y.front();
  if (s >= t.back()) return y.back();
  const auto it = std::upper_bound(t.begin(), t.end(), s);
  const std::size_t j = static_cast<std::size_t>(it - t.begin());
  const double f = (s - t[j - 1]) / (t[j] - t[j - 1]);
  return y[j - 1] + f * (y[j] - y[j - 1]);
}

/// The model's own error per coefficient (CN .. Cn), a standard deviation:
/// hypot(model_error, free_stream_error). The hand-off bias's prior and each
/// member's constant model-error draw.
std::array<double, 6> ModelOwnError(const ExtensionModel& model);

/// Whether the members draw the model-form error field (ExtensionModel::
/// model_form set and not empty).
bool DrawsModelForm(const ExtensionModel& model);

/// A member's constant model-error draw's standard deviation: ModelOwnError,
/// or with the model-form error (whose field holds the model's own part)
/// the free-stream data's error alone.
std::array<double, 6> MemberConstantError(const ExtensionModel& model);

/// Collects a run's time series of the band quantities (kBandQuantities)
/// and its final snapshot.
class SeriesSink final : public core::RecordSink {
 public:
  void Begin(const core::RecordHeader&) override {}
  void Append(const core::TrajectoryPoint& p) override;
  void Finish(const core::Termination&, const core::StateSnapshot& s) override { snapshot = s; }
  std::vector<double> t;
  std::array<std::vector<double>, 6> values;
  core::StateSnapshot snapshot;
};

// ---- hand-off state (extension_handoff.cpp) ---------------------------------

/// What the model flies: ExtensionModel::source, or the free stream plus
/// the interference model.
class NominalSource {
 public:
  /// `model` must outlive this.
  explicit NominalSource(const ExtensionModel& model);
  const core::AeroSource& get() const { return *source_; }

 private:
  std::unique_ptr<flowfield::FlowFieldAeroSource> flow_field_;
  const core::AeroSource* source_;
};

/// The state the extension starts from, read from the captive record.
struct HandOffState {
  core::RunConfig config;       ///< the captive's deck, t_final = the end time
  double t_handoff_s = 0.0;     ///< time of the last captive point
  double mach = 0.0;            ///< flight Mach number of the deck
  double fade_length_ft = 0.0;  ///< L_fade (ExtensionOptions::fade_length_ft)
  /// The readings are a CTS's (ExtensionOptions::correct_induced_attitude
  /// and a /rig table), and their induced-attitude error at the last point.
  bool induced_attitude_corrected = false;
  core::Coefficients induced_attitude_error;
  HandOffBias bias;                  ///< zero unless ExtensionOptions::correct_bias
  core::Vec3 handoff_p_cg_F_ft = core::Vec3::Zero();  ///< cg at the hand-off, flight axes
};

/// Throws std::invalid_argument for a record without points or snapshot, or
/// a model with neither a free stream nor a source (ExtendCaptive).
void CheckInputs(const core::TrajectoryRecord& captive, const ExtensionModel& model);

/// Parses the stored deck, checks the end time (std::invalid_argument if not
/// after the hand-off) and estimates the hand-off state against `nominal`.
HandOffState PrepareHandOff(const core::TrajectoryRecord& captive, const ExtensionModel& model,
                            const core::AeroSource& nominal, const ExtensionOptions& options);

// ---- members (extension_members.cpp) ----------------------------------------

/// `base` plus what `slope` changes by when the rig's readouts are off by
/// constant offsets: base(q) + slope(q') - slope(q), q' the query at
/// alpha + d_alpha, beta + d_beta (rad) and with the cg moved by dp (ft,
/// pylon axes). The coefficients the rig would have read with its attitude
/// to the wind and its position off by the offsets
/// (ExtensionOptions::attitude_sigma_deg, position_sigma_ft).
class ReadoutOffsetSource final : public core::AeroSource {
 public:
  /// `base` and `slope` must outlive this source.
  /// `dphi_rad`: the model rolled about its X axis by that much.
  ReadoutOffsetSource(const core::AeroSource& base, const core::AeroSource& slope,
                      double dalpha_rad, double dbeta_rad, double dphi_rad,
                      const core::Vec3& dp_P_ft)
      : base_(base),
        slope_(slope),
        dalpha_rad_(dalpha_rad),
        dbeta_rad_(dbeta_rad),
        dphi_rad_(dphi_rad),
        dp_P_ft_(dp_P_ft) {}
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override;

 private:
  const core::AeroSource& base_;
  const core::AeroSource& slope_;
  double dalpha_rad_, dbeta_rad_, dphi_rad_;
  core::Vec3 dp_P_ft_;
};

/// `base` with the member's split of the total into free stream and
/// interference (ExtensionModel::free_stream_samples):
///   C(q) = base(q) + d(alpha, beta) - d(alpha_g, beta_g),  d = sample - nominal,
/// alpha_g, beta_g the angles of the body X axis against the flight axes
/// (the wind a grid or a CTS sets the model in).
class FreeStreamSplitSource final : public core::AeroSource {
 public:
  /// `base`, `nominal` and `sample` must outlive this source.
  FreeStreamSplitSource(const core::AeroSource& base, const flowfield::FreeStreamModel& nominal,
                        const flowfield::FreeStreamModel& sample)
      : base_(base), nominal_(nominal), sample_(sample) {}
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override { return base_.Describe() + ", free stream resampled"; }

 private:
  core::Coefficients Delta(double alpha_rad, double beta_rad, double mach) const;
  const core::AeroSource& base_;
  const flowfield::FreeStreamModel& nominal_;
  const flowfield::FreeStreamModel& sample_;
};

/// Everything one ensemble member draws from its own stream
/// (MemberSeed(seed, member)), in the stream's order: lambda, then per
/// coefficient its bias and model-error draws, then (only if asked for)
/// the readout offsets. Constant along the member's path.
struct MemberDraws {
  /// Fraction of the hand-off bias the member carries, U(0, 1)
  /// (docs/extension.md, "Uncertainty band").
  double lambda = 0.0;
  /// The carried bias lambda b + sigma_b z, CN .. Cn.
  std::array<double, 6> bias{};
  /// The model's own error, ModelOwnError z, CN .. Cn.
  std::array<double, 6> model_error{};
  /// Readout offsets of the attitude to the wind, rad (0 without
  /// attitude_sigma_deg), and of the cg, ft, pylon axes (0 without
  /// position_sigma_ft).
  double dalpha_rad = 0.0, dbeta_rad = 0.0;
  /// Readout offset of the model's roll, rad (0 without roll_sigma_deg);
  /// drawn after the others.
  double dphi_rad = 0.0;
  core::Vec3 dp_P_ft = core::Vec3::Zero();
};

/// Member `member`'s draws (MemberDraws' order) from MemberSeed(seed, member).
MemberDraws DrawMember(std::uint64_t seed, int member, const HandOffBias& bias,
                       const std::array<double, 6>& model_own_error,
                       double attitude_sigma_deg, double position_sigma_ft,
                       double roll_sigma_deg = 0.0);

/// One member's aero source, the chain that owns every part of it:
///   interference sample i (or the nominal model)
///   -> FreeStreamSplitSource (free-stream sample i; if the model has them)
///   -> ReadoutOffsetSource (the readout offsets)
///   -> core::OffsetAeroSource (the constant model-error draw)
///   -> ModelFormErrorSource (the model-form error field; if the model has one)
///   -> HandOffCorrectedSource (the carried bias, faded).
/// Evaluate is the last's. Not copyable: the links refer to each other.
class MemberSource final : public core::AeroSource {
 public:
  /// `model` and `nominal` must outlive this source.
  /// `model_form_seed`: the error field's stream is MemberSeed(it, member).
  MemberSource(const ExtensionModel& model, const core::AeroSource& nominal, int member,
               const MemberDraws& draws, const core::Vec3& handoff_p_cg_F_ft,
               double fade_length_ft, std::uint64_t model_form_seed);
  MemberSource(const MemberSource&) = delete;
  MemberSource& operator=(const MemberSource&) = delete;
  core::AeroSample Evaluate(const core::AeroQuery& query) const override {
    return corrected_->Evaluate(query);
  }
  std::string Label() const override { return corrected_->Label(); }
  std::string Describe() const override { return corrected_->Describe(); }
  /// The member's model before the readout offsets, model error and bias:
  /// what moves the re-flown readings to the member's state.
  const core::AeroSource& Base() const { return *base_; }

 private:
  std::unique_ptr<flowfield::FlowFieldAeroSource> sample_;
  std::unique_ptr<FreeStreamSplitSource> split_;
  const core::AeroSource* base_ = nullptr;
  std::unique_ptr<ReadoutOffsetSource> offset_;
  std::unique_ptr<core::OffsetAeroSource> erring_;
  std::unique_ptr<ModelFormErrorField> field_;
  std::unique_ptr<ModelFormErrorSource> formed_;
  std::unique_ptr<HandOffCorrectedSource> corrected_;
};

/// What the ensemble needs; every reference must outlive RunEnsemble.
struct EnsembleInputs {
  const core::TrajectoryRecord& captive;
  const ExtensionModel& model;
  const core::AeroSource& nominal;
  const HandOffState& handoff;
  const core::RecordHeader& header;  ///< passed to every member's run
  const ExtensionOptions& options;
};

/// The members' series (options.ensemble of them) and the readings' scatter
/// they re-flew with (zero without the re-fly).
struct EnsembleRun {
  std::vector<SeriesSink> series;
  core::Coefficients reading_scatter;
};

/// Flies options.ensemble members on options.threads threads (0: all cores).
EnsembleRun RunEnsemble(const EnsembleInputs& in);

// ---- band (extension_band.cpp) -----------------------------------------------

/// The 2.5, 50 and 97.5 % percentiles of the members' series, each
/// interpolated linearly at the times `t_s` (the nominal run's).
ExtensionBand FormBand(const std::vector<double>& t_s, const std::vector<SeriesSink>& series);

// ---- combined record (extension_record.cpp) ----------------------------------

/// The combined record's header and where its tables are.
struct CombinedRecordLayout {
  core::RecordHeader header;
  std::vector<std::string> captive_aux;  ///< the captive's aux tables, header order
  std::size_t handoff_table = 0, segments_table = 0, band_table = 0;
  bool has_coverage = false;
  std::size_t coverage_table = 0;  ///< /coverage, if has_coverage
};

/// The captive's header (deck, integrator) with its aux tables plus
/// /handoff, /segments and /band; `extension_source` describes what the
/// extension flies.
/// With `coverage` also /coverage (the nominal extension against the model
/// grid's box).
CombinedRecordLayout MakeCombinedLayout(const core::TrajectoryRecord& captive, double t_handoff_s,
                                        const std::string& extension_source, bool coverage);

/// The /coverage rows.
void AppendCoverageRows(core::RecordSink& sink, const CombinedRecordLayout& layout,
                        const TrajectoryCoverage& coverage);

/// Begin, the captive's aux rows and points, and the /handoff row.
void BeginCombinedRecord(core::RecordSink& sink, const CombinedRecordLayout& layout,
                         const core::TrajectoryRecord& captive, const ExtensionResult& result);

/// The /band rows.
void AppendBandRows(core::RecordSink& sink, const CombinedRecordLayout& layout,
                    const ExtensionBand& band);

/// The /segments rows and Finish with the extension's termination and
/// `snapshot`.
void FinishCombinedRecord(core::RecordSink& sink, const CombinedRecordLayout& layout,
                          const core::TrajectoryRecord& captive, const ExtensionResult& result,
                          const core::StateSnapshot& snapshot);

}  // namespace storesep::fitting::internal
