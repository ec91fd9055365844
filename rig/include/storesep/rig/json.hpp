#pragma once
// The rig protocol's JSON (docs/rig-protocol.md): nlohmann-json documents
// behind one parse function with the limits a server facing untrusted input
// must have, and one writer that refuses what JSON cannot hold. Numbers print
// in a form that reads back to the same double (nlohmann's Grisu2), which is
// what makes an in-process run and a TCP run give identical records.
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace storesep::rig::json {

/// Members in document order (a reply reads as it was written).
using Value = nlohmann::ordered_json;

/// A document Parse refuses: what is wrong (nlohmann's messages give the
/// line and column of a syntax error).
class ParseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ParseLimits {
  std::size_t max_bytes = 65536;  ///< protocol v1: at most 64 KiB a line
  std::size_t max_depth = 16;     ///< nesting of arrays and objects
};

/// Parses one complete JSON text (RFC 8259): surrounding white space allowed,
/// nothing after the value. Besides what nlohmann refuses (invalid UTF-8, lone
/// surrogates, control characters in strings, numbers that overflow a double),
/// refuses duplicate member names, NUL characters in strings and anything over
/// the limits. An integer text too large for 64 bits reads as a double. Every
/// number is read with `get<double>()`, integers included. Throws ParseError.
Value Parse(std::string_view text, const ParseLimits& limits = {});

/// Compact JSON text. A non-finite number throws std::invalid_argument (JSON
/// has no NaN or infinity; nlohmann alone would write null). Invalid UTF-8 in
/// a string (an echoed request cut short) is written as U+FFFD.
std::string Serialize(const Value& v);

}  // namespace storesep::rig::json
