// The closed loop of Fig. 8 on one rig connection. docs/rig.md, "The closed loop".
#include "storesep/rig/session.hpp"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <thread>

#include "storesep/core/snapshot_codec.hpp"
#include "storesep/core/units.hpp"

#include "number_format.hpp"

namespace storesep::rig {

using core::DegToRad;
using core::RadToDeg;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

core::AuxColumn Col(std::string name, std::string unit, std::string description) {
  return {std::move(name), std::move(unit), std::move(description)};
}

}  // namespace

core::AuxTableSpec RigTableSpec() {
  core::AuxTableSpec t;
  t.name = "rig";
  t.description =
      "one row per rig point (CTS move and balance reading) of a captive or grid run, written as "
      "it "
      "happens; rig axes X upstream, Y right, Z down (docs/rig.md)";
  auto& c = t.columns;
  c.push_back(Col("t_s", "s", "trajectory time of the point"));
  c.push_back(
      Col("event", "1",
          "1 station keeping, 2 initial position, 3 trajectory point, 4 reposition (tolerance), "
          "5 reposition (deflection change), 6 limit stop (nothing sent), 7 fault, 8 grid point, "
          "9 prediction miss (discarded), 10 resume (moved back to the last good point)"));
  c.push_back(Col("rig_time_s", "s", "cumulative rig time (moves, settling, data acquisition)"));
  c.push_back(Col("move_s", "s", "rig time of this move"));
  c.push_back(Col("read_s", "s", "rig time of this reading"));
  c.push_back(Col("repositions", "1", "repositions made for this point so far"));
  const char* ax[] = {"x_in", "y_in", "z_in", "pitch_deg", "yaw_deg", "roll_deg"};
  const char* un[] = {"in", "in", "in", "deg", "deg", "deg"};
  for (int i = 0; i < 6; ++i)
    c.push_back(Col(std::string("cmd_") + ax[i], un[i], "commanded rig coordinate"));
  for (int i = 0; i < 6; ++i)
    c.push_back(Col(std::string("set_") + ax[i], un[i], "rig coordinate as set (read)"));
  const char* ld[] = {"FN_g_lb", "FY_g_lb", "FA_g_lb", "Ml_g_inlb", "Mm_g_inlb", "Mn_g_inlb"};
  const char* lu[] = {"lb", "lb", "lb", "in-lb", "in-lb", "in-lb"};
  for (int i = 0; i < 6; ++i)
    c.push_back(Col(ld[i], lu[i], "gross balance load (model scale, balance axes)"));
  for (const char* n : core::kCoefficientNames) {
    c.push_back(
        Col(n, "1", "coefficient reduced from the reading, about the cg, body axes (App. B)"));
  }
  c.push_back(Col("defl_pitch_deg", "deg", "sting deflection: model pitch about +Y_B"));
  c.push_back(Col("defl_yaw_deg", "deg", "sting deflection: model yaw about +Z_B"));
  c.push_back(Col("defl_roll_deg", "deg", "sting deflection: model roll about +X_B"));
  c.push_back(Col("defl_y_in", "in", "sting deflection: balance centre along +Y_B"));
  c.push_back(Col("defl_z_in", "in", "sting deflection: balance centre along +Z_B (down)"));
  c.push_back(Col("target_x_in", "in", "target model cg, rig axes"));
  c.push_back(Col("target_y_in", "in", "target model cg, rig axes"));
  c.push_back(Col("target_z_in", "in", "target model cg, rig axes"));
  c.push_back(Col("mach", "1", "tunnel Mach number"));
  c.push_back(Col("q_psf", "psf", "tunnel dynamic pressure"));
  c.push_back(Col("p_psf", "psf", "tunnel static pressure"));
  c.push_back(Col("T_R", "degR", "tunnel static temperature"));
  c.push_back(Col("alpha_deg", "deg", "aircraft model angle of attack"));
  c.push_back(Col("ground", "1", "1: store-ground flag"));
  c.push_back(Col("estop", "1", "1: e-stop flag"));
  c.push_back(Col("limit_axis", "1", "drive at a limit switch: 0 none, 1 axial .. 6 roll"));
  c.push_back(Col("touch", "1", "1: touch wire / optical sensor signals"));
  c.push_back(Col("balance_dynamic", "1", "1: balance dynamic limit flag"));
  c.push_back(
      Col("pitch_gear_inlb", "in-lb", "gross-load moment about the CTS pitch gear (Section 3.3)"));
  c.push_back(Col("yaw_gear_inlb", "in-lb", "gross-load moment about the CTS yaw gear"));
  c.push_back(Col("sting_root_inlb", "in-lb", "bending moment at the sting root (roll face)"));
  c.push_back(Col("nose_wall_in", "in", "store nose to the nearest test-section wall"));
  c.push_back(Col("sting_clearance_in", "in", "sting to the nearest part of the aircraft model"));
  c.push_back(Col("roll_error_deg", "deg", "NOROLL: target minus actual model roll (App. L)"));
  c.push_back(Col("roll_reset_deg", "deg",
                  "NOROLL 1-3: correction of the simulated roll asked at this point (App. L; 0: "
                  "within 0.25 deg)"));
  for (const char* n : core::kCoefficientNames) {
    c.push_back(Col(std::string(n) + "_pred", "1", "adaptive prediction: predicted coefficient"));
  }
  c.push_back(Col("accepted", "1", "1: the point counts (0: a discarded prediction miss)"));
  c.push_back(
      Col("measured", "1", "1: a reading was taken (0: limit stop or fault before reading)"));
  return t;
}

