#pragma once
// Release-envelope studies (issue 9; Vol. I Section 3.4: "parametric
// evaluations are ideally suited to this technique"): thousands of
// trajectories over a grid of flight conditions and Monte Carlo draws of what
// is uncertain, each judged safe or not. This header holds the study: what a
// study file says (docs/sweep.md, "Study file"; keep the two in agreement)
// and how it expands into cases. Every case's inputs, and so its result,
// depend on the study and the case index only, never on the thread count,
// the rank count or the order in which cases ran.
//
// The rest of the library, each part on what it needs:
//   case_result.hpp  one case's outcome (CaseResult, the failure bits)
//   safety.hpp       the safety judgment of one trajectory (SafetyJudge)
//   journal.hpp      the per-rank journal of finished cases, and resume
//   result_file.hpp  the HDF5 result file, written from the journal and read back
//   run.hpp          one case's run, the thread pool, the whole sweep
#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "storesep/core/deck.hpp"
#include "storesep/core/frames.hpp"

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
  /// Bounded work (issue 18): the cases a study may have, study.max_cases;
  /// the study file raises it.
  std::int64_t max_cases = 1'000'000;
  /// Bounded work: the memory the result arrays may take, MiB,
  /// study.max_memory_mb; StudyMemoryEstimate_MiB checks it as the study is read.
  double max_memory_mb = 4096.0;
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

/// An upper estimate of the memory the study's result arrays take when its
/// result file is written (every case's row of inputs and figures, and the
/// kept trajectories: every case's with output.trajectories "all" or
/// "failing", since any may fail; the selected ones with "none"), MiB, at
/// `points_per_case` record points a case (docs/sweep.md, "Cases").
double StudyMemoryEstimate_MiB(const Study& study, double points_per_case);

/// The value of each parameter for a case (grid point case / samples, row
/// major over the grid parameters in study order; draw case % samples from a
/// counter-based generator keyed by (seed, case, parameter)).
std::vector<double> CaseInputs(const Study& study, std::int64_t case_index);
/// The override deck (TOML) that sets those values: merged after the base decks.
std::string CaseOverrideToml(const Study& study, const std::vector<double>& inputs);
/// The merged deck of a case. Throws DeckError for a value the deck refuses.
core::Deck CaseDeck(const Study& study, std::int64_t case_index, const std::vector<double>& inputs);

}  // namespace storesep::sweep
