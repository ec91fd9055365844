// Protocol v1 transports: TCP client with timeouts, in-process client, and the
// loopback server. Wire format: docs/rig-protocol.md.
#include "storesep/rig/transport.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

namespace storesep::rig {

using protocol::kMaxLineBytes;

RigUrl ParseRigUrl(const std::string& url) {
  RigUrl u;
  u.text = url;
  if (url.rfind("sim:", 0) == 0) {
    u.kind = RigUrl::Kind::kSim;
    u.config_path = url.substr(4);
    if (u.config_path.empty()) {
      throw std::invalid_argument(
          fmt::format("rig URL '{}': sim: needs a virtual-tunnel file, sim:CONFIG.toml", url));
    }
    return u;
  }
  if (url.rfind("tcp://", 0) != 0) {
    throw std::invalid_argument(
        fmt::format("rig URL '{}': expected sim:CONFIG.toml or tcp://HOST:PORT", url));
  }
  u.kind = RigUrl::Kind::kTcp;
  std::string rest = url.substr(6);
  if (const auto q = rest.find('?'); q != std::string::npos) {
    const std::string query = rest.substr(q + 1);
    rest = rest.substr(0, q);
    const std::string key = "timeout_s=";
    if (query.rfind(key, 0) != 0) {
      throw std::invalid_argument(
          fmt::format("rig URL '{}': the only query is ?timeout_s=SECONDS", url));
    }
    const std::string value = query.substr(key.size());
    double t = 0.0;
    const auto [p, ec] = std::from_chars(value.data(), value.data() + value.size(), t);
    if (ec != std::errc() || p != value.data() + value.size() || !(t > 0.0) || !std::isfinite(t)) {
      throw std::invalid_argument(
          fmt::format("rig URL '{}': timeout_s must be a positive number", url));
    }
    u.timeout_s = t;
  }
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    throw std::invalid_argument(fmt::format("rig URL '{}': expected tcp://HOST:PORT", url));
  }
  u.host = rest.substr(0, colon);
  const std::string port = rest.substr(colon + 1);
  int p = 0;
  const auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), p);
  if (ec != std::errc() || ptr != port.data() + port.size() || p < 1 || p > 65535) {
    throw std::invalid_argument(fmt::format("rig URL '{}': port must be 1..65535", url));
  }
  u.port = p;
  return u;
}

