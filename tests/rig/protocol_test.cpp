// Rig protocol v1 messages (docs/rig-protocol.md).
#include "storesep/rig/protocol.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace storesep::rig::protocol {
namespace {

using ::testing::HasSubstr;

std::string BadRequestMessage(const std::string& line) {
  try {
    ParseRequest(line);
  } catch (const RequestError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kBadRequest);
    return e.what();
  }
  ADD_FAILURE() << "accepted: " << line;
  return "";
}

TEST(Protocol, RequestsRoundTrip) {
  Request m;
  m.cmd = Command::kMove;
  m.target = {1.25, -2.5, 3.0, 12.345678901234567, -0.1, 359.0};
  const Request back = ParseRequest(EncodeRequest(m));
  EXPECT_EQ(back.cmd, Command::kMove);
  EXPECT_EQ(back.target.ToArray(), m.target.ToArray());
  Request hello;
  hello.cmd = Command::kHello;
  EXPECT_EQ(EncodeRequest(hello), R"({"cmd":"hello","protocol":1})");
  EXPECT_EQ(ParseRequest(R"({"cmd":"set_alpha","alpha_deg":4.5})").alpha_deg, 4.5);
  // Unknown members are ignored (forward compatibility), member order is free.
  EXPECT_EQ(ParseRequest(R"({"x":[1],"cmd":"read","comment":"hi"})").cmd, Command::kRead);
}

TEST(Protocol, BadRequestsSayWhatIsWrong) {
  EXPECT_THAT(BadRequestMessage("hello"), HasSubstr("not JSON"));
  EXPECT_THAT(BadRequestMessage("[1]"), HasSubstr("must be a JSON object"));
  EXPECT_THAT(BadRequestMessage(R"({"command":"read"})"), HasSubstr("needs a string \"cmd\""));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"fly"})"), HasSubstr("unknown cmd \"fly\""));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"move","x_in":1})"),
              HasSubstr("needs a number \"y_in\""));
  EXPECT_THAT(
      BadRequestMessage(
          R"({"cmd":"move","x_in":"1","y_in":0,"z_in":0,"pitch_deg":0,"yaw_deg":0,"roll_deg":0})"),
      HasSubstr("\"x_in\" must be a number"));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"hello","protocol":1.5})"), HasSubstr("integer"));
  EXPECT_THAT(BadRequestMessage(std::string(70000, ' ')), HasSubstr("longer than 65536"));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"hello","protocol":1,"token":["x"]})"),
              HasSubstr("\"token\" must be a string"));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"read","cmd":"stop"})"),
              HasSubstr("not JSON: duplicate member \"cmd\""));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"read","x":)" + std::string(16, '[') +
                                std::string(16, ']') + "}"),
              HasSubstr("not JSON: nesting deeper than 16"));
  EXPECT_THAT(BadRequestMessage(R"({"cmd":"set_alpha","alpha_deg":1e400})"),
              HasSubstr("not JSON: number overflow"));
  // Integer texts are numbers like any other, however large.
  EXPECT_EQ(ParseRequest(R"({"cmd":"set_alpha","alpha_deg":-2})").alpha_deg, -2.0);
  EXPECT_EQ(ParseRequest(R"({"cmd":"set_alpha","alpha_deg":100000000000000000000})").alpha_deg,
            1e20);
}

// A refusal that echoes the request (an unknown cmd cut at 64 bytes, which
// can split a character; nlohmann quoting an invalid byte) still goes out as
// a reply the client can read.
TEST(Protocol, RefusalsThatEchoBadBytesAreStillValidReplies) {
  std::string name = "a";
  for (int i = 0; i < 40; ++i) name += "\xc3\xa9";
  for (const std::string& line : {R"({"cmd":")" + name + R"("})", std::string("\"\xff\"")}) {
    const std::string reply = EncodeError(ErrorCode::kBadRequest, BadRequestMessage(line));
    try {
      DecodeOk(reply);
      ADD_FAILURE() << reply;
    } catch (const RigError& e) {
      EXPECT_EQ(e.code(), ErrorCode::kBadRequest) << reply;
    }
  }
}

