#pragma once
// Extension of a foreshortened captive trajectory with a flow-field model
// (issue 8; Vol. I Section 3.4 item 7 and Fig. 28; docs/extension.md): the
// run resumes from the captive record's snapshot exactly (integrator state
// and derivative history, extrapolator stacks, module flags and timers) and
// integrates on against the model, with
//   * a hand-off correction: the bias of the last measured coefficients
//     against the model at the same states, carried across the hand-off and
//     faded out with the distance the store travels from the hand-off point;
//   * an uncertainty band: an ensemble over the model's parameter samples and
//     the bias's standard error, reduced to percentile bands of position and
//     attitude over time;
//   * one combined record: the captive points (source "rig"), then the
//     extended points (source "extension") on one time axis.

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/crosscheck.hpp"
#include "storesep/core/record.hpp"
#include "storesep/fitting/expansion_model.hpp"
#include "storesep/fitting/grid_coverage.hpp"
#include "storesep/fitting/model_form_error.hpp"
#include "storesep/flowfield/free_stream.hpp"
#include "storesep/flowfield/grid_set.hpp"
#include "storesep/flowfield/interference.hpp"

namespace storesep::fitting {

/// The captive measurements' bias against the model at the hand-off.
struct HandOffBias {
  /// What is carried: the posterior mean of the true bias, weight x mean.
  core::Coefficients bias;
  core::Coefficients sigma;  ///< its posterior standard deviation
  core::Coefficients mean;   ///< mean of (measured - model) over the points
  core::Coefficients standard_error;  ///< standard error of that mean
  /// tau^2 / (tau^2 + se^2) with tau the prior standard deviation of the
  /// true bias (the model's own error estimate); 1 without a prior.
  core::Coefficients weight;
  int points = 0;          ///< measured (data) points used
  double t_first_s = 0.0;  ///< time of the first and last of them
  double t_last_s = 0.0;
};

/// The model's coefficients at a recorded point (row of `record`), from its
/// recorded pose relative to the pylon (x_p_ft .. phi_p_deg) and the flight
/// and inertial axes, alpha, beta and dynamic pressure, at flight Mach `mach`.
core::AeroQuery QueryAtRecordedPoint(const core::TrajectoryRecord& record, std::size_t row,
                                     double mach);

/// The query of the reading a CTS takes for the flight state `q`: the model
/// is set at the store's attitude to the wind R_BW (App. J,
/// core::AttitudeToWindExact), so the relative wind comes from the same body
/// direction (alpha, beta, position, rates: q's), but its attitude relative
/// to the aircraft model is R_BW R_PF^T instead of the store's R_BP: off by
/// the induced angles of the cg velocity, an interference the CTS cannot
/// simulate (Vol. I Section 3.6 item 1; docs/rig.md, "What a CTS cannot
/// simulate").
core::AeroQuery AtAttitudeToWind(const core::AeroQuery& q);

/// The bias from the last `points` measured points of `captive` (rows with
/// data_point = 1, the rig's readings): measured C_x minus the model's at the
/// same states, their mean m and its standard error se. With a prior
/// standard deviation tau_c > 0 of the true bias (the model's own error,
/// CN .. Cn order), the carried bias is the posterior mean of a true bias
/// ~ N(0, tau^2) observed with N(0, se^2) noise: w m, w = tau^2 / (tau^2 +
/// se^2), standard deviation sqrt(w) se (a difference the scatter explains
/// is not carried in full); tau_c = 0: no prior, m itself (w = 1, sigma =
/// se). docs/extension.md, "Hand-off correction". Throws
/// std::invalid_argument if the record has fewer than two measured points.
/// `readings_at_attitude_to_wind`: the readings are a CTS's, taken with the
/// model at the store's attitude to the wind (App. J); at the points of
/// source "rig" the model is then evaluated where they were taken
/// (AtAttitudeToWind), so that the bias is the model's error and not the
/// CTS's induced-attitude error (the points of an earlier extension stay at
/// the recorded pose).
HandOffBias EstimateHandOffBias(const core::TrajectoryRecord& captive, double mach,
                                const core::AeroSource& model, int points,
                                const std::array<double, 6>& prior_sigma = {},
                                bool readings_at_attitude_to_wind = false);

/// The scatter of the captive record's measured coefficients (rows with
/// data_point = 1 after release), per coefficient. The readings are split
/// into segments at the events the record holds (the ejectors' force
/// switching off or on between two readings, columns fe1_lb / fe2_lb; a
/// rig reposition, /rig events 4 and 5); within a segment each run of five
/// readings gives the residual of the middle one from the cubic through the
/// other four, r = C_k - sum_j w_j C_j (w_j the Lagrange weights at t_k),
/// whose variance is sigma^2 (1 + sum w_j^2) for independent readings; a
/// smooth history leaves only its fourth derivative. sigma is the trimmed
/// scale of z = r / sqrt(1 + sum w_j^2): the smallest 90 % of z^2, their mean
/// over its expectation for normal z (docs/extension.md, "Uncertainty
/// band"). Zero without a segment of five readings.
core::Coefficients ReadingScatter(const core::TrajectoryRecord& captive);

/// A captive record's readings as a member re-flies them: the coefficient
/// history (core::RecordCoefficientSource) plus the member's own scatter,
/// one draw of N(0, sigma_c) per coefficient at each queried time (a
/// function of (seed, time) only, so the multiple passes over a data point
/// see the same reading), moved by the member's model from where the rig
/// read to where the member is:
///   C(q) = C_rec(t) + sigma N(0, 1) + model(q) - model_rec(t),
/// model_rec(t) the model at the recorded states (at the CTS's attitude to
/// the wind, AtAttitudeToWind, for a CTS's readings: points of source "rig"
/// when `at_attitude_to_wind`), linear in t between the record's points. The member's coefficients follow its own state, and
/// a CTS's readings lose the induced-attitude error of Vol. I Section 3.6
/// item 1 (docs/extension.md, "Uncertainty band"). With sigma = 0, a CTS's
/// readings of a field re-flown with that field give the flight in it.
class RefliedReadingsSource final : public core::AeroSource {
 public:
  /// `readings` (the coefficient history of `record`) and `model` must
  /// outlive this source.
  RefliedReadingsSource(const core::TrajectoryRecord& record,
                        const core::RecordCoefficientSource& readings, const core::AeroSource& model,
                        double mach, bool at_attitude_to_wind, std::array<double, 6> sigma,
                        std::uint64_t seed);
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return readings_.Label(); }
  std::string Describe() const override {
    return readings_.Describe() + " with scatter, moved to the member's state";
  }

