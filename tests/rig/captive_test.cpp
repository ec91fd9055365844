// Closed-loop captive trajectories on the virtual tunnel (Vol. II Fig. 8):
// against the model-driven trajectory in the same analytic field, with the
// 4T limits, and with every injected fault.
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <numbers>
#include <thread>

#include "rig/rig_support.hpp"
#include "storesep/core/units.hpp"

namespace storesep::rig {
namespace {

using core::Column;
using testing::CaptiveRun;
using testing::ExpectNoMoveAfter;
using testing::LastIndexOf;
using testing::NthIndexOf;
using ::testing::HasSubstr;

struct Deviation {
  double position_ft = 0.0;  ///< max |x, y, z| difference
  double angle_deg = 0.0;    ///< max |psi, theta, phi| difference
  std::size_t common = 0;
};

/// Max deviation of `b` from `a` on their common times (within 1e-9 s).
Deviation Compare(const std::vector<core::TrajectoryPoint>& a,
                  const std::vector<core::TrajectoryPoint>& b) {
  Deviation d;
  std::size_t j = 0;
  for (const auto& pa : a) {
    while (j < b.size() && b[j][Column::kT] < pa[Column::kT] - 1e-9) ++j;
    if (j >= b.size()) break;
    if (std::abs(b[j][Column::kT] - pa[Column::kT]) > 1e-9) continue;
    ++d.common;
    for (Column c : {Column::kX, Column::kY, Column::kZ}) {
      d.position_ft = std::max(d.position_ft, std::abs(pa[c] - b[j][c]));
    }
    for (Column c : {Column::kPsi, Column::kTheta, Column::kPhi}) {
      d.angle_deg = std::max(d.angle_deg, std::abs(pa[c] - b[j][c]));
    }
  }
  return d;
}

core::RunConfig Continuous(core::RunConfig c) {
  c.integration.sampling = core::Sampling::kContinuous;
  c.integration.kint = 1;
  return c;
}

// ---------------------------------------------------------------------------
// Against the model-driven trajectory.

TEST(Captive, MatchesTheModelDrivenTrajectoryWithinTheExtrapolationErrorAndConverges) {
  // Ideal tunnel: no scatter, exact positioning, rigid sting, wide limits.
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  const auto wind_field = testing::MakeField("wing_pylon", /*wind_attitude=*/true);
  const auto reference = testing::RunModel(Continuous(deck.config), *wind_field);
  std::vector<double> errors;
  for (int kint : {10, 4, 2}) {
    core::RunConfig c = deck.config;
    c.integration.kint = kint;
    const CaptiveRun run = testing::RunCaptiveInProcess(c, vt);
    ASSERT_EQ(run.result.termination.kind, core::TerminationKind::kEndTime)
        << run.result.termination.reason;
    // The same data cycle against the model: the captive run is that run, to
    // the round-off of the rig chain (trajectory -> rig coordinates -> pose ->
    // loads -> coefficients; 1e-13 in. per pass, integrated over 1 s).
    const auto model_dc = testing::RunModel(c, *wind_field);
    const Deviation same = Compare(model_dc, run.sink.points);
    EXPECT_EQ(same.common, run.sink.points.size());
    EXPECT_LT(same.position_ft, 1e-8) << "kint " << kint;
    EXPECT_LT(same.angle_deg, 1e-7) << "kint " << kint;
    // Against the continuously sampled reference: the extrapolation error of
    // the data cycle, and nothing else.
    const Deviation d = Compare(reference, run.sink.points);
    const Deviation extrapolation = Compare(reference, model_dc);
    EXPECT_LE(d.position_ft, extrapolation.position_ft + 1e-8);
    EXPECT_LE(d.angle_deg, extrapolation.angle_deg + 1e-7);
    errors.push_back(d.position_ft);
    RecordProperty(fmt::format("kint{}_position_ft", kint), fmt::format("{:.3e}", d.position_ft));
    RecordProperty(fmt::format("kint{}_angle_deg", kint), fmt::format("{:.3e}", d.angle_deg));
    RecordProperty(fmt::format("kint{}_vs_model_dc_ft", kint),
                   fmt::format("{:.3e}", same.position_ft));
  }
  // Data cycles 10, 4, 2 ms: at least second order (2.5^2 = 6.25 and 2^2 = 4,
  // with margin); measured 6.4e-4, 4.7e-5, 5.2e-6 ft.
  EXPECT_LT(errors[1], errors[0] / 5.0);
  EXPECT_LT(errors[2], errors[1] / 3.0);
  EXPECT_LT(errors[0], 2e-3);  // 10-ms cycle: under 1/40 in. full scale
}

TEST(Captive, AgainstTheFlightTrajectoryTheInducedAttitudeIsTheCtsError) {
  // The model-driven trajectory in the field as a store in flight sees it
  // (attitude relative to the aircraft without induced angles). A CTS sets the
  // model at the attitude to the wind; the wing-pylon field's rolling and
  // yawing increments then mix through the induced pitch: 0.33 deg of
  // attitude over 1 s (measured 0.327 deg, 1.4e-3 ft), a data-cycle-independent bias.
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  const auto flight = testing::ModelReference(deck.config);
  core::RunConfig c = deck.config;
  c.integration.kint = 2;
  const CaptiveRun run = testing::RunCaptiveInProcess(c, vt);
  const Deviation d = Compare(flight, run.sink.points);
  EXPECT_LT(d.position_ft, 2e-3);
  EXPECT_LT(d.angle_deg, 0.4);
  EXPECT_GT(d.angle_deg, 0.2);  // the bias is real, not an artefact of the comparison
  RecordProperty("position_ft", fmt::format("{:.3e}", d.position_ft));
  RecordProperty("angle_deg", fmt::format("{:.3e}", d.angle_deg));
  // With the field free of interference (free stream only) the two agree to round-off.
  VirtualTunnelConfig fs = vt;
  fs.field_name = "none";
  const CaptiveRun free = testing::RunCaptiveInProcess(c, fs);
  const auto free_model = testing::RunModel(c, *testing::MakeField("none"));
  const Deviation f = Compare(free_model, free.sink.points);
  EXPECT_LT(f.position_ft, 1e-8);
  EXPECT_LT(f.angle_deg, 1e-7);
}

TEST(Captive, WithDeflectionsAndPositioningErrorStaysWithinTheStatedBound) {
  // The sample installation: sting deflections (0.05 deg/lb, 0.004 in./lb),
  // potentiometer readout error up to 0.2 % of full-scale travel and the
  // controller threshold; no balance scatter. The rig chain no longer knows
  // the model's true pose: the coefficients are measured a readout error away
  // from where the trajectory put the store (pitch up to 0.18 deg: Delta C_N up
  // to 0.02). Bound: 0.05 ft and 0.5 deg over 1 s (measured 0.048 ft, 0.47 deg
  // with the sample store's public ejector arms; 0.016 ft, 0.17 deg with the
  // earlier ones).
  const core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.scatter_sigma = {};
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt);
  ASSERT_EQ(run.result.termination.kind, core::TerminationKind::kEndTime)
      << run.result.termination.reason;
  const auto reference =
      testing::RunModel(Continuous(deck.config), *testing::MakeField("wing_pylon", true));
  const Deviation d = Compare(reference, run.sink.points);
  EXPECT_LT(d.position_ft, 0.05);
  EXPECT_LT(d.angle_deg, 0.5);
  RecordProperty("position_ft", fmt::format("{:.3e}", d.position_ft));
  RecordProperty("angle_deg", fmt::format("{:.3e}", d.angle_deg));
  // The deflections were applied: every trajectory row carries them.
  const auto pitch = run.sink.RigColumn("defl_pitch_deg");
  double biggest = 0.0;
  for (double p : pitch) biggest = std::max(biggest, std::abs(p));
  EXPECT_GT(biggest, 0.02);
}

// ---------------------------------------------------------------------------
// Limits (Section 3.7): stop before commanding the move.

/// Every trajectory point up to the fault is there: data points at the
/// cycle's times with none missing, the last before the fault time.
void ExpectPointsUpTo(const CaptiveRun& run, double fault_t) {
  ASSERT_FALSE(run.sink.points.empty());
  EXPECT_TRUE(run.sink.finished);
  EXPECT_LE(run.sink.points.back()[Column::kT], fault_t + 1e-12);
  for (std::size_t i = 1; i < run.sink.points.size(); ++i) {
    const double gap = run.sink.points[i][Column::kT] - run.sink.points[i - 1][Column::kT];
    EXPECT_LE(gap, 0.010 + 1e-9) << "a data point is missing before t = "
                                 << run.sink.points[i][Column::kT];
  }
}

TEST(CaptiveLimits, PitchPast43DegStopsBeforeTheMove) {
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.offsets.pitch = 3.0;  // a strong nose-up moment: the store pitches up fast
  // Both pistons at the cg, so that the store first falls clear of the wing:
  // with the sample deck's arms (+0.59 / -1.08 ft) the ejectors' own nose-up
  // moment adds to the offset and the nose touches the wing at 29 deg.
  deck.config.ejector.x_fe_ft = deck.config.store.x_cg_ft;
  deck.config.ejector.dx_ae_ft = 0.0;
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  // A 20-lb balance: at 40 deg the normal force passes the 10-lb one's limit.
  vt.setup.balance.static_limit = {20, 20, 8, 8, 30, 30};
  VirtualTunnel* tunnel = nullptr;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &tunnel);
  EXPECT_EQ(run.result.termination.kind, core::TerminationKind::kAborted);
  EXPECT_THAT(run.result.termination.reason, HasSubstr("pitch travel limit (+43.0 deg) at t = "));
  EXPECT_THAT(run.result.termination.reason, HasSubstr("no move sent"));
  // The time is the next data point's, one data cycle after the last data
  // point (the core also keeps the last accepted pass, 1 ms before it).
  const double last_t = run.sink.points.back()[Column::kT];
  double last_data_t = 0.0;
  for (const auto& p : run.sink.points) {
    if (p[Column::kDataPoint] == 1.0) last_data_t = p[Column::kT];
  }
  EXPECT_THAT(run.result.termination.reason,
              HasSubstr(fmt::format("at t = {:.4f} s", last_data_t + 0.01)));
  // Every move the tunnel executed was within the limit; the last /rig row is the stop.
  for (const RigCoordinates& m : tunnel->move_log()) EXPECT_LE(m.pitch_deg, 43.0);
  EXPECT_EQ(run.sink.RigColumn("event").back(), static_cast<double>(RigEvent::kLimitStop));
  EXPECT_GT(run.sink.RigColumn("cmd_pitch_deg").back(), 43.0);
  EXPECT_EQ(run.sink.RigColumn("measured").back(), 0.0);
  ExpectPointsUpTo(run, last_t);
  ExpectNoMoveAfter(*tunnel, LastIndexOf(tunnel->request_log(), "read"));
  EXPECT_EQ(tunnel->stats().moves, run.result.moves);
  RecordProperty("reason", run.result.termination.reason);
}

