// libFuzzer harness (issue 18): the grid-set CSV reader on arbitrary text. A
// user error is a GridError; anything else escaping, or a crash, is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "storesep/flowfield/grid_set.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)storesep::flowfield::ParseGridCsv(std::string(reinterpret_cast<const char*>(data), size),
                                            "fuzz.csv");
  } catch (const storesep::flowfield::GridError&) {
  }
  return 0;
}
