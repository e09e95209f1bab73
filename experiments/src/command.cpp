#include "experiments/src/command.h"

namespace valverl {
std::map<std::string, Command>& commands() {
  static std::map<std::string, Command> table;
  return table;
}
}  // namespace valverl
