// Statistics of a sweep directory (the paper's section V, measured): final evaluation MSE
// per agent x valve x scenario with bootstrap CIs and IQM over seeds, across-valve
// aggregates with stratified bootstrap, probabilities of improvement, distance to the
// oracle, and sample efficiency (episodes to reach the run's own guide's MSE, "pi_mse", and
// to come within 10 % of the oracle on the training runs' own evaluation references; the
// oracle only on a simulated valve), and each training run
// against its guide (guide_comparison.h): safety ratio and cumulative training cost, per
// label (agent, or agent:variant) x valve. Every row pools the training seeds of one set of
// the protocol (study/protocol.h) and says which: "seed_set" (selection, held-out, other, or
// none for a controller) and "seeds"; a sweep that mixes sets gets one row per set.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "study/protocol.h"

namespace valverl {

struct StatsOptions {
  int resamples = 2000;
  double confidence = 0.95;
  bool reference_controllers = true;  // evaluate PI and oracle on the trainer's eval set
  double safety_bound = 1.2;          // eval MSE / guide's counted as unsafe above this
  std::vector<int> cumulative_at{50, 100, 500, 2500};  // episodes (the paper's Fig. 5)
  int ratio_at = 100;  // the eval MSE / guide's reported at this episode (early learning)
  std::optional<SeedProtocol> protocol;  // default: the manifest's (else SeedProtocol's)
};

nlohmann::json sweep_statistics(const std::string& sweep_dir, const StatsOptions& o = {});

}  // namespace valverl
