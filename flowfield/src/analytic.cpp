#include "storesep/flowfield/analytic.hpp"

#include <fmt/format.h>
#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <span>
#include <type_traits>
#include <vector>

#include "analytic_internal.hpp"
#include "storesep/core/input_file.hpp"
#include "storesep/core/units.hpp"

namespace storesep::flowfield {

using core::DegToRad;
using core::Mat3;
using core::Vec3;

// ---------------------------------------------------------------------------
// Conditions.

Mat3 FlowConditions::R_PF() const {
  return core::Tme(DegToRad(aircraft_alpha_deg + incidence_pitch_deg), DegToRad(incidence_yaw_deg),
                   0.0, core::Sequence::kPitchYawRoll);
}

void FlowConditions::StaticAngles(const Mat3& R_BP, double* alpha_rad, double* beta_rad) const {
  // v_air_B = R_BF (U, 0, 0) with R_BF = R_BP R_PF (App. C, no store motion).
  const Vec3 nu = R_BP * R_PF() * Vec3::UnitX();
  *alpha_rad = std::atan2(nu.z(), nu.x());
  *beta_rad = std::asin(std::clamp(nu.y(), -1.0, 1.0));
}

// ---------------------------------------------------------------------------
// Free stream.

FinnedStoreFreeStream::FinnedStoreFreeStream(const FinnedStoreParams& params)
    : p_(params), kappa_(std::sin(DegToRad(params.crossflow_smoothing_deg))) {}

FreeStreamSample FinnedStoreFreeStream::Evaluate(double alpha_rad, double beta_rad,
                                                 double mach) const {
  const double cb = std::cos(beta_rad);
  const double nx = std::cos(alpha_rad) * cb, ny = std::sin(beta_rad),
               nz = std::sin(alpha_rad) * cb;
  const double s2 = ny * ny + nz * nz;  // sin^2 alpha_t
  const double k2 = kappa_ * kappa_;
  const double nu_c = std::sqrt(s2 + k2) - kappa_;  // smooth |sin alpha_t|
  const double dM = mach - p_.mach_ref;
  const double cna = p_.normal_alpha_per_rad + p_.normal_alpha_per_mach * dM;
  const double cma = p_.pitch_alpha_per_rad + p_.pitch_alpha_per_mach * dM;
  const double fN = cna * nx + p_.crossflow_normal * nu_c;
  const double fm = cma * nx + p_.crossflow_pitch * nu_c;
  FreeStreamSample out;
  core::Coefficients& c = out.coefficients;
  c.CN = fN * nz;
  c.CY = -fN * ny;
  c.Cm = fm * nz;
  c.Cn = -fm * ny;
  c.CA = p_.axial0 + p_.axial0_per_mach * dM + p_.axial_alpha2 * s2;
  c.Cl = p_.induced_roll * 4.0 * ny * nz * (nz * nz - ny * ny) / (s2 + k2);
  return out;
}

std::string FinnedStoreFreeStream::Describe() const {
  return fmt::format(
      "closed-form finned store: CN_alpha {:g}, Cm_alpha {:g} per rad, crossflow CDc {:g}, Cmc "
      "{:g}, "
      "CA0 {:g} at Mach {:g} (synthetic)",
      p_.normal_alpha_per_rad, p_.pitch_alpha_per_rad, p_.crossflow_normal, p_.crossflow_pitch,
      p_.axial0, p_.mach_ref);
}

// ---------------------------------------------------------------------------
// Fields.

core::Coefficients AnalyticField::Interference(const Vec3& p_cg_P_ft, const Mat3& R_BP) const {
  const FieldIncrements inc = Increments(p_cg_P_ft);
  const Vec3 w_B = R_BP * Vec3(0.0, inc.dbeta_P_rad, inc.dalpha_P_rad);
  const Vec3 m_B = R_BP * inc.dmoment_P;
  core::Coefficients c;
  c.CN = slopes_.normal_alpha_per_rad * w_B.z();
  c.Cm = slopes_.pitch_alpha_per_rad * w_B.z() + m_B.y();
  c.CY = slopes_.side_beta_per_rad * w_B.y();
  c.Cn = slopes_.yaw_beta_per_rad * w_B.y() + m_B.z();
  c.Cl = m_B.x();
  c.CA = inc.daxial;
  return c;
}

InterferenceSample AnalyticField::Evaluate(const StorePose& pose, double) const {
  return {Interference(pose.p_cg_P_ft, pose.R_BP), false};
}

using internal::Decay;
using internal::NearDecay;

WingPylonField::WingPylonField(std::string name, const WingPylonParams& params)
    : AnalyticField(std::move(name), params.slopes), p_(params) {}

FieldIncrements WingPylonField::Increments(const Vec3& p) const {
  const double x = p.x(), y = p.y(), z = p.z();
  const double yl = y / p_.spanwise_length_ft;
  const double Y = 1.0 / (1.0 + yl * yl);
  const double tx = std::tanh(x / p_.chordwise_length_ft);
  FieldIncrements f;
  f.dalpha_P_rad = DegToRad(p_.upwash_carriage_deg) *
                   Decay(z, p_.wing_height_ft, p_.upwash_decay_ft) *
                   (1.0 + p_.upwash_chordwise * tx) * Y;
  f.dbeta_P_rad = DegToRad(p_.sidewash_carriage_deg + p_.sidewash_gradient_deg * yl) *
                  Decay(z, p_.wing_height_ft, p_.sidewash_decay_ft) *
                  (1.0 + p_.sidewash_chordwise * tx) * Y;
  f.dmoment_P = Vec3(
      p_.droll_carriage * NearDecay(z, p_.droll_decay_ft) * Y,
      p_.dpitch_carriage * NearDecay(z, p_.dpitch_decay_ft) * (1.0 + p_.dpitch_chordwise * tx) * Y,
      p_.dyaw_carriage * NearDecay(z, p_.dyaw_decay_ft) * Y);
  f.daxial = p_.daxial_carriage * NearDecay(z, p_.daxial_decay_ft);
  return f;
}

std::string WingPylonField::Describe() const {
  return fmt::format(
      "analytic wing/pylon field '{}': upwash {:g} deg, sidewash {:g} deg at carriage (decay {:g}, "
      "{:g} ft), dCm {:g} (decay {:g} ft) (synthetic)",
      name(), p_.upwash_carriage_deg, p_.sidewash_carriage_deg, p_.upwash_decay_ft,
      p_.sidewash_decay_ft, p_.dpitch_carriage, p_.dpitch_decay_ft);
}

FuselageTangentField::FuselageTangentField(std::string name, const FuselageTangentParams& params)
    : AnalyticField(std::move(name), params.slopes),
      p_(params),
      sin_crossflow_(std::sin(DegToRad(params.crossflow_deg))),
      cot_mu_(1.0 / std::tan(DegToRad(params.shock_angle_deg))) {}

FieldIncrements FuselageTangentField::Increments(const Vec3& p) const {
  const double x = p.x(), y = p.y(), z = p.z();
  const double R = p_.fuselage_radius_ft;
  double ry = y - p_.fuselage_axis_y_ft, rz = z - p_.fuselage_axis_z_ft;
  double r2 = ry * ry + rz * rz;
  if (r2 < R * R) {
    // Inside the fuselage the field means nothing: hold |r| at R.
    const double scale = r2 > 0.0 ? R / std::sqrt(r2) : 0.0;
    ry = r2 > 0.0 ? ry * scale : 0.0;
    rz = r2 > 0.0 ? rz * scale : R;
    r2 = R * R;
  }
  // 2-D doublet of the crossflow e = (0, -1): v = V R^2 [e / r^2 - 2 (e.r) r / r^4].
  const double e_dot_r = -rz;
  const double k = sin_crossflow_ * R * R;
  const double vy = k * (0.0 / r2 - 2.0 * e_dot_r * ry / (r2 * r2));
  const double vz = k * (-1.0 / r2 - 2.0 * e_dot_r * rz / (r2 * r2));
  const double X = 1.0 + p_.chordwise * std::tanh(x / p_.chordwise_length_ft);
  const double zs = z / p_.shock_decay_ft;
  const double S = 0.5 * (1.0 - std::tanh((x - p_.shock_x_ft + z * cot_mu_) / p_.shock_width_ft)) /
                   (1.0 + zs * zs);
  const double T = std::tanh(y / p_.lateral_length_ft);
  FieldIncrements f;
  f.dalpha_P_rad = -vz * X + DegToRad(p_.shock_dalpha_deg) * S;
  f.dbeta_P_rad = -vy * X;
  f.dmoment_P = Vec3(p_.droll_carriage * NearDecay(z, p_.droll_decay_ft) * T,
                     p_.dpitch_carriage * NearDecay(z, p_.dpitch_decay_ft) + p_.shock_dpitch * S,
                     p_.dyaw_carriage * NearDecay(z, p_.dyaw_decay_ft) * T);
  f.daxial = p_.daxial_carriage * NearDecay(z, p_.daxial_decay_ft);
  return f;
}

std::string FuselageTangentField::Describe() const {
  return fmt::format(
      "analytic fuselage-tangent field '{}': fuselage R {:g} ft at z {:g} ft, crossflow {:g} deg, "
      "shock at x {:g} ft inclined {:g} deg (width {:g} ft) (synthetic)",
      name(), p_.fuselage_radius_ft, p_.fuselage_axis_z_ft, p_.crossflow_deg, p_.shock_x_ft,
      p_.shock_angle_deg, p_.shock_width_ft);
}

// ---------------------------------------------------------------------------
// TOML.

FieldConfigError::FieldConfigError(std::string path, std::string key, int line,
                                   const std::string& detail)
    : std::runtime_error(
          line > 0 ? fmt::format("flow-field config '{}', line {}, key '{}': {}", path, line, key,
                                 detail)
                   : fmt::format("flow-field config '{}', key '{}': {}", path, key, detail)),
      path_(std::move(path)),
      key_(std::move(key)),
      line_(line) {}

namespace {

enum class Check { kAny, kPositive };

struct NumberKey {
  const char* name;
  double* target;
  Check check = Check::kAny;
};

int LineOf(const toml::node& node) { return static_cast<int>(node.source().begin.line); }

std::string Dotted(std::string_view prefix, std::string_view key) {
  return prefix.empty() ? std::string(key) : fmt::format("{}.{}", prefix, key);
}

const char* TypeName(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date or time";
  }
}

/// Reads every key of `table`: numbers into `numbers`, strings into `strings`;
/// anything else is an error naming the key.
void ReadTable(const toml::table& table, std::string_view prefix,
               std::span<const NumberKey> numbers,
               std::span<const std::pair<const char*, std::string*>> strings,
               const std::string& path) {
  for (auto&& [key, node] : table) {
    const std::string_view name = key.str();
    const std::string dotted = Dotted(prefix, name);
    const int line = LineOf(node);
    const auto number = std::find_if(numbers.begin(), numbers.end(),
                                     [&](const NumberKey& k) { return name == k.name; });
    if (number != numbers.end()) {
      double value = 0.0;
      if (const auto* f = node.as_floating_point()) {
        value = f->get();
      } else if (const auto* i = node.as_integer()) {
        value = static_cast<double>(i->get());
      } else {
        throw FieldConfigError(path, dotted, line,
                               fmt::format("expected a number, got {}", TypeName(node)));
      }
      if (!std::isfinite(value)) throw FieldConfigError(path, dotted, line, "must be finite");
      if (number->check == Check::kPositive && !(value > 0.0)) {
        throw FieldConfigError(path, dotted, line, fmt::format("must be > 0 (got {:g})", value));
      }
      *number->target = value;
      continue;
    }
    const auto string = std::find_if(strings.begin(), strings.end(),
                                     [&](const auto& k) { return name == k.first; });
    if (string != strings.end()) {
      const auto* s = node.as_string();
      if (s == nullptr) {
        throw FieldConfigError(path, dotted, line,
                               fmt::format("expected a string, got {}", TypeName(node)));
      }
      *string->second = s->get();
      continue;
    }
    std::vector<std::string> known;
    for (const NumberKey& k : numbers) known.emplace_back(k.name);
    for (const auto& k : strings) known.emplace_back(k.first);
    throw FieldConfigError(path, dotted, line,
                           fmt::format("unknown key (known here: {})", fmt::join(known, ", ")));
  }
}

std::vector<NumberKey> SlopeKeys(FieldSlopes* s) {
  return {{"normal_alpha_per_rad", &s->normal_alpha_per_rad},
          {"pitch_alpha_per_rad", &s->pitch_alpha_per_rad},
          {"side_beta_per_rad", &s->side_beta_per_rad},
          {"yaw_beta_per_rad", &s->yaw_beta_per_rad}};
}

std::vector<NumberKey> WingPylonKeys(WingPylonParams* p) {
  std::vector<NumberKey> keys = {
      {"upwash_carriage_deg", &p->upwash_carriage_deg},
      {"sidewash_carriage_deg", &p->sidewash_carriage_deg},
      {"sidewash_gradient_deg", &p->sidewash_gradient_deg},
      {"wing_height_ft", &p->wing_height_ft, Check::kPositive},
      {"upwash_decay_ft", &p->upwash_decay_ft, Check::kPositive},
      {"sidewash_decay_ft", &p->sidewash_decay_ft, Check::kPositive},
      {"chordwise_length_ft", &p->chordwise_length_ft, Check::kPositive},
      {"upwash_chordwise", &p->upwash_chordwise},
      {"sidewash_chordwise", &p->sidewash_chordwise},
      {"spanwise_length_ft", &p->spanwise_length_ft, Check::kPositive},
      {"dpitch_carriage", &p->dpitch_carriage},
      {"dpitch_decay_ft", &p->dpitch_decay_ft, Check::kPositive},
      {"dpitch_chordwise", &p->dpitch_chordwise},
      {"dyaw_carriage", &p->dyaw_carriage},
      {"dyaw_decay_ft", &p->dyaw_decay_ft, Check::kPositive},
      {"droll_carriage", &p->droll_carriage},
      {"droll_decay_ft", &p->droll_decay_ft, Check::kPositive},
      {"daxial_carriage", &p->daxial_carriage},
      {"daxial_decay_ft", &p->daxial_decay_ft, Check::kPositive},
  };
  return keys;
}

std::vector<NumberKey> FuselageKeys(FuselageTangentParams* p) {
  std::vector<NumberKey> keys = {
      {"fuselage_radius_ft", &p->fuselage_radius_ft, Check::kPositive},
      {"fuselage_axis_y_ft", &p->fuselage_axis_y_ft},
      {"fuselage_axis_z_ft", &p->fuselage_axis_z_ft},
      {"crossflow_deg", &p->crossflow_deg},
      {"chordwise_length_ft", &p->chordwise_length_ft, Check::kPositive},
      {"chordwise", &p->chordwise},
      {"lateral_length_ft", &p->lateral_length_ft, Check::kPositive},
      {"dpitch_carriage", &p->dpitch_carriage},
      {"dpitch_decay_ft", &p->dpitch_decay_ft, Check::kPositive},
      {"dyaw_carriage", &p->dyaw_carriage},
      {"dyaw_decay_ft", &p->dyaw_decay_ft, Check::kPositive},
      {"droll_carriage", &p->droll_carriage},
      {"droll_decay_ft", &p->droll_decay_ft, Check::kPositive},
      {"daxial_carriage", &p->daxial_carriage},
      {"daxial_decay_ft", &p->daxial_decay_ft, Check::kPositive},
      {"shock_x_ft", &p->shock_x_ft},
      {"shock_angle_deg", &p->shock_angle_deg, Check::kPositive},
      {"shock_width_ft", &p->shock_width_ft, Check::kPositive},
      {"shock_decay_ft", &p->shock_decay_ft, Check::kPositive},
      {"shock_dalpha_deg", &p->shock_dalpha_deg},
      {"shock_dpitch", &p->shock_dpitch},
  };
  return keys;
}

std::vector<NumberKey> VortexKeys(VortexParams* p) {
  std::vector<NumberKey> keys = {
      {"circulation_ft", &p->circulation_ft},
      {"vortex_y_ft", &p->vortex_y_ft},
      {"vortex_z_ft", &p->vortex_z_ft},
      {"core_radius_ft", &p->core_radius_ft, Check::kPositive},
      {"droll_vortex", &p->droll_vortex},
      {"dpitch_vortex", &p->dpitch_vortex},
      {"dyaw_vortex", &p->dyaw_vortex},
  };
  return keys;
}

std::vector<NumberKey> CruciformRollKeys(CruciformRollParams* p) {
  std::vector<NumberKey> keys = {
      {"upwash_carriage_deg", &p->upwash_carriage_deg},
      {"sidewash_carriage_deg", &p->sidewash_carriage_deg},
      {"sidewash_gradient_deg", &p->sidewash_gradient_deg},
      {"wing_height_ft", &p->wing_height_ft, Check::kPositive},
      {"upwash_decay_ft", &p->upwash_decay_ft, Check::kPositive},
      {"sidewash_decay_ft", &p->sidewash_decay_ft, Check::kPositive},
      {"spanwise_length_ft", &p->spanwise_length_ft, Check::kPositive},
      {"dpitch_carriage", &p->dpitch_carriage},
      {"dyaw_carriage", &p->dyaw_carriage},
      {"droll_carriage", &p->droll_carriage},
      {"moment_decay_ft", &p->moment_decay_ft, Check::kPositive},
      {"fin_span_ft", &p->fin_span_ft, Check::kPositive},
      {"roll_divergence", &p->roll_divergence},
      {"roll_divergence_decay_ft", &p->roll_divergence_decay_ft, Check::kPositive},
      {"roll_gradient", &p->roll_gradient},
      {"normal_roll4", &p->normal_roll4},
      {"pitch_roll4", &p->pitch_roll4},
      {"side_roll4", &p->side_roll4},
      {"yaw_roll4", &p->yaw_roll4},
  };
  return keys;
}

std::vector<NumberKey> ShockLineKeys(ShockLineParams* p) {
  std::vector<NumberKey> keys = {
      {"upwash_carriage_deg", &p->upwash_carriage_deg},
      {"wing_height_ft", &p->wing_height_ft, Check::kPositive},
      {"upwash_decay_ft", &p->upwash_decay_ft, Check::kPositive},
      {"dpitch_carriage", &p->dpitch_carriage},
      {"dpitch_decay_ft", &p->dpitch_decay_ft, Check::kPositive},
      {"shock_x_ft", &p->shock_x_ft},
      {"shock_z_ft", &p->shock_z_ft},
      {"shock_angle_deg", &p->shock_angle_deg, Check::kPositive},
      {"shock_width_ft", &p->shock_width_ft, Check::kPositive},
      {"shock_span_ft", &p->shock_span_ft, Check::kPositive},
      {"shock_dalpha_deg", &p->shock_dalpha_deg},
      {"shock_dpitch", &p->shock_dpitch},
      {"shock_daxial", &p->shock_daxial},
  };
  return keys;
}

std::vector<NumberKey> WakeDeficitKeys(WakeDeficitParams* p) {
  std::vector<NumberKey> keys = {
      {"upwash_carriage_deg", &p->upwash_carriage_deg},
      {"wing_height_ft", &p->wing_height_ft, Check::kPositive},
      {"upwash_decay_ft", &p->upwash_decay_ft, Check::kPositive},
      {"upwash_reversal_ft", &p->upwash_reversal_ft, Check::kPositive},
      {"dpitch_carriage", &p->dpitch_carriage},
      {"dpitch_decay_ft", &p->dpitch_decay_ft, Check::kPositive},
      {"wake_y_ft", &p->wake_y_ft},
      {"wake_z_ft", &p->wake_z_ft},
      {"wake_radius_ft", &p->wake_radius_ft, Check::kPositive},
      {"wake_deficit", &p->wake_deficit},
      {"wake_sidewash_deg", &p->wake_sidewash_deg},
      {"wake_axial", &p->wake_axial},
  };
  return keys;
}

/// The shapes a [fields.NAME] table may name, with their keys.
constexpr const char* kShapes =
    "wing_pylon, fuselage_tangent, vortex, cruciform_roll, shock_line, wake_deficit";

/// Reads one field table of shape `Params` with the keys `keys_of` lists.
template <typename Params, typename KeysOf>
FieldParams ReadField(const toml::table& table, const std::string& prefix,
                      const FieldSlopes& slopes, KeysOf keys_of, const std::string& path) {
  Params p;
  p.slopes = slopes;
  std::string shape_again;  // read again by ReadTable, which then knows the key
  const std::pair<const char*, std::string*> shape_key[] = {{"shape", &shape_again}};
  std::vector<NumberKey> keys = keys_of(&p);
  for (const NumberKey& k : SlopeKeys(&p.slopes)) keys.push_back(k);  // every shape has them
  ReadTable(table, prefix, keys, shape_key, path);
  return p;
}

}  // namespace

