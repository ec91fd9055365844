// The rig session rules in front of a handler: hello first, the token, the
// safe stop, loopback addresses, token sources (docs/rig-protocol.md 3.1, 5).
#include "storesep/rig/session_rules.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <fstream>

#include "rig/rig_support.hpp"
#include "support/scratch_dir.hpp"

namespace storesep::rig {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr const char* kHello = R"({"cmd":"hello","protocol":1})";
constexpr const char* kRead = R"({"cmd":"read"})";

std::string MoveLine(const RigCoordinates& c) {
  protocol::Request r;
  r.cmd = protocol::Command::kMove;
  r.target = c;
  return protocol::EncodeRequest(r);
}

TEST(TokensEqual, EqualOnlyForTheSameBytesWhateverTheLengths) {
  EXPECT_TRUE(TokensEqual("lab-secret", "lab-secret"));
  EXPECT_TRUE(TokensEqual("", ""));
  EXPECT_FALSE(TokensEqual("lab-secret", "lab-secreT"));
  EXPECT_FALSE(TokensEqual("lab-secret", "Lab-secret"));
  EXPECT_FALSE(TokensEqual("lab-secret", "lab-secre"));
  EXPECT_FALSE(TokensEqual("lab-secret", std::string_view("lab-secret\0", 11)));
  EXPECT_FALSE(TokensEqual("lab-secret", ""));
  EXPECT_FALSE(TokensEqual("", "x"));
  // A prefix padded with NUL bytes is still a different length.
  EXPECT_FALSE(TokensEqual(std::string_view("ab\0", 3), "ab"));
}

TEST(IsLoopbackHost, OnlyLoopbackAddresses) {
  for (const char* h : {"127.0.0.1", "127.1.2.3", "localhost", "::1"})
    EXPECT_TRUE(IsLoopbackHost(h)) << h;
  for (const char* h : {"0.0.0.0", "10.0.0.7", "192.168.1.20", "128.0.0.1", "::", "example.org",
                        "127.0.0", ""})
    EXPECT_FALSE(IsLoopbackHost(h)) << h;
}

class TokenSources : public testing::ScratchDirTest {
 protected:
  void TearDown() override {
    unsetenv(kTokenEnvironmentVariable);
    ScratchDirTest::TearDown();
  }
};

TEST_F(TokenSources, FileFirstThenTheVariableElseNone) {
  unsetenv(kTokenEnvironmentVariable);
  EXPECT_EQ(ResolveToken(""), "");
  setenv(kTokenEnvironmentVariable, "from-env", 1);
  EXPECT_EQ(ResolveToken(""), "from-env");
  EXPECT_EQ(ResolveToken(Write("t", "from-file\r\nsecond line ignored\n")), "from-file");
  setenv(kTokenEnvironmentVariable, "", 1);
  EXPECT_EQ(ResolveToken(""), "");
}

TEST_F(TokenSources, BadFilesAreRefusedNamingTheFlag) {
  auto message = [](const std::string& path) {
    try {
      ResolveToken(path);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  EXPECT_THAT(message(Path("missing")), HasSubstr("--token-file " + Path("missing") +
                                                  ": not a regular file"));
  EXPECT_THAT(message(dir_.string()), HasSubstr("not a regular file"));
  EXPECT_THAT(message(Write("empty", "\n")), HasSubstr("the token is empty"));
  EXPECT_THAT(message(Write("tab", "a\tb\n")), HasSubstr("control character"));
  EXPECT_THAT(message(Write("long", std::string(kMaxTokenBytes + 1, 'k'))),
              HasSubstr("at most 1024"));
  setenv(kTokenEnvironmentVariable, "a\x01", 1);
  EXPECT_THAT(message(""), HasSubstr("STORESEP_RIG_TOKEN: the token holds a control character"));
}

TEST(SessionOptions, IdleTimeoutMustBePositive) {
  for (double t : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    SessionOptions o;
    o.idle_timeout_s = t;
    EXPECT_THROW(o.Validate(), std::invalid_argument) << t;
  }
  EXPECT_NO_THROW(SessionOptions{}.Validate());
  EXPECT_EQ(SessionOptions{}.idle_timeout_s, 60.0);
}

TEST(SessionGate, NothingButHelloBeforeHelloAndNothingMoves) {
  VirtualTunnel tunnel(testing::LoadTunnel("vt_ideal.toml"));
  const SessionOptions options;
  SessionGate gate(&tunnel, options);
  RigCoordinates c = tunnel.config().setup.touch.rig;
  c.z_in += 2.0;
  for (const std::string& line : {MoveLine(c), std::string(kRead), std::string(R"({"cmd":"stop"})"),
                                  std::string(R"({"cmd":"set_alpha","alpha_deg":0})")}) {
    const Reply r = gate.Handle(line);
    ASSERT_TRUE(r.line);
    EXPECT_THAT(*r.line, HasSubstr("\"error\":\"bad_request\"")) << line;
    EXPECT_THAT(*r.line, HasSubstr("before \\\"hello\\\"")) << line;
    EXPECT_FALSE(r.close);
  }
  // Malformed lines still get the handler's own answer.
  EXPECT_THAT(*gate.Handle("{").line, HasSubstr("not JSON"));
  EXPECT_EQ(tunnel.stats().moves, 0);
  EXPECT_TRUE(tunnel.move_log().empty());
  // A protocol the rig does not speak opens no session.
  EXPECT_THAT(*gate.Handle(R"({"cmd":"hello","protocol":2})").line,
              HasSubstr("protocol 2 is not spoken here; this rig speaks 1"));
  EXPECT_FALSE(gate.open());
  EXPECT_THAT(*gate.Handle(MoveLine(c)).line, HasSubstr("bad_request"));
  EXPECT_THAT(*gate.Handle(kHello).line, HasSubstr("\"protocol\":1"));
  EXPECT_TRUE(gate.open());
  EXPECT_THAT(*gate.Handle(MoveLine(c)).line, HasSubstr("\"elapsed_s\""));
  EXPECT_EQ(tunnel.stats().moves, 1);
}

TEST(SessionGate, AWrongOrMissingTokenIsUnauthorizedAndCloses) {
  VirtualTunnel tunnel(testing::LoadTunnel("vt_ideal.toml"));
  SessionOptions options;
  options.token = "lab-secret";
  SessionGate gate(&tunnel, options);
  for (const std::string& hello :
       {std::string(kHello), std::string(R"({"cmd":"hello","protocol":1,"token":"lab-secreT"})"),
        std::string(R"({"cmd":"hello","protocol":1,"token":"lab-secret-and-more"})"),
        std::string(R"({"cmd":"hello","protocol":1,"token":""})")}) {
    const Reply r = gate.Handle(hello);
    ASSERT_TRUE(r.line);
    EXPECT_THAT(*r.line, HasSubstr("\"error\":\"unauthorized\"")) << hello;
    EXPECT_TRUE(r.close) << hello;
    EXPECT_FALSE(gate.open());
  }
  EXPECT_TRUE(tunnel.request_log().empty());  // the tunnel never saw an unauthorised hello
  // A malformed hello is the handler's bad_request, as before.
  EXPECT_THAT(*gate.Handle(R"({"cmd":"hello","protocol":1,"token":7})").line,
              HasSubstr("must be a string"));
  const Reply ok = gate.Handle(R"({"cmd":"hello","protocol":1,"token":"lab-secret"})");
  EXPECT_THAT(*ok.line, HasSubstr("\"ok\":true"));
  EXPECT_FALSE(ok.close);
  EXPECT_TRUE(gate.open());
}

TEST(SessionGate, MakeSafeStopsAnOpenSessionOnly) {
  VirtualTunnel tunnel(testing::LoadTunnel("vt_ideal.toml"));
  const SessionOptions options;
  SessionGate gate(&tunnel, options);
  gate.MakeSafe();
  EXPECT_TRUE(tunnel.request_log().empty());
  gate.Handle(kHello);
  gate.MakeSafe();
  EXPECT_THAT(tunnel.request_log(), ElementsAre("hello", "stop"));
  EXPECT_FALSE(gate.open());
}

}  // namespace
}  // namespace storesep::rig
