// Rig setup and virtual-tunnel files (TOML). Keys and meanings: docs/rig.md,
// "Setup files"; keep the two in agreement.
#include "storesep/rig/setup.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "storesep/core/input_file.hpp"

namespace storesep::rig {

bool DeflectionConstants::AllZero() const {
  return k_alpha_N_deg_per_lb == 0.0 && k_alpha_m_deg_per_inlb == 0.0 &&
         k_psi_Y_deg_per_lb == 0.0 && k_psi_n_deg_per_inlb == 0.0 && k_phi_l_deg_per_inlb == 0.0 &&
         k_Y_Y_in_per_lb == 0.0 && k_Y_n_in_per_inlb == 0.0 && k_Z_N_in_per_lb == 0.0 &&
         k_Z_m_in_per_inlb == 0.0;
}

const char* KinematicsModeName(KinematicsMode m) {
  return m == KinematicsMode::kExact ? "exact" : "report";
}
const char* PredictionModeName(PredictionMode m) {
  switch (m) {
    case PredictionMode::kFixed: return "fixed";
    case PredictionMode::kAdaptive: return "adaptive";
    case PredictionMode::kModel: return "model";
  }
  return "fixed";
}
std::optional<KinematicsMode> KinematicsModeFromName(std::string_view name) {
  for (const KinematicsMode m : {KinematicsMode::kExact, KinematicsMode::kReport})
    if (name == KinematicsModeName(m)) return m;
  return std::nullopt;
}
std::optional<PredictionMode> PredictionModeFromName(std::string_view name) {
  for (const PredictionMode m :
       {PredictionMode::kFixed, PredictionMode::kAdaptive, PredictionMode::kModel})
    if (name == PredictionModeName(m)) return m;
  return std::nullopt;
}

namespace {

int LineOf(const toml::node& n) { return static_cast<int>(n.source().begin.line); }

/// Collects the problems of one file; each is "FILE:LINE: KEY: message".
struct Problems {
  std::string path;
  std::vector<std::string> list;
  void Add(int line, const std::string& key, const std::string& message) {
    list.push_back(fmt::format("{}:{}: {}: {}", path, line, key, message));
  }
};

/// Reads the keys of one TOML table into typed fields, remembering which keys
/// it used so that the rest can be reported as unknown.
class TableReader {
 public:
  TableReader(const toml::table* table, std::string prefix, Problems* problems)
      : table_(table), prefix_(std::move(prefix)), problems_(problems) {}

  bool present() const { return table_ != nullptr; }
  int line() const { return table_ ? LineOf(*table_) : 0; }

  std::string Key(std::string_view key) const {
    return prefix_.empty() ? std::string(key) : prefix_ + "." + std::string(key);
  }

  const toml::node* Get(std::string_view key) {
    used_.insert(std::string(key));
    if (!table_) return nullptr;
    return table_->get(key);
  }

  void Number(std::string_view key, double* out, bool required = false) {
    const toml::node* n = Get(key);
    if (!n) {
      if (required) problems_->Add(line(), Key(key), "required number is missing");
      return;
    }
    if (auto v = n->value<double>(); v && n->is_number()) {
      if (!std::isfinite(*v)) {
        problems_->Add(LineOf(*n), Key(key), "must be finite");
        return;
      }
      *out = *v;
    } else {
      problems_->Add(LineOf(*n), Key(key), "must be a number");
    }
  }

  void Integer(std::string_view key, int* out) {
    const toml::node* n = Get(key);
    if (!n) return;
    if (auto v = n->value<std::int64_t>(); v && n->is_integer()) {
      *out = static_cast<int>(*v);
    } else {
      problems_->Add(LineOf(*n), Key(key), "must be an integer");
    }
  }

  void Unsigned64(std::string_view key, std::uint64_t* out) {
    const toml::node* n = Get(key);
    if (!n) return;
    if (auto v = n->value<std::int64_t>(); v && n->is_integer() && *v >= 0) {
      *out = static_cast<std::uint64_t>(*v);
    } else {
      problems_->Add(LineOf(*n), Key(key), "must be a non-negative integer");
    }
  }

