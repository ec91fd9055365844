// Session rules of the rig server: docs/rig-protocol.md sections 3.1 and 5.
#include "storesep/rig/session_rules.hpp"

#include <arpa/inet.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "storesep/rig/protocol.hpp"
#include "storesep/rig/transport.hpp"

namespace storesep::rig {

void SessionOptions::Validate() const {
  if (!(idle_timeout_s > 0.0) || !std::isfinite(idle_timeout_s)) {
    throw std::invalid_argument(fmt::format(
        "--idle-timeout {:.6g}: expected a positive number of seconds", idle_timeout_s));
  }
}

bool TokensEqual(std::string_view expected, std::string_view given) {
  const std::size_t n = std::max(expected.size(), given.size());
  unsigned diff = expected.size() == given.size() ? 0u : 1u;
  for (std::size_t i = 0; i < n; ++i) {
    const auto a = static_cast<unsigned char>(i < expected.size() ? expected[i] : 0);
    const auto b = static_cast<unsigned char>(i < given.size() ? given[i] : 0);
    diff |= static_cast<unsigned>(a ^ b);
  }
  return diff == 0u;
}

bool IsLoopbackHost(std::string_view host) {
  if (host == "localhost" || host == "::1") return true;
  in_addr a{};
  const std::string text(host);
  if (inet_pton(AF_INET, text.c_str(), &a) != 1) return false;
  return (ntohl(a.s_addr) >> 24) == 127u;
}

namespace {

/// Refuses what cannot be a token; `source` names where it came from.
std::string CheckedToken(std::string token, const std::string& source) {
  if (token.empty()) {
    throw std::invalid_argument(
        fmt::format("{}: the token is empty (expected the shared token on the first line)", source));
  }
  if (token.size() > kMaxTokenBytes) {
    throw std::invalid_argument(
        fmt::format("{}: the token is {} bytes; at most {}", source, token.size(), kMaxTokenBytes));
  }
  if (std::any_of(token.begin(), token.end(),
                  [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; })) {
    throw std::invalid_argument(
        fmt::format("{}: the token holds a control character (expected one line of text)", source));
  }
  return token;
}

std::string ReadTokenFile(const std::string& path) {
  const std::string source = fmt::format("--token-file {}", path);
  std::error_code ec;
  // A FIFO or a device would block or never end: only a regular file.
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::invalid_argument(fmt::format("{}: not a regular file", source));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument(fmt::format("{}: cannot be read", source));
  std::string text;
  std::getline(in, text);
  if (!text.empty() && text.back() == '\r') text.pop_back();
  return CheckedToken(std::move(text), source);
}

}  // namespace

std::string ResolveToken(const std::string& token_file) {
  if (!token_file.empty()) return ReadTokenFile(token_file);
  const char* env = std::getenv(kTokenEnvironmentVariable);
  if (!env || !*env) return {};
  return CheckedToken(env, kTokenEnvironmentVariable);
}

SessionGate::SessionGate(LineHandler* handler, const SessionOptions& options)
    : handler_(handler), options_(options) {}

Reply SessionGate::Handle(std::string_view line) {
  if (open_) return handler_->Handle(line);
  protocol::Request request;
  try {
    request = protocol::ParseRequest(line);
  } catch (const protocol::RequestError&) {
    return handler_->Handle(line);  // the handler answers malformed lines as it always has
  }
  if (request.cmd != protocol::Command::kHello) {
    return Reply{protocol::EncodeError(
                     protocol::ErrorCode::kBadRequest,
                     fmt::format("\"{}\" before \"hello\": a session opens with hello "
                                 "(docs/rig-protocol.md section 3.1); nothing was done",
                                 protocol::CommandName(request.cmd))),
                 false, 0.0};
  }
  if (!options_.token.empty() && !TokensEqual(options_.token, request.token.value_or(""))) {
    return Reply{protocol::EncodeError(protocol::ErrorCode::kUnauthorized,
                                       request.token
                                           ? "wrong token; the connection is closed"
                                           : "this rig needs the shared token in hello "
                                             "(\"token\"); the connection is closed"),
                 true, 0.0};
  }
  Reply reply = handler_->Handle(line);
  if (reply.line) {
    try {
      protocol::ParseReply(*reply.line);
      open_ = true;
    } catch (const std::exception&) {
      open_ = false;  // refused (e.g. a protocol it does not speak): still no session
    }
  }
  return reply;
}

void SessionGate::MakeSafe() {
  if (!open_) return;
  protocol::Request stop;
  stop.cmd = protocol::Command::kStop;
  handler_->Handle(protocol::EncodeRequest(stop));
  open_ = false;
}

}  // namespace storesep::rig
