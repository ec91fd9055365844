#pragma once
#include <vector>

#include "storesep/core/simulation.hpp"
#include "support/vector_sink.hpp"

namespace storesep::testing {

/// Runs a configuration to its end and returns every recorded point.
inline std::vector<core::TrajectoryPoint> RunAll(const core::RunConfig& c,
                                                 const core::AeroSource& aero,
                                                 core::RunSummary* summary = nullptr) {
  core::Simulation sim(c, aero);
  VectorSink sink;
  const core::RunSummary s = sim.Run(&sink, core::RecordHeader{});
  if (summary) *summary = s;
  return sink.points;
}

}  // namespace storesep::testing
