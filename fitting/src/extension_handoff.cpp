// The hand-off state of an extension (extension.hpp, internal/extension_stages.hpp;
// docs/extension.md, "Hand-off correction", "The CTS's induced attitude"):
// the stored deck, the end time and fade length, the readings' pose and
// induced attitude, and the measured-minus-model bias.
#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "storesep/core/deck.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/units.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

using internal::At;
using internal::ReadByRig;
using internal::kMeasured;

core::AeroQuery QueryAtRecordedPoint(const core::TrajectoryRecord& record, std::size_t row,
                                     double mach) {
  core::AeroQuery q;
  q.t_s = At(record, "t_s", row);
  q.mach = mach;
  q.q_psf = At(record, "q_psf", row);
  q.U_R_fps = At(record, "U_R_fps", row);
  q.alpha_rad = core::DegToRad(At(record, "alpha_deg", row));
  q.beta_rad = core::DegToRad(At(record, "beta_deg", row));
  q.w_B_radps = core::Vec3(core::DegToRad(At(record, "p_degps", row)),
                           core::DegToRad(At(record, "q_degps", row)),
                           core::DegToRad(At(record, "r_degps", row)));
  q.p_cg_P_ft = core::Vec3(At(record, "x_p_ft", row), At(record, "y_p_ft", row),
                           At(record, "z_p_ft", row));
  q.p_cg_F_ft =
      core::Vec3(At(record, "x_ft", row), At(record, "y_ft", row), At(record, "z_ft", row));
  // Euler yaw-pitch-roll relative to the pylon and flight axes (App. M, TME seq 2).
  q.R_BP = core::Tme(core::DegToRad(At(record, "psi_p_deg", row)),
                     core::DegToRad(At(record, "theta_p_deg", row)),
                     core::DegToRad(At(record, "phi_p_deg", row)), core::Sequence::kEuler);
  q.R_BF = core::Tme(core::DegToRad(At(record, "psi_deg", row)),
                     core::DegToRad(At(record, "theta_deg", row)),
                     core::DegToRad(At(record, "phi_deg", row)), core::Sequence::kEuler);
  // Pitch-yaw-roll relative to the inertial axes (TME seq 1).
  q.R_BI = core::Tme(core::DegToRad(At(record, "nu_deg", row)),
                     core::DegToRad(At(record, "eta_deg", row)),
                     core::DegToRad(At(record, "omega_deg", row)), core::Sequence::kPitchYawRoll);
  return q;
}

core::AeroQuery AtAttitudeToWind(const core::AeroQuery& q) {
  // The relative wind's direction in body axes from alpha and beta (App. C:
  // alpha = atan2(w_a, u_a), beta = asin(v_a / U_R)), in the inertial axes;
  // only its direction enters the attitude to the wind.
  const double ca = std::cos(q.alpha_rad), sa = std::sin(q.alpha_rad);
  const double cb = std::cos(q.beta_rad), sb = std::sin(q.beta_rad);
  const core::Vec3 wind_I = q.R_BI.transpose() * core::Vec3(ca * cb, sb, sa * cb);
  const core::Mat3 R_BW = core::AttitudeToWindExact(q.R_BI, wind_I, 0.0);
  core::AeroQuery out = q;
  // In the tunnel the rig axes stand for the flight axes: R_BP = R_BW R_PF^T,
  // R_PF^T = R_BF^T R_BP.
  out.R_BP = R_BW * q.R_BF.transpose() * q.R_BP;
  out.R_BF = R_BW;
  out.R_BI = R_BW;
  return out;
}

