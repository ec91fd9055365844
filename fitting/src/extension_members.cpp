// The ensemble members of an extension's band (extension.hpp,
// internal/extension_stages.hpp; docs/extension.md, "Uncertainty band"):
// each member's draws, its aero-source chain, its re-fly of the captive
// segment and its extension, and the ensemble over threads.
#include <fmt/core.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {

namespace internal {

std::uint64_t MemberSeed(std::uint64_t seed, int member) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (static_cast<std::uint64_t>(member) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

void SeriesSink::Append(const core::TrajectoryPoint& p) {
  using C = core::Column;
  t.push_back(p[C::kT]);
  const std::array<double, 6> v = {p[C::kX],   p[C::kY],     p[C::kZ],
                                   p[C::kPsi], p[C::kTheta], p[C::kPhi]};
  for (std::size_t k = 0; k < v.size(); ++k) values[k].push_back(v[k]);
}

core::AeroSample ReadoutOffsetSource::Evaluate(const core::AeroQuery& query) const {
  core::AeroSample s = base_.Evaluate(query);
  if (dalpha_rad_ == 0.0 && dbeta_rad_ == 0.0 && dphi_rad_ == 0.0 && dp_P_ft_.isZero(0.0))
    return s;
  core::AeroQuery q = query;
  if (dphi_rad_ != 0.0) {
    // The model rolled by d_phi about its X axis: its attitudes and the wind
    // and rates in its axes turn with it.
    const core::Mat3 Rx = core::Tme(0.0, 0.0, dphi_rad_, core::Sequence::kPitchYawRoll);
    q.R_BP = Rx * q.R_BP;
    q.R_BF = Rx * q.R_BF;
    q.R_BI = Rx * q.R_BI;
    q.w_B_radps = Rx * q.w_B_radps;
    const double ca = std::cos(q.alpha_rad), sa = std::sin(q.alpha_rad);
    const double cb = std::cos(q.beta_rad), sb = std::sin(q.beta_rad);
    const core::Vec3 wind = Rx * core::Vec3(ca * cb, sb, sa * cb);
    q.alpha_rad = std::atan2(wind.z(), wind.x());
    q.beta_rad = std::asin(std::clamp(wind.y(), -1.0, 1.0));
  }
  q.alpha_rad += dalpha_rad_;
  q.beta_rad += dbeta_rad_;
  q.p_cg_P_ft += dp_P_ft_;
  // R_FP = R_BF^T R_BP takes the offset to the flight axes.
  q.p_cg_F_ft += (query.R_BF.transpose() * query.R_BP) * dp_P_ft_;
  s.coefficients =
      s.coefficients + slope_.Evaluate(q).coefficients - slope_.Evaluate(query).coefficients;
  return s;
}

std::string ReadoutOffsetSource::Describe() const {
  return fmt::format(
      "{} at alpha {:+.3f}, beta {:+.3f}, roll {:+.3f} deg, cg {:+.3f} {:+.3f} {:+.3f} ft",
      base_.Describe(), core::RadToDeg(dalpha_rad_), core::RadToDeg(dbeta_rad_),
      core::RadToDeg(dphi_rad_), dp_P_ft_.x(), dp_P_ft_.y(), dp_P_ft_.z());
}

core::AeroSample FreeStreamSplitSource::Evaluate(const core::AeroQuery& query) const {
  core::AeroSample s = base_.Evaluate(query);
  const core::Vec3 x_B = query.R_BF * core::Vec3::UnitX();  // flight X in body axes
  const double alpha_g = std::atan2(x_B.z(), x_B.x());
  const double beta_g = std::asin(std::clamp(x_B.y(), -1.0, 1.0));
  const double mach = query.mach;
  s.coefficients = s.coefficients + Delta(query.alpha_rad, query.beta_rad, mach) -
                   Delta(alpha_g, beta_g, mach);
  return s;
}

core::Coefficients FreeStreamSplitSource::Delta(double alpha_rad, double beta_rad,
                                                double mach) const {
  return sample_.Evaluate(alpha_rad, beta_rad, mach).coefficients -
         nominal_.Evaluate(alpha_rad, beta_rad, mach).coefficients;
}

MemberDraws DrawMember(std::uint64_t seed, int member, const HandOffBias& bias,
                       const std::array<double, 6>& model_own_error,
                       double attitude_sigma_deg, double position_sigma_ft,
                       double roll_sigma_deg) {
  flowfield::GaussianNoise noise(MemberSeed(seed, member));
  MemberDraws d;
  // How much of the hand-off difference is the model's error (to be
  // carried) and how much the captive segment's own (sting deflections,
  // positioning; the CTS's induced attitude is already out of it for a
  // CTS's readings) is unknown: each member carries a fraction
  // lambda ~ U(0, 1) of it, plus the estimate's own scatter
  // (docs/extension.md, "Uncertainty band").
  d.lambda = 0.5 * (1.0 + std::erf(noise.Next() / std::sqrt(2.0)));
  const std::array<double, 6> b = bias.bias.ToArray();
  const std::array<double, 6> s = bias.sigma.ToArray();
  for (std::size_t c = 0; c < 6; ++c) {
    d.bias[c] = d.lambda * b[c] + s[c] * noise.Next();
    d.model_error[c] = model_own_error[c] * noise.Next();
  }
  // Drawn last, and only if asked for: a band without them keeps its draws.
  if (attitude_sigma_deg > 0.0) {
    d.dalpha_rad = core::DegToRad(attitude_sigma_deg) * noise.Next();
    d.dbeta_rad = core::DegToRad(attitude_sigma_deg) * noise.Next();
  }
  if (position_sigma_ft > 0.0) {
    for (int k = 0; k < 3; ++k) d.dp_P_ft[k] = position_sigma_ft * noise.Next();
  }
  if (roll_sigma_deg > 0.0) d.dphi_rad = core::DegToRad(roll_sigma_deg) * noise.Next();
  return d;
}

MemberSource::MemberSource(const ExtensionModel& model, const core::AeroSource& nominal,
                           int member, const MemberDraws& draws,
                           const core::Vec3& handoff_p_cg_F_ft, double fade_length_ft,
                           std::uint64_t model_form_seed) {
  const auto i = static_cast<std::size_t>(member);
  if (!model.samples.empty()) {
    sample_ = std::make_unique<flowfield::FlowFieldAeroSource>(
        model.free_stream, model.samples[i % model.samples.size()]);
  }
  const core::AeroSource& interference_sample = sample_ ? *sample_ : nominal;
  if (!model.free_stream_samples.empty() && model.free_stream) {
    split_ = std::make_unique<FreeStreamSplitSource>(
        interference_sample, *model.free_stream,
        *model.free_stream_samples[i % model.free_stream_samples.size()]);
  }
  base_ = split_ ? static_cast<const core::AeroSource*>(split_.get()) : &interference_sample;
  offset_ = std::make_unique<ReadoutOffsetSource>(*base_, *base_, draws.dalpha_rad,
                                                  draws.dbeta_rad, draws.dphi_rad, draws.dp_P_ft);
  erring_ = std::make_unique<core::OffsetAeroSource>(
      *offset_, core::Coefficients::FromArray(draws.model_error));
  const core::AeroSource* last = erring_.get();
  if (DrawsModelForm(model)) {
    // Its own stream: the member's other draws stay as they were.
    field_ = std::make_unique<ModelFormErrorField>(*model.model_form,
                                                   MemberSeed(model_form_seed, member));
    formed_ = std::make_unique<ModelFormErrorSource>(*last, *field_);
    last = formed_.get();
  }
  corrected_ = std::make_unique<HandOffCorrectedSource>(
      *last, core::Coefficients::FromArray(draws.bias), handoff_p_cg_F_ft, fade_length_ft);
}

namespace {

/// The captive segment as the members re-fly it: the deck to the hand-off,
/// through the recorded coefficients (docs/extension.md, "Uncertainty band").
struct Refly {
  core::RecordCoefficientSource readings;
  core::RunConfig config;  ///< the deck's, t_final = the hand-off
  std::array<double, 6> scatter;
};

/// Where member `member`'s captive segment ends: re-flown through the
/// recorded readings plus its own draw of their scatter, moved by the
/// member's model from where the rig read them (for a CTS: at the attitude
/// to the wind) to the member's own state, with the same readout offsets
/// (the readings share them).
core::StateSnapshot ReflyCaptive(const EnsembleInputs& in, const Refly& refly, int member,
                                 const MemberDraws& draws, const MemberSource& source) {
  const RefliedReadingsSource readings(
      in.captive, refly.readings, source.Base(), in.handoff.mach,
      in.handoff.induced_attitude_corrected, refly.scatter,
      MemberSeed(in.options.seed ^ 0xC0FFEE5CA77E4ull, member));
  const ReadoutOffsetSource offset_readings(readings, in.nominal, draws.dalpha_rad,
                                            draws.dbeta_rad, draws.dphi_rad, draws.dp_P_ft);
  SeriesSink captive_part;
  core::Simulation(refly.config, offset_readings).Run(&captive_part, in.header, true);
  return captive_part.snapshot;
}

/// Member `member`: its draws and source, the re-fly (if `refly`), the
/// extension into `out`.
void FlyMember(const EnsembleInputs& in, const Refly* refly, int member, SeriesSink* out) {
  const MemberDraws draws =
      DrawMember(in.options.seed, member, in.handoff.bias, MemberConstantError(in.model),
                 in.options.attitude_sigma_deg, in.options.position_sigma_ft,
                 in.options.roll_sigma_deg);
  const MemberSource source(in.model, in.nominal, member, draws, in.handoff.handoff_p_cg_F_ft,
                            in.handoff.fade_length_ft, in.options.seed ^ 0x3F0E11D5ull);
  const core::StateSnapshot start =
      refly ? ReflyCaptive(in, *refly, member, draws, source) : in.captive.snapshot;
  core::Simulation run(in.handoff.config, source, start);
  run.Run(out, in.header, true);
}

}  // namespace

EnsembleRun RunEnsemble(const EnsembleInputs& in) {
  const int members = in.options.ensemble;
  EnsembleRun out;
  std::unique_ptr<Refly> refly;
  if (in.options.refly_captive) {
    refly = std::make_unique<Refly>(
        Refly{core::RecordCoefficientSource(in.captive), in.handoff.config, {}});
    out.reading_scatter = ReadingScatter(in.captive);
    refly->scatter = out.reading_scatter.ToArray();
    refly->config.termination.t_final_s = in.handoff.t_handoff_s;
  }
  out.series.resize(static_cast<std::size_t>(members));
  std::atomic<int> next{0};
  int done = 0;
  std::mutex progress_mutex;
  auto work = [&] {
    for (int i = next++; i < members; i = next++) {
      FlyMember(in, refly.get(), i, &out.series[static_cast<std::size_t>(i)]);
      if (in.options.ensemble_progress) {
        const std::lock_guard<std::mutex> lock(progress_mutex);
        in.options.ensemble_progress(++done, members);
      }
    }
  };
  const int threads = std::max(
      1, std::min(members, in.options.threads > 0
                               ? in.options.threads
                               : static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int k = 1; k < threads; ++k) pool.emplace_back(work);
  work();
  for (std::thread& th : pool) th.join();
  return out;
}

}  // namespace internal

using internal::Interpolate;
using internal::MemberSeed;
using internal::ReadByRig;

RefliedReadingsSource::RefliedReadingsSource(const core::TrajectoryRecord& record,
                                             const core::RecordCoefficientSource& readings,
                                             const core::AeroSource& model, double mach,
                                             bool at_attitude_to_wind, std::array<double, 6> sigma,
                                             std::uint64_t seed)
    : readings_(readings), model_(model), t_(record.column("t_s")), sigma_(sigma), seed_(seed) {
  at_rec_.reserve(t_.size());
  for (std::size_t row = 0; row < t_.size(); ++row) {
    const core::AeroQuery q = QueryAtRecordedPoint(record, row, mach);
    const bool by_rig = at_attitude_to_wind && ReadByRig(record, row);
    at_rec_.push_back(model_.Evaluate(by_rig ? AtAttitudeToWind(q) : q).coefficients);
  }
}

core::AeroSample RefliedReadingsSource::Evaluate(const core::AeroQuery& query) const {
  core::AeroSample s = readings_.Evaluate(query);
  // The reading's draws: a stream seeded by (seed, time in microseconds).
  const auto tick = static_cast<std::uint64_t>(std::llround(query.t_s * 1e6));
  flowfield::GaussianNoise noise(MemberSeed(seed_, static_cast<int>(tick & 0x7fffffff)));
  std::array<double, 6> c = s.coefficients.ToArray();
  for (std::size_t k = 0; k < 6; ++k) c[k] += sigma_[k] * noise.Next();
  // model_rec(t), linear between the record's points (held at the ends).
  s.coefficients = core::Coefficients::FromArray(c) + model_.Evaluate(query).coefficients -
                   Interpolate(t_, at_rec_, query.t_s);
  return s;
}

std::vector<std::shared_ptr<const flowfield::FreeStreamModel>> MakeFreeStreamSamples(
    const flowfield::GridSet& free_air, const flowfield::FreeStreamModel& table,
    const flowfield::FreeStreamTableOptions& options, const std::array<double, 6>& noise_sigma,
    std::uint64_t seed, int count) {
  std::vector<std::shared_ptr<const flowfield::FreeStreamModel>> out;
  for (int k = 0; k < count; ++k) {
    flowfield::GridSet set = free_air;
    flowfield::GaussianNoise noise(MemberSeed(seed ^ 0xF5EE57AB1Eull, k));
    for (flowfield::GridPoint& p : set.points) {
      std::array<double, 6> c =
          table
              .Evaluate(core::DegToRad(p.alpha_deg), core::DegToRad(p.beta_deg), p.mach)
              .coefficients.ToArray();
      for (std::size_t j = 0; j < 6; ++j) c[j] += noise_sigma[j] * noise.Next();
      p.coefficients = core::Coefficients::FromArray(c);
    }
    out.push_back(std::make_shared<flowfield::FreeStreamTable>(
        flowfield::FreeStreamTable::FromFreeAir(set, options, "free-air sample")));
  }
  return out;
}

}  // namespace storesep::fitting
