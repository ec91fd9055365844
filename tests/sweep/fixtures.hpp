#pragma once
// What the sweep tests share: the sample decks, the closed-form aero factory
// and a fixture that writes studies into a scratch folder.
#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/config.hpp"
#include "storesep/sweep/study.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::testing {

inline const std::string kSweepDecks = STORESEP_DATA_DIR "/decks/";

/// The aero factory of the sweep tests: the deck's closed-form source.
inline std::unique_ptr<core::AeroSource> ClosedForm(const core::RunConfig& c) {
  return std::make_unique<core::ClosedFormAero>(c.aero.closed_form);
}

class SweepTest : public ScratchDirTest {
 protected:
  /// A study header over the given base decks (absolute paths).
  static std::string Header(const std::string& decks, int samples = 1, int seed = 1) {
    return "[study]\nname = \"t\"\ndecks = [" + decks + "]\nseed = " + std::to_string(seed) +
           "\nsamples = " + std::to_string(samples) + "\n";
  }
  static std::string FinnedStore() { return "\"" + kSweepDecks + "finned_store_2000lb.toml\""; }
  static std::string FreeFall() { return "\"" + kSweepDecks + "free_fall.toml\""; }

  /// The StudyError message of a study text; fails the test if none.
  std::string StudyErrorOf(const std::string& text) {
    try {
      sweep::ParseStudyString(text, Path("bad.toml"));
    } catch (const sweep::StudyError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no StudyError for:\n" << text;
    return "";
  }
};

}  // namespace storesep::testing