std::vector<double> RigRow::ToValues() const {
  std::vector<double> v;
  v.reserve(kRigTableColumns);
  const double m = measured ? 1.0 : 0.0;
  auto read = [&](double x) { return measured ? x : kNaN; };
  v.push_back(t_s);
  v.push_back(static_cast<double>(event));
  v.push_back(rig_time_s);
  v.push_back(move_s);
  v.push_back(read_s);
  v.push_back(repositions);
  for (double x : commanded.ToArray()) v.push_back(x);
  for (double x : set.ToArray()) v.push_back(read(x));
  for (double x : gross.ToArray()) v.push_back(read(x));
  for (double x : coefficients.ToArray()) v.push_back(read(x));
  v.push_back(RadToDeg(deflections.pitch));
  v.push_back(RadToDeg(deflections.yaw));
  v.push_back(RadToDeg(deflections.roll));
  v.push_back(deflections.y_in);
  v.push_back(deflections.z_in);
  for (int i = 0; i < 3; ++i) v.push_back(target_cg_R_in[i]);
  v.push_back(conditions.mach);
  v.push_back(conditions.q_psf);
  v.push_back(conditions.p_psf);
  v.push_back(conditions.T_R);
  v.push_back(conditions.alpha_deg);
  v.push_back(read(flags.ground ? 1.0 : 0.0));
  v.push_back(read(flags.estop ? 1.0 : 0.0));
  v.push_back(read(flags.limit ? static_cast<double>(static_cast<int>(*flags.limit) + 1) : 0.0));
  v.push_back(read(flags.touch ? 1.0 : 0.0));
  v.push_back(read(flags.balance_dynamic ? 1.0 : 0.0));
  v.push_back(read(moments.pitch_inlb));
  v.push_back(read(moments.yaw_inlb));
  v.push_back(read(moments.sting_root_inlb));
  v.push_back(nose_wall_in);
  v.push_back(sting_clearance_in);
  v.push_back(roll_error_deg);
  v.push_back(roll_reset_deg);
  for (int i = 0; i < 6; ++i)
    v.push_back(predicted ? predicted->ToArray()[static_cast<std::size_t>(i)] : kNaN);
  v.push_back(accepted ? 1.0 : 0.0);
  v.push_back(m);
  return v;
}

TouchJob RunTouchJob(const RigSetup& setup, const CtsKinematics& kin,
                     const BalanceReduction& reduction) {
  // The touch job (Section 3.7): the carriage coordinates from the touch
  // point, with the air-off deflection the model's weight caused then.
  const RigPose touch = ToPose(setup.touch.rig);
  TouchJob out;
  Deflections& d = out.deflections;
  for (int it = 0; it < 8 && !setup.sting.deflection.AllZero(); ++it) {
    const ModelPose p = kin.Forward(touch, d);
    d = StingDeflections(reduction.StaticTares(p.R_BR), setup.sting.deflection);
  }
  out.carriage = kin.Forward(touch, d);
  if (setup.loop.kinematics == KinematicsMode::kReport) {
    // The report's touch job solves App. K for the carriage coordinates.
    const core::PitchYawRoll a = core::PitchYawRollFromMatrix(out.carriage.R_BR);
    const ReportDeflections rd = AppBDeflections(reduction.StaticTares(out.carriage.R_BR),
                                                 setup.sting.deflection, touch.omega);
    out.carriage.p_cg_R_in = touch.p_PC_R_in + kin.ReportCgOffset(touch, a, rd);
  }
  return out;
}

RigSession::RigSession(const RigSetup& setup, std::unique_ptr<RigClient> client,
                       core::RecordSink* sink, std::size_t table)
    : setup_(setup),
      client_(std::move(client)),
      sink_(sink),
      table_(table),
      kin_(setup),
      red_(setup) {
  position_scale_ = 12.0 * setup.model.scale;
  box_ = Vec3(0.0, setup.touch.box_dy_in, setup.touch.box_dz_in);
  const TouchJob job = RunTouchJob(setup, kin_, red_);
  carriage_ = job.carriage;
  geometry_ = std::make_unique<InstallationGeometry>(setup, carriage_);
  defl_ = job.deflections;
  const RigPose touch = ToPose(setup.touch.rig);
  report_defl_ =
      AppBDeflections(red_.StaticTares(carriage_.R_BR), setup.sting.deflection, touch.omega);
  noroll_roll_ = touch.omega;
  last_roll_ = touch.omega;
}

void RigSession::SetCarriageAttitude(const Mat3& R_BR) { carriage_.R_BR = R_BR; }

void RigSession::WriteRow(const RigRow& row) {
  if (sink_) sink_->AppendAux(table_, row.ToValues());
}

