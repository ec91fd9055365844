// Extension of a foreshortened captive trajectory (extension.hpp, docs/extension.md).
#include "storesep/fitting/extension.hpp"

#include <fmt/core.h>

#include <algorithm>
#include <cassert>
#include <atomic>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <utility>

#include "storesep/core/crosscheck.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/core/units.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/flowfield/synthetic.hpp"

namespace storesep::fitting {

namespace {

/// `base` plus what `slope` changes by when the rig's readouts are off by
/// constant offsets: base(q) + slope(q') - slope(q), q' the query at
/// alpha + d_alpha, beta + d_beta (rad) and with the cg moved by dp (ft,
/// pylon axes). The coefficients the rig would have read with its attitude
/// to the wind and its position off by the offsets
/// (ExtensionOptions::attitude_sigma_deg, position_sigma_ft).
class ReadoutOffsetSource final : public core::AeroSource {
 public:
  /// `base` and `slope` must outlive this source.
  ReadoutOffsetSource(const core::AeroSource& base, const core::AeroSource& slope,
                      double dalpha_rad, double dbeta_rad, const core::Vec3& dp_P_ft)
      : base_(base),
        slope_(slope),
        dalpha_rad_(dalpha_rad),
        dbeta_rad_(dbeta_rad),
        dp_P_ft_(dp_P_ft) {}
  core::AeroSample Evaluate(const core::AeroQuery& query) const override {
    core::AeroSample s = base_.Evaluate(query);
    if (dalpha_rad_ == 0.0 && dbeta_rad_ == 0.0 && dp_P_ft_.isZero(0.0)) return s;
    core::AeroQuery q = query;
    q.alpha_rad += dalpha_rad_;
    q.beta_rad += dbeta_rad_;
    q.p_cg_P_ft += dp_P_ft_;
    // R_FP = R_BF^T R_BP takes the offset to the flight axes.
    q.p_cg_F_ft += (query.R_BF.transpose() * query.R_BP) * dp_P_ft_;
    s.coefficients =
        s.coefficients + slope_.Evaluate(q).coefficients - slope_.Evaluate(query).coefficients;
    return s;
  }
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override {
    return fmt::format("{} at alpha {:+.3f}, beta {:+.3f} deg, cg {:+.3f} {:+.3f} {:+.3f} ft",
                       base_.Describe(), core::RadToDeg(dalpha_rad_), core::RadToDeg(dbeta_rad_),
                       dp_P_ft_.x(), dp_P_ft_.y(), dp_P_ft_.z());
  }

 private:
  const core::AeroSource& base_;
  const core::AeroSource& slope_;
  double dalpha_rad_, dbeta_rad_;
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
  core::AeroSample Evaluate(const core::AeroQuery& query) const override {
    core::AeroSample s = base_.Evaluate(query);
    const core::Vec3 x_B = query.R_BF * core::Vec3::UnitX();  // flight X in body axes
    const double alpha_g = std::atan2(x_B.z(), x_B.x());
    const double beta_g = std::asin(std::clamp(x_B.y(), -1.0, 1.0));
    const double mach = query.mach;
    s.coefficients = s.coefficients + Delta(query.alpha_rad, query.beta_rad, mach) -
                     Delta(alpha_g, beta_g, mach);
    return s;
  }
  std::string Label() const override { return base_.Label(); }
  std::string Describe() const override { return base_.Describe() + ", free stream resampled"; }

