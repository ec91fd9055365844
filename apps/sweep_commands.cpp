// storesep sweep: wiring of the sweep library (storesep::sweep) to the aero
// sources of commands.cpp and, under mpirun, to MPI. Rank r runs every r-th
// case not yet in the journal into its own journal file; rank 0 merges them
// into the one result file (docs/sweep.md, "MPI").
#include "cli_support.hpp"
#include "sweep_commands.hpp"

#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <stdexcept>
#include <thread>

#include <fmt/core.h>

#include "commands.hpp"
#include "storesep/core/json.hpp"
#include "storesep/sweep/journal.hpp"
#include "storesep/sweep/result_file.hpp"
#include "storesep/sweep/run.hpp"
#include "storesep/sweep/study.hpp"

namespace storesep::apps {

namespace {

/// The integer environment variable `name`, if set.
int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v == nullptr ? fallback : std::atoi(v);
}

/// MPI for the lifetime of the command, only when a launcher started the
/// process (OpenMPI's OMPI_COMM_WORLD_SIZE, or PMI/PMIx): a plain
/// `storesep sweep` never initialises MPI and runs as one rank.
class Mpi {
 public:
  Mpi() {
    const bool launched = std::getenv("OMPI_COMM_WORLD_SIZE") != nullptr ||
                          std::getenv("PMI_SIZE") != nullptr ||
                          std::getenv("PMIX_RANK") != nullptr;
    if (!launched) return;
    int provided = 0;
    // Only the main thread calls MPI; the workers compute.
    MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
    active_ = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  ~Mpi() {
    if (active_) MPI_Finalize();
  }
  Mpi(const Mpi&) = delete;
  Mpi& operator=(const Mpi&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool lead() const { return rank_ == 0; }
  void Barrier() const {
    if (active_) MPI_Barrier(MPI_COMM_WORLD);
  }
  /// Rank 0's value on every rank.
  int Broadcast(int value) const {
    if (active_) MPI_Bcast(&value, 1, MPI_INT, 0, MPI_COMM_WORLD);
    return value;
  }
  /// Sum over ranks, on every rank.
  std::int64_t Sum(std::int64_t value) const {
    std::int64_t total = value;
    if (active_) MPI_Allreduce(&value, &total, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
    return total;
  }
  /// Every rank leaves at once (a rank failed after the others started).
  [[noreturn]] void Abort(int code) const {
    if (active_) MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);
  }

 private:
  bool active_ = false;
  int rank_ = 0;
  int size_ = 1;
};

/// The progress line on a terminal: cases done, unsafe, time left.
class SweepProgressLine {
 public:
  explicit SweepProgressLine(bool show) : show_(show && isatty(STDERR_FILENO) == 1) {}
  void operator()(const sweep::SweepProgress& p) {
    if (!show_ || p.elapsed_s < 1.0 || p.elapsed_s - last_s_ < 0.2) return;
    last_s_ = p.elapsed_s;
    shown_ = true;
    std::fprintf(stderr, "\r  %lld of %lld cases (%.1f %%), %lld unsafe, %.0f s, about %.0f s left ",
                 static_cast<long long>(p.done), static_cast<long long>(p.total),
                 100.0 * static_cast<double>(p.done) / static_cast<double>(std::max<std::int64_t>(p.total, 1)),
                 static_cast<long long>(p.unsafe), p.elapsed_s, p.remaining_s);
  }
  ~SweepProgressLine() {
    if (shown_) std::fputc('\n', stderr);
  }

 private:
  bool show_;
  bool shown_ = false;
  double last_s_ = 0.0;
};

}  // namespace

int SweepCommand(const SweepArgs& args) {
  Mpi mpi;
  const auto say_error = [&](const std::exception& e) {
    if (mpi.lead()) std::fprintf(stderr, "storesep: %s\n", e.what());
  };
  // Every rank reads and checks the study (the same verdict everywhere), and
  // the base decks' aero source is made once before any case runs.
  sweep::Study study;
  std::string aero_description;
  try {
    study = sweep::LoadStudy(args.study);
    aero_description = MakeAeroSource(study.base.config)->Describe();
  } catch (const std::runtime_error& e) {  // StudyError, DeckError, model files
    say_error(e);
    return kExitBadInput;
  }
  const std::string journal = sweep::JournalDir(args.output);
  int prepared = kExitOk;
  if (mpi.lead()) {
    try {
      sweep::PrepareJournal(study, journal);
    } catch (const sweep::StudyError& e) {
      say_error(e);
      prepared = kExitBadInput;
    } catch (const std::exception& e) {
      say_error(e);
      prepared = kExitAbnormal;
    }
  }
  prepared = mpi.Broadcast(prepared);
  if (prepared != kExitOk) return prepared;

  const std::vector<bool> done = sweep::ReadJournal(study, journal);
  mpi.Barrier();  // every rank has read the journal before any appends to it
  const std::int64_t resumed = std::count(done.begin(), done.end(), true);
  const std::vector<std::int64_t> cases = sweep::CasesToRun(done, mpi.rank(), mpi.size());

  sweep::SweepOptions options;
  options.rank = mpi.rank();
  options.threads = args.threads;
  if (options.threads == 0) {
    const int local_ranks = std::max(1, EnvInt("OMPI_COMM_WORLD_LOCAL_SIZE", 1));
    options.threads =
        std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / local_ranks);
  }
  sweep::SweepRunSummary run;
  {
    SweepProgressLine line(mpi.lead() && !args.json);
    options.progress = [&line](const sweep::SweepProgress& p) { line(p); };
    try {
      run = sweep::RunCases(study, MakeAeroSource, cases, journal, options);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "storesep: sweep (rank %d): %s\n", mpi.rank(), e.what());
      mpi.Abort(kExitAbnormal);
    }
  }
  const std::int64_t ran = mpi.Sum(run.run);
  mpi.Barrier();  // every rank's journal is complete
  if (!mpi.lead()) return kExitOk;

