// The memory estimate of a study's result arrays (sweep/study.hpp,
// StudyMemoryEstimate_MiB; issue 18 point 2, bounded work).
#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <string>

#include "storesep/core/trajectory_point.hpp"
#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/study.hpp"
#include "sweep/fixtures.hpp"

namespace storesep::sweep {
namespace {

using ::testing::HasSubstr;
using storesep::testing::SweepTest;

constexpr double kMiB = 1024.0 * 1024.0;

class StudyMemory : public SweepTest {
 protected:
  /// 12 cases (a 3-value grid, 4 draws) keeping `trajectories`.
  Study Twelve(const std::string& output) {
    return ParseStudyString(Header(FinnedStore(), 4) +
                                "[[parameter]]\nkey = \"flight.mach\"\nvalues = [0.6, 0.7, 0.8]\n"
                                "[[parameter]]\nkey = \"store.cmq_per_rad\"\n"
                                "distribution = \"uniform\"\nlow = -300.0\nhigh = -100.0\n" +
                                output,
                            Path("s.toml"));
  }
};

// Each kept trajectory adds its points x the record's columns of 8 bytes;
// with "none" only the selected cases keep theirs.
TEST_F(StudyMemory, KeptTrajectoriesAddEightBytesAValueOfEachPoint) {
  const double points = 101.0;
  const double trajectory_mib = points * static_cast<double>(core::kNumColumns) * 8.0 / kMiB;
  const Study all = Twelve("[output]\ntrajectories = \"all\"\n");
  const Study failing = Twelve("");
  const Study none = Twelve("[output]\ntrajectories = \"none\"\n");
  const Study two = Twelve("[output]\ntrajectories = \"none\"\ncases = [0, 11]\n");
  ASSERT_EQ(all.case_count, 12);
  const double rows = StudyMemoryEstimate_MiB(none, points);
  EXPECT_GT(rows, 12.0 * sizeof(CaseResult) / kMiB);  // at least the case results themselves
  EXPECT_DOUBLE_EQ(StudyMemoryEstimate_MiB(all, points) - rows, 12.0 * trajectory_mib);
  EXPECT_DOUBLE_EQ(StudyMemoryEstimate_MiB(failing, points), StudyMemoryEstimate_MiB(all, points));
  EXPECT_DOUBLE_EQ(StudyMemoryEstimate_MiB(two, points) - rows, 2.0 * trajectory_mib);
}

// The limit is checked as the study is read, at the points the decks record:
// the 2000-lb store's 1-s run at dt 0.001 s, a point every 10 steps, and a
// longer t_final_s in a case raises it.
TEST_F(StudyMemory, AStudyBeyondItsLimitIsRefusedNamingTheEstimateAndTheLimit) {
  const std::string grid = "[[parameter]]\nkey = \"termination.t_final_s\"\nvalues = [0.5, 4.0]\n"
                           "[output]\ntrajectories = \"all\"\n";
  const std::string head = Header(FinnedStore());
  const Study ok = ParseStudyString(head + grid, Path("ok.toml"));
  const double estimate = StudyMemoryEstimate_MiB(ok, 401.0);
  const std::string limit = "max_memory_mb = " + std::to_string(estimate * 0.99) + "\n";
  const std::string msg = StudyErrorOf(head + limit + grid);
  EXPECT_THAT(msg, HasSubstr("study.max_memory_mb"));
  EXPECT_THAT(msg, HasSubstr("2 cases, 2 kept trajectories of up to 401 points"));
  EXPECT_THAT(msg, HasSubstr(fmt::format("an estimated {:.6g} MiB", estimate)));
  const std::string enough = "max_memory_mb = " + std::to_string(estimate * 1.01) + "\n";
  EXPECT_NO_THROW(ParseStudyString(head + enough + grid, Path("enough.toml")));
}

}  // namespace
}  // namespace storesep::sweep
