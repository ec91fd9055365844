// Prediction mode "model" on the virtual tunnel (issue 17): faults ("a limit,
// ground, e-stop or lost rig mid-run stops as today, with every point
// recorded") and rig points at the data cycle beyond the grid. The model is
// the tunnel's own analytic field at the attitude to the wind (rig does not
// depend on fitting; the faults do not care how good the model is). Every
// check compares the record with the virtual tunnel's own request and move
// logs, not with the program's output.
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "rig/rig_support.hpp"

namespace storesep::rig {
namespace {

using core::Column;
using testing::CaptiveRun;
using ::testing::HasSubstr;

struct ModelFaultCase {
  const char* name;
  const char* reason;  ///< what the termination reason must say
  std::function<void(VirtualTunnelConfig*, core::RunConfig*)> inject;
  /// The request (1-based, in the tunnel's log) from which no move may follow.
  std::function<std::size_t(const VirtualTunnel&)> fault_request;
  /// The fault takes the reply of the request it hits away (executed, not
  /// answered): if that was a reading, the tunnel read once more than the
  /// record holds.
  bool takes_reply = false;
};

struct ModelRun {
  CaptiveRun run;
  VirtualTunnel* tunnel = nullptr;
};

ModelRun RunModelMode(const std::function<void(VirtualTunnelConfig*, core::RunConfig*)>& inject,
                      std::pair<double, double> outside_grid = {1, 0}) {
  core::Deck deck = testing::LoadSampleDeck();
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.setup.loop.prediction.mode = PredictionMode::kModel;
  if (inject) inject(&vt, &deck.config);
  static std::vector<std::unique_ptr<testing::FieldModel>> keep;  // outlives the run's result
  keep.push_back(std::make_unique<testing::FieldModel>(deck.config.flight.mach, vt.setup.title,
                                                       outside_grid));
  ModelRun r;
  r.run = testing::RunCaptiveInProcess(deck.config, vt, nullptr, &r.tunnel, keep.back().get());
  return r;
}

/// The command of the last move before every reading the tunnel took, from
/// its own logs (moves refused after a latched fault are not in the move log
/// and come after the last reading).
std::vector<RigCoordinates> CommandsReadAt(const VirtualTunnel& tunnel) {
  const std::vector<std::string> requests = tunnel.request_log();
  const std::vector<RigCoordinates> moves = tunnel.move_log();
  std::vector<RigCoordinates> out;
  std::size_t moves_seen = 0;
  for (const std::string& r : requests) {
    if (r == "move") ++moves_seen;
    if (r == "read") {
      EXPECT_GT(moves_seen, 0u);
      EXPECT_LE(moves_seen, moves.size());
      if (moves_seen == 0 || moves_seen > moves.size()) return out;
      out.push_back(moves[moves_seen - 1]);
    }
  }
  return out;
}

/// Every reading the tunnel took is a measured /rig row at that command, in
/// order; every accepted trajectory row is a trajectory point from the rig
/// at its time, model points lie between them at most one data cycle apart,
/// and the trajectory ends at the last good rig point.
void ExpectEveryPointRecorded(const ModelRun& m, bool reply_lost) {
  const auto& sink = m.run.sink;
  const std::vector<RigCoordinates> read_at = CommandsReadAt(*m.tunnel);
  const auto measured = sink.RigColumn("measured");
  const std::array<std::vector<double>, 6> cmd = {
      sink.RigColumn("cmd_x_in"),      sink.RigColumn("cmd_y_in"),
      sink.RigColumn("cmd_z_in"),      sink.RigColumn("cmd_pitch_deg"),
      sink.RigColumn("cmd_yaw_deg"),   sink.RigColumn("cmd_roll_deg")};
  std::size_t k = 0;
  for (std::size_t row = 0; row < measured.size(); ++row) {
    if (measured[row] != 1.0) continue;
    ASSERT_LT(k, read_at.size()) << "/rig row " << row << " was measured, the tunnel read no more";
    for (std::size_t a = 0; a < 6; ++a)
      EXPECT_NEAR(cmd[a][row], read_at[k].ToArray()[a], 1e-9) << "row " << row << " axis " << a;
    ++k;
  }
  EXPECT_EQ(read_at.size(), k + (reply_lost ? 1 : 0)) << "readings the tunnel took, not recorded";

  const auto event = sink.RigColumn("event");
  const auto accepted = sink.RigColumn("accepted");
  const auto t_row = sink.RigColumn("t_s");
  std::vector<double> t_accepted;
  for (std::size_t row = 0; row < event.size(); ++row)
    if (event[row] == static_cast<double>(RigEvent::kTrajectory) && accepted[row] == 1.0)
      t_accepted.push_back(t_row[row]);
  std::vector<double> t_rig_points;
  for (const auto& p : sink.points)
    if (p.source == "rig") t_rig_points.push_back(p[Column::kT]);
  ASSERT_EQ(t_rig_points.size(), t_accepted.size());
  for (std::size_t i = 0; i < t_accepted.size(); ++i)
    EXPECT_NEAR(t_rig_points[i], t_accepted[i], 1e-12) << "rig point " << i;
  ASSERT_FALSE(sink.points.empty());
  EXPECT_EQ(sink.points.back().source, "rig");
  EXPECT_NEAR(sink.points.back()[Column::kT], m.run.result.termination.t_s, 1e-12);
  for (std::size_t i = 1; i < sink.points.size(); ++i)
    EXPECT_LE(sink.points[i][Column::kT] - sink.points[i - 1][Column::kT], 0.010 + 1e-9)
        << "a point is missing before t = " << sink.points[i][Column::kT];
  ASSERT_EQ(sink.second_rows.size(), sink.points.size());  // /model_bias: a row per point
  for (std::size_t i = 0; i < sink.points.size(); ++i)
    EXPECT_EQ(sink.second_rows[i][1], sink.points[i].source == "rig" ? 1.0 : 2.0) << i;
}

class ModelFault : public ::testing::TestWithParam<ModelFaultCase> {};

TEST(ModelFaultBaseline, TheUnfaultedRunIsRecordedAsTheTunnelMeasuredIt) {
  const ModelRun m = RunModelMode(nullptr);
  EXPECT_EQ(m.run.result.termination.kind, core::TerminationKind::kEndTime)
      << m.run.result.termination.reason;
  ExpectEveryPointRecorded(m, false);
  // The faults below are injected within this run's requests, moves and reads.
  const auto s = m.tunnel->stats();
  EXPECT_GT(s.moves, 12);
  EXPECT_GT(s.reads, 12);
  RecordProperty("requests", std::to_string(s.requests));
  RecordProperty("moves", std::to_string(s.moves));
  RecordProperty("reads", std::to_string(s.reads));
  RecordProperty("rig_points_on_trajectory", std::to_string(m.run.result.prediction_hits));
}

TEST_P(ModelFault, StopsAsTheFixedCycleDoesWithEveryPointRecorded) {
  const ModelFaultCase& f = GetParam();
  const ModelRun m = RunModelMode(f.inject);
  const core::Termination& end = m.run.result.termination;
  EXPECT_EQ(end.kind, core::TerminationKind::kAborted);
  EXPECT_FALSE(core::IsNormalTermination(end.kind));  // exit code 1
  EXPECT_THAT(end.reason, HasSubstr(f.reason));
  EXPECT_THAT(end.reason, HasSubstr("the last good point is kept"));
  EXPECT_TRUE(m.run.sink.finished);
  EXPECT_GT(end.t_s, 0.0);  // mid-run, not before the first point
  const double last_event = m.run.sink.RigColumn("event").back();
  EXPECT_TRUE(last_event == static_cast<double>(RigEvent::kFault) ||
              last_event == static_cast<double>(RigEvent::kLimitStop))
      << last_event;
  const std::size_t fault_request = f.fault_request(*m.tunnel);
  const std::vector<std::string> log = m.tunnel->request_log();
  ASSERT_GE(fault_request, 1u);
  ASSERT_LE(fault_request, log.size());
  ExpectEveryPointRecorded(m, f.takes_reply && log[fault_request - 1] == "read");
  testing::ExpectNoMoveAfter(*m.tunnel, fault_request);
  RecordProperty("reason", end.reason);
}

std::size_t LastMove(const VirtualTunnel& t) {
  return testing::LastIndexOf(t.request_log(), "move");
}
std::size_t LastRead(const VirtualTunnel& t) {
  return testing::LastIndexOf(t.request_log(), "read");
}
std::size_t EighthRead(const VirtualTunnel& t) {
  return testing::NthIndexOf(t.request_log(), "read", 8);
}

INSTANTIATE_TEST_SUITE_P(
    Injected, ModelFault,
    ::testing::Values(
        ModelFaultCase{"disconnect", "the rig closed the connection",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.disconnect_at_request = 24;
                       },
                       [](const VirtualTunnel&) -> std::size_t { return 24; }},
        ModelFaultCase{"timeout", "no reply within",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.drop_reply_at_request = 25;
                       },
                       [](const VirtualTunnel&) -> std::size_t { return 25; }, true},
        ModelFaultCase{"malformed_reply", "malformed reply",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.malformed_reply_at_request = 26;
                       },
                       [](const VirtualTunnel&) -> std::size_t { return 26; }, true},
        ModelFaultCase{"store_ground", "store ground",
                       [](VirtualTunnelConfig*, core::RunConfig* c) {
                         // No ejectors, a strong upward force: the store rises into the pylon.
                         c->ejector.mode = core::EjectMode::kNone;
                         c->offsets.normal = 4.0;
                       },
                       LastMove},
        ModelFaultCase{"estop", "emergency stop",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.estop_at_move = 9;
                       },
                       LastMove},
        ModelFaultCase{"balance_overload", "balance static limit: F_N",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.spike_at_read = 8;
                         vt->faults.spike = {12.0, 0, 0, 0, 0, 0};
                       },
                       EighthRead},
        ModelFaultCase{"balance_dynamic", "balance dynamic limit",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.spike_at_read = 8;
                         vt->faults.dynamic_overload = true;
                       },
                       EighthRead},
        ModelFaultCase{"critical_moment", "critical moment",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->setup.balance.static_limit = {100, 100, 100, 100, 100, 100};
                         vt->faults.spike_at_read = 8;
                         vt->faults.spike = {45.0, 0, 0, 0, 0, 0};
                       },
                       EighthRead},
        ModelFaultCase{"out_of_tolerance", "pitch out of tolerance",
                       [](VirtualTunnelConfig* vt, core::RunConfig*) {
                         vt->faults.stall_from_move = 9;
                         vt->faults.stall_axis = 3;
                         vt->faults.stall_offset = 0.5;
                       },
                       LastRead},
        ModelFaultCase{"travel_limit", "vertical travel limit (+14.7 in.)",
                       [](VirtualTunnelConfig*, core::RunConfig* c) {
                         // Flown for 2 s the sample store runs out of
                         // vertical travel (the fixed cycle: below).
                         c->termination.t_final_s = 2.0;
                       },
                       LastRead}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(ModelFaultLimit, StopsWithinADataCycleOfWhereTheFixedCycleStops) {
  // The next rig point would lie beyond the travel limit; the fixed cycle
  // stops at its first data point there. Model mode measures nearer (event-6
  // rows, nothing sent) down to one data cycle, so it ends there too.
  core::Deck deck = testing::LoadSampleDeck();
  deck.config.termination.t_final_s = 2.0;
  const CaptiveRun fixed =
      testing::RunCaptiveInProcess(deck.config, testing::LoadTunnel("vt_finned_store.toml"));
  const ModelRun m =
      RunModelMode([](VirtualTunnelConfig*, core::RunConfig* c) { c->termination.t_final_s = 2.0; });
  const std::string limit = "vertical travel limit (+14.7 in.) at t = ";
  ASSERT_THAT(fixed.result.termination.reason, HasSubstr(limit));
  EXPECT_THAT(m.run.result.termination.reason, HasSubstr(limit));
  EXPECT_NEAR(m.run.result.termination.t_s, fixed.result.termination.t_s, 0.010 + 1e-9);
  std::size_t probes = 0;
  for (double e : m.run.sink.RigColumn("event")) probes += e == static_cast<double>(RigEvent::kLimitStop);
  EXPECT_GE(probes, 1u);
  RecordProperty("fixed_end_t_s", fmt::format("{:.4f}", fixed.result.termination.t_s));
  RecordProperty("model_end_t_s", fmt::format("{:.4f}", m.run.result.termination.t_s));
  RecordProperty("limit_probes", std::to_string(probes));
}

