// End-to-end tests of `storesep crosscheck`: exit 0 within budget, 1 budget
// exceeded, 2 bad input; the text table, --json, --study and the record mode.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

using Result = storesep::testing::CliResult;
using storesep::testing::Storesep;

class CrosscheckCliTest : public storesep::testing::ScratchDirTest {
 protected:
  static std::string Deck(const std::string& name) {
    return std::string(STORESEP_DATA_DIR) + "/decks/" + name;
  }
  static std::string Smooth() {
    return Deck("finned_store_2000lb.toml") + " " + Deck("no_ejectors.toml");
  }
};

TEST_F(CrosscheckCliTest, WithinBudgetExitsZeroWithATablePerState) {
  const Result r = Storesep("crosscheck " + Smooth());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("WITHIN BUDGET"));
  EXPECT_THAT(r.output, HasSubstr("reference: cvode_adams, rtol 1e-10"));
  for (const char* state : {"x_ft", "y_ft", "z_ft", "psi_deg", "theta_deg", "phi_deg", "u_fps",
                            "v_fps", "w_fps", "p_degps", "q_degps", "r_degps"}) {
    EXPECT_THAT(r.output, HasSubstr(std::string("  ") + state)) << state;
  }
}

TEST_F(CrosscheckCliTest, SampleDeckWithEjectorsIsWithinItsStepAllowance) {
  const Result r = Storesep("crosscheck " + Deck("finned_store_2000lb.toml") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"mode\":\"deck\""));
  EXPECT_THAT(r.output, HasSubstr("\"within_budget\":true"));
  EXPECT_THAT(r.output, HasSubstr("\"events\":[{\"t_s\":"));
  EXPECT_THAT(r.output, HasSubstr("\"column\":\"z_ft\",\"unit\":\"ft\",\"max_abs\":"));
  EXPECT_THAT(r.output, HasSubstr("\"study\":null"));
}

TEST_F(CrosscheckCliTest, BudgetExceededExitsOne) {
  // A stiff pitching moment integrated with a 10-ms step.
  const std::string coarse = Write(
      "coarse.toml",
      "[integration]\ndt_s = 0.01\nkint = 1\n[aero.closed_form]\npitch_alpha_per_rad = -30.0\n");
  const Result text = Storesep("crosscheck " + Smooth() + " " + coarse);
  EXPECT_EQ(text.exit_code, 1) << text.output;
  EXPECT_THAT(text.output, HasSubstr("BUDGET EXCEEDED"));
  EXPECT_THAT(text.output, HasSubstr("EXCEEDED"));
  const Result json = Storesep("crosscheck " + Smooth() + " " + coarse + " --json");
  EXPECT_EQ(json.exit_code, 1) << json.output;
  EXPECT_THAT(json.output, HasSubstr("\"within_budget\":false"));
}

TEST_F(CrosscheckCliTest, StudyAndScatterOptions) {
  const Result r = Storesep("crosscheck " + Smooth() + " --study --scatter 0.01 --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"scatter\":0.01"));
  EXPECT_THAT(r.output, HasSubstr("\"observed_order\":[{"));
  EXPECT_THAT(r.output, HasSubstr("\"dt_s\":0.000125"));
  const Result text = Storesep("crosscheck " + Smooth() + " --study");
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_THAT(text.output, HasSubstr("Convergence study"));
}

TEST_F(CrosscheckCliTest, RecordModeReintegratesTheRecordedCoefficients) {
  const std::string every = Write("every.toml", "[integration]\nrecord_every_step = true\n");
  const Result run = Storesep("run " + Smooth() + " " + every + " -o " + Path("r.h5"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Result r = Storesep("crosscheck " + Path("r.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("\"mode\":\"record\""));
  EXPECT_THAT(r.output, HasSubstr("\"interpolation\":{\"method\":"));
  EXPECT_THAT(r.output, HasSubstr("\"within_budget\":true"));
  const Result text = Storesep("crosscheck " + Path("r.h5"));
  ASSERT_EQ(text.exit_code, 0) << text.output;
  EXPECT_THAT(text.output, HasSubstr("crosscheck (record)"));
  EXPECT_THAT(text.output, HasSubstr("leave-one-out"));
}

TEST_F(CrosscheckCliTest, BadInputExitsTwo) {
  // A deck error names file and key; nothing runs.
  const std::string bad = Write("bad.toml", "[integration]\nmethod = \"euler\"\n");
  const Result deck = Storesep("crosscheck " + Smooth() + " " + bad);
  EXPECT_EQ(deck.exit_code, 2) << deck.output;
  EXPECT_THAT(deck.output, HasSubstr("bad.toml:2: integration.method"));
  // A missing file, a record mixed with decks, --study on a record, a file
  // that is not a record, a bad option value.
  EXPECT_EQ(Storesep("crosscheck " + Path("missing.toml")).exit_code, 2);
  const std::string fake = Write("fake.h5", "not hdf5\n");
  const Result mixed = Storesep("crosscheck " + Deck("finned_store_2000lb.toml") + " " + fake);
  EXPECT_EQ(mixed.exit_code, 2) << mixed.output;
  EXPECT_THAT(mixed.output, HasSubstr("decks or one record"));
  const Result study = Storesep("crosscheck " + fake + " --study");
  EXPECT_EQ(study.exit_code, 2) << study.output;
  EXPECT_THAT(study.output, HasSubstr("--study applies to decks"));
  const Result not_record = Storesep("crosscheck " + fake);
  EXPECT_EQ(not_record.exit_code, 2) << not_record.output;
  EXPECT_THAT(not_record.output, HasSubstr("fake.h5"));
  EXPECT_EQ(Storesep("crosscheck " + Smooth() + " --scatter -1").exit_code, 2);
  EXPECT_EQ(Storesep("crosscheck " + Smooth() + " --rtol 0.5").exit_code, 2);
}

}  // namespace
