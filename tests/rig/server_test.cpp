// The loopback rig server and the TCP client: hostile input, busy, timeouts.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <random>
#include <thread>

#include "rig/rig_support.hpp"
#include "support/line_socket.hpp"
#include "storesep/rig/transport.hpp"

namespace storesep::rig {
namespace {

using ::testing::HasSubstr;

/// A virtual tunnel served on 127.0.0.1 with an ephemeral port, on a thread.
class Served {
 public:
  explicit Served(const VirtualTunnelConfig& vt, SessionOptions options = {})
      : tunnel_(std::make_unique<VirtualTunnel>(vt)),
        server_(tunnel_.get(), "127.0.0.1", 0, std::move(options)),
        thread_([this] { server_.Serve(); }) {}
  ~Served() {
    server_.Stop();
    thread_.join();
  }
  int port() const { return server_.port(); }
  VirtualTunnel& tunnel() { return *tunnel_; }
  RigServer& server() { return server_; }

 private:
  std::unique_ptr<VirtualTunnel> tunnel_;
  RigServer server_;
  std::thread thread_;
};

using RawSocket = testing::LineSocket;

TEST(Server, SurvivesThousandsOfMalformedAndOversizedLinesThenServesAGoodClient) {
  Served s(testing::LoadTunnel("vt_ideal.toml"));
  int bad_replies = 0, lines = 0;
  {
    RawSocket raw(s.port());
    std::mt19937_64 rng(13);
    const std::vector<std::string> nasty = {"",
                                            "{",
                                            "}",
                                            "null",
                                            "[]",
                                            "{\"cmd\":1}",
                                            "{\"cmd\":\"move\"}",
                                            "{\"cmd\":\"move\",\"x_in\":1e999}",
                                            "{\"cmd\":\"hello\",\"protocol\":\"1\"}",
                                            "\xff\xfe\xfd",
                                            "{\"cmd\":\"\\ud800\"}",
                                            std::string(40, '['),
                                            "{\"cmd\":\"read\"} trailing",
                                            "\"just a string\"",
                                            "{\"cmd\":\"set_alpha\",\"alpha_deg\":NaN}",
                                            std::string("{\"cmd\":\"re\0ad\"}", 16)};
    for (int i = 0; i < 3000; ++i) {
      std::string line;
      if (i % 3 == 0) {
        line = nasty[static_cast<std::size_t>(i / 3) % nasty.size()];
      } else {  // random bytes, no newline inside
        const std::size_t n = rng() % 200;
        for (std::size_t k = 0; k < n; ++k) {
          char c = static_cast<char>(rng() & 0xff);
          line.push_back(c == '\n' ? ' ' : c);
        }
      }
      raw.Send(line + "\n");
      const std::string reply = raw.Line();
      ++lines;
      if (reply.find("\"ok\":false") != std::string::npos) ++bad_replies;
      ASSERT_FALSE(reply.empty()) << "no reply to line " << i;
    }
    // Oversized lines: 100 KiB each, one in pieces; each gets one bad_request.
    for (int i = 0; i < 20; ++i) {
      const std::string big(100 * 1024, 'x');
      if (i % 2 == 0) {
        raw.Send(big + "\n");
      } else {
        raw.Send(big.substr(0, 30000));
        raw.Send(big.substr(30000) + "\n");
      }
      const std::string reply = raw.Line();
      EXPECT_THAT(reply, HasSubstr("longer than 65536 bytes")) << i;
      ++lines;
    }
    // The same connection still works.
    raw.Send("{\"cmd\":\"hello\",\"protocol\":1}\n");
    EXPECT_THAT(raw.Line(), HasSubstr("\"protocol\":1"));
  }
  EXPECT_EQ(bad_replies, 3000);
  // A well-formed client is then served correctly.
  RigClient client(ConnectTcp("127.0.0.1", s.port(), 5.0));
  EXPECT_EQ(client.Hello(), "virtual 4T");
  RigCoordinates c = s.tunnel().config().setup.touch.rig;
  c.z_in += 2.0;
  EXPECT_GT(client.Move(c), 0.0);
  const protocol::Reading r = client.Read();
  EXPECT_EQ(r.position.z_in, c.z_in);
  EXPECT_GE(s.server().oversized_lines(), 20);
  EXPECT_EQ(s.tunnel().stats().bad_requests, 3000);
  RecordProperty("lines", std::to_string(lines));
}

TEST(Server, ASecondClientIsBusy) {
  Served s(testing::LoadTunnel("vt_ideal.toml"));
  RigClient first(ConnectTcp("127.0.0.1", s.port(), 5.0));
  first.Hello();
  RigClient second(ConnectTcp("127.0.0.1", s.port(), 5.0));
  try {
    second.Hello();
    ADD_FAILURE();
  } catch (const protocol::RigError& e) {
    EXPECT_EQ(e.code(), protocol::ErrorCode::kBusy);
  }
  EXPECT_NO_THROW(first.GetConditions());
}

TEST(Server, DroppedReplyTimesOutAndTheClientSendsNothingMore) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.faults.drop_reply_at_request = 2;
  Served s(vt);
  RigClient client(ConnectTcp("127.0.0.1", s.port(), 0.3));
  client.Hello();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    client.GetConditions();
    ADD_FAILURE();
  } catch (const TransportError& e) {
    EXPECT_EQ(e.kind(), TransportError::Kind::kTimeout);
    EXPECT_THAT(e.what(), HasSubstr("no reply within 0.3 s"));
  }
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GE(waited, 0.29);
  EXPECT_LT(waited, 2.0);
  EXPECT_TRUE(client.broken());
  RigCoordinates c = vt.setup.touch.rig;
  EXPECT_THROW(client.Move(c), TransportError);
  EXPECT_EQ(client.moves_sent(), 0);
  EXPECT_EQ(s.tunnel().stats().moves, 0);
}