  void Bool(std::string_view key, bool* out) {
    const toml::node* n = Get(key);
    if (!n) return;
    if (auto v = n->value<bool>(); v && n->is_boolean()) {
      *out = *v;
    } else {
      problems_->Add(LineOf(*n), Key(key), "must be true or false");
    }
  }

  void String(std::string_view key, std::string* out, bool required = false) {
    const toml::node* n = Get(key);
    if (!n) {
      if (required) problems_->Add(line(), Key(key), "required string is missing");
      return;
    }
    if (auto v = n->value<std::string>(); v && n->is_string()) {
      *out = *v;
    } else {
      problems_->Add(LineOf(*n), Key(key), "must be a string");
    }
  }

  template <std::size_t N>
  void Numbers(std::string_view key, std::array<double, N>* out) {
    const toml::node* n = Get(key);
    if (!n) return;
    const toml::array* a = n->as_array();
    if (!a || a->size() != N) {
      problems_->Add(LineOf(*n), Key(key), fmt::format("must be an array of {} numbers", N));
      return;
    }
    for (std::size_t i = 0; i < N; ++i) {
      const auto v = (*a)[i].value<double>();
      if (!v || !(*a)[i].is_number() || !std::isfinite(*v)) {
        problems_->Add(LineOf(*n), Key(key), fmt::format("element {} must be a finite number", i));
        return;
      }
      (*out)[i] = *v;
    }
  }

  /// A sub-table; absent gives a reader of nothing (all defaults).
  TableReader Sub(std::string_view key) {
    const toml::node* n = Get(key);
    if (n && !n->is_table()) {
      problems_->Add(LineOf(*n), Key(key), "must be a table");
      return TableReader(nullptr, Key(key), problems_);
    }
    return TableReader(n ? n->as_table() : nullptr, Key(key), problems_);
  }

  /// Loads as a table {FN_lb, FY_lb, FA_lb, Ml_inlb, Mm_inlb, Mn_inlb}.
  void Loads(std::string_view key, Loads6* out) {
    TableReader t = Sub(key);
    if (!t.present()) return;
    std::array<double, 6> a = out->ToArray();
    for (int i = 0; i < 6; ++i)
      t.Number(kLoadKeys[static_cast<std::size_t>(i)], &a[static_cast<std::size_t>(i)]);
    *out = Loads6::FromArray(a);
    t.Finish();
  }

  /// Rig coordinates as a table {x_in, y_in, z_in, pitch_deg, yaw_deg, roll_deg}.
  void Coordinates(TableReader* t, RigCoordinates* out, bool required) {
    std::array<double, 6> a = out->ToArray();
    for (int i = 0; i < 6; ++i) {
      t->Number(kAxisKeys[static_cast<std::size_t>(i)], &a[static_cast<std::size_t>(i)], required);
    }
    *out = RigCoordinates::FromArray(a);
  }

  /// Keys present in the table that no Get asked for.
  void Finish(const std::set<std::string>& also_allowed = {}) {
    if (!table_) return;
    for (const auto& [k, v] : *table_) {
      const std::string key(k.str());
      if (used_.count(key) == 0 && also_allowed.count(key) == 0) {
        problems_->Add(LineOf(v), Key(key), "unknown key");
      }
    }
  }

