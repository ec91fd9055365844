// Running a sweep (run.hpp): one case's evaluation, the thread pool and the
// whole sweep in one process.
#include "storesep/sweep/run.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "storesep/core/deck.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/simulation.hpp"
#include "storesep/sweep/journal.hpp"
#include "storesep/sweep/result_file.hpp"
#include "storesep/sweep/safety.hpp"

namespace storesep::sweep {

using core::AeroSource;
using core::Deck;
using core::DeckError;
using core::IntegrationConfig;
using core::kNumColumns;
using core::RecordHeader;
using core::RecordSink;
using core::RunConfig;
using core::Simulation;
using core::StateSnapshot;
using core::Termination;
using core::TrajectoryPoint;

// ---------------------------------------------------------------------------
// One case.

namespace {

/// Feeds the judge and keeps the points (rows of kNumColumns).
class CaseSink final : public RecordSink {
 public:
  CaseSink(SafetyJudge* judge, std::vector<double>* rows) : judge_(judge), rows_(rows) {}
  void Begin(const RecordHeader&) override {}
  void Append(const TrajectoryPoint& point) override {
    judge_->Add(point);
    rows_->insert(rows_->end(), point.values.begin(), point.values.end());
  }
  void Finish(const Termination& termination, const StateSnapshot&) override {
    termination_ = termination;
  }
  const Termination& termination() const { return termination_; }

