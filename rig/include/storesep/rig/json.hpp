#pragma once
// A small JSON value type, parser and writer: exactly what rig protocol v1
// (docs/rig-protocol.md) needs, with the limits a server facing untrusted
// input must have (line length, nesting depth, valid UTF-8, finite numbers).
// Numbers are doubles; the writer prints the shortest text that reads back to
// the same bits, so a value survives a round trip through the protocol exactly
// (which is what makes an in-process run and a TCP run give identical records).
#include <cstddef>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace storesep::rig::json {

/// A malformed document: what is wrong and the byte offset where it was found.
class ParseError : public std::runtime_error {
 public:
  ParseError(const std::string& what, std::size_t offset)
      : std::runtime_error(what + " at byte " + std::to_string(offset)), offset_(offset) {}
  std::size_t offset() const { return offset_; }

 private:
  std::size_t offset_;
};

class Value {
 public:
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };
  using Array = std::vector<Value>;
  /// Members in document order; duplicate keys are refused by the parser.
  using Object = std::vector<std::pair<std::string, Value>>;

  Value() = default;  ///< null
  Value(std::nullptr_t) {}
  Value(bool b) : type_(Type::kBool), bool_(b) {}
  Value(double d) : type_(Type::kNumber), number_(d) {}
  Value(int i) : type_(Type::kNumber), number_(i) {}
  Value(std::string s) : type_(Type::kString), string_(std::move(s)) {}
  Value(const char* s) : type_(Type::kString), string_(s) {}
  static Value MakeArray(Array a = {});
  static Value MakeObject(Object o = {});

  Type type() const { return type_; }
  bool is_null() const { return type_ == Type::kNull; }
  bool is_bool() const { return type_ == Type::kBool; }
  bool is_number() const { return type_ == Type::kNumber; }
  bool is_string() const { return type_ == Type::kString; }
  bool is_array() const { return type_ == Type::kArray; }
  bool is_object() const { return type_ == Type::kObject; }

  /// Accessors; each throws std::invalid_argument if the type differs.
  bool as_bool() const;
  double as_number() const;
  const std::string& as_string() const;
  const Array& as_array() const;
  const Object& as_object() const;
  Array& mutable_array();
  Object& mutable_object();

  /// Object member by key, or null if absent (or not an object).
  const Value* Find(std::string_view key) const;
  /// Adds or replaces an object member (the value must be an object).
  Value& Set(std::string key, Value v);

 private:
  Type type_ = Type::kNull;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::shared_ptr<Array> array_;  // shared: Values are cheap to copy and immutable once built
  std::shared_ptr<Object> object_;
};

struct ParseLimits {
  std::size_t max_bytes = 65536;  ///< protocol v1: at most 64 KiB a line
  std::size_t max_depth = 16;     ///< nesting of arrays and objects
};

/// Parses one complete JSON text (RFC 8259): surrounding white space allowed,
/// nothing else after the value. Refuses invalid UTF-8, lone surrogates,
/// control characters in strings, numbers that overflow a double, duplicate
/// object keys and anything over the limits. Throws ParseError.
Value Parse(std::string_view text, const ParseLimits& limits = {});

/// Compact JSON text. Numbers print in the shortest form that reads back to
/// the same double; a non-finite number throws std::invalid_argument (JSON has
/// no NaN or infinity).
std::string Serialize(const Value& v);

}  // namespace storesep::rig::json
