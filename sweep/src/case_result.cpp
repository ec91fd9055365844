// One sweep case's outcome (case_result.hpp): the name of its status.
#include "storesep/sweep/case_result.hpp"

namespace storesep::sweep {

const char* CaseStatusName(std::uint32_t failed) {
  if (failed == 0) return "safe";
  if (failed & kFailInvalid) return "invalid";
  if (failed & kFailAbnormal) return "abnormal";
  if (failed & kFailClearance) return "clearance";
  if (failed & kFailAttitude) return "attitude";
  return "return";
}

}  // namespace storesep::sweep
