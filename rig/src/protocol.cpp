// Rig protocol v1 messages. Specification: docs/rig-protocol.md; keep the two
// in agreement.
#include "storesep/rig/protocol.hpp"

#include <fmt/format.h>

#include <cmath>

namespace storesep::rig::protocol {

namespace {
constexpr std::array<std::pair<ErrorCode, const char*>, 7> kErrorNames = {{
    {ErrorCode::kLimit, "limit"},
    {ErrorCode::kGround, "ground"},
    {ErrorCode::kEstop, "estop"},
    {ErrorCode::kBadRequest, "bad_request"},
    {ErrorCode::kBusy, "busy"},
    {ErrorCode::kInternal, "internal"},
    {ErrorCode::kUnauthorized, "unauthorized"},
}};
constexpr std::array<std::pair<Command, const char*>, 6> kCommandNames = {{
    {Command::kHello, "hello"},
    {Command::kConditions, "conditions"},
    {Command::kSetAlpha, "set_alpha"},
    {Command::kMove, "move"},
    {Command::kRead, "read"},
    {Command::kStop, "stop"},
}};

[[noreturn]] void Bad(const std::string& message) {
  throw RequestError(ErrorCode::kBadRequest, message);
}

/// Object member by name, or null if absent or `obj` is not an object.
const json::Value* Member(const json::Value& obj, std::string_view key) {
  if (!obj.is_object()) return nullptr;
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

double RequireNumber(const json::Value& obj, std::string_view key, std::string_view cmd) {
  const json::Value* v = Member(obj, key);
  if (!v) Bad(fmt::format("\"{}\" needs a number \"{}\"", cmd, key));
  if (!v->is_number()) Bad(fmt::format("\"{}\": \"{}\" must be a number", cmd, key));
  return v->get<double>();  // finite: Parse refuses overflow, JSON has no NaN
}

json::Value CoordinatesObject(const RigCoordinates& c) {
  json::Value o = json::Value::object();
  const auto a = c.ToArray();
  for (std::size_t i = 0; i < a.size(); ++i) o[std::string(kAxisKeys[i])] = a[i];
  return o;
}

// Client-side decoding helpers: a missing or mistyped member is a ProtocolError.
double ReplyNumber(const json::Value& obj, std::string_view key, std::string_view what) {
  const json::Value* v = Member(obj, key);
  if (!v || !v->is_number()) {
    throw ProtocolError(fmt::format("{} reply lacks the number \"{}\"", what, key));
  }
  return v->get<double>();
}

bool ReplyBool(const json::Value& obj, std::string_view key, std::string_view what, bool required) {
  const json::Value* v = Member(obj, key);
  if (!v) {
    if (required) throw ProtocolError(fmt::format("{} reply lacks the boolean \"{}\"", what, key));
    return false;
  }
  if (!v->is_boolean())
    throw ProtocolError(fmt::format("{} reply: \"{}\" must be a boolean", what, key));
  return v->get<bool>();
}

const json::Value& ReplyObject(const json::Value& obj, std::string_view key,
                               std::string_view what) {
  const json::Value* v = Member(obj, key);
  if (!v || !v->is_object()) {
    throw ProtocolError(fmt::format("{} reply lacks the object \"{}\"", what, key));
  }
  return *v;
}

/// A string member, or nullopt if absent or not a string.
std::optional<std::string> StringMember(const json::Value& obj, std::string_view key) {
  const json::Value* v = Member(obj, key);
  if (!v || !v->is_string()) return std::nullopt;
  return v->get<std::string>();
}

}  // namespace

const char* ErrorCodeName(ErrorCode code) {
  for (const auto& [c, n] : kErrorNames) {
    if (c == code) return n;
  }
  return "internal";
}

std::optional<ErrorCode> ErrorCodeFromName(std::string_view name) {
  for (const auto& [c, n] : kErrorNames) {
    if (name == n) return c;
  }
  return std::nullopt;
}

const char* CommandName(Command c) {
  for (const auto& [k, n] : kCommandNames) {
    if (k == c) return n;
  }
  return "?";
}

std::optional<Axis> AxisFromName(std::string_view name) {
  for (std::size_t i = 0; i < kAxisNames.size(); ++i) {
    if (name == kAxisNames[i]) return static_cast<Axis>(i);
  }
  return std::nullopt;
}

Request ParseRequest(std::string_view line) {
  if (line.size() > kMaxLineBytes) {
    Bad(fmt::format("line longer than {} bytes", kMaxLineBytes));
  }
  json::Value v;
  try {
    v = json::Parse(line);
  } catch (const json::ParseError& e) {
    Bad(fmt::format("not JSON: {}", e.what()));
  }
  if (!v.is_object()) Bad("a request must be a JSON object");
  const std::optional<std::string> name = StringMember(v, "cmd");
  if (!name) Bad("a request needs a string \"cmd\"");
  Request r;
  bool known = false;
  for (const auto& [k, n] : kCommandNames) {
    if (*name == n) {
      r.cmd = k;
      known = true;
    }
  }
  if (!known) {
    Bad(fmt::format(
        "unknown cmd \"{}\" (protocol v1 knows hello, conditions, set_alpha, move, read, stop)",
        name->size() > 64 ? name->substr(0, 64) + "..." : *name));
  }
  switch (r.cmd) {
    case Command::kHello: {
      const double p = RequireNumber(v, "protocol", "hello");
      if (p != std::floor(p)) Bad("\"hello\": \"protocol\" must be an integer");
      r.protocol = static_cast<int>(std::clamp(p, -1e9, 1e9));
      if (Member(v, "token")) {
        r.token = StringMember(v, "token");
        if (!r.token) Bad("\"hello\": \"token\" must be a string");
      }
      break;
    }
    case Command::kSetAlpha:
      r.alpha_deg = RequireNumber(v, "alpha_deg", "set_alpha");
      break;
    case Command::kMove: {
      std::array<double, 6> a{};
      for (std::size_t i = 0; i < a.size(); ++i) a[i] = RequireNumber(v, kAxisKeys[i], "move");
      r.target = RigCoordinates::FromArray(a);
      if (Member(v, "path")) {
        const std::optional<std::string> path = StringMember(v, "path");
        if (path != "straight" && path != "independent")
          Bad("\"move\": \"path\" must be \"straight\" or \"independent\"");
        r.straight = path == "straight";
      }
      break;
    }
    case Command::kConditions:
    case Command::kRead:
    case Command::kStop:
      break;
  }
  return r;
}

std::string EncodeError(ErrorCode code, const std::string& message, std::optional<Axis> axis) {
  json::Value o = {{"ok", false}, {"error", ErrorCodeName(code)}, {"message", message}};
  if (axis) o["axis"] = kAxisNames[static_cast<std::size_t>(*axis)];
  return json::Serialize(o);
}

std::string EncodeOk() { return R"({"ok":true})"; }

std::string EncodeHello(const std::string& rig_name, bool straight_moves) {
  json::Value o = {{"ok", true}, {"protocol", kVersion}, {"rig", rig_name}};
  if (straight_moves) o["straight_moves"] = true;
  return json::Serialize(o);
}

std::string EncodeConditions(const Conditions& c) {
  return json::Serialize({{"ok", true},
                          {"mach", c.mach},
                          {"q_psf", c.q_psf},
                          {"p_psf", c.p_psf},
                          {"T_R", c.T_R},
                          {"alpha_deg", c.alpha_deg}});
}

std::string EncodeMoved(double elapsed_s) {
  return json::Serialize({{"ok", true}, {"elapsed_s", elapsed_s}});
}

std::string EncodeReading(const Reading& r) {
  json::Value b = json::Value::object();
  const auto loads = r.balance.ToArray();
  for (std::size_t i = 0; i < loads.size(); ++i) b[std::string(kLoadKeys[i])] = loads[i];
  const json::Value limit =
      r.flags.limit ? json::Value(kAxisNames[static_cast<std::size_t>(*r.flags.limit)]) : nullptr;
  return json::Serialize({{"ok", true},
                          {"position", CoordinatesObject(r.position)},
                          {"balance", b},
                          {"flags",
                           {{"ground", r.flags.ground},
                            {"estop", r.flags.estop},
                            {"limit", limit},
                            {"touch", r.flags.touch},
                            {"balance_dynamic", r.flags.balance_dynamic}}},
                          {"elapsed_s", r.elapsed_s}});
}

std::string EncodeRequest(const Request& r) {
  json::Value o = {{"cmd", CommandName(r.cmd)}};
  switch (r.cmd) {
    case Command::kHello:
      o["protocol"] = r.protocol;
      if (r.token) o["token"] = *r.token;
      break;
    case Command::kSetAlpha:
      o["alpha_deg"] = r.alpha_deg;
      break;
    case Command::kMove: {
      const auto a = r.target.ToArray();
      for (std::size_t i = 0; i < a.size(); ++i) o[std::string(kAxisKeys[i])] = a[i];
      if (r.straight) o["path"] = "straight";
      break;
    }
    default:
      break;
  }
  return json::Serialize(o);
}

json::Value ParseReply(std::string_view line) {
  json::Value v;
  try {
    v = json::Parse(line);
  } catch (const json::ParseError& e) {
    throw ProtocolError(fmt::format("malformed reply from the rig (not JSON: {}): '{}'", e.what(),
                                    line.substr(0, 120)));
  }
  if (!v.is_object()) throw ProtocolError("malformed reply from the rig: not a JSON object");
  const json::Value* ok = Member(v, "ok");
  if (!ok || !ok->is_boolean())
    throw ProtocolError("malformed reply from the rig: no boolean \"ok\"");
  if (!ok->get<bool>()) {
    const std::string code_name = StringMember(v, "error").value_or("internal");
    const std::string message = StringMember(v, "message").value_or("(no message)");
    const ErrorCode code = ErrorCodeFromName(code_name).value_or(ErrorCode::kInternal);
    const std::optional<std::string> axis_name = StringMember(v, "axis");
    const std::optional<Axis> axis = axis_name ? AxisFromName(*axis_name) : std::nullopt;
    throw RigError(code, fmt::format("{}: {}", code_name, message), axis);
  }
  return v;
}

std::string DecodeHello(std::string_view line, bool* straight_moves) {
  const json::Value v = ParseReply(line);
  const double p = ReplyNumber(v, "protocol", "hello");
  if (p != kVersion) {
    throw ProtocolError(fmt::format("the rig speaks protocol {}, this client {}", p, kVersion));
  }
  if (straight_moves) {
    const json::Value* s = Member(v, "straight_moves");
    *straight_moves = s && s->is_boolean() && s->get<bool>();
  }
  return StringMember(v, "rig").value_or("rig");
}

Conditions DecodeConditions(std::string_view line) {
  const json::Value v = ParseReply(line);
  Conditions c;
  c.mach = ReplyNumber(v, "mach", "conditions");
  c.q_psf = ReplyNumber(v, "q_psf", "conditions");
  c.p_psf = ReplyNumber(v, "p_psf", "conditions");
  c.T_R = ReplyNumber(v, "T_R", "conditions");
  c.alpha_deg = ReplyNumber(v, "alpha_deg", "conditions");
  return c;
}

double DecodeMoved(std::string_view line) {
  const json::Value v = ParseReply(line);
  return ReplyNumber(v, "elapsed_s", "move");
}

Reading DecodeReading(std::string_view line) {
  const json::Value v = ParseReply(line);
  Reading r;
  const json::Value& pos = ReplyObject(v, "position", "read");
  std::array<double, 6> a{};
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = ReplyNumber(pos, kAxisKeys[i], "read position");
  r.position = RigCoordinates::FromArray(a);
  const json::Value& bal = ReplyObject(v, "balance", "read");
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = ReplyNumber(bal, kLoadKeys[i], "read balance");
  r.balance = Loads6::FromArray(a);
  const json::Value& flags = ReplyObject(v, "flags", "read");
  r.flags.ground = ReplyBool(flags, "ground", "read flags", true);
  r.flags.estop = ReplyBool(flags, "estop", "read flags", true);
  const json::Value* limit = Member(flags, "limit");
  if (!limit) throw ProtocolError("read flags lack \"limit\" (null or an axis name)");
  if (const std::optional<std::string> axis = StringMember(flags, "limit")) {
    r.flags.limit = AxisFromName(*axis);
    if (!r.flags.limit)
      throw ProtocolError(fmt::format("read flags: unknown limit axis \"{}\"", *axis));
  } else if (!limit->is_null()) {
    throw ProtocolError("read flags: \"limit\" must be null or an axis name");
  }
  r.flags.touch = ReplyBool(flags, "touch", "read flags", false);
  r.flags.balance_dynamic = ReplyBool(flags, "balance_dynamic", "read flags", false);
  if (const json::Value* e = Member(v, "elapsed_s"); e && e->is_number())
    r.elapsed_s = e->get<double>();
  return r;
}

void DecodeOk(std::string_view line) { ParseReply(line); }

}  // namespace storesep::rig::protocol