 private:
  const toml::table* table_;
  std::string prefix_;
  Problems* problems_;
  std::set<std::string> used_;
};

toml::table ParseFile(const std::string& path) {
  if (const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes))
    throw SetupError(fmt::format("{}: {}", path, *problem));
  try {
    return toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw SetupError(
        fmt::format("{}:{}: TOML syntax error: {}", path, e.source().begin.line, e.description()));
  }
}

void ReadSetup(const toml::table& root, const std::string& path, Problems* problems, RigSetup* s,
               TableReader* top) {
  s->path = path;
  top->String("title", &s->title);
  top->Bool("synthetic", &s->synthetic);

  {
    TableReader t = top->Sub("store_reference");
    if (!t.present()) problems->Add(0, "store_reference", "required table is missing");
    t.Number("ref_area_ft2", &s->store.ref_area_ft2, true);
    t.Number("l1_ft", &s->store.l1_ft, true);
    s->store.l2_ft = s->store.l1_ft;
    t.Number("l2_ft", &s->store.l2_ft);
    s->store.l3_ft = s->store.l2_ft;
    t.Number("l3_ft", &s->store.l3_ft);
    t.Number("x_cg_ft", &s->store.x_cg_ft, true);
    t.Number("length_ft", &s->store.length_ft, true);
    t.Number("diameter_ft", &s->store.diameter_ft, true);
    t.Finish();
  }
  {
    TableReader t = top->Sub("model");
    if (!t.present()) problems->Add(0, "model", "required table is missing");
    ModelConfig& m = s->model;
    t.Number("scale", &m.scale, true);
    t.Number("scale_change", &m.scale_change);
    t.Number("x_bf_in", &m.x_bf_in, true);
    t.Number("y_m_in", &m.y_m_in);
    t.Number("z_m_in", &m.z_m_in);
    t.Number("weight_lb", &m.weight_lb, true);
    m.weight_normal_lb = m.weight_side_lb = m.weight_axial_lb = m.weight_lb;
    t.Number("weight_normal_lb", &m.weight_normal_lb);
    t.Number("weight_side_lb", &m.weight_side_lb);
    t.Number("weight_axial_lb", &m.weight_axial_lb);
    t.Number("xbar_m_in", &m.xbar_m_in);
    m.xbar_n_in = m.xbar_m_in;
    t.Number("xbar_n_in", &m.xbar_n_in);
    t.Number("ybar_in", &m.ybar_in);
    t.Number("zbar_in", &m.zbar_in);
    t.Bool("weight_zeroed", &m.weight_zeroed);
    t.Finish();
  }
  {
    TableReader t = top->Sub("balance");
    if (!t.present()) problems->Add(0, "balance", "required table is missing");
    BalanceConfig& b = s->balance;
    t.String("name", &b.name);
    t.Number("x_m_ec_in", &b.x_m_ec_in, true);
    b.x_n_ec_in = b.x_m_ec_in;
    t.Number("x_n_ec_in", &b.x_n_ec_in);
    t.Loads("static_limit", &b.static_limit);
    t.Loads("dynamic_limit", &b.dynamic_limit);
    t.Finish();
  }
  {
    TableReader t = top->Sub("sting");
    if (!t.present()) problems->Add(0, "sting", "required table is missing");
    StingConfig& st = s->sting;
    t.String("name", &st.name);
    t.Number("roll_mechanism_offset_in", &st.roll_mechanism_offset_in);
    t.Number("roll_axis_lateral_in", &st.roll_axis_lateral_in);
    t.Number("pitch_to_yaw_in", &st.pitch_to_yaw_in);
    t.Number("roll_face_in", &st.roll_face_in);
    t.Number("knuckle_in", &st.knuckle_in, true);
    t.Number("bend_to_balance_face_in", &st.bend_to_balance_face_in, true);
    t.Number("prebend_pitch_deg", &st.prebend_pitch_deg);
    t.Number("prebend_yaw_deg", &st.prebend_yaw_deg);
    t.Number("radius_in", &st.radius_in);
    t.Bool("nonrolling", &st.nonrolling);
    {
      TableReader d = t.Sub("deflection");
      DeflectionConstants& k = st.deflection;
      d.Number("k_alpha_N_deg_per_lb", &k.k_alpha_N_deg_per_lb);
      d.Number("k_alpha_m_deg_per_inlb", &k.k_alpha_m_deg_per_inlb);
      d.Number("k_psi_Y_deg_per_lb", &k.k_psi_Y_deg_per_lb);
      d.Number("k_psi_n_deg_per_inlb", &k.k_psi_n_deg_per_inlb);
      d.Number("k_phi_l_deg_per_inlb", &k.k_phi_l_deg_per_inlb);
      d.Number("k_Y_Y_in_per_lb", &k.k_Y_Y_in_per_lb);
      d.Number("k_Y_n_in_per_inlb", &k.k_Y_n_in_per_inlb);
      d.Number("k_Z_N_in_per_lb", &k.k_Z_N_in_per_lb);
      d.Number("k_Z_m_in_per_inlb", &k.k_Z_m_in_per_inlb);
      d.Finish();
    }
    t.Finish();
  }
  {
    TableReader t = top->Sub("limits");
    TravelLimits& l = s->limits;
    std::string preset;
    t.String("preset", &preset);
    if (preset == "wide") {
      // Design travel and beyond: for tests that must not meet a limit.
      // Design travel (the drives' full scale) stays that of the 4T CTS.
      l.positive = {1e6, 1e6, 1e6, 89.0, 89.0, 1e6};
      l.negative = {-1e6, -1e6, -1e6, -89.0, -89.0, -1e6};
    } else if (!preset.empty() && preset != "4T") {
      problems->Add(t.line(), t.Key("preset"),
                    fmt::format("'{}' is not \"4T\" or \"wide\"", preset));
    }
    t.Numbers("positive", &l.positive);
    t.Numbers("negative", &l.negative);
    t.Numbers("tolerance", &l.tolerance);
    t.Numbers("design", &l.design);
    t.Finish();
  }
  {
    TableReader t = top->Sub("touch_point");
    if (!t.present()) problems->Add(0, "touch_point", "required table is missing");
    t.Coordinates(&t, &s->touch.rig, true);
    t.Number("alpha_deg", &s->touch.alpha_deg);
    t.Number("box_dy_in", &s->touch.box_dy_in);
    t.Number("box_dz_in", &s->touch.box_dz_in);
    t.Finish();
  }
  {
    TableReader t = top->Sub("tunnel");
    TunnelGeometry& g = s->tunnel;
    t.Number("wall_half_width_in", &g.wall_half_width_in);
    t.Number("wall_half_height_in", &g.wall_half_height_in);
    t.Number("nose_wall_clearance_in", &g.nose_wall_clearance_in);
    t.Number("sting_clearance_in", &g.sting_clearance_in);
    t.Number("touch_distance_in", &g.touch_distance_in);
    t.Finish();
  }
  // [[aircraft.box]]: the aircraft model's boxes.
  {
    TableReader t = top->Sub("aircraft");
    if (t.present()) {
      const toml::node* boxes = t.Get("box");
      if (boxes) {
        const toml::array* a = boxes->as_array();
        if (!a || !a->is_array_of_tables()) {
          problems->Add(LineOf(*boxes), "aircraft.box",
                        "must be an array of tables ([[aircraft.box]])");
        } else {
          for (std::size_t i = 0; i < a->size(); ++i) {
            TableReader b((*a)[i].as_table(), fmt::format("aircraft.box[{}]", i), problems);
            Box box;
            b.String("name", &box.name);
            b.Numbers("min_in", &box.min_in);
            b.Numbers("max_in", &box.max_in);
            for (int k = 0; k < 3; ++k) {
              if (!(box.max_in[static_cast<std::size_t>(k)] >
                    box.min_in[static_cast<std::size_t>(k)])) {
                problems->Add(b.line(), b.Key("max_in"), "each max must exceed its min");
                break;
              }
            }
            b.Finish();
            s->tunnel.aircraft.push_back(box);
          }
        }
      }
      t.Finish();
    }
  }
  {
    TableReader t = top->Sub("loop");
    LoopConfig& l = s->loop;
    std::string kin = KinematicsModeName(l.kinematics);
    t.String("kinematics", &kin);
    if (const auto mode = KinematicsModeFromName(kin)) {
      l.kinematics = *mode;
    } else {
      problems->Add(t.line(), t.Key("kinematics"),
                    fmt::format("'{}' is not \"exact\" or \"report\"", kin));
    }
    t.Number("deflection_change_in", &l.deflection_change_in);
    t.Number("deflection_change_deg", &l.deflection_change_deg);
    t.Number("deflection_change_roll_deg", &l.deflection_change_roll_deg);
    t.Integer("max_repositions", &l.max_repositions);
    t.Number("max_step_deg", &l.max_step_deg);
    t.Number("max_step_in", &l.max_step_in);
    t.Number("critical_moment_inlb", &l.critical_moment_inlb);
    t.Number("roll_mechanism_moment_inlb", &l.roll_mechanism_moment_inlb);
    t.Integer("noroll", &l.noroll);
    int ip = static_cast<int>(l.ip_mode);
    t.Integer("ip_mode", &ip);
    if (ip < 1 || ip > 4) {
      problems->Add(t.line(), t.Key("ip_mode"), fmt::format("{} is not 1, 2, 3 or 4", ip));
    } else {
      l.ip_mode = static_cast<IpMode>(ip);
    }
    t.Numbers("station_keeping_offset_in", &l.station_keeping_offset_in);
    t.Number("ip_step_in", &l.ip_step_in);
    t.Number("mach_tolerance", &l.mach_tolerance);
    {
      TableReader p = t.Sub("prediction");
      PredictionConfig& pc = l.prediction;
      std::string mode = PredictionModeName(pc.mode);
      p.String("mode", &mode);
      if (const auto m = PredictionModeFromName(mode)) {
        pc.mode = *m;
      } else {
        problems->Add(p.line(), p.Key("mode"),
                      fmt::format("'{}' is not \"fixed\", \"adaptive\" or \"model\"", mode));
      }
      p.Numbers("band", &pc.band);
      p.Number("initial_interval_s", &pc.initial_interval_s);
      p.Number("max_interval_s", &pc.max_interval_s);
      p.Number("min_interval_s", &pc.min_interval_s);
      p.Integer("hits_to_double", &pc.hits_to_double);
      p.Number("model_max_interval_s", &pc.model_max_interval_s);
      p.Bool("model_straight_moves", &pc.model_straight_moves);
      p.Finish();
    }
    t.Finish();
  }
  (void)root;
}

void ThrowIfAny(const Problems& problems) {
  if (problems.list.empty()) return;
  std::string all;
  for (const std::string& p : problems.list) all += (all.empty() ? "" : "\n") + p;
  throw SetupError(all);
}

void AddValidation(const RigSetup& s, Problems* problems) {
  for (const std::string& p : ValidateRigSetup(s))
    problems->list.push_back(problems->path + ": " + p);
}

/// Out of line: GCC 12 warns falsely (-Warray-bounds) on push_back of a
/// string literal inlined here.
[[gnu::noinline]] void Add(std::vector<std::string>* out, const char* message) {
  out->emplace_back(message);
}

}  // namespace

