#pragma once
// The sweep result file (HDF5): the study, the case table, the envelope and
// the kept trajectories. Layout in docs/sweep.md ("Result file"); keep the
// two in agreement.
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "storesep/sweep/case_result.hpp"
#include "storesep/sweep/study.hpp"

namespace storesep::sweep {

/// Writes the result file from the journal (docs/sweep.md, "Result file"),
/// cases in order, so that the file does not depend on how the cases were
/// split or interrupted; then removes the journal. `aero_source` is the
/// base source's one-line description. Returns the number of cases of each
/// status (CaseStatusName).
std::map<std::string, std::int64_t> WriteSweepFile(const Study& study,
                                                   const std::string& journal_dir,
                                                   const std::string& output_h5,
                                                   const std::string& aero_source);

/// A result file's case table read back.
struct SweepTable {
  std::string study_toml;
  std::vector<std::string> parameter_keys;
  std::array<std::string, 2> envelope;
  std::vector<CaseResult> cases;  ///< trajectory filled for the kept cases
};

/// Reads a file written by WriteSweepFile. Throws std::runtime_error naming
/// the file and what is wrong.
SweepTable ReadSweepFile(const std::string& path);

}  // namespace storesep::sweep
