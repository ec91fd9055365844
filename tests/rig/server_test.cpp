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
#include "storesep/rig/transport.hpp"

namespace storesep::rig {
namespace {

using ::testing::HasSubstr;

/// A virtual tunnel served on 127.0.0.1 with an ephemeral port, on a thread.
class Served {
 public:
  explicit Served(const VirtualTunnelConfig& vt)
      : tunnel_(std::make_unique<VirtualTunnel>(vt)),
        server_(tunnel_.get(), "127.0.0.1", 0),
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

/// A raw line-oriented socket for sending what no RigClient would.
class RawSocket {
 public:
  explicit RawSocket(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) ADD_FAILURE() << "connect";
    timeval tv{5, 0};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~RawSocket() { close(fd_); }
  void Send(const std::string& bytes) {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += static_cast<std::size_t>(n);
    }
  }
  /// One reply line (without newline); empty on timeout or close.
  std::string Line() {
    for (;;) {
      if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      char c[4096];
      const ssize_t n = recv(fd_, c, sizeof c, 0);
      if (n <= 0) return "";
      buf_.append(c, static_cast<std::size_t>(n));
    }
  }

 private:
  int fd_ = -1;
  std::string buf_;
};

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

}  // namespace
}  // namespace storesep::rig
