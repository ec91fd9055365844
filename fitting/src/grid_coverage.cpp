// Where a trajectory leaves its grid's box (grid_coverage.hpp).
#include "storesep/fitting/grid_coverage.hpp"

#include <algorithm>
#include <cmath>

namespace storesep::fitting {

double TrajectoryCoverage::FirstOutside() const {
  double first = std::numeric_limits<double>::quiet_NaN();
  for (const double t : first_outside_t_s)
    if (!std::isnan(t) && !(t >= first)) first = t;
  return first;
}

TrajectoryCoverage CoverageOf(const std::vector<double>& t_s, const std::vector<PoseVector>& q,
                              const PoseBox& box) {
  TrajectoryCoverage out;
  out.t_s = t_s;
  out.first_outside_t_s.fill(std::numeric_limits<double>::quiet_NaN());
  for (int d = 0; d < 6; ++d) out.excursion[d].resize(q.size());
  for (std::size_t k = 0; k < q.size(); ++k) {
    for (int d = 0; d < 6; ++d) {
      const double e = std::max({0.0, box.min[d] - q[k][d], q[k][d] - box.max[d]});
      out.excursion[d][k] = e;
      if (e > 0.0 && std::isnan(out.first_outside_t_s[d])) out.first_outside_t_s[d] = t_s[k];
      if (e > out.max_excursion[d]) {
        out.max_excursion[d] = e;
        out.max_excursion_t_s[d] = t_s[k];
      }
    }
  }
  return out;
}

}  // namespace storesep::fitting
