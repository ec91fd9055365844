#pragma once
// Runs the storesep program (STORESEP_EXE, set by tests/CMakeLists.txt for
// the end-to-end tests) and captures what it prints.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace storesep::testing {

struct CliResult {
  int exit_code = -1;  ///< -1 if it did not exit normally
  std::string output;  ///< stdout and stderr together
};

inline CliResult Storesep(const std::string& args) {
  const std::string cmd = std::string(STORESEP_EXE) + " " + args + " 2>&1";
  CliResult r;
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe)) r.output += buf.data();
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace storesep::testing
