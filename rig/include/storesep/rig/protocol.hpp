#pragma once
// Rig protocol version 1 (DESIGN.md section 7; the full specification for
// implementers is docs/rig-protocol.md): newline-delimited JSON over TCP, one
// request line, one response line, at most 64 KiB a line. This header holds the
// message types and their encoding and decoding, shared by the client and the
// server so that the two cannot disagree.
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include "storesep/rig/json.hpp"
#include "storesep/rig/types.hpp"

namespace storesep::rig::protocol {

inline constexpr int kVersion = 1;
/// Longest line either side sends or accepts, newline excluded.
inline constexpr std::size_t kMaxLineBytes = 65536;

enum class ErrorCode {
  kLimit,       ///< a drive's travel limit (the move is refused, or a limit switch tripped)
  kGround,      ///< the store or sting touched the aircraft or a wall: the rig has stopped
  kEstop,       ///< emergency stop
  kBadRequest,  ///< the request is malformed, unknown or not allowed now
  kBusy,        ///< another client holds the rig
  kInternal,    ///< the rig failed in a way the client cannot fix
  kUnauthorized,  ///< hello without the rig's shared token, or a wrong one: the connection is closed
};
const char* ErrorCodeName(ErrorCode code);
std::optional<ErrorCode> ErrorCodeFromName(std::string_view name);

enum class Command { kHello, kConditions, kSetAlpha, kMove, kRead, kStop };
const char* CommandName(Command c);

struct Request {
  Command cmd = Command::kHello;
  int protocol = kVersion;  ///< hello
  /// hello: the rig's shared token (member "token"), if it has one.
  std::optional<std::string> token;
  double alpha_deg = 0.0;   ///< set_alpha
  RigCoordinates target;    ///< move
  /// move: all six drives together along the straight line in rig
  /// coordinates (member "path": "straight"), for a rig whose hello offers
  /// it; otherwise each drive independently at its own speed.
  bool straight = false;
};

/// Tunnel free stream and the aircraft model's angle of attack.
struct Conditions {
  double mach = 0.0;
  double q_psf = 0.0;
  double p_psf = 0.0;
  double T_R = 0.0;
  double alpha_deg = 0.0;
};

struct Flags {
  bool ground = false;
  bool estop = false;
  std::optional<Axis> limit;     ///< a drive at a limit switch
  bool touch = false;            ///< optional field: touch wire / optical sensor signals
  bool balance_dynamic = false;  ///< optional field: the balance's dynamic limit was exceeded
};

struct Reading {
  RigCoordinates position;  ///< as set (potentiometers)
  Loads6 balance;           ///< gross loads
  Flags flags;
  double elapsed_s = 0.0;  ///< optional field: data-acquisition time, rig seconds
};

/// A request the server cannot act on: what to answer (code and message).
class RequestError : public std::runtime_error {
 public:
  RequestError(ErrorCode code, const std::string& message)
      : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }

 private:
  ErrorCode code_;
};

/// A reply that is not a valid protocol v1 response (the client's view).
class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An `"ok": false` reply: the rig refused or failed.
class RigError : public std::runtime_error {
 public:
  RigError(ErrorCode code, const std::string& message, std::optional<Axis> axis = std::nullopt)
      : std::runtime_error(message), code_(code), axis_(axis) {}
  ErrorCode code() const { return code_; }
  std::optional<Axis> axis() const { return axis_; }

 private:
  ErrorCode code_;
  std::optional<Axis> axis_;
};

// Server side ----------------------------------------------------------------

/// Parses one request line (without its newline). Throws RequestError with
/// kBadRequest and a message saying what is wrong (not JSON, not an object,
/// unknown "cmd", a missing or non-finite field, ...). Unknown members are
/// ignored (forward compatibility).
Request ParseRequest(std::string_view line);

std::string EncodeError(ErrorCode code, const std::string& message,
                        std::optional<Axis> axis = std::nullopt);
std::string EncodeOk();
/// `straight_moves`: the rig moves all drives together along the straight
/// line when a move asks ("straight_moves": true in the reply).
std::string EncodeHello(const std::string& rig_name, bool straight_moves = false);
std::string EncodeConditions(const Conditions& c);
std::string EncodeMoved(double elapsed_s);
std::string EncodeReading(const Reading& r);

// Client side ----------------------------------------------------------------

std::string EncodeRequest(const Request& r);

/// Parses a reply: throws ProtocolError if it is not a JSON object with a
/// boolean "ok", RigError if "ok" is false; returns the object otherwise.
json::Value ParseReply(std::string_view line);
/// The rig name of a hello reply; ProtocolError if the protocol is not 1.
/// `straight_moves` (may be null) gets whether the rig offers straight-line
/// moves (an absent member: it does not).
std::string DecodeHello(std::string_view line, bool* straight_moves = nullptr);
Conditions DecodeConditions(std::string_view line);
/// elapsed_s of a move reply.
double DecodeMoved(std::string_view line);
Reading DecodeReading(std::string_view line);
void DecodeOk(std::string_view line);

std::optional<Axis> AxisFromName(std::string_view name);

}  // namespace storesep::rig::protocol
