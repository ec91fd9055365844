#pragma once
// Release-envelope sweeps (issue 9; Vol. I Section 3.4: "parametric
// evaluations are ideally suited to this technique"): thousands of
// trajectories over a grid of flight conditions and Monte Carlo draws of what
// is uncertain, each judged safe or not. The study format, the safety
// criteria, the journal and the result file are specified in docs/sweep.md;
// keep the two in agreement.
//
// The engine knows nothing of how aero sources are made (a factory callback
// builds one per worker thread) nor of MPI: a caller that splits the cases
// across processes passes each its rank and the rank count, and synchronises
// between the steps (PrepareJournal, ReadJournal, RunCases, WriteSweepFile).
// Every case's result depends on the study and the case index only, never on
// the thread count, the rank count or the order in which cases ran.
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "storesep/core/aero_source.hpp"
#include "storesep/core/deck.hpp"
#include "storesep/core/frames.hpp"
#include "storesep/core/record.hpp"
#include "storesep/core/trajectory_point.hpp"

namespace storesep::sweep {

/// A user's mistake in a study file (or a journal that belongs to another
/// study): every problem found, each naming the file, line and key, formatted
/// as DeckProblem::Format(). Nothing runs from a study that raised one.
class StudyError : public std::runtime_error {
 public:
  explicit StudyError(std::vector<core::DeckProblem> problems);
  const std::vector<core::DeckProblem>& problems() const { return problems_; }

 private:
  std::vector<core::DeckProblem> problems_;
};

/// A seeded distribution of one parameter (Monte Carlo).
struct Distribution {
  enum class Kind { kUniform, kNormal };
  Kind kind = Kind::kUniform;
  double low = 0.0, high = 0.0;  ///< uniform on [low, high)
  double mean = 0.0, sd = 0.0;   ///< normal
  /// Normal only: draws outside [min, max] are redrawn (a truncated normal).
  std::optional<double> min, max;
};

/// One varied deck key: a grid of values or a distribution.
struct SweepParameter {
  std::string key;       ///< as the study names it: "flight.mach", "ejector.forward.poly1_lb[0]"
  std::string deck_key;  ///< the deck key without the element index
  int element = -1;      ///< array element the parameter sets; -1: the whole (scalar) key
  /// The value multiplies the base decks' value of the key (a +/-50 % damping
  /// study is a relative uniform draw on [0.5, 1.5]).
  bool relative = false;
  double base_value = 0.0;      ///< the base decks' value (relative parameters)
  /// The base decks' array at deck_key (element parameters): the elements a
  /// case keeps.
  std::vector<double> base_array;
  std::vector<double> values;   ///< grid values; empty for a distribution
  std::optional<Distribution> distribution;
  bool integer = false;  ///< grid of integers (written to the case deck as TOML integers)
  int line = 0;          ///< study-file line of the [[parameter]] table
};

/// An axis-aligned box of the aircraft (wing, fuselage, a neighbouring store)
/// in pylon axes, ft, relative to the store cg at carriage.
struct AircraftBox {
  std::string name;
  core::Vec3 min_P_ft = core::Vec3::Zero();
  core::Vec3 max_P_ft = core::Vec3::Zero();
};

/// Safety criteria (docs/sweep.md, "Safety judgment"). Each is off unless set.
struct SafetyCriteria {
  /// Clearance c(t) must be at least this from clearance_time_s to the end.
  std::optional<double> clearance_ft;
  double clearance_time_s = 0.0;
  /// Geometry for c(t); empty: c(t) is the separation from carriage.
  std::vector<AircraftBox> aircraft;
  double store_radius_ft = 0.0;  ///< the store as a cylinder around its nose-tail axis
  /// Limits on |theta|, |psi|, |phi| relative to the pylon axes, deg.
  std::optional<double> max_pitch_deg, max_yaw_deg, max_roll_deg;
  /// The cg must not rise toward the aircraft (pylon Z_P, + down) by more than
  /// return_tolerance_ft below the lowest it has been.
  bool no_return = false;
  double return_tolerance_ft = 0.01;
};

enum class KeepTrajectories { kNone, kFailing, kAll };

struct SweepOutput {
  KeepTrajectories keep = KeepTrajectories::kFailing;
  std::vector<std::int64_t> selected;  ///< cases whose trajectories are kept whatever they gave
  /// The two parameters an envelope plot is drawn over (default the first two).
  std::array<std::string, 2> envelope;
};

struct Study {
  std::string file;  ///< study file name (problems name it)
  std::string text;  ///< the study file as read
  std::string name;
  std::vector<core::DeckText> base_decks;  ///< read once; each case merges its override after them
  core::ParsedDecks parsed_base;           ///< base_decks parsed, once
  core::Deck base;                         ///< the base decks merged
  std::vector<SweepParameter> parameters;
  std::uint64_t seed = 0;
  std::int64_t samples = 1;      ///< draws per grid point
  std::int64_t grid_points = 1;  ///< product of the grid sizes
  std::int64_t case_count = 1;   ///< grid_points * samples
  SafetyCriteria safety;
  SweepOutput output;
  /// FNV-1a of the study text and the base decks' texts: a journal written for
  /// another study is refused.
  std::uint64_t fingerprint = 0;
  /// True if a parameter is an aero.* key: the aero source is rebuilt per case.
  bool varies_aero = false;
};

/// Reads, checks and expands a study (docs/sweep.md, "Study file"). Deck paths
/// are relative to the study file. Checks before anything runs: unknown study
/// key, unknown deck key as parameter, empty grid or range, bad distribution,
/// bad criteria, and the case deck at every grid value and distribution bound
/// (a value the deck refuses names the parameter). Throws StudyError.
Study LoadStudy(const std::string& path);
/// LoadStudy for a study held in memory; `name` stands for its path (the
/// deck paths are relative to its folder).
Study ParseStudyString(const std::string& text, const std::string& name);

/// The value of each parameter for a case (grid point case / samples, row
/// major over the grid parameters in study order; draw case % samples from a
/// counter-based generator keyed by (seed, case, parameter)).
std::vector<double> CaseInputs(const Study& study, std::int64_t case_index);
/// The override deck (TOML) that sets those values: merged after the base decks.
std::string CaseOverrideToml(const Study& study, const std::vector<double>& inputs);
/// The merged deck of a case. Throws DeckError for a value the deck refuses.
core::Deck CaseDeck(const Study& study, std::int64_t case_index, const std::vector<double>& inputs);

/// Bits of CaseResult::failed, in the order status names the first.
enum CaseFailure : std::uint32_t {
  kFailInvalid = 1u << 0,    ///< the case deck or its aero source was refused
  kFailAbnormal = 1u << 1,   ///< the run ended abnormally (non-finite, source fault)
  kFailClearance = 1u << 2,  ///< clearance below the minimum after the clearance time
  kFailAttitude = 1u << 3,   ///< an attitude limit passed
  kFailReturn = 1u << 4,     ///< the store moved back toward the aircraft
};
/// "safe", "invalid", "abnormal", "clearance", "attitude", "return": the
/// first failed criterion.
const char* CaseStatusName(std::uint32_t failed);

struct CaseResult {
  std::int64_t case_index = 0;
  std::vector<double> inputs;
  std::uint32_t failed = 0;  ///< CaseFailure bits; 0: safe
  std::string reason;        ///< why unsafe (every failed criterion), or "safe"
  /// min c(t) over [clearance_time_s, t_end] and when (the last point if the
  /// run ended before clearance_time_s), ft and s.
  double miss_distance_ft = std::numeric_limits<double>::quiet_NaN();
  double t_closest_approach_s = std::numeric_limits<double>::quiet_NaN();
  double final_separation_ft = std::numeric_limits<double>::quiet_NaN();  ///< s(t_end)
  /// Attitude relative to the pylon axes at its largest magnitude (signed), deg.
  double peak_pitch_deg = 0.0, peak_yaw_deg = 0.0, peak_roll_deg = 0.0;
  double t_end_s = std::numeric_limits<double>::quiet_NaN();
  std::string termination;  ///< TerminationKindName, or "none" for an invalid case
  std::int64_t points = 0;
  /// Recorded points (row major, kNumColumns a row) if the case is kept.
  std::vector<double> trajectory;