HandOffBias EstimateHandOffBias(const core::TrajectoryRecord& captive, double mach,
                                const core::AeroSource& model, int points,
                                const std::array<double, 6>& prior_sigma,
                                bool readings_at_attitude_to_wind) {
  if (points < 2) throw std::invalid_argument("hand-off bias: at least 2 points are needed");
  const std::vector<double>& data = captive.column("data_point");
  std::vector<std::size_t> rows;
  for (std::size_t i = captive.size(); i-- > 0 && static_cast<int>(rows.size()) < points;) {
    if (data[i] == 1.0) rows.push_back(i);
  }
  if (rows.size() < 2) {
    throw std::invalid_argument(fmt::format(
        "hand-off bias: the captive record has {} measured point(s); at least 2 are needed",
        rows.size()));
  }
  std::reverse(rows.begin(), rows.end());
  std::array<std::vector<double>, 6> d;
  for (const std::size_t row : rows) {
    const core::AeroQuery q = QueryAtRecordedPoint(captive, row, mach);
    const bool by_rig = readings_at_attitude_to_wind && ReadByRig(captive, row);
    const std::array<double, 6> m =
        model.Evaluate(by_rig ? AtAttitudeToWind(q) : q).coefficients.ToArray();
    for (std::size_t c = 0; c < 6; ++c) d[c].push_back(At(captive, kMeasured[c], row) - m[c]);
  }
  HandOffBias out;
  out.points = static_cast<int>(rows.size());
  out.t_first_s = At(captive, "t_s", rows.front());
  out.t_last_s = At(captive, "t_s", rows.back());
  std::array<double, 6> mean{}, sem{};
  const double n = static_cast<double>(rows.size());
  for (std::size_t c = 0; c < 6; ++c) {
    for (const double v : d[c]) mean[c] += v / n;
    double ss = 0.0;
    for (const double v : d[c]) ss += (v - mean[c]) * (v - mean[c]);
    sem[c] = std::sqrt(ss / (n - 1.0) / n);
  }
  std::array<double, 6> weight, carried, sd;
  for (std::size_t c = 0; c < 6; ++c) {
    const double tau2 = prior_sigma[c] * prior_sigma[c], se2 = sem[c] * sem[c];
    weight[c] = tau2 > 0.0 ? tau2 / (tau2 + se2) : 1.0;
    carried[c] = weight[c] * mean[c];
    sd[c] = std::sqrt(weight[c]) * sem[c];
  }
  out.mean = core::Coefficients::FromArray(mean);
  out.standard_error = core::Coefficients::FromArray(sem);
  out.weight = core::Coefficients::FromArray(weight);
  out.bias = core::Coefficients::FromArray(carried);
  out.sigma = core::Coefficients::FromArray(sd);
  return out;
}

HandOffCorrectedSource::HandOffCorrectedSource(const core::AeroSource& model,
                                               core::Coefficients bias,
                                               core::Vec3 handoff_p_cg_F_ft, double fade_length_ft,
                                               std::string label)
    : model_(model),
      bias_(bias),
      handoff_p_cg_F_ft_(handoff_p_cg_F_ft),
      fade_length_ft_(fade_length_ft),
      label_(std::move(label)) {}

double HandOffCorrectedSource::Weight(const core::AeroQuery& query) const {
  if (!(fade_length_ft_ > 0.0) || std::isinf(fade_length_ft_)) return 1.0;
  return std::exp(-(query.p_cg_F_ft - handoff_p_cg_F_ft_).norm() / fade_length_ft_);
}

core::AeroSample HandOffCorrectedSource::Evaluate(const core::AeroQuery& query) const {
  core::AeroSample s = model_.Evaluate(query);
  s.coefficients = s.coefficients + Weight(query) * bias_;
  return s;
}

std::string HandOffCorrectedSource::Describe() const {
  return fmt::format("{} + hand-off bias faded over {:.3g} ft", model_.Describe(),
                     fade_length_ft_);
}

