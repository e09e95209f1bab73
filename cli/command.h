// `valverl <command>`: each subcommand is one source file with one registration line,
//
//   VALVERL_COMMAND(identify, "Identify the ARX model of a valve from a PRBS", run_identify);
//
// A command returns its exit code; a ConfigError escaping it is printed and exits 2.
#pragma once

#include <functional>
#include <map>
#include <string>

namespace valverl {

struct Command {
  std::string summary;
  std::function<int(int argc, char** argv)> run;
};

std::map<std::string, Command>& commands();

// Runs `valverl argv[0] argv[1..]` in this process: the command's exit code, or the error
// printed and its code (ConfigError and option errors 2, a valve fault 3, others 1).
int run_command(int argc, char** argv);

#define VALVERL_COMMAND(name, summary, fn)                    \
  static const bool valverl_command_##name [[maybe_unused]] = \
      (::valverl::commands()[#name] = ::valverl::Command{summary, fn}, true)

}  // namespace valverl