 private:
  const core::RecordCoefficientSource& readings_;
  const core::AeroSource& model_;
  std::vector<double> t_;                  ///< the record's times
  std::vector<core::Coefficients> at_rec_;  ///< model_rec at them
  std::array<double, 6> sigma_;
  std::uint64_t seed_;
};

/// The model plus the hand-off bias faded with the distance d the cg has
/// travelled from the hand-off point (flight axes):
///   C = C_model + w(d) b,   w(d) = exp(-d / L_fade)
/// (L_fade <= 0 or infinite: no fade). The measured-minus-model bias belongs
/// to where it was measured; as the store leaves, the model is what is known.
class HandOffCorrectedSource final : public core::AeroSource {
 public:
  /// `model` must outlive this source.
  HandOffCorrectedSource(const core::AeroSource& model, core::Coefficients bias,
                         core::Vec3 handoff_p_cg_F_ft, double fade_length_ft,
                         std::string label = "extension");
  core::AeroSample Evaluate(const core::AeroQuery& query) const override;
  std::string Label() const override { return label_; }
  std::string Describe() const override;
  /// The fade weight w at `query`.
  double Weight(const core::AeroQuery& query) const;

 private:
  const core::AeroSource& model_;
  core::Coefficients bias_;
  core::Vec3 handoff_p_cg_F_ft_;
  double fade_length_ft_;
  std::string label_;
};

