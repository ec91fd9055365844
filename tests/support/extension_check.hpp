#pragma once
// Checks of extended records against a reference trajectory, shared by the
// extension's end-to-end tests (tests/e2e/extension_cli_test.cpp,
// model_form_band_test.cpp): errors at 1 s, the band's coverage.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "storesep/core/record.hpp"

namespace storesep::testing {

using core::TrajectoryRecord;

inline std::string Data(const std::string& rel) { return std::string(STORESEP_DATA_DIR) + "/" + rel; }

inline std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void Replace(std::string* text, const std::string& from, const std::string& to) {
  const std::size_t at = text->find(from);
  ASSERT_NE(at, std::string::npos) << from;
  text->replace(at, from.size(), to);
}

/// Value of `column` at time t (linear between points).
inline double At(const TrajectoryRecord& r, const std::string& column, double t) {
  const auto& ts = r.column("t_s");
  const auto& y = r.column(column);
  const auto it = std::lower_bound(ts.begin(), ts.end(), t - 1e-12);
  if (it == ts.end()) return y.back();
  const std::size_t j = static_cast<std::size_t>(it - ts.begin());
  if (j == 0 || std::abs(ts[j] - t) < 1e-12) return y[j];
  const double f = (t - ts[j - 1]) / (ts[j] - ts[j - 1]);
  return y[j - 1] + f * (y[j] - y[j - 1]);
}

struct Errors {
  double position_ft = 0.0;  ///< |r - r_ref| at t = 1 s
  double attitude_deg = 0.0; ///< peak |d psi|, |d theta|, |d phi| over the extended part
};

inline Errors Against(const TrajectoryRecord& ext, const TrajectoryRecord& ref, double t_handoff) {
  Errors e;
  const double t_end = ext.column("t_s").back();
  EXPECT_NEAR(t_end, 1.0, 1e-9);
  double d2 = 0.0;
  for (const char* c : {"x_ft", "y_ft", "z_ft"}) {
    const double d = At(ext, c, t_end) - At(ref, c, t_end);
    d2 += d * d;
  }
  e.position_ft = std::sqrt(d2);
  const auto& t = ext.column("t_s");
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < t_handoff) continue;
    for (const char* c : {"psi_deg", "theta_deg", "phi_deg"}) {
      e.attitude_deg = std::max(e.attitude_deg, std::abs(ext.column(c)[i] - At(ref, c, t[i])));
    }
  }
  return e;
}

/// Per band quantity (x, y, z, psi, theta, phi): the fraction of the band's
/// times at which `ref` lies inside the 95 % band, and the largest distance
/// of `ref` from the band's median in units of the band's half-width on that
/// side (1: on the band's edge).
struct Coverage {
  std::array<double, 6> inside{};
  std::array<double, 6> distance{};
  double Worst() const { return *std::min_element(inside.begin(), inside.end()); }
};

inline Coverage BandCoverage(const TrajectoryRecord& ext, const TrajectoryRecord& ref) {
  const storesep::core::AuxTable& band = ext.aux.at("band");
  Coverage c;
  const std::array<std::string, 6> quantities = {"x_ft",    "y_ft",      "z_ft",
                                                 "psi_deg", "theta_deg", "phi_deg"};
  for (std::size_t q = 0; q < quantities.size(); ++q) {
    const std::string& name = quantities[q];
    const std::string stem = name.substr(0, name.rfind('_')), unit = name.substr(name.rfind('_') + 1);
    const auto& lo = band.column(stem + "_p025_" + unit);
    const auto& mid = band.column(stem + "_p50_" + unit);
    const auto& hi = band.column(stem + "_p975_" + unit);
    int inside = 0;
    for (std::size_t k = 0; k < band.rows; ++k) {
      const double v = At(ref, name, band.column("t_s")[k]);
      inside += (v >= lo[k] && v <= hi[k]) ? 1 : 0;
      const double half = v >= mid[k] ? hi[k] - mid[k] : mid[k] - lo[k];
      if (half > 0.0) c.distance[q] = std::max(c.distance[q], std::abs(v - mid[k]) / half);
    }
    c.inside[q] = static_cast<double>(inside) / static_cast<double>(band.rows);
  }
  return c;
}

/// A deck whose aero source is the analytic field `field` of `config` (the
/// virtual tunnel's truth).
inline std::string TruthDeck(const std::string& config, const std::string& field) {
  return "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\nmodel = \"analytic\"\n"
         "field_config = \"" + config + "\"\nfield = \"" + field + "\"\n";
}

/// `setup` (a rig setup file's text) with a positive vertical travel limit
/// at the highest vertical command of the trajectory's points (t > 0:
/// before release the rig visits the station-keeping and initial
/// positions) up to `t_cut` in the uncut run's `/rig` table: the captive
/// run is cut there.
inline std::string CutByVerticalTravel(std::string setup, const core::AuxTable& rig,
                                       double t_cut) {
  double z_cut = -1e300;
  for (std::size_t k = 0; k < rig.rows; ++k) {
    const double t = rig.column("t_s")[k];
    if (t > 0.0 && t <= t_cut) z_cut = std::max(z_cut, rig.column("cmd_z_in")[k]);
  }
  Replace(&setup, "preset = \"4T\"",
          "preset = \"4T\"\npositive = [16.9, 14.8, " + std::to_string(z_cut + 0.01) +
              ", 43.0, 44.5, 359.0]");
  return setup;
}

}  // namespace storesep::testing
