// Sweep studies: reading and checking the study file, expanding it into cases
// (grid points times seeded draws) and the override deck of each case. The
// format is specified in docs/sweep.md ("Study file"); keep the two in agreement.
#include "storesep/sweep/study.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>
#include <toml++/toml.h>

#include "storesep/core/input_file.hpp"
#include "storesep/core/trajectory_point.hpp"
#include "storesep/sweep/case_result.hpp"

namespace storesep::sweep {

using core::Deck;
using core::DeckError;
using core::DeckKeyPaths;
using core::DeckProblem;
using core::DeckText;
using core::ParsedDecks;

namespace {

std::string JoinProblems(const std::vector<DeckProblem>& problems) {
  std::string out;
  for (size_t i = 0; i < problems.size(); ++i) {
    if (i > 0) out += '\n';
    out += problems[i].Format();
  }
  return out;
}

}  // namespace

StudyError::StudyError(std::vector<DeckProblem> problems)
    : std::runtime_error(JoinProblems(problems)), problems_(std::move(problems)) {}

namespace {

// ---------------------------------------------------------------------------
// The counter-based generator: a draw depends on (seed, case, parameter, k)
// only, so the answer never depends on which thread or rank ran the case.

/// SplitMix64's finaliser (Steele, Lea and Flood 2014): a bijection of 64-bit
/// words whose output bits each depend on every input bit.
std::uint64_t Mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// Uniform on [0, 1) with 53 random bits: word k of the stream of
/// (seed, case, parameter).
double Uniform01(std::uint64_t seed, std::int64_t case_index, std::size_t parameter,
                 std::uint64_t k) {
  const std::uint64_t key =
      Mix64(Mix64(Mix64(seed) ^ static_cast<std::uint64_t>(case_index)) ^ parameter) ^ k;
  return static_cast<double>(Mix64(key) >> 11) * 0x1.0p-53;
}

/// Normal(0, 1) from words 2j and 2j+1 (Box-Muller; 1 - u keeps the log finite).
double StandardNormal(std::uint64_t seed, std::int64_t case_index, std::size_t parameter,
                      std::uint64_t j) {
  const double u1 = 1.0 - Uniform01(seed, case_index, parameter, 2 * j);
  const double u2 = Uniform01(seed, case_index, parameter, 2 * j + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// A truncated normal whose window holds less than this probability is refused:
/// redrawing would take more than about 1/kMinWindowMass tries a case.
constexpr double kMinWindowMass = 1e-3;
/// Redraws before a truncated normal gives up (a window of mass 1e-3 fails
/// this many draws with probability (1 - 1e-3)^1e5, about 4e-44).
constexpr std::uint64_t kMaxRedraws = 100000;

double Draw(const Distribution& d, std::uint64_t seed, std::int64_t case_index, std::size_t p) {
  if (d.kind == Distribution::Kind::kUniform) {
    return d.low + (d.high - d.low) * Uniform01(seed, case_index, p, 0);
  }
  for (std::uint64_t j = 0; j < kMaxRedraws; ++j) {
    const double x = d.mean + d.sd * StandardNormal(seed, case_index, p, j);
    if ((!d.min || x >= *d.min) && (!d.max || x <= *d.max)) return x;
  }
  throw std::logic_error("truncated normal: no draw inside a window checked to hold mass");
}

double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::numbers::sqrt2); }

// ---------------------------------------------------------------------------
// Reading the study file.

int LineOf(const toml::node& node) { return static_cast<int>(node.source().begin.line); }

std::string TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date or time";
  }
}

