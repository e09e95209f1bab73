// Runs the real valverl binary, as a user would, for the command-line tests.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace valverl::testing {

struct CliOutput {
  int code;
  std::string text;  // stdout and stderr
};

// `args` after "valverl"; a `prefix` (e.g. "mpirun -n 2") goes before the binary.
inline CliOutput run_valverl(const std::string& args, const std::string& prefix = "") {
  const std::string cmd = prefix + (prefix.empty() ? "" : " ") + std::string(VALVERL_BINARY_DIR) +
                          "/experiments/valverl " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string text;
  std::array<char, 4096> buf;
  while (std::size_t n = fread(buf.data(), 1, buf.size(), p)) text.append(buf.data(), n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text};
}

}  // namespace valverl::testing
