// valverl hysteresis: the staircase test of section II-B (paper Fig. 2).
#include <cstdio>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/run_log.h"
#include "envs/fitting.h"
#include "envs/procedures.h"

namespace valverl {
namespace {

nlohmann::json nan_to_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json();
}

int run_hysteresis(int argc, char** argv) {
  cxxopts::Options options("valverl hysteresis",
                           "Staircase test: PWM from 0 to PWM_MAX and back by 5 % steps, repeated");
  add_env_options(options);
  options.add_options()("seed", "Seed of the valve's randomness",
                        cxxopts::value<uint64_t>()->default_value("0"))(
      "repeats", "Number of trials", cxxopts::value<int>()->default_value("5"))(
      "pwm-max", "Top of the staircase (default: the paper's PWM_MAX + 0.10, within U)",
      cxxopts::value<double>())("hold", "Samples (control periods) per level",
                                cxxopts::value<int>()->default_value("40"))(
      "out", "HDF5 file for the records (plot with experiments/plots/valverl_plot.py hysteresis)",
      cxxopts::value<std::string>())("json", "Print one JSON object on stdout");
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  std::string source;
  const EnvConfig env_config = env_config_from_options(r, &source);
  const ValveParams params = load_valve(env_config.valve);
  auto env = make_env(env_config, source);
  ValveBackend& valve = valve_backend(*env);

  YAML::Node node;
  node["repeats"] = r["repeats"].as<int>();
  node["hold_samples"] = r["hold"].as<int>();
  node["pwm_max"] = r.count("pwm-max") ? r["pwm-max"].as<double>()
                                       : std::min(params.control_max, params.paper.pwm_max + 0.10);
  const auto c = read_config<StaircaseConfig>(node, "command line");
  if (!params.control_range().contains(c.pwm_max))
    throw ConfigError("--pwm-max: value " + std::to_string(c.pwm_max) +
                      " is outside the valve's control range [" +
                      std::to_string(params.control_min) + ", " +
                      std::to_string(params.control_max) + "]");
  const uint64_t seed = r["seed"].as<uint64_t>();
  Rng rng(seed);
  const StaircaseResult s = run_staircase(valve, rng, c);
  valve.rest();

  if (r.count("out")) {
    YAML::Node resolved;
    resolved["command"] = "hysteresis";
    resolved["env"] = to_yaml(env_config);
    resolved["staircase"] = to_yaml(c);
    RunLog log = RunLog::create(r["out"].as<std::string>(),
                                {yaml_to_string(resolved), seed, command_line(argc, argv)});
    // Each repeat starts after rest_samples at PWM 0, at rest: a fit replays it from there.
    mark_valve_log(log, "staircase", 0);
    int current = s.records.empty() ? 0 : s.records.front().repeat, t = 0;
    for (const auto& rec : s.records) {
      if (rec.repeat != current) {
        log.end_episode({});
        current = rec.repeat;
        t = 0;
      }
      StepRecord st;
      st.t = ++t;
      st.time_s = rec.time_s;
      st.reference = NAN;
      st.angle = st.observed_angle = rec.angle;
      st.control = st.applied_control = rec.pwm;
      st.plate_angle = rec.plate_angle;
      st.cost = NAN;
      log.record_step(rec.repeat, st);
    }
    log.end_episode({});
    for (std::size_t k = 0; k < s.levels.size(); ++k)
      log.append_row("levels", {{"pwm", s.levels[k]},
                                {"up_mean", s.up[k]},
                                {"up_std", s.up_std[k]},
                                {"down_mean", s.down[k]},
                                {"down_std", s.down_std[k]}});
    log.append_row("summary", {{"closing_pwm", s.closing_pwm},
                               {"max_gap", s.max_gap},
                               {"max_gap_pwm", s.max_gap_pwm},
                               {"spread_mean_std", s.spread_mean_std}});
  }
  if (r.count("json")) {
    print_json({{"valve", params.name},
                {"closing_pwm", nan_to_null(s.closing_pwm)},
                {"max_gap", s.max_gap},
                {"max_gap_pwm", s.max_gap_pwm},
                {"release_pwm", nan_to_null(s.release_pwm)},
                {"levels", s.levels},
                {"up", s.up},
                {"down", s.down},
                {"up_std", s.up_std},
                {"down_std", s.down_std},
                {"gap_low", s.gap_low},
                {"gap_high", s.gap_high},
                {"spread_mean_std", s.spread_mean_std},
                {"spread_max_range", s.spread_max_range},
                {"repeats", c.repeats},
                {"seed", seed}});
  } else {
    std::printf("%s staircase, %d repeats, seed %llu\n   PWM     up   down    gap\n",
                params.name.c_str(), c.repeats, static_cast<unsigned long long>(seed));
    for (std::size_t k = 0; k < s.levels.size(); ++k)
      std::printf("  %.2f  %.3f  %.3f  %+.3f\n", s.levels[k], s.up[k], s.down[k],
                  s.up[k] - s.down[k]);
    std::printf(
        "closing PWM %.2f (paper %.2f)   largest gap %.3f at PWM %.2f   trial spread (mean std) "
        "%.4f\n",
        s.closing_pwm, params.paper.pwm_max, s.max_gap, s.max_gap_pwm, s.spread_mean_std);
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(hysteresis, "Staircase test of section II-B: hysteresis loops (Fig. 2)",
                run_hysteresis);
}  // namespace valverl