namespace internal {

std::array<double, 6> ModelOwnError(const ExtensionModel& model) {
  std::array<double, 6> out{};
  for (std::size_t c = 0; c < 6; ++c) out[c] = std::hypot(model.model_error[c], model.free_stream_error[c]);
  return out;
}

bool DrawsModelForm(const ExtensionModel& model) {
  return model.model_form && !model.model_form->empty();
}

std::array<double, 6> MemberConstantError(const ExtensionModel& model) {
  return DrawsModelForm(model) ? model.free_stream_error : ModelOwnError(model);
}

NominalSource::NominalSource(const ExtensionModel& model) : source_(model.source.get()) {
  if (!source_) {
    flow_field_ = std::make_unique<flowfield::FlowFieldAeroSource>(model.free_stream,
                                                                   model.interference, "model");
    source_ = flow_field_.get();
  }
}

void CheckInputs(const core::TrajectoryRecord& captive, const ExtensionModel& model) {
  if (captive.size() == 0) throw std::invalid_argument("the captive record has no points");
  if (captive.snapshot.reals.empty() && captive.snapshot.integers.empty()) {
    throw std::invalid_argument(
        "the captive record has no snapshot (was the run killed before it finished?)");
  }
  if (!model.free_stream && !model.source) {
    throw std::invalid_argument("extension: no free-stream model and no aero source");
  }
}

HandOffState PrepareHandOff(const core::TrajectoryRecord& captive, const ExtensionModel& model,
                            const core::AeroSource& nominal, const ExtensionOptions& options) {
  HandOffState s;
  s.config = core::ParseDeckString(captive.header.deck_text, "captive deck").config;
  const std::size_t last = captive.size() - 1;
  s.t_handoff_s = At(captive, "t_s", last);
  const double until =
      std::isnan(options.until_s) ? s.config.termination.t_final_s : options.until_s;
  if (!(until > s.t_handoff_s)) {
    throw std::invalid_argument(
        fmt::format("extension: end time {:.4f} s is not after the hand-off at {:.4f} s", until,
                    s.t_handoff_s));
  }
  s.config.termination.t_final_s = until;
  // Default: the store's reference length l_1 (its diameter for a bomb or a
  // tank), the scale over which the store leaves the local flow it was
  // measured in.
  s.fade_length_ft = !std::isnan(options.fade_length_ft) ? options.fade_length_ft
                     : s.config.store.l1_ft > 0.0        ? s.config.store.l1_ft
                                                         : 2.0;
  s.mach = s.config.flight.mach;
  // A CTS took the captive readings at the store's attitude to the wind
  // (App. J), not at its attitude relative to the aircraft (Vol. I Section
  // 3.6 item 1; docs/extension.md, "The CTS's induced attitude"). A captive
  // loop's record has the rig's own table.
  s.induced_attitude_corrected = options.correct_induced_attitude && captive.aux.count("rig") > 0;
  const core::AeroQuery handoff_query = QueryAtRecordedPoint(captive, last, s.mach);
  if (options.correct_bias) {
    // Prior of the true bias: the model's own error (its model error, or its
    // model-form error at the hand-off pose, and the free-stream data's),
    // what it says it may be off by at the hand-off.
    std::array<double, 6> prior = ModelOwnError(model);
    if (DrawsModelForm(model)) {
      const std::array<double, 6> form =
          model.model_form
              ->Sigma(PoseVectorOf(
                  flowfield::StorePose::FromMatrix(handoff_query.p_cg_P_ft, handoff_query.R_BP)))
              .ToArray();
      for (std::size_t c = 0; c < 6; ++c) prior[c] = std::hypot(form[c], model.free_stream_error[c]);
    }
    s.bias = EstimateHandOffBias(captive, s.mach, nominal, options.handoff_points, prior,
                                 s.induced_attitude_corrected);
  }
  if (s.induced_attitude_corrected && ReadByRig(captive, last)) {
    s.induced_attitude_error = nominal.Evaluate(AtAttitudeToWind(handoff_query)).coefficients -
                               nominal.Evaluate(handoff_query).coefficients;
  }
  s.handoff_p_cg_F_ft = handoff_query.p_cg_F_ft;
  return s;
}

}  // namespace internal

}  // namespace storesep::fitting
