#pragma once
// Value types shared by the rig library: the six CTS drive coordinates and a
// set of six balance loads. Degrees and inches here because these cross the
// protocol and the record (DESIGN.md section 2); radians inside the kinematics.
#include <array>
#include <cmath>
#include <string_view>

namespace storesep::rig {

/// The six CTS drives (Vol. II Section 2.2.2, App. K): the pitch-centre
/// position relative to its midpoint of travel in rig axes R (X_R upstream,
/// Y_R to the right and Z_R down as seen by the pilot of the aircraft model,
/// docs/rig.md), in., and the rig pitch nu_R, yaw eta_R and roll omega_R
/// (pitch, then yaw, then roll, App. M TME seq 1), deg.
struct RigCoordinates {
  double x_in = 0.0;
  double y_in = 0.0;
  double z_in = 0.0;
  double pitch_deg = 0.0;
  double yaw_deg = 0.0;
  double roll_deg = 0.0;

  static constexpr int kSize = 6;
  std::array<double, kSize> ToArray() const {
    return {x_in, y_in, z_in, pitch_deg, yaw_deg, roll_deg};
  }
  static RigCoordinates FromArray(const std::array<double, kSize>& a) {
    return {a[0], a[1], a[2], a[3], a[4], a[5]};
  }
  bool AllFinite() const {
    for (double v : ToArray()) {
      if (!std::isfinite(v)) return false;
    }
    return true;
  }
};

/// Drive (axis) index into RigCoordinates::ToArray.
enum class Axis : int { kAxial = 0, kHorizontal, kVertical, kPitch, kYaw, kRoll };
inline constexpr std::array<std::string_view, RigCoordinates::kSize> kAxisNames = {
    "axial", "horizontal", "vertical", "pitch", "yaw", "roll"};
/// Protocol names of the drives (the keys of a move request, without unit).
inline constexpr std::array<std::string_view, RigCoordinates::kSize> kAxisKeys = {
    "x_in", "y_in", "z_in", "pitch_deg", "yaw_deg", "roll_deg"};
inline constexpr std::array<std::string_view, RigCoordinates::kSize> kAxisUnits = {
    "in.", "in.", "in.", "deg", "deg", "deg"};

/// Six balance loads in balance (store body) axes with the Vol. II signs:
/// F_N along -Z_B, F_Y along +Y_B, F_A along -X_B (lb); M_l, M_m, M_n about
/// +X_B, +Y_B, +Z_B (in.-lb). Gross loads are what the balance reads (they
/// include the model weight), about the balance electrical centre.
struct Loads6 {
  double FN_lb = 0.0;
  double FY_lb = 0.0;
  double FA_lb = 0.0;
  double Ml_inlb = 0.0;
  double Mm_inlb = 0.0;
  double Mn_inlb = 0.0;

  static constexpr int kSize = 6;
  std::array<double, kSize> ToArray() const {
    return {FN_lb, FY_lb, FA_lb, Ml_inlb, Mm_inlb, Mn_inlb};
  }
  static Loads6 FromArray(const std::array<double, kSize>& a) {
    return {a[0], a[1], a[2], a[3], a[4], a[5]};
  }
  bool AllFinite() const {
    for (double v : ToArray()) {
      if (!std::isfinite(v)) return false;
    }
    return true;
  }
  friend Loads6 operator+(const Loads6& a, const Loads6& b) {
    return {a.FN_lb + b.FN_lb,     a.FY_lb + b.FY_lb,     a.FA_lb + b.FA_lb,
            a.Ml_inlb + b.Ml_inlb, a.Mm_inlb + b.Mm_inlb, a.Mn_inlb + b.Mn_inlb};
  }
  friend Loads6 operator-(const Loads6& a, const Loads6& b) {
    return {a.FN_lb - b.FN_lb,     a.FY_lb - b.FY_lb,     a.FA_lb - b.FA_lb,
            a.Ml_inlb - b.Ml_inlb, a.Mm_inlb - b.Mm_inlb, a.Mn_inlb - b.Mn_inlb};
  }
};
inline constexpr std::array<std::string_view, Loads6::kSize> kLoadKeys = {
    "FN_lb", "FY_lb", "FA_lb", "Ml_inlb", "Mm_inlb", "Mn_inlb"};

}  // namespace storesep::rig
