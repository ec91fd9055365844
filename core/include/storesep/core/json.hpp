#pragma once
// The small JSON writer behind every `--json` output: strings escaped per
// RFC 8259, numbers with 17 significant digits (round-trip exact), and null
// for NaN and infinities, which JSON cannot hold.
#include <string>
#include <string_view>

namespace storesep::core {

/// `text` quoted, with \" \\ \n \r \t and \u00XX for the other control
/// characters and DEL: valid JSON and a valid TOML basic string alike (the
/// deck writer and the grid CSV header use it too). Other bytes, UTF-8
/// included, are copied.
void AppendJsonString(std::string& out, std::string_view text);
void AppendJsonNumber(std::string& out, double value);
/// `text` as a quoted JSON string.
std::string JsonQuoted(std::string_view text);

}  // namespace storesep::core