TEST(Server, DelayedReplyWithinTheTimeoutIsFine) {
  VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
  vt.faults.delay_at_request = 2;
  vt.faults.delay_s = 0.2;
  Served s(vt);
  RigClient client(ConnectTcp("127.0.0.1", s.port(), 2.0));
  client.Hello();
  EXPECT_EQ(client.GetConditions().mach, 0.95);
}

TEST(Server, DisconnectAndMalformedReply) {
  {
    VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
    vt.faults.disconnect_at_request = 2;
    Served s(vt);
    RigClient client(ConnectTcp("127.0.0.1", s.port(), 2.0));
    client.Hello();
    try {
      client.GetConditions();
      ADD_FAILURE();
    } catch (const TransportError& e) {
      EXPECT_EQ(e.kind(), TransportError::Kind::kDisconnected);
    }
  }
  {
    VirtualTunnelConfig vt = testing::LoadTunnel("vt_ideal.toml");
    vt.faults.malformed_reply_at_request = 2;
    Served s(vt);
    RigClient client(ConnectTcp("127.0.0.1", s.port(), 2.0));
    client.Hello();
    try {
      client.GetConditions();
      ADD_FAILURE();
    } catch (const protocol::ProtocolError& e) {
      EXPECT_THAT(e.what(), HasSubstr("malformed reply"));
    }
    EXPECT_TRUE(client.broken());
  }
}

TEST(Server, ConnectionRefusedAndBadUrls) {
  // A port nobody listens on (bind one, close it, use its number).
  int port = 0;
  {
    RigServer probe(nullptr, "127.0.0.1", 0);
    port = probe.port();
  }
  EXPECT_THROW(ConnectTcp("127.0.0.1", port, 1.0), TransportError);
  EXPECT_THROW(ParseRigUrl("udp://x:1"), std::invalid_argument);
  EXPECT_THROW(ParseRigUrl("tcp://localhost"), std::invalid_argument);
  EXPECT_THROW(ParseRigUrl("tcp://localhost:99999"), std::invalid_argument);
  EXPECT_THROW(ParseRigUrl("sim:"), std::invalid_argument);
  const RigUrl u = ParseRigUrl("tcp://127.0.0.1:5555?timeout_s=0.25");
  EXPECT_EQ(u.port, 5555);
  EXPECT_EQ(u.timeout_s, 0.25);
}

// Issue 18 point 6: the session rules on the wire (docs/rig-protocol.md 3.1, 5).

TEST(Server, AMoveBeforeHelloIsRefusedAndNothingMoves) {
  Served s(testing::LoadTunnel("vt_ideal.toml"));
  RigCoordinates c = s.tunnel().config().setup.touch.rig;
  c.z_in += 2.0;
  protocol::Request move;
  move.cmd = protocol::Command::kMove;
  move.target = c;
  RawSocket raw(s.port());
  raw.Send(protocol::EncodeRequest(move) + "\n");
  const std::string reply = raw.Line();
  EXPECT_THAT(reply, HasSubstr("\"error\":\"bad_request\""));
  EXPECT_THAT(reply, HasSubstr("before \\\"hello\\\""));
  EXPECT_EQ(s.tunnel().stats().moves, 0);
  EXPECT_TRUE(s.tunnel().move_log().empty());
}

