#include "storesep/rig/json.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <system_error>

namespace storesep::rig::json {

Value Value::MakeArray(Array a) {
  Value v;
  v.type_ = Type::kArray;
  v.array_ = std::make_shared<Array>(std::move(a));
  return v;
}

Value Value::MakeObject(Object o) {
  Value v;
  v.type_ = Type::kObject;
  v.object_ = std::make_shared<Object>(std::move(o));
  return v;
}

namespace {
const char* TypeName(Value::Type t) {
  switch (t) {
    case Value::Type::kNull:
      return "null";
    case Value::Type::kBool:
      return "a boolean";
    case Value::Type::kNumber:
      return "a number";
    case Value::Type::kString:
      return "a string";
    case Value::Type::kArray:
      return "an array";
    case Value::Type::kObject:
      return "an object";
  }
  return "?";
}
[[noreturn]] void WrongType(Value::Type have, const char* want) {
  throw std::invalid_argument(fmt::format("JSON value is {}, not {}", TypeName(have), want));
}
}  // namespace

bool Value::as_bool() const {
  if (type_ != Type::kBool) WrongType(type_, "a boolean");
  return bool_;
}
double Value::as_number() const {
  if (type_ != Type::kNumber) WrongType(type_, "a number");
  return number_;
}
const std::string& Value::as_string() const {
  if (type_ != Type::kString) WrongType(type_, "a string");
  return string_;
}
const Value::Array& Value::as_array() const {
  if (type_ != Type::kArray) WrongType(type_, "an array");
  return *array_;
}
const Value::Object& Value::as_object() const {
  if (type_ != Type::kObject) WrongType(type_, "an object");
  return *object_;
}
Value::Array& Value::mutable_array() {
  if (type_ != Type::kArray) WrongType(type_, "an array");
  if (array_.use_count() > 1) array_ = std::make_shared<Array>(*array_);
  return *array_;
}
Value::Object& Value::mutable_object() {
  if (type_ != Type::kObject) WrongType(type_, "an object");
  if (object_.use_count() > 1) object_ = std::make_shared<Object>(*object_);
  return *object_;
}

const Value* Value::Find(std::string_view key) const {
  if (type_ != Type::kObject) return nullptr;
  for (const auto& [k, v] : *object_) {
    if (k == key) return &v;
  }
  return nullptr;
}

Value& Value::Set(std::string key, Value v) {
  Object& o = mutable_object();
  for (auto& [k, existing] : o) {
    if (k == key) {
      existing = std::move(v);
      return existing;
    }
  }
  o.emplace_back(std::move(key), std::move(v));
  return o.back().second;
}

// ---------------------------------------------------------------------------
// Parser: recursive descent over the bytes, every failure a ParseError.

namespace {

class Parser {
 public:
  Parser(std::string_view text, const ParseLimits& limits) : s_(text), limits_(limits) {}

  Value ParseDocument() {
    if (s_.size() > limits_.max_bytes) {
      throw ParseError(fmt::format("document longer than {} bytes", limits_.max_bytes), 0);
    }
    SkipSpace();
    Value v = ParseValue(0);
    SkipSpace();
    if (pos_ != s_.size()) Fail("unexpected text after the value");
    return v;
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const { throw ParseError(what, pos_); }

  void SkipSpace() {
    while (pos_ < s_.size() &&
           (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r')) {
      ++pos_;
    }
  }

  char Peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }

  void Expect(std::string_view word) {
    if (s_.substr(pos_, word.size()) != word) Fail(fmt::format("expected '{}'", word));
    pos_ += word.size();
  }

  Value ParseValue(std::size_t depth) {
    if (pos_ >= s_.size()) Fail("unexpected end of text, expected a value");
    const char c = s_[pos_];
    switch (c) {
      case '{':
        return ParseObject(depth + 1);
      case '[':
        return ParseArray(depth + 1);
      case '"':
        return Value(ParseString());
      case 't':
        Expect("true");
        return Value(true);
      case 'f':
        Expect("false");
        return Value(false);
      case 'n':
        Expect("null");
        return Value();
      default:
        if (c == '-' || (c >= '0' && c <= '9')) return Value(ParseNumber());
        Fail(fmt::format("unexpected character '{}'", Printable(c)));
    }
  }

  static std::string Printable(char c) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x20 && u < 0x7f) return std::string(1, c);
    return fmt::format("\\x{:02x}", u);
  }

