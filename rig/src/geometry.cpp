#include "storesep/rig/geometry.hpp"

#include <algorithm>
#include <cmath>

#include "storesep/core/frames.hpp"

namespace storesep::rig {

namespace {

double PointBoxDistance(const Vec3& p, const Box& box) {
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const double d = std::max({box.min_in[i] - p[k], 0.0, p[k] - box.max_in[i]});
    s += d * d;
  }
  return std::sqrt(s);
}

}  // namespace

double CapsuleBoxDistance(const Capsule& c, const Box& box, const Mat3& R, const Vec3& o) {
  const Vec3 a = R * (c.a - o), b = R * (c.b - o);
  auto f = [&](double t) { return PointBoxDistance(a + t * (b - a), box); };
  // Golden-section search of the convex distance on [0, 1].
  constexpr double kPhi = 0.6180339887498949;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kPhi * (hi - lo), x2 = lo + kPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < 60 && hi - lo > 1e-12; ++it) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kPhi * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kPhi * (hi - lo);
      f2 = f(x2);
    }
  }
  const double d = std::min({f(0.0), f(1.0), f1, f2});
  return d - c.radius;
}

InstallationGeometry::InstallationGeometry(const RigSetup& setup, const ModelPose& carriage)
    : boxes_(setup.tunnel.aircraft),
      carriage_cg_(carriage.p_cg_R_in),
      half_width_(setup.tunnel.wall_half_width_in),
      half_height_(setup.tunnel.wall_half_height_in),
      sting_radius_(setup.sting.radius_in) {
  const core::PitchYawRoll a = core::PitchYawRollFromMatrix(carriage.R_BR);
  R_PR_ = core::Tme(a.nu, a.eta, 0.0, core::Sequence::kPitchYawRoll);
  const double to_model = 12.0 * setup.model.scale * setup.model.scale_change;
  store_radius_ = 0.5 * setup.store.diameter_ft * to_model;
}

Clearance InstallationGeometry::Evaluate(const InstallationPoints& pts) const {
  Clearance c;
  const Capsule store{pts.nose, pts.base, store_radius_};
  const Capsule sting1{pts.roll_face, pts.knuckle, sting_radius_};
  const Capsule sting2{pts.knuckle, pts.base, sting_radius_};
  for (const Box& box : boxes_) {
    const double ds = CapsuleBoxDistance(store, box, R_PR_, carriage_cg_);
    if (ds < c.store_aircraft_in) {
      c.store_aircraft_in = ds;
      c.store_nearest = box.name;
    }
    const double dt = std::min(CapsuleBoxDistance(sting1, box, R_PR_, carriage_cg_),
                               CapsuleBoxDistance(sting2, box, R_PR_, carriage_cg_));
    if (dt < c.sting_aircraft_in) {
      c.sting_aircraft_in = dt;
      c.sting_nearest = box.name;
    }
  }
  // Walls: planes y = +-W (right, left), z = +-H (bottom, top). A segment's
  // farthest excursion is at an end point.
  auto wall = [&](const Capsule& cap) {
    const double y = std::max(std::abs(cap.a.y()), std::abs(cap.b.y()));
    const double z = std::max(std::abs(cap.a.z()), std::abs(cap.b.z()));
    return std::min(half_width_ - y, half_height_ - z) - cap.radius;
  };
  c.store_wall_in = wall(store);
  c.sting_wall_in = std::min(wall(sting1), wall(sting2));
  const double dy = half_width_ - std::abs(pts.nose.y());
  const double dz = half_height_ - std::abs(pts.nose.z());
  if (dy < dz) {
    c.nose_wall_in = dy;
    c.nose_wall_name = pts.nose.y() >= 0.0 ? "right" : "left";
  } else {
    c.nose_wall_in = dz;
    c.nose_wall_name = pts.nose.z() >= 0.0 ? "bottom" : "top";
  }
  return c;
}

}  // namespace storesep::rig