/// Hello until one is answered (another client may hold the rig), for up to
/// `patience_s`; whether one was.
bool HelloWithin(int port, double patience_s) {
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(patience_s);
  while (std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    try {
      RigClient next(ConnectTcp("127.0.0.1", port, 5.0));
      next.Hello();
      return true;
    } catch (const protocol::RigError& e) {
      EXPECT_EQ(e.code(), protocol::ErrorCode::kBusy);
    } catch (const TransportError&) {  // closed as busy before the hello was sent
    }
  }
  return false;
}

/// The tunnel's request log up to HelloWithin's hello: the probe's own
/// hang-up then stops the rig too, a last "stop" whose timing against this
/// read is the scheduler's.
std::vector<std::string> LogToTheProbesHello(const VirtualTunnel& tunnel) {
  std::vector<std::string> log = tunnel.request_log();
  if (log.size() >= 2 && log.back() == "stop" && log[log.size() - 2] == "hello") log.pop_back();
  return log;
}

SessionOptions IdleAfter(double idle_timeout_s) {
  SessionOptions o;
  o.idle_timeout_s = idle_timeout_s;
  return o;
}

TEST(Server, ASilentClientHasTheRigStoppedAndIsDroppedForTheNext) {
  Served s(testing::LoadTunnel("vt_ideal.toml"), IdleAfter(0.2));
  RigClient silent(ConnectTcp("127.0.0.1", s.port(), 5.0));
  silent.Hello();
  RigCoordinates c = s.tunnel().config().setup.touch.rig;
  c.z_in += 2.0;
  silent.Move(c);
  // Not a timed test: the next client retries for 100 times the timeout.
  EXPECT_TRUE(HelloWithin(s.port(), 20.0));
  EXPECT_EQ(s.server().idle_closes(), 1);
  EXPECT_THAT(LogToTheProbesHello(s.tunnel()), ::testing::ElementsAre("hello", "move", "stop", "hello"));
  EXPECT_THROW(silent.GetConditions(), TransportError);
}

TEST(Server, AClientThatHangsUpHasTheRigStopped) {
  Served s(testing::LoadTunnel("vt_ideal.toml"));
  {
    RigClient gone(ConnectTcp("127.0.0.1", s.port(), 5.0));
    gone.Hello();
    gone.Move(s.tunnel().config().setup.touch.rig);
  }
  EXPECT_TRUE(HelloWithin(s.port(), 20.0));
  EXPECT_THAT(LogToTheProbesHello(s.tunnel()), ::testing::ElementsAre("hello", "move", "stop", "hello"));
  EXPECT_EQ(s.server().idle_closes(), 0);
}

TEST(Server, AClientThatKeepsAskingIsNotDropped) {
  Served s(testing::LoadTunnel("vt_ideal.toml"), IdleAfter(1.0));
  RigClient client(ConnectTcp("127.0.0.1", s.port(), 5.0));
  client.Hello();
  // 2.5 s in all, a tenth of the timeout between requests.
  for (int i = 0; i < 25; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_NO_THROW(client.GetConditions()) << i;
  }
  EXPECT_EQ(s.server().idle_closes(), 0);
}

TEST(Server, AWrongTokenIsUnauthorizedAndClosesTheRightOneIsServed) {
  SessionOptions options;
  options.token = "lab-secret-4T";
  Served s(testing::LoadTunnel("vt_ideal.toml"), options);
  for (const std::string& token : {std::string(), std::string("lab-secret-4t")}) {
    RigClient wrong(ConnectTcp("127.0.0.1", s.port(), 5.0), token);
    try {
      wrong.Hello();
      ADD_FAILURE() << token;
    } catch (const protocol::RigError& e) {
      EXPECT_EQ(e.code(), protocol::ErrorCode::kUnauthorized);
      EXPECT_THAT(e.what(), HasSubstr("the connection is closed"));
    }
    EXPECT_THROW(wrong.Move(s.tunnel().config().setup.touch.rig), TransportError);
  }
  EXPECT_EQ(s.tunnel().stats().moves, 0);
  RigClient right(ConnectTcp("127.0.0.1", s.port(), 5.0), "lab-secret-4T");
  EXPECT_EQ(right.Hello(), "virtual 4T");
  EXPECT_GT(right.Move(s.tunnel().config().setup.touch.rig), 0.0);
}

TEST(Server, InvalidOptionsAndLocalhost) {
  SessionOptions bad;
  bad.idle_timeout_s = 0.0;
  EXPECT_THROW(RigServer(nullptr, "127.0.0.1", 0, bad), std::invalid_argument);
  EXPECT_GT(RigServer(nullptr, "localhost", 0).port(), 0);
}

}  // namespace
}  // namespace storesep::rig
