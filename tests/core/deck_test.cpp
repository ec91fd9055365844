// Decks (DESIGN.md section 3): merging, origin tracking, every class of deck
// mistake and its message, the sample decks, the `storesep deck` printout, and
// ValidateRunConfig.
#include "storesep/core/deck.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "storesep/core/config.hpp"

namespace storesep::core {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

namespace fs = std::filesystem;

// Absolute allowance for a difference of two decimal deck values of order 10 ft
// (4.65 - 4.06): each literal is within half an ulp (~1e-15), so 1e-12 leaves
// a wide margin while still catching any wrong digit.
constexpr double kRoundoff = 1e-12;

// A complete, valid deck; line numbers matter to the tests below.
constexpr const char* kMinimalDeck =
    "[store]\n"                 // 1
    "weight_lb = 2000.0\n"      // 2
    "ixx_slugft2 = 20.0\n"      // 3
    "iyy_slugft2 = 360.0\n"     // 4
    "izz_slugft2 = 360.0\n"     // 5
    "x_cg_ft = 4.65\n"          // 6
    "length_ft = 10.0\n"        // 7
    "ref_area_ft2 = 2.182\n"    // 8
    "l1_ft = 1.667\n"           // 9
    "\n"                        // 10
    "[flight]\n"                // 11
    "mach = 0.95\n"             // 12
    "altitude_ft = 26000.0\n";  // 13

/// text with the first occurrence of from replaced by to (which must exist).
std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the deck";
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

/// The DeckError message of parsing text as `name`, or "" (and a failure) if it loads.
std::string ErrorOf(const std::string& text, const std::string& name = "deck.toml") {
  try {
    ParseDeckString(text, name);
  } catch (const DeckError& e) {
    return e.what();
  }
  ADD_FAILURE() << "deck loaded without a DeckError:\n" << text;
  return "";
}

/// A fresh directory per test for deck files.
class DeckFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(::testing::TempDir()) /
           (std::string("storesep_deck_") + info->test_suite_name() + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Write(const std::string& name, const std::string& text) const {
    const fs::path path = dir_ / name;
    std::ofstream(path) << text;
    return path.string();
  }

  fs::path dir_;
};

// ---------------------------------------------------------------------------
// Merging and origins.

using DeckMergeTest = DeckFiles;

TEST_F(DeckMergeTest, LaterFilesOverrideEarlierAndTablesMerge) {
  const std::string base = Write("base.toml", kMinimalDeck);
  const std::string over = Write("over.toml",
                                 "[store]\n"
                                 "weight_lb = 1500\n"  // an integer where a float is expected
                                 "[flight]\n"
                                 "altitude_ft = 0.0\n");
  const Deck deck = LoadDecks({base, over});
  EXPECT_EQ(deck.files, (std::vector<std::string>{base, over}));
  EXPECT_EQ(deck.config.store.weight_lb, 1500.0);  // overridden
  EXPECT_EQ(deck.config.store.ixx_slugft2, 20.0);  // kept from the base
  EXPECT_EQ(deck.config.flight.altitude_ft, 0.0);  // overridden
  EXPECT_EQ(deck.config.flight.mach, 0.95);        // kept: [flight] merged, not replaced
  // Reversing the order reverses the outcome.
  EXPECT_EQ(LoadDecks({over, base}).config.store.weight_lb, 2000.0);
}

TEST_F(DeckMergeTest, NestedTablesMergeKeyByKey) {
  const std::string base = Write("base.toml", std::string(kMinimalDeck) +
                                                  "[ejector]\n"
                                                  "mode = \"stroke\"\n"
                                                  "x_fe_ft = 3.41\n"
                                                  "[ejector.forward]\n"
                                                  "poly1_lb = [2400, 0, 0, 0, 0, 0]\n"
                                                  "cutoff_ft = 0.33\n"
                                                  "[ejector.aft]\n"
                                                  "cutoff_ft = 0.33\n");
  const std::string over = Write("over.toml", "ejector.forward.cutoff_ft = 0.5\n");
  const Deck deck = LoadDecks({base, over});
  EXPECT_EQ(deck.config.ejector.mode, EjectMode::kStroke);
  EXPECT_EQ(deck.config.ejector.forward.cutoff, 0.5);
  EXPECT_EQ(deck.config.ejector.forward.poly1_lb[0], 2400.0);
  EXPECT_EQ(deck.config.ejector.aft.cutoff, 0.33);
}

TEST_F(DeckMergeTest, ErrorNamesTheLaterFileAndItsLine) {
  const std::string base = Write("base.toml", kMinimalDeck);
  const std::string over = Write("over.toml",
                                 "# lower the weight\n"
                                 "[store]\n"
                                 "weight_lb = -5.0\n");
  try {
    LoadDecks({base, over});
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(), HasSubstr(over + ":3: store.weight_lb: must be > 0 (got -5)"));
    EXPECT_THAT(e.what(), Not(HasSubstr(base + ":")));
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].file, over);
    EXPECT_EQ(e.problems()[0].line, 3);
    EXPECT_EQ(e.problems()[0].key, "store.weight_lb");
  }
}

TEST_F(DeckMergeTest, TableInOneFileAndValueInAnotherIsAnError) {
  const std::string base = Write("base.toml", kMinimalDeck);
  const std::string over = Write("over.toml", "flight = 0.9\n");
  try {
    LoadDecks({base, over});
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(),
                HasSubstr(over + ":1: flight: is a value here but a table in " + base + ":11"));
  }
}

