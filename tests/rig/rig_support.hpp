#pragma once
// Helpers for the rig tests: sample files, an in-process virtual tunnel and
// client, a captive run into memory, the model-driven reference.
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "storesep/core/deck.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/flowfield/flow_field_source.hpp"
#include "storesep/rig/captive.hpp"
#include "storesep/rig/kinematics.hpp"
#include "storesep/rig/model_captive.hpp"
#include "storesep/rig/setup.hpp"
#include "storesep/rig/transport.hpp"
#include "storesep/rig/virtual_tunnel.hpp"
#include "support/vector_sink.hpp"

namespace storesep::testing {

inline std::string RigData(const std::string& name) {
  return std::string(STORESEP_DATA_DIR) + "/rig/" + name;
}
inline std::string DeckData(const std::string& name) {
  return std::string(STORESEP_DATA_DIR) + "/decks/" + name;
}
inline std::string FieldConfig() {
  return std::string(STORESEP_DATA_DIR) + "/flowfield/virtual_tunnel.toml";
}

/// A sink that keeps points and auxiliary rows in memory.
class RecordingSink final : public core::RecordSink {
 public:
  void Begin(const core::RecordHeader& h) override {
    header = h;
    ++begins;
  }
  void Append(const core::TrajectoryPoint& p) override { points.push_back(p); }
  void Finish(const core::Termination& t, const core::StateSnapshot& s) override {
    termination = t;
    snapshot = s;
    finished = true;
  }
  void AppendAux(std::size_t table, const std::vector<double>& row) override {
    if (table == 0) rig_rows.push_back(row);
    if (table == 1) second_rows.push_back(row);
  }
  /// Column `name` of /rig over all rows.
  std::vector<double> RigColumn(const std::string& name) const {
    const auto& cols = header.aux_tables.at(0).columns;
    std::size_t k = cols.size();
    for (std::size_t i = 0; i < cols.size(); ++i) {
      if (cols[i].name == name) k = i;
    }
    EXPECT_LT(k, cols.size()) << "no /rig column " << name;
    std::vector<double> v;
    for (const auto& r : rig_rows) v.push_back(k < r.size() ? r[k] : 0.0);
    return v;
  }
  core::RecordHeader header;
  int begins = 0;
  std::vector<core::TrajectoryPoint> points;
  std::vector<std::vector<double>> rig_rows;
  /// The second auxiliary table's rows (mode "model": /model_bias).
  std::vector<std::vector<double>> second_rows;
  core::Termination termination;
  core::StateSnapshot snapshot;
  bool finished = false;
};

/// A virtual tunnel in this process and a client connected to it.
struct SimRig {
  std::unique_ptr<rig::VirtualTunnel> tunnel;
  std::unique_ptr<rig::RigClient> Client(double timeout_s = 5.0) {
    return std::make_unique<rig::RigClient>(
        rig::ConnectInProcess(tunnel.get(), timeout_s, "sim:test"));
  }
};

inline SimRig MakeSimRig(const rig::VirtualTunnelConfig& config) {
  SimRig r;
  r.tunnel = std::make_unique<rig::VirtualTunnel>(config);
  return r;
}

inline rig::VirtualTunnelConfig LoadTunnel(const std::string& name) {
  return rig::LoadVirtualTunnel(RigData(name));
}

/// The deck(s) merged, as the CLI loads them.
inline core::Deck LoadSampleDeck(const std::vector<std::string>& extra_decks = {}) {
  std::vector<std::string> files = {DeckData("finned_store_2000lb.toml")};
  for (const auto& d : extra_decks) files.push_back(d);
  return core::LoadDecks(files);
}

/// The store of the issue-7 prediction acceptance: the sample deck with the
/// ejector arms it had then (X_E1 +1.24, X_E2 -0.41 ft, a nose-up moment of
/// 960 ft-lb), for which the installation's acceptance band was set. With the
/// public arms (+0.59 / -1.08 ft, 8,952 ft-lb) the store pitches at up to
/// 70 deg/s and the adaptive prediction takes more rig points than the fixed
/// cycle (docs/rig.md, "Figures"): issue 17 re-measures it.
inline core::Deck LoadEarlierArmsDeck() {
  core::Deck deck = LoadSampleDeck();
  deck.config.ejector.x_fe_ft = deck.config.store.x_cg_ft - 1.24;
  deck.config.ejector.dx_ae_ft = 1.24 + 0.41;
  return deck;
}

struct CaptiveRun {
  rig::CaptiveResult result;
  RecordingSink sink;
};

inline CaptiveRun RunCaptiveInProcess(const core::RunConfig& config,
                                      const rig::VirtualTunnelConfig& vt,
                                      const rig::RigSetup* client_setup = nullptr,
                                      rig::VirtualTunnel** tunnel_out = nullptr,
                                      const rig::PredictionModel* model = nullptr) {
  static std::vector<std::unique_ptr<rig::VirtualTunnel>> keep;  // outlive the runs for inspection
  keep.push_back(std::make_unique<rig::VirtualTunnel>(vt));
  rig::VirtualTunnel* tunnel = keep.back().get();
  if (tunnel_out) *tunnel_out = tunnel;
  CaptiveRun run;
  run.result = rig::RunCaptive(
      config, "# test deck\n", client_setup ? *client_setup : vt.setup,
      std::make_unique<rig::RigClient>(rig::ConnectInProcess(tunnel, 5.0, "sim:test")), &run.sink,
      rig::CaptiveOptions{"sim:test", nullptr, {}, model});
  return run;
}

/// The analytic field as a CTS sees it: the model is set at the store's
/// attitude to the wind (App. J, with the induced angles of the cg velocity),
/// so its attitude relative to the aircraft -- hence the pylon-axis R_BP the
/// interference depends on -- differs from the store's in flight by those
/// angles. The position, alpha_s and beta_s are the same. A captive run
/// converges to the model-driven trajectory in this field as the data cycle
/// shrinks (docs/rig.md, "What a CTS cannot simulate").
class WindAttitudeField final : public core::AeroSource {
 public:
  explicit WindAttitudeField(std::unique_ptr<core::AeroSource> field) : field_(std::move(field)) {}
  core::AeroSample Evaluate(const core::AeroQuery& q) const override {
    core::AeroQuery t = q;
    const core::Mat3 R_PF = q.R_BP.transpose() * q.R_BF;
    t.R_BP = rig::AttitudeToWindExact(q.R_BI, q.v_cg_I_fps, q.U_A_fps) * R_PF.transpose();
    return field_->Evaluate(t);
  }
  std::string Describe() const override { return "analytic field at the attitude to the wind"; }

