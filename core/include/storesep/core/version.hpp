#pragma once

namespace storesep::core {

/// storesep version and git describe of the build, written into every record.
const char* BuildVersion();

}  // namespace storesep::core
