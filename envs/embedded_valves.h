#pragma once
#include <map>
#include <string>
namespace valverl {
// {valve name -> contents of envs/valves/<name>.yaml}, generated at build time.
const std::map<std::string, std::string>& embedded_valves();
}  // namespace valverl