  Value ParseObject(std::size_t depth) {
    if (depth > limits_.max_depth) Fail(fmt::format("nesting deeper than {}", limits_.max_depth));
    ++pos_;  // '{'
    Value::Object members;
    SkipSpace();
    if (Peek() == '}') {
      ++pos_;
      return Value::MakeObject(std::move(members));
    }
    for (;;) {
      SkipSpace();
      if (Peek() != '"') Fail("expected a member name (a string)");
      std::string key = ParseString();
      for (const auto& [k, v] : members) {
        if (k == key) Fail(fmt::format("duplicate member \"{}\"", key));
      }
      SkipSpace();
      if (Peek() != ':') Fail("expected ':' after a member name");
      ++pos_;
      SkipSpace();
      Value v = ParseValue(depth);
      members.emplace_back(std::move(key), std::move(v));
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
        continue;
      }
      if (Peek() == '}') {
        ++pos_;
        return Value::MakeObject(std::move(members));
      }
      Fail("expected ',' or '}' in an object");
    }
  }

  Value ParseArray(std::size_t depth) {
    if (depth > limits_.max_depth) Fail(fmt::format("nesting deeper than {}", limits_.max_depth));
    ++pos_;  // '['
    Value::Array items;
    SkipSpace();
    if (Peek() == ']') {
      ++pos_;
      return Value::MakeArray(std::move(items));
    }
    for (;;) {
      SkipSpace();
      items.push_back(ParseValue(depth));
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
        continue;
      }
      if (Peek() == ']') {
        ++pos_;
        return Value::MakeArray(std::move(items));
      }
      Fail("expected ',' or ']' in an array");
    }
  }

  double ParseNumber() {
    const std::size_t start = pos_;
    // RFC 8259 grammar: -? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?
    if (Peek() == '-') ++pos_;
    if (Peek() == '0') {
      ++pos_;
    } else if (Peek() >= '1' && Peek() <= '9') {
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    } else {
      Fail("malformed number");
    }
    if (Peek() == '.') {
      ++pos_;
      if (!(Peek() >= '0' && Peek() <= '9')) Fail("malformed number: digits expected after '.'");
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    }
    if (Peek() == 'e' || Peek() == 'E') {
      ++pos_;
      if (Peek() == '+' || Peek() == '-') ++pos_;
      if (!(Peek() >= '0' && Peek() <= '9')) Fail("malformed number: exponent digits expected");
      while (Peek() >= '0' && Peek() <= '9') ++pos_;
    }
    double value = 0.0;
    const char* first = s_.data() + start;
    const char* last = s_.data() + pos_;
    const auto [ptr, ec] = std::from_chars(first, last, value);
    if (ec == std::errc::result_out_of_range || (ec == std::errc() && !std::isfinite(value))) {
      pos_ = start;
      Fail("number out of the range of a double");
    }
    if (ec != std::errc() || ptr != last) {
      pos_ = start;
      Fail("malformed number");
    }
    return value;
  }

  unsigned Hex4() {
    if (pos_ + 4 > s_.size()) Fail("truncated \\u escape");
    unsigned v = 0;
    for (int i = 0; i < 4; ++i) {
      const char c = s_[pos_++];
      v <<= 4;
      if (c >= '0' && c <= '9') {
        v |= static_cast<unsigned>(c - '0');
      } else if (c >= 'a' && c <= 'f') {
        v |= static_cast<unsigned>(c - 'a' + 10);
      } else if (c >= 'A' && c <= 'F') {
        v |= static_cast<unsigned>(c - 'A' + 10);
      } else {
        --pos_;
        Fail("bad hex digit in a \\u escape");
      }
    }
    return v;
  }

  static void AppendUtf8(std::string* out, std::uint32_t cp) {
    if (cp < 0x80) {
      out->push_back(static_cast<char>(cp));
    } else if (cp < 0x800) {
      out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else if (cp < 0x10000) {
      out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    } else {
      out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
      out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
    }
  }

  /// One UTF-8 encoded character starting at pos_ (already known >= 0x80),
  /// validated (no overlong forms, no surrogates, at most U+10FFFF).
  void CopyUtf8(std::string* out) {
    const auto b0 = static_cast<unsigned char>(s_[pos_]);
    int n = 0;
    std::uint32_t cp = 0;
    if (b0 >= 0xC2 && b0 <= 0xDF) {
      n = 1;
      cp = b0 & 0x1F;
    } else if (b0 >= 0xE0 && b0 <= 0xEF) {
      n = 2;
      cp = b0 & 0x0F;
    } else if (b0 >= 0xF0 && b0 <= 0xF4) {
      n = 3;
      cp = b0 & 0x07;
    } else {
      Fail("invalid UTF-8");
    }
    if (pos_ + static_cast<std::size_t>(n) >= s_.size()) Fail("truncated UTF-8 sequence");
    for (int i = 1; i <= n; ++i) {
      const auto b = static_cast<unsigned char>(s_[pos_ + static_cast<std::size_t>(i)]);
      if ((b & 0xC0) != 0x80) Fail("invalid UTF-8");
      cp = (cp << 6) | (b & 0x3F);
    }
    if ((n == 2 && cp < 0x800) || (n == 3 && cp < 0x10000) || cp > 0x10FFFF ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      Fail("invalid UTF-8");
    }
    out->append(s_.substr(pos_, static_cast<std::size_t>(n) + 1));
    pos_ += static_cast<std::size_t>(n) + 1;
  }

  std::string ParseString() {
    ++pos_;  // opening quote
    std::string out;
    for (;;) {
      if (pos_ >= s_.size()) Fail("unterminated string");
      const char c = s_[pos_];
      const auto u = static_cast<unsigned char>(c);
      if (c == '"') {
        ++pos_;
        return out;
      }
      if (u < 0x20) Fail("control character in a string");
      if (u >= 0x80) {
        CopyUtf8(&out);
        continue;
      }
      if (c != '\\') {
        out.push_back(c);
        ++pos_;
        continue;
      }
      ++pos_;
      if (pos_ >= s_.size()) Fail("unterminated escape");
      const char e = s_[pos_++];
      switch (e) {
        case '"':
          out.push_back('"');
          break;
        case '\\':
          out.push_back('\\');
          break;
        case '/':
          out.push_back('/');
          break;
        case 'b':
          out.push_back('\b');
          break;
        case 'f':
          out.push_back('\f');
          break;
        case 'n':
          out.push_back('\n');
          break;
        case 'r':
          out.push_back('\r');
          break;
        case 't':
          out.push_back('\t');
          break;
        case 'u': {
          std::uint32_t cp = Hex4();
          if (cp >= 0xD800 && cp <= 0xDBFF) {
            if (s_.substr(pos_, 2) != "\\u") Fail("lone high surrogate in a \\u escape");
            pos_ += 2;
            const std::uint32_t lo = Hex4();
            if (lo < 0xDC00 || lo > 0xDFFF) Fail("bad low surrogate in a \\u escape");
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
            Fail("lone low surrogate in a \\u escape");
          }
          if (cp == 0) Fail("NUL character in a string");
          AppendUtf8(&out, cp);
          break;
        }
        default:
          --pos_;
          Fail(fmt::format("bad escape '\\{}'", Printable(e)));
      }
    }
  }

  std::string_view s_;
  ParseLimits limits_;
  std::size_t pos_ = 0;
};