struct ExtensionOptions {
  /// End time, s; NaN: the deck's t_final.
  double until_s = std::numeric_limits<double>::quiet_NaN();
  int handoff_points = 5;  ///< measured points the bias is estimated from
  bool correct_bias = true;
  /// L_fade, ft; NaN: the store's reference length (deck store.l1_ft, else 2 ft).
  double fade_length_ft = std::numeric_limits<double>::quiet_NaN();
  /// Ensemble members for the band (0: no band). Each draws the model's
  /// parameters (if it has samples), carries a fraction lambda ~ U(0, 1) of
  /// the bias and adds N(0, sigma_b).
  int ensemble = 100;
  /// Standard deviation of a constant error in the rig data's attitude to
  /// the wind, deg (the CTS's positioning accuracy: the grid and the captive
  /// readings share it, so neither the fit nor the hand-off bias can see it).
  /// Each member then flies its source at alpha + d_alpha, beta + d_beta,
  /// both ~ N(0, attitude_sigma_deg), constant along its path. 0: none.
  double attitude_sigma_deg = 0.0;
  /// The same for the rig's position readouts, ft full scale: each member's
  /// readings and model taken with the cg moved by dp ~ N(0, sigma) per
  /// pylon axis, constant along its path. 0: none.
  double position_sigma_ft = 0.0;
  /// The same for the roll readout, deg: the model rolled about its X axis
  /// by d_phi ~ N(0, roll_sigma_deg), constant along the member's path (a
  /// CTS's roll drive has the largest full-scale travel, 720 deg on the 4T:
  /// 0.2 % of it is 1.44 deg). 0: none.
  double roll_sigma_deg = 0.0;
  /// Each member first re-flies the captive segment from release through
  /// the record's coefficient history plus its own draw of the readings'
  /// scatter (ReadingScatter) and the attitude offset above, and extends
  /// from where that lands: the band then holds the hand-off state's own
  /// uncertainty. Off: every member starts from the recorded hand-off.
  bool refly_captive = true;
  /// The readings of a CTS's captive record (one with the captive loop's
  /// /rig table) were taken at the store's attitude to the wind: the hand-off bias compares them with the
  /// model there (AtAttitudeToWind), and the re-flown captive segments move
  /// them to the store's attitude relative to the aircraft with the member's
  /// model. Off: readings and model are compared at the recorded pose.
  bool correct_induced_attitude = true;
  std::uint64_t seed = 1;
  int threads = 0;  ///< 0: all cores
  /// Progress of the nominal run (t, t_final) and of the ensemble (members
  /// done, members); the latter is called from worker threads, one at a time.
  std::function<void(double, double)> progress;
  std::function<void(double, double)> ensemble_progress;
};

/// One band of the ensemble: percentiles at the nominal run's recorded times.
struct ExtensionBand {
  std::vector<double> t_s;
  /// [quantity][time] for x, y, z (ft, flight axes) and psi, theta, phi (deg).
  std::array<std::vector<double>, 6> lo, median, hi;  ///< 2.5 %, 50 %, 97.5 %
  int members = 0;
};

/// Quantity names of the band (record column names), in band order.
inline constexpr std::array<const char*, 6> kBandQuantities = {"x_ft", "y_ft", "z_ft",
                                                              "psi_deg", "theta_deg", "phi_deg"};

struct ExtensionResult {
  HandOffBias bias;
  double fade_length_ft = 0.0;
  double handoff_t_s = 0.0;
  core::Termination captive_termination;
  core::Termination termination;  ///< of the extension
  std::size_t captive_points = 0;
  std::size_t extended_points = 0;
  /// First extended time at which the model left its data (NaN: never).
  double first_extrapolated_t_s = std::numeric_limits<double>::quiet_NaN();
  /// The captive readings' scatter the members re-flew with (zero if they
  /// did not).
  core::Coefficients reading_scatter;
  /// Whether the readings were taken as a CTS's (correct_induced_attitude and
  /// a rig record), and the model's coefficients at the last captive point
  /// at the CTS's attitude to the wind minus at the store's attitude in
  /// flight: the readings' error from the induced attitude (zero when not
  /// corrected).
  bool induced_attitude_corrected = false;
  core::Coefficients induced_attitude_error;
  ExtensionBand band;
  /// Whether the band's members drew the model-form error.
  bool model_form_in_band = false;
  /// Where the nominal extension leaves the grid's box (empty t_s: no box).
  TrajectoryCoverage coverage;
};