TEST_F(DeckMergeTest, UnreadableFileIsADeckError) {
  const std::string missing = (dir_ / "missing.toml").string();
  try {
    LoadDecks({missing});
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(), HasSubstr(missing + ":0: deck file: no such file"));
  }
  try {
    LoadDecks({dir_.string()});
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir_.string() + ":0: deck file: not a regular file (a FIFO, device or folder)"));
  }
  EXPECT_THROW(LoadDecks({}), DeckError);
}

TEST(DeckMerge, MergedTomlRoundTripsToTheSameConfig) {
  const std::string text = std::string("title = \"round \\\"trip\\\"\"\n") +
                           Replace(kMinimalDeck, "l1_ft", "ixy_slugft2 = 0.1\nl1_ft") +
                           "[thrust]\n"
                           "mode = 2\n"
                           "poly1_lb = [100, 0.5, 1e-3, 0, 0, 0]\n"
                           "[integration]\n"
                           "kint = 4\n"
                           "record_every_step = true\n"
                           "[lanyard]\n"
                           "store_point_ft = [0.1, -0.2, 0.3]\n";
  const Deck first = ParseDeckString(text, "a.toml");
  const Deck second = ParseDeckString(first.merged_toml, "record");
  EXPECT_EQ(second.merged_toml, first.merged_toml);
  EXPECT_EQ(second.config.title, "round \"trip\"");
  EXPECT_EQ(second.config.store.weight_lb, 2000.0);
  EXPECT_EQ(second.config.store.ixy_slugft2, 0.1);
  EXPECT_EQ(second.config.thrust.mode, ThrustMode::kTimeDelay);
  EXPECT_EQ(second.config.thrust.poly1_lb, first.config.thrust.poly1_lb);
  EXPECT_EQ(second.config.integration.kint, 4);
  EXPECT_TRUE(second.config.integration.record_every_step);
  EXPECT_EQ(second.config.lanyard.store_point_B_ft, (std::array<double, 3>{0.1, -0.2, 0.3}));
  // Schema order, not alphabetical: the store's weight before its inertia.
  EXPECT_LT(first.merged_toml.find("weight_lb"), first.merged_toml.find("ixx_slugft2"));
  EXPECT_THAT(first.merged_toml, StartsWith("title = "));
}

// The merged deck writes strings with JSON's escapes, which TOML basic strings
// share, and DEL escaped too (TOML forbids it raw, JSON does not).
TEST(DeckMerge, MergedTomlEscapesControlCharactersAndDel) {
  const std::string text =
      std::string("title = \"a\\u0001b\\u007fc\\bd\\fe\\tf \u00e9\"\n") + kMinimalDeck;
  const Deck first = ParseDeckString(text, "a.toml");
  ASSERT_EQ(first.config.title,
            "a\x01"
            "b\x7f"
            "c\bd\fe\tf \u00e9");
  EXPECT_THAT(first.merged_toml, StartsWith("title = \"a\\u0001b\\u007fc\\bd\\fe\\tf \u00e9\"\n"));
  EXPECT_EQ(ParseDeckString(first.merged_toml, "record").config.title, first.config.title);
}

// Base decks parsed once (a sweep's) merge with an override exactly as the
// texts do, and errors still name the file and line they are in.
TEST(DeckMerge, ParsedBaseDecksMergeAsTheirTexts) {
  const std::vector<DeckText> base = {{"base.toml", kMinimalDeck},
                                      {"more.toml", "[integration]\nkint = 4\n"}};
  const DeckText extra = {"case.toml", "flight.mach = 0.8\nstore.weight_lb = 1500.0\n"};
  const ParsedDecks parsed(base);
  std::vector<DeckText> all = base;
  all.push_back(extra);
  const Deck from_texts = LoadDeckTexts(all);
  for (int repeat = 0; repeat < 2; ++repeat) {  // the parsed base is not consumed
    const Deck from_parsed = LoadDeckTexts(parsed, extra);
    EXPECT_EQ(from_parsed.merged_toml, from_texts.merged_toml);
    EXPECT_EQ(from_parsed.files, from_texts.files);
    EXPECT_EQ(from_parsed.config.flight.mach, 0.8);
    EXPECT_EQ(from_parsed.config.store.weight_lb, 1500.0);
    EXPECT_EQ(from_parsed.config.integration.kint, 4);
  }
  // A bad value in the override names the override and its line.
  try {
    LoadDeckTexts(parsed, {"case.toml", "\nstore.weight_lb = -1.0\n"});
    ADD_FAILURE() << "a negative weight loaded";
  } catch (const DeckError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("case.toml:2"));
  }
  // A syntax error in a base deck is found when it is parsed.
  try {
    ParsedDecks({{"base.toml", kMinimalDeck}, {"broken.toml", "\n[store\n"}});
    ADD_FAILURE() << "a broken base deck parsed";
  } catch (const DeckError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("broken.toml:2"));
  }
}

// ---------------------------------------------------------------------------
// Defaults and enumerations.

