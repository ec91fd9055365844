// An extended record against a reference trajectory (extension.hpp,
// CompareWithReference; docs/extension.md, "Accuracy").
#include <fmt/core.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

using internal::At;
using internal::Interpolate;

ExtensionAccuracy CompareWithReference(const core::TrajectoryRecord& extended,
                                       const core::TrajectoryRecord& reference, double t_from_s) {
  constexpr double kSameTime = 1e-9;  // s: both records on the deck's step schedule
  const std::vector<double>& te = extended.column("t_s");
  const std::vector<double>& tr = reference.column("t_s");
  ExtensionAccuracy out;
  std::size_t j = 0;
  for (std::size_t i = 0; i < te.size(); ++i) {
    if (te[i] < t_from_s - kSameTime) continue;
    while (j < tr.size() && tr[j] < te[i] - kSameTime) ++j;
    if (j == tr.size()) break;
    if (std::abs(tr[j] - te[i]) > kSameTime) continue;
    ++out.compared;
    out.t_end_s = te[i];
    const core::Vec3 d(At(extended, "x_ft", i) - At(reference, "x_ft", j),
                       At(extended, "y_ft", i) - At(reference, "y_ft", j),
                       At(extended, "z_ft", i) - At(reference, "z_ft", j));
    out.position_error_ft = d.norm();
    for (const char* c : {"psi_deg", "theta_deg", "phi_deg"}) {
      const double e = std::abs(At(extended, c, i) - At(reference, c, j));
      if (e > out.peak_attitude_error_deg) {
        out.peak_attitude_error_deg = e;
        out.peak_attitude_t_s = te[i];
      }
    }
  }
  if (out.compared == 0) {
    throw std::invalid_argument(
        fmt::format("no common times of the two records at or after t = {:.4f} s", t_from_s));
  }
  const auto band = extended.aux.find("band");
  out.band_coverage.fill(std::numeric_limits<double>::quiet_NaN());
  if (band != extended.aux.end() && band->second.rows > 0) {
    const core::AuxTable& b = band->second;
    const std::vector<double>& tb = b.column("t_s");
    std::array<int, 6> inside{};
    int all = 0, n = 0;
    for (std::size_t k = 0; k < b.rows; ++k) {
      if (tb[k] < t_from_s - kSameTime || tb[k] > tr.back() + kSameTime) continue;
      ++n;
      bool every = true;
      for (std::size_t q = 0; q < 6; ++q) {
        const std::string name(kBandQuantities[q]);
        const std::string stem = name.substr(0, name.rfind('_'));
        const std::string unit = name.substr(name.rfind('_') + 1);
        const double v = Interpolate(tr, reference.column(name), tb[k]);
        const bool in = v >= b.column(stem + "_p025_" + unit)[k] &&
                        v <= b.column(stem + "_p975_" + unit)[k];
        inside[q] += in ? 1 : 0;
        every = every && in;
      }
      all += every ? 1 : 0;
    }
    if (n > 0) {
      for (std::size_t q = 0; q < 6; ++q) out.band_coverage[q] = static_cast<double>(inside[q]) / n;
      out.band_coverage_all = static_cast<double>(all) / n;
    }
  }
  return out;
}

}  // namespace storesep::fitting