void RigSession::Fault(RigRow row, const std::string& message) {
  row.event = RigEvent::kFault;
  row.rig_time_s = rig_time_s_;
  WriteRow(row);
  // Hold the rig where it is (a stop is not a move); nothing is sent on a
  // broken connection.
  if (!client_->broken()) {
    try {
      client_->Stop();
    } catch (const std::exception&) {
    }
  }
  throw core::SourceFault(message);
}

void RigSession::Connect() {
  RigRow row;
  try {
    rig_name_ = client_->Hello();
    conditions_ = client_->GetConditions();
  } catch (const std::exception& e) {
    row.measured = false;
    Fault(row, fmt::format("rig connection failed before the run: {}", e.what()));
  }
  if (StraightMoves() && !client_->straight_moves()) {
    row.measured = false;
    Fault(row, fmt::format(
                   "the rig '{}' does not offer straight-line moves (its hello has no "
                   "\"straight_moves\": true), which loop.prediction.model_straight_moves in {} "
                   "asks for; set it false to stage the moves",
                   rig_name_, setup_.path));
  }
}

void RigSession::CheckConditions(double mach, double aircraft_alpha_deg) {
  RigRow row;
  row.measured = false;
  row.conditions = conditions_;
  if (std::abs(conditions_.mach - mach) > setup_.loop.mach_tolerance) {
    Fault(row, fmt::format(
                   "the tunnel runs at Mach {:.4f} but the deck's flight Mach is {:.4f} (tolerance "
                   "{:.4f})",
                   conditions_.mach, mach, setup_.loop.mach_tolerance));
  }
  try {
    if (std::abs(conditions_.alpha_deg - aircraft_alpha_deg) > 1e-9) {
      client_->SetAlpha(aircraft_alpha_deg);
      conditions_.alpha_deg = aircraft_alpha_deg;
    }
  } catch (const std::exception& e) {
    Fault(row, fmt::format("setting the aircraft model's angle of attack to {:.2f} deg failed: {}",
                           aircraft_alpha_deg, e.what()));
  }
}

std::string RigSession::At(double t_s) const {
  if (!grid_label_.empty()) return "at " + grid_label_;
  return fmt::format("at t = {:.4f} s", t_s);
}

void RigSession::PollOperator(double t_s) {
  if (!operator_) return;
  const auto keepalive = std::chrono::duration<double>(operator_->keepalive_s);
  auto last_request = std::chrono::steady_clock::now();
  while (operator_->pause.load() && !operator_->terminate.load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (std::chrono::steady_clock::now() - last_request < keepalive) continue;
    try {
      client_->GetConditions();
    } catch (const std::exception& e) {
      RigRow row;
      row.t_s = t_s;
      row.measured = false;
      Fault(row, fmt::format("rig link failed while paused {}: {}", At(t_s), e.what()));
    }
    last_request = std::chrono::steady_clock::now();
  }
  if (operator_->terminate.load()) {
    RigRow row;
    row.t_s = t_s;
    row.measured = false;
    Fault(row, fmt::format("terminated by the operator {} before the move", At(t_s)));
  }
}

ModelPose RigSession::TargetPose(const core::AeroQuery& q) const {
  ModelPose target;
  target.p_cg_R_in = carriage_.p_cg_R_in + position_scale_ * q.p_cg_F_ft + box_;
  if (setup_.loop.kinematics == KinematicsMode::kExact) {
    target.R_BR = AttitudeToWindExact(q.R_BI, q.v_cg_I_fps, q.U_A_fps);
  } else {
    const core::PitchYawRoll t = AttitudeToWindReport(q.R_BI, q.v_cg_I_fps, q.U_A_fps);
    target.R_BR = core::Tme(t.nu, t.eta, t.omega, core::Sequence::kPitchYawRoll);
  }
  return target;
}

namespace {

/// Pitch and yaw (rad) of a passive TME(nu, eta, 0, 1) = R_z(eta) R_y(nu)
/// with R x_d = r: the head angles that point the store's axis along x_d when
/// the roll is held (NOROLL), the solution nearest nu0. The z row gives
/// x sin nu + z cos nu = A sin(nu + psi) = r_z, psi = atan2(z, x); then eta
/// turns (u_x, u_y) onto (r_x, r_y).
bool PointHead(const Vec3& x_d, const Vec3& r, double nu0, double* nu, double* eta) {
  const double A = std::hypot(x_d.x(), x_d.z());
  if (!(A > 0.0) || std::abs(r.z()) > A) return false;
  const double psi = std::atan2(x_d.z(), x_d.x());
  const double base = std::asin(r.z() / A);
  double best = 0.0, best_err = std::numeric_limits<double>::infinity();
  for (double cand : {base - psi, std::numbers::pi - base - psi}) {
    const double c = std::remainder(cand, 2.0 * std::numbers::pi);
    const double err = std::abs(std::remainder(c - nu0, 2.0 * std::numbers::pi));
    if (err < best_err) {
      best_err = err;
      best = c;
    }
  }
  *nu = best;
  const Vec3 u(std::cos(best) * x_d.x() - std::sin(best) * x_d.z(), x_d.y(),
               std::sin(best) * x_d.x() + std::cos(best) * x_d.z());
  *eta = std::atan2(u.y() * r.x() - u.x() * r.y(), u.x() * r.x() + u.y() * r.y());
  return true;
}

}  // namespace

