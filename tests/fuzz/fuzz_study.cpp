// libFuzzer harness (issue 18): the study reader on arbitrary text (its base
// decks named relative to the working directory). A user error is a
// StudyError; anything else escaping, or a crash, is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "storesep/sweep/study.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)storesep::sweep::ParseStudyString(std::string(reinterpret_cast<const char*>(data), size),
                                            "fuzz_study.toml");
  } catch (const storesep::sweep::StudyError&) {
  }
  return 0;
}