TEST(CaptiveLimits, RunningOutOfVerticalTravelStopsBeforeTheMove) {
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.termination.t_final_s = 2.0;
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  VirtualTunnel* tunnel = nullptr;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &tunnel);
  EXPECT_THAT(run.result.termination.reason,
              HasSubstr("vertical travel limit (+14.7 in.) at t = "));
  for (const RigCoordinates& m : tunnel->move_log()) EXPECT_LE(m.z_in, 14.7);
  ExpectNoMoveAfter(*tunnel, LastIndexOf(tunnel->request_log(), "read"));
  RecordProperty("reason", run.result.termination.reason);
}

TEST(CaptiveLimits, AStingThatWouldTouchTheAircraftStopsBeforeTheMove) {
  // A tailplane above and behind the sting; a strong nose-down moment swings
  // the sting up into it while the store falls clear of the pylon.
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.offsets.pitch = -4.0;
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.setup.tunnel.aircraft.push_back({"tailplane", {-13.0, -3.0, -1.6}, {-9.0, 3.0, -1.3}});
  VirtualTunnel* tunnel = nullptr;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &tunnel);
  EXPECT_THAT(run.result.termination.reason, HasSubstr("sting clearance at t = "));
  EXPECT_THAT(run.result.termination.reason, HasSubstr("from the tailplane"));
  EXPECT_THAT(run.result.termination.reason, HasSubstr("no move sent"));
  EXPECT_FALSE(tunnel->stats().moves == 0);
  ExpectNoMoveAfter(*tunnel, LastIndexOf(tunnel->request_log(), "read"));
  RecordProperty("reason", run.result.termination.reason);
}