RigCoordinates RigSession::Command(const ModelPose& target,
                                   const std::optional<core::PitchYawRoll>& report_attitude) const {
  RigPose rig;
  if (setup_.loop.kinematics == KinematicsMode::kExact || !report_attitude) {
    rig = kin_.InverseExact(target, defl_, last_roll_);
    if (setup_.loop.noroll >= 1 || setup_.sting.nonrolling) {
      // App. L: the roll cannot be set. Hold the roll drive; point the
      // store's axis exactly with pitch and yaw; the cg goes where it must.
      const Mat3 D = core::Tme(defl_.pitch, defl_.yaw, defl_.roll, core::Sequence::kPitchYawRoll);
      const Mat3 bend =
          core::Tme(DegToRad(setup_.sting.prebend_yaw_deg),
                    DegToRad(setup_.sting.prebend_pitch_deg), 0.0, core::Sequence::kEuler);
      const Mat3 M = D * bend * core::Tme(0.0, 0.0, noroll_roll_, core::Sequence::kPitchYawRoll);
      // Body X in rig axes is row 0 of M * PY; we need M.row(0) * PY = x_d^T,
      // i.e. PY^T M.row(0)^T = x_d, i.e. PY x_d = M.row(0)^T.
      const Vec3 x_d = target.R_BR.row(0).transpose();
      const Vec3 r = M.row(0).transpose();
      double nu = rig.nu, eta = rig.eta;
      if (PointHead(x_d, r, rig.nu, &nu, &eta)) {
        RigPose held;
        held.nu = nu;
        held.eta = eta;
        held.omega = noroll_roll_;
        const Mat3 R_BR = M * core::Tme(nu, eta, 0.0, core::Sequence::kPitchYawRoll);
        // Position: the exact chain for that attitude.
        const RigPose pos = kin_.InverseExact({target.p_cg_R_in, R_BR}, defl_, noroll_roll_);
        held.p_PC_R_in = pos.p_PC_R_in;
        rig = held;
      }
    }
  } else {
    core::PitchYawRoll t = *report_attitude;
    rig = kin_.InverseReport(target.p_cg_R_in, t, report_defl_);
    if (setup_.loop.noroll >= 1 || setup_.sting.nonrolling) rig.omega = noroll_roll_;
  }
  return ToCoordinates(rig);
}

RigRow RigSession::UnreadRow(const RigCoordinates& cmd, const ModelPose& target, double t_s,
                             RigEvent event) const {
  RigRow row;
  row.t_s = t_s;
  row.event = event;
  row.commanded = cmd;
  row.deflections = defl_;
  row.target_cg_R_in = target.p_cg_R_in;
  row.conditions = conditions_;
  row.measured = false;
  row.rig_time_s = rig_time_s_;
  return row;
}

void RigSession::CheckBeforeMove(const RigCoordinates& cmd, const ModelPose& target, double t_s,
                                 const char* what) {
  RigRow row = UnreadRow(cmd, target, t_s, RigEvent::kLimitStop);
  auto stop_drives = [&] {
    WriteRow(row);
    if (!client_->broken()) {
      try {
        client_->Stop();
      } catch (const std::exception&) {
      }
    }
  };
  auto stop = [&](const std::string& message) {
    stop_drives();
    throw PoseLimitStop(message);
  };
  if (pending_stop_) {
    stop_drives();
    throw core::SourceFault(*pending_stop_);
  }
  const TravelLimits& lim = setup_.limits;
  const auto c = cmd.ToArray();
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (c[k] > lim.positive[k] || c[k] < lim.negative[k]) {
      const bool high = c[k] > lim.positive[k];
      const double bound = high ? lim.positive[k] : lim.negative[k];
      const bool angle = i >= 3;
      stop(
          fmt::format("{} travel limit ({} {}) {}: the {} would need {} {} {}; no move sent",
                      kAxisNames[k], internal::Signed(bound, 1), angle ? "deg" : "in.", At(t_s),
                      what, kAxisNames[k], internal::Signed(c[k], 3), angle ? "deg" : "in."));
    }
  }
  const InstallationPoints pts = kin_.Points(ToPose(cmd), defl_);
  const Clearance cl = geometry_->Evaluate(pts);
  row.nose_wall_in = cl.nose_wall_in;
  row.sting_clearance_in = cl.sting_aircraft_in;
  if (cl.nose_wall_in < setup_.tunnel.nose_wall_clearance_in) {
    stop(fmt::format(
        "wall clearance {}: the store nose would be {:.2f} in. from the {} wall "
        "(at least {:.1f} in. required); no move sent",
        At(t_s), cl.nose_wall_in, cl.nose_wall_name, setup_.tunnel.nose_wall_clearance_in));
  }
  if (cl.sting_aircraft_in < setup_.tunnel.sting_clearance_in) {
    stop(fmt::format(
        "sting clearance {}: the sting would come {:.3f} in. from the {} (at least "
        "{:.2f} in. required); no move sent",
        At(t_s), cl.sting_aircraft_in, cl.sting_nearest, setup_.tunnel.sting_clearance_in));
  }
  PollOperator(t_s);
}