namespace {

using Clock = std::chrono::steady_clock;

int RemainingMs(Clock::time_point deadline) {
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(std::min<long long>(left, 1 << 30));
}

void SetNonBlocking(int fd) {
  const int flags = fcntl(fd, F_GETFL, 0);
  if (flags >= 0) fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

class TcpTransport final : public RigTransport {
 public:
  TcpTransport(const std::string& host, int port, double timeout_s)
      : timeout_(timeout_s), description_(fmt::format("tcp://{}:{}", host, port)) {
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* res = nullptr;
    const std::string port_text = std::to_string(port);
    if (const int rc = getaddrinfo(host.c_str(), port_text.c_str(), &hints, &res);
        rc != 0 || !res) {
      throw TransportError(
          TransportError::Kind::kConnect,
          fmt::format("rig {}: cannot resolve host: {}", description_, gai_strerror(rc)));
    }
    fd_ = socket(res->ai_family, res->ai_socktype, res->ai_protocol);
    if (fd_ < 0) {
      freeaddrinfo(res);
      throw TransportError(TransportError::Kind::kConnect,
                           fmt::format("rig {}: socket: {}", description_, std::strerror(errno)));
    }
    SetNonBlocking(fd_);
    const int one = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    const int rc = connect(fd_, res->ai_addr, res->ai_addrlen);
    freeaddrinfo(res);
    if (rc < 0 && errno != EINPROGRESS) {
      const std::string why = std::strerror(errno);
      Close();
      throw TransportError(TransportError::Kind::kConnect,
                           fmt::format("rig {}: cannot connect: {}", description_, why));
    }
    if (rc < 0) {
      pollfd p{fd_, POLLOUT, 0};
      const int n = poll(&p, 1, static_cast<int>(timeout_ * 1000.0));
      int err = 0;
      socklen_t len = sizeof err;
      if (n <= 0 || getsockopt(fd_, SOL_SOCKET, SO_ERROR, &err, &len) < 0 || err != 0) {
        const std::string why = n == 0 ? "timed out" : std::strerror(err ? err : errno);
        Close();
        throw TransportError(
            n == 0 ? TransportError::Kind::kTimeout : TransportError::Kind::kConnect,
            fmt::format("rig {}: cannot connect: {}", description_, why));
      }
    }
  }
  ~TcpTransport() override { Close(); }

  std::string Exchange(const std::string& request_line) override {
    if (fd_ < 0)
      throw TransportError(TransportError::Kind::kDisconnected, description_ + ": not connected");
    const auto deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(timeout_));
    std::string out = request_line;
    out.push_back('\n');
    std::size_t sent = 0;
    while (sent < out.size()) {
      const ssize_t n = send(fd_, out.data() + sent, out.size() - sent, MSG_NOSIGNAL);
      if (n > 0) {
        sent += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
        pollfd p{fd_, POLLOUT, 0};
        if (poll(&p, 1, RemainingMs(deadline)) <= 0)
          Fail(TransportError::Kind::kTimeout, "timed out sending");
        continue;
      }
      Fail(TransportError::Kind::kDisconnected,
           fmt::format("connection lost sending: {}", std::strerror(errno)));
    }
    for (;;) {
      if (const auto nl = buffer_.find('\n'); nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.size() > kMaxLineBytes)
          Fail(TransportError::Kind::kOversized, "reply line too long");
        return line;
      }
      if (buffer_.size() > kMaxLineBytes) {
        Fail(TransportError::Kind::kOversized,
             fmt::format("reply longer than {} bytes without a newline", kMaxLineBytes));
      }
      pollfd p{fd_, POLLIN, 0};
      const int ready = poll(&p, 1, RemainingMs(deadline));
      if (ready == 0) {
        Fail(TransportError::Kind::kTimeout, fmt::format("no reply within {:.3g} s (request {})",
                                                         timeout_, request_line.substr(0, 80)));
      }
      if (ready < 0 && errno == EINTR) continue;
      char chunk[4096];
      const ssize_t n = recv(fd_, chunk, sizeof chunk, 0);
      if (n > 0) {
        buffer_.append(chunk, static_cast<std::size_t>(n));
      } else if (n == 0) {
        Fail(TransportError::Kind::kDisconnected, "the rig closed the connection");
      } else if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        Fail(TransportError::Kind::kDisconnected,
             fmt::format("connection lost: {}", std::strerror(errno)));
      }
    }
  }

  std::string Describe() const override { return description_; }

 private:
  [[noreturn]] void Fail(TransportError::Kind kind, const std::string& what) {
    Close();
    throw TransportError(kind, fmt::format("rig {}: {}", description_, what));
  }
  void Close() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }

  int fd_ = -1;
  double timeout_;
  std::string description_;
  std::string buffer_;
};

class InProcessTransport final : public RigTransport {
 public:
  InProcessTransport(LineHandler* handler, double timeout_s, std::string description)
      : handler_(handler), timeout_(timeout_s), description_(std::move(description)) {}

  std::string Exchange(const std::string& request_line) override {
    if (closed_)
      throw TransportError(TransportError::Kind::kDisconnected,
                           description_ + ": connection closed");
    const Reply r = handler_->Handle(request_line);
    if (r.close && !r.line) {
      closed_ = true;
      throw TransportError(TransportError::Kind::kDisconnected,
                           fmt::format("rig {}: the rig closed the connection", description_));
    }
    if (!r.line || r.delay_s > timeout_) {
      closed_ = true;
      throw TransportError(TransportError::Kind::kTimeout,
                           fmt::format("rig {}: no reply within {:.3g} s (request {})",
                                       description_, timeout_, request_line.substr(0, 80)));
    }
    if (r.line->size() > kMaxLineBytes) {
      closed_ = true;
      throw TransportError(TransportError::Kind::kOversized,
                           description_ + ": reply line too long");
    }
    if (r.close) closed_ = true;
    return *r.line;
  }
  std::string Describe() const override { return description_; }

 private:
  LineHandler* handler_;
  double timeout_;
  std::string description_;
  bool closed_ = false;
};

}  // namespace

std::unique_ptr<RigTransport> ConnectTcp(const std::string& host, int port, double timeout_s) {
  return std::make_unique<TcpTransport>(host, port, timeout_s);
}

std::unique_ptr<RigTransport> ConnectInProcess(LineHandler* handler, double timeout_s,
                                               std::string description) {
  return std::make_unique<InProcessTransport>(handler, timeout_s, std::move(description));
}

// ---------------------------------------------------------------------------

RigClient::RigClient(std::unique_ptr<RigTransport> transport, std::string token)
    : transport_(std::move(transport)), token_(std::move(token)) {}