TEST(CaptiveLimits, NoseNearAWallStopsBeforeTheMove) {
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.termination.t_final_s = 2.0;
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.setup.tunnel.wall_half_height_in = 16.0;  // a smaller test section: the floor is near
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt);
  EXPECT_THAT(run.result.termination.reason, HasSubstr("wall clearance at t = "));
  EXPECT_THAT(run.result.termination.reason,
              HasSubstr("from the bottom wall (at least 2.0 in. required)"));
}

// ---------------------------------------------------------------------------
// Faults: each ends cleanly (aborted: exit code 1), every point up to the
// fault recorded, no move sent after it.

struct FaultCase {
  const char* name;
  const char* reason;  ///< what the termination reason must say
  std::function<void(VirtualTunnelConfig*, core::RunConfig*)> inject;
  /// The request (1-based, in the tunnel's log) from which no move may follow.
  std::function<std::size_t(const VirtualTunnel&)> fault_request;
  /// The fault swallows the request it hits, unexecuted: if that request was
  /// a move, the client sent one move more than the tunnel executed.
  bool swallows_request = false;
};

class CaptiveFault : public ::testing::TestWithParam<FaultCase> {};

TEST_P(CaptiveFault, EndsCleanlyWithEveryPointAndNoMoveAfter) {
  const FaultCase& f = GetParam();
  core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  f.inject(&vt, &deck.config);
  VirtualTunnel* tunnel = nullptr;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &tunnel);
  EXPECT_EQ(run.result.termination.kind, core::TerminationKind::kAborted);
  EXPECT_FALSE(core::IsNormalTermination(run.result.termination.kind));  // exit code 1
  EXPECT_THAT(run.result.termination.reason, HasSubstr(f.reason));
  EXPECT_THAT(run.result.termination.reason, HasSubstr("at t = "));
  EXPECT_TRUE(run.sink.finished);
  ASSERT_FALSE(run.sink.points.empty());
  ExpectPointsUpTo(run, run.result.termination.t_s);
  EXPECT_NEAR(run.sink.points.back()[Column::kT], run.result.termination.t_s, 1e-12);
  EXPECT_FALSE(run.sink.snapshot.reals.empty());  // resumable at the last good point
  const double last_event = run.sink.RigColumn("event").back();
  EXPECT_TRUE(last_event == static_cast<double>(RigEvent::kFault) ||
              last_event == static_cast<double>(RigEvent::kLimitStop))
      << last_event;
  ExpectNoMoveAfter(*tunnel, f.fault_request(*tunnel));
  const std::int64_t handled = tunnel->stats().moves + tunnel->stats().refused_moves;
  if (f.swallows_request) {
    EXPECT_TRUE(run.result.moves == handled || run.result.moves == handled + 1)
        << run.result.moves << " moves sent, " << handled << " executed or refused";
  } else {
    EXPECT_EQ(handled, run.result.moves);
  }
  RecordProperty("reason", run.result.termination.reason);
}

