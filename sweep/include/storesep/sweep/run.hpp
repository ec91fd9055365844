#pragma once
// Running a sweep: one case's trajectory and judgment (CaseEvaluator), a pool
// of threads over the cases that appends each result to this rank's journal,
// and the whole sweep in one process.
//
// The library knows nothing of how aero sources are made (a factory callback
// builds one per worker thread) nor of MPI: a caller that splits the cases
// across processes follows the steps of journal.hpp.
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/config.hpp"
#include "storesep/core/step_choice.hpp"
#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/study.hpp"

namespace storesep::sweep {

/// Builds an aero source for a case's config. Called once per worker thread
/// (and once per case when the study varies aero.* keys), never concurrently.
/// Throws DeckError (or another std::runtime_error) for a source it cannot make.
using AeroFactory = std::function<std::unique_ptr<core::AeroSource>(const core::RunConfig&)>;

/// One worker's evaluator: owns the worker's aero source.
class CaseEvaluator {
 public:
  CaseEvaluator(const Study& study, AeroFactory factory);
  /// Runs case `case_index` and judges it. A deck or source refused for this
  /// case is an invalid case, not an exception.
  CaseResult Evaluate(std::int64_t case_index);

 private:
  const Study& study_;
  AeroFactory factory_;
  std::unique_ptr<core::AeroSource> base_source_;
  bool base_source_failed_ = false;
  std::string base_source_error_;
  /// The step a tolerance in the base decks chose (integration.tolerance_ft):
  /// chosen once on the base decks' case and source, then every case runs on
  /// it (a case that varies the tolerance keeps the base's choice).
  std::optional<core::StepChoice> step_;
};

/// True if the study keeps case `result`'s trajectory.
bool KeepsTrajectory(const Study& study, const CaseResult& result);

struct SweepProgress {
  std::int64_t done = 0;   ///< cases finished by this call
  std::int64_t total = 0;  ///< cases this call runs
  std::int64_t unsafe = 0;
  double elapsed_s = 0.0;
  double remaining_s = std::numeric_limits<double>::quiet_NaN();  ///< estimate; NaN before the first
};

struct SweepOptions {
  /// Worker threads; 0: std::thread::hardware_concurrency().
  int threads = 0;
  int rank = 0;  ///< this process's journal file: rank-RANK.bin
  /// Called on the calling thread after each finished case.
  std::function<void(const SweepProgress&)> progress;
};

struct SweepRunSummary {
  std::int64_t run = 0;     ///< cases run by this call
  std::int64_t unsafe = 0;  ///< of those, unsafe (invalid included)
  int threads = 0;
  double wall_s = 0.0;
};

/// Runs `cases` on a pool of threads (one CaseEvaluator each) and appends each
/// result to this rank's journal file as it finishes. A worker's exception
/// (other than a refused case) stops the pool and is rethrown here.
SweepRunSummary RunCases(const Study& study, const AeroFactory& factory,
                         const std::vector<std::int64_t>& cases, const std::string& journal_dir,
                         const SweepOptions& options);

/// The whole sweep in one process: PrepareJournal, ReadJournal, RunCases,
/// WriteSweepFile.
SweepRunSummary RunSweep(const Study& study, const AeroFactory& factory,
                         const std::string& output_h5, const SweepOptions& options);

}  // namespace storesep::sweep
