// Sweep engine (sweep/sweep.hpp): study checks, case generation, the safety
// judgment against closed forms, thread-count invariance, journal and resume.
#include "storesep/sweep/sweep.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "storesep/core/closed_form_aero.hpp"
#include "storesep/core/units.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::sweep {
namespace {

using core::AeroSource;
using core::ClosedFormAero;
using core::Column;
using core::DegToRad;
using core::kGravity_fps2;
using core::kNumColumns;
using core::RunConfig;
using core::StoreConfig;
using core::TerminationKind;
using core::TrajectoryPoint;
using core::Vec3;

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::string kDecks = STORESEP_DATA_DIR "/decks/";

std::unique_ptr<AeroSource> ClosedForm(const RunConfig& c) {
  return std::make_unique<ClosedFormAero>(c.aero.closed_form);
}

class SweepTest : public storesep::testing::ScratchDirTest {
 protected:
  /// A study header over the given base decks (absolute paths).
  static std::string Header(const std::string& decks, int samples = 1, int seed = 1) {
    return "[study]\nname = \"t\"\ndecks = [" + decks + "]\nseed = " + std::to_string(seed) +
           "\nsamples = " + std::to_string(samples) + "\n";
  }
  static std::string FinnedStore() { return "\"" + kDecks + "finned_store_2000lb.toml\""; }
  static std::string FreeFall() { return "\"" + kDecks + "free_fall.toml\""; }