std::size_t LastMove(const VirtualTunnel& t) { return LastIndexOf(t.request_log(), "move"); }
std::size_t LastRead(const VirtualTunnel& t) { return LastIndexOf(t.request_log(), "read"); }

INSTANTIATE_TEST_SUITE_P(
    Injected, CaptiveFault,
    ::testing::Values(
        FaultCase{"disconnect", "the rig closed the connection",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.disconnect_at_request = 40;
                  },
                  [](const VirtualTunnel&) -> std::size_t { return 40; }, true},
        FaultCase{"timeout", "no reply within",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.drop_reply_at_request = 41;
                  },
                  [](const VirtualTunnel&) -> std::size_t { return 41; }},
        FaultCase{"malformed_reply", "malformed reply",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.malformed_reply_at_request = 42;
                  },
                  [](const VirtualTunnel&) -> std::size_t { return 42; }},
        FaultCase{"store_ground", "store ground",
                  [](VirtualTunnelConfig*, core::RunConfig* c) {
                    // No ejectors, a strong upward force: the store rises into the pylon.
                    c->ejector.mode = core::EjectMode::kNone;
                    c->offsets.normal = 4.0;
                  },
                  LastMove},
        FaultCase{"estop", "emergency stop",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) { vt->faults.estop_at_move = 15; },
                  LastMove},
        FaultCase{"balance_overload", "balance static limit: F_N",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.spike_at_read = 15;
                    vt->faults.spike = {12.0, 0, 0, 0, 0, 0};
                  },
                  [](const VirtualTunnel& t) { return NthIndexOf(t.request_log(), "read", 15); }},
        FaultCase{"balance_dynamic", "balance dynamic limit",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.spike_at_read = 15;
                    vt->faults.dynamic_overload = true;
                  },
                  [](const VirtualTunnel& t) { return NthIndexOf(t.request_log(), "read", 15); }},
        FaultCase{"critical_moment", "critical moment",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    // A strong balance, and a 45-lb load about 21 in. ahead of
                    // the pitch gear: about 950 in.-lb, over the 900 allowed.
                    vt->setup.balance.static_limit = {100, 100, 100, 100, 100, 100};
                    vt->faults.spike_at_read = 15;
                    vt->faults.spike = {45.0, 0, 0, 0, 0, 0};
                  },
                  [](const VirtualTunnel& t) { return NthIndexOf(t.request_log(), "read", 15); }},
        FaultCase{"out_of_tolerance", "pitch out of tolerance",
                  [](VirtualTunnelConfig* vt, core::RunConfig*) {
                    vt->faults.stall_from_move = 15;
                    vt->faults.stall_axis = 3;
                    vt->faults.stall_offset = 0.5;
                  },
                  LastRead}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(CaptiveFaults, CriticalMomentKeepsItsPointAndStopsBeforeTheNextMove) {
  // A rigid sting (no deflection change, so no reposition is due): the
  // critical moment is flagged and the run stops before the next move.
  core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.setup.limits = TravelLimits{};
  vt.setup.balance.static_limit = {100, 100, 100, 100, 100, 100};
  vt.faults.spike_at_read = 15;
  vt.faults.spike = {45.0, 0, 0, 0, 0, 0};
  VirtualTunnel* tunnel = nullptr;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &tunnel);
  // Section 3.3: the flag is set in input processing and the trajectory ends
  // in output processing before another rig movement: the point of the
  // reading stays in the trajectory, the next one is never commanded.
  const auto events = run.sink.RigColumn("event");
  const auto gear = run.sink.RigColumn("pitch_gear_inlb");
  const auto t = run.sink.RigColumn("t_s");
  std::size_t spike = 0;
  for (std::size_t i = 0; i < gear.size(); ++i) {
    if (std::abs(gear[i]) > 900.0) spike = i;
  }
  ASSERT_GT(spike, 0u);
  double last_data_t = 0.0;
  for (const auto& p : run.sink.points) {
    if (p[Column::kDataPoint] == 1.0) last_data_t = p[Column::kT];
  }
  EXPECT_NEAR(last_data_t, t[spike], 1e-12);
  EXPECT_THAT(run.result.termination.reason, HasSubstr("critical moment at t = "));
  EXPECT_EQ(events.back(), static_cast<double>(RigEvent::kLimitStop));
  // The spike was the 15th reading; no move after it.
  EXPECT_LT(LastIndexOf(tunnel->request_log(), "move"),
            NthIndexOf(tunnel->request_log(), "read", 15));
}

TEST(CaptiveFaults, OperatorTerminateEndsBeforeTheNextMove) {
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  VirtualTunnel tunnel(vt);
  OperatorControl op;
  testing::RecordingSink sink;
  CaptiveOptions options{"sim:test", &op, {}};
  int calls = 0;
  options.progress = [&](double, double) {
    if (++calls == 20) op.terminate.store(true);
  };
  const CaptiveResult r = RunCaptive(
      deck.config, "", vt.setup, std::make_unique<RigClient>(ConnectInProcess(&tunnel, 5.0, "sim")),
      &sink, options);
  EXPECT_EQ(r.termination.kind, core::TerminationKind::kAborted);
  EXPECT_THAT(r.termination.reason, HasSubstr("terminated by the operator"));
  // 20 data points, and the last accepted pass before the next one (the core
  // keeps the last good point).
  EXPECT_EQ(sink.points.size(), 21u);
  EXPECT_EQ(sink.points[19][Column::kDataPoint], 1.0);
  EXPECT_EQ(sink.points[20][Column::kDataPoint], 0.0);
}