 private:
  core::Coefficients Delta(double alpha, double beta, double mach) const {
    return sample_.Evaluate(alpha, beta, mach).coefficients -
           nominal_.Evaluate(alpha, beta, mach).coefficients;
  }
  const core::AeroSource& base_;
  const flowfield::FreeStreamModel& nominal_;
  const flowfield::FreeStreamModel& sample_;
};

/// The measured coefficients' columns of a record, CN .. Cn order.
constexpr std::array<const char*, 6> kMeasured = {"CN_x", "CY_x", "CA_x",
                                                  "Cl_x", "Cm_x", "Cn_x"};

double At(const core::TrajectoryRecord& record, const char* column, std::size_t row) {
  return record.column(column).at(row);
}

/// Whether the point was a rig's reading: in a record extended before, the
/// extension's points are the model's (source "extension"), not the CTS's.
bool ReadByRig(const core::TrajectoryRecord& record, std::size_t row) {
  return record.sources.at(row) == "rig";
}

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

/// Collects an ensemble member's time series of the band quantities.
class SeriesSink final : public core::RecordSink {
 public:
  void Begin(const core::RecordHeader&) override {}
  void Append(const core::TrajectoryPoint& p) override {
    using C = core::Column;
    t.push_back(p[C::kT]);
    const std::array<double, 6> v = {p[C::kX],   p[C::kY],     p[C::kZ],
                                     p[C::kPsi], p[C::kTheta], p[C::kPhi]};
    for (std::size_t k = 0; k < v.size(); ++k) values[k].push_back(v[k]);
  }
  void Finish(const core::Termination&, const core::StateSnapshot& s) override { snapshot = s; }
  std::vector<double> t;
  std::array<std::vector<double>, 6> values;
  core::StateSnapshot snapshot;
};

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

/// Percentile p in [0, 1] of sorted values, linear between order statistics.
double Percentile(const std::vector<double>& sorted, double p) {
  const double pos = p * static_cast<double>(sorted.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  if (i + 1 >= sorted.size()) return sorted.back();
  const double f = pos - static_cast<double>(i);
  return sorted[i] + f * (sorted[i + 1] - sorted[i]);
}

/// A member's own noise stream: SplitMix64 of (seed, member) so that the band
/// does not depend on the number of threads.
std::uint64_t MemberSeed(std::uint64_t seed, int member) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (static_cast<std::uint64_t>(member) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

core::TrajectoryPoint PointOf(const core::TrajectoryRecord& record, std::size_t row) {
  core::TrajectoryPoint p;
  for (std::size_t c = 0; c < core::kNumColumns; ++c) {
    const auto it = record.columns.find(std::string(core::kColumns[c].name));
    p.values[c] = it == record.columns.end() ? std::numeric_limits<double>::quiet_NaN()
                                             : it->second.at(row);
  }
  p.source = record.sources.at(row);
  return p;
}

std::vector<core::AuxColumn> Columns(std::initializer_list<std::array<const char*, 3>> list) {
  std::vector<core::AuxColumn> out;
  for (const auto& c : list) out.push_back({c[0], c[1], c[2]});
  return out;
}

}  // namespace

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

core::Coefficients ReadingScatter(const core::TrajectoryRecord& captive) {
  const std::vector<double>& data = captive.column("data_point");
  const std::vector<double>& t = captive.column("t_s");
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < captive.size(); ++i)
    if (data[i] == 1.0 && t[i] > 0.0) rows.push_back(i);
  std::array<double, 6> sum{};
  int n = 0;
  for (std::size_t k = 1; k + 1 < rows.size(); ++k) {
    const double t0 = t[rows[k - 1]], t1 = t[rows[k]], t2 = t[rows[k + 1]];
    if (!(t2 > t0)) continue;
    const double a = (t2 - t1) / (t2 - t0), b = (t1 - t0) / (t2 - t0);
    const double var = 1.0 + a * a + b * b;
    for (std::size_t c = 0; c < 6; ++c) {
      const char* col = kMeasured[c];
      const double r = At(captive, col, rows[k]) -
                       (a * At(captive, col, rows[k - 1]) + b * At(captive, col, rows[k + 1]));
      sum[c] += r * r / var;
    }
    ++n;
  }
  std::array<double, 6> sigma{};
  for (std::size_t c = 0; c < 6; ++c) sigma[c] = n > 0 ? std::sqrt(sum[c] / n) : 0.0;
  return core::Coefficients::FromArray(sigma);
}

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

ExtensionResult ExtendCaptive(const core::TrajectoryRecord& captive, const ExtensionModel& model,
                              core::RecordSink* sink, const ExtensionOptions& options) {
  if (captive.size() == 0) throw std::invalid_argument("the captive record has no points");
  if (captive.snapshot.reals.empty() && captive.snapshot.integers.empty()) {
    throw std::invalid_argument(
        "the captive record has no snapshot (was the run killed before it finished?)");
  }
  if (!model.free_stream && !model.source) {
    throw std::invalid_argument("extension: no free-stream model and no aero source");
  }
  core::RunConfig config = core::ParseDeckString(captive.header.deck_text, "captive deck").config;
  const std::size_t last = captive.size() - 1;
  const double t_handoff = At(captive, "t_s", last);
  const double until = std::isnan(options.until_s) ? config.termination.t_final_s : options.until_s;
  if (!(until > t_handoff)) {
    throw std::invalid_argument(fmt::format(
        "extension: end time {:.4f} s is not after the hand-off at {:.4f} s", until, t_handoff));
  }
  config.termination.t_final_s = until;

  ExtensionResult result;
  result.handoff_t_s = t_handoff;
  result.captive_termination = captive.termination;
  result.captive_points = captive.size();
  // Default: the store's reference length l_1 (its diameter for a bomb or a
  // tank), the scale over which the store leaves the local flow it was
  // measured in.
  result.fade_length_ft = !std::isnan(options.fade_length_ft) ? options.fade_length_ft
                          : config.store.l1_ft > 0.0          ? config.store.l1_ft
                                                              : 2.0;
  const double mach = config.flight.mach;
  // A CTS took the captive readings at the store's attitude to the wind
  // (App. J), not at its attitude relative to the aircraft (Vol. I Section
  // 3.6 item 1; docs/extension.md, "The CTS's induced attitude"). A captive
  // loop's record has the rig's own table.
  result.induced_attitude_corrected =
      options.correct_induced_attitude && captive.aux.count("rig") > 0;
  std::unique_ptr<flowfield::FlowFieldAeroSource> flow_field;
  if (!model.source) {
    flow_field = std::make_unique<flowfield::FlowFieldAeroSource>(model.free_stream,
                                                                  model.interference, "model");
  }
  const core::AeroSource& nominal = model.source ? *model.source : *flow_field;
  if (options.correct_bias) {
    // Prior of the true bias: the model's own error (its model error and the
    // free-stream data's), what it says it may be off by at the hand-off.
    std::array<double, 6> prior{};
    std::array<double, 6> own = model.model_error;
    if (model.model_form && !model.model_form->empty()) {
      const core::AeroQuery at = QueryAtRecordedPoint(captive, last, mach);
      own = model.model_form
                ->Sigma(PoseVectorOf(flowfield::StorePose::FromMatrix(at.p_cg_P_ft, at.R_BP)))
                .ToArray();
    }
    for (std::size_t c = 0; c < 6; ++c) prior[c] = std::hypot(own[c], model.free_stream_error[c]);
    result.bias = EstimateHandOffBias(captive, mach, nominal, options.handoff_points, prior,
                                      result.induced_attitude_corrected);
  }
  const core::AeroQuery handoff_query = QueryAtRecordedPoint(captive, last, mach);
  if (result.induced_attitude_corrected && ReadByRig(captive, last)) {
    result.induced_attitude_error = nominal.Evaluate(AtAttitudeToWind(handoff_query)).coefficients -
                                    nominal.Evaluate(handoff_query).coefficients;
  }
  const core::Vec3 handoff_F = handoff_query.p_cg_F_ft;
  const HandOffCorrectedSource corrected(nominal, result.bias.bias, handoff_F,
                                         result.fade_length_ft);

  // The combined record's header: the captive's deck and integrator, its
  // auxiliary tables and the extension's.
  core::RecordHeader header = captive.header;
  header.title = captive.header.title + " + extension";
  header.aero_source = fmt::format("until t = {:.4f} s: {}; then: {} ({})", t_handoff,
                                   captive.header.aero_source, corrected.Describe(),
                                   model.description);
  header.aux_tables.clear();
  std::vector<std::string> captive_aux;
  for (const auto& [name, table] : captive.aux) {
    core::AuxTableSpec spec{name, table.description, {}};
    for (const std::string& c : table.column_names) {
      const auto u = table.units.find(c);
      spec.columns.push_back({c, u == table.units.end() ? "1" : u->second, ""});
    }
    header.aux_tables.push_back(spec);
    captive_aux.push_back(name);
  }
  std::vector<core::AuxColumn> handoff_columns =
      Columns({{"t_s", "s", "hand-off time (last captive point)"},
               {"points", "1", "measured points the bias is estimated from"},
               {"t_first_s", "s", "time of the first of them"},
               {"fade_length_ft", "ft", "L_fade: bias weight exp(-d / L_fade)"}});
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("bias_{}", c), "1", "carried bias: weight x mean (posterior mean)"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("sigma_{}", c), "1", "standard deviation of the carried bias"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("mean_{}", c), "1", "mean of measured minus model over the points"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back({fmt::format("se_{}", c), "1", "standard error of that mean"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back({fmt::format("weight_{}", c), "1",
                               "tau^2 / (tau^2 + se^2), tau the model's own error; 1: no prior"});
  }
  for (const char* c : core::kCoefficientNames) {
    handoff_columns.push_back(
        {fmt::format("induced_{}", c), "1",
         "the readings' induced-attitude error: model at the CTS's attitude to the wind minus "
         "at the store's (0: not a CTS's readings)"});
  }
  const std::size_t handoff_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"handoff", "hand-off correction of the extension (docs/extension.md)", handoff_columns});
  const std::size_t segments_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"segments", "segments of the combined record: 0 captive, 1 extension",
       Columns({{"segment", "1", "0 captive (rig), 1 extension"},
                {"t_start_s", "s", "first point"},
                {"t_end_s", "s", "last point"},
                {"termination", "1", "TerminationKind of the segment (docs/file-formats.md)"},
                {"points", "1", "points of the segment"}})});
  std::vector<core::AuxColumn> band_columns = Columns({{"t_s", "s", "time"}});
  for (const char* q : kBandQuantities) {
    const std::string name(q);
    const std::string stem = name.substr(0, name.rfind('_'));
    const std::string unit = name.substr(name.rfind('_') + 1);
    band_columns.push_back({stem + "_p025_" + unit, unit, "2.5 % percentile of the ensemble"});
    band_columns.push_back({stem + "_p50_" + unit, unit, "median of the ensemble"});
    band_columns.push_back({stem + "_p975_" + unit, unit, "97.5 % percentile of the ensemble"});
  }
  const std::size_t band_table = header.aux_tables.size();
  header.aux_tables.push_back(
      {"band", "uncertainty band of the extension (95 %), ensemble percentiles", band_columns});
  std::vector<core::AuxColumn> coverage_columns = Columns({{"t_s", "s", "time"}});
  for (std::size_t d = 0; d < 6; ++d) {
    const std::string unit = d < 3 ? "ft" : "deg";
    coverage_columns.push_back({fmt::format("{}_excursion_{}", kCoverageCoordinates[d], unit), unit,
                                "beyond the model grid's pose box (pylon axes); 0: inside"});
  }
  const std::size_t coverage_table = header.aux_tables.size();
  if (model.grid_box) {
    header.aux_tables.push_back(
        {"coverage", "the extension against the model grid's coverage (docs/extension.md)",
         coverage_columns});
  }

  if (sink) {
    sink->Begin(header);
    for (std::size_t a = 0; a < captive_aux.size(); ++a) {
      const core::AuxTable& table = captive.aux.at(captive_aux[a]);
      for (std::size_t r = 0; r < table.rows; ++r) {
        std::vector<double> row;
        for (const std::string& c : table.column_names) row.push_back(table.columns.at(c).at(r));
        sink->AppendAux(a, row);
      }
    }
    for (std::size_t r = 0; r < captive.size(); ++r) sink->Append(PointOf(captive, r));
    std::vector<double> row = {t_handoff, static_cast<double>(result.bias.points),
                               result.bias.t_first_s, result.fade_length_ft};
    for (const core::Coefficients* v :
         {&result.bias.bias, &result.bias.sigma, &result.bias.mean, &result.bias.standard_error,
          &result.bias.weight, &result.induced_attitude_error})
      for (const double x : v->ToArray()) row.push_back(x);
    sink->AppendAux(handoff_table, row);
  }

  // The nominal extension, written as it goes.
  ContinuationSink forward(sink);
  SeriesSink nominal_series;
  core::MultiSink both;
  both.Add(&forward);
  both.Add(&nominal_series);
  core::Simulation nominal_run(config, corrected, captive.snapshot);
  if (options.progress) nominal_run.SetProgress(options.progress);
  const core::RunSummary summary = nominal_run.Run(&both, header, false);
  result.termination = summary.termination;
  result.extended_points = forward.points_;
  result.first_extrapolated_t_s = summary.first_extrapolated_t_s;
  if (model.grid_box) {
    result.coverage = CoverageOf(forward.t_, forward.pose_, *model.grid_box);
    for (std::size_t k = 0; sink && k < result.coverage.t_s.size(); ++k) {
      std::vector<double> row = {result.coverage.t_s[k]};
      for (std::size_t d = 0; d < 6; ++d) row.push_back(result.coverage.excursion[d][k]);
      sink->AppendAux(coverage_table, row);
    }
  }
  const bool draw_model_form = model.model_form && !model.model_form->empty();
  result.model_form_in_band = draw_model_form && options.ensemble > 0;

  // The ensemble: member i flies sample i of the model (cycled if there are
  // fewer) with the bias drawn from N(b, sigma_b), from the same snapshot.
  if (options.ensemble > 0) {
    const int members = options.ensemble;
    // The captive segment as the members re-fly it: the deck to the hand-off,
    // through the recorded coefficients (docs/extension.md, "Uncertainty band").
    std::unique_ptr<core::RecordCoefficientSource> record_source;
    core::RunConfig captive_config = config;
    if (options.refly_captive) {
      record_source = std::make_unique<core::RecordCoefficientSource>(captive);
      result.reading_scatter = ReadingScatter(captive);
      captive_config.termination.t_final_s = t_handoff;
    }
    std::vector<SeriesSink> series(static_cast<std::size_t>(members));
    std::atomic<int> next{0};
    int done = 0;
    std::mutex progress_mutex;
    auto work = [&] {
      for (int i = next++; i < members; i = next++) {
        flowfield::GaussianNoise noise(MemberSeed(options.seed, i));
        // How much of the hand-off difference is the model's error (to be
        // carried) and how much the captive segment's own (sting deflections,
        // positioning; the CTS's induced attitude is already out of it for a
        // CTS's readings) is unknown: each member carries a fraction
        // lambda ~ U(0, 1) of it, plus the estimate's own scatter
        // (docs/extension.md, "Uncertainty band").
        const double lambda = 0.5 * (1.0 + std::erf(noise.Next() / std::sqrt(2.0)));
        std::array<double, 6> b = result.bias.bias.ToArray();
        const std::array<double, 6> s = result.bias.sigma.ToArray();
        std::array<double, 6> model_error{};
        for (std::size_t c = 0; c < 6; ++c) {
          b[c] = lambda * b[c] + s[c] * noise.Next();
          // With the model-form error the model's own part is its field.
          const double own = draw_model_form ? 0.0 : model.model_error[c];
          model_error[c] = std::hypot(own, model.free_stream_error[c]) * noise.Next();
        }
        std::unique_ptr<flowfield::FlowFieldAeroSource> sample;
        if (!model.samples.empty()) {
          sample = std::make_unique<flowfield::FlowFieldAeroSource>(
              model.free_stream,
              model.samples[static_cast<std::size_t>(i) % model.samples.size()]);
        }
        // Drawn last, and only if asked for: a band without them keeps its draws.
        double dalpha = 0.0, dbeta = 0.0;
        if (options.attitude_sigma_deg > 0.0) {
          dalpha = core::DegToRad(options.attitude_sigma_deg) * noise.Next();
          dbeta = core::DegToRad(options.attitude_sigma_deg) * noise.Next();
        }
        core::Vec3 dp = core::Vec3::Zero();
        if (options.position_sigma_ft > 0.0) {
          for (int k = 0; k < 3; ++k) dp[k] = options.position_sigma_ft * noise.Next();
        }
        const core::AeroSource& interference_sample = sample ? *sample : nominal;
        std::unique_ptr<FreeStreamSplitSource> split;
        if (!model.free_stream_samples.empty() && model.free_stream) {
          split = std::make_unique<FreeStreamSplitSource>(
              interference_sample, *model.free_stream,
              *model.free_stream_samples[static_cast<std::size_t>(i) %
                                         model.free_stream_samples.size()]);
        }
        const core::AeroSource& base = split ? *split : interference_sample;
        const ReadoutOffsetSource offset(base, base, dalpha, dbeta, dp);
        const core::OffsetAeroSource erring(offset, core::Coefficients::FromArray(model_error));
        // The model-form error field (its own stream: the other draws stay).
        std::optional<ModelFormErrorField> field;
        std::optional<ModelFormErrorSource> formed;
        if (draw_model_form) {
          field.emplace(*model.model_form, MemberSeed(options.seed ^ 0x3F0E11D5ull, i));
          formed.emplace(erring, *field);
        }
        const core::AeroSource& erring_all =
            formed ? static_cast<const core::AeroSource&>(*formed) : erring;
        const HandOffCorrectedSource member(erring_all, core::Coefficients::FromArray(b),
                                            handoff_F, result.fade_length_ft);
        // Where this member's captive segment ends: re-flown through the
        // recorded readings plus its own draw of their scatter, moved by the
        // member's model from where the rig read them (for a CTS: at the
        // attitude to the wind) to the member's own state, with the same
        // readout offsets (the readings share them); or the record's own.
        SeriesSink captive_part;
        if (record_source) {
          const RefliedReadingsSource readings(
              captive, *record_source, base, mach, result.induced_attitude_corrected,
              result.reading_scatter.ToArray(), MemberSeed(options.seed ^ 0xC0FFEE5CA77E4ull, i));
          const ReadoutOffsetSource offset_readings(readings, nominal, dalpha, dbeta, dp);
          core::Simulation(captive_config, offset_readings).Run(&captive_part, header, true);
        }
        core::Simulation run(config, member, record_source ? captive_part.snapshot : captive.snapshot);
        run.Run(&series[static_cast<std::size_t>(i)], header, true);
        if (options.ensemble_progress) {
          const std::lock_guard<std::mutex> lock(progress_mutex);
          options.ensemble_progress(++done, members);
        }
      }
    };
    const int threads =
        std::max(1, std::min(members, options.threads > 0
                                          ? options.threads
                                          : static_cast<int>(std::thread::hardware_concurrency())));
    std::vector<std::thread> pool;
    for (int k = 1; k < threads; ++k) pool.emplace_back(work);
    work();
    for (std::thread& th : pool) th.join();

    ExtensionBand& band = result.band;
    band.members = members;
    band.t_s = nominal_series.t;
    for (std::size_t q = 0; q < 6; ++q) {
      band.lo[q].resize(band.t_s.size());
      band.median[q].resize(band.t_s.size());
      band.hi[q].resize(band.t_s.size());
    }
    std::vector<double> values(static_cast<std::size_t>(members));
    for (std::size_t j = 0; j < band.t_s.size(); ++j) {
      for (std::size_t q = 0; q < 6; ++q) {
        for (std::size_t i = 0; i < values.size(); ++i) {
          values[i] = Interpolate(series[i].t, series[i].values[q], band.t_s[j]);
        }
        std::sort(values.begin(), values.end());
        band.lo[q][j] = Percentile(values, 0.025);
        band.median[q][j] = Percentile(values, 0.5);
        band.hi[q][j] = Percentile(values, 0.975);
      }
      if (sink) {
        std::vector<double> row = {band.t_s[j]};
        for (std::size_t q = 0; q < 6; ++q) {
          row.push_back(band.lo[q][j]);
          row.push_back(band.median[q][j]);
          row.push_back(band.hi[q][j]);
        }
        sink->AppendAux(band_table, row);
      }
    }
  }

  if (sink) {
    sink->AppendAux(segments_table,
                    {0.0, At(captive, "t_s", 0), t_handoff,
                     static_cast<double>(captive.termination.kind),
                     static_cast<double>(captive.size())});
    sink->AppendAux(segments_table,
                    {1.0, t_handoff, result.termination.t_s,
                     static_cast<double>(result.termination.kind),
                     static_cast<double>(result.extended_points)});
    core::Termination combined = result.termination;
    combined.reason = fmt::format("captive: {}; extension: {}", captive.termination.reason,
                                  result.termination.reason);
    sink->Finish(combined, forward.snapshot_);
  }
  return result;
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

