#pragma once
// What every subcommand shares (DESIGN.md section 4): the exit codes, the
// bad-input message, and a progress line on a terminal (stderr, only if it is
// one) for work longer than a second: "\r  t = 0.412 of 1.000 s".
#include <fmt/core.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace storesep::apps {

inline constexpr int kExitOk = 0;
inline constexpr int kExitAbnormal = 1;  ///< the run ended abnormally (diverged, rig fault, aborted)
inline constexpr int kExitBadInput = 2;  ///< bad input or usage

/// Prints "storesep: WHAT" to stderr; returns kExitBadInput.
inline int BadInput(const std::string& what) {
  std::fprintf(stderr, "storesep: %s\n", what.c_str());
  return kExitBadInput;
}

class Progress {
 public:
  /// `format` takes (done, total), e.g. "t = {:.3f} of {:.3f} s".
  explicit Progress(std::string format = "t = {:.3f} of {:.3f} s")
      : format_(std::move(format)),
        start_(std::chrono::steady_clock::now()),
        tty_(isatty(STDERR_FILENO) == 1) {}
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void operator()(double done, double total) {
    if (!tty_) return;
    const auto now = std::chrono::steady_clock::now();
    if (now - start_ < std::chrono::seconds(1) || now - last_ < std::chrono::milliseconds(100)) {
      return;
    }
    last_ = now;
    shown_ = true;
    std::fprintf(stderr, "\r  %s   ", fmt::format(fmt::runtime(format_), done, total).c_str());
  }
  ~Progress() {
    if (shown_) std::fputc('\n', stderr);
  }

 private:
  std::string format_;
  std::chrono::steady_clock::time_point start_, last_{};
  bool tty_;
  bool shown_ = false;
};

}  // namespace storesep::apps
