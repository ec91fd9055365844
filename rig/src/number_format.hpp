#pragma once
// Numbers in the rig's messages: fixed decimals at a rig's magnitudes, and
// short for a value no rig reaches (a diverging trajectory's 1e300 printed
// 300 digits; issue 18).
#include <fmt/format.h>

#include <cmath>
#include <string>

namespace storesep::rig::internal {

inline std::string Signed(double v, int decimals) {
  return std::abs(v) < 1e9 ? fmt::format("{:+.{}f}", v, decimals) : fmt::format("{:+.6g}", v);
}

inline std::string Unsigned(double v, int decimals) {
  return std::abs(v) < 1e9 ? fmt::format("{:.{}f}", v, decimals) : fmt::format("{:.6g}", v);
}

}  // namespace storesep::rig::internal