double RigSession::StagedMove(const RigCoordinates& cmd, const ModelPose& target, double t_s) {
  const LoopConfig& loop = setup_.loop;
  int steps = 1;
  if (last_cmd_ && (loop.max_step_deg > 0.0 || loop.max_step_in > 0.0)) {
    const auto a = last_cmd_->ToArray(), b = cmd.ToArray();
    for (std::size_t k = 0; k < 6; ++k) {
      const double limit = k < 3 ? loop.max_step_in : loop.max_step_deg;
      if (limit > 0.0)
        steps = std::max(steps, static_cast<int>(std::ceil(std::abs(b[k] - a[k]) / limit - 1e-9)));
    }
  }
  double elapsed = 0.0;
  const auto a = last_cmd_ ? last_cmd_->ToArray() : cmd.ToArray(), b = cmd.ToArray();
  const bool straight = StraightMoves();
  for (int i = 1; i <= steps; ++i) {
    std::array<double, 6> c{};
    for (std::size_t k = 0; k < 6; ++k) c[k] = i == steps ? b[k] : a[k] + (b[k] - a[k]) * i / steps;
    const RigCoordinates step = RigCoordinates::FromArray(c);
    // A straight move passes through the same intermediate poses, which are
    // checked alike; only the last is sent (one move, one settle).
    if (i < steps) {
      CheckBeforeMove(step, target, t_s, straight ? "pose on the straight move" : "intermediate move");
      if (straight) continue;
    }
    // The rig is committed to the command once it is sent.
    last_cmd_ = step;
    const double s = client_->Move(step, straight);
    rig_time_s_ += s;
    elapsed += s;
  }
  return elapsed;
}

bool RigSession::StraightMoves() const {
  const PredictionConfig& p = setup_.loop.prediction;
  return p.mode == PredictionMode::kModel && p.model_straight_moves;
}

