// End-to-end tests of the step chosen by a tolerance (issue 16, point 2;
// docs/integration.md, "The step chosen by a tolerance"): on every sample
// deck, with both samplings, the chosen step's final position and attitude
// errors against CVODE at rtol 1e-12 stay within the tolerance, as
// `crosscheck` measures them; `run` records the choice; bad settings exit 2.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <regex>
#include <string>
#include <vector>

#include "storesep/core/record.hpp"
#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace {

using ::testing::HasSubstr;
using storesep::testing::CliResult;
using storesep::testing::Storesep;

std::string Deck(const std::string& name) { return std::string(STORESEP_DATA_DIR) + "/decks/" + name; }

/// A number of the JSON object "tolerance" (the crosscheck's --json).
double ToleranceField(const std::string& json, const std::string& key) {
  const std::regex re("\"tolerance\":\\{[^}]*\"" + key + "\":([-0-9.eE+]+)");
  std::smatch m;
  if (!std::regex_search(json, m, re)) {
    ADD_FAILURE() << "no tolerance." << key << " in " << json.substr(0, 400);
    return 1e300;
  }
  return std::strtod(m[1].str().c_str(), nullptr);
}

class ToleranceCliTest : public storesep::testing::ScratchDirTest {
 protected:
  static std::string ReadText(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
};

TEST_F(ToleranceCliTest, TheChosenStepMeetsItsToleranceOnEverySampleDeck) {
  const std::vector<std::string> decks = {
      Deck("free_fall.toml"),
      Deck("finned_store_2000lb.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("altitude_sea_level.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("captive_noroll.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("carriage_ejectors.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("dive_45.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("ejector_plane.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("no_ejectors.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("pivot_tank.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("pullup_2g.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("rail_missile.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("wing_pylon_field.toml"),
      Deck("finned_store_2000lb.toml") + " " + Deck("wing_pylon_tabulated.toml")};
  struct Tolerance {
    const char* sampling;
    double ft, deg;
  };
  for (const Tolerance& t : {Tolerance{"data_cycle", 1e-4, 1e-3}, Tolerance{"continuous", 1e-4, 1e-3},
                             Tolerance{"continuous", 1e-6, 1e-5}}) {
    const std::string overlay = Write(
        "tolerance.toml", "[integration]\nsampling = \"" + std::string(t.sampling) +
                              "\"\ntolerance_ft = " + std::to_string(t.ft) +
                              "\ntolerance_deg = " + std::to_string(t.deg) + "\n");
    for (const std::string& deck : decks) {
      const CliResult r = Storesep("crosscheck " + deck + " " + overlay + " --json");
      ASSERT_NE(r.exit_code, 2) << deck << "\n" << r.output;
      EXPECT_THAT(r.output, HasSubstr("\"holds\":true")) << deck << " " << t.sampling;
      EXPECT_LE(ToleranceField(r.output, "final_ft"), t.ft) << deck << " " << t.sampling;
      EXPECT_LE(ToleranceField(r.output, "final_deg"), t.deg) << deck << " " << t.sampling;
      // The claim is against a reference at rtol 1e-12 whatever --rtol says.
      EXPECT_THAT(r.output, HasSubstr("rtol 1e-12")) << deck;
    }
  }
}

TEST_F(ToleranceCliTest, RunRecordsTheChosenStep) {
  const std::string overlay =
      Write("tolerance.toml", "[integration]\nsampling = \"continuous\"\ntolerance_ft = 1e-5\n");
  const CliResult r =
      Storesep("run " + Deck("finned_store_2000lb.toml") + " " + overlay + " -o " + Path("t.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("chosen by the tolerance"));
  const storesep::core::TrajectoryRecord record = storesep::core::ReadTrajectoryRecord(Path("t.h5"));
  std::string settings;
  for (const auto& [key, value] : record.header.integrator) settings += key + "=" + value + " ";
  EXPECT_THAT(settings, HasSubstr("dt_chosen_by=tolerance "));
  EXPECT_THAT(settings, HasSubstr("tolerance_ft=1.0000000000000001e-05"));
  EXPECT_THAT(settings, HasSubstr("predicted_error_ft="));
  EXPECT_THAT(settings, ::testing::Not(HasSubstr("dt_s=0.001 ")));  // not the deck's
  // The record's own cross-check re-integrates it on the chosen step.
  const CliResult check = Storesep("crosscheck " + Path("t.h5"));
  EXPECT_EQ(check.exit_code, 0) << check.output;
}

// A sweep chooses the step once, on its decks' own case, and runs every case
// on it: the sample study's verdicts are those of its deck's 1-ms step.
TEST_F(ToleranceCliTest, ASweepRunsEveryCaseOnTheStepChosenOnce) {
  const std::string study = ReadText(std::string(STORESEP_DATA_DIR) + "/studies/envelope_mach_altitude.toml");
  const std::string decks = "\"" + Deck("finned_store_2000lb.toml") + "\", \"" +
                            Deck("wing_pylon_field.toml") + "\"";
  const std::string tolerance = Write(
      "tol.toml", "[integration]\nsampling = \"continuous\"\ntolerance_ft = 1e-4\n");
  auto with_decks = [&](const std::string& list) {
    std::string text = study;
    const std::string from = "\"../decks/finned_store_2000lb.toml\", \"../decks/wing_pylon_field.toml\"";
    const std::size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos);
    return text.replace(at, from.size(), list);
  };
  const CliResult plain = Storesep("sweep " + Write("plain.toml", with_decks(decks)) + " -o " + Path("p.h5"));
  const CliResult chosen = Storesep("sweep " + Write("tol_study.toml", with_decks(decks + ", \"" + tolerance + "\"")) +
                                    " -o " + Path("t.h5"));
  ASSERT_EQ(plain.exit_code, 0) << plain.output;
  ASSERT_EQ(chosen.exit_code, 0) << chosen.output;
  const auto verdicts = [](const std::string& out) { return out.substr(out.find("60 cases")); };
  EXPECT_THAT(verdicts(chosen.output), HasSubstr("49 safe, 11 unsafe"));
  EXPECT_THAT(verdicts(plain.output), HasSubstr("49 safe, 11 unsafe"));
}

TEST_F(ToleranceCliTest, BadSettingsExitTwoNamingTheKey) {
  const struct {
    const char* text;
    const char* says;
  } cases[] = {
      {"[integration]\ntolerance_ft = 0\n", "integration.tolerance_ft"},
      {"[integration]\ntolerance_ft = 1e-12\n", "must be in [1e-08, 1]"},
      {"[integration]\ntolerance_deg = 20\n", "integration.tolerance_deg"},
      {"[integration]\ntolerance_ft = 1e-4\nstep = \"double_both\"\nzstep_ft = 1\n", "STEP"},
      {"[integration]\ntolerance_ft = 1e-4\nmethod = \"cvode_adams\"\n", "integration.rtol"},
  };
  for (const auto& c : cases) {
    const std::string overlay = Write("bad.toml", c.text);
    const CliResult r =
        Storesep("run " + Deck("finned_store_2000lb.toml") + " " + overlay + " -o " + Path("b.h5"));
    EXPECT_EQ(r.exit_code, 2) << c.text << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.says)) << c.text;
  }
}

}  // namespace