TEST(Protocol, HelloCarriesAnOptionalTokenAndUnauthorizedIsACode) {
  Request hello;
  hello.cmd = Command::kHello;
  EXPECT_FALSE(ParseRequest(EncodeRequest(hello)).token);
  hello.token = "lab \"secret\"";
  EXPECT_EQ(EncodeRequest(hello), R"({"cmd":"hello","protocol":1,"token":"lab \"secret\""})");
  EXPECT_EQ(ParseRequest(EncodeRequest(hello)).token, "lab \"secret\"");
  EXPECT_EQ(ErrorCodeFromName("unauthorized"), ErrorCode::kUnauthorized);
  EXPECT_STREQ(ErrorCodeName(ErrorCode::kUnauthorized), "unauthorized");
  try {
    DecodeOk(EncodeError(ErrorCode::kUnauthorized, "wrong token"));
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kUnauthorized);
  }
}

TEST(Protocol, RepliesDecodeAndErrorsBecomeRigErrors) {
  Reading r;
  r.position = {1, 2, 3, 4, 5, 6};
  r.balance = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
  r.flags.limit = Axis::kPitch;
  r.flags.touch = true;
  r.elapsed_s = 1.5;
  const Reading back = DecodeReading(EncodeReading(r));
  EXPECT_EQ(back.position.ToArray(), r.position.ToArray());
  EXPECT_EQ(back.balance.ToArray(), r.balance.ToArray());
  EXPECT_EQ(back.flags.limit, Axis::kPitch);
  EXPECT_TRUE(back.flags.touch);
  EXPECT_FALSE(back.flags.balance_dynamic);
  EXPECT_EQ(back.elapsed_s, 1.5);
  EXPECT_EQ(DecodeHello(EncodeHello("4T")), "4T");
  bool straight = true;
  DecodeHello(EncodeHello("4T"), &straight);
  EXPECT_FALSE(straight);  // not offered unless said
  DecodeHello(EncodeHello("4T", true), &straight);
  EXPECT_TRUE(straight);
  Request move;
  move.cmd = Command::kMove;
  move.straight = true;
  EXPECT_TRUE(ParseRequest(EncodeRequest(move)).straight);
  move.straight = false;
  EXPECT_EQ(EncodeRequest(move).find("path"), std::string::npos);  // v1 lines as before
  EXPECT_THROW(ParseRequest(R"({"cmd":"move","x_in":0,"y_in":0,"z_in":0,"pitch_deg":0,)"
                            R"("yaw_deg":0,"roll_deg":0,"path":"curved"})"),
               RequestError);
  EXPECT_EQ(DecodeMoved(EncodeMoved(2.25)), 2.25);
  try {
    DecodeMoved(EncodeError(ErrorCode::kLimit, "pitch beyond", Axis::kPitch));
    ADD_FAILURE();
  } catch (const RigError& e) {
    EXPECT_EQ(e.code(), ErrorCode::kLimit);
    EXPECT_EQ(e.axis(), Axis::kPitch);
    EXPECT_THAT(e.what(), HasSubstr("limit: pitch beyond"));
  }
  // A minimal read reply with only the required flags decodes.
  const Reading minimal = DecodeReading(
      R"({"ok":true,"position":{"x_in":0,"y_in":0,"z_in":0,"pitch_deg":0,"yaw_deg":0,"roll_deg":0},)"
      R"("balance":{"FN_lb":1,"FY_lb":0,"FA_lb":0,"Ml_inlb":0,"Mm_inlb":0,"Mn_inlb":0},)"
      R"("flags":{"ground":false,"estop":false,"limit":null}})");
  EXPECT_EQ(minimal.balance.FN_lb, 1.0);
  EXPECT_THROW(DecodeReading(R"({"ok":true})"), ProtocolError);
  EXPECT_THROW(DecodeHello("garbage"), ProtocolError);
  EXPECT_THROW(DecodeHello(R"({"ok":true,"protocol":2,"rig":"x"})"), ProtocolError);
  EXPECT_THROW(ParseReply(R"({"okay":true})"), ProtocolError);
}

}  // namespace
}  // namespace storesep::rig::protocol
