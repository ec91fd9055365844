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
    if (Due()) Show(fmt::format(fmt::runtime(format_), done, total));
  }
  /// The line `text` in place of the last one, if one is due (after the
  /// first second, at most ten a second).
  void operator()(const std::string& text) {
    if (Due()) Show(text);
  }
  /// Ends the line (before anything else is printed).
  void Done() {
    if (shown_) std::fputc('\n', stderr);
    shown_ = false;
  }
  ~Progress() { Done(); }

 private:
  bool Due() {
    if (!tty_) return false;
    const auto now = std::chrono::steady_clock::now();
    if (now - start_ < std::chrono::seconds(1) || now - last_ < std::chrono::milliseconds(100)) {
      return false;
    }
    last_ = now;
    return true;
  }
  void Show(const std::string& text) {
    shown_ = true;
    std::fprintf(stderr, "\r  %s   ", text.c_str());
  }

  std::string format_;
  std::chrono::steady_clock::time_point start_, last_{};
  bool tty_;
  bool shown_ = false;
};

}  // namespace storesep::apps