TEST(CaptiveFaults, APausedRunKeepsItsSessionWithConditionsRequests) {
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  VirtualTunnel tunnel(vt);
  OperatorControl op;
  op.keepalive_s = 0.05;
  testing::RecordingSink sink;
  CaptiveOptions options{"sim:test", &op, {}};
  int calls = 0;
  std::thread operator_thread;
  options.progress = [&](double, double) {
    if (++calls != 10) return;
    op.pause.store(true);
    operator_thread = std::thread([&op] {
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      op.pause.store(false);
    });
  };
  const CaptiveResult r = RunCaptive(
      deck.config, "", vt.setup, std::make_unique<RigClient>(ConnectInProcess(&tunnel, 5.0, "sim")),
      &sink, options);
  if (operator_thread.joinable()) operator_thread.join();
  EXPECT_EQ(r.termination.kind, core::TerminationKind::kEndTime) << r.termination.reason;
  // The run's own conditions request, then at least one while paused (no
  // count is asserted: the pause is ten keepalive intervals long).
  const std::vector<std::string> log = tunnel.request_log();
  EXPECT_GE(std::count(log.begin(), log.end(), "conditions"), 2);
}

// ---------------------------------------------------------------------------
// Set CTS to IP, NOROLL, kinematics modes.

TEST(CaptiveSetup, InitialPositionModes) {
  const core::Deck deck = testing::LoadSampleDeck();
  for (IpMode mode : {IpMode::kSensorSteps, IpMode::kCalibratedSteps, IpMode::kOneMotion}) {
    VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
    vt.setup.loop.ip_mode = mode;
    core::RunConfig c = deck.config;
    c.termination.t_final_s = 0.05;
    const CaptiveRun run = testing::RunCaptiveInProcess(c, vt);
    EXPECT_EQ(run.result.termination.kind, core::TerminationKind::kEndTime)
        << static_cast<int>(mode) << ": " << run.result.termination.reason;
    const auto events = run.sink.RigColumn("event");
    const auto touch = run.sink.RigColumn("touch");
    int ip_rows = 0;
    double last_ip_touch = 0.0;
    for (std::size_t i = 0; i < events.size(); ++i) {
      if (events[i] == static_cast<double>(RigEvent::kInitialPosition)) {
        ++ip_rows;
        last_ip_touch = touch[i];
      }
    }
    EXPECT_EQ(events.front(), static_cast<double>(RigEvent::kStationKeeping));
    if (mode == IpMode::kOneMotion) {
      EXPECT_EQ(ip_rows, 1);
    }
    if (mode == IpMode::kCalibratedSteps) {
      EXPECT_EQ(ip_rows, 10);  // 1 in. in 0.1-in. steps
    }
    if (mode == IpMode::kSensorSteps) {
      EXPECT_EQ(last_ip_touch, 1.0);  // stopped when the sensor signalled
      EXPECT_LE(ip_rows, 10);
    }
  }
  // Manual: the operator did not put the store at the IP.
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.setup.loop.ip_mode = IpMode::kManual;
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt);
  EXPECT_THAT(run.result.termination.reason, HasSubstr("set CTS to IP (manual)"));
  EXPECT_TRUE(run.sink.points.empty());
}

/// NOROLL 1-2 on the 12-deg bent sting of the test below: the largest roll
/// error a data point sees, deg: App. L's threshold (0.25 deg) plus what one
/// 10-ms data cycle adds (measured 0.37; 9.93 without the reset).
constexpr double kMaxNorollErrorDeg = 0.5;
/// The same with adaptive prediction (intervals up to 40 ms here; measured 0.72).
constexpr double kMaxNorollAdaptiveErrorDeg = 1.0;

/// The ideal tunnel with a 12-deg bent sting and no aircraft model.
VirtualTunnelConfig BentStingTunnel() {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.setup.sting.prebend_pitch_deg = 12.0;
  // A 12-deg bent sting needs a touch point whose attitude is the carriage
  // attitude: rig pitch -12 deg puts the store level.
  vt.setup.touch.rig.pitch_deg = -12.0;
  vt.setup.touch.rig.z_in = -1.0;
  vt.setup.tunnel.aircraft.clear();
  return vt;
}

TEST(CaptiveSetup, NorollHoldsTheRollDrive) {
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = BentStingTunnel();
  for (int noroll : {1, 3}) {
    VirtualTunnelConfig v = vt;
    v.setup.loop.noroll = noroll;
    const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, v);
    EXPECT_EQ(run.result.termination.kind, core::TerminationKind::kEndTime)
        << run.result.termination.reason;
    for (double r : run.sink.RigColumn("cmd_roll_deg")) EXPECT_EQ(r, 0.0);
    if (noroll == 3) {
      for (const auto& p : run.sink.points) EXPECT_EQ(p[Column::kClx], 0.0);  // App. L: C_l,T = 0
    }
    RecordProperty(fmt::format("noroll{}_max_roll_error_deg", noroll),
                   fmt::format("{:.3f}", run.result.max_roll_error_deg));
  }
}

