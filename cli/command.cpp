#include "cli/command.h"

#include <cxxopts.hpp>
#include <iostream>

#include "core/config.h"
#include "envs/valve_backend.h"

namespace valverl {
std::map<std::string, Command>& commands() {
  static std::map<std::string, Command> table;
  return table;
}

int run_command(int argc, char** argv) {
  auto it = commands().find(argv[0]);
  if (it == commands().end()) {
    std::cerr << "valverl: unknown command '" << argv[0] << "'\n";
    return 2;
  }
  try {
    return it->second.run(argc, argv);
  } catch (const ConfigError& e) {
    std::cerr << "valverl " << argv[0] << ": error: " << e.what() << "\n";
    return 2;
  } catch (const cxxopts::exceptions::exception& e) {
    std::cerr << "valverl " << argv[0] << ": error: " << e.what() << "\n";
    return 2;
  } catch (const BackendError& e) {
    std::cerr << "valverl " << argv[0] << ": valve fault: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    std::cerr << "valverl " << argv[0] << ": error: " << e.what() << "\n";
    return 1;
  }
}
}  // namespace valverl