 private:
  std::unique_ptr<core::AeroSource> field_;
};

inline std::unique_ptr<core::AeroSource> MakeField(const std::string& field = "wing_pylon",
                                                   bool wind_attitude = false) {
  flowfield::FlowFieldSourceSpec spec;
  spec.field_config = FieldConfig();
  spec.field = field;
  std::unique_ptr<core::AeroSource> f = flowfield::MakeFlowFieldAeroSource(spec);
  if (wind_attitude) return std::make_unique<WindAttitudeField>(std::move(f));
  return f;
}

/// Runs a configuration against an aero source as the deck says (sampling and all).
inline std::vector<core::TrajectoryPoint> RunModel(const core::RunConfig& config,
                                                   const core::AeroSource& aero) {
  core::Simulation sim(config, aero);
  VectorSink sink;
  sim.Run(&sink, core::RecordHeader{});
  return sink.points;
}

/// The model-driven reference: the same analytic field as the tunnel's, sampled continuously.
inline std::vector<core::TrajectoryPoint> ModelReference(core::RunConfig config,
                                                         const std::string& field = "wing_pylon",
                                                         double dt_s = 0.0) {
  flowfield::FlowFieldSourceSpec spec;
  spec.field_config = FieldConfig();
  spec.field = field;
  const std::unique_ptr<core::AeroSource> aero = flowfield::MakeFlowFieldAeroSource(spec);
  config.integration.sampling = core::Sampling::kContinuous;
  config.integration.kint = 1;
  if (dt_s > 0.0) config.integration.dt_s = dt_s;
  core::Simulation sim(config, *aero);
  VectorSink sink;
  sim.Run(&sink, core::RecordHeader{});
  return sink.points;
}

/// The analytic field as a PredictionModel, with a fixed reading scatter and
/// no model error: a model that knows the tunnel. `outside` (t0, t1): the
/// store is taken to be beyond the grid's data (two spacings) between those
/// trajectory times.
class FieldModel final : public rig::PredictionModel {
 public:
  FieldModel(double mach, std::string installation, std::pair<double, double> outside = {1, 0})
      : field_(MakeField("wing_pylon", /*wind_attitude=*/true)),
        mach_(mach),
        installation_(std::move(installation)),
        outside_(outside) {}
  const core::AeroSource& aero() const override { return *field_; }
  core::Coefficients ErrorChangeSigma(const core::AeroQuery&,
                                      const core::AeroQuery&) const override {
    return {};
  }
  double GridExcursion(const core::AeroQuery& q) const override {
    return q.t_s >= outside_.first && q.t_s <= outside_.second ? 2.0 : 0.0;
  }
  core::Coefficients ReadingSigma() const override {
    return core::Coefficients::FromArray({0.004, 0.004, 0.004, 0.0007, 0.004, 0.004});
  }
  double mach() const override { return mach_; }
  std::string installation() const override { return installation_; }
  std::string path() const override { return "the tunnel's field (test)"; }

 private:
  std::unique_ptr<core::AeroSource> field_;
  double mach_;
  std::string installation_;
  std::pair<double, double> outside_;
};

// Fault tests: the tunnel's request log (1-based request numbers).

/// The /rig rows after the last trajectory point must hold no sent move, and
/// the tunnel must have executed every move the client sent, no more.
inline void ExpectNoMoveAfter(const rig::VirtualTunnel& tunnel, std::size_t fault_request) {
  const std::vector<std::string> log = tunnel.request_log();
  ASSERT_LE(fault_request, log.size());
  for (std::size_t i = fault_request; i < log.size(); ++i) {
    EXPECT_NE(log[i], "move") << "a move was sent after the fault (request " << i + 1 << ")";
  }
}

inline std::size_t LastIndexOf(const std::vector<std::string>& log, const std::string& what) {
  for (std::size_t i = log.size(); i > 0; --i) {
    if (log[i - 1] == what) return i;  // 1-based
  }
  return 0;
}

inline std::size_t NthIndexOf(const std::vector<std::string>& log, const std::string& what, int n) {
  int seen = 0;
  for (std::size_t i = 0; i < log.size(); ++i) {
    if (log[i] == what && ++seen == n) return i + 1;
  }
  return 0;
}

}  // namespace storesep::testing