std::vector<std::string> ValidateRigSetup(const RigSetup& s) {
  std::vector<std::string> out;
  auto positive = [&](double v, const char* key) {
    if (!(v > 0.0)) out.push_back(fmt::format("{} must be > 0 (got {})", key, v));
  };
  positive(s.store.ref_area_ft2, "store_reference.ref_area_ft2");
  positive(s.store.l1_ft, "store_reference.l1_ft");
  positive(s.store.l2_ft, "store_reference.l2_ft");
  positive(s.store.l3_ft, "store_reference.l3_ft");
  positive(s.store.length_ft, "store_reference.length_ft");
  positive(s.store.diameter_ft, "store_reference.diameter_ft");
  positive(s.model.scale, "model.scale");
  positive(s.model.scale_change, "model.scale_change");
  if (s.model.weight_lb < 0.0) Add(&out, "model.weight_lb must be >= 0");
  const double x_m = s.store.x_cg_ft * 12.0 * s.model.scale * s.model.scale_change;
  const double length_m = s.store.length_ft * 12.0 * s.model.scale * s.model.scale_change;
  if (!(s.store.x_cg_ft > 0.0 && s.store.x_cg_ft < s.store.length_ft)) {
    Add(&out, "store_reference.x_cg_ft must lie between the nose and the base");
  }
  if (!(s.model.x_bf_in > 0.0 && s.model.x_bf_in <= length_m)) {
    out.push_back(fmt::format(
        "model.x_bf_in must lie between the nose and the base (0, {:.4f}] in.", length_m));
  }
  const double base_from_knuckle = s.sting.bend_to_balance_face_in - (length_m - s.model.x_bf_in);
  if (base_from_knuckle < 0.0) {
    out.push_back(
        fmt::format("sting.bend_to_balance_face_in: the knuckle would be inside the model (the "
                    "base is {:.4f} in. "
                    "aft of the balance face)",
                    length_m - s.model.x_bf_in));
  }
  if (!(s.sting.knuckle_in >= s.sting.roll_face_in)) {
    Add(&out, "sting.knuckle_in must be >= sting.roll_face_in (the knuckle is on the sting)");
  }
  if (s.sting.pitch_to_yaw_in < 0.0) Add(&out, "sting.pitch_to_yaw_in must be >= 0");
  if (std::abs(s.sting.prebend_pitch_deg) >= 60.0 || std::abs(s.sting.prebend_yaw_deg) >= 60.0) {
    Add(&out, "sting prebend angles must be within +-60 deg");
  }
  for (int i = 0; i < 6; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!(s.limits.negative[k] < s.limits.positive[k])) {
      out.push_back(fmt::format("limits: the {} negative limit must be below the positive one",
                                kAxisNames[k]));
    }
    if (!(s.limits.tolerance[k] > 0.0)) {
      out.push_back(fmt::format("limits.tolerance: the {} tolerance must be > 0", kAxisNames[k]));
    }
  }
  if (s.loop.noroll < 0 || s.loop.noroll > 3) {
    out.push_back(fmt::format("loop.noroll must be 0, 1, 2 or 3 (got {})", s.loop.noroll));
  }
  if (s.loop.max_repositions < 0) Add(&out, "loop.max_repositions must be >= 0");
  if (s.loop.max_step_deg < 0.0 || s.loop.max_step_in < 0.0)
    Add(&out, "loop.max_step_deg and max_step_in must be >= 0");
  positive(s.loop.critical_moment_inlb, "loop.critical_moment_inlb");
  positive(s.loop.ip_step_in, "loop.ip_step_in");
  const PredictionConfig& p = s.loop.prediction;
  bool bands_ok = true;
  for (double b : p.band) bands_ok = bands_ok && b > 0.0;
  if (!bands_ok) out.push_back(fmt::format("loop.prediction.band: every band must be > 0"));
  positive(p.initial_interval_s, "loop.prediction.initial_interval_s");
  if (!(p.max_interval_s >= p.initial_interval_s)) {
    Add(&out, "loop.prediction.max_interval_s must be >= initial_interval_s");
  }
  if (p.hits_to_double < 1) Add(&out, "loop.prediction.hits_to_double must be >= 1");
  if (!(p.model_max_interval_s >= p.initial_interval_s)) {
    Add(&out, "loop.prediction.model_max_interval_s must be >= initial_interval_s");
  }
  positive(s.tunnel.wall_half_width_in, "tunnel.wall_half_width_in");
  positive(s.tunnel.wall_half_height_in, "tunnel.wall_half_height_in");
  (void)x_m;
  return out;
}

