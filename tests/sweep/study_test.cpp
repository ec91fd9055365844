// Sweep studies (sweep/study.hpp): a malformed study fails before anything
// runs, naming the key; case generation (the grid, the seeded draws, the case
// decks).
#include "storesep/sweep/study.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "sweep/fixtures.hpp"

namespace storesep::sweep {
namespace {

using ::testing::HasSubstr;
using storesep::testing::SweepTest;

// ---------------------------------------------------------------------------
// A malformed study fails before anything runs, naming the key.

TEST_F(SweepTest, UnknownParameterNamesKeyAndLine) {
  const std::string msg = StudyErrorOf(Header(FinnedStore()) +
                                       "[[parameter]]\nkey = \"flight.mahc\"\nvalues = [0.8]\n");
  EXPECT_THAT(msg, HasSubstr("bad.toml:6: parameter flight.mahc: unknown parameter"));
}

TEST_F(SweepTest, EmptyRangesAreRefused) {
  EXPECT_THAT(StudyErrorOf(Header(FinnedStore()) +
                           "[[parameter]]\nkey = \"flight.mach\"\nvalues = []\n"),
              HasSubstr("parameter flight.mach.values: empty range"));
  EXPECT_THAT(StudyErrorOf(Header(FinnedStore()) +
                           "[[parameter]]\nkey = \"flight.mach\"\n"
                           "range = { from = 0.9, to = 0.5, step = 0.1 }\n"),
              HasSubstr("parameter flight.mach.range: empty range"));
  EXPECT_THAT(StudyErrorOf(Header(FinnedStore()) +
                           "[[parameter]]\nkey = \"flight.mach\"\n"
                           "range = { from = 0.5, to = 0.9, count = 0 }\n"),
              HasSubstr("parameter flight.mach.range: empty range"));
}

TEST_F(SweepTest, BadDistributionsAreRefused) {
  const std::string h = Header(FinnedStore(), 10) + "[[parameter]]\nkey = \"flight.mach\"\n";
  EXPECT_THAT(StudyErrorOf(h + "distribution = \"uniform\"\nlow = 0.9\nhigh = 0.5\n"),
              HasSubstr("parameter flight.mach.distribution: bad distribution: uniform needs low < high"));
  EXPECT_THAT(StudyErrorOf(h + "distribution = \"normal\"\nmean = 0.9\nsd = -1.0\n"),
              HasSubstr("bad distribution: normal needs mean and sd > 0"));
  EXPECT_THAT(StudyErrorOf(h + "distribution = \"gamma\"\nmean = 0.9\nsd = 1.0\n"),
              HasSubstr("bad distribution 'gamma'"));
  // A window 10 sd from the mean holds about 1e-23 of the probability.
  EXPECT_THAT(StudyErrorOf(h + "distribution = \"normal\"\nmean = 0.9\nsd = 0.01\nmin = 1.0\n"),
              HasSubstr("[min, max] holds"));
}

TEST_F(SweepTest, ValueTheDeckRefusesNamesTheParameter) {
  const std::string msg = StudyErrorOf(Header(FinnedStore()) +
                                       "[[parameter]]\nkey = \"store.weight_lb\"\n"
                                       "values = [2000.0, -5.0]\n");
  EXPECT_THAT(msg, HasSubstr("parameter store.weight_lb: the deck refuses the value -5"));
  EXPECT_THAT(msg, HasSubstr("store.weight_lb"));
}

TEST_F(SweepTest, UnknownStudyKeysAreRefused) {
  EXPECT_THAT(StudyErrorOf(Header(FinnedStore()) + "[safety]\nclearence_ft = 1.0\n"),
              HasSubstr("safety.clearence_ft: unknown key"));
  EXPECT_THAT(StudyErrorOf(Header(FinnedStore()) + "[safety]\nclearance_ft = 1.0\n"),
              HasSubstr("safety.clearance_time_s: required"));
}

// ---------------------------------------------------------------------------
// Case generation.

TEST_F(SweepTest, GridIsRowMajorTimesSamples) {
  const Study s = ParseStudyString(
      Header(FinnedStore(), 2) +
          "[[parameter]]\nkey = \"flight.mach\"\nrange = { from = 0.6, to = 0.9, count = 4 }\n"
          "[[parameter]]\nkey = \"flight.altitude_ft\"\nvalues = [1000, 2000, 3000]\n",
      Path("s.toml"));
  EXPECT_EQ(s.grid_points, 12);
  EXPECT_EQ(s.case_count, 24);
  // Case 2k and 2k+1 are the two draws at grid point k; altitude varies fastest.
  EXPECT_EQ(CaseInputs(s, 0), (std::vector<double>{0.6, 1000.0}));
  EXPECT_EQ(CaseInputs(s, 1), (std::vector<double>{0.6, 1000.0}));
  EXPECT_EQ(CaseInputs(s, 5), (std::vector<double>{0.6, 3000.0}));
  EXPECT_EQ(CaseInputs(s, 23), (std::vector<double>{0.9, 3000.0}));
  // Integer grid values go into the deck as TOML integers; the deck reads them.
  EXPECT_EQ(CaseOverrideToml(s, CaseInputs(s, 9)), "flight.mach = 0.7\nflight.altitude_ft = 2000\n");
  EXPECT_DOUBLE_EQ(CaseDeck(s, 9, CaseInputs(s, 9)).config.flight.altitude_ft, 2000.0);
}

TEST_F(SweepTest, DrawsAreDeterministicAndHaveTheirMoments) {
  constexpr int kSamples = 20000;
  const Study s = ParseStudyString(
      Header(FinnedStore(), kSamples, 42) +
          "[[parameter]]\nkey = \"store.cmq_per_rad\"\ndistribution = \"uniform\"\n"
          "low = 0.5\nhigh = 1.5\nrelative = true\n"
          "[[parameter]]\nkey = \"ejector.forward.poly1_lb[0]\"\ndistribution = \"normal\"\n"
          "mean = 2400.0\nsd = 240.0\nmin = 2000.0\nmax = 3600.0\n",
      Path("s.toml"));
  double sum_u = 0.0, sum_u2 = 0.0;
  for (int i = 0; i < kSamples; ++i) {
    const std::vector<double> in = CaseInputs(s, i);
    ASSERT_EQ(in, CaseInputs(s, i));  // a pure function of the case index
    const double u = in[0] / -40.0;   // the base deck's C_m_q is -40 1/rad
    ASSERT_GE(u, 0.5);
    ASSERT_LT(u, 1.5);
    ASSERT_GE(in[1], 2000.0);
    ASSERT_LE(in[1], 3600.0);
    sum_u += u;
    sum_u2 += u * u;
  }
  // U(0.5, 1.5): mean 1, variance 1/12. The mean of 20,000 draws has standard
  // deviation sqrt(1/12 / 20000) = 0.0020; 5 of them bound a false failure at 6e-7.
  const double mean = sum_u / kSamples;
  EXPECT_NEAR(mean, 1.0, 5 * std::sqrt(1.0 / 12.0 / kSamples));
  EXPECT_NEAR(sum_u2 / kSamples - mean * mean, 1.0 / 12.0, 0.005);
  // Another seed gives other draws.
  const Study other = ParseStudyString(
      Header(FinnedStore(), kSamples, 43) + s.text.substr(s.text.find("[[parameter]]")),
      Path("s.toml"));
  EXPECT_NE(CaseInputs(s, 0), CaseInputs(other, 0));
  // The array element is set, its neighbours kept from the base deck.
  EXPECT_EQ(CaseDeck(s, 3, CaseInputs(s, 3)).config.ejector.forward.poly1_lb[0], CaseInputs(s, 3)[1]);
}

}  // namespace
}  // namespace storesep::sweep