Measurement RigSession::Execute(const ModelPose& target,
                                const std::optional<core::PitchYawRoll>& report_attitude,
                                RigEvent event, double t_s, bool defer_row) {
  const LoopConfig& loop = setup_.loop;
  const TravelLimits& lim = setup_.limits;
  RigCoordinates cmd = Command(target, report_attitude);
  CheckBeforeMove(cmd, target, t_s, "move");
  int repositions = 0;
  for (;;) {
    RigRow row;
    row.t_s = t_s;
    row.event = event;
    row.commanded = cmd;
    row.deflections = defl_;
    row.target_cg_R_in = target.p_cg_R_in;
    row.conditions = conditions_;
    row.repositions = repositions;
    {
      const Clearance cl = geometry_->Evaluate(kin_.Points(ToPose(cmd), defl_));
      row.nose_wall_in = cl.nose_wall_in;
      row.sting_clearance_in = cl.sting_aircraft_in;
    }
    protocol::Reading reading;
    try {
      row.move_s = StagedMove(cmd, target, t_s);
    } catch (const protocol::RigError& e) {
      row.measured = false;
      const char* kind = e.code() == protocol::ErrorCode::kGround  ? "store ground"
                         : e.code() == protocol::ErrorCode::kEstop ? "emergency stop"
                         : e.code() == protocol::ErrorCode::kLimit ? "rig travel limit"
                                                                   : "rig refused the move";
      Fault(row, fmt::format("{} {}: {}", kind, At(t_s), e.what()));
    } catch (const std::exception& e) {
      row.measured = false;
      Fault(row, fmt::format("rig link failed {} during a move: {}", At(t_s), e.what()));
    }
    try {
      reading = client_->Read();
      row.read_s = reading.elapsed_s;
      rig_time_s_ += reading.elapsed_s;
    } catch (const protocol::RigError& e) {
      row.measured = false;
      Fault(row, fmt::format("the rig refused a reading {}: {}", At(t_s), e.what()));
    } catch (const std::exception& e) {
      row.measured = false;
      Fault(row, fmt::format("rig link failed {} during a reading: {}", At(t_s), e.what()));
    }
    ++points_;
    row.set = reading.position;
    row.gross = reading.balance;
    row.flags = reading.flags;
    row.rig_time_s = rig_time_s_;
    if (!reading.position.AllFinite() || !reading.balance.AllFinite()) {
      Fault(row, fmt::format("the rig sent a non-finite reading {}", At(t_s)));
    }
    if (reading.flags.ground) Fault(row, fmt::format("store ground {} (reading flag)", At(t_s)));
    if (reading.flags.estop) Fault(row, fmt::format("emergency stop {} (reading flag)", At(t_s)));
    if (reading.flags.limit) {
      Fault(row, fmt::format("{} drive at its limit switch {}",
                             kAxisNames[static_cast<std::size_t>(*reading.flags.limit)], At(t_s)));
    }
    // Balance limits (Section 3.1): the reading's loads cannot be used.
    if (auto over = red_.StaticLimitExceeded(reading.balance)) {
      Fault(row, fmt::format("{} {}", *over, At(t_s)));
    }
    if (reading.flags.balance_dynamic) {
      Fault(row, fmt::format("balance dynamic limit exceeded {} (reading flag)", At(t_s)));
    }
    // Position tolerance (Section 3.7): reposition until within it.
    const auto c = cmd.ToArray(), s = reading.position.ToArray();
    int worst = -1;
    double worst_ratio = 1.0;
    for (int i = 0; i < 6; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const double ratio = std::abs(s[k] - c[k]) / lim.tolerance[k];
      if (ratio > worst_ratio) {
        worst_ratio = ratio;
        worst = i;
      }
    }
    const RigPose set_pose = ToPose(reading.position);
    const Deflections new_defl = StingDeflections(reading.balance, setup_.sting.deflection);
    const ReportDeflections new_report =
        AppBDeflections(reading.balance, setup_.sting.deflection, set_pose.omega);
    row.moments = kin_.Moments(set_pose, new_defl, reading.balance);
    if (worst >= 0) {
      const auto k = static_cast<std::size_t>(worst);
      if (repositions >= loop.max_repositions) {
        Fault(row, fmt::format("{} out of tolerance {}: commanded {:+.3f} {}, set {:+.3f} {} "
                               "(tolerance {:.2f}) after {} repositions",
                               kAxisNames[k], At(t_s), c[k], kAxisUnits[k], s[k], kAxisUnits[k],
                               lim.tolerance[k], repositions));
      }
      row.event = RigEvent::kRepositionTolerance;
      row.coefficients = red_.Coefficients(reading.balance, kin_.Forward(set_pose, new_defl).R_BR,
                                           conditions_.q_psf);
      WriteRow(row);
      ++repositions;
      ++repositions_;
      continue;  // the same command again
    }
    // Deflection-change check (Section 3.3): positioning used the previous
    // loads' deflections; if this point's differ by more than the tolerance,
    // reposition with the new ones.
    const bool changed =
        std::abs(new_defl.y_in - defl_.y_in) > loop.deflection_change_in ||
        std::abs(new_defl.z_in - defl_.z_in) > loop.deflection_change_in ||
        RadToDeg(std::abs(new_defl.pitch - defl_.pitch)) > loop.deflection_change_deg ||
        RadToDeg(std::abs(new_defl.yaw - defl_.yaw)) > loop.deflection_change_deg ||
        RadToDeg(std::abs(new_defl.roll - defl_.roll)) > loop.deflection_change_roll_deg;
    defl_ = new_defl;
    report_defl_ = new_report;
    row.deflections = defl_;
    const ModelPose estimate = kin_.Forward(set_pose, defl_);
    row.coefficients = red_.Coefficients(reading.balance, estimate.R_BR, conditions_.q_psf);
    // Critical moment (Section 3.3) about the CTS pitch and yaw gears: the
    // trajectory stops before the next rig movement -- at once if that
    // movement would be a reposition.
    const double gear = std::max(std::abs(row.moments.pitch_inlb), std::abs(row.moments.yaw_inlb));
    std::optional<std::string> critical;
    if (gear > loop.critical_moment_inlb) {
      const bool pitch = std::abs(row.moments.pitch_inlb) >= std::abs(row.moments.yaw_inlb);
      critical = fmt::format(
          "critical moment {}: {:.0f} in.-lb about the CTS {} gear (allowed {:.0f} in.-lb); "
          "stopped before the next move",
          At(t_s), pitch ? row.moments.pitch_inlb : row.moments.yaw_inlb, pitch ? "pitch" : "yaw",
          loop.critical_moment_inlb);
    }
    const double offset = setup_.sting.roll_mechanism_offset_in;
    if (!critical && loop.roll_mechanism_moment_inlb > 0.0 && loop.noroll == 2 &&
        (offset == 0.0 || offset == 6.0) &&
        row.moments.sting_root_inlb > loop.roll_mechanism_moment_inlb) {
      critical = fmt::format(
          "roll-mechanism moment {}: {:.0f} in.-lb at the sting root of the {:.0f}-in. mechanism "
          "(allowed {:.0f} "
          "in.-lb, NOROLL 2); stopped before the next move",
          At(t_s), row.moments.sting_root_inlb, offset, loop.roll_mechanism_moment_inlb);
    }
    if (critical && changed) Fault(row, *critical);
    if (critical && !pending_stop_) pending_stop_ = critical;
    if (changed) {
      if (repositions >= loop.max_repositions) {
        Fault(row, fmt::format("sting deflections did not settle {} after {} repositions", At(t_s),
                               repositions));
      }
      row.event = RigEvent::kRepositionDeflection;
      WriteRow(row);
      ++repositions;
      ++repositions_;
      cmd = Command(target, report_attitude);
      CheckBeforeMove(cmd, target, t_s, "repositioning");
      continue;
    }
    last_roll_ = set_pose.omega;
    // NOROLL: the model's roll as set against the target's (App. L).
    if (loop.noroll >= 1 || setup_.sting.nonrolling) {
      const core::PitchYawRoll want = core::PitchYawRollFromMatrix(target.R_BR);
      const core::PitchYawRoll got = core::PitchYawRollFromMatrix(estimate.R_BR);
      row.roll_error_deg = RadToDeg(std::remainder(want.omega - got.omega, 2.0 * std::numbers::pi));
      max_roll_error_deg_ = std::max(max_roll_error_deg_, std::abs(row.roll_error_deg));
    }
    if (!defer_row) WriteRow(row);
    Measurement m;
    m.coefficients = row.coefficients;
    if (loop.noroll == 3) m.coefficients.Cl = 0.0;  // App. L NOROLL 3: C_l,T = 0
    m.row = row;
    m.pose_estimate = estimate;
    return m;
  }
}

