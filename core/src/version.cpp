#include "storesep/core/version.hpp"

namespace storesep::core {

const char* BuildVersion() { return STORESEP_BUILD_VERSION; }

}  // namespace storesep::core