 private:
  SafetyJudge* judge_;
  std::vector<double>* rows_;
  Termination termination_;
};

void Invalid(CaseResult* r, const std::string& what) {
  r->failed = kFailInvalid;
  r->reason = "invalid case: " + what;
  r->termination = "none";
}

}  // namespace

CaseEvaluator::CaseEvaluator(const Study& study, AeroFactory factory)
    : study_(study), factory_(std::move(factory)) {}

CaseResult CaseEvaluator::Evaluate(std::int64_t case_index) {
  CaseResult r;
  r.case_index = case_index;
  r.inputs = CaseInputs(study_, case_index);
  Deck deck;
  try {
    deck = CaseDeck(study_, case_index, r.inputs);
  } catch (const DeckError& e) {
    Invalid(&r, e.what());
    return r;
  }
  std::unique_ptr<AeroSource> per_case;
  const AeroSource* source = nullptr;
  if (study_.varies_aero) {
    try {
      per_case = factory_(deck.config);
    } catch (const std::runtime_error& e) {
      Invalid(&r, e.what());
      return r;
    }
    source = per_case.get();
  } else {
    // One source a worker, built from the base decks; a failure here is the
    // study's, not the case's, and stops the sweep.
    if (!base_source_) base_source_ = factory_(study_.base.config);
    source = base_source_.get();
  }
  if (deck.config.integration.tolerance_ft || deck.config.integration.tolerance_deg) {
    const RunConfig& base = study_.base.config;
    if (!step_) {
      // A tolerance the base case cannot meet is the study's failure.
      if (!base.integration.tolerance_ft && !base.integration.tolerance_deg) {
        throw std::invalid_argument(
            "integration.tolerance_ft: set in a case but not in the study's decks; the step is "
            "chosen once, on the decks' own case");
      }
      if (!base_source_) base_source_ = factory_(base);
      step_ = core::ChooseStep(base, *base_source_, false);
    }
    deck.config = core::WithStep(deck.config, *step_);
    deck.config.integration.tolerance_ft.reset();
    deck.config.integration.tolerance_deg.reset();
  }
  const IntegrationConfig& ic = deck.config.integration;
  const double cycle_s = ic.record_every_step ? ic.dt_s : ic.dt_s * ic.kint;
  r.trajectory.reserve(static_cast<std::size_t>(
                           std::max(0.0, deck.config.termination.t_final_s / cycle_s) + 3) *
                       kNumColumns);
  SafetyJudge judge(study_.safety, deck.config.store);
  CaseSink sink(&judge, &r.trajectory);
  try {
    Simulation sim(deck.config, *source);
    sim.Run(&sink, RecordHeader{});
  } catch (const DeckError& e) {
    Invalid(&r, e.what());
    r.trajectory.clear();
    return r;
  } catch (const std::invalid_argument& e) {  // settings an integrator or module refused
    Invalid(&r, e.what());
    r.trajectory.clear();
    return r;
  }
  judge.Finish(sink.termination(), &r);
  return r;
}

bool KeepsTrajectory(const Study& study, const CaseResult& result) {
  const SweepOutput& o = study.output;
  if (std::find(o.selected.begin(), o.selected.end(), result.case_index) != o.selected.end()) {
    return true;
  }
  return o.keep == KeepTrajectories::kAll ||
         (o.keep == KeepTrajectories::kFailing && !result.safe());
}

// ---------------------------------------------------------------------------
// The thread pool.

SweepRunSummary RunCases(const Study& study, const AeroFactory& factory,
                         const std::vector<std::int64_t>& cases, const std::string& dir,
                         const SweepOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  SweepRunSummary summary;
  int threads = options.threads > 0 ? options.threads
                                    : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::max(1, std::min<int>(threads, static_cast<int>(std::max<std::size_t>(cases.size(), 1))));
  summary.threads = threads;

  JournalWriter journal(study, dir, options.rank);

  std::mutex factory_mutex;  // factories need not be thread-safe (HDF5 reads, caches)
  const AeroFactory serialized = [&](const RunConfig& config) {
    const std::lock_guard<std::mutex> lock(factory_mutex);
    return factory(config);
  };
  std::atomic<std::size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex m;
  std::condition_variable cv;
  std::deque<CaseResult> ready;
  std::exception_ptr error;
  int running = threads;

  const auto worker = [&] {
    try {
      CaseEvaluator evaluator(study, serialized);
      while (!stop.load()) {
        const std::size_t i = next.fetch_add(1);
        if (i >= cases.size()) break;
        CaseResult r = evaluator.Evaluate(cases[i]);
        if (!KeepsTrajectory(study, r)) {
          r.trajectory.clear();
          r.trajectory.shrink_to_fit();
        }
        const std::lock_guard<std::mutex> lock(m);
        ready.push_back(std::move(r));
        cv.notify_one();
      }
    } catch (...) {
      const std::lock_guard<std::mutex> lock(m);
      if (!error) error = std::current_exception();
      stop.store(true);
    }
    const std::lock_guard<std::mutex> lock(m);
    --running;
    cv.notify_one();
  };
  std::vector<std::jthread> pool;
  for (int i = 0; i < threads; ++i) pool.emplace_back(worker);

  SweepProgress progress;
  progress.total = static_cast<std::int64_t>(cases.size());
  std::string write_error;
  while (true) {
    std::deque<CaseResult> batch;
    {
      std::unique_lock<std::mutex> lock(m);
      cv.wait(lock, [&] { return !ready.empty() || running == 0; });
      batch.swap(ready);
      if (batch.empty() && running == 0) break;
    }
    for (const CaseResult& r : batch) {
      if (!journal.Append(r)) {
        write_error = fmt::format("sweep journal '{}': write failed", journal.path());
        stop.store(true);
        break;
      }
      ++progress.done;
      if (!r.safe()) ++progress.unsafe;
      progress.elapsed_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      progress.remaining_s = progress.elapsed_s / static_cast<double>(progress.done) *
                             static_cast<double>(progress.total - progress.done);
      if (options.progress) options.progress(progress);
    }
  }
  pool.clear();  // joins
  if (error) std::rethrow_exception(error);
  if (!write_error.empty()) throw std::runtime_error(write_error);
  summary.run = progress.done;
  summary.unsafe = progress.unsafe;
  summary.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

SweepRunSummary RunSweep(const Study& study, const AeroFactory& factory,
                         const std::string& output_h5, const SweepOptions& options) {
  const std::string dir = JournalDir(output_h5);
  PrepareJournal(study, dir);
  const std::vector<std::int64_t> cases = CasesToRun(ReadJournal(study, dir), 0, 1);
  SweepOptions one = options;
  one.rank = 0;
  const SweepRunSummary summary = RunCases(study, factory, cases, dir, one);
  std::unique_ptr<AeroSource> source = factory(study.base.config);
  WriteSweepFile(study, dir, output_h5, source->Describe());
  return summary;
}

}  // namespace storesep::sweep
