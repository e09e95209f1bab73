// valverl identify: the PRBS identification of section III-A on a valve (simulated or bench).
#include <cstdio>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/run_log.h"
#include "core/statistics.h"
#include "envs/fitting.h"
#include "envs/procedures.h"

namespace valverl {
namespace {

int run_identify(int argc, char** argv) {
  cxxopts::Options options("valverl identify",
                           "Fit the ARX model alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2} "
                           "(eq. 2) from a 1022-sample PRBS centred at 16 %");
  add_env_options(options);
  options.add_options()("seed", "Seed of the valve's randomness",
                        cxxopts::value<uint64_t>()->default_value("0"))(
      "repeats", "Identify this many times (seeds seed, seed+1, ...) and report the mean",
      cxxopts::value<int>()->default_value("1"))("centre", "PRBS centre PWM",
                                                 cxxopts::value<double>()->default_value("0.16"))(
      "amplitude", "PRBS amplitude (centre +/- amplitude)",
      cxxopts::value<double>()->default_value("0.05"))(
      "out", "HDF5 run log of every sample (rest, settling, PRBS): valverl fit reads it",
      cxxopts::value<std::string>())("json", "Print one JSON object on stdout");
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  const int repeats = r["repeats"].as<int>();
  if (repeats < 1 || repeats > 1000)
    throw ConfigError("--repeats: value " + std::to_string(repeats) + " is out of range [1, 1000]");
  YAML::Node id_node;
  id_node["centre"] = r["centre"].as<double>();
  id_node["amplitude"] = r["amplitude"].as<double>();
  const auto id = read_config<IdentificationConfig>(id_node, "command line");

  std::string source;
  const EnvConfig env_config = env_config_from_options(r, &source);
  auto env = make_env(env_config, source);
  ValveBackend& valve = valve_backend(*env);
  if (!ControlRange(load_valve(env_config.valve).control_range())
           .contains(id.centre + id.amplitude) ||
      id.centre - id.amplitude < 0.0)
    throw ConfigError("--centre/--amplitude: the PRBS leaves the valve's control range");

  const uint64_t seed = r["seed"].as<uint64_t>();
  YAML::Node resolved;
  resolved["command"] = "identify";
  resolved["env"] = to_yaml(env_config);
  resolved["identification"] = to_yaml(id);
  resolved["repeats"] = repeats;
  std::unique_ptr<RunLog> log;
  if (r.count("out"))
    log = std::make_unique<RunLog>(RunLog::create(
        r["out"].as<std::string>(), {yaml_to_string(resolved), seed, command_line(argc, argv)}));
  // The log holds every sample of each run, its rest and settling parts included, so that a
  // replay (valverl fit) starts where the run did: at rest.
  if (log) mark_valve_log(*log, "prbs", id.rest_samples + id.settle_samples);
  RecordingValve recorder(valve);
  std::vector<double> a, b1, b2, rmse;
  for (int k = 0; k < repeats; ++k) {
    Rng rng(seed + k);
    valve.begin_episode(rng);
    const IdentificationResult res = run_identification(recorder, rng, id);
    valve.rest();
    a.push_back(res.model.a);
    b1.push_back(res.model.b1);
    b2.push_back(res.model.b2);
    rmse.push_back(res.model.rmse);
    const std::vector<LoggedSample> samples = recorder.take();
    if (log)
      write_log_episode(*log, k, samples, valve.period_s(),
                        {{"episode", double(k)},
                         {"a", res.model.a},
                         {"b1", res.model.b1},
                         {"b2", res.model.b2},
                         {"rmse", res.model.rmse}});
  }
  const double ma = mean(a), mb1 = mean(b1), mb2 = mean(b2), mr = mean(rmse);
  if (r.count("json")) {
    nlohmann::json j = {{"valve", env_config.valve},
                        {"a", ma},
                        {"b1", mb1},
                        {"b2", mb2},
                        {"rmse", mr},
                        {"repeats", repeats},
                        {"seed", seed},
                        {"centre", id.centre},
                        {"amplitude", id.amplitude},
                        {"static_gain", (mb1 + mb2) / (1 - ma)}};
    if (repeats > 1)
      j["std"] = {{"a", standard_deviation(a)},
                  {"b1", standard_deviation(b1)},
                  {"b2", standard_deviation(b2)}};
    print_json(j);
  } else {
    std::printf("%s: a %.4f   b1 %.4f   b2 %.4f   rmse %.5f", env_config.valve.c_str(), ma, mb1,
                mb2, mr);
    if (repeats > 1)
      std::printf("   (mean of %d; std %.4f %.4f %.4f)", repeats, standard_deviation(a),
                  standard_deviation(b1), standard_deviation(b2));
    std::printf("\n");
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(identify, "Identify the ARX model of a valve from a PRBS (section III-A)",
                run_identify);
}  // namespace valverl