AnalyticFieldConfig LoadAnalyticFieldConfig(const std::string& path) {
  if (const auto problem = core::InputFileProblem(path, core::kMaxTextInputBytes))
    throw FieldConfigError(path, "", 0, *problem);
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    throw FieldConfigError(path, "", static_cast<int>(e.source().begin.line),
                           std::string(e.description()));
  }
  AnalyticFieldConfig cfg;
  cfg.path = path;
  const toml::table* fields_table = nullptr;
  for (auto&& [key, node] : root) {
    const std::string name(key.str());
    const toml::table* table = node.as_table();
    if (name != "conditions" && name != "free_stream" && name != "fields") {
      throw FieldConfigError(path, name, LineOf(node),
                             "unknown key (known: conditions, free_stream, fields)");
    }
    if (table == nullptr) {
      throw FieldConfigError(path, name, LineOf(node),
                             fmt::format("expected a table, got {}", TypeName(node)));
    }
    if (name == "conditions") {
      FlowConditions& c = cfg.conditions;
      const NumberKey numbers[] = {{"mach", &c.mach, Check::kPositive},
                                   {"aircraft_alpha_deg", &c.aircraft_alpha_deg},
                                   {"incidence_pitch_deg", &c.incidence_pitch_deg},
                                   {"incidence_yaw_deg", &c.incidence_yaw_deg},
                                   {"q_psf", &c.q_psf, Check::kPositive}};
      const std::pair<const char*, std::string*> strings[] = {
          {"aircraft_configuration", &c.aircraft_configuration}};
      ReadTable(*table, name, numbers, strings, path);
    } else if (name == "free_stream") {
      FinnedStoreParams& p = cfg.free_stream;
      const NumberKey numbers[] = {
          {"normal_alpha_per_rad", &p.normal_alpha_per_rad},
          {"pitch_alpha_per_rad", &p.pitch_alpha_per_rad},
          {"crossflow_normal", &p.crossflow_normal},
          {"crossflow_pitch", &p.crossflow_pitch},
          {"axial0", &p.axial0},
          {"axial_alpha2", &p.axial_alpha2},
          {"induced_roll", &p.induced_roll},
          {"crossflow_smoothing_deg", &p.crossflow_smoothing_deg, Check::kPositive},
          {"mach_ref", &p.mach_ref, Check::kPositive},
          {"normal_alpha_per_mach", &p.normal_alpha_per_mach},
          {"pitch_alpha_per_mach", &p.pitch_alpha_per_mach},
          {"axial0_per_mach", &p.axial0_per_mach},
      };
      ReadTable(*table, name, numbers, {}, path);
    } else {
      fields_table = table;
    }
  }
  // The fields' default Eqs. 4-5 slopes: the free-stream model's linear
  // slopes at the conditions' Mach.
  const FinnedStoreParams& fs = cfg.free_stream;
  const double dM = cfg.conditions.mach - fs.mach_ref;
  FieldSlopes slopes;
  slopes.normal_alpha_per_rad = fs.normal_alpha_per_rad + fs.normal_alpha_per_mach * dM;
  slopes.pitch_alpha_per_rad = fs.pitch_alpha_per_rad + fs.pitch_alpha_per_mach * dM;
  slopes.side_beta_per_rad = -slopes.normal_alpha_per_rad;
  slopes.yaw_beta_per_rad = -slopes.pitch_alpha_per_rad;
  if (fields_table != nullptr) {
    for (auto&& [key, node] : *fields_table) {
      const std::string name(key.str());
      const std::string prefix = fmt::format("fields.{}", name);
      const toml::table* table = node.as_table();
      if (table == nullptr) {
        throw FieldConfigError(path, prefix, LineOf(node),
                               fmt::format("expected a table, got {}", TypeName(node)));
      }
      const toml::node* shape_node = table->get("shape");
      if (shape_node == nullptr || !shape_node->is_string()) {
        throw FieldConfigError(path, prefix + ".shape", LineOf(node),
                               fmt::format("missing or not a string: expected one of {}", kShapes));
      }
      const std::string shape = shape_node->as_string()->get();
      const toml::table& t = *table;
      if (shape == "wing_pylon") {
        cfg.fields.emplace(name,
                           ReadField<WingPylonParams>(t, prefix, slopes, WingPylonKeys, path));
      } else if (shape == "fuselage_tangent") {
        cfg.fields.emplace(name,
                           ReadField<FuselageTangentParams>(t, prefix, slopes, FuselageKeys, path));
      } else if (shape == "vortex") {
        cfg.fields.emplace(name, ReadField<VortexParams>(t, prefix, slopes, VortexKeys, path));
      } else if (shape == "cruciform_roll") {
        cfg.fields.emplace(
            name, ReadField<CruciformRollParams>(t, prefix, slopes, CruciformRollKeys, path));
      } else if (shape == "shock_line") {
        cfg.fields.emplace(name,
                           ReadField<ShockLineParams>(t, prefix, slopes, ShockLineKeys, path));
      } else if (shape == "wake_deficit") {
        cfg.fields.emplace(name,
                           ReadField<WakeDeficitParams>(t, prefix, slopes, WakeDeficitKeys, path));
      } else {
        throw FieldConfigError(path, prefix + ".shape", LineOf(*shape_node),
                               fmt::format("unknown shape '{}' (known: {})", shape, kShapes));
      }
    }
  }
  return cfg;
}

