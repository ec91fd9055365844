#pragma once
// Carrying protocol v1 lines: the client side (a rig URL, TCP with timeouts or
// an in-process virtual tunnel, and RigClient, the typed request API) and the
// server side (RigServer, which serves any LineHandler on a loopback TCP port).
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "storesep/rig/protocol.hpp"
#include "storesep/rig/session_rules.hpp"

namespace storesep::rig {

/// The connection failed: timeout, disconnect, refused connection, a reply
/// longer than the protocol allows. After one, a RigClient sends nothing more.
class TransportError : public std::runtime_error {
 public:
  enum class Kind { kConnect, kTimeout, kDisconnected, kOversized };
  TransportError(Kind kind, const std::string& message)
      : std::runtime_error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

/// One request line out, one reply line back (no newlines in either).
class RigTransport {
 public:
  virtual ~RigTransport() = default;
  /// Throws TransportError.
  virtual std::string Exchange(const std::string& request_line) = 0;
  virtual std::string Describe() const = 0;
};

/// What a server does with each request line.
struct Reply {
  std::optional<std::string> line;  ///< the reply (without newline); none: no answer
  bool close = false;               ///< close the connection after (or instead of) answering
  double delay_s = 0.0;             ///< answer this late (real seconds)
};

class LineHandler {
 public:
  virtual ~LineHandler() = default;
  virtual Reply Handle(std::string_view line) = 0;
};

/// A rig URL (DESIGN.md section 4): `sim:CONFIG.toml` (a virtual tunnel in
/// this process) or `tcp://HOST:PORT` with optional query `?timeout_s=T`
/// (default 30 s per request; connecting has the same timeout).
struct RigUrl {
  enum class Kind { kSim, kTcp };
  Kind kind = Kind::kSim;
  std::string config_path;  ///< kSim
  std::string host;         ///< kTcp
  int port = 0;
  double timeout_s = 30.0;
  std::string text;  ///< as given
};
/// Throws std::invalid_argument saying what is wrong with the URL.
RigUrl ParseRigUrl(const std::string& url);

/// Connects over TCP (IPv4 host name or address). Throws TransportError.
std::unique_ptr<RigTransport> ConnectTcp(const std::string& host, int port, double timeout_s);
/// Calls `handler` directly (no sockets); a dropped reply or a delay longer
/// than the timeout is a timeout, a close without answer a disconnect. The
/// handler must outlive the transport.
std::unique_ptr<RigTransport> ConnectInProcess(LineHandler* handler, double timeout_s,
                                               std::string description);

/// The typed client of protocol v1. Throws protocol::RigError for an
/// `"ok": false` reply, protocol::ProtocolError for a malformed reply and
/// TransportError; after a ProtocolError or TransportError the client is
/// broken and refuses every further request (so nothing, least of all a move,
/// is sent after a fault).
class RigClient {
 public:
  /// `token`: the rig's shared token, sent in hello (empty: none sent).
  explicit RigClient(std::unique_ptr<RigTransport> transport, std::string token = {});
  /// hello with protocol 1 (and the token); returns the rig's name.
  std::string Hello();
  protocol::Conditions GetConditions();
  void SetAlpha(double alpha_deg);
  /// Returns the rig time the move took, s. `straight`: all drives together
  /// along the straight line (only for a rig whose hello offered it).
  double Move(const RigCoordinates& target, bool straight = false);
  protocol::Reading Read();
  void Stop();

  bool broken() const { return broken_; }
  /// The rig's hello offered straight-line moves (false before Hello).
  bool straight_moves() const { return straight_moves_; }
  std::int64_t requests_sent() const { return requests_; }
  std::int64_t moves_sent() const { return moves_; }
  std::string Describe() const { return transport_->Describe(); }

 private:
  std::string Exchange(const protocol::Request& r);
  std::unique_ptr<RigTransport> transport_;
  std::string token_;
  bool broken_ = false;
  bool straight_moves_ = false;
  std::int64_t requests_ = 0;
  std::int64_t moves_ = 0;
};

/// Serves a LineHandler on a TCP port, one client at a time (the rig is one
/// machine): a second connection while one is active gets a `busy` error and
/// is closed. Lines longer than the protocol allows get one bad_request reply
/// and are discarded up to their newline; the connection stays up. Every
/// connection goes through a SessionGate (hello first, the token); a session
/// that ends without the client's leave (idle for `options.idle_timeout_s`,
/// hung up, unreachable) is made safe (the handler gets `stop`) and closed.
class RigServer {
 public:
  /// Binds and listens on host:port (port 0: an ephemeral port; "localhost"
  /// is 127.0.0.1). Throws std::runtime_error naming the address if that
  /// fails, std::invalid_argument for invalid options.
  RigServer(LineHandler* handler, const std::string& host = "127.0.0.1", int port = 0,
            SessionOptions options = {});
  ~RigServer();
  RigServer(const RigServer&) = delete;
  RigServer& operator=(const RigServer&) = delete;

  int port() const { return port_; }
  /// Serves until Stop(); returns then. Not re-entrant.
  void Serve();
  /// Makes Serve return; safe from another thread and from a signal handler.
  void Stop();

  std::int64_t connections() const { return connections_.load(); }
  std::int64_t lines() const { return lines_.load(); }
  std::int64_t oversized_lines() const { return oversized_.load(); }
  /// Connections closed for idleness.
  std::int64_t idle_closes() const { return idle_closes_.load(); }

 private:
  struct Client;  // one connection: socket, unread bytes, session, idle deadline
  /// Accepts a pending connection: the client, or `busy` if one is served.
  void Accept(Client& c);
  /// Answers every complete line in the client's buffer; false if Stop()
  /// came during a reply's delay.
  bool AnswerLines(Client& c);
  /// Makes the rig safe (the session's stop) and closes the connection.
  void EndSession(Client& c);

  LineHandler* handler_;
  SessionOptions options_;
  int listen_fd_ = -1;
  int stop_pipe_[2] = {-1, -1};
  int port_ = 0;
  std::atomic<std::int64_t> connections_{0};
  std::atomic<std::int64_t> lines_{0};
  std::atomic<std::int64_t> oversized_{0};
  std::atomic<std::int64_t> idle_closes_{0};
};

}  // namespace storesep::rig