TEST(DeckDefaults, ReferenceLengthsAndDefaultsFollowTheReport) {
  const Deck deck = ParseDeckString(kMinimalDeck, "deck.toml");
  const RunConfig& c = deck.config;
  EXPECT_EQ(c.store.l2_ft, 1.667);  // l2 defaults to l1
  EXPECT_EQ(c.store.l3_ft, 1.667);  // l3 defaults to l2 (App. A-2: l3,m = l2,m)
  EXPECT_EQ(c.store.name, "store");
  EXPECT_EQ(c.integration.dt_s, 0.001);
  EXPECT_EQ(c.integration.kint, 1);
  EXPECT_EQ(c.integration.sampling, Sampling::kDataCycle);
  EXPECT_EQ(c.termination.t_final_s, 1.0);
  EXPECT_FALSE(c.termination.max_miss_distance_ft.has_value());
  EXPECT_EQ(c.aero.source, "closed_form");
  EXPECT_EQ(c.aero.closed_form.decay_length_ft, 1.0);
  EXPECT_EQ(c.ejector.mode, EjectMode::kNone);

  const Deck l2_only = ParseDeckString(
      Replace(kMinimalDeck, "l1_ft = 1.667\n", "l1_ft = 1.667\nl2_ft = 2.5\n"), "deck.toml");
  EXPECT_EQ(l2_only.config.store.l2_ft, 2.5);
  EXPECT_EQ(l2_only.config.store.l3_ft, 2.5);
}

TEST(DeckEnums, NamesAndReportFlagIntegersAreAccepted) {
  const std::string base = kMinimalDeck;
  EXPECT_EQ(ParseDeckString(base + "[thrust]\nmode = \"lanyard\"\n", "d").config.thrust.mode,
            ThrustMode::kLanyardThenTime);
  EXPECT_EQ(ParseDeckString(base + "[thrust]\nmode = 1\n", "d").config.thrust.mode,
            ThrustMode::kNoDelay);
  EXPECT_EQ(ParseDeckString(base + "[integration]\nstep = 2\nzstep_ft = 1.0\n", "d")
                .config.integration.step,
            StepOption::kDoubleDataCycle);
  EXPECT_EQ(ParseDeckString(base + "[integration]\nsampling = \"continuous\"\n", "d")
                .config.integration.sampling,
            Sampling::kContinuous);
  EXPECT_THAT(ErrorOf(base + "[thrust]\nmode = \"lanyrd\"\n"),
              HasSubstr("deck.toml:15: thrust.mode: expected 'none', 'no_delay', 'time_delay' or "
                        "'lanyard' (or THRUST 0-3), got 'lanyrd'; did you mean 'lanyard'?"));
  EXPECT_THAT(ErrorOf(base + "[ejector]\nmode = 7\n"),
              HasSubstr("ejector.mode: expected 'none', 'time', 'stroke' or "
                        "'time_force_stroke_cutoff' (or EJECT 0-3), got 7"));
  // sampling has no report flag: integers are not accepted.
  EXPECT_THAT(
      ErrorOf(base + "[integration]\nsampling = 1\n"),
      HasSubstr("integration.sampling: expected 'data_cycle' or 'continuous', got an integer"));
}

// ---------------------------------------------------------------------------
// Each class of deck mistake names file, line and key.

TEST(DeckErrors, UnknownKeySuggestsTheClosestKnownKey) {
  const std::string text = Replace(kMinimalDeck, "weight_lb = 2000.0", "weight_lbs = 2000.0");
  const std::string error = ErrorOf(text);
  EXPECT_THAT(error,
              HasSubstr("deck.toml:2: store.weight_lbs: unknown key 'weight_lbs'; did you mean "
                        "'weight_lb'?"));
  // The missing weight is reported too, pointing at the [store] table.
  EXPECT_THAT(error, HasSubstr("deck.toml:1: store.weight_lb: required"));
}

TEST(DeckErrors, UnknownKeyInTheWrongTableSuggestsItsFullPath) {
  EXPECT_THAT(
      ErrorOf(Replace(kMinimalDeck, "l1_ft = 1.667\n", "l1_ft = 1.667\nkint = 2\n")),
      HasSubstr("deck.toml:10: store.kint: unknown key 'kint'; did you mean 'integration.kint'?"));
  EXPECT_THAT(
      ErrorOf(Replace(kMinimalDeck, "l1_ft = 1.667\n", "l1_ft = 1.667\nmach = 0.9\n")),
      HasSubstr("deck.toml:10: store.mach: unknown key 'mach'; did you mean 'flight.mach'?"));
  EXPECT_THAT(ErrorOf(std::string("\"store.name\" = \"x\"\n") + kMinimalDeck),
              HasSubstr("deck.toml:1: store.name: unknown key \"store.name\" (a quoted key"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[stor]\nname = \"x\"\n"),
              HasSubstr("deck.toml:14: stor: unknown key 'stor'; did you mean 'store'?"));
  EXPECT_THAT(
      ErrorOf(std::string(kMinimalDeck) + "[carriage]\nzzzzzzzz = 1\n"),
      AllOf(HasSubstr("deck.toml:15: carriage.zzzzzzzz: unknown key 'zzzzzzzz' in [carriage]"),
            Not(HasSubstr("did you mean"))));
}

