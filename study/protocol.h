// The study's seed protocol: configurations are chosen on the selection seeds and reported on
// the held-out seeds, which nothing is chosen on. Every row of `valverl stats` and `report`
// pools the training seeds of one set only and says which.
//
//   selection_seeds: 0-4      # in a sweep file, or valverl stats/report --selection-seeds
//   held_out_seeds: 10-19     #                       --held-out-seeds
//
// A seed in neither is "other"; a controller evaluated without training (the PI, the oracle)
// has no training seed: its rows are "none" and stand beside every set.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace valverl {

struct SeedProtocol {
  std::vector<int> selection{0, 1, 2, 3, 4};
  std::vector<int> held_out{10, 11, 12, 13, 14, 15, 16, 17, 18, 19};

  // "selection", "held-out" or "other".
  std::string role(int seed) const;
  nlohmann::json to_json() const;
};

// The seed set of a row without a training seed (a controller).
extern const char* const kNoTrainingSeed;

// "0-4", "0,2,7", "10-19,30": the seeds, sorted; ConfigError naming `where` otherwise.
std::vector<int> parse_seed_list(const std::string& text, const std::string& where);
// The seeds as parse_seed_list reads them, ranges joined: "0-4, 7".
std::string seed_list_text(std::vector<int> seeds);

// The protocol with `selection` / `held_out` (seed lists; empty: the default) applied;
// a ConfigError names the *_where of the bad list, or of the held-out one if the two share a
// seed.
SeedProtocol make_protocol(const std::string& selection, const std::string& selection_where,
                           const std::string& held_out, const std::string& held_out_where);
// The protocol a sweep's manifest records; the default for a manifest without one.
SeedProtocol manifest_protocol(const nlohmann::json& manifest);

// "held-out seeds 10-19", "selection seeds 0-4", "other seeds 5", "no training seed".
std::string seed_set_text(const std::string& set, const std::vector<int>& seeds);

}  // namespace valverl
