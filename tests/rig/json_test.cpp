// The protocol's JSON: exact number round trips and refusal of bad input.
#include "storesep/rig/json.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <random>

namespace storesep::rig::json {
namespace {

using ::testing::HasSubstr;

TEST(Json, NumbersRoundTripBitForBit) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 20000; ++i) {
    std::uint64_t bits = rng();
    double d;
    std::memcpy(&d, &bits, sizeof d);
    if (!std::isfinite(d)) continue;
    const std::string text = Serialize(Value(d));
    const double back = Parse(text).as_number();
    ASSERT_EQ(std::memcmp(&d, &back, sizeof d), 0) << text;
  }
  for (double d : {0.0, -0.0, 1.0, -1.5, 1e-308, 5e-324, 1.7976931348623157e308, 0.1, 1.0 / 3.0}) {
    const double back = Parse(Serialize(Value(d))).as_number();
    EXPECT_EQ(std::memcmp(&d, &back, sizeof d), 0) << d;
  }
}

TEST(Json, ParsesObjectsStringsAndEscapes) {
  const Value v = Parse(
      R"( {"cmd":"move","x_in":-1.5e1,"s":"a\"b\\c\u00e9\ud83d\ude00","ok":true,"n":null,"a":[1,2]} )");
  EXPECT_EQ(v.Find("cmd")->as_string(), "move");
  EXPECT_EQ(v.Find("x_in")->as_number(), -15.0);
  EXPECT_EQ(v.Find("s")->as_string(), "a\"b\\c\xc3\xa9\xf0\x9f\x98\x80");
  EXPECT_TRUE(v.Find("ok")->as_bool());
  EXPECT_TRUE(v.Find("n")->is_null());
  EXPECT_EQ(v.Find("a")->as_array().size(), 2u);
  EXPECT_EQ(Parse(Serialize(v)).Find("s")->as_string(), v.Find("s")->as_string());
}

TEST(Json, RefusesMalformedInputWithAnOffset) {
  struct Bad {
    const char* text;
    const char* why;
  };
  for (const Bad& b :
       {Bad{"", "unexpected end"}, Bad{"{", "member name"}, Bad{"{\"a\":1,}", "member name"},
        Bad{"[1,2", "in an array"}, Bad{"01", "after the value"}, Bad{"1.", "digits expected"},
        Bad{"-", "malformed number"}, Bad{"1e999", "out of the range"},
        Bad{"nul", "expected 'null'"}, Bad{"\"abc", "unterminated"}, Bad{"\"\\x\"", "bad escape"},
        Bad{"\"\\ud800\"", "surrogate"}, Bad{"\"\xff\"", "invalid UTF-8"},
        Bad{"\"\xc0\x80\"", "invalid UTF-8"}, Bad{"\"a\tb\"", "control character"},
        Bad{"{\"a\":1,\"a\":2}", "duplicate"}, Bad{"\"\\u0000\"", "NUL"},
        Bad{"{} {}", "after the value"}, Bad{"NaN", "unexpected character"}}) {
    try {
      Parse(b.text);
      ADD_FAILURE() << "accepted: " << b.text;
    } catch (const ParseError& e) {
      EXPECT_THAT(e.what(), HasSubstr(b.why)) << b.text;
    }
  }
}

TEST(Json, EnforcesDepthAndSize) {
  std::string deep(20, '[');
  deep += std::string(20, ']');
  EXPECT_THROW(Parse(deep), ParseError);
  EXPECT_NO_THROW(Parse(std::string(10, '[') + std::string(10, ']')));
  const std::string big = "\"" + std::string(70000, 'a') + "\"";
  try {
    Parse(big);
    ADD_FAILURE();
  } catch (const ParseError& e) {
    EXPECT_THAT(e.what(), HasSubstr("longer than 65536"));
  }
}

TEST(Json, WriterRefusesNonFiniteNumbers) {
  EXPECT_THROW(Serialize(Value(std::numeric_limits<double>::infinity())), std::invalid_argument);
  EXPECT_THROW(Serialize(Value(std::nan(""))), std::invalid_argument);
  EXPECT_EQ(Serialize(Value("tab\there")), "\"tab\\there\"");
}

}  // namespace
}  // namespace storesep::rig::json
