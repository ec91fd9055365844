#pragma once
// A child process (the storesep program in the end-to-end tests) with its
// stdout, and if asked its stderr, on a pipe; killed and reaped when it goes
// out of scope.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <vector>

extern char** environ;

namespace storesep::testing {

/// A child process with its stdout (and, if asked, its stderr) on a pipe.
class Child {
 public:
  explicit Child(const std::vector<std::string>& argv, bool with_stderr = false) {
    int out[2];
    if (pipe(out) != 0) return;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], STDOUT_FILENO);
    if (with_stderr) posix_spawn_file_actions_adddup2(&fa, out[1], STDERR_FILENO);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    if (posix_spawn(&pid_, argv[0].c_str(), &fa, nullptr, args.data(), environ) != 0) pid_ = -1;
    posix_spawn_file_actions_destroy(&fa);
    close(out[1]);
    fd_ = out[0];
  }
  ~Child() {
    if (pid_ > 0 && !reaped_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (fd_ >= 0) close(fd_);
  }
  /// Reads stdout until `needle` appears or `timeout_s` passes.
  std::string ReadUntil(const std::string& needle, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (out_.find(needle) == std::string::npos && std::chrono::steady_clock::now() < end) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) > 0) {
        char b[4096];
        const ssize_t n = read(fd_, b, sizeof b);
        if (n <= 0) break;
        out_.append(b, static_cast<std::size_t>(n));
      }
    }
    return out_;
  }
  /// Sends `sig` and waits; the exit code, or -signal (the exit code if it
  /// had exited already).
  int Stop(int sig) {
    if (!reaped_) {
      kill(pid_, sig);
      waitpid(pid_, &status_, 0);
      reaped_ = true;
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -WTERMSIG(status_);
  }
  /// True once the child has exited (it is reaped then).
  bool Exited() {
    if (!reaped_ && waitpid(pid_, &status_, WNOHANG) == pid_) reaped_ = true;
    return reaped_;
  }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int fd_ = -1;
  bool reaped_ = false;
  int status_ = 0;
  std::string out_;
};

}  // namespace storesep::testing
