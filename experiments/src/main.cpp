// valverl: deep RL for the throttle valve. `valverl --help` lists the commands.
#include <cstdio>
#include <cstring>
#include <iostream>

#include "cli/command.h"
#include "core/version.h"

namespace {
void usage() {
  std::cout
      << "valverl " << valverl::kVersion << " (" << valverl::git_describe()
      << "): deep RL for throttle valves\n\nUsage: valverl <command> [options]\n\nCommands:\n";
  for (const auto& [name, cmd] : valverl::commands())
    std::printf("  %-12s %s\n", name.c_str(), cmd.summary.c_str());
  std::cout << "\n`valverl <command> --help` describes a command's options.\n";
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage();
    return argc < 2 ? 1 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    std::cout << "valverl " << valverl::kVersion << " (" << valverl::git_describe() << ")\n";
    return 0;
  }
  if (!valverl::commands().count(argv[1])) {
    std::cerr << "valverl: unknown command '" << argv[1] << "'\n\n";
    usage();
    return 2;
  }
  return valverl::run_command(argc - 1, argv + 1);
}
