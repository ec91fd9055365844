// The protocol's thin layer over nlohmann-json: exact number round trips, the
// limits and refusals nlohmann does not make itself, and a writer that cannot
// put NaN, infinity or invalid UTF-8 on the wire.
#include "storesep/rig/json.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

namespace storesep::rig::json {
namespace {

using ::testing::HasSubstr;

/// Parse's refusal of `text`, or a failure if it accepts it.
std::string Refusal(std::string_view text) {
  try {
    Parse(text);
  } catch (const ParseError& e) {
    return e.what();
  }
  ADD_FAILURE() << "accepted: " << text;
  return "";
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(Json, NumbersRoundTripBitForBit) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 20000; ++i) {
    const std::uint64_t bits = rng();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    if (!std::isfinite(d)) continue;
    const std::string text = Serialize(Value(d));
    ASSERT_TRUE(SameBits(Parse(text).get<double>(), d)) << text;
  }
  for (double d : {0.0, -0.0, 1.0, -1.5, 1e-308, 5e-324, 1.7976931348623157e308, 0.1, 1.0 / 3.0}) {
    EXPECT_TRUE(SameBits(Parse(Serialize(Value(d))).get<double>(), d)) << d;
  }
}

// nlohmann keeps integer texts as 64-bit integers; the protocol reads every
// number as a double, and an integer past 64 bits is a double, not an error.
TEST(Json, IntegerTextsReadAsDoubles) {
  EXPECT_EQ(Parse("12").get<double>(), 12.0);
  EXPECT_EQ(Parse("-7").get<double>(), -7.0);
  EXPECT_EQ(Parse("18446744073709551615").get<double>(), std::ldexp(1.0, 64));  // 2^64 - 1
  EXPECT_EQ(Parse("18446744073709551616").get<double>(), std::ldexp(1.0, 64));
  EXPECT_EQ(Parse("-9223372036854775809").get<double>(), -std::ldexp(1.0, 63));
  EXPECT_EQ(Parse("1" + std::string(30, '0')).get<double>(), 1e30);
  EXPECT_TRUE(Parse(R"({"protocol":1})")["protocol"].is_number());
}

TEST(Json, ParsesObjectsStringsAndEscapes) {
  const Value v = Parse(
      R"( {"cmd":"move","x_in":-1.5e1,"s":"a\"b\\c\u00e9\ud83d\ude00","ok":true,"n":null,"a":[1,2]} )");
  EXPECT_EQ(v["cmd"], "move");
  EXPECT_EQ(v["x_in"].get<double>(), -15.0);
  EXPECT_EQ(v["s"], "a\"b\\c\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_TRUE(v["ok"].get<bool>());
  EXPECT_TRUE(v["n"].is_null());
  EXPECT_EQ(v["a"].size(), 2u);
  EXPECT_EQ(Parse(Serialize(v)), v);
  EXPECT_EQ(v.begin().key(), "cmd");  // document order kept
}

TEST(Json, RefusesMalformedInputSayingWhere) {
  for (const char* text : {"", "{", "{\"a\":1,}", "[1,2", "01", "1.", "-", "nul", "\"abc",
                           "\"\\x\"", "{} {}", "NaN", "Infinity", "\"a\tb\"", "[1,]", "'a'"}) {
    EXPECT_THAT(Refusal(text), HasSubstr("at line 1, column")) << text;
  }
}

TEST(Json, RefusesNumbersThatOverflowADouble) {
  for (const char* text : {"1e999", "-1e999", "[1e309]"}) {
    EXPECT_THAT(Refusal(text), HasSubstr("number overflow")) << text;
  }
  EXPECT_EQ(Parse("1e308").get<double>(), 1e308);
  EXPECT_EQ(Parse("-1.7976931348623157e308").get<double>(), -std::numeric_limits<double>::max());
}

TEST(Json, RefusesDuplicateMembersAtAnyDepth) {
  EXPECT_THAT(Refusal(R"({"a":1,"a":2})"), HasSubstr("duplicate member \"a\""));
  EXPECT_THAT(Refusal(R"({"x":[{"b":1,"c":0,"b":1}]})"), HasSubstr("duplicate member \"b\""));
  // The same name in sibling or nested objects is not a duplicate.
  EXPECT_NO_THROW(Parse(R"([{"a":1},{"a":2}])"));
  EXPECT_NO_THROW(Parse(R"({"a":{"a":{"a":1}},"b":{"a":2}})"));
}

TEST(Json, RefusesInvalidUtf8AndNul) {
  for (const char* text : {"\"\xff\"", "\"\xc0\x80\"", "\"\xed\xa0\x80\"", "\"\xf4\x90\x80\x80\"",
                           "\"\xe2\x82\"", "\"\x80\"", "\"\\ud800\"", "\"\\udc00x\""}) {
    EXPECT_THAT(Refusal(text), HasSubstr("at line 1, column")) << text;
  }
  EXPECT_EQ(Parse("\"\xf0\x9f\x98\x80\"").get<std::string>(), "\xf0\x9f\x98\x80");
  EXPECT_THAT(Refusal(R"("a\u0000b")"), HasSubstr("NUL character"));
  EXPECT_THAT(Refusal(R"({"a\u0000":1})"), HasSubstr("NUL character"));
}

TEST(Json, EnforcesDepthAndSize) {
  const auto nested = [](int n, char open, char close) {
    std::string s;
    for (int i = 0; i < n; ++i) s += open == '{' ? "{\"k\":" : "[";
    s += "0";
    return s + std::string(n, close);
  };
  EXPECT_NO_THROW(Parse(nested(16, '[', ']')));
  EXPECT_NO_THROW(Parse(nested(16, '{', '}')));
  EXPECT_THAT(Refusal(nested(17, '[', ']')), HasSubstr("nesting deeper than 16"));
  EXPECT_THAT(Refusal(nested(17, '{', '}')), HasSubstr("nesting deeper than 16"));
  EXPECT_THAT(Refusal(std::string(65536, '[')), HasSubstr("nesting deeper than 16"));
  EXPECT_NO_THROW(Parse(nested(3, '[', ']'), ParseLimits{.max_bytes = 64, .max_depth = 3}));
  EXPECT_THROW(Parse(nested(4, '[', ']'), ParseLimits{.max_bytes = 64, .max_depth = 3}),
               ParseError);
  EXPECT_THAT(Refusal("\"" + std::string(70000, 'a') + "\""), HasSubstr("longer than 65536"));
  EXPECT_NO_THROW(Parse("\"" + std::string(65534, 'a') + "\""));
}

TEST(Json, WriterRefusesNonFiniteNumbersAnywhere) {
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Serialize(Value(inf)), std::invalid_argument);
  EXPECT_THROW(Serialize(Value(std::nan(""))), std::invalid_argument);
  EXPECT_THROW(Serialize(Value{{"ok", true}, {"x", {1.0, -inf}}}), std::invalid_argument);
  EXPECT_EQ(Serialize(Value{{"ok", true}, {"x", {1.5, nullptr}}}), R"({"ok":true,"x":[1.5,null]})");
}

TEST(Json, WriterEscapesControlsAndReplacesInvalidUtf8) {
  EXPECT_EQ(Serialize(Value("tab\there\x01")), "\"tab\\there\\u0001\"");
  // A message cut in the middle of a character still goes out as valid UTF-8.
  const std::string cut = std::string("caf\xc3\xa9").substr(0, 4);
  EXPECT_EQ(Serialize(Value(cut)), "\"caf\xef\xbf\xbd\"");
  EXPECT_NO_THROW(Parse(Serialize(Value(cut))));
}

}  // namespace
}  // namespace storesep::rig::json