Measurement RigSession::MeasureAt(const core::AeroQuery& q, bool defer_row) {
  const ModelPose target = TargetPose(q);
  std::optional<core::PitchYawRoll> report;
  if (setup_.loop.kinematics == KinematicsMode::kReport) {
    report = AttitudeToWindReport(q.R_BI, q.v_cg_I_fps, q.U_A_fps);
  }
  // NOROLL 1-3 (App. L): the simulated roll is set to the model's. The row
  // is written here, after the reset is known.
  const bool reset = setup_.loop.noroll >= 1;
  Measurement m = Execute(target, report, RigEvent::kTrajectory, q.t_s, defer_row || reset);
  if (reset && std::abs(m.row.roll_error_deg) >= kNorollResetThresholdDeg) {
    // Rolling TOBODY about X_B by d adds d to the target's roll in rig axes
    // (both attitudes to the wind, App. J, are R_x(d) times the old), so d =
    // -(target roll - model roll) makes the target the model's attitude in
    // roll. In the report's form omega_t = omega_I and this is omega_I =
    // omega_TR exactly.
    const double omega_I = core::PitchYawRollFromMatrix(q.R_BI).omega;
    m.row.roll_reset_deg = -m.row.roll_error_deg;
    m.roll_override_rad = omega_I + DegToRad(m.row.roll_reset_deg);
  }
  if (reset && !defer_row) WriteRow(m.row);
  return m;
}

Measurement RigSession::MeasurePose(const ModelPose& target, RigEvent event, double t_s) {
  std::optional<core::PitchYawRoll> report;
  if (setup_.loop.kinematics == KinematicsMode::kReport)
    report = core::PitchYawRollFromMatrix(target.R_BR);
  return Execute(target, report, event, t_s, false);
}

void RigSession::ResetCts() {
  const std::array<double, 3>& o = setup_.loop.station_keeping_offset_in;
  ModelPose station = ip_.value_or(carriage_);
  station.p_cg_R_in += Vec3(o[0], o[1], o[2]);
  MeasurePose(station, RigEvent::kStationKeeping, 0.0);
}

void RigSession::SetCtsToIp() {
  const LoopConfig& loop = setup_.loop;
  const ModelPose ip = ip_.value_or(carriage_);
  switch (loop.ip_mode) {
    case IpMode::kOneMotion:
      MeasurePose(ip, RigEvent::kInitialPosition, 0.0);
      return;
    case IpMode::kCalibratedSteps:
    case IpMode::kSensorSteps: {
      const std::array<double, 3>& o = setup_.loop.station_keeping_offset_in;
      const Vec3 start = ip.p_cg_R_in + Vec3(o[0], o[1], o[2]);
      const Vec3 path = ip.p_cg_R_in - start;
      const bool sensor = loop.ip_mode == IpMode::kSensorSteps;
      // Mode 1 may go past the calibrated point by up to half the station
      // offset looking for the signal.
      const double length = path.norm() * (sensor ? 1.5 : 1.0);
      const int steps = std::max(1, static_cast<int>(std::ceil(length / loop.ip_step_in)));
      const Vec3 dir = path.norm() > 0.0 ? path.normalized() : Vec3::Zero();
      for (int i = 1; i <= steps; ++i) {
        ModelPose p = ip;
        p.p_cg_R_in = start + dir * std::min(length, i * loop.ip_step_in);
        const Measurement m = MeasurePose(p, RigEvent::kInitialPosition, 0.0);
        if (sensor && m.row.flags.touch) {
          // The sensor defines the initial position: the carriage coordinates
          // are where the store is now.
          const Vec3 shift = p.p_cg_R_in - ip.p_cg_R_in;
          carriage_.p_cg_R_in += shift;
          if (ip_) ip_->p_cg_R_in += shift;
          return;
        }
      }
      if (sensor) {
        RigRow row;
        row.measured = false;
        Fault(row,
              fmt::format(
                  "set CTS to IP (mode 1): the touch sensor did not signal within {:.2f} in. of "
                  "travel",
                  length));
      }
      return;
    }
    case IpMode::kManual: {
      // The operator placed the store: read and check it is at the IP.
      RigRow row;
      protocol::Reading r;
      try {
        r = client_->Read();
      } catch (const std::exception& e) {
        row.measured = false;
        Fault(row, fmt::format("set CTS to IP (manual): reading failed: {}", e.what()));
      }
      row.set = r.position;
      row.gross = r.balance;
      const RigCoordinates want = Command(ip, std::nullopt);
      row.commanded = want;
      const auto a = want.ToArray(), b = r.position.ToArray();
      for (std::size_t k = 0; k < 6; ++k) {
        if (std::abs(a[k] - b[k]) > setup_.limits.tolerance[k]) {
          Fault(row,
                fmt::format(
                    "set CTS to IP (manual): the {} drive is at {:+.3f} {}, the initial position "
                    "needs {:+.3f} {}",
                    kAxisNames[k], b[k], kAxisUnits[k], a[k], kAxisUnits[k]));
        }
      }
      row.event = RigEvent::kInitialPosition;
      WriteRow(row);
      return;
    }
  }
}