TEST(ModelBeyondGrid, TheRigMeasuresAtTheDataCycleWhileTheModelExtrapolates) {
  // The same model, once taken to be beyond its grid's data between 0.3 and
  // 0.6 s: there every rig point follows the last within one data cycle
  // (10 ms); inside, the intervals are longer.
  const auto intervals = [](const ModelRun& m) {
    std::vector<std::pair<double, double>> out;  // (end time, interval)
    double last = 0.0;
    for (const auto& p : m.run.sink.points) {
      if (p.source != "rig" || p[Column::kT] == 0.0) continue;
      out.emplace_back(p[Column::kT], p[Column::kT] - last);
      last = p[Column::kT];
    }
    return out;
  };
  const ModelRun inside = RunModelMode(nullptr);
  const ModelRun outside = RunModelMode(nullptr, {0.3, 0.6});
  ASSERT_EQ(outside.run.result.termination.kind, core::TerminationKind::kEndTime);
  double longest_inside = 0.0;
  for (const auto& [t, dt] : intervals(inside))
    if (t > 0.3 + 0.01 && t < 0.6) longest_inside = std::max(longest_inside, dt);
  EXPECT_GT(longest_inside, 0.05);  // without the flag the model flies on there
  std::size_t within = 0;
  for (const auto& [t, dt] : intervals(outside)) {
    if (t > 0.3 + 0.01 + 1e-9 && t < 0.6) {
      EXPECT_LE(dt, 0.010 + 1e-9) << "a rig point at t = " << t;
      ++within;
    }
  }
  EXPECT_GE(within, 25u);
  RecordProperty("rig_points_inside", std::to_string(inside.run.result.rig_points));
  RecordProperty("rig_points_outside_0.3_0.6", std::to_string(outside.run.result.rig_points));
  RecordProperty("longest_interval_in_window_inside_s", fmt::format("{:.3f}", longest_inside));
}

}  // namespace
}  // namespace storesep::rig
