// Clearance geometry: capsule-to-box distance against brute force.
#include "storesep/rig/geometry.hpp"

#include <gtest/gtest.h>

#include <random>

#include "rig/fixtures.hpp"

namespace storesep::rig {
namespace {

double BruteDistance(const Capsule& c, const Box& b) {
  double best = 1e300;
  for (int i = 0; i <= 20000; ++i) {
    const Vec3 p = c.a + (c.b - c.a) * (i / 20000.0);
    double s = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::max({b.min_in[static_cast<std::size_t>(k)] - p[k], 0.0,
                                 p[k] - b.max_in[static_cast<std::size_t>(k)]});
      s += d * d;
    }
    best = std::min(best, std::sqrt(s));
  }
  return best - c.radius;
}

TEST(Geometry, CapsuleBoxDistanceMatchesBruteForce) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-5.0, 5.0);
  const Box box{"b", {-1.0, -0.5, -0.2}, {2.0, 0.5, 0.3}};
  for (int i = 0; i < 200; ++i) {
    const Capsule c{Vec3(u(rng), u(rng), u(rng)), Vec3(u(rng), u(rng), u(rng)), 0.1};
    const double d = CapsuleBoxDistance(c, box, Mat3::Identity(), Vec3::Zero());
    // The brute force samples 20000 points: its error is at most half the
    // sample spacing (|b - a| / 40000 < 5e-4 for these segments).
    EXPECT_NEAR(d, BruteDistance(c, box), 5e-4);
  }
  // A segment through the box: distance -radius.
  EXPECT_DOUBLE_EQ(
      CapsuleBoxDistance({Vec3(-3, 0, 0), Vec3(3, 0, 0), 0.2}, box, Mat3::Identity(), Vec3::Zero()),
      -0.2);
}

TEST(Geometry, InstallationClearancesAtCarriage) {
  RigSetup s = testing::SampleSetup();
  s.tunnel.aircraft.push_back({"pylon", {-2.0, -0.15, -0.60}, {1.5, 0.15, -0.53}});
  const CtsKinematics kin(s);
  const ModelPose carriage = kin.Forward(ToPose(s.touch.rig), {});
  const InstallationGeometry g(s, carriage);
  const Clearance c = g.Evaluate(kin.Points(ToPose(s.touch.rig), {}));
  // Store radius 0.5001 in. (1.667 ft x 12 x 0.05 / 2): its top is 0.0299 in.
  // below the pylon's lower face at z = -0.53 in. (Z is down).
  EXPECT_NEAR(c.store_aircraft_in, 0.53 - 0.5 * 1.667 * 12.0 * 0.05, 1e-12);
  EXPECT_EQ(c.store_nearest, "pylon");
  // The nose is at z = -6 in., y = 2 in.: 18 in. from the top wall.
  EXPECT_NEAR(c.nose_wall_in, 18.0, 1e-9);
  EXPECT_EQ(c.nose_wall_name, "top");
}

}  // namespace
}  // namespace storesep::rig
