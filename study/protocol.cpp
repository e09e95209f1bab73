#include "study/protocol.h"

#include <algorithm>
#include <sstream>

#include "core/config.h"

namespace valverl {

const char* const kNoTrainingSeed = "none";

std::string SeedProtocol::role(int seed) const {
  if (std::find(selection.begin(), selection.end(), seed) != selection.end()) return "selection";
  if (std::find(held_out.begin(), held_out.end(), seed) != held_out.end()) return "held-out";
  return "other";
}

nlohmann::json SeedProtocol::to_json() const {
  return {{"selection_seeds", selection}, {"held_out_seeds", held_out}};
}

std::vector<int> parse_seed_list(const std::string& text, const std::string& where) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string part;
  auto bad = [&] {
    return ConfigError(where + ": value '" + text +
                       "' is not a list of seeds (e.g. 0-4, 10-19 or 0,2,7; seeds in [0, "
                       "2147483647])");
  };
  auto number = [&](const std::string& s) {
    const auto first = s.find_first_not_of(' '), last = s.find_last_not_of(' ');
    if (first == std::string::npos) throw bad();
    const std::string t = s.substr(first, last - first + 1);
    if (t.find_first_not_of("0123456789") != std::string::npos || t.size() > 10) throw bad();
    const long long v = std::stoll(t);
    if (v > 2147483647LL) throw bad();
    return static_cast<int>(v);
  };
  while (std::getline(ss, part, ',')) {
    const auto dash = part.find('-');
    if (dash == std::string::npos) {
      out.push_back(number(part));
      continue;
    }
    const int lo = number(part.substr(0, dash)), hi = number(part.substr(dash + 1));
    if (hi < lo || hi - lo > 100000) throw bad();
    for (int k = lo; k <= hi; ++k) out.push_back(k);
  }
  if (out.empty()) throw bad();
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

std::string seed_list_text(std::vector<int> seeds) {
  std::sort(seeds.begin(), seeds.end());
  seeds.erase(std::unique(seeds.begin(), seeds.end()), seeds.end());
  std::string out;
  for (std::size_t i = 0; i < seeds.size();) {
    std::size_t j = i;
    while (j + 1 < seeds.size() && seeds[j + 1] == seeds[j] + 1) ++j;
    out += (out.empty() ? "" : ", ") + std::to_string(seeds[i]);
    if (j > i) out += "-" + std::to_string(seeds[j]);
    i = j + 1;
  }
  return out;
}

SeedProtocol make_protocol(const std::string& selection, const std::string& selection_where,
                           const std::string& held_out, const std::string& held_out_where) {
  SeedProtocol p;
  if (!selection.empty()) p.selection = parse_seed_list(selection, selection_where);
  if (!held_out.empty()) p.held_out = parse_seed_list(held_out, held_out_where);
  for (int s : p.selection)
    if (std::find(p.held_out.begin(), p.held_out.end(), s) != p.held_out.end())
      throw ConfigError(held_out_where + ": seed " + std::to_string(s) +
                        " is also a selection seed (" + seed_list_text(p.selection) +
                        "): held-out seeds are those nothing is chosen on");
  return p;
}

SeedProtocol manifest_protocol(const nlohmann::json& manifest) {
  SeedProtocol p;
  if (!manifest.contains("protocol")) return p;
  const auto& j = manifest["protocol"];
  p.selection = j.at("selection_seeds").get<std::vector<int>>();
  p.held_out = j.at("held_out_seeds").get<std::vector<int>>();
  return p;
}

std::string seed_set_text(const std::string& set, const std::vector<int>& seeds) {
  if (set == kNoTrainingSeed) return "no training seed";
  return set + " seeds " + seed_list_text(seeds);
}

}  // namespace valverl
