// One comparison table built from several sweeps (`valverl report --compare DIR ...`): a row
// per sweep (its valve set) x label x seed set, pooling the runs of every valve of the sweep,
// each run against its own guide on its own references (guide_comparison.h):
//
//   runs above the bound    runs with an evaluation above bound x the guide's eval MSE
//   worst ratio             max over runs and evaluations of eval MSE / guide's
//   cumulative ratio        max over runs and episodes K of training cost to K / the guide's
//                           (Garcelon et al., AISTATS 2020: the budget of conservative
//                           exploration), with the episode and seed where it occurs
//   cost to K               training cost to episode K / the guide's, mean over runs [95 % CI]
//   ratio at episode E      eval MSE / guide's at episode E (early learning), mean [95 % CI]
//   final tracking          per scenario, the sweep's final evaluation MSE: mean over valves
//                           with a stratified 95 % CI (study_stats.h, across_valves)
//
// Its rows come from the sweeps, not from a list of agents.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace valverl {

struct ComparisonOptions {
  std::vector<int> cumulative_at{50, 100, 500};  // episodes
  int ratio_at = 100;                            // episode of the early eval ratio
  double bound = 1.2;
  int resamples = 2000;
};

// `stats[i]` is sweep_statistics() of a sweep whose manifest is `manifests[i]` (its
// evaluations give the order of the tracking columns).
nlohmann::json comparison(const std::vector<nlohmann::json>& manifests,
                          const std::vector<nlohmann::json>& stats, const ComparisonOptions& o);

// Markdown: the short form (one row per sweep x label x seed set: the README's) or the whole
// (those rows with CIs and absolute costs, then one row per valve).
std::string comparison_table(const nlohmann::json& comparison, bool whole);

}  // namespace valverl
