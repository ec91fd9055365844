// End-to-end tests of `storesep sweep` (issue 9): a Monte Carlo study against
// the analytic wing/pylon field, and one against a model fitted by `storesep
// fit`, give the same per-case results with 1 thread, 2 threads and 2 MPI
// ranks; a killed sweep resumes to the file of an uninterrupted run; a
// malformed study fails before any case runs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "storesep/flowfield/grid_set.hpp"
#include "storesep/sweep/journal.hpp"
#include "storesep/sweep/result_file.hpp"
#include "storesep/sweep/study.hpp"
#include "support/cli.hpp"
#include "support/scratch_dir.hpp"

namespace {

namespace fs = std::filesystem;
using storesep::testing::Storesep;
using ::testing::HasSubstr;

const std::string kDecks = STORESEP_DATA_DIR "/decks/";

class SweepCliTest : public storesep::testing::ScratchDirTest {
 protected:
};

/// A Monte Carlo study in the analytic field (or the aero deck `aero`);
/// `extra` adds parameters.
/// The safety limits sit inside the sample store's spread over these draws
/// (analytic field: clearance at 0.3 s 2.1-2.9 ft, peak pitch 19-36 deg), so
/// that both outcomes occur.
std::string Study(int samples, const std::string& extra = "",
                  const std::string& aero = kDecks + "wing_pylon_field.toml") {
  return "[study]\nname = \"mc\"\ndecks = [\"" + kDecks + "finned_store_2000lb.toml\", \"" + aero +
         "\"]\nseed = 11\nsamples = " + std::to_string(samples) + "\n" + extra +
         "[[parameter]]\nkey = \"ejector.forward.poly1_lb[0]\"\ndistribution = \"normal\"\n"
         "mean = 2400.0\nsd = 800.0\nmin = 0.0\n"
         "[[parameter]]\nkey = \"store.cmq_per_rad\"\ndistribution = \"uniform\"\n"
         "low = 0.5\nhigh = 1.5\nrelative = true\n"
         "[[parameter]]\nkey = \"flight.mach\"\ndistribution = \"uniform\"\nlow = 0.6\nhigh = 0.95\n"
         "[safety]\nclearance_ft = 2.5\nclearance_time_s = 0.3\nmax_pitch_deg = 30.0\n"
         "no_return = true\n";
}

/// Runs a shell command (mpirun here), stdout and stderr together.
storesep::testing::CliResult Shell(const std::string& cmd) {
  storesep::testing::CliResult r;
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  while (fgets(buf, sizeof buf, pipe)) r.output += buf;
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void ExpectSameCases(const std::string& a_path, const std::string& b_path) {
  const storesep::sweep::SweepTable a = storesep::sweep::ReadSweepFile(a_path);
  const storesep::sweep::SweepTable b = storesep::sweep::ReadSweepFile(b_path);
  ASSERT_EQ(a.cases.size(), b.cases.size());
  for (std::size_t i = 0; i < a.cases.size(); ++i) {
    const auto &x = a.cases[i], &y = b.cases[i];
    ASSERT_EQ(x.case_index, y.case_index);
    EXPECT_EQ(x.inputs, y.inputs);
    EXPECT_EQ(x.failed, y.failed) << "case " << x.case_index;
    EXPECT_EQ(x.miss_distance_ft, y.miss_distance_ft) << "case " << x.case_index;  // bitwise
    EXPECT_EQ(x.t_closest_approach_s, y.t_closest_approach_s);
    EXPECT_EQ(x.peak_pitch_deg, y.peak_pitch_deg);
    EXPECT_EQ(x.trajectory, y.trajectory);
  }
}

/// Runs `study` with 1 thread, 2 threads and 2 MPI ranks and checks that the
/// three result files hold the same cases (the MPI one byte for byte) and
/// that both outcomes occur, so that agreement covers the judgment too.
void ExpectThreadsAndRanksAgree(const std::string& study, const std::string& dir) {
  const auto path = [&](const char* name) { return (fs::path(dir) / name).string(); };
  const auto one = Storesep("sweep " + study + " -o " + path("one.h5") + " --threads 1 --json");
  ASSERT_EQ(one.exit_code, 0) << one.output;
  EXPECT_THAT(one.output, HasSubstr("\"cases\":200,\"run\":200,\"resumed\":0"));
  const auto two = Storesep("sweep " + study + " -o " + path("two.h5") + " --threads 2");
  ASSERT_EQ(two.exit_code, 0) << two.output;
  // Two ranks on loopback, one thread each (a fresh CI box runs as root).
  const auto mpi = Shell(
      std::string(STORESEP_MPIEXEC) + " --allow-run-as-root --oversubscribe -n 2 " +
      STORESEP_EXE + " sweep " + study + " -o " + path("mpi.h5") + " --threads 1 --json");
  ASSERT_EQ(mpi.exit_code, 0) << mpi.output;
  EXPECT_THAT(mpi.output, HasSubstr("\"ranks\":2"));
  ExpectSameCases(path("one.h5"), path("two.h5"));
  ExpectSameCases(path("one.h5"), path("mpi.h5"));
  EXPECT_EQ(Bytes(path("one.h5")), Bytes(path("mpi.h5")));
  const auto table = storesep::sweep::ReadSweepFile(path("one.h5"));
  int unsafe = 0;
  for (const auto& c : table.cases) unsafe += c.safe() ? 0 : 1;
  EXPECT_GT(unsafe, 0);
  EXPECT_LT(unsafe, 200);
}

TEST_F(SweepCliTest, FittedModelOneThreadTwoThreadsAndTwoRanksAgree) {
  // The shipped wing/pylon grid cut to zero yaw and roll and z <= 4 ft (315
  // points, a fit of about a second), fitted without cross-validation.
  storesep::flowfield::GridSet grid =
      storesep::flowfield::ReadGridSet(STORESEP_DATA_DIR "/grids/wing_pylon_grid.h5");
  std::erase_if(grid.points, [](const storesep::flowfield::GridPoint& p) {
    return p.dpsi_deg != 0.0 || p.dphi_deg != 0.0 || p.z_ft > 4.0;
  });
  storesep::flowfield::WriteGridSet(grid, Path("grid.h5"));
  const auto fit = Storesep("fit " + Path("grid.h5") + " --freestream " STORESEP_DATA_DIR
                            "/grids/finned_store_free_air.h5 -o " + Path("model.h5") + " --folds 0");
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  const std::string aero = Write("fitted.toml",
                                 "[aero]\nsource = \"flowfield\"\n[aero.flowfield]\n"
                                 "model = \"fitted\"\nmodel_file = \"model.h5\"\n");
  ExpectThreadsAndRanksAgree(Write("mc.toml", Study(200, "", aero)), dir_.string());
}

TEST_F(SweepCliTest, OneThreadTwoThreadsAndTwoRanksAgree) {
  ExpectThreadsAndRanksAgree(Write("mc.toml", Study(200)), dir_.string());
}

TEST_F(SweepCliTest, KilledSweepRerunCompletesOnlyTheRest) {
  // Ten times finer steps (same data cycle) so that the kill lands mid-run.
  const std::string study = Write(
      "slow.toml", Study(160, "[[parameter]]\nkey = \"integration.dt_s\"\nvalues = [0.0001]\n"
                              "[[parameter]]\nkey = \"integration.kint\"\nvalues = [100]\n"));
  const auto whole = Storesep("sweep " + study + " -o " + Path("whole.h5") + " --threads 2");
  ASSERT_EQ(whole.exit_code, 0) << whole.output;

  const std::string out = Path("part.h5");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int null = open("/dev/null", 1);
    dup2(null, 1);
    dup2(null, 2);
    execl(STORESEP_EXE, STORESEP_EXE, "sweep", study.c_str(), "-o", out.c_str(), "--threads", "2",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill once some cases are complete in the journal. (Its size says too
  // little: a failing case's record holds its trajectory, tens of kB, so the
  // first 4 kB may be one torn record.)
  const storesep::sweep::Study parsed = storesep::sweep::LoadStudy(study);
  const auto complete_cases = [&] {
    try {
      const std::vector<bool> done = storesep::sweep::ReadJournal(parsed, storesep::sweep::JournalDir(out));
      return static_cast<int>(std::count(done.begin(), done.end(), true));
    } catch (const std::exception&) {
      return 0;  // the journal folder or its fingerprint is not there yet
    }
  };
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline && complete_cases() < 2) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the sweep finished before the kill";
  EXPECT_FALSE(fs::exists(out));

  const auto rest = Storesep("sweep " + study + " -o " + out + " --threads 2 --json");
  ASSERT_EQ(rest.exit_code, 0) << rest.output;
  const auto field = [&](const std::string& name) {
    const std::size_t at = rest.output.find("\"" + name + "\":");
    return at == std::string::npos ? -1 : std::stoi(rest.output.substr(at + name.size() + 3));
  };
  EXPECT_GT(field("resumed"), 0) << rest.output;
  EXPECT_EQ(field("run") + field("resumed"), 160) << rest.output;
  ExpectSameCases(Path("whole.h5"), out);
  EXPECT_EQ(Bytes(Path("whole.h5")), Bytes(out));
  EXPECT_FALSE(fs::exists(storesep::sweep::JournalDir(out)));
}

TEST_F(SweepCliTest, MalformedStudyFailsBeforeAnyCase) {
  const struct {
    std::string text, message;
  } cases[] = {
      {Study(10) + "[[parameter]]\nkey = \"flight.altitude\"\nvalues = [1000.0]\n",
       "parameter flight.altitude: unknown parameter"},
      {Study(10) + "[[parameter]]\nkey = \"flight.altitude_ft\"\nvalues = []\n",
       "parameter flight.altitude_ft.values: empty range"},
      {Study(10) + "[[parameter]]\nkey = \"flight.dive_deg\"\ndistribution = \"normal\"\n"
                   "mean = 0.0\nsd = 0.0\n",
       "parameter flight.dive_deg.distribution: bad distribution"},
  };
  for (const auto& c : cases) {
    const std::string study = Write("bad.toml", c.text);
    const auto r = Storesep("sweep " + study + " -o " + Path("bad.h5"));
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.message));
    EXPECT_FALSE(fs::exists(Path("bad.h5")));
    EXPECT_FALSE(fs::exists(storesep::sweep::JournalDir(Path("bad.h5"))));  // nothing ran
  }
}

}  // namespace
