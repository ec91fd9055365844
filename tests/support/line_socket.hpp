#pragma once
// A raw line client on 127.0.0.1:PORT for the rig server tests: it sends what
// no RigClient would (garbage, requests before hello) and reads reply lines.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <string>

namespace storesep::testing {

class LineSocket {
 public:
  explicit LineSocket(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~LineSocket() { close(fd_); }
  LineSocket(const LineSocket&) = delete;
  LineSocket& operator=(const LineSocket&) = delete;

  bool connected() const { return connected_; }
  /// Sends every byte (as far as the peer takes them).
  void Send(const std::string& bytes) {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return;
      sent += static_cast<std::size_t>(n);
    }
  }
  /// Sends `line` and a newline; the reply line, or "" if none within `timeout_s`.
  std::string Ask(const std::string& line, double timeout_s = 5.0) {
    Send(line + "\n");
    return Line(timeout_s);
  }
  /// The next line (without newline), or "" on close or after `timeout_s`.
  std::string Line(double timeout_s = 5.0) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (buf_.find('\n') == std::string::npos) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          end - std::chrono::steady_clock::now());
      pollfd p{fd_, POLLIN, 0};
      if (left.count() <= 0 || poll(&p, 1, static_cast<int>(left.count())) <= 0) return "";
      char b[4096];
      const ssize_t n = recv(fd_, b, sizeof b, 0);
      if (n <= 0) {
        closed_ = true;
        return "";
      }
      buf_.append(b, static_cast<std::size_t>(n));
    }
    const auto nl = buf_.find('\n');
    std::string l = buf_.substr(0, nl);
    buf_.erase(0, nl + 1);
    return l;
  }
  /// Whether the server has closed the connection (waits up to `timeout_s`).
  bool ClosedByServer(double timeout_s = 5.0) {
    if (!closed_) Line(timeout_s);
    return closed_;
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
  bool closed_ = false;
  std::string buf_;
};

}  // namespace storesep::testing