/// The value written into an override deck: shortest round-trip form, with
/// a decimal point so that TOML reads a float.
std::string TomlFloat(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

/// The cases whose trajectories the result file may keep (StudyMemoryEstimate_MiB).
std::int64_t KeptTrajectories(const Study& study) {
  if (study.output.keep != KeepTrajectories::kNone) return study.case_count;
  return std::min<std::int64_t>(static_cast<std::int64_t>(study.output.selected.size()),
                                study.case_count);
}

class StudyReader {
 public:
  StudyReader(std::string file, std::string text) {
    study_.file = std::move(file);
    study_.text = std::move(text);
  }

  Study Read() {
    toml::table root;
    try {
      root = toml::parse(study_.text, study_.file);
    } catch (const toml::parse_error& e) {
      Problem(static_cast<int>(e.source().begin.line), "",
              fmt::format("TOML syntax error: {}", e.description()));
      ThrowIfProblems();
    }
    CheckKeys(root, "", {"study", "parameter", "safety", "output"});
    ReadStudyTable(root);
    ThrowIfProblems();  // nothing to vary without the base decks
    ReadParameters(root);
    ReadSafety(root);
    ReadOutput(root);
    ThrowIfProblems();
    CheckCaseDecks();
    ThrowIfProblems();
    return std::move(study_);
  }

 private:
  void Problem(int line, std::string key, std::string message) {
    problems_.push_back({study_.file, line, std::move(key), std::move(message)});
  }
  void ThrowIfProblems() {
    if (!problems_.empty()) throw StudyError(problems_);
  }

  void CheckKeys(const toml::table& table, const std::string& prefix,
                 std::initializer_list<std::string_view> known) {
    for (auto&& [k, v] : table) {
      if (std::find(known.begin(), known.end(), k.str()) != known.end()) continue;
      std::string list;
      for (std::string_view n : known) list += fmt::format("{}{}", list.empty() ? "" : ", ", n);
      Problem(LineOf(v), prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str()),
              fmt::format("unknown key; expected one of: {}", list));
    }
  }

  const toml::table* Table(const toml::table& parent, std::string_view name,
                           const std::string& path, bool required) {
    const toml::node* node = parent.get(name);
    if (node == nullptr) {
      if (required) Problem(0, path, fmt::format("required table [{}] is missing", path));
      return nullptr;
    }
    if (const toml::table* t = node->as_table()) return t;
    Problem(LineOf(*node), path, fmt::format("expected a table, got {}", TypeName(*node)));
    return nullptr;
  }

  std::optional<double> Number(const toml::table& t, std::string_view name,
                               const std::string& path) {
    const toml::node* node = t.get(name);
    if (node == nullptr) return std::nullopt;
    double v = 0.0;
    if (const auto* i = node->as_integer()) {
      v = static_cast<double>(i->get());
    } else if (const auto* f = node->as_floating_point()) {
      v = f->get();
    } else {
      Problem(LineOf(*node), path, fmt::format("expected a number, got {}", TypeName(*node)));
      return std::nullopt;
    }
    if (!std::isfinite(v)) {
      Problem(LineOf(*node), path, "must be finite");
      return std::nullopt;
    }
    return v;
  }

  std::optional<std::int64_t> Integer(const toml::table& t, std::string_view name,
                                      const std::string& path) {
    const toml::node* node = t.get(name);
    if (node == nullptr) return std::nullopt;
    if (const auto* i = node->as_integer()) return i->get();
    Problem(LineOf(*node), path, fmt::format("expected an integer, got {}", TypeName(*node)));
    return std::nullopt;
  }

  std::optional<bool> Boolean(const toml::table& t, std::string_view name,
                              const std::string& path) {
    const toml::node* node = t.get(name);
    if (node == nullptr) return std::nullopt;
    if (const auto* b = node->as_boolean()) return b->get();
    Problem(LineOf(*node), path, fmt::format("expected true or false, got {}", TypeName(*node)));
    return std::nullopt;
  }

  std::optional<std::string> String(const toml::table& t, std::string_view name,
                                    const std::string& path) {
    const toml::node* node = t.get(name);
    if (node == nullptr) return std::nullopt;
    if (const auto* s = node->as_string()) return s->get();
    Problem(LineOf(*node), path, fmt::format("expected a string, got {}", TypeName(*node)));
    return std::nullopt;
  }

  void ReadStudyTable(const toml::table& root) {
    const toml::table* t = Table(root, "study", "study", true);
    if (t == nullptr) return;
    CheckKeys(*t, "study", {"name", "decks", "seed", "samples", "max_cases", "max_memory_mb"});
    if (auto mb = Number(*t, "max_memory_mb", "study.max_memory_mb")) {
      if (!(*mb > 0.0)) {
        Problem(LineOf(*t->get("max_memory_mb")), "study.max_memory_mb",
                fmt::format("must be > 0, got {:.6g}", *mb));
      } else {
        study_.max_memory_mb = *mb;
      }
    }
    if (auto max_cases = Integer(*t, "max_cases", "study.max_cases")) {
      if (*max_cases < 1) {
        Problem(LineOf(*t->get("max_cases")), "study.max_cases",
                fmt::format("must be at least 1, got {}", *max_cases));
      } else {
        study_.max_cases = *max_cases;
      }
    }
    study_.name = String(*t, "name", "study.name").value_or(
        std::filesystem::path(study_.file).stem().string());
    if (auto seed = Integer(*t, "seed", "study.seed")) {
      if (*seed < 0) Problem(LineOf(*t->get("seed")), "study.seed", "must be >= 0");
      study_.seed = static_cast<std::uint64_t>(*seed);
    }
    if (auto samples = Integer(*t, "samples", "study.samples")) {
      if (*samples < 1) {
        Problem(LineOf(*t->get("samples")), "study.samples",
                fmt::format("must be at least 1 (draws per grid point), got {}", *samples));
      }
      if (*samples > study_.max_cases) {
        Problem(LineOf(*t->get("samples")), "study.samples",
                fmt::format("{} draws exceed study.max_cases = {} (raise it to run this)", *samples,
                            study_.max_cases));
      } else {
        study_.samples = *samples;
      }
    }
    const toml::node* decks = t->get("decks");
    const toml::array* list = decks ? decks->as_array() : nullptr;
    if (list == nullptr || list->empty()) {
      Problem(decks ? LineOf(*decks) : LineOf(*t), "study.decks",
              "expected a non-empty array of deck files (merged in order, relative to the study "
              "file)");
      return;
    }
    const std::filesystem::path dir = std::filesystem::path(study_.file).parent_path();
    std::vector<std::string> paths;
    for (const toml::node& n : *list) {
      const auto* s = n.as_string();
      if (s == nullptr) {
        Problem(LineOf(n), "study.decks", fmt::format("expected a file name, got {}", TypeName(n)));
        continue;
      }
      const std::filesystem::path p(s->get());
      const std::string path = (p.is_absolute() ? p : dir / p).lexically_normal().string();
      const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes);
      std::ifstream in(path, std::ios::binary);
      if (problem || !in) {
        Problem(LineOf(n), "study.decks",
                fmt::format("cannot read deck file '{}'{}", path, problem ? ": " + *problem : ""));
        continue;
      }
      std::ostringstream text;
      text << in.rdbuf();
      study_.base_decks.push_back({path, text.str()});
    }
    if (!problems_.empty()) return;
    try {
      study_.parsed_base = ParsedDecks(study_.base_decks);
      study_.base = LoadDeckTexts(study_.base_decks);
    } catch (const DeckError& e) {
      for (const DeckProblem& p : e.problems()) problems_.push_back(p);
    }
  }

  /// The base decks' number at `key` (element `element` of an array), if
  /// set; `array`: the whole array there (element parameters).
  std::optional<double> BaseValue(const std::string& key, int element,
                                  std::vector<double>* array) const {
    const toml::table merged = toml::parse(study_.base.merged_toml, std::string_view("merged base deck"));
    toml::node_view<const toml::node> node = merged.at_path(key);
    if (element >= 0) {
      if (const toml::array* a = node.as_array()) {
        for (const toml::node& n : *a) array->push_back(n.value<double>().value_or(0.0));
      }
      node = node[static_cast<size_t>(element)];
    }
    if (auto v = node.value<double>()) return *v;
    return std::nullopt;
  }

  void ReadParameters(const toml::table& root) {
    const toml::node* node = root.get("parameter");
    if (node == nullptr) return;  // a single case: the base decks alone
    const toml::array* list = node->as_array();
    if (list == nullptr || !list->is_array_of_tables()) {
      Problem(LineOf(*node), "parameter", "expected [[parameter]] tables");
      return;
    }
    const std::vector<std::string> deck_keys = DeckKeyPaths();
    std::set<std::string> seen;
    for (const toml::node& item : *list) {
      const toml::table& t = *item.as_table();
      SweepParameter p;
      p.line = LineOf(t);
      const auto key = String(t, "key", "parameter.key");
      if (!key) {
        if (t.get("key") == nullptr) Problem(p.line, "parameter.key", "required: the deck key to vary");
        continue;
      }
      p.key = *key;
      const std::string where = fmt::format("parameter {}", p.key);
      CheckKeys(t, where,
                {"key", "values", "range", "distribution", "low", "high", "mean", "sd", "min",
                 "max", "relative"});
      if (!seen.insert(p.key).second) {
        Problem(p.line, where, "varied twice; give each key one [[parameter]]");
        continue;
      }
      p.deck_key = p.key;
      if (const size_t bracket = p.key.find('['); bracket != std::string::npos) {
        p.deck_key = p.key.substr(0, bracket);
        const std::string index = p.key.substr(bracket + 1);
        char* end = nullptr;
        const long i = std::strtol(index.c_str(), &end, 10);
        if (index.empty() || end == index.c_str() || std::string(end) != "]" || i < 0) {
          Problem(p.line, where, "expected KEY or KEY[INDEX] with a non-negative INDEX");
          continue;
        }
        p.element = static_cast<int>(i);
      }
      if (std::find(deck_keys.begin(), deck_keys.end(), p.deck_key) == deck_keys.end()) {
        Problem(p.line, where,
                fmt::format("unknown parameter: '{}' is not a deck key (docs/deck-reference.md)",
                            p.deck_key));
        continue;
      }
      p.relative = Boolean(t, "relative", where + ".relative").value_or(false);
      ReadValues(t, where, &p);
      if (p.relative || p.element >= 0) {
        const std::optional<double> base = BaseValue(p.deck_key, p.element, &p.base_array);
        if (!base) {
          Problem(p.line, where,
                  p.element >= 0
                      ? fmt::format("the base decks must set '{}' as an array with an element "
                                    "[{}] (the other elements are kept)",
                                    p.deck_key, p.element)
                      : fmt::format("relative = true needs the base decks to set '{}'", p.key));
          continue;
        }
        p.base_value = *base;
      }
      if (p.deck_key.rfind("aero.", 0) == 0) study_.varies_aero = true;
      study_.parameters.push_back(std::move(p));
    }
  }

  void ReadValues(const toml::table& t, const std::string& where, SweepParameter* p) {
    const bool has_values = t.get("values") != nullptr, has_range = t.get("range") != nullptr;
    const toml::node* dist = t.get("distribution");
    if (int(has_values) + int(has_range) + int(dist != nullptr) != 1) {
      Problem(p->line, where, "give exactly one of values = [...], range = {...} or distribution");
      return;
    }
    if (has_values) {
      const toml::node& node = *t.get("values");
      const toml::array* a = node.as_array();
      if (a == nullptr) {
        Problem(LineOf(node), where + ".values",
                fmt::format("expected an array of numbers, got {}", TypeName(node)));
        return;
      }
      if (a->empty()) {
        Problem(LineOf(node), where + ".values", "empty range: give at least one value");
        return;
      }
      p->integer = a->is_homogeneous(toml::node_type::integer);
      for (const toml::node& v : *a) {
        if (auto x = v.value<double>(); x && (v.is_integer() || v.is_floating_point()) &&
                                        std::isfinite(*x)) {
          p->values.push_back(*x);
        } else {
          Problem(LineOf(v), where + ".values",
                  fmt::format("expected finite numbers, got {}", TypeName(v)));
        }
      }
      return;
    }
    if (has_range) {
      const toml::node& node = *t.get("range");
      const toml::table* r = node.as_table();
      const std::string rk = where + ".range";
      if (r == nullptr) {
        Problem(LineOf(node), rk, "expected { from = A, to = B, count = N } or { from, to, step }");
        return;
      }
      CheckKeys(*r, rk, {"from", "to", "count", "step"});
      const auto from = Number(*r, "from", rk + ".from"), to = Number(*r, "to", rk + ".to");
      const auto count = Integer(*r, "count", rk + ".count");
      const auto step = Number(*r, "step", rk + ".step");
      if (!from || !to || (count.has_value() == step.has_value())) {
        Problem(LineOf(node), rk, "expected { from = A, to = B, count = N } or { from, to, step }");
        return;
      }
      if (count) {
        if (*count < 1 || (*count == 1 && *from != *to)) {
          Problem(LineOf(node), rk,
                  fmt::format("empty range: count must be at least 2 (1 only when from = to), got "
                              "{}",
                              *count));
          return;
        }
        if (*to < *from) {
          Problem(LineOf(node), rk,
                  fmt::format("reversed range: needs to >= from (from {:.6g}, to {:.6g})", *from, *to));
          return;
        }
        if (*count > study_.max_cases) {
          Problem(LineOf(node), rk,
                  fmt::format("count {} exceeds study.max_cases = {} (raise it to run this)", *count,
                              study_.max_cases));
          return;
        }
        for (std::int64_t i = 0; i < *count; ++i) {
          p->values.push_back(*count == 1 ? *from
                                          : *from + (*to - *from) * static_cast<double>(i) /
                                                        static_cast<double>(*count - 1));
        }
        return;
      }
      if (!(*step > 0.0) || *to < *from) {
        Problem(LineOf(node), rk,
                fmt::format("empty range: needs step > 0 and to >= from (from {}, to {}, step {})",
                            *from, *to, *step));
        return;
      }
      // Values from, from + step, ... up to `to` with a relative slack of
      // 1e-9 steps, so that (0, 1, 0.1) ends at 1 despite rounding.
      const double n = std::floor((*to - *from) / *step + 1e-9);
      if (!(n + 1.0 <= static_cast<double>(study_.max_cases))) {
        Problem(LineOf(node), rk,
                fmt::format("{:.6g} values (from {:.6g} to {:.6g} by {:.6g}) exceed study.max_cases = "
                            "{} (raise it to run this)",
                            n + 1.0, *from, *to, *step, study_.max_cases));
        return;
      }
      for (double i = 0; i <= n; ++i) p->values.push_back(*from + i * *step);
      return;
    }
    const std::string dk = where + ".distribution";
    const auto kind = String(t, "distribution", dk);
    if (!kind) return;
    Distribution d;
    const auto num = [&](const char* name) { return Number(t, name, where + "." + name); };
    if (*kind == "uniform") {
      const auto low = num("low"), high = num("high");
      for (const char* extra : {"mean", "sd", "min", "max"}) {
        if (t.get(extra) != nullptr) {
          Problem(LineOf(*t.get(extra)), where + "." + extra,
                  "bad distribution: uniform takes low and high only");
        }
      }
      if (!low || !high || !(*low < *high)) {
        Problem(LineOf(*dist), dk, "bad distribution: uniform needs low < high");
        return;
      }
      d.kind = Distribution::Kind::kUniform;
      d.low = *low;
      d.high = *high;
    } else if (*kind == "normal") {
      const auto mean = num("mean"), sd = num("sd");
      d.min = num("min");
      d.max = num("max");
      for (const char* extra : {"low", "high"}) {
        if (t.get(extra) != nullptr) {
          Problem(LineOf(*t.get(extra)), where + "." + extra,
                  "bad distribution: normal takes mean, sd and optional min, max");
        }
      }
      if (!mean || !sd || !(*sd > 0.0)) {
        Problem(LineOf(*dist), dk, "bad distribution: normal needs mean and sd > 0");
        return;
      }
      d.kind = Distribution::Kind::kNormal;
      d.mean = *mean;
      d.sd = *sd;
      const double lo = d.min ? NormalCdf((*d.min - d.mean) / d.sd) : 0.0;
      const double hi = d.max ? NormalCdf((*d.max - d.mean) / d.sd) : 1.0;
      if (hi - lo < kMinWindowMass) {
        Problem(LineOf(*dist), dk,
                fmt::format("bad distribution: [min, max] holds {:.2g} of the normal's "
                            "probability (at least {:g} needed)",
                            std::max(hi - lo, 0.0), kMinWindowMass));
        return;
      }
    } else {
      Problem(LineOf(*dist), dk,
              fmt::format("bad distribution '{}': expected \"uniform\" or \"normal\"", *kind));
      return;
    }
    p->distribution = d;
  }

  void ReadSafety(const toml::table& root) {
    const toml::table* t = Table(root, "safety", "safety", false);
    if (t == nullptr) return;
    CheckKeys(*t, "safety",
              {"clearance_ft", "clearance_time_s", "store_radius_ft", "aircraft", "max_pitch_deg",
               "max_yaw_deg", "max_roll_deg", "no_return", "return_tolerance_ft"});
    SafetyCriteria& c = study_.safety;
    const auto positive = [&](const char* name, bool zero_ok) -> std::optional<double> {
      const std::string key = std::string("safety.") + name;
      auto v = Number(*t, name, key);
      if (v && (zero_ok ? *v < 0.0 : *v <= 0.0)) {
        Problem(LineOf(*t->get(name)), key, zero_ok ? "must be >= 0" : "must be > 0");
        return std::nullopt;
      }
      return v;
    };
    c.clearance_ft = positive("clearance_ft", false);
    c.clearance_time_s = positive("clearance_time_s", true).value_or(0.0);
    c.store_radius_ft = positive("store_radius_ft", true).value_or(0.0);
    c.max_pitch_deg = positive("max_pitch_deg", false);
    c.max_yaw_deg = positive("max_yaw_deg", false);
    c.max_roll_deg = positive("max_roll_deg", false);
    c.no_return = Boolean(*t, "no_return", "safety.no_return").value_or(false);
    c.return_tolerance_ft = positive("return_tolerance_ft", true).value_or(c.return_tolerance_ft);
    if (const toml::node* boxes = t->get("aircraft")) {
      const toml::array* list = boxes->as_array();
      if (list == nullptr || !list->is_array_of_tables()) {
        Problem(LineOf(*boxes), "safety.aircraft", "expected [[safety.aircraft]] tables");
      } else {
        for (const toml::node& item : *list) {
          const toml::table& b = *item.as_table();
          CheckKeys(b, "safety.aircraft", {"name", "min_ft", "max_ft"});
          AircraftBox box;
          box.name = String(b, "name", "safety.aircraft.name")
                         .value_or(fmt::format("box {}", c.aircraft.size() + 1));
          bool ok = true;
          for (auto [name, out] : {std::pair{"min_ft", &box.min_P_ft}, {"max_ft", &box.max_P_ft}}) {
            const toml::node* n = b.get(name);
            const toml::array* a = n ? n->as_array() : nullptr;
            const std::string key = std::string("safety.aircraft.") + name;
            if (a == nullptr || a->size() != 3) {
              Problem(n ? LineOf(*n) : LineOf(b), key,
                      "expected [x, y, z]: a box corner in pylon axes, ft from the store cg at "
                      "carriage");
              ok = false;
              continue;
            }
            for (int i = 0; i < 3; ++i) (*out)(i) = a->get(i)->value<double>().value_or(NAN);
            if (!out->allFinite()) {
              Problem(LineOf(*n), key, "expected three finite numbers");
              ok = false;
            }
          }
          if (ok && !(box.min_P_ft.array() <= box.max_P_ft.array()).all()) {
            Problem(LineOf(b), "safety.aircraft", fmt::format("{}: min_ft must be <= max_ft", box.name));
            ok = false;
          }
          if (ok) c.aircraft.push_back(box);
        }
      }
    }
    if (c.clearance_ft && c.aircraft.empty() && t->get("clearance_time_s") == nullptr) {
      Problem(LineOf(*t->get("clearance_ft")), "safety.clearance_time_s",
              "required with clearance_ft and no [[safety.aircraft]]: the time by which the store "
              "must be clear of its carriage position");
    }
    if (!c.clearance_ft && t->get("clearance_time_s") != nullptr) {
      Problem(LineOf(*t->get("clearance_time_s")), "safety.clearance_time_s",
              "needs safety.clearance_ft");
    }
  }

  void ReadOutput(const toml::table& root) {
    const toml::table* t = Table(root, "output", "output", false);
    std::vector<std::string> keys;
    for (const SweepParameter& p : study_.parameters) keys.push_back(p.key);
    for (size_t i = 0; i < 2 && i < keys.size(); ++i) study_.output.envelope[i] = keys[i];
    if (t == nullptr) return;
    CheckKeys(*t, "output", {"trajectories", "cases", "envelope"});
    if (const auto keep = String(*t, "trajectories", "output.trajectories")) {
      if (*keep == "none") {
        study_.output.keep = KeepTrajectories::kNone;
      } else if (*keep == "failing") {
        study_.output.keep = KeepTrajectories::kFailing;
      } else if (*keep == "all") {
        study_.output.keep = KeepTrajectories::kAll;
      } else {
        Problem(LineOf(*t->get("trajectories")), "output.trajectories",
                fmt::format("expected \"none\", \"failing\" or \"all\", got \"{}\"", *keep));
      }
    }
    if (const toml::node* n = t->get("cases")) {
      const toml::array* a = n->as_array();
      if (a == nullptr) {
        Problem(LineOf(*n), "output.cases", "expected an array of case numbers");
      } else {
        for (const toml::node& v : *a) {
          const auto i = v.value<std::int64_t>();
          if (!v.is_integer() || !i || *i < 0) {
            Problem(LineOf(v), "output.cases", "expected case numbers >= 0");
          } else {
            study_.output.selected.push_back(*i);
          }
        }
      }
    }
    if (const toml::node* n = t->get("envelope")) {
      const toml::array* a = n->as_array();
      if (a == nullptr || a->size() != 2 || !a->is_homogeneous(toml::node_type::string)) {
        Problem(LineOf(*n), "output.envelope", "expected two parameter keys");
        return;
      }
      for (size_t i = 0; i < 2; ++i) {
        const std::string k = a->get(i)->value<std::string>().value();
        if (std::find(keys.begin(), keys.end(), k) == keys.end()) {
          Problem(LineOf(*n), "output.envelope", fmt::format("'{}' is not a varied parameter", k));
        }
        study_.output.envelope[i] = k;
      }
    }
  }

  /// Expands the grid and checks the case deck at every grid value and
  /// distribution bound, the other parameters at case 0's values.
  void CheckCaseDecks() {
    for (const SweepParameter& p : study_.parameters) {
      if (!p.values.empty()) {
        if (study_.grid_points > (std::int64_t{1} << 40) / static_cast<std::int64_t>(p.values.size())) {
          Problem(p.line, "parameter " + p.key, "the grid has more than 2^40 points");
          return;
        }
        study_.grid_points *= static_cast<std::int64_t>(p.values.size());
      }
    }
    if (study_.grid_points > study_.max_cases / study_.samples) {
      Problem(0, "study.max_cases",
              fmt::format("{} grid points x {} draws exceed study.max_cases = {} (raise it to run this)",
                          study_.grid_points, study_.samples, study_.max_cases));
      return;
    }
    study_.case_count = study_.grid_points * study_.samples;
    for (std::int64_t i : study_.output.selected) {
      if (i >= study_.case_count) {
        Problem(0, "output.cases",
                fmt::format("case {} does not exist (the study has {} cases)", i,
                            study_.case_count));
      }
    }
    const std::vector<double> case0 = CaseInputs(study_, 0);
    for (size_t j = 0; j < study_.parameters.size(); ++j) {
      const SweepParameter& p = study_.parameters[j];
      std::vector<double> probes = p.values;
      if (p.distribution) {
        const Distribution& d = *p.distribution;
        if (d.kind == Distribution::Kind::kUniform) {
          probes = {d.low, d.high};
        } else {
          probes = {d.min.value_or(d.mean), d.mean, d.max.value_or(d.mean)};
        }
        if (p.relative) {
          for (double& v : probes) v *= p.base_value;
        }
      }
      for (double v : probes) {
        std::vector<double> inputs = case0;
        inputs[j] = v;
        try {
          const Deck deck = LoadDeckTexts(study_.parsed_base, {study_.file + " [case overrides]",
                                                               CaseOverrideToml(study_, inputs)});
          NotePoints(deck.config);
        } catch (const DeckError& e) {
          std::string text;
          for (const DeckProblem& dp : e.problems()) {
            text += fmt::format("{}{}: {}", text.empty() ? "" : "; ", dp.key, dp.message);
          }
          Problem(p.line, "parameter " + p.key,
                  fmt::format("the deck refuses the value {}: {}", v, text));
          break;
        }
      }
    }
    CheckMemory();
    std::uint64_t h = 0xcbf29ce484222325ull;  // FNV-1a, 64 bit
    const auto hash = [&h](const std::string& s) {
      for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
      h = (h ^ 0xff) * 0x100000001b3ull;  // separator: ("ab","c") != ("a","bc")
    };
    hash(study_.text);
    for (const DeckText& d : study_.base_decks) hash(d.text);
    study_.fingerprint = h;
  }

  /// The most record points a case may write, over the decks probed.
  void NotePoints(const core::RunConfig& config) {
    if (const auto work = core::RunWorkBound(config))
      points_per_case_ = std::max(points_per_case_, work->points + 1.0);
  }

  void CheckMemory() {
    NotePoints(study_.base.config);
    const double mib = StudyMemoryEstimate_MiB(study_, points_per_case_);
    if (mib > study_.max_memory_mb) {
      Problem(0, "study.max_memory_mb",
              fmt::format("the result arrays need an estimated {:.6g} MiB ({} cases, {} kept "
                          "trajectories of up to {:.6g} points), more than study.max_memory_mb = "
                          "{:.6g} (raise it to run this)",
                          mib, study_.case_count, KeptTrajectories(study_), points_per_case_,
                          study_.max_memory_mb));
    }
  }

  Study study_;
  std::vector<DeckProblem> problems_;
  double points_per_case_ = 1.0;
};

}  // namespace