/// Roll of the model in rig axes (pitch-yaw-roll sequence) from a /rig row's
/// coordinates as set and deflections, minus the roll of the target attitude
/// the trajectory's final state asks for (App. J, exact), deg.
double FinalRollDifferenceDeg(const CaptiveRun& run, const VirtualTunnelConfig& vt,
                              const core::RunConfig& config) {
  const auto& P_values = run.sink.snapshot.reals.at("am.P");
  const core::StateVector P = Eigen::Map<const core::StateVector>(P_values.data());
  const core::TrajectoryModel model(config);
  const double t = run.sink.points.back()[Column::kT];
  const core::AeroQuery q = model.Query(t, model.Convert(t, P));
  const Mat3 target = AttitudeToWindExact(q.R_BI, q.v_cg_I_fps, q.U_A_fps);
  // The last trajectory row.
  const auto events = run.sink.RigColumn("event");
  std::size_t last = events.size();
  for (std::size_t i = 0; i < events.size(); ++i) {
    if (events[i] == static_cast<double>(RigEvent::kTrajectory)) last = i;
  }
  EXPECT_LT(last, events.size());
  std::array<double, 6> set{};
  const char* names[] = {"set_x_in",      "set_y_in",    "set_z_in",
                         "set_pitch_deg", "set_yaw_deg", "set_roll_deg"};
  for (std::size_t k = 0; k < 6; ++k) set[k] = run.sink.RigColumn(names[k])[last];
  Deflections d;
  d.pitch = core::DegToRad(run.sink.RigColumn("defl_pitch_deg")[last]);
  d.yaw = core::DegToRad(run.sink.RigColumn("defl_yaw_deg")[last]);
  d.roll = core::DegToRad(run.sink.RigColumn("defl_roll_deg")[last]);
  d.y_in = run.sink.RigColumn("defl_y_in")[last];
  d.z_in = run.sink.RigColumn("defl_z_in")[last];
  const ModelPose model_pose =
      CtsKinematics(vt.setup).Forward(ToPose(RigCoordinates::FromArray(set)), d);
  return core::RadToDeg(std::remainder(core::PitchYawRollFromMatrix(target).omega -
                                           core::PitchYawRollFromMatrix(model_pose.R_BR).omega,
                                       2.0 * std::numbers::pi));
}

TEST(CaptiveSetup, NorollResetsTheSimulatedRollToTheModelsAtEveryDataPoint) {
  // App. L on a 12-deg bent sting: with the roll drive held, pitching and
  // yawing the head swings the model round the roll axis, so its roll drifts
  // from the store's. Nonrolling hardware without the restraint (NOROLL 0)
  // lets the two digress; NOROLL 1 and 2 set the simulated roll to the
  // model's after each data point's input processing.
  const core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = BentStingTunnel();
  vt.setup.sting.nonrolling = true;

  VirtualTunnelConfig free = vt;
  free.setup.loop.noroll = 0;
  const CaptiveRun digress = testing::RunCaptiveInProcess(deck.config, free);
  ASSERT_EQ(digress.result.termination.kind, core::TerminationKind::kEndTime)
      << digress.result.termination.reason;
  for (double r : digress.sink.RigColumn("roll_reset_deg")) EXPECT_EQ(r, 0.0);
  const double digress_final = FinalRollDifferenceDeg(digress, free, deck.config);
  // The unrestrained roll error: 9.9 deg measured (without the reset).
  EXPECT_GT(digress.result.max_roll_error_deg, 5.0);
  EXPECT_GT(std::abs(digress_final), 5.0);

  for (int noroll : {1, 2}) {
    VirtualTunnelConfig v = vt;
    v.setup.loop.noroll = noroll;
    const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, v);
    ASSERT_EQ(run.result.termination.kind, core::TerminationKind::kEndTime)
        << run.result.termination.reason;
    for (double r : run.sink.RigColumn("cmd_roll_deg")) EXPECT_EQ(r, 0.0);
    // At every data point the simulated roll is within App. L's 0.25 deg of
    // the model's, or is reset to it: the error a point sees is what one data
    // cycle of motion adds to the residual of the previous point.
    const auto events = run.sink.RigColumn("event");
    const auto error = run.sink.RigColumn("roll_error_deg");
    const auto reset = run.sink.RigColumn("roll_reset_deg");
    int resets = 0;
    double worst = 0.0;
    for (std::size_t i = 0; i < events.size(); ++i) {
      if (events[i] != static_cast<double>(RigEvent::kTrajectory)) continue;
      worst = std::max(worst, std::abs(error[i]));
      if (std::abs(error[i]) >= kNorollResetThresholdDeg) {
        EXPECT_EQ(reset[i], -error[i]);
        ++resets;
      } else {
        EXPECT_EQ(reset[i], 0.0);
      }
    }
    EXPECT_GT(resets, 10);
    EXPECT_LT(worst, kMaxNorollErrorDeg) << "NOROLL " << noroll;
    // Independently of the rig's bookkeeping: the trajectory's final state
    // (the record's snapshot) asks for the roll the model has, within the
    // threshold.
    const double final_difference = FinalRollDifferenceDeg(run, v, deck.config);
    EXPECT_LT(std::abs(final_difference), kNorollResetThresholdDeg + 1e-9);
    RecordProperty(fmt::format("noroll{}_max_roll_error_deg", noroll),
                   fmt::format("{:.3f}", worst));
    RecordProperty(fmt::format("noroll{}_resets", noroll), resets);
    RecordProperty(fmt::format("noroll{}_final_roll_difference_deg", noroll),
                   fmt::format("{:.3f}", final_difference));
  }
  // The adaptive driver resets the roll at each accepted point
  // (Simulation::ApplyCorrection). Its intervals grow to 40 ms on the ideal
  // tunnel, so the drift between points is larger than a 10-ms cycle's.
  VirtualTunnelConfig a = vt;
  a.setup.loop.noroll = 1;
  a.setup.loop.prediction.mode = PredictionMode::kAdaptive;
  const CaptiveRun adaptive = testing::RunCaptiveInProcess(deck.config, a);
  ASSERT_EQ(adaptive.result.termination.kind, core::TerminationKind::kEndTime)
      << adaptive.result.termination.reason;
  int adaptive_resets = 0;
  for (double r : adaptive.sink.RigColumn("roll_reset_deg")) adaptive_resets += r != 0.0 ? 1 : 0;
  EXPECT_GT(adaptive_resets, 5);
  EXPECT_LT(adaptive.result.max_roll_error_deg, kMaxNorollAdaptiveErrorDeg);
  const double adaptive_final = FinalRollDifferenceDeg(adaptive, a, deck.config);
  EXPECT_LT(std::abs(adaptive_final), kNorollResetThresholdDeg + 1e-9);
  RecordProperty("noroll1_adaptive_max_roll_error_deg",
                 fmt::format("{:.3f}", adaptive.result.max_roll_error_deg));
  RecordProperty("noroll1_adaptive_resets", adaptive_resets);
  RecordProperty("noroll0_nonrolling_max_roll_error_deg",
                 fmt::format("{:.3f}", digress.result.max_roll_error_deg));
  RecordProperty("noroll0_nonrolling_final_roll_difference_deg",
                 fmt::format("{:.3f}", digress_final));
}