  /// The StudyError message of a study text; fails the test if none.
  std::string StudyErrorOf(const std::string& text) {
    try {
      ParseStudyString(text, Path("bad.toml"));
    } catch (const StudyError& e) {
      return e.what();
    }
    ADD_FAILURE() << "no StudyError for:\n" << text;
    return "";
  }

};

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

// ---------------------------------------------------------------------------
// Safety judgment.

TEST_F(SweepTest, FreeFallMissDistanceIsHalfGTSquared) {
  // Free fall from carriage: every store point drops g t^2 / 2 (Vol. II 3.8),
  // the least at the start of the clearance window.
  const double t_c = 0.25;
  const Study s = ParseStudyString(
      Header(FreeFall()) +
          "[[parameter]]\nkey = \"flight.dive_deg\"\nvalues = [0.0, 30.0, 60.0]\n"
          "[safety]\nclearance_ft = 1.0\nclearance_time_s = 0.25\nno_return = true\n"
          "[output]\ntrajectories = \"all\"\n",
      Path("s.toml"));
  CaseEvaluator ev(s, ClosedForm);
  for (std::int64_t i = 0; i < 3; ++i) {
    const CaseResult r = ev.Evaluate(i);
    const double expected = 0.5 * kGravity_fps2 * t_c * t_c;
    constexpr double kTol_ft = 1e-9;  // the verification cases hold free fall to roundoff
    EXPECT_NEAR(r.miss_distance_ft, expected, kTol_ft) << "case " << i;
    EXPECT_NEAR(r.t_closest_approach_s, t_c, 1e-12);
    EXPECT_NEAR(r.final_separation_ft, 0.5 * kGravity_fps2, kTol_ft);
    EXPECT_TRUE(r.safe()) << r.reason;  // 1.006 ft >= 1.0 ft, never rising
    // The dive tilts gravity in the flight axes: Z_F = g cos(gamma) t^2 / 2 at the end.
    const double gamma = DegToRad(CaseInputs(s, i)[0]);
    const std::size_t last = r.trajectory.size() - kNumColumns;
    EXPECT_NEAR(r.trajectory[last + static_cast<std::size_t>(Column::kZ)],
                0.5 * kGravity_fps2 * std::cos(gamma), kTol_ft);
  }
}

TEST_F(SweepTest, RiseTowardTheAircraftIsAReturn) {
  // Thrown up at 10 ft/s: the cg rises v^2 / (2 g) = 1.554 ft before it falls.
  const Study s = ParseStudyString(
      Header(FreeFall()) +
          "[[parameter]]\nkey = \"initial.w_fps\"\nvalues = [-10.0, 0.0]\n"
          "[safety]\nclearance_ft = 2.0\nclearance_time_s = 0.5\nno_return = true\n",
      Path("s.toml"));
  CaseEvaluator ev(s, ClosedForm);
  const CaseResult up = ev.Evaluate(0);
  EXPECT_EQ(up.failed, kFailReturn | kFailClearance) << up.reason;
  EXPECT_STREQ(CaseStatusName(up.failed), "clearance");
  EXPECT_THAT(up.reason, HasSubstr("the cg rose 1.554 ft back toward the aircraft"));
  // It passes carriage level again at 2 v / g = 0.622 s: the miss distance is
  // the least |Z| = |-v t + g t^2 / 2| on the data points (every 10 ms) from 0.5 s.
  double least = std::numeric_limits<double>::infinity(), t_least = 0.0;
  for (int k = 50; k <= 100; ++k) {
    const double t = 0.01 * k, z = std::abs(-10.0 * t + 0.5 * kGravity_fps2 * t * t);
    if (z < least) least = z, t_least = t;
  }
  EXPECT_NEAR(up.miss_distance_ft, least, 1e-9);
  EXPECT_NEAR(up.t_closest_approach_s, t_least, 1e-12);
  const CaseResult dropped = ev.Evaluate(1);
  EXPECT_TRUE(dropped.safe()) << dropped.reason;
}

TEST_F(SweepTest, JudgeMeasuresBoxesAndAttitudes) {
  SafetyCriteria c;
  c.clearance_ft = 0.6;
  c.store_radius_ft = 0.25;
  c.aircraft.push_back({"wing", Vec3(-10, -1, -3), Vec3(10, 1, -1)});  // 1 ft above the cg
  c.max_pitch_deg = 10.0;
  StoreConfig store;
  store.x_cg_ft = 4.0;
  store.length_ft = 10.0;  // nose at X_P = +4, tail at -6 at carriage
  SafetyJudge judge(c, store);
  TrajectoryPoint p;
  p[Column::kT] = 0.1;
  p[Column::kZP] = p[Column::kNoseZP] = p[Column::kTailZP] = 0.5;  // straight down 0.5 ft
  judge.Add(p);
  p = TrajectoryPoint{};
  p[Column::kT] = 0.2;
  p[Column::kZP] = 0.2;
  p[Column::kNoseZP] = -0.3;  // nose up 0.3 ft: 0.7 ft from the wing's lower face
  p[Column::kTailZP] = 0.7;
  p[Column::kThetaP] = -12.5;
  judge.Add(p);
  CaseResult r;
  judge.Finish({TerminationKind::kEndTime, "end", 0.2}, &r);
  EXPECT_NEAR(r.miss_distance_ft, 0.7 - 0.25, 1e-12);
  EXPECT_DOUBLE_EQ(r.t_closest_approach_s, 0.2);
  EXPECT_DOUBLE_EQ(r.peak_pitch_deg, -12.5);
  EXPECT_EQ(r.failed, kFailClearance | kFailAttitude);
  EXPECT_THAT(r.reason, HasSubstr("pitch passed 10.00 deg at t = 0.2000 s"));
}

// ---------------------------------------------------------------------------
// Running: thread counts, the journal and resume.

// The safety limits sit inside the sample store's spread over these draws
// (closed form: clearance at 0.3 s 1.8-2.8 ft, peak pitch 16-27 deg), so
// that the study mixes safe and unsafe cases.
std::string MonteCarlo(const std::string& decks, int samples) {
  return "[study]\nname = \"mc\"\ndecks = [" + decks + "]\nseed = 7\nsamples = " +
         std::to_string(samples) +
         "\n[[parameter]]\nkey = \"ejector.forward.poly1_lb[0]\"\ndistribution = \"normal\"\n"
         "mean = 2400.0\nsd = 600.0\nmin = 0.0\n"
         "[[parameter]]\nkey = \"store.cmq_per_rad\"\ndistribution = \"uniform\"\n"
         "low = 0.5\nhigh = 1.5\nrelative = true\n"
         "[[parameter]]\nkey = \"flight.aircraft_alpha_deg\"\ndistribution = \"uniform\"\n"
         "low = -4.0\nhigh = 8.0\n"
         "[safety]\nclearance_ft = 2.0\nclearance_time_s = 0.3\nmax_pitch_deg = 25.0\n"
         "no_return = true\n[output]\ntrajectories = \"failing\"\ncases = [3]\n";
}

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void ExpectSameCases(const SweepTable& a, const SweepTable& b) {
  ASSERT_EQ(a.cases.size(), b.cases.size());
  for (std::size_t i = 0; i < a.cases.size(); ++i) {
    const CaseResult &x = a.cases[i], &y = b.cases[i];
    EXPECT_EQ(x.case_index, y.case_index);
    EXPECT_EQ(x.inputs, y.inputs);
    EXPECT_EQ(x.failed, y.failed);
    EXPECT_EQ(x.reason, y.reason);
    // Bitwise: the same case runs the same floating-point operations.
    EXPECT_EQ(x.miss_distance_ft, y.miss_distance_ft) << "case " << x.case_index;
    EXPECT_EQ(x.peak_pitch_deg, y.peak_pitch_deg);
    EXPECT_EQ(x.trajectory, y.trajectory);
  }
}

TEST_F(SweepTest, ResultsDoNotDependOnThreadCount) {
  const Study s = ParseStudyString(MonteCarlo(FinnedStore(), 48), Path("mc.toml"));
  SweepOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const SweepRunSummary r1 = RunSweep(s, ClosedForm, Path("one.h5"), one);
  const SweepRunSummary r2 = RunSweep(s, ClosedForm, Path("two.h5"), two);
  EXPECT_EQ(r1.run, 48);
  EXPECT_EQ(r2.threads, 2);
  EXPECT_FALSE(fs::exists(JournalDir(Path("one.h5"))));  // merged and removed
  const SweepTable a = ReadSweepFile(Path("one.h5")), b = ReadSweepFile(Path("two.h5"));
  ExpectSameCases(a, b);
  EXPECT_EQ(Bytes(Path("one.h5")), Bytes(Path("two.h5")));
  // The study mixes outcomes, and kept trajectories are the failing and the selected.
  int unsafe = 0;
  for (const CaseResult& c : a.cases) {
    unsafe += c.safe() ? 0 : 1;
    EXPECT_EQ(!c.trajectory.empty(), !c.safe() || c.case_index == 3) << c.case_index;
  }
  EXPECT_GT(unsafe, 0);
  EXPECT_LT(unsafe, 48);
}

TEST_F(SweepTest, KilledSweepResumesToTheSameFile) {
  const Study s = ParseStudyString(MonteCarlo(FinnedStore(), 30), Path("mc.toml"));
  SweepOptions two;
  two.threads = 2;
  RunSweep(s, ClosedForm, Path("whole.h5"), two);

  // Interrupted: 12 cases done by "rank 1" of an earlier run, then a record
  // torn by the kill.
  const std::string dir = JournalDir(Path("part.h5"));
  PrepareJournal(s, dir);
  std::vector<std::int64_t> first = CasesToRun(ReadJournal(s, dir), 0, 1);
  first.resize(12);
  SweepOptions rank1 = two;
  rank1.rank = 1;
  EXPECT_EQ(RunCases(s, ClosedForm, first, dir, rank1).run, 12);
  const std::string torn = dir + "/rank-1.bin";
  const std::string bytes = Bytes(torn);
  std::ofstream(torn, std::ios::app | std::ios::binary) << bytes.substr(0, bytes.size() / 20);
  const std::vector<bool> done = ReadJournal(s, dir);
  EXPECT_EQ(std::count(done.begin(), done.end(), true), 12);

  const SweepRunSummary rest = RunSweep(s, ClosedForm, Path("part.h5"), two);
  EXPECT_EQ(rest.run, 18);  // only the remaining cases
  ExpectSameCases(ReadSweepFile(Path("whole.h5")), ReadSweepFile(Path("part.h5")));
  EXPECT_EQ(Bytes(Path("whole.h5")), Bytes(Path("part.h5")));
}

TEST_F(SweepTest, JournalOfAnotherStudyIsRefused) {
  const Study a = ParseStudyString(MonteCarlo(FinnedStore(), 4), Path("mc.toml"));
  const Study b = ParseStudyString(MonteCarlo(FinnedStore(), 5), Path("mc.toml"));
  PrepareJournal(a, Path("j"));
  try {
    PrepareJournal(b, Path("j"));
    FAIL() << "no StudyError";
  } catch (const StudyError& e) {
    EXPECT_THAT(e.what(), HasSubstr("belongs to another study"));
  }
}

}  // namespace
}  // namespace storesep::sweep
