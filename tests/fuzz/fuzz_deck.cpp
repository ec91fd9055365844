// libFuzzer harness (issue 18): the deck parser on arbitrary text. A user
// error is a DeckError; anything else escaping, or a crash, is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "storesep/core/deck.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)storesep::core::ParseDeckString(std::string(reinterpret_cast<const char*>(data), size),
                                          "fuzz.toml");
  } catch (const storesep::core::DeckError&) {
  }
  return 0;
}