TEST(CaptiveSetup, BoxInputsCorrectACarriageTheTouchPointMissed) {
  // Section 3.7: the constant box inputs Delta Y_c, Delta Z_c correct the
  // air-off carriage coordinates when no touch sensor is at the station. The
  // true carriage is 0.3 in. right and 0.2 in. higher than the touch point
  // says. (Lower would put the uncorrected store into the pylon: a ground.)
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.termination.t_final_s = 0.3;
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  const CaptiveRun base = testing::RunCaptiveInProcess(deck.config, vt);
  vt.true_carriage_offset_in = {0.0, 0.3, -0.2};
  const CaptiveRun uncorrected = testing::RunCaptiveInProcess(deck.config, vt);
  vt.setup.touch.box_dy_in = 0.3;
  vt.setup.touch.box_dz_in = -0.2;
  const CaptiveRun corrected = testing::RunCaptiveInProcess(deck.config, vt);
  // Corrected: the field sees the store where it is in flight again.
  const Deviation d = Compare(base.sink.points, corrected.sink.points);
  EXPECT_LT(d.position_ft, 1e-9);
  EXPECT_LT(d.angle_deg, 1e-8);
  // Uncorrected: the store flies 0.33 ft (0.2 in. model) farther from the wing
  // than it should, in a weaker field.
  ASSERT_EQ(uncorrected.result.termination.kind, core::TerminationKind::kEndTime);
  EXPECT_GT(Compare(base.sink.points, uncorrected.sink.points).angle_deg, 1e-3);
}

TEST(CaptiveSetup, ReportKinematicsOnAStraightStingMatchesTheExactInverse) {
  const core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  const CaptiveRun exact = testing::RunCaptiveInProcess(deck.config, vt);
  vt.setup.loop.kinematics = KinematicsMode::kReport;
  const CaptiveRun report = testing::RunCaptiveInProcess(deck.config, vt);
  ASSERT_EQ(report.result.termination.kind, core::TerminationKind::kEndTime)
      << report.result.termination.reason;
  // The only difference is App. J's first-order induced angles: small.
  const Deviation d = Compare(exact.sink.points, report.sink.points);
  EXPECT_LT(d.position_ft, 1e-3);
  EXPECT_LT(d.angle_deg, 0.05);
  RecordProperty("report_vs_exact_deg", fmt::format("{:.3e}", d.angle_deg));
}