double StudyMemoryEstimate_MiB(const Study& study, double points_per_case) {
  // A case's row: CaseResult with its inputs, the writer's per-column copies
  // (case, safe, failed, points, seven figures, the inputs) and three
  // strings (status, reason, termination) of kStringBytes each, a generous
  // length for a reason naming every failed criterion.
  constexpr double kStringBytes = 256.0;
  const double parameters = static_cast<double>(study.parameters.size());
  const double row = sizeof(CaseResult) + 8.0 * parameters + 8.0 * (11.0 + parameters) +
                     3.0 * kStringBytes;
  const double trajectory = points_per_case * static_cast<double>(core::kNumColumns) * 8.0;
  const double bytes = static_cast<double>(study.case_count) * row +
                       static_cast<double>(KeptTrajectories(study)) * trajectory;
  return bytes / (1024.0 * 1024.0);
}

Study LoadStudy(const std::string& path) {
  if (const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes))
    throw StudyError({{path, 0, "", "study file: " + *problem}});
  std::ifstream in(path, std::ios::binary);
  if (!in) throw StudyError({{path, 0, "", "cannot read study file"}});
  std::ostringstream text;
  text << in.rdbuf();
  return ParseStudyString(text.str(), path);
}

Study ParseStudyString(const std::string& text, const std::string& name) {
  return StudyReader(name, text).Read();
}

