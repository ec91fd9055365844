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

double RequireNumber(const json::Value& obj, std::string_view key, std::string_view cmd) {
  const json::Value* v = obj.Find(key);
  if (!v) Bad(fmt::format("\"{}\" needs a number \"{}\"", cmd, key));
  if (!v->is_number()) Bad(fmt::format("\"{}\": \"{}\" must be a number", cmd, key));
  const double d = v->as_number();
  if (!std::isfinite(d)) Bad(fmt::format("\"{}\": \"{}\" must be finite", cmd, key));
  return d;
}

json::Value Object() { return json::Value::MakeObject(); }

json::Value CoordinatesObject(const RigCoordinates& c) {
  json::Value o = Object();
  const auto a = c.ToArray();
  for (std::size_t i = 0; i < a.size(); ++i) o.Set(std::string(kAxisKeys[i]), a[i]);
  return o;
}

// Client-side decoding helpers: a missing or mistyped member is a ProtocolError.
double ReplyNumber(const json::Value& obj, std::string_view key, std::string_view what) {
  const json::Value* v = obj.Find(key);
  if (!v || !v->is_number()) {
    throw ProtocolError(fmt::format("{} reply lacks the number \"{}\"", what, key));
  }
  return v->as_number();
}

bool ReplyBool(const json::Value& obj, std::string_view key, std::string_view what, bool required) {
  const json::Value* v = obj.Find(key);
  if (!v) {
    if (required) throw ProtocolError(fmt::format("{} reply lacks the boolean \"{}\"", what, key));
    return false;
  }
  if (!v->is_bool())
    throw ProtocolError(fmt::format("{} reply: \"{}\" must be a boolean", what, key));
  return v->as_bool();
}

