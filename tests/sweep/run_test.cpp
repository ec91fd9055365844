// Running sweeps (sweep/run.hpp, journal.hpp, result_file.hpp): results and
// result files that do not depend on the thread count, a killed sweep that
// resumes to the same file, a journal of another study refused.
#include "storesep/sweep/run.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/journal.hpp"
#include "storesep/sweep/result_file.hpp"
#include "storesep/sweep/study.hpp"
#include "sweep/fixtures.hpp"

namespace storesep::sweep {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using storesep::testing::ClosedForm;
using storesep::testing::SweepTest;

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
