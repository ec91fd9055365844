// The virtual tunnel: drives, positioning, deflections, loads, contact, faults.
#include "storesep/rig/virtual_tunnel.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "rig/rig_support.hpp"
#include "storesep/core/units.hpp"

namespace storesep::rig {
namespace {

using protocol::ErrorCode;
using protocol::RigError;
using ::testing::HasSubstr;

RigCoordinates Touch(const VirtualTunnelConfig& vt) { return vt.setup.touch.rig; }

TEST(VirtualTunnel, DriveTimesFollowSection2_2) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.setup.limits = TravelLimits{};  // the 4T table: design travel +-18 in. axial
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  RigCoordinates start = Touch(vt);
  start.z_in += 2.0;  // where the tunnel rests
  RigCoordinates to = start;
  to.x_in += 10.0;
  // Axial: full speed 1.7 in./s down to the proportional band (4 % of 36 in.),
  // then exponential to the threshold (0.05 %): spin-up + (D - b)/v + (b/v) ln(b/th).
  const double b = 0.04 * 36.0, th = 0.0005 * 36.0, v = 1.7;
  const double expected = 0.1 + (10.0 - b) / v + (b / v) * std::log(b / th) + vt.drives.settle_s;
  EXPECT_NEAR(client->Move(to), expected, 1e-12);
  // Vertical: 1.1 in./s down, 2.2 in./s up.
  RigCoordinates down = to;
  down.z_in += 5.0;
  const double t_down = client->Move(down);
  const double t_up = client->Move(to);
  const double bz = 0.04 * 30.0, tz = 0.0005 * 30.0;
  EXPECT_NEAR(t_down, 0.1 + (5.0 - bz) / 1.1 + (bz / 1.1) * std::log(bz / tz) + vt.drives.settle_s,
              1e-12);
  EXPECT_NEAR(t_up, 0.1 + (5.0 - bz) / 2.2 + (bz / 2.2) * std::log(bz / tz) + vt.drives.settle_s,
              1e-12);
  EXPECT_NEAR(client->Read().elapsed_s, vt.drives.dwell_s, 0.0);
}

TEST(VirtualTunnel, PositioningErrorStaysWithinSection2_2_3) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  double worst_set = 0.0, worst_true = 0.0;
  for (int i = 0; i < 50; ++i) {
    RigCoordinates c = Touch(vt);
    c.z_in += 3.0 + u(rng);
    c.x_in += 2.0 * u(rng);
    c.pitch_deg = 5.0 * u(rng);
    c.roll_deg = 30.0 * u(rng);
    client->Move(c);
    const protocol::Reading r = client->Read();
    const auto a = c.ToArray(), s = r.position.ToArray();
    for (int k = 0; k < 6; ++k) {
      const double fs = 2.0 * vt.setup.limits.design[static_cast<std::size_t>(k)];
      // As read: within the controller threshold, 0.05 % of full-scale travel.
      worst_set =
          std::max(worst_set,
                   std::abs(s[static_cast<std::size_t>(k)] - a[static_cast<std::size_t>(k)]) / fs);
    }
    // True position: within the 0.2 % overall positioning error of the report.
    const ModelPose truth = rig.tunnel->actual_pose();
    const ModelPose nominal = rig.tunnel->kinematics().Forward(ToPose(r.position), {});
    worst_true = std::max(worst_true, (truth.p_cg_R_in - nominal.p_cg_R_in).norm());
  }
  EXPECT_LE(worst_set, 0.0005);
  EXPECT_GT(worst_set, 0.0001);  // the error model is on
  // 0.2 % of 36 in. is 0.072 in.; the attitude part (0.2 % of 90 deg at ~21 in.)
  // and the deflections (under 0.02 in. here) add to the cg's displacement.
  EXPECT_LE(worst_true, 1.2);
}

TEST(VirtualTunnel, ReadingsReduceToTheFieldAtTheActualPose) {
  // Loads from the analytic field at the model's true pose, plus weight,
  // read through the balance: the client's reduction must give the field's
  // coefficients back (no scatter; deflections in equilibrium).
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  vt.scatter_sigma = {};
  vt.drives.positioning_error = false;
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  RigCoordinates c = Touch(vt);
  c.z_in += 2.0;
  c.pitch_deg = 3.0;
  client->Move(c);
  const protocol::Reading r = client->Read();
  const ModelPose truth = rig.tunnel->actual_pose();
  const Deflections d = StingDeflections(r.balance, vt.setup.sting.deflection);
  const ModelPose estimate = rig.tunnel->kinematics().Forward(ToPose(r.position), d);
  // The client's deflection estimate from the reading is the truth (same constants).
  EXPECT_LT((estimate.p_cg_R_in - truth.p_cg_R_in).norm(), 1e-12);
  EXPECT_LT(RotationAngle(estimate.R_BR, truth.R_BR), 1e-12);
  const BalanceReduction red(vt.setup);
  const core::Coefficients got = red.Coefficients(r.balance, estimate.R_BR, vt.conditions.q_psf);
  flowfield::FlowFieldSourceSpec spec;
  spec.field_config = testing::FieldConfig();
  const auto field = flowfield::MakeFlowFieldAeroSource(spec);
  const core::Coefficients want = field->Evaluate(rig.tunnel->QueryAt(truth)).coefficients;
  const auto g = got.ToArray(), w = want.ToArray();
  for (std::size_t k = 0; k < 6; ++k) EXPECT_NEAR(g[k], w[k], 1e-12) << k;
  // The deflection is real: 0.05 deg/lb on ~1 lb of normal force.
  EXPECT_GT(std::abs(d.pitch), core::DegToRad(0.01));
}