std::string RigClient::Exchange(const protocol::Request& r) {
  if (broken_) {
    throw TransportError(TransportError::Kind::kDisconnected,
                         fmt::format("rig {}: not sending '{}': the connection failed earlier",
                                     Describe(), protocol::CommandName(r.cmd)));
  }
  ++requests_;
  if (r.cmd == protocol::Command::kMove) ++moves_;
  try {
    return transport_->Exchange(protocol::EncodeRequest(r));
  } catch (const TransportError&) {
    broken_ = true;
    throw;
  }
}

namespace {
template <typename Fn>
auto Decoding(bool* broken, Fn&& fn) {
  try {
    return fn();
  } catch (const protocol::ProtocolError&) {
    *broken = true;
    throw;
  }
}
}  // namespace

std::string RigClient::Hello() {
  protocol::Request r;
  r.cmd = protocol::Command::kHello;
  if (!token_.empty()) r.token = token_;
  const std::string line = Exchange(r);
  return Decoding(&broken_, [&] { return protocol::DecodeHello(line, &straight_moves_); });
}

protocol::Conditions RigClient::GetConditions() {
  protocol::Request r;
  r.cmd = protocol::Command::kConditions;
  const std::string line = Exchange(r);
  return Decoding(&broken_, [&] { return protocol::DecodeConditions(line); });
}

void RigClient::SetAlpha(double alpha_deg) {
  protocol::Request r;
  r.cmd = protocol::Command::kSetAlpha;
  r.alpha_deg = alpha_deg;
  const std::string line = Exchange(r);
  Decoding(&broken_, [&] {
    protocol::DecodeOk(line);
    return 0;
  });
}

double RigClient::Move(const RigCoordinates& target, bool straight) {
  protocol::Request r;
  r.cmd = protocol::Command::kMove;
  r.target = target;
  r.straight = straight;
  const std::string line = Exchange(r);
  return Decoding(&broken_, [&] { return protocol::DecodeMoved(line); });
}

protocol::Reading RigClient::Read() {
  protocol::Request r;
  r.cmd = protocol::Command::kRead;
  const std::string line = Exchange(r);
  return Decoding(&broken_, [&] { return protocol::DecodeReading(line); });
}

void RigClient::Stop() {
  protocol::Request r;
  r.cmd = protocol::Command::kStop;
  const std::string line = Exchange(r);
  Decoding(&broken_, [&] {
    protocol::DecodeOk(line);
    return 0;
  });
}

// ---------------------------------------------------------------------------
// Server.

RigServer::RigServer(LineHandler* handler, const std::string& host, int port,
                     SessionOptions options)
    : handler_(handler), options_(std::move(options)) {
  options_.Validate();
  const std::string address = host == "localhost" ? "127.0.0.1" : host;
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  if (listen_fd_ < 0)
    throw std::runtime_error(fmt::format("rigd: socket: {}", std::strerror(errno)));
  const int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<std::uint16_t>(port));
  if (inet_pton(AF_INET, address.c_str(), &addr.sin_addr) != 1) {
    close(listen_fd_);
    throw std::runtime_error(fmt::format("rigd: '{}' is not an IPv4 address", host));
  }
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0 ||
      listen(listen_fd_, 8) < 0) {
    const std::string why = std::strerror(errno);
    close(listen_fd_);
    throw std::runtime_error(fmt::format("rigd: cannot listen on {}:{}: {}", host, port, why));
  }
  socklen_t len = sizeof addr;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  if (pipe(stop_pipe_) < 0) {
    close(listen_fd_);
    throw std::runtime_error(fmt::format("rigd: pipe: {}", std::strerror(errno)));
  }
  SetNonBlocking(stop_pipe_[0]);
  SetNonBlocking(stop_pipe_[1]);
}

RigServer::~RigServer() {
  if (listen_fd_ >= 0) close(listen_fd_);
  if (stop_pipe_[0] >= 0) close(stop_pipe_[0]);
  if (stop_pipe_[1] >= 0) close(stop_pipe_[1]);
}

void RigServer::Stop() {
  const char b = 1;
  [[maybe_unused]] const ssize_t n = write(stop_pipe_[1], &b, 1);
}

namespace {

/// Sends all of `data` (blocking, bounded by a send timeout); false if the client went away.
bool SendAll(int fd, const std::string& data) {
  std::size_t sent = 0;
  while (sent < data.size()) {
    const ssize_t n = send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      return false;
    }
  }
  return true;
}

}  // namespace

struct RigServer::Client {
  int fd = -1;
  std::string buffer;
  bool discarding = false;  // inside an oversized line, up to its newline
  std::optional<SessionGate> gate;
  Clock::time_point idle_deadline;

