#pragma once
// The sweep journal (docs/sweep.md, "Journal and resume"; keep the two in
// agreement): a folder beside the result file holding the study's
// fingerprint and one append-only file of checksummed case records per rank.
// A killed sweep rerun reads it and runs only the cases not yet there; the
// result file is written from it (result_file.hpp).
//
// A caller that splits the cases across processes (MPI ranks) passes each its
// rank and synchronises between the steps: PrepareJournal (rank 0),
// ReadJournal and CasesToRun, RunCases (run.hpp), WriteSweepFile (rank 0).
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/study.hpp"

namespace storesep::sweep {

/// The journal folder beside a result file: OUT.h5.journal.
std::string JournalDir(const std::string& output_h5);
/// Creates the journal folder and its study fingerprint, or checks that an
/// existing one belongs to this study (StudyError if not). Rank 0 only.
void PrepareJournal(const Study& study, const std::string& journal_dir);
/// Which cases every rank's journal file already holds (a torn last record,
/// from a kill, is ignored). Index: case number.
std::vector<bool> ReadJournal(const Study& study, const std::string& journal_dir);
/// The cases rank `rank` of `ranks` runs: every ranks-th of the cases not done.
std::vector<std::int64_t> CasesToRun(const std::vector<bool>& done, int rank, int ranks);

/// Every case of the study read back from the journal, in case order. Throws
/// std::runtime_error naming the journal if a case is missing.
std::vector<CaseResult> CollectJournal(const Study& study, const std::string& journal_dir);

/// One rank's journal file (rank-RANK.bin in the journal folder), open for
/// appending. Opening drops a torn or corrupt tail left by a kill, so that
/// the records appended after it are read back.
class JournalWriter {
 public:
  /// Throws std::runtime_error naming the file if it cannot be opened.
  JournalWriter(const Study& study, const std::string& journal_dir, int rank);
  /// Appends one case's record and flushes it. False if the write failed.
  bool Append(const CaseResult& result);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> file_;
};

}  // namespace storesep::sweep