/// What the extension flies against: the free stream plus an interference
/// model (null: the free stream alone), and optional parameter samples of that
/// model for the band (empty: the band reflects the bias uncertainty only);
/// or, if `source` is set, that aero source as it is (a tabulated model, an
/// analytic field: anything a deck names), with the bias uncertainty only.
struct ExtensionModel {
  std::shared_ptr<const flowfield::FreeStreamModel> free_stream;
  std::shared_ptr<const flowfield::InterferenceModel> interference;
  std::vector<std::shared_ptr<const flowfield::InterferenceModel>> samples;
  std::string description;  ///< e.g. the model file's path
  std::shared_ptr<const core::AeroSource> source;
  /// The model's own error per coefficient (CN .. Cn), a standard deviation
  /// beyond its parameter uncertainty (ExpansionInterference::model_error):
  /// each member adds one draw of it, constant along its path.
  std::array<double, 6> model_error{};
  /// The free-stream data's own error per coefficient (a standard deviation:
  /// a free-stream table interpolates scattered free-air readings): each
  /// member adds one draw of it, constant along its path.
  std::array<double, 6> free_stream_error{};
  /// Free-stream tables rebuilt from the free-air readings plus a new draw of
  /// their scatter (MakeFreeStreamSamples; empty: none). Member i takes
  /// sample i (cycled) for the split of the total into free stream and
  /// interference, which the grid does not fix: the grid measured
  /// FS(alpha_g) + I at each pose, alpha_g the pose's geometric angle of
  /// attack (body X against the flight axes), so the member flies
  ///   C = model(q) + d(alpha, beta) - d(alpha_g, beta_g),  d = FS_i - FS,
  /// the same total wherever the store is at its geometric angles (in the
  /// grid, and a CTS's readings), another where the cg velocity's induced
  /// angles tilt the wind (the flight, and the induced-attitude correction).
  std::vector<std::shared_ptr<const flowfield::FreeStreamModel>> free_stream_samples;
  /// The model's model-form error (model_form_error.hpp; null or empty: the
  /// band lacks it): each member adds one draw of its error field, correlated
  /// along the path, in place of the constant model_error draw; the hand-off
  /// bias's prior takes its sigma at the hand-off pose.
  std::shared_ptr<const ModelFormError> model_form;
  /// The pose box of the model's grid, for the coverage report (unset: none).
  std::optional<PoseBox> grid_box;
};

/// `count` free-stream tables read with `options` from the points of
/// `free_air` whose coefficients are `table`'s there plus N(0, noise_sigma_c)
/// (the free-air data's scatter, FreeStreamSmoothing::noise_sigma): a
/// parametric bootstrap of the table, whose samples spread about it as it
/// spreads about the truth (the same noise, so the smoothing chooses as it
/// did). Seeded by (seed, sample).
std::vector<std::shared_ptr<const flowfield::FreeStreamModel>> MakeFreeStreamSamples(
    const flowfield::GridSet& free_air, const flowfield::FreeStreamModel& table,
    const flowfield::FreeStreamTableOptions& options, const std::array<double, 6>& noise_sigma,
    std::uint64_t seed, int count);

/// An extended record against a reference trajectory (e.g. the true field's).
struct ExtensionAccuracy {
  int compared = 0;                  ///< common times at or after t_from
  double t_end_s = 0.0;              ///< the last common time
  double position_error_ft = 0.0;    ///< |r - r_ref| of the cg at t_end (x, y, z)
  double peak_attitude_error_deg = 0.0;  ///< max over t >= t_from of |d psi|, |d theta|, |d phi|
  double peak_attitude_t_s = 0.0;
  /// Fraction of the band's times after t_from at which the reference lies
  /// inside the 95 % band, per quantity (kBandQuantities order) and for all
  /// six at once; NaN without a band.
  std::array<double, 6> band_coverage{};
  double band_coverage_all = std::numeric_limits<double>::quiet_NaN();
};

/// Compares `extended` with `reference` at their common times (within 1e-9 s).
/// Throws std::invalid_argument if they have no common time after t_from.
ExtensionAccuracy CompareWithReference(const core::TrajectoryRecord& extended,
                                       const core::TrajectoryRecord& reference, double t_from_s);

/// Continues `captive` (a record with a snapshot) with `model`. `sink` gets
/// the combined record: the captive header (deck, integrator) with the
/// captive's auxiliary tables plus /handoff, /band and /segments, the captive
/// points and aux rows, the extended points as they are integrated, the band
/// rows, and Finish with the extension's snapshot; the termination's reason
/// names both segments. Throws std::invalid_argument for a record that cannot
/// be extended (no snapshot, no points, end time not after the hand-off).
ExtensionResult ExtendCaptive(const core::TrajectoryRecord& captive, const ExtensionModel& model,
                              core::RecordSink* sink, const ExtensionOptions& options = {});

}  // namespace storesep::fitting