  bool safe() const { return failed == 0; }
};

/// Judges recorded points as docs/sweep.md says: fills every CaseResult field
/// but case_index, inputs and trajectory. `store` gives the nose and tail
/// positions at carriage (x_cg_ft, length_ft).
class SafetyJudge {
 public:
  SafetyJudge(const SafetyCriteria& criteria, const core::StoreConfig& store);
  void Add(const core::TrajectoryPoint& point);
  void Finish(const core::Termination& termination, CaseResult* result) const;

 private:
  double Clearance(const core::TrajectoryPoint& p) const;

  const SafetyCriteria& c_;
  core::Vec3 nose0_P_ft_, tail0_P_ft_;
  std::int64_t points_ = 0;
  double min_c_ = std::numeric_limits<double>::infinity();
  double t_min_c_ = std::numeric_limits<double>::quiet_NaN();
  double last_c_ = 0.0, last_t_ = 0.0, last_sep_ = 0.0;
  std::array<double, 3> peak_{};  ///< pitch, yaw, roll, deg
  double lowest_z_ft_ = 0.0;      ///< running maximum of the cg's Z_P (+ down)
  double worst_return_ft_ = 0.0, t_return_s_ = 0.0;
  std::array<double, 3> t_attitude_{};
  bool attitude_failed_[3] = {false, false, false};
};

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
};

/// True if the study keeps case `result`'s trajectory.
bool KeepsTrajectory(const Study& study, const CaseResult& result);

// ---------------------------------------------------------------------------
// Running: the journal, the thread pool, the result file.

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

/// Every case of the study read back from the journal, in case order. Throws
/// std::runtime_error naming the journal if a case is missing.
std::vector<CaseResult> CollectJournal(const Study& study, const std::string& journal_dir);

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

/// The whole sweep in one process: PrepareJournal, ReadJournal, RunCases,
/// WriteSweepFile.
SweepRunSummary RunSweep(const Study& study, const AeroFactory& factory,
                         const std::string& output_h5, const SweepOptions& options);

}  // namespace storesep::sweep