RigSetup LoadRigSetup(const std::string& path) {
  if (!std::filesystem::is_regular_file(path))
    throw SetupError(fmt::format("{}: no such file", path));
  const toml::table root = ParseFile(path);
  Problems problems{path, {}};
  RigSetup s;
  TableReader top(&root, "", &problems);
  ReadSetup(root, path, &problems, &s, &top);
  top.Finish({"virtual_tunnel"});
  ThrowIfAny(problems);
  AddValidation(s, &problems);
  ThrowIfAny(problems);
  return s;
}

VirtualTunnelConfig LoadVirtualTunnel(const std::string& path) {
  if (!std::filesystem::is_regular_file(path))
    throw SetupError(fmt::format("{}: no such file", path));
  const toml::table root = ParseFile(path);
  Problems problems{path, {}};
  VirtualTunnelConfig vt;
  TableReader top(&root, "", &problems);
  ReadSetup(root, path, &problems, &vt.setup, &top);
  TableReader v = top.Sub("virtual_tunnel");
  if (!v.present())
    problems.Add(0, "virtual_tunnel", "required table is missing in a virtual-tunnel file");
  v.String("name", &vt.name);
  v.Number("time_scale", &vt.time_scale);
  v.Unsigned64("seed", &vt.seed);
  std::string noise = "keyed";
  v.String("noise", &noise);
  if (noise != "keyed" && noise != "sequential") {
    problems.Add(v.line(), "virtual_tunnel.noise",
                 fmt::format("must be \"keyed\" or \"sequential\" (got \"{}\")", noise));
  }
  vt.sequential_noise = noise == "sequential";
  v.Numbers("true_carriage_offset_in", &vt.true_carriage_offset_in);
  v.Loads("scatter_sigma", &vt.scatter_sigma);
  {
    TableReader c = v.Sub("conditions");
    c.Number("mach", &vt.conditions.mach);
    c.Number("q_psf", &vt.conditions.q_psf);
    c.Number("p_psf", &vt.conditions.p_psf);
    c.Number("T_R", &vt.conditions.T_R);
    vt.conditions.alpha_deg = vt.setup.touch.alpha_deg;
    c.Number("alpha_deg", &vt.conditions.alpha_deg);
    c.Finish();
  }
  {
    TableReader f = v.Sub("field");
    f.String("config", &vt.field_config, v.present());
    f.String("name", &vt.field_name);
    f.Finish();
    if (!vt.field_config.empty()) {
      const std::filesystem::path p(vt.field_config);
      if (p.is_relative()) {
        vt.field_config =
            (std::filesystem::path(path).parent_path() / p).lexically_normal().string();
      }
    }
  }
  {
    TableReader d = v.Sub("drives");
    DriveConfig& dc = vt.drives;
    d.Numbers("velocity", &dc.velocity);
    d.Number("vertical_up_velocity", &dc.vertical_up_velocity);
    d.Number("spinup_s", &dc.spinup_s);
    d.Number("proportional_band", &dc.proportional_band);
    d.Number("threshold", &dc.threshold);
    d.Number("settle_s", &dc.settle_s);
    d.Number("dwell_s", &dc.dwell_s);
    d.Number("set_alpha_s", &dc.set_alpha_s);
    d.Bool("positioning_error", &dc.positioning_error);
    d.Number("readout_error", &dc.readout_error);
    d.Finish();
  }
  {
    TableReader f = v.Sub("faults");
    FaultConfig& fc = vt.faults;
    f.Integer("disconnect_at_request", &fc.disconnect_at_request);
    f.Integer("drop_reply_at_request", &fc.drop_reply_at_request);
    f.Integer("delay_at_request", &fc.delay_at_request);
    f.Number("delay_s", &fc.delay_s);
    f.Integer("malformed_reply_at_request", &fc.malformed_reply_at_request);
    f.Integer("spike_at_read", &fc.spike_at_read);
    f.Loads("spike", &fc.spike);
    f.Integer("estop_at_move", &fc.estop_at_move);
    f.Integer("stall_from_move", &fc.stall_from_move);
    f.Integer("stall_axis", &fc.stall_axis);
    f.Number("stall_offset", &fc.stall_offset);
    f.Bool("dynamic_overload", &fc.dynamic_overload);
    f.Finish();
    if (fc.stall_axis < 0 || fc.stall_axis > 5) {
      problems.Add(f.line(), "virtual_tunnel.faults.stall_axis",
                   "must be 0..5 (x, y, z, pitch, yaw, roll)");
    }
  }
  v.Finish();
  top.Finish();
  if (!(vt.conditions.mach > 0.0) || !(vt.conditions.q_psf > 0.0) || !(vt.conditions.T_R > 0.0)) {
    problems.Add(0, "virtual_tunnel.conditions", "mach, q_psf and T_R must be > 0");
  }
  if (vt.time_scale < 0.0) problems.Add(0, "virtual_tunnel.time_scale", "must be >= 0");
  ThrowIfAny(problems);
  AddValidation(vt.setup, &problems);
  ThrowIfAny(problems);
  return vt;
}

}  // namespace storesep::rig
