#include "run_series.hpp"

#include <algorithm>
#include <cmath>

#include "storesep/core/cvode_integrator.hpp"

namespace storesep::core::series {

bool IsAngle(Column c) { return c == Column::kPsi || c == Column::kTheta || c == Column::kPhi; }

double Deviation(double a, double b, bool angle) {
  if (a == b) return 0.0;
  if (std::isnan(a) && std::isnan(b)) return 0.0;
  if (!std::isfinite(a) || !std::isfinite(b)) return std::numeric_limits<double>::infinity();
  return angle ? std::abs(std::remainder(a - b, 360.0)) : std::abs(a - b);
}

Series FromPoints(const std::vector<TrajectoryPoint>& points) {
  Series s;
  s.t.reserve(points.size());
  s.x.reserve(points.size());
  for (const TrajectoryPoint& p : points) {
    s.t.push_back(p[Column::kT]);
    StateArray x{};
    for (std::size_t k = 0; k < kStates; ++k) x[k] = p[kCrosscheckStates[k]];
    s.x.push_back(x);
  }
  return s;
}

Comparison Compare(const Series& a, const Series& b) {
  Comparison c;
  std::size_t j = 0;
  for (std::size_t i = 0; i < a.t.size(); ++i) {
    while (j < b.t.size() && b.t[j] < a.t[i] - kTimeMatch_s) ++j;
    if (j >= b.t.size()) break;
    if (std::abs(b.t[j] - a.t[i]) > kTimeMatch_s) continue;
    if (c.n == 0) c.t_first = a.t[i];
    c.t_last = a.t[i];
    for (std::size_t k = 0; k < kStates; ++k) {
      const double d = Deviation(a.x[i][k], b.x[j][k], IsAngle(kCrosscheckStates[k]));
      c.last[k] = d;
      if (c.n == 0 || d > c.max[k]) {
        c.max[k] = d;
        c.t_at_max[k] = a.t[i];
      }
    }
    ++c.n;
    ++j;
  }
  return c;
}

PositionAttitude Summed(const StateArray& per_state) {
  PositionAttitude e;
  double s2 = 0.0;
  for (std::size_t k = 0; k < kStates; ++k) {
    const Column c = kCrosscheckStates[k];
    if (c == Column::kX || c == Column::kY || c == Column::kZ) s2 += per_state[k] * per_state[k];
    if (IsAngle(c)) e.deg = std::max(e.deg, per_state[k]);
  }
  e.ft = std::sqrt(s2);
  return e;
}

IntegrationWork WorkOf(const Simulation& sim, const RunSummary& summary) {
  IntegrationWork w;
  w.method = IntegratorMethodName(sim.model().config().integration.method);
  w.rhs_evaluations = summary.derivative_evaluations;
  w.steps = summary.passes;
  w.termination = summary.termination;
  if (const auto* cvode = dynamic_cast<const CvodeIntegrator*>(&sim.integrator())) {
    w.rhs_evaluations = cvode->rhs_evaluations();  // without the probes' extra evaluations
  }
  return w;
}

Series RunSeries(const RunConfig& config, const AeroSource& aero, IntegrationWork* work) {
  Simulation sim(config, aero);
  PointSink sink;
  const RunSummary summary = sim.Run(&sink, RecordHeader{});
  if (work) *work = WorkOf(sim, summary);
  return FromPoints(sink.points);
}

}  // namespace storesep::core::series