TEST(VirtualTunnel, RefusesMovesBeyondTheTravelLimits) {
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_finned_store.toml");
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  RigCoordinates c = Touch(vt);
  c.pitch_deg = 43.5;
  try {
    client->Move(c);
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kLimit);
    EXPECT_EQ(e.axis(), Axis::kPitch);
    EXPECT_THAT(
        e.what(),
        HasSubstr("pitch +43.500 deg is beyond the normal operational travel limit +43.000 deg"));
  }
  EXPECT_EQ(rig.tunnel->stats().refused_moves, 1);
  EXPECT_EQ(rig.tunnel->stats().moves, 0);
}

TEST(VirtualTunnel, StoreGroundStopsTheRigAndLatches) {
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  RigCoordinates c = Touch(vt);
  c.z_in -= 0.3;  // 0.3 in. up: into the pylon (0.03 in. above the store)
  try {
    client->Move(c);
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kGround);
    EXPECT_THAT(e.what(), HasSubstr("the store touched the pylon"));
  }
  EXPECT_TRUE(client->Read().flags.ground);
  c.z_in += 2.0;
  EXPECT_THROW(client->Move(c), RigError);  // latched: the rig does not move
  EXPECT_EQ(rig.tunnel->stats().refused_moves, 1);
}

TEST(VirtualTunnel, EstopDuringAMove) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.faults.estop_at_move = 2;
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  client->Hello();
  RigCoordinates c = Touch(vt);
  c.z_in += 3.0;
  client->Move(c);
  c.z_in += 3.0;
  try {
    client->Move(c);
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kEstop);
  }
  const protocol::Reading r = client->Read();
  EXPECT_TRUE(r.flags.estop);
  EXPECT_GT(r.position.z_in, Touch(vt).z_in + 3.0);  // stopped part way
  EXPECT_LT(r.position.z_in, c.z_in);
}

/// Where a move from 3 in. below the touch point, 8 in. aft and 3 deg of
/// pitch, stopped by an e-stop half way through, leaves the rig: the
/// fraction of each drive's way done (axial, pitch), and the move's time
/// without the stop.
struct HalfWay {
  double axial = 0.0, pitch = 0.0, move_s = 0.0;
};
HalfWay MoveStoppedHalfWay(bool straight) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  auto timed = testing::MakeSimRig(vt);
  vt.faults.estop_at_move = 2;
  auto stopped = testing::MakeSimRig(vt);
  RigCoordinates from = Touch(vt), to = Touch(vt);
  from.z_in += 3.0;
  to = from;
  to.x_in -= 8.0;
  to.pitch_deg += 3.0;
  HalfWay h;
  auto a = timed.Client();
  a->Hello();
  a->Move(from);
  h.move_s = a->Move(to, straight);
  auto b = stopped.Client();
  EXPECT_TRUE(b->Hello().size() > 0 && b->straight_moves());
  b->Move(from);
  EXPECT_THROW(b->Move(to, straight), RigError);
  const protocol::Reading r = b->Read();
  h.axial = (r.position.x_in - from.x_in) / (to.x_in - from.x_in);
  h.pitch = (r.position.pitch_deg - from.pitch_deg) / (to.pitch_deg - from.pitch_deg);
  return h;
}

TEST(VirtualTunnel, StraightMovesKeepAllDrivesOnTheLineInTheSlowestDrivesTime) {
  const HalfWay straight = MoveStoppedHalfWay(true), independent = MoveStoppedHalfWay(false);
  // Independent drives leave the line: axial (8 in., past its 1.44-in.
  // proportional band, at 1.7 in./s) and pitch (3 deg, inside its 3.6-deg
  // band: an exponential approach, time constant 1.8 s) are at different
  // fractions of their way (0.08 apart measured; any clear gap shows it);
  // straight: both at one fraction.
  EXPECT_GT(std::abs(independent.pitch - independent.axial), 0.05);
  constexpr double kRoundoff = 1e-12;
  EXPECT_NEAR(straight.axial, straight.pitch, kRoundoff);
  EXPECT_GT(straight.axial, 0.0);
  EXPECT_LT(straight.axial, 1.0);
  // The time charged is the slowest drive's plus one settle either way.
  EXPECT_NEAR(straight.move_s, independent.move_s, kRoundoff);
}

TEST(VirtualTunnel, ConditionsHelloAndAlpha) {
  const VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  auto rig = testing::MakeSimRig(vt);
  auto client = rig.Client();
  EXPECT_EQ(client->Hello(), "virtual 4T");
  const protocol::Conditions c = client->GetConditions();
  EXPECT_EQ(c.mach, 0.95);
  EXPECT_EQ(c.q_psf, 500.0);
  EXPECT_NO_THROW(client->SetAlpha(0.0));
  try {
    client->SetAlpha(4.0);
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kBadRequest);
    EXPECT_THAT(e.what(), HasSubstr("installed at alpha = 0.00 deg"));
  }
  const Reply r = rig.tunnel->Handle(R"({"cmd":"hello","protocol":2})");
  EXPECT_THAT(*r.line, HasSubstr("protocol 2 is not spoken here"));
}

}  // namespace
}  // namespace storesep::rig