void WriteString(std::string* out, const std::string& s) {
  out->push_back('"');
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"':
        out->append("\\\"");
        break;
      case '\\':
        out->append("\\\\");
        break;
      case '\n':
        out->append("\\n");
        break;
      case '\r':
        out->append("\\r");
        break;
      case '\t':
        out->append("\\t");
        break;
      case '\b':
        out->append("\\b");
        break;
      case '\f':
        out->append("\\f");
        break;
      default:
        if (u < 0x20) {
          fmt::format_to(std::back_inserter(*out), "\\u{:04x}", u);
        } else {
          out->push_back(c);
        }
    }
  }
  out->push_back('"');
}

void Write(std::string* out, const Value& v) {
  switch (v.type()) {
    case Value::Type::kNull:
      out->append("null");
      return;
    case Value::Type::kBool:
      out->append(v.as_bool() ? "true" : "false");
      return;
    case Value::Type::kNumber: {
      const double d = v.as_number();
      if (!std::isfinite(d)) throw std::invalid_argument("JSON cannot hold a non-finite number");
      // fmt's default for double is the shortest representation that reads
      // back to the same value (Ryu-like); -0 keeps its sign.
      fmt::format_to(std::back_inserter(*out), "{}", d);
      return;
    }
    case Value::Type::kString:
      WriteString(out, v.as_string());
      return;
    case Value::Type::kArray: {
      out->push_back('[');
      bool first = true;
      for (const Value& item : v.as_array()) {
        if (!first) out->push_back(',');
        first = false;
        Write(out, item);
      }
      out->push_back(']');
      return;
    }
    case Value::Type::kObject: {
      out->push_back('{');
      bool first = true;
      for (const auto& [k, item] : v.as_object()) {
        if (!first) out->push_back(',');
        first = false;
        WriteString(out, k);
        out->push_back(':');
        Write(out, item);
      }
      out->push_back('}');
      return;
    }
  }
}

}  // namespace

Value Parse(std::string_view text, const ParseLimits& limits) {
  return Parser(text, limits).ParseDocument();
}

std::string Serialize(const Value& v) {
  std::string out;
  Write(&out, v);
  return out;
}

}  // namespace storesep::rig::json
