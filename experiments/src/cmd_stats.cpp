// valverl stats: the statistics of a sweep directory (study/study_stats.h).
#include <cstdio>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "study/protocol.h"
#include "study/study_stats.h"

namespace valverl {
namespace {

std::string num(const nlohmann::json& j, const char* fmt = "%.5f") {
  if (!j.is_number()) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, j.get<double>());
  return buf;
}

// The seeds a row pools: "held-out 10-19", "selection 0-4", "-" for a controller.
std::string seeds_column(const nlohmann::json& row) {
  const std::string set = row["seed_set"];
  if (set == kNoTrainingSeed) return "-";
  // cumulative_cost keeps "seeds" as a count and the list in "seed_list"
  const auto& seeds = row.contains("seed_list") ? row["seed_list"] : row["seeds"];
  return set + " " + seed_list_text(seeds.get<std::vector<int>>());
}

// Runs runtime assurance's guard held to their guide (the guide alone from the calibration on).
std::string guarded_text(const nlohmann::json& safety) {
  const int n = safety.value("runs_guarded", 0);
  if (n == 0) return "";
  return "; held to the guide by the guard: " + std::to_string(n) + " of " +
         std::to_string(safety["runs"].size());
}

int run_stats(int argc, char** argv) {
  cxxopts::Options options("valverl stats",
                           "Statistics of a sweep directory: final MSE with CIs, IQM, "
                           "probabilities of improvement, sample efficiency");
  options.positional_help("DIR");
  options.add_options()("dir", "Sweep directory", cxxopts::value<std::string>())(
      "resamples", "Bootstrap resamples", cxxopts::value<int>()->default_value("2000"))(
      "no-oracle", "Skip the oracle on the training runs' evaluation set (faster)")(
      "json", "Print one JSON object on stdout");
  add_protocol_options(options);
  options.parse_positional({"dir"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("dir")) throw ConfigError("a sweep directory is required");
  StatsOptions o;
  o.resamples = r["resamples"].as<int>();
  o.reference_controllers = !r.count("no-oracle");
  o.protocol = protocol_from_options(r);
  const nlohmann::json s = sweep_statistics(r["dir"].as<std::string>(), o);
  if (r.count("json")) {
    print_json(s);
    return 0;
  }
  std::printf("protocol: selection seeds %s, held-out seeds %s\n",
              seed_list_text(s["protocol"]["selection_seeds"].get<std::vector<int>>()).c_str(),
              seed_list_text(s["protocol"]["held_out_seeds"].get<std::vector<int>>()).c_str());
  std::printf("%-8s %-14s %-14s %-18s %3s %10s %23s %10s\n", "agent", "env", "scenario", "seeds",
              "n", "MSE mean", "95% CI", "IQM");
  for (const auto& f : s["final"])
    std::printf("%-8s %-14s %-14s %-18s %3d %10s [%10s, %10s] %10s\n",
                f["agent"].get<std::string>().c_str(), f["valve"].get<std::string>().c_str(),
                f["scenario"].get<std::string>().c_str(), seeds_column(f).c_str(),
                f["n"].get<int>(), num(f["mean"]).c_str(), num(f["ci_lo"]).c_str(),
                num(f["ci_hi"]).c_str(), num(f["iqm"]).c_str());
  // P(row < column) for every ordered pair of the rows compared (one seed set's learners and
  // the controllers).
  for (const auto& p : s["probabilities"]) {
    if (!p.contains("beats")) continue;
    std::printf("%-14s %-18s", p["scenario"].get<std::string>().c_str(), seeds_column(p).c_str());
    for (const auto& [x, row] : p["beats"].items())
      for (const auto& [y, v] : row.items())
        std::printf("  P(%s<%s) %s", x.c_str(), y.c_str(), num(v, "%.2f").c_str());
    std::printf("\n");
  }
  for (const auto& e : s["sample_efficiency"])
    std::printf(
        "%-6s %-14s %-18s episodes to the guide's MSE (median) %s, never %d; to within 10%% of the "
        "oracle %s, never %d\n",
        e["agent"].get<std::string>().c_str(), e["valve"].get<std::string>().c_str(),
        seeds_column(e).c_str(), num(e["episodes_to_pi_median"], "%.0f").c_str(),
        e["runs_never_reaching_pi"].get<int>(),
        num(e["episodes_to_oracle_10pct_median"], "%.0f").c_str(),
        e["runs_never_within_10pct_of_oracle"].get<int>());
  for (const auto& e : s["safety"])
    std::printf(
        "%-14s %-14s %-18s worst eval MSE / guide's: max %s, median %s; runs above %sx: %d of "
        "%zu; training episodes costing more than the guide: %s per run; final / guide %s; "
        "cumulative training cost / guide's: max %s (seed %d, episode %d)%s\n",
        e["agent"].get<std::string>().c_str(), e["valve"].get<std::string>().c_str(),
        seeds_column(e).c_str(), num(e["worst_ratio_max"], "%.2f").c_str(),
        num(e["worst_ratio_median"], "%.2f").c_str(), num(e["bound"], "%.2f").c_str(),
        e["runs_exceeding_bound"].get<int>(), e["runs"].size(),
        num(e["train_episodes_above_guide_mean"], "%.1f").c_str(),
        num(e["final_ratio_mean"], "%.2f").c_str(), num(e["cumulative_ratio_max"], "%.2f").c_str(),
        e["cumulative_ratio_at"]["seed"].get<int>(), e["cumulative_ratio_at"]["episode"].get<int>(),
        guarded_text(e).c_str());
  for (const auto& e : s["cumulative_cost"]) {
    std::printf("%-14s %-14s %-18s cumulative training cost", e["agent"].get<std::string>().c_str(),
                e["valve"].get<std::string>().c_str(), seeds_column(e).c_str());
    for (const auto& t : e["to"]) {
      if (t["measured"].get<bool>())
        std::printf("  to %d: %s [%s, %s] (guide %s)", t["episodes"].get<int>(),
                    num(t["mean"], "%.1f").c_str(), num(t["ci"][0], "%.1f").c_str(),
                    num(t["ci"][1], "%.1f").c_str(), num(t["guide_mean"], "%.1f").c_str());
      else
        std::printf("  to %d: not measured", t["episodes"].get<int>());
    }
    const auto& reach = e["episodes_to_guide_cost"];
    std::printf("  episodes to the guide's cost (median) %s, never %d\n",
                num(reach["median"], "%.0f").c_str(), reach["runs_never"].get<int>());
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(stats,
                "Statistics of a sweep: CIs, IQM, probabilities of improvement, sample efficiency",
                run_stats);
}  // namespace valverl
