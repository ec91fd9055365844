#include "storesep/rig/json.hpp"

#include <fmt/format.h>

#include <cmath>
#include <set>
#include <vector>

namespace storesep::rig::json {

namespace {

/// nlohmann's message without its "[json.exception.parse_error.101] " tag.
std::string Untagged(const char* what) {
  const std::string_view s(what);
  const std::size_t end = s.starts_with('[') ? s.find("] ") : std::string_view::npos;
  return std::string(end == std::string_view::npos ? s : s.substr(end + 2));
}

/// The checks nlohmann does not make, as a parser callback: it sees every
/// container open and close, every member name and every value.
class LimitsCheck {
 public:
  explicit LimitsCheck(const ParseLimits& limits) : limits_(limits) {}

  /// `depth`: how many containers enclose this event's (0 at the top).
  bool operator()(int depth, Value::parse_event_t event, const Value& parsed) {
    using Event = Value::parse_event_t;
    switch (event) {
      case Event::object_start:
        open_objects_.emplace_back();
        [[fallthrough]];
      case Event::array_start:
        if (static_cast<std::size_t>(depth) >= limits_.max_depth) {
          throw ParseError(fmt::format("nesting deeper than {}", limits_.max_depth));
        }
        break;
      case Event::object_end:
        open_objects_.pop_back();
        break;
      case Event::key: {
        const auto& name = parsed.get_ref<const std::string&>();
        RefuseNul(name);
        if (!open_objects_.back().insert(name).second) {
          throw ParseError(fmt::format("duplicate member \"{}\"", name.substr(0, 64)));
        }
        break;
      }
      case Event::value:
        if (parsed.is_string()) RefuseNul(parsed.get_ref<const std::string&>());
        break;
      case Event::array_end:
        break;
    }
    return true;  // keep everything: refusals throw
  }

 private:
  static void RefuseNul(const std::string& s) {
    if (s.find('\0') != std::string::npos) throw ParseError("NUL character in a string");
  }

  ParseLimits limits_;
  std::vector<std::set<std::string>> open_objects_;  // member names seen in each
};

void RequireFinite(const Value& v) {
  if (v.is_number_float() && !std::isfinite(v.get<double>())) {
    throw std::invalid_argument("JSON cannot hold a non-finite number");
  }
  if (v.is_structured()) {
    for (const Value& item : v) RequireFinite(item);
  }
}

}  // namespace

Value Parse(std::string_view text, const ParseLimits& limits) {
  if (text.size() > limits.max_bytes) {
    throw ParseError(fmt::format("document longer than {} bytes", limits.max_bytes));
  }
  LimitsCheck check(limits);
  try {
    return Value::parse(text, std::ref(check));
  } catch (const Value::exception& e) {
    throw ParseError(Untagged(e.what()));
  }
}

std::string Serialize(const Value& v) {
  RequireFinite(v);
  return v.dump(-1, ' ', false, Value::error_handler_t::replace);
}

}  // namespace storesep::rig::json