std::unique_ptr<AnalyticField> MakeAnalyticField(const AnalyticFieldConfig& config,
                                                 const std::string& name) {
  const auto it = config.fields.find(name);
  if (it == config.fields.end()) {
    std::vector<std::string> names;
    for (const auto& [n, p] : config.fields) names.push_back(n);
    throw FieldConfigError(config.path, fmt::format("fields.{}", name), 0,
                           fmt::format("no such field (the file has: {})",
                                       names.empty() ? std::string("none")
                                                     : fmt::format("{}", fmt::join(names, ", "))));
  }
  return std::visit(
      [&](const auto& p) -> std::unique_ptr<AnalyticField> {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, WingPylonParams>)
          return std::make_unique<WingPylonField>(name, p);
        if constexpr (std::is_same_v<P, FuselageTangentParams>) {
          return std::make_unique<FuselageTangentField>(name, p);
        }
        if constexpr (std::is_same_v<P, VortexParams>)
          return std::make_unique<VortexField>(name, p);
        if constexpr (std::is_same_v<P, CruciformRollParams>) {
          return std::make_unique<CruciformRollField>(name, p);
        }
        if constexpr (std::is_same_v<P, ShockLineParams>)
          return std::make_unique<ShockLineField>(name, p);
        if constexpr (std::is_same_v<P, WakeDeficitParams>) {
          return std::make_unique<WakeDeficitField>(name, p);
        }
      },
      it->second);
}

}  // namespace storesep::flowfield
