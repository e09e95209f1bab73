#include "core/observation_names.h"

#include <utility>

namespace valverl::obs {

std::string output_lag(int k) { return "output[t-" + std::to_string(k) + "]"; }
std::string control_lag(int k) { return "control[t-" + std::to_string(k) + "]"; }
std::string control_channel(int j) {
  return j == 0 ? kControl : std::string(kControl) + "." + std::to_string(j);
}
std::string previous_control_of(int j) {
  return j == 0 ? kPreviousControl : std::string(kPreviousControl) + "." + std::to_string(j);
}
std::string control_lag_of(int j, int k) {
  return control_channel(j) + "[t-" + std::to_string(k) + "]";
}

std::string alias_of(const std::string& name) {
  static const std::pair<const char*, const char*> kPairs[] = {
      {"output", "angle"}, {"previous_output", "previous_angle"}, {"output[t-", "angle[t-"}};
  for (const auto& [generic, valve] : kPairs) {
    const std::string g = generic, v = valve;
    const bool prefix = g.back() == '-';  // a lag: the number follows
    if (prefix ? name.rfind(g, 0) == 0 : name == g) return v + name.substr(g.size());
    if (prefix ? name.rfind(v, 0) == 0 : name == v) return g + name.substr(v.size());
  }
  return "";
}

bool same_entries(const std::vector<std::string>& a, const std::vector<std::string>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i] && alias_of(a[i]) != b[i]) return false;
  return true;
}

}  // namespace valverl::obs