  bool connected() const { return fd >= 0; }
  void Close() {
    if (fd >= 0) close(fd);
    fd = -1;
    buffer.clear();
    discarding = false;
    gate.reset();
  }
  void RestartIdle(double idle_timeout_s) {
    idle_deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(idle_timeout_s));
  }
};

void RigServer::Accept(Client& c) {
  // A client that has hung up does not make the next one busy.
  if (c.connected()) {
    char peek;
    const ssize_t p = recv(c.fd, &peek, 1, MSG_PEEK | MSG_DONTWAIT);
    if (p == 0 || (p < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR))
      EndSession(c);
  }
  const int fd = accept(listen_fd_, nullptr, nullptr);
  if (fd < 0) return;
  timeval tv{5, 0};
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  if (c.connected()) {
    SendAll(fd, protocol::EncodeError(protocol::ErrorCode::kBusy,
                                      "another client holds the rig; try again when it is done") +
                    "\n");
    close(fd);
    return;
  }
  c.fd = fd;
  c.gate.emplace(handler_, options_);
  c.RestartIdle(options_.idle_timeout_s);
  ++connections_;
}

void RigServer::EndSession(Client& c) {
  try {
    if (c.gate) c.gate->MakeSafe();
  } catch (const std::exception&) {
    // The connection goes either way; nobody is left to tell of the failure.
  }
  c.Close();
}

bool RigServer::AnswerLines(Client& c) {
  while (c.connected()) {
    const auto nl = c.buffer.find('\n');
    if (nl == std::string::npos) {
      if (!c.discarding && c.buffer.size() > kMaxLineBytes) {
        ++oversized_;
        ++lines_;
        c.discarding = true;
        if (!SendAll(c.fd, protocol::EncodeError(
                               protocol::ErrorCode::kBadRequest,
                               fmt::format("line longer than {} bytes; discarded up to its newline",
                                           kMaxLineBytes)) +
                               "\n")) {
          EndSession(c);
        }
      }
      if (c.discarding) c.buffer.clear();
      return true;
    }
    std::string line = c.buffer.substr(0, nl);
    c.buffer.erase(0, nl + 1);
    if (c.discarding) {  // the tail of an oversized line: already answered
      c.discarding = false;
      continue;
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
    ++lines_;
    Reply reply;
    if (line.size() > kMaxLineBytes) {
      ++oversized_;
      reply.line = protocol::EncodeError(protocol::ErrorCode::kBadRequest,
                                         fmt::format("line longer than {} bytes", kMaxLineBytes));
    } else {
      try {
        reply = c.gate->Handle(line);
      } catch (const std::exception& e) {
        reply = Reply{protocol::EncodeError(protocol::ErrorCode::kInternal, e.what()), false, 0.0};
      }
    }
    if (reply.delay_s > 0.0) {
      pollfd p{stop_pipe_[0], POLLIN, 0};
      if (poll(&p, 1, static_cast<int>(reply.delay_s * 1000.0)) > 0) return false;
    }
    if (reply.line && !SendAll(c.fd, *reply.line + "\n")) {
      EndSession(c);
      return true;
    }
    if (reply.close) {  // the handler's choice (a refused hello, an injected fault): no stop
      c.Close();
      return true;
    }
    c.RestartIdle(options_.idle_timeout_s);
  }
  return true;
}

void RigServer::Serve() {
  Client c;
  for (;;) {
    pollfd fds[3] = {{stop_pipe_[0], POLLIN, 0}, {listen_fd_, POLLIN, 0}, {c.fd, POLLIN, 0}};
    const nfds_t n = c.connected() ? 3 : 2;
    if (poll(fds, n, c.connected() ? RemainingMs(c.idle_deadline) : -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    if (fds[0].revents & POLLIN) break;
    if (c.connected() && Clock::now() >= c.idle_deadline) {
      ++idle_closes_;
      EndSession(c);
      continue;
    }
    const std::int64_t served = connections_.load();
    if (fds[1].revents & POLLIN) Accept(c);
    // fds[2] was polled for the previous client if one was just accepted.
    if (connections_.load() != served) continue;
    if (!c.connected() || !(fds[2].revents & (POLLIN | POLLHUP | POLLERR))) continue;
    char chunk[8192];
    const ssize_t got = recv(c.fd, chunk, sizeof chunk, 0);
    if (got <= 0) {
      if (got < 0 && errno == EINTR) continue;
      EndSession(c);
      continue;
    }
    c.buffer.append(chunk, static_cast<std::size_t>(got));
    if (!AnswerLines(c)) break;
  }
  c.Close();
}

}  // namespace storesep::rig
