#pragma once
// The rules of a session on a rig server (docs/rig-protocol.md sections 3.1
// and 5): hello first, an optional shared token in hello compared in constant
// time, an idle timeout after which the rig is stopped and freed, and which
// addresses count as loopback. RigServer applies them to every connection.
#include <cstddef>
#include <string>
#include <string_view>

namespace storesep::rig {

class LineHandler;  // transport.hpp, which includes this header
struct Reply;

/// The environment variable holding the shared token (server and client).
inline constexpr const char* kTokenEnvironmentVariable = "STORESEP_RIG_TOKEN";
/// Longest token accepted, bytes (it travels in one protocol line).
inline constexpr std::size_t kMaxTokenBytes = 1024;

/// What RigServer enforces on each connection.
struct SessionOptions {
  /// Real seconds a connection may stay without a complete request line
  /// before the server stops the rig (if a session was open) and closes it,
  /// so that the next client is served. Counted from the accept or the last
  /// request line; bytes without a newline do not reset it.
  double idle_timeout_s = 60.0;
  /// The shared token every hello must carry (member "token"); empty: none
  /// required, and a token a client sends is ignored.
  std::string token;

  /// Throws std::invalid_argument naming --idle-timeout if it is not a
  /// positive finite number of seconds.
  void Validate() const;
};

/// True if `given` equals `expected`. Constant time: every byte up to the
/// longer length is compared and the length difference folded in, so the
/// time depends on the lengths only, never on where the first difference is.
bool TokensEqual(std::string_view expected, std::string_view given);

/// 127.0.0.0/8 as a dotted quad, "::1" or "localhost".
bool IsLoopbackHost(std::string_view host);

/// The shared token: the first line of `token_file` if it is not empty, else
/// the environment variable STORESEP_RIG_TOKEN (unset or empty: no token).
/// Throws std::invalid_argument naming --token-file (or the variable) for a
/// file that is not a readable regular file, an empty token, one longer than
/// kMaxTokenBytes or one holding a control character.
std::string ResolveToken(const std::string& token_file);

/// One connection's session in front of a LineHandler. Before a successful
/// hello only hello reaches the handler: any other well-formed request is
/// answered `bad_request` (nothing moves), a malformed line goes to the
/// handler as always (its answer is bad_request), a hello without the right
/// token is answered `unauthorized` and the connection closed.
class SessionGate {
 public:
  /// `handler` must outlive the gate.
  SessionGate(LineHandler* handler, const SessionOptions& options);
  Reply Handle(std::string_view line);
  /// A hello has been answered "ok": true on this connection.
  bool open() const { return open_; }
  /// The session ends without the client's leave (idle, hung up): sends the
  /// handler `stop` if it was open (before hello nothing can have moved).
  void MakeSafe();

 private:
  LineHandler* handler_;
  const SessionOptions& options_;
  bool open_ = false;
};

}  // namespace storesep::rig
