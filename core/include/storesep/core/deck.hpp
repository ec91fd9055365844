#pragma once
// Run decks (DESIGN.md section 3): TOML files merged in order, later keys
// overriding earlier ones, the modern form of the Vol. II App. A-1 "constants
// merge". A deck fills a RunConfig (config.hpp); every key, its unit and its
// report symbol are listed in docs/deck-reference.md. The key schema lives in
// one table in deck.cpp.
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "storesep/core/config.hpp"

namespace storesep::core {

/// One mistake in a deck: where it is and what was expected.
struct DeckProblem {
  std::string file;     ///< deck file name (or the name given to ParseDeckString)
  int line = 0;         ///< 1-based line in file; 0 if unknown
  std::string key;      ///< dotted key path, e.g. "store.weight_lb"; empty for syntax errors
  std::string message;  ///< what is wrong and what was expected

  /// "FILE:LINE: KEY: MESSAGE"; without a key (a syntax error) "FILE:LINE: MESSAGE",
  /// without a file (no deck given) "MESSAGE".
  std::string Format() const;
};

/// A user's deck mistake (the first of the three error tiers of STYLE.md).
/// Holds every problem found; what() is all of them, one per line, each
/// formatted as DeckProblem::Format() gives. Nothing runs from a deck that
/// raised one.
class DeckError : public std::runtime_error {
 public:
  explicit DeckError(std::vector<DeckProblem> problems);
  const std::vector<DeckProblem>& problems() const { return problems_; }

 private:
  std::vector<DeckProblem> problems_;
};

/// A loaded, merged and validated deck.
struct Deck {
  std::vector<std::string> files;  ///< the deck files in merge order
  /// The merged document as TOML, keys in schema order: what a trajectory record
  /// stores, and what ParseDeckString turns back into the same config.
  std::string merged_toml;
  RunConfig config;
};

/// Parses each file (a syntax error is a DeckError naming file and line), merges
/// them in order (later values override earlier ones, tables merge recursively;
/// a key that is a table in one file and a value in another is an error),
/// then fills and validates the RunConfig. Every problem (unknown key, with the
/// closest known key suggested; missing required key; wrong type; wrong array
/// length; non-finite number; each ValidateRunConfig problem) is collected and
/// thrown together as one DeckError naming the last file and line that set the
/// key. Throws DeckError if paths is empty or a file cannot be read.
Deck LoadDecks(const std::vector<std::string>& paths);

/// The same as LoadDecks for one deck held in memory (tests, decks stored in
/// trajectory records); name stands for the file name in problems.
Deck ParseDeckString(const std::string& text, const std::string& name);

/// One deck already in memory: its text and the file name it stands for (a
/// real path resolves the relative file paths it names, as LoadDecks does).
struct DeckText {
  std::string name;
  std::string text;
};

/// LoadDecks for decks held in memory, merged in order: a sweep's base decks,
/// read once, plus the small override deck of each case (sweep/study.hpp).
Deck LoadDeckTexts(const std::vector<DeckText>& decks);

/// Deck texts parsed once (TOML syntax only), to be merged again and again
/// with small override decks: a sweep's base decks. Copies share the parsed
/// documents, which are only read: one may serve several threads.
class ParsedDecks {
 public:
  ParsedDecks() = default;
  /// Throws DeckError for a TOML syntax error (file and line).
  explicit ParsedDecks(const std::vector<DeckText>& decks);
  struct Documents;  ///< the parsed TOML documents (deck.cpp)
  const Documents* documents() const { return documents_.get(); }

 private:
  std::shared_ptr<const Documents> documents_;
};

/// LoadDeckTexts(base texts + {extra}), without parsing the base again.
Deck LoadDeckTexts(const ParsedDecks& base, const DeckText& extra);

/// The `storesep deck` printout, after the reports' constants tabulation: input
/// files, the merged deck, and the staging and once-only calculations of
/// Vol. II App. A-2 and A-3 (conditions at altitude, weight components and
/// mass, inertia matrix and its inverse, ejector piston arms, carriage
/// attitude and TOBODY_o, integration step and data cycle), with units and
/// report symbols.
std::string FormatDeckReport(const Deck& deck);

/// Every key the deck schema knows, as dotted paths in schema order (for the
/// deck reference and its test).
std::vector<std::string> DeckKeyPaths();

}  // namespace storesep::core