TEST(CaptiveSetup, ADeckTheInstallationDoesNotFitIsBadInput) {
  core::Deck deck = testing::LoadSampleDeck();
  const RigSetup setup = testing::LoadTunnel("vt_finned_store.toml").setup;
  EXPECT_NO_THROW(CheckDeckAgainstSetup(deck.config, "deck.toml", setup));
  deck.config.store.ref_area_ft2 = 3.0;
  deck.config.carriage.incidence_pitch_deg = 3.0;
  try {
    CheckDeckAgainstSetup(deck.config, "deck.toml", setup);
    ADD_FAILURE();
  } catch (const SetupError& e) {
    EXPECT_THAT(
        e.what(),
        HasSubstr("store.ref_area_ft2 = 3 in deck.toml but store_reference.ref_area_ft2 = 2.182"));
    EXPECT_THAT(e.what(),
                HasSubstr("differs by 3.00 deg from the store's attitude at the touch point"));
  }
  // A tunnel at another Mach is a rig fault at the start (no trajectory point).
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.conditions.mach = 0.90;
  const CaptiveRun run = testing::RunCaptiveInProcess(testing::LoadSampleDeck().config, vt);
  EXPECT_THAT(run.result.termination.reason,
              HasSubstr("the tunnel runs at Mach 0.9000 but the deck's flight Mach is 0.9500"));
  EXPECT_TRUE(run.sink.points.empty());
  EXPECT_TRUE(run.sink.finished);
}

// ---------------------------------------------------------------------------
// In process and over TCP.

TEST(CaptiveTransport, InProcessAndTcpGiveIdenticalRecords) {
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt =
      testing::LoadTunnel("vt_finned_store.toml");  // scatter, errors, deflections
  const CaptiveRun sim = testing::RunCaptiveInProcess(deck.config, vt);
  VirtualTunnel tunnel(vt);
  RigServer server(&tunnel, "127.0.0.1", 0);
  std::thread serve([&] { server.Serve(); });
  testing::RecordingSink tcp_sink;
  const std::string url = fmt::format("tcp://127.0.0.1:{}", server.port());
  const CaptiveResult tcp =
      RunCaptive(deck.config, "# test deck\n", vt.setup,
                 std::make_unique<RigClient>(ConnectTcp("127.0.0.1", server.port(), 5.0)),
                 &tcp_sink, CaptiveOptions{url, nullptr, {}});
  server.Stop();
  serve.join();
  EXPECT_EQ(tcp.termination.reason, sim.result.termination.reason);
  ASSERT_EQ(tcp_sink.points.size(), sim.sink.points.size());
  for (std::size_t i = 0; i < tcp_sink.points.size(); ++i) {
    ASSERT_EQ(std::memcmp(tcp_sink.points[i].values.data(), sim.sink.points[i].values.data(),
                          sizeof(double) * core::kNumColumns),
              0)
        << "point " << i;
  }
  ASSERT_EQ(tcp_sink.rig_rows.size(), sim.sink.rig_rows.size());
  for (std::size_t i = 0; i < tcp_sink.rig_rows.size(); ++i) {
    ASSERT_EQ(tcp_sink.rig_rows[i].size(), sim.sink.rig_rows[i].size());
    ASSERT_EQ(std::memcmp(tcp_sink.rig_rows[i].data(), sim.sink.rig_rows[i].data(),
                          sizeof(double) * tcp_sink.rig_rows[i].size()),
              0)
        << "rig row " << i;
  }
  ASSERT_EQ(tcp_sink.snapshot.reals.size(), sim.sink.snapshot.reals.size());
  for (const auto& [name, values] : tcp_sink.snapshot.reals) {
    const auto& other = sim.sink.snapshot.reals.at(name);
    ASSERT_EQ(values.size(), other.size()) << name;
    EXPECT_EQ(std::memcmp(values.data(), other.data(), sizeof(double) * values.size()), 0) << name;
  }
  RecordProperty("points", std::to_string(tcp_sink.points.size()));
  RecordProperty("rig_rows", std::to_string(tcp_sink.rig_rows.size()));
}

TEST(CaptiveRecord, TheRigTableHasEveryPointAsItHappened) {
  const core::Deck deck = testing::LoadSampleDeck();
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  const CaptiveRun run = testing::RunCaptiveInProcess(deck.config, vt);
  ASSERT_EQ(run.sink.header.aux_tables.size(), 1u);
  EXPECT_EQ(run.sink.header.aux_tables[0].columns.size(), kRigTableColumns);
  for (const auto& row : run.sink.rig_rows) ASSERT_EQ(row.size(), kRigTableColumns);
  // One trajectory row per data point (the core samples at 0, 5, 10, 15, 20,
  // then every 10 ms), plus station keeping and the initial position.
  const auto events = run.sink.RigColumn("event");
  int trajectory = 0;
  for (double e : events) trajectory += e == static_cast<double>(RigEvent::kTrajectory);
  EXPECT_EQ(static_cast<std::size_t>(trajectory), run.sink.points.size());
  EXPECT_EQ(run.result.rig_points, static_cast<std::int64_t>(events.size()));
  // Rig time grows monotonically; a 1-s trajectory takes minutes.
  const auto rig_time = run.sink.RigColumn("rig_time_s");
  for (std::size_t i = 1; i < rig_time.size(); ++i) EXPECT_GE(rig_time[i], rig_time[i - 1]);
  EXPECT_GT(run.result.rig_time_s, 120.0);
  RecordProperty("rig_points", std::to_string(run.result.rig_points));
  RecordProperty("tunnel_minutes", fmt::format("{:.2f}", run.result.rig_time_s / 60.0));
}

}  // namespace
}  // namespace storesep::rig
