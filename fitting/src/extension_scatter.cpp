// The scatter of a captive record's readings (extension.hpp, ReadingScatter;
// docs/extension.md, "Uncertainty band").
#include <algorithm>
#include <cmath>

#include "storesep/core/scatter.hpp"
#include "storesep/fitting/extension.hpp"
#include "storesep/fitting/internal/extension_stages.hpp"

namespace storesep::fitting {

using internal::At;
using internal::kMeasured;

namespace {

/// Whether the ejectors push at `row` (either force nonzero); false if the
/// record has no ejector columns.
bool EjectorsOn(const core::TrajectoryRecord& record, std::size_t row) {
  for (const char* c : {"fe1_lb", "fe2_lb"}) {
    const auto it = record.columns.find(c);
    if (it != record.columns.end() && it->second.at(row) != 0.0) return true;
  }
  return false;
}

/// The times of the rig's repositions (/rig events 4 and 5: the balance
/// reads from a new sting setting after them).
std::vector<double> RepositionTimes(const core::TrajectoryRecord& record) {
  std::vector<double> out;
  const auto rig = record.aux.find("rig");
  if (rig == record.aux.end() || !rig->second.columns.count("event") ||
      !rig->second.columns.count("t_s"))
    return out;
  const std::vector<double>& event = rig->second.column("event");
  const std::vector<double>& t = rig->second.column("t_s");
  for (std::size_t i = 0; i < event.size(); ++i)
    if (event[i] == 4.0 || event[i] == 5.0) out.push_back(t[i]);
  return out;
}

/// The readings (rows with data_point = 1 after release), split into runs
/// between the events the record holds: an ejector cut-off (or start)
/// between two readings, a reposition of the rig before a reading.
std::vector<std::vector<std::size_t>> ReadingSegments(const core::TrajectoryRecord& captive) {
  const std::vector<double>& data = captive.column("data_point");
  const std::vector<double>& t = captive.column("t_s");
  const std::vector<double> repositions = RepositionTimes(captive);
  std::vector<std::vector<std::size_t>> out;
  std::size_t previous = 0;
  for (std::size_t i = 0; i < captive.size(); ++i) {
    if (data[i] != 1.0 || !(t[i] > 0.0)) continue;
    bool split = out.empty() || EjectorsOn(captive, i) != EjectorsOn(captive, previous);
    for (const double tr : repositions) split = split || (tr > t[previous] && tr <= t[i]);
    if (split) out.emplace_back();
    out.back().push_back(i);
    previous = i;
  }
  return out;
}

}  // namespace

core::Coefficients ReadingScatter(const core::TrajectoryRecord& captive) {
  std::array<std::vector<double>, 6> scaled;  // r_k / sqrt(1 + sum w^2)
  for (const std::vector<std::size_t>& rows : ReadingSegments(captive)) {
    for (std::size_t k = 2; k + 2 < rows.size(); ++k) {
      std::array<double, 5> t;
      for (std::size_t j = 0; j < 5; ++j) t[j] = At(captive, "t_s", rows[k - 2 + j]);
      if (!(t[0] < t[1] && t[1] < t[2] && t[2] < t[3] && t[3] < t[4])) continue;
      const core::CubicResidualStencil stencil = core::MiddleFromCubic(t);
      for (std::size_t c = 0; c < 6; ++c) {
        double r = 0.0;
        for (std::size_t j = 0; j < 5; ++j)
          r += stencil.w[j] * At(captive, kMeasured[c], rows[k - 2 + j]);
        scaled[c].push_back(stencil.scale * r);
      }
    }
  }
  std::array<double, 6> sigma{};
  for (std::size_t c = 0; c < 6; ++c)
    sigma[c] = core::TrimmedScale(scaled[c]);
  return core::Coefficients::FromArray(sigma);
}

}  // namespace storesep::fitting
