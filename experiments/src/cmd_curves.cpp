// valverl curves DIR: the learning curves of a directory of runs by valve and label
// (study/curves.h), as a table or as JSON with the per-episode curves.
#include <fmt/format.h>

#include <cstdio>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/config.h"
#include "study/curves.h"

namespace valverl {
namespace {

int run_curves(int argc, char** argv) {
  cxxopts::Options options("valverl curves",
                           "Learning curves of a directory of runs, by agent and valve");
  options.positional_help("DIR");
  options.add_options()("dir", "Directory searched recursively for run.h5 files",
                        cxxopts::value<std::string>())(
      "target-mse", "Evaluation MSE to reach (default: the guide runs' MSE on the same valve)",
      cxxopts::value<double>())("smooth", "Moving-average window of the training cost [episodes]",
                                cxxopts::value<int>()->default_value("20"))(
      "bound", "Safety bound: runs whose worst eval MSE exceeds bound x the guide's are counted",
      cxxopts::value<double>()->default_value("1.2"))(
      "json", "Print one JSON object (with the per-episode curves)");
  add_protocol_options(options);
  options.parse_positional({"dir"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("dir")) throw ConfigError("missing DIR (see valverl curves --help)");
  CurvesOptions o;
  if (r.count("target-mse")) o.target_mse = r["target-mse"].as<double>();
  o.smooth = r["smooth"].as<int>();
  o.bound = r["bound"].as<double>();
  if (const auto protocol = protocol_from_options(r)) o.protocol = *protocol;
  const nlohmann::json out = learning_curves(r["dir"].as<std::string>(), o);
  if (r.count("json")) {
    print_json(out);
    return 0;
  }
  std::printf("%-8s %-6s %-18s %5s %9s  %-14s %-24s %12s %22s %9s  %s\n", "env", "agent",
              "seed set", "seeds", "episodes", "final eval mse", "95% CI", "train cost",
              "worst/guide (max, >b)", "eps>guide",
              "episodes to reach target (median; seeds reaching)");
  std::string cumulative_text;
  for (const auto& j : out) {
    const std::string valve = j["valve"], agent = j["agent"];
    const std::string seed_set = j["seed_set"].get<std::string>() + " " +
                                 seed_list_text(j["seed_list"].get<std::vector<int>>());
    const std::size_t seeds = j["seeds"];
    const auto& f = j["final_eval_mse"];
    const auto& reach = j["episodes_to_target"];
    const auto& safety = j["safety"];
    const auto& cumulative = j["cumulative_cost"];
    const std::string reach_text =
        j["target_mse"].is_null() ? "-"
        : reach["seeds_reaching"].get<std::size_t>() == 0
            ? fmt::format("never ({} / {})", 0, seeds)
            : fmt::format("{:.0f} ({} / {}), target {:.6f}", reach["median"].get<double>(),
                          reach["seeds_reaching"].get<std::size_t>(), seeds,
                          j["target_mse"].get<double>());
    std::string line = fmt::format("{:<8} {:<12} {:<18}", valve, agent, seed_set);
    for (const auto& t : cumulative["to"])
      line += t["measured"].get<bool>()
                  ? fmt::format("  {:>5}: {:.1f} [{:.1f}, {:.1f}] (guide {:.1f})",
                                t["episodes"].get<int>(), t["mean"].get<double>(),
                                t["ci"][0].get<double>(), t["ci"][1].get<double>(),
                                t["guide_mean"].get<double>())
                  : fmt::format("  {:>5}: not measured", t["episodes"].get<int>());
    const auto& reach_cost = cumulative["episodes_to_guide_cost"];
    line += fmt::format("  to guide's cost: {} ({} never)\n",
                        reach_cost["median"].is_number()
                            ? fmt::format("{:.0f}", reach_cost["median"].get<double>())
                            : "-",
                        reach_cost["runs_never"].get<int>());
    cumulative_text += line;
    const std::string worst =
        fmt::format("{:.2f}, {} of {}", safety["worst_ratio_max"].get<double>(),
                    safety["runs_exceeding_bound"].get<int>(), seeds);
    std::printf("%-8s %-6s %-18s %5zu %9d  %-14s [%.6f, %.6f] %12.1f %22s %9.1f  %s\n",
                valve.c_str(), agent.c_str(), seed_set.c_str(), seeds, j["episodes"].get<int>(),
                fmt::format("{:.6f}", f["mean"].get<double>()).c_str(), f["lo"].get<double>(),
                f["hi"].get<double>(), j["training_cost_total"]["mean"].get<double>(),
                worst.c_str(), safety["train_episodes_above_guide_mean"].get<double>(),
                agent == "guide" ? "-" : reach_text.c_str());
  }
  std::printf(
      "\ncumulative training cost to episode K: mean [95%% CI] over seeds (the guide's on "
      "the same references); episodes until the 10-episode mean cost is at most the "
      "guide's (median)\n%s",
      cumulative_text.c_str());
  return 0;
}

}  // namespace
VALVERL_COMMAND(curves,
                "Learning curves of a directory of runs: mean, 95% CI, episodes to a target",
                run_curves);
}  // namespace valverl