std::vector<double> CaseInputs(const Study& study, std::int64_t case_index) {
  std::vector<double> inputs(study.parameters.size());
  std::int64_t grid = case_index / study.samples;
  // Row major: the last grid parameter varies fastest.
  for (size_t j = study.parameters.size(); j-- > 0;) {
    const SweepParameter& p = study.parameters[j];
    if (p.values.empty()) continue;
    const auto n = static_cast<std::int64_t>(p.values.size());
    inputs[j] = p.values[static_cast<size_t>(grid % n)];
    grid /= n;
  }
  for (size_t j = 0; j < study.parameters.size(); ++j) {
    const SweepParameter& p = study.parameters[j];
    if (p.distribution) inputs[j] = Draw(*p.distribution, study.seed, case_index, j);
    if (p.relative) inputs[j] *= p.base_value;
  }
  return inputs;
}

std::string CaseOverrideToml(const Study& study, const std::vector<double>& inputs) {
  // Array elements of one key are gathered into one array (the base decks'
  // other elements kept), written as a dotted key: TOML's a.b.c = v.
  std::map<std::string, std::vector<std::string>> arrays;
  std::string out;
  for (size_t j = 0; j < study.parameters.size(); ++j) {
    const SweepParameter& p = study.parameters[j];
    const std::string value = p.integer && p.distribution == std::nullopt && !p.relative
                                  ? fmt::format("{}", static_cast<std::int64_t>(inputs[j]))
                                  : TomlFloat(inputs[j]);
    if (p.element < 0) {
      out += fmt::format("{} = {}\n", p.deck_key, value);
      continue;
    }
    auto [it, added] = arrays.try_emplace(p.deck_key);
    if (added) {
      for (const double v : p.base_array) it->second.push_back(TomlFloat(v));
    }
    if (it->second.size() <= static_cast<size_t>(p.element)) {
      it->second.resize(static_cast<size_t>(p.element) + 1, "0.0");
    }
    it->second[static_cast<size_t>(p.element)] = value;
  }
  for (const auto& [key, values] : arrays) {
    std::string list;
    for (const std::string& v : values) list += fmt::format("{}{}", list.empty() ? "" : ", ", v);
    out += fmt::format("{} = [{}]\n", key, list);
  }
  return out;
}

Deck CaseDeck(const Study& study, std::int64_t case_index, const std::vector<double>& inputs) {
  return LoadDeckTexts(study.parsed_base, {fmt::format("{} [case {}]", study.file, case_index),
                                           CaseOverrideToml(study, inputs)});
}

}  // namespace storesep::sweep