ExtensionAccuracy CompareWithReference(const core::TrajectoryRecord& extended,
                                       const core::TrajectoryRecord& reference, double t_from_s) {
  constexpr double kSameTime = 1e-9;  // s: both records on the deck's step schedule
  const std::vector<double>& te = extended.column("t_s");
  const std::vector<double>& tr = reference.column("t_s");
  ExtensionAccuracy out;
  std::size_t j = 0;
  for (std::size_t i = 0; i < te.size(); ++i) {
    if (te[i] < t_from_s - kSameTime) continue;
    while (j < tr.size() && tr[j] < te[i] - kSameTime) ++j;
    if (j == tr.size()) break;
    if (std::abs(tr[j] - te[i]) > kSameTime) continue;
    ++out.compared;
    out.t_end_s = te[i];
    const core::Vec3 d(At(extended, "x_ft", i) - At(reference, "x_ft", j),
                       At(extended, "y_ft", i) - At(reference, "y_ft", j),
                       At(extended, "z_ft", i) - At(reference, "z_ft", j));
    out.position_error_ft = d.norm();
    for (const char* c : {"psi_deg", "theta_deg", "phi_deg"}) {
      const double e = std::abs(At(extended, c, i) - At(reference, c, j));
      if (e > out.peak_attitude_error_deg) {
        out.peak_attitude_error_deg = e;
        out.peak_attitude_t_s = te[i];
      }
    }
  }
  if (out.compared == 0) {
    throw std::invalid_argument(
        fmt::format("no common times of the two records at or after t = {:.4f} s", t_from_s));
  }
  const auto band = extended.aux.find("band");
  out.band_coverage.fill(std::numeric_limits<double>::quiet_NaN());
  if (band != extended.aux.end() && band->second.rows > 0) {
    const core::AuxTable& b = band->second;
    const std::vector<double>& tb = b.column("t_s");
    std::array<int, 6> inside{};
    int all = 0, n = 0;
    for (std::size_t k = 0; k < b.rows; ++k) {
      if (tb[k] < t_from_s - kSameTime || tb[k] > tr.back() + kSameTime) continue;
      ++n;
      bool every = true;
      for (std::size_t q = 0; q < 6; ++q) {
        const std::string name(kBandQuantities[q]);
        const std::string stem = name.substr(0, name.rfind('_'));
        const std::string unit = name.substr(name.rfind('_') + 1);
        const double v = Interpolate(tr, reference.column(name), tb[k]);
        const bool in = v >= b.column(stem + "_p025_" + unit)[k] &&
                        v <= b.column(stem + "_p975_" + unit)[k];
        inside[q] += in ? 1 : 0;
        every = every && in;
      }
      all += every ? 1 : 0;
    }
    if (n > 0) {
      for (std::size_t q = 0; q < 6; ++q) out.band_coverage[q] = static_cast<double>(inside[q]) / n;
      out.band_coverage_all = static_cast<double>(all) / n;
    }
  }
  return out;
}

}  // namespace storesep::fitting
