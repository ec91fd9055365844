#pragma once
// The JSON behind every `--json` output, as nlohmann-json writes it: strings
// escaped per RFC 8259 (invalid UTF-8 as U+FFFD), numbers in a form that
// reads back to the same double, and null for NaN and infinities, which JSON
// cannot hold.
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace storesep::core {

/// Members in the order they were added (outputs read as they are built).
using Json = nlohmann::ordered_json;

/// Compact text of `j`. Never throws on a string's bytes: a user's path or a
/// termination reason with invalid UTF-8 is written with U+FFFD.
std::string JsonText(const Json& j);

/// `text` quoted, with DEL written \u007f as well: valid JSON and a valid TOML
/// basic string alike (TOML forbids a raw DEL; the deck writer and the grid
/// CSV header use it too).
void AppendJsonString(std::string& out, std::string_view text);
void AppendJsonNumber(std::string& out, double value);
/// `text` as a quoted JSON string.
std::string JsonQuoted(std::string_view text);

}  // namespace storesep::core