const json::Value& ReplyObject(const json::Value& obj, std::string_view key,
                               std::string_view what) {
  const json::Value* v = obj.Find(key);
  if (!v || !v->is_object()) {
    throw ProtocolError(fmt::format("{} reply lacks the object \"{}\"", what, key));
  }
  return *v;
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
  const json::Value* cmd = v.Find("cmd");
  if (!cmd || !cmd->is_string()) Bad("a request needs a string \"cmd\"");
  const std::string& name = cmd->as_string();
  Request r;
  bool known = false;
  for (const auto& [k, n] : kCommandNames) {
    if (name == n) {
      r.cmd = k;
      known = true;
    }
  }
  if (!known) {
    Bad(fmt::format(
        "unknown cmd \"{}\" (protocol v1 knows hello, conditions, set_alpha, move, read, stop)",
        name.size() > 64 ? name.substr(0, 64) + "..." : name));
  }
  switch (r.cmd) {
    case Command::kHello: {
      const double p = RequireNumber(v, "protocol", "hello");
      if (p != std::floor(p)) Bad("\"hello\": \"protocol\" must be an integer");
      r.protocol = static_cast<int>(std::clamp(p, -1e9, 1e9));
      if (const json::Value* token = v.Find("token")) {
        if (!token->is_string()) Bad("\"hello\": \"token\" must be a string");
        r.token = token->as_string();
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
      if (const json::Value* path = v.Find("path")) {
        if (!path->is_string() ||
            (path->as_string() != "straight" && path->as_string() != "independent"))
          Bad("\"move\": \"path\" must be \"straight\" or \"independent\"");
        r.straight = path->as_string() == "straight";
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
  json::Value o = Object();
  o.Set("ok", false);
  o.Set("error", ErrorCodeName(code));
  o.Set("message", message);
  if (axis) o.Set("axis", std::string(kAxisNames[static_cast<std::size_t>(*axis)]));
  return json::Serialize(o);
}

std::string EncodeOk() { return R"({"ok":true})"; }

std::string EncodeHello(const std::string& rig_name, bool straight_moves) {
  json::Value o = Object();
  o.Set("ok", true);
  o.Set("protocol", kVersion);
  o.Set("rig", rig_name);
  if (straight_moves) o.Set("straight_moves", true);
  return json::Serialize(o);
}

std::string EncodeConditions(const Conditions& c) {
  json::Value o = Object();
  o.Set("ok", true);
  o.Set("mach", c.mach);
  o.Set("q_psf", c.q_psf);
  o.Set("p_psf", c.p_psf);
  o.Set("T_R", c.T_R);
  o.Set("alpha_deg", c.alpha_deg);
  return json::Serialize(o);
}

std::string EncodeMoved(double elapsed_s) {
  json::Value o = Object();
  o.Set("ok", true);
  o.Set("elapsed_s", elapsed_s);
  return json::Serialize(o);
}

std::string EncodeReading(const Reading& r) {
  json::Value o = Object();
  o.Set("ok", true);
  o.Set("position", CoordinatesObject(r.position));
  json::Value b = Object();
  const auto loads = r.balance.ToArray();
  for (std::size_t i = 0; i < loads.size(); ++i) b.Set(std::string(kLoadKeys[i]), loads[i]);
  o.Set("balance", b);
  json::Value f = Object();
  f.Set("ground", r.flags.ground);
  f.Set("estop", r.flags.estop);
  f.Set("limit",
        r.flags.limit
            ? json::Value(std::string(kAxisNames[static_cast<std::size_t>(*r.flags.limit)]))
            : json::Value());
  f.Set("touch", r.flags.touch);
  f.Set("balance_dynamic", r.flags.balance_dynamic);
  o.Set("flags", f);
  o.Set("elapsed_s", r.elapsed_s);
  return json::Serialize(o);
}

std::string EncodeRequest(const Request& r) {
  json::Value o = Object();
  o.Set("cmd", CommandName(r.cmd));
  switch (r.cmd) {
    case Command::kHello:
      o.Set("protocol", r.protocol);
      if (r.token) o.Set("token", *r.token);
      break;
    case Command::kSetAlpha:
      o.Set("alpha_deg", r.alpha_deg);
      break;
    case Command::kMove: {
      const auto a = r.target.ToArray();
      for (std::size_t i = 0; i < a.size(); ++i) o.Set(std::string(kAxisKeys[i]), a[i]);
      if (r.straight) o.Set("path", std::string("straight"));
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
  const json::Value* ok = v.Find("ok");
  if (!ok || !ok->is_bool()) throw ProtocolError("malformed reply from the rig: no boolean \"ok\"");
  if (!ok->as_bool()) {
    const json::Value* err = v.Find("error");
    const json::Value* msg = v.Find("message");
    const std::string code_name = err && err->is_string() ? err->as_string() : "internal";
    const std::string message = msg && msg->is_string() ? msg->as_string() : "(no message)";
    const ErrorCode code = ErrorCodeFromName(code_name).value_or(ErrorCode::kInternal);
    std::optional<Axis> axis;
    if (const json::Value* a = v.Find("axis"); a && a->is_string())
      axis = AxisFromName(a->as_string());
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
    const json::Value* s = v.Find("straight_moves");
    *straight_moves = s && s->is_bool() && s->as_bool();
  }
  const json::Value* rig = v.Find("rig");
  return rig && rig->is_string() ? rig->as_string() : std::string("rig");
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
  const json::Value* limit = flags.Find("limit");
  if (!limit) throw ProtocolError("read flags lack \"limit\" (null or an axis name)");
  if (limit->is_string()) {
    r.flags.limit = AxisFromName(limit->as_string());
    if (!r.flags.limit)
      throw ProtocolError(fmt::format("read flags: unknown limit axis \"{}\"", limit->as_string()));
  } else if (!limit->is_null()) {
    throw ProtocolError("read flags: \"limit\" must be null or an axis name");
  }
  r.flags.touch = ReplyBool(flags, "touch", "read flags", false);
  r.flags.balance_dynamic = ReplyBool(flags, "balance_dynamic", "read flags", false);
  if (const json::Value* e = v.Find("elapsed_s"); e && e->is_number()) r.elapsed_s = e->as_number();
  return r;
}

void DecodeOk(std::string_view line) { ParseReply(line); }

}  // namespace storesep::rig::protocol
