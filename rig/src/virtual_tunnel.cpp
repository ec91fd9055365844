// The virtual tunnel. Behaviour and its sources: docs/rig.md, "Virtual tunnel".
#include "storesep/rig/virtual_tunnel.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <bit>
#include <cmath>
#include <numbers>
#include <thread>

#include "storesep/core/units.hpp"
#include "storesep/flowfield/analytic.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/flowfield/grid_set.hpp"

namespace storesep::rig {

namespace {

std::shared_ptr<const core::AeroSource> MakeField(const VirtualTunnelConfig& c) {
  flowfield::FlowFieldSourceSpec spec;
  spec.kind = flowfield::FlowFieldSourceSpec::Kind::kAnalytic;
  spec.field_config = c.field_config;
  spec.field = c.field_name;
  try {
    return std::shared_ptr<const core::AeroSource>(flowfield::MakeFlowFieldAeroSource(spec));
  } catch (const flowfield::FieldConfigError& e) {
    throw SetupError(fmt::format("{}: virtual_tunnel.field: {}", c.setup.path, e.what()));
  } catch (const flowfield::GridError& e) {
    throw SetupError(fmt::format("{}: virtual_tunnel.field: {}", c.setup.path, e.what()));
  }
}

RigSetup Unzeroed(RigSetup s) {
  s.model.weight_zeroed = false;
  return s;
}

/// Standard normal deviate from the generator's raw output (Box-Muller), so
/// that the sequence is the same with any standard library.
double Normal(std::mt19937_64& rng) {
  constexpr double kScale = 1.0 / 9007199254740992.0;  // 2^-53
  const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * kScale;
  const double u2 = (static_cast<double>(rng() >> 11) + 0.5) * kScale;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

double Uniform(std::mt19937_64& rng) {  // in (-1, 1)
  constexpr double kScale = 1.0 / 9007199254740992.0;
  return 2.0 * ((static_cast<double>(rng() >> 11) + 0.5) * kScale) - 1.0;
}

/// SplitMix64's finaliser: a bijection of 64-bit words with good avalanche.
std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

/// A key of the counter-based noise: the seed, what the draw is for (1: a
/// move's arrival, 2: a reading), the commanded coordinates' bits, and how
/// many times in a row that command was sent (and read). A resumed run on
/// a fresh tunnel thus meets the noise of the uninterrupted one (docs/rig.md,
/// "Virtual tunnel": scatter).
std::uint64_t NoiseKey(std::uint64_t seed, std::uint64_t stream, const RigCoordinates& command,
                       std::int64_t repeat) {
  std::uint64_t h = Mix(seed ^ Mix(stream));
  for (double v : command.ToArray()) h = Mix(h ^ std::bit_cast<std::uint64_t>(v));
  return Mix(h ^ static_cast<std::uint64_t>(repeat));
}

/// Draw `index` of a key: 53 random bits as a double in (0, 1).
double Unit(std::uint64_t key, std::uint64_t index) {
  constexpr double kScale = 1.0 / 9007199254740992.0;
  return (static_cast<double>(Mix(key ^ Mix(index + 1)) >> 11) + 0.5) * kScale;
}

/// Standard normal deviate `index` of a key (Box-Muller on draws 2 index, 2 index + 1).
double KeyedNormal(std::uint64_t key, std::uint64_t index) {
  const double u1 = Unit(key, 2 * index), u2 = Unit(key, 2 * index + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

std::string Fmt(double v, int axis) {
  return fmt::format("{:+.3f} {}", v, kAxisUnits[static_cast<std::size_t>(axis)]);
}

}  // namespace

VirtualTunnel::VirtualTunnel(VirtualTunnelConfig config)
    : VirtualTunnel(config, MakeField(config)) {}

VirtualTunnel::VirtualTunnel(VirtualTunnelConfig config,
                             std::shared_ptr<const core::AeroSource> field)
    : config_(std::move(config)),
      field_(std::move(field)),
      kin_(config_.setup),
      reading_(config_.setup),
      physical_(Unzeroed(config_.setup)),
      rng_(config_.seed) {
  const RigSetup& s = config_.setup;
  to_model_ = 12.0 * s.model.scale * s.model.scale_change;
  U_fps_ = core::kSpeedOfSoundFactor * config_.conditions.mach * std::sqrt(config_.conditions.T_R);
  alpha_deg_ = config_.conditions.alpha_deg;
  for (std::size_t i = 0; i < 6; ++i) {
    readout_phase_[i] = std::numbers::pi * Uniform(rng_);
    readout_bias_[i] = Uniform(rng_);
  }
  // Carriage: the touch point with the air-off (weight only) deflection. The
  // touch point was recorded from the potentiometers, so the drives were truly
  // at the reading minus its readout error.
  RigCoordinates touch_true = s.touch.rig;
  if (config_.drives.positioning_error) {
    auto a = touch_true.ToArray();
    for (int i = 0; i < 6; ++i)
      a[static_cast<std::size_t>(i)] -= ReadoutError(i, a[static_cast<std::size_t>(i)]);
    touch_true = RigCoordinates::FromArray(a);
  }
  const RigPose touch = ToPose(touch_true);
  Deflections d;
  for (int it = 0; it < 8 && !s.sting.deflection.AllZero(); ++it) {
    const ModelPose p = kin_.Forward(touch, d);
    d = StingDeflections(physical_.StaticTares(p.R_BR), s.sting.deflection);
  }
  carriage_ = kin_.Forward(touch, d);
  carriage_.p_cg_R_in +=
      Vec3(config_.true_carriage_offset_in[0], config_.true_carriage_offset_in[1],
           config_.true_carriage_offset_in[2]);
  geometry_ = std::make_unique<InstallationGeometry>(s, carriage_);
  R_PF_ = geometry_->R_PR();  // rig axes are parallel to the flight axes
  // At rest: 2 in. below the touch point (clear of the aircraft).
  actual_ = s.touch.rig;
  actual_.z_in += 2.0;
  reported_ = commanded_ = actual_;
  deflection_ = Equilibrium(ToPose(actual_), Deflections{});
}

std::string VirtualTunnel::DescribeField() const { return field_->Describe(); }

core::AeroQuery VirtualTunnel::QueryAt(const ModelPose& pose) const {
  core::AeroQuery q;
  const Vec3 p_cg_F = (pose.p_cg_R_in - carriage_.p_cg_R_in) / to_model_;
  q.t_s = 0.0;
  q.mach = config_.conditions.mach;
  q.q_psf = config_.conditions.q_psf;
  q.U_R_fps = U_fps_;
  q.U_A_fps = U_fps_;
  q.p_cg_F_ft = p_cg_F;
  q.p_cg_P_ft = R_PF_ * p_cg_F;
  q.R_BF = pose.R_BR;
  q.R_BI = pose.R_BR;
  q.R_BP = pose.R_BR * R_PF_.transpose();
  // The tunnel's wind is along -X_R at U: the model moves through the air at +X_R.
  const Vec3 v_air_B = pose.R_BR * Vec3(1.0, 0.0, 0.0);
  q.alpha_rad = std::atan2(v_air_B.z(), v_air_B.x());
  q.beta_rad = std::asin(std::clamp(v_air_B.y(), -1.0, 1.0));
  q.w_B_radps = Vec3::Zero();
  q.v_cg_I_fps = Vec3::Zero();
  return q;
}

Loads6 VirtualTunnel::GrossLoadsAt(const ModelPose& pose) const {
  const core::Coefficients C = field_->Evaluate(QueryAt(pose)).coefficients;
  return reading_.GrossLoads(C, pose.R_BR, config_.conditions.q_psf);
}

Deflections VirtualTunnel::Equilibrium(const RigPose& actual, const Deflections& start) const {
  const DeflectionConstants& k = config_.setup.sting.deflection;
  if (k.AllZero()) return Deflections{};
  Deflections d = start;
  for (int it = 0; it < 12; ++it) {
    const ModelPose pose = kin_.Forward(actual, d);
    const core::Coefficients C = field_->Evaluate(QueryAt(pose)).coefficients;
    const Deflections next =
        StingDeflections(physical_.GrossLoads(C, pose.R_BR, config_.conditions.q_psf), k);
    const double change = std::max({std::abs(next.pitch - d.pitch), std::abs(next.yaw - d.yaw),
                                    std::abs(next.roll - d.roll), std::abs(next.y_in - d.y_in),
                                    std::abs(next.z_in - d.z_in)});
    d = next;
    if (change < 1e-14) break;
  }
  return d;
}

double VirtualTunnel::FullScale(int axis) const {
  return 2.0 * config_.setup.limits.design[static_cast<std::size_t>(axis)];
}

double VirtualTunnel::AxisTime(int axis, double distance) const {
  const DriveConfig& dc = config_.drives;
  const double D = std::abs(distance);
  const double fs = FullScale(axis);
  const double th = dc.threshold * fs, band = dc.proportional_band * fs;
  if (D <= th) return 0.0;
  double v = dc.velocity[static_cast<std::size_t>(axis)];
  if (axis == static_cast<int>(Axis::kVertical) && distance < 0.0) v = dc.vertical_up_velocity;
  const double tau = band / v;  // proportional band: velocity = error / tau
  if (D <= band) return dc.spinup_s + tau * std::log(D / th);
  return dc.spinup_s + (D - band) / v + tau * std::log(band / th);
}

double VirtualTunnel::AxisPosition(int axis, double from, double to, double t) const {
  const DriveConfig& dc = config_.drives;
  const double distance = to - from;
  const double D = std::abs(distance);
  const double fs = FullScale(axis);
  const double th = dc.threshold * fs, band = dc.proportional_band * fs;
  if (D <= th) return to;
  double v = dc.velocity[static_cast<std::size_t>(axis)];
  if (axis == static_cast<int>(Axis::kVertical) && distance < 0.0) v = dc.vertical_up_velocity;
  const double tau = band / v;
  const double s = t - dc.spinup_s;
  double remaining = D;
  if (s > 0.0) {
    const double t1 = D > band ? (D - band) / v : 0.0;
    if (s < t1) {
      remaining = D - v * s;
    } else {
      remaining = std::min(D, band) * std::exp(-(s - t1) / tau);
    }
  }
  if (remaining <= th) return to;
  return to - std::copysign(remaining, distance);
}

double VirtualTunnel::ReadoutError(int axis, double position) const {
  const double fs = FullScale(axis);
  const auto i = static_cast<std::size_t>(axis);
  const double amplitude = config_.drives.readout_error * fs;
  // A smooth potentiometer nonlinearity and a fixed misalignment, together
  // at most `amplitude` (Section 2.2.3: < 0.2 % of full-scale travel).
  return amplitude *
         (0.5 * std::sin(2.0 * std::numbers::pi * 1.7 * position / fs + readout_phase_[i]) +
          0.5 * readout_bias_[i]);
}

void VirtualTunnel::Sleep(double rig_s) const {
  if (config_.time_scale > 0.0 && rig_s > 0.0) {
    std::this_thread::sleep_for(std::chrono::duration<double>(rig_s * config_.time_scale));
  }
}

std::string VirtualTunnel::DoMove(const RigCoordinates& target, bool straight) {
  if (estop_) {
    ++stats_.refused_moves;
    return protocol::EncodeError(protocol::ErrorCode::kEstop,
                                 "the e-stop is set; the rig does not move");
  }
  if (ground_) {
    ++stats_.refused_moves;
    return protocol::EncodeError(protocol::ErrorCode::kGround,
                                 "the store-ground system has stopped the rig; it does not move");
  }
  const TravelLimits& lim = config_.setup.limits;
  const auto tgt = target.ToArray();
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (tgt[k] > lim.positive[k] || tgt[k] < lim.negative[k]) {
      ++stats_.refused_moves;
      const double bound = tgt[k] > lim.positive[k] ? lim.positive[k] : lim.negative[k];
      return protocol::EncodeError(
          protocol::ErrorCode::kLimit,
          fmt::format("{} {} is beyond the normal operational travel limit {}; move refused",
                      kAxisNames[k], Fmt(tgt[k], i), Fmt(bound, i)),
          static_cast<Axis>(i));
    }
  }
  ++stats_.moves;
  move_log_.push_back(target);
  same_command_moves_ = stats_.moves > 1 && target.ToArray() == commanded_.ToArray() ? same_command_moves_ + 1 : 0;
  reads_since_move_ = 0;
  const auto from = actual_.ToArray();
  std::array<double, 6> times{};
  double T = 0.0;
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    times[k] = AxisTime(i, tgt[k] - from[k]);
    T = std::max(T, times[k]);
  }
  // A straight move: every drive follows the slowest drive's profile scaled
  // to its own distance, so all arrive together on the straight line in rig
  // coordinates, in the slowest drive's time T (the time charged is the
  // same as for independent drives).
  int slowest = 0;
  for (int i = 1; i < 6; ++i)
    if (times[static_cast<std::size_t>(i)] > times[static_cast<std::size_t>(slowest)]) slowest = i;
  const auto ks = static_cast<std::size_t>(slowest);
  auto at = [&](double t) {
    std::array<double, 6> p{};
    const double span = tgt[ks] - from[ks];
    const double progress =
        span != 0.0 ? (AxisPosition(slowest, from[ks], tgt[ks], t) - from[ks]) / span : 1.0;
    for (int i = 0; i < 6; ++i) {
      const auto k = static_cast<std::size_t>(i);
      p[k] = straight ? from[k] + progress * (tgt[k] - from[k])
                      : AxisPosition(i, from[k], tgt[k], t);
    }
    return RigCoordinates::FromArray(p);
  };
  auto touching = [&](const RigCoordinates& c, const Deflections& d, std::string* what) {
    const Clearance cl = geometry_->Evaluate(kin_.Points(ToPose(c), d));
    if (cl.store_aircraft_in < 0.0) {
      *what = fmt::format("the store touched the {}", cl.store_nearest);
    } else if (cl.sting_aircraft_in < 0.0) {
      *what = fmt::format("the sting touched the {}", cl.sting_nearest);
    } else if (std::min(cl.store_wall_in, cl.sting_wall_in) < 0.0) {
      *what = "the model or sting touched a test-section wall";
    } else {
      return false;
    }
    return true;
  };

  const FaultConfig& f = config_.faults;
  if (f.estop_at_move > 0 && stats_.moves == f.estop_at_move) {
    actual_ = reported_ = at(0.5 * T);
    estop_ = true;
    stats_.rig_time_s += 0.5 * T;
    deflection_ = Equilibrium(ToPose(actual_), deflection_);
    return protocol::EncodeError(protocol::ErrorCode::kEstop,
                                 "emergency stop pressed during the move; the rig stopped");
  }

  // The store-ground system watches the whole path.
  const int samples = static_cast<int>(std::clamp(std::ceil(T / 0.02), 16.0, 400.0));
  for (int j = 1; j <= samples; ++j) {
    const double t = T * j / samples;
    const RigCoordinates c = at(t);
    std::string what;
    if (touching(c, deflection_, &what)) {
      actual_ = reported_ = c;
      ground_ = true;
      stats_.rig_time_s += t;
      deflection_ = Equilibrium(ToPose(actual_), deflection_);
      Sleep(t);
      return protocol::EncodeError(
          protocol::ErrorCode::kGround,
          fmt::format("store ground: {} {:.2f} s into the move; the rig stopped", what, t));
    }
  }

  // Arrival: the controller stops within its threshold of the command as read
  // by the potentiometers; the true position differs by the readout error.
  std::array<double, 6> rep = tgt, act = tgt;
  const DriveConfig& dc = config_.drives;
  const std::uint64_t key = NoiseKey(config_.seed, 1, target, same_command_moves_);
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (dc.positioning_error) {
      const double u = config_.sequential_noise ? Uniform(rng_) : 2.0 * Unit(key, k) - 1.0;
      rep[k] = tgt[k] + dc.threshold * FullScale(i) * u;
      act[k] = rep[k] - ReadoutError(i, rep[k]);
    }
  }
  if (f.stall_from_move > 0 && stats_.moves >= f.stall_from_move) {
    const auto k = static_cast<std::size_t>(f.stall_axis);
    rep[k] = tgt[k] - f.stall_offset;
    act[k] = rep[k];
  }
  commanded_ = target;
  actual_ = RigCoordinates::FromArray(act);
  reported_ = RigCoordinates::FromArray(rep);
  deflection_ = Equilibrium(ToPose(actual_), deflection_);
  std::string what;
  if (touching(actual_, deflection_, &what)) {
    ground_ = true;
    stats_.rig_time_s += T;
    return protocol::EncodeError(
        protocol::ErrorCode::kGround,
        fmt::format("store ground: {} on arrival (under load); the rig stopped", what));
  }
  const double elapsed = T + dc.settle_s;
  stats_.rig_time_s += elapsed;
  Sleep(elapsed);
  return protocol::EncodeMoved(elapsed);
}

std::string VirtualTunnel::DoRead() {
  ++stats_.reads;
  const ModelPose pose = kin_.Forward(ToPose(actual_), deflection_);
  Loads6 g = GrossLoadsAt(pose);
  auto a = g.ToArray();
  const auto sigma = config_.scatter_sigma.ToArray();
  // Repeated moves to one command and repeated readings there each draw anew.
  const std::uint64_t key =
      NoiseKey(config_.seed, 2, commanded_, (same_command_moves_ << 32) + reads_since_move_++);
  for (std::size_t i = 0; i < 6; ++i) {
    if (sigma[i] > 0.0) {
      a[i] += sigma[i] * (config_.sequential_noise ? Normal(rng_) : KeyedNormal(key, i));
    }
  }
  const FaultConfig& f = config_.faults;
  if (f.spike_at_read > 0 && stats_.reads == f.spike_at_read) {
    const auto s = f.spike.ToArray();
    for (std::size_t i = 0; i < 6; ++i) a[i] += s[i];
  }
  protocol::Reading r;
  r.position = reported_;
  r.balance = Loads6::FromArray(a);
  r.flags.ground = ground_;
  r.flags.estop = estop_;
  r.flags.limit = limit_;
  const Clearance cl = geometry_->Evaluate(kin_.Points(ToPose(actual_), deflection_));
  r.flags.touch = cl.store_aircraft_in <= config_.setup.tunnel.touch_distance_in;
  r.flags.balance_dynamic =
      f.dynamic_overload && f.spike_at_read > 0 && stats_.reads >= f.spike_at_read;
  r.elapsed_s = config_.drives.dwell_s;
  stats_.rig_time_s += r.elapsed_s;
  Sleep(r.elapsed_s);
  return protocol::EncodeReading(r);
}

Reply VirtualTunnel::Handle(std::string_view line) {
  std::lock_guard<std::mutex> lock(mutex_);
  return HandleLocked(line);
}

Reply VirtualTunnel::HandleLocked(std::string_view line) {
  ++stats_.requests;
  const std::int64_t n = stats_.requests;
  const FaultConfig& f = config_.faults;
  if (f.disconnect_at_request > 0 && n == f.disconnect_at_request) {
    request_log_.push_back("(disconnect)");
    return Reply{std::nullopt, true, 0.0};
  }
  std::string out;
  try {
    const protocol::Request req = protocol::ParseRequest(line);
    request_log_.push_back(protocol::CommandName(req.cmd));
    switch (req.cmd) {
      case protocol::Command::kHello:
        if (req.protocol != protocol::kVersion) {
          throw protocol::RequestError(
              protocol::ErrorCode::kBadRequest,
              fmt::format("protocol {} is not spoken here; this rig speaks {}", req.protocol,
                          protocol::kVersion));
        }
        ground_ = estop_ = false;  // a new session clears the latched flags
        limit_.reset();
        out = protocol::EncodeHello(config_.name, /*straight_moves=*/true);
        break;
      case protocol::Command::kConditions: {
        protocol::Conditions c;
        c.mach = config_.conditions.mach;
        c.q_psf = config_.conditions.q_psf;
        c.p_psf = config_.conditions.p_psf;
        c.T_R = config_.conditions.T_R;
        c.alpha_deg = alpha_deg_;
        out = protocol::EncodeConditions(c);
        break;
      }
      case protocol::Command::kSetAlpha:
        if (std::abs(req.alpha_deg - alpha_deg_) > 1e-9) {
          if (std::abs(req.alpha_deg - config_.setup.touch.alpha_deg) > 0.01) {
            throw protocol::RequestError(
                protocol::ErrorCode::kBadRequest,
                fmt::format(
                    "the virtual tunnel's aircraft model is installed at alpha = {:.2f} deg (its "
                    "touch point); alpha = {:.2f} deg is not simulated",
                    config_.setup.touch.alpha_deg, req.alpha_deg));
          }
          alpha_deg_ = req.alpha_deg;
          stats_.rig_time_s += config_.drives.set_alpha_s;
          Sleep(config_.drives.set_alpha_s);
        }
        out = protocol::EncodeOk();
        break;
      case protocol::Command::kMove:
        out = DoMove(req.target, req.straight);
        break;
      case protocol::Command::kRead:
        out = DoRead();
        break;
      case protocol::Command::kStop:
        out = protocol::EncodeOk();
        break;
    }
  } catch (const protocol::RequestError& e) {
    if (request_log_.size() < static_cast<std::size_t>(n)) request_log_.push_back("?");
    ++stats_.bad_requests;
    out = protocol::EncodeError(e.code(), e.what());
  }
  if (f.drop_reply_at_request > 0 && n == f.drop_reply_at_request)
    return Reply{std::nullopt, false, 0.0};
  if (f.malformed_reply_at_request > 0 && n == f.malformed_reply_at_request) {
    return Reply{std::string("RIG FAULT 0x1F {not json"), false, 0.0};
  }
  if (f.delay_at_request > 0 && n == f.delay_at_request) return Reply{out, false, f.delay_s};
  return Reply{out, false, 0.0};
}

VirtualTunnel::Stats VirtualTunnel::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

std::vector<RigCoordinates> VirtualTunnel::move_log() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return move_log_;
}

std::vector<std::string> VirtualTunnel::request_log() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return request_log_;
}

ModelPose VirtualTunnel::actual_pose() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return kin_.Forward(ToPose(actual_), deflection_);
}

ModelPose VirtualTunnel::carriage() const { return carriage_; }

}  // namespace storesep::rig
