#pragma once
#include <vector>

#include "storesep/core/record.hpp"

namespace storesep::testing {

/// Keeps every point in memory.
class VectorSink final : public core::RecordSink {
 public:
  void Begin(const core::RecordHeader& h) override { header = h; }
  void Append(const core::TrajectoryPoint& p) override { points.push_back(p); }
  void Finish(const core::Termination& t, const core::StateSnapshot& s) override {
    termination = t;
    snapshot = s;
    finished = true;
  }
  core::RecordHeader header;
  std::vector<core::TrajectoryPoint> points;
  core::Termination termination;
  core::StateSnapshot snapshot;
  bool finished = false;
};

}  // namespace storesep::testing
