#include "storesep/core/summary_json.hpp"

#include <string>

namespace storesep::core {

Json TerminationJson(const Termination& t) {
  return {{"kind", TerminationKindName(t.kind)}, {"reason", t.reason}, {"t_s", t.t_s}};
}

Json PointJson(const TrajectoryPoint& p) {
  Json o = Json::object();
  for (std::size_t i = 0; i < kNumRequiredCsvColumns; ++i) o[std::string(kColumns[i].name)] = p.values[i];
  return o;
}

}  // namespace storesep::core