// ---------------------------------------------------------------------------

RigAeroSource::RigAeroSource(RigSession* session, std::string url)
    : session_(session), url_(std::move(url)) {}

core::AeroSample RigAeroSource::Evaluate(const core::AeroQuery& query) const {
  const Measurement m = session_->MeasureAt(query);
  core::AeroSample s;
  s.coefficients = m.coefficients;
  s.roll_override_rad = m.roll_override_rad;
  return s;
}

std::string RigAeroSource::Describe() const {
  const RigSetup& s = session_->setup();
  return fmt::format(
      "CTS rig '{}' at {} (kinematics {}, sting '{}' prebend {:.1f}/{:.1f} deg, {:.0f}-in. roll "
      "mechanism, NOROLL {})",
      session_->rig_name(), url_, KinematicsModeName(s.loop.kinematics), s.sting.name,
      s.sting.prebend_pitch_deg, s.sting.prebend_yaw_deg, s.sting.roll_mechanism_offset_in,
      s.loop.noroll);
}

}  // namespace storesep::rig

namespace storesep::rig {

namespace {

constexpr std::string_view kOwner = "the rig session's";

const std::vector<double>& Reals(const core::StateSnapshot& s, const std::string& key,
                                 std::size_t size) {
  return core::SnapshotReals(s, key, size, kOwner);
}

std::int64_t Integer(const core::StateSnapshot& s, const std::string& key) {
  return core::SnapshotInteger(s, key, kOwner);
}

}  // namespace

void RigSession::Save(core::StateSnapshot* s) const {
  s->reals["rig.deflections"] = {defl_.pitch, defl_.yaw, defl_.roll, defl_.y_in, defl_.z_in};
  s->reals["rig.report_deflections"] = {report_defl_.dnu, report_defl_.deta, report_defl_.domega,
                                        report_defl_.dy_in, report_defl_.dz_up_in};
  s->reals["rig.last_roll_rad"] = {last_roll_.value_or(kNaN)};
  if (last_cmd_) {
    const auto c = last_cmd_->ToArray();
    s->reals["rig.last_command"] = std::vector<double>(c.begin(), c.end());
  } else {
    s->reals["rig.last_command"] = {};
  }
  s->reals["rig.noroll_roll_rad"] = {noroll_roll_};
  s->reals["rig.rig_time_s"] = {rig_time_s_};
  s->reals["rig.max_roll_error_deg"] = {max_roll_error_deg_};
  s->integers["rig.points"] = points_;
  s->integers["rig.repositions"] = repositions_;
  if (pending_stop_) s->strings["rig.pending_stop"] = *pending_stop_;
}

void RigSession::Restore(const core::StateSnapshot& s) {
  const auto& d = Reals(s, "rig.deflections", 5);
  defl_ = {d[0], d[1], d[2], d[3], d[4]};
  const auto& r = Reals(s, "rig.report_deflections", 5);
  report_defl_ = {r[0], r[1], r[2], r[3], r[4]};
  const double roll = Reals(s, "rig.last_roll_rad", 1)[0];
  last_roll_ = std::isnan(roll) ? std::nullopt : std::optional<double>(roll);
  const auto& c = Reals(s, "rig.last_command", 0);
  if (c.size() == RigCoordinates::kSize) {
    std::array<double, RigCoordinates::kSize> a{};
    std::copy(c.begin(), c.end(), a.begin());
    last_cmd_ = RigCoordinates::FromArray(a);
  } else if (c.empty()) {
    last_cmd_.reset();
  } else {
    throw std::runtime_error("snapshot's rig.last_command has the wrong size");
  }
  noroll_roll_ = Reals(s, "rig.noroll_roll_rad", 1)[0];
  rig_time_s_ = Reals(s, "rig.rig_time_s", 1)[0];
  max_roll_error_deg_ = Reals(s, "rig.max_roll_error_deg", 1)[0];
  points_ = Integer(s, "rig.points");
  repositions_ = Integer(s, "rig.repositions");
  const auto stop = s.strings.find("rig.pending_stop");
  pending_stop_ = stop == s.strings.end() ? std::nullopt : std::optional<std::string>(stop->second);
}

void RigSession::ReturnToLastPoint(const ModelPose& target, double t_s) {
  if (!last_cmd_) return;
  const RigCoordinates cmd = *last_cmd_;
  RigRow row = UnreadRow(cmd, target, t_s, RigEvent::kResume);
  try {
    const protocol::Reading where = client_->Read();
    rig_time_s_ += where.elapsed_s;
    row.read_s = where.elapsed_s;
    // Stage the way back from where the rig stands, not from the last command.
    last_cmd_ = where.position;
  } catch (const std::exception& e) {
    Fault(row, fmt::format("reading where the rig stands before resuming {} failed: {}", At(t_s),
                           e.what()));
  }
  CheckBeforeMove(cmd, target, t_s, "move back to the last good point");
  try {
    row.move_s = StagedMove(cmd, target, t_s);
  } catch (const std::exception& e) {
    Fault(row, fmt::format("moving the rig back to the last good point {} failed: {}", At(t_s),
                           e.what()));
  }
  row.rig_time_s = rig_time_s_;
  WriteRow(row);
}

}  // namespace storesep::rig