  std::map<std::string, std::int64_t> by_status;
  try {
    by_status = sweep::WriteSweepFile(study, journal, args.output, aero_description);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "storesep: sweep: %s\n", e.what());
    return kExitAbnormal;
  }
  const std::int64_t unsafe = study.case_count - by_status["safe"];
  const std::array<std::string, 2>& envelope = study.output.envelope;
  if (args.json) {
    core::Json status = core::Json::object();
    for (const auto& [name, n] : by_status) {
      if (n != 0) status[name] = n;
    }
    const core::Json summary = {{"study", study.name},
                                {"cases", study.case_count},
                                {"run", ran},
                                {"resumed", resumed},
                                {"safe", study.case_count - unsafe},
                                {"unsafe", unsafe},
                                {"status", status},
                                {"ranks", mpi.size()},
                                {"threads_per_rank", run.threads},
                                {"wall_s", run.wall_s},
                                {"output", args.output}};
    std::printf("%s\n", core::JsonText(summary).c_str());
  } else {
    std::printf("sweep %s: %lld cases (%lld run now, %lld from the journal) on %d rank%s x %d "
                "thread%s in %.1f s\n",
                study.name.c_str(), static_cast<long long>(study.case_count),
                static_cast<long long>(ran), static_cast<long long>(resumed), mpi.size(),
                mpi.size() == 1 ? "" : "s", run.threads, run.threads == 1 ? "" : "s", run.wall_s);
    std::printf("  %lld safe, %lld unsafe", static_cast<long long>(study.case_count - unsafe),
                static_cast<long long>(unsafe));
    for (const auto& [name, n] : by_status) {
      if (name != "safe" && n > 0) std::printf(", %s %lld", name.c_str(), static_cast<long long>(n));
    }
    std::printf("\n  -> %s (envelope over %s, %s)\n", args.output.c_str(),
                envelope[0].empty() ? "-" : envelope[0].c_str(),
                envelope[1].empty() ? "-" : envelope[1].c_str());
  }
  return kExitOk;
}

}  // namespace storesep::apps
