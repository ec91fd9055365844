#include "storesep/core/json.hpp"

namespace storesep::core {

std::string JsonText(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

void AppendJsonString(std::string& out, std::string_view text) {
  for (const char ch : JsonText(Json(text))) {
    if (ch == '\x7f') {
      out += "\\u007f";
    } else {
      out += ch;
    }
  }
}

void AppendJsonNumber(std::string& out, double value) { out += JsonText(Json(value)); }

std::string JsonQuoted(std::string_view text) {
  std::string out;
  AppendJsonString(out, text);
  return out;
}

}  // namespace storesep::core