TEST(DeckErrors, WrongTypeSaysWhatWasExpected) {
  EXPECT_THAT(ErrorOf(Replace(kMinimalDeck, "weight_lb = 2000.0", "weight_lb = \"2000\"")),
              HasSubstr("deck.toml:2: store.weight_lb: expected a number, got a string"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[integration]\nkint = 2.0\n"),
              HasSubstr("deck.toml:15: integration.kint: expected an integer, got a float"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[integration]\nrecord_every_step = 1\n"),
              HasSubstr("integration.record_every_step: expected a boolean (true or false), got an "
                        "integer"));
  EXPECT_THAT(ErrorOf(Replace(kMinimalDeck, "mach = 0.95", "mach = [0.95]")),
              HasSubstr("deck.toml:12: flight.mach: expected a number, got an array"));
  EXPECT_THAT(ErrorOf(Replace(kMinimalDeck, "weight_lb = 2000.0", "weight_lb = { value = 2000 }")),
              HasSubstr("deck.toml:2: store.weight_lb: expected a number, got a table"));
  EXPECT_THAT(ErrorOf(std::string("carriage = 3\n") + kMinimalDeck),
              HasSubstr("deck.toml:1: carriage: expected a table [carriage], got an integer"));
}

TEST(DeckErrors, MissingRequiredKeyNamesTheKeyAndTable) {
  const std::string error = ErrorOf(Replace(kMinimalDeck, "ixx_slugft2 = 20.0\n", ""));
  EXPECT_THAT(error, HasSubstr("deck.toml:1: store.ixx_slugft2: required (I_XX, roll moment of "
                               "inertia, slug-ft2) but no deck sets it"));
  // Reported once: not also as "must be > 0 (got 0)".
  EXPECT_THAT(error, Not(HasSubstr("must be > 0")));
  // A missing table: the key path, the first file, line 0.
  EXPECT_THAT(ErrorOf("[store]\nname = \"x\"\n"), HasSubstr("deck.toml:0: flight.mach: required"));
  EXPECT_THAT(ErrorOf("title = \"no tables\"\n"),
              HasSubstr("deck.toml:0: store.weight_lb: required"));
}

TEST(DeckErrors, NegativeMassIsRejected) {
  EXPECT_THAT(ErrorOf(Replace(kMinimalDeck, "weight_lb = 2000.0", "weight_lb = -2000.0")),
              HasSubstr("deck.toml:2: store.weight_lb: must be > 0 (got -2000)"));
}

TEST(DeckErrors, InertiaMatrixNotPositiveDefinite) {
  std::string text =
      Replace(kMinimalDeck, "ixx_slugft2 = 20.0", "ixx_slugft2 = 1\nixy_slugft2 = 2");
  text = Replace(text, "iyy_slugft2 = 360.0", "iyy_slugft2 = 1");
  text = Replace(text, "izz_slugft2 = 360.0", "izz_slugft2 = 1");
  // [I] = [[1, -2, 0], [-2, 1, 0], [0, 0, 1]] has eigenvalues -1, 1, 3.
  EXPECT_THAT(ErrorOf(text),
              HasSubstr("deck.toml:3: store.ixx_slugft2: store inertia matrix is not "
                        "positive definite (principal moments -1, 1, 3 slug-ft2"));
}

TEST(DeckErrors, NonFiniteNumbersAreRejected) {
  const std::string poly_nan = std::string(kMinimalDeck) +
                               "[thrust]\n"
                               "poly1_lb = [1000, nan, 0, 0, 0, 0]\n";
  const std::string error = ErrorOf(poly_nan);
  EXPECT_THAT(error,
              HasSubstr("deck.toml:15: thrust.poly1_lb: element [1] must be finite (got nan)"));
  // Reported once, by the reader, not again by ValidateRunConfig.
  EXPECT_EQ(error.find("poly1_lb"), error.rfind("poly1_lb"));
  EXPECT_THAT(ErrorOf(Replace(kMinimalDeck, "mach = 0.95", "mach = inf")),
              HasSubstr("deck.toml:12: flight.mach: must be finite (got inf)"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[offsets]\naxial_max = -nan\n"),
              HasSubstr("offsets.axial_max: must be finite (got"));
}

TEST(DeckErrors, WrongArrayLength) {
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[thrust]\npoly2_lb = [1, 2, 3, 4, 5]\n"),
              HasSubstr("deck.toml:15: thrust.poly2_lb: expected an array of exactly 6 numbers "
                        "(polynomial coefficients c0..c5), got 5 elements"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[lanyard]\nstore_point_ft = [1, 2]\n"),
              HasSubstr("lanyard.store_point_ft: expected an array of exactly 3 numbers (x, y, z), "
                        "got 2 elements"));
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[lanyard]\nstore_point_ft = [1, \"2\", 3]\n"),
              HasSubstr("lanyard.store_point_ft: element [1] expected a number, got a string"));
}

TEST(DeckErrors, OddKintIsRejected) {
  EXPECT_THAT(ErrorOf(std::string(kMinimalDeck) + "[integration]\nkint = 3\n"),
              HasSubstr("deck.toml:15: integration.kint: must be 1 or even"));
  EXPECT_EQ(ParseDeckString(std::string(kMinimalDeck) + "[integration]\nkint = 4\n", "d")
                .config.integration.kint,
            4);
}

TEST(DeckErrors, EjectorKeyWithTheWrongUnitForItsMode) {
  const std::string text = std::string(kMinimalDeck) +
                           "[ejector]\n"             // 14
                           "mode = \"stroke\"\n"     // 15
                           "x_fe_ft = 3.41\n"        // 16
                           "[ejector.forward]\n"     // 17
                           "cutoff_s = 0.05\n"       // 18
                           "[ejector.aft]\n"         // 19
                           "cutoff_ft = 0.33\n"      // 20
                           "breakpoint_s = 0.01\n";  // 21
  const std::string error = ErrorOf(text);
  EXPECT_THAT(error,
              HasSubstr("deck.toml:18: ejector.forward.cutoff_s: wrong unit for ejector.mode "
                        "'stroke': this mode needs 'ejector.forward.cutoff_ft'"));
  EXPECT_THAT(error,
              HasSubstr("deck.toml:21: ejector.aft.breakpoint_s: wrong unit for ejector.mode "
                        "'stroke': this mode needs 'ejector.aft.breakpoint_ft'"));
  // The needed key is named in the wrong-unit message, not reported again as missing.
  EXPECT_THAT(error, Not(HasSubstr("ejector.forward.cutoff_ft: required")));

  // The same keys are right in "time" mode; time_force_stroke_cutoff takes cutoff_ft with
  // breakpoint_s.
  std::string time_mode = Replace(text, "mode = \"stroke\"", "mode = \"time\"");
  time_mode = Replace(time_mode, "cutoff_ft = 0.33", "cutoff_s = 0.06");
  const Deck deck = ParseDeckString(time_mode, "d");
  EXPECT_EQ(deck.config.ejector.mode, EjectMode::kTime);
  EXPECT_EQ(deck.config.ejector.forward.cutoff, 0.05);
  EXPECT_EQ(deck.config.ejector.aft.cutoff, 0.06);
  EXPECT_EQ(deck.config.ejector.aft.breakpoint, 0.01);
  const std::string tfsc =
      Replace(Replace(text, "mode = \"stroke\"", "mode = 3"), "cutoff_s = 0.05", "cutoff_ft = 0.3");
  EXPECT_EQ(ParseDeckString(tfsc, "d").config.ejector.mode, EjectMode::kTimeForceStrokeCutoff);
}

TEST(DeckErrors, EjectorInUseNeedsItsPistonsAndLocation) {
  const std::string error = ErrorOf(std::string(kMinimalDeck) + "[ejector]\nmode = \"time\"\n");
  EXPECT_THAT(error,
              HasSubstr("deck.toml:14: ejector.x_fe_ft: required when ejector.mode is 'time'"));
  EXPECT_THAT(error,
              HasSubstr("ejector.forward.cutoff_s: required when ejector.mode is 'time' (Z_E1, "
                        "forward piston time of action, s)"));
  EXPECT_THAT(error, HasSubstr("ejector.aft.cutoff_s: required when ejector.mode is 'time'"));
  EXPECT_THAT(
      ErrorOf(std::string(kMinimalDeck) +
              "[ejector]\nmode = 2\nx_fe_ft = 3\nforward.cutoff_ft = 0.3\naft.cutoff_ft = 0\n"),
      HasSubstr("ejector.aft.cutoff_ft: must be > 0 (got 0)"));
}

TEST(DeckErrors, SyntaxErrorNamesTheLine) {
  const std::string error = ErrorOf("[store]\nweight_lb = 2000.0\nixx_slugft2 = = 3\n", "bad.toml");
  EXPECT_THAT(error, StartsWith("bad.toml:3: TOML syntax error: "));
  // A key defined twice is a TOML error too.
  EXPECT_THAT(ErrorOf("[store]\nweight_lb = 1\nweight_lb = 2\n", "dup.toml"),
              StartsWith("dup.toml:3: "));
}

TEST(DeckErrors, AllProblemsAreReportedTogetherInLineOrder) {
  std::string text = Replace(kMinimalDeck, "weight_lb = 2000.0", "weight_lb = -1.0");
  text = Replace(text, "ref_area_ft2 = 2.182", "ref_area_ft2 = 0");
  text = Replace(text, "mach = 0.95", "mach = 6");
  try {
    ParseDeckString(text, "deck.toml");
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    ASSERT_EQ(e.problems().size(), 3u) << e.what();
    EXPECT_EQ(std::string(e.what()),
              "deck.toml:2: store.weight_lb: must be > 0 (got -1)\n"
              "deck.toml:8: store.ref_area_ft2: must be > 0 (got 0)\n"
              "deck.toml:12: flight.mach: must be <= 5 (got 6)");
  }
}

TEST(DeckErrors, DerivedDefaultIsCheckedThroughItsSource) {
  // l2 and l3 default to l1: a bad l1 is one problem, not three.
  try {
    ParseDeckString(Replace(kMinimalDeck, "l1_ft = 1.667", "l1_ft = -1"), "deck.toml");
    FAIL() << "expected a DeckError";
  } catch (const DeckError& e) {
    ASSERT_EQ(e.problems().size(), 1u) << e.what();
    EXPECT_EQ(e.problems()[0].key, "store.l1_ft");
    EXPECT_EQ(e.problems()[0].line, 9);
  }
}

// ---------------------------------------------------------------------------
// Sample decks in data/decks.

const fs::path kDeckDir = fs::path(STORESEP_DATA_DIR) / "decks";
const fs::path kBaseDeck = kDeckDir / "finned_store_2000lb.toml";

std::vector<fs::path> SampleDecks() {
  std::vector<fs::path> decks;
  for (const auto& entry : fs::directory_iterator(kDeckDir)) {
    if (entry.path().extension() == ".toml") decks.push_back(entry.path());
  }
  std::sort(decks.begin(), decks.end());
  return decks;
}

TEST(DeckSamples, EveryDeckLoadsAloneOrLacksOnlyRequiredKeys) {
  const std::vector<fs::path> decks = SampleDecks();
  ASSERT_GE(decks.size(), 5u);
  for (const fs::path& path : decks) {
    SCOPED_TRACE(path.string());
    std::ifstream in(path);
    std::string first_line;
    std::getline(in, first_line);
    EXPECT_THAT(first_line, StartsWith("#"))
        << "a sample deck starts with a comment saying what it is";
    std::stringstream all;
    all << in.rdbuf();
    EXPECT_THAT(all.str() + first_line, HasSubstr("synthetic placeholder"));
    try {
      LoadDecks({path.string()});
    } catch (const DeckError& e) {
      // An override deck alone lacks the base deck's required keys, and nothing else.
      for (const DeckProblem& p : e.problems()) {
        EXPECT_THAT(p.message, StartsWith("required")) << p.Format();
      }
    }
  }
  EXPECT_NO_THROW(LoadDecks({kBaseDeck.string()}));
  EXPECT_NO_THROW(LoadDecks({(kDeckDir / "free_fall.toml").string()}));
}

TEST(DeckSamples, BaseDeckMergesWithEveryOverride) {
  for (const fs::path& path : SampleDecks()) {
    if (path == kBaseDeck) continue;
    SCOPED_TRACE(path.string());
    try {
      LoadDecks({kBaseDeck.string(), path.string()});
    } catch (const DeckError& e) {
      ADD_FAILURE() << e.what();
    }
  }
}

TEST(DeckSamples, FinnedStoreDeckHoldsThePublicCase) {
  const RunConfig c = LoadDecks({kBaseDeck.string()}).config;
  EXPECT_EQ(c.store.weight_lb, 2000.0);
  EXPECT_EQ(c.store.ixx_slugft2, 20.0);
  EXPECT_EQ(c.store.iyy_slugft2, 360.0);
  EXPECT_EQ(c.store.izz_slugft2, 360.0);
  EXPECT_EQ(c.flight.mach, 0.95);
  EXPECT_EQ(c.flight.altitude_ft, 26000.0);
  EXPECT_EQ(c.ejector.mode, EjectMode::kStroke);
  // Forward piston 0.59 ft forward of the cg, aft piston 1.08 ft aft of it
  // (the public stations, 1.2372 and 1.7462 m from the nose, to 0.01 ft;
  // tests/e2e/cli_test.cpp checks them against the SI figures).
  EXPECT_NEAR(c.store.x_cg_ft - c.ejector.x_fe_ft, 0.59, kRoundoff);
  EXPECT_NEAR(c.store.x_cg_ft - c.ejector.x_fe_ft - c.ejector.dx_ae_ft, -1.08, kRoundoff);
  EXPECT_EQ(c.ejector.forward.poly1_lb[0], 2400.0);
  EXPECT_EQ(c.ejector.aft.poly1_lb[0], 9600.0);
  EXPECT_EQ(c.integration.kint, 10);

  const RunConfig sea =
      LoadDecks({kBaseDeck.string(), (kDeckDir / "altitude_sea_level.toml").string()}).config;
  EXPECT_EQ(sea.flight.altitude_ft, 0.0);
  EXPECT_EQ(sea.flight.mach, 0.8);
  const RunConfig none =
      LoadDecks({kBaseDeck.string(), (kDeckDir / "no_ejectors.toml").string()}).config;
  EXPECT_EQ(none.ejector.mode, EjectMode::kNone);
  const RunConfig ff =
      LoadDecks({kBaseDeck.string(), (kDeckDir / "free_fall.toml").string()}).config;
  EXPECT_EQ(ff.ejector.mode, EjectMode::kNone);
  EXPECT_EQ(ff.store.cmq_per_rad, 0.0);
  EXPECT_EQ(ff.aero.closed_form.axial0, 0.0);
  EXPECT_EQ(ff.aero.closed_form.normal_alpha_per_rad, 0.0);
  EXPECT_EQ(ff.aero.closed_form.dalpha_carriage_deg, 0.0);
  EXPECT_EQ(ff.aero.closed_form.dpitch_carriage, 0.0);
}

// ---------------------------------------------------------------------------
// The `storesep deck` printout.

TEST(DeckReport, TabulatesTheStagingCalculations) {
  const std::string dive = (kDeckDir / "dive_45.toml").string();
  const Deck deck = LoadDecks({kBaseDeck.string(), dive});
  const std::string report = FormatDeckReport(deck);
  EXPECT_THAT(report, HasSubstr("1. " + kBaseDeck.string()));
  EXPECT_THAT(report, HasSubstr("2. " + dive));
  EXPECT_THAT(report, HasSubstr(deck.merged_toml));
  EXPECT_THAT(report, HasSubstr("dive_deg = 45.0"));
  // Mass m = 2000 / 32.174 and the weight components at gamma = 45, phi = 30 deg.
  EXPECT_THAT(report, HasSubstr("62.16199"));     // m, slug
  EXPECT_THAT(report, HasSubstr("1414.214"));     // W'_X = Wt sin 45
  EXPECT_THAT(report, HasSubstr("707.1068"));     // W'_Y = Wt cos 45 sin 30
  EXPECT_THAT(report, HasSubstr("1224.745"));     // W'_Z = Wt cos 45 cos 30
  EXPECT_THAT(report, HasSubstr("0.002777778"));  // 1 / I_YY in [I]^-1
  EXPECT_THAT(report, HasSubstr("0.59  "));       // X_E1
  EXPECT_THAT(report, HasSubstr("-1.08  "));      // X_E2
  EXPECT_THAT(report, HasSubstr("2400  "));       // F_E1,o
  EXPECT_THAT(report, HasSubstr("9600  "));       // F_E2,o
  EXPECT_THAT(report, HasSubstr("EJECT = 2 (stroke)"));
  EXPECT_THAT(report, HasSubstr("TOBODY_o = TME(nu, eta, omega, 1)"));
  EXPECT_THAT(report, HasSubstr("h'"));
  EXPECT_THAT(report, HasSubstr("T_A"));
  EXPECT_THAT(report, HasSubstr("rho_A"));
  EXPECT_THAT(report, HasSubstr("q_A"));
  EXPECT_THAT(report, HasSubstr("K_int"));
  EXPECT_THAT(report, HasSubstr("0.01  "));  // data cycle dt K_int = 0.001 * 10 s
}

// ---------------------------------------------------------------------------
// docs/deck-reference.md lists every key of the schema.

TEST(DeckReference, DocumentsEveryKey) {
  const fs::path doc = fs::path(STORESEP_DATA_DIR) / ".." / "docs" / "deck-reference.md";
  std::ifstream in(doc);
  ASSERT_TRUE(in) << doc;
  std::stringstream text;
  text << in.rdbuf();
  for (const std::string& key : DeckKeyPaths()) {
    EXPECT_THAT(text.str(), HasSubstr("`" + key + "`")) << "docs/deck-reference.md lacks " << key;
  }
}

// ---------------------------------------------------------------------------
// ValidateRunConfig on its own.

RunConfig ValidConfig() { return ParseDeckString(kMinimalDeck, "deck.toml").config; }

TEST(ConfigValidate, ValidConfigHasNoProblems) {
  EXPECT_THAT(ValidateRunConfig(ValidConfig()), ::testing::IsEmpty());
}

/// The single problem of config, which must start with key.
std::string OnlyProblem(const RunConfig& config, const std::string& key) {
  const std::vector<std::string> problems = ValidateRunConfig(config);
  EXPECT_EQ(problems.size(), 1u) << ::testing::PrintToString(problems);
  if (problems.empty()) return "";
  EXPECT_THAT(problems[0], StartsWith(key + " "));
  return problems[0];
}

TEST(ConfigValidate, EachRangeNamesItsKey) {
  RunConfig c = ValidConfig();
  c.flight.mach = 5.5;
  EXPECT_THAT(OnlyProblem(c, "flight.mach"), HasSubstr("must be <= 5"));
  c = ValidConfig();
  c.flight.altitude_ft = 70000.0;
  EXPECT_THAT(OnlyProblem(c, "flight.altitude_ft"), HasSubstr("must be within [0, 65800]"));
  c = ValidConfig();
  c.flight.dive_deg = -91.0;
  EXPECT_THAT(OnlyProblem(c, "flight.dive_deg"), HasSubstr("[-90, 90]"));
  c = ValidConfig();
  c.flight.bank_deg = 181.0;
  EXPECT_THAT(OnlyProblem(c, "flight.bank_deg"), HasSubstr("[-180, 180]"));
  c = ValidConfig();
  c.integration.dt_s = 0.2;
  EXPECT_THAT(OnlyProblem(c, "integration.dt_s"), HasSubstr("must be <= 0.1"));
  c = ValidConfig();
  c.integration.kint = 0;
  EXPECT_THAT(OnlyProblem(c, "integration.kint"), HasSubstr("must be >= 1"));
  c = ValidConfig();
  c.initial.t_s = 2.0;
  EXPECT_THAT(OnlyProblem(c, "termination.t_final_s"), HasSubstr("must be > initial.t_s"));
  c = ValidConfig();
  c.thrust.delay_s = -0.1;
  EXPECT_THAT(OnlyProblem(c, "thrust.delay_s"), HasSubstr("must be >= 0"));
  c = ValidConfig();
  c.integration.step = StepOption::kDoubleBoth;
  EXPECT_THAT(OnlyProblem(c, "integration.zstep_ft"),
              HasSubstr("must be > 0 when integration.step"));
  c = ValidConfig();
  c.aero.closed_form.decay_length_ft = 0.0;
  OnlyProblem(c, "aero.closed_form.decay_length_ft");
  c = ValidConfig();
  c.store.l3_ft = 0.0;
  OnlyProblem(c, "store.l3_ft");
  c = ValidConfig();
  c.ejector.mode = EjectMode::kTime;
  c.ejector.forward.cutoff = 0.05;
  EXPECT_THAT(OnlyProblem(c, "ejector.aft.cutoff_s"), HasSubstr("must be > 0 (got 0)"));
  c = ValidConfig();
  c.ejector.aft.poly2_lb[4] = std::nan("");
  EXPECT_THAT(OnlyProblem(c, "ejector.aft.poly2_lb[4]"), HasSubstr("must be finite"));
  c = ValidConfig();
  c.store.weight_lb = std::numeric_limits<double>::infinity();
  EXPECT_THAT(OnlyProblem(c, "store.weight_lb"), HasSubstr("must be finite (got inf)"));
}

TEST(ConfigValidate, InertiaMatrixMustBePositiveDefinite) {
  RunConfig c = ValidConfig();
  c.store.ixx_slugft2 = 1.0;
  c.store.iyy_slugft2 = 1.0;
  c.store.izz_slugft2 = 1.0;
  c.store.ixy_slugft2 = 2.0;
  EXPECT_THAT(
      OnlyProblem(c, "store.ixx_slugft2"),
      HasSubstr("store inertia matrix is not positive definite (principal moments -1, 1, 3"));
  c.store.ixy_slugft2 = 0.5;  // eigenvalues 0.5, 1, 1.5
  EXPECT_THAT(ValidateRunConfig(c), ::testing::IsEmpty());
}

// ---------------------------------------------------------------------------
// [rig] and [rig.prediction]: carried for storesep::rig, checked like any
// other table.

TEST(DeckRig, UnsetKeysStayUnsetAndSetOnesAreCarried) {
  const Deck plain = ParseDeckString(kMinimalDeck, "deck.toml");
  EXPECT_TRUE(plain.config.rig.setup.empty());
  EXPECT_TRUE(plain.config.rig.kinematics.empty());
  EXPECT_FALSE(plain.config.rig.noroll);
  EXPECT_FALSE(plain.config.rig.ip_mode);
  EXPECT_TRUE(plain.config.rig.prediction.mode.empty());
  EXPECT_FALSE(plain.config.rig.prediction.band);
  EXPECT_FALSE(plain.config.rig.prediction.hits_to_double);

  const Deck d = ParseDeckString(std::string(kMinimalDeck) +
                                     "[rig]\n"
                                     "kinematics = \"report\"\n"
                                     "noroll = 2\n"
                                     "ip_mode = 1\n"
                                     "[rig.prediction]\n"
                                     "mode = \"adaptive\"\n"
                                     "band = [0.1, 0.2, 0.3, 0.04, 0.5, 0.6]\n"
                                     "initial_interval_s = 0.02\n"
                                     "max_interval_s = 0.16\n"
                                     "min_interval_s = 0\n"
                                     "hits_to_double = 3\n",
                                 "deck.toml");
  const RigRunConfig& r = d.config.rig;
  EXPECT_EQ(r.kinematics, "report");
  EXPECT_EQ(r.noroll, 2);
  EXPECT_EQ(r.ip_mode, 1);
  EXPECT_EQ(r.prediction.mode, "adaptive");
  ASSERT_TRUE(r.prediction.band);
  EXPECT_EQ(*r.prediction.band, (std::array<double, 6>{0.1, 0.2, 0.3, 0.04, 0.5, 0.6}));
  EXPECT_EQ(r.prediction.initial_interval_s, 0.02);
  EXPECT_EQ(r.prediction.max_interval_s, 0.16);
  EXPECT_EQ(r.prediction.min_interval_s, 0.0);
  EXPECT_EQ(r.prediction.hits_to_double, 3);
  // The merged deck (what a record stores) keeps them.
  const Deck again = ParseDeckString(d.merged_toml, "merged.toml");
  EXPECT_EQ(again.config.rig.noroll, 2);
  EXPECT_EQ(*again.config.rig.prediction.band, *r.prediction.band);
}

TEST(DeckRig, MistakesNameTheFileLineAndKey) {
  const std::string deck = std::string(kMinimalDeck) + "[rig]\n";  // [rig] is line 14
  EXPECT_THAT(ErrorOf(deck + "norol = 1\n"),
              HasSubstr("deck.toml:15: rig.norol: unknown key 'norol'; did you mean 'noroll'?"));
  EXPECT_THAT(ErrorOf(deck + "noroll = 1.0\n"),
              HasSubstr("deck.toml:15: rig.noroll: expected an integer, got a float"));
  EXPECT_THAT(ErrorOf(deck + "noroll = 4\n"),
              HasSubstr("deck.toml:15: rig.noroll: must be 0, 1, 2 or 3 (App. L NOROLL; got 4)"));
  EXPECT_THAT(ErrorOf(deck + "ip_mode = 0\n"),
              HasSubstr("deck.toml:15: rig.ip_mode: must be 1, 2, 3 or 4 (got 0)"));
  EXPECT_THAT(ErrorOf(deck + "kinematics = \"exakt\"\n"),
              HasSubstr("deck.toml:15: rig.kinematics: must be 'exact' or 'report' (got 'exakt')"));
  // rig.prediction is a table (its mode is rig.prediction.mode).
  EXPECT_THAT(ErrorOf(deck + "prediction = \"adaptive\"\n"),
              HasSubstr("deck.toml:15: rig.prediction: expected a table [rig.prediction], got a "
                        "string"));
  const std::string pred = deck + "[rig.prediction]\n";  // line 15
  EXPECT_THAT(ErrorOf(pred + "mode = \"adaptve\"\n"),
              HasSubstr("deck.toml:16: rig.prediction.mode: must be 'fixed', 'adaptive' or 'model'"));
  EXPECT_THAT(ErrorOf(pred + "band = [0.1, 0.2]\n"),
              HasSubstr("deck.toml:16: rig.prediction.band: expected an array of exactly 6 "
                        "numbers (C_N, C_Y, C_A, C_l, C_m, C_n), got 2 elements"));
  EXPECT_THAT(ErrorOf(pred + "band = [0.1, 0.2, 0.0, 0.1, 0.1, 0.1]\n"),
              HasSubstr("deck.toml:16: rig.prediction.band[2]: must be > 0 (got 0)"));
  EXPECT_THAT(ErrorOf(pred + "hits_to_double = 0\n"),
              HasSubstr("deck.toml:16: rig.prediction.hits_to_double: must be >= 1 (got 0)"));
  EXPECT_THAT(ErrorOf(pred + "initial_interval_s = -0.01\n"),
              HasSubstr("deck.toml:16: rig.prediction.initial_interval_s: must be > 0"));
}

using DeckRigFiles = DeckFiles;

TEST_F(DeckRigFiles, TheSetupPathIsRelativeToTheDeckThatNamesIt) {
  fs::create_directories(dir_ / "decks");
  const std::string base = Write("base.toml", kMinimalDeck);
  const std::string over = Write("decks/over.toml", "[rig]\nsetup = \"../rig/setup.toml\"\n");
  const Deck d = LoadDecks({base, over});
  EXPECT_EQ(fs::path(d.config.rig.setup), (dir_ / "rig" / "setup.toml").lexically_normal());
}

}  // namespace
}  // namespace storesep::core
