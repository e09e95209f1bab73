// `valverl calibrate`: evaluates a simulated valve against the paper's published behaviour
// (sections II-B and III-A) and, with --search, fits a few free plant parameters to it. The
// targets, the acceptance rule, the objective and the search are envs/calibration.h; this is
// the command line over them.
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <cxxopts.hpp>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "agents/guides/pi_guide.h"
#include "cli/command.h"
#include "core/version.h"
#include "envs/calibration.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

// ---- output --------------------------------------------------------------------------------

std::string format_number(double x) { return fmt::format("{:.6g}", x); }

// `key: value  # doc` lines of a config struct, for the written parameter file.
struct YamlLines {
  std::string indent;
  std::ostringstream out;
  template <class T, class... C>
  void operator()(const char* key, const T& value, const char* doc, const C&...) {
    if constexpr (std::is_floating_point_v<T>)
      out << indent << key << ": " << format_number(value) << "  # " << doc << "\n";
    else
      out << indent << key << ": " << value << "  # " << doc << "\n";
  }
};

std::string valve_yaml(const ValveParams& v, const std::string& header) {
  std::ostringstream out;
  out << header;
  out << "name: " << v.name << "\n";
  out << "control_min: " << format_number(v.control_min) << "\n";
  out << "control_max: " << format_number(v.control_max) << "\n";
  const PaperValues& p = v.paper;
  out << fmt::format("paper: {{pwm_max: {}, a: {}, b1: {}, b2: {}, r0: {}, r1: {}}}\n",
                     format_number(p.pwm_max), format_number(p.a), format_number(p.b1),
                     format_number(p.b2), format_number(p.r0), format_number(p.r1));
  if (v.pi.set())  // a variant valve's own PI survives a recalibration
    out << fmt::format("pi: {{r0: {}, r1: {}, tuned_by: \"{}\"}}\n", format_number(v.pi.r0),
                       format_number(v.pi.r1), v.pi.tuned_by);
  out << "plant:\n";
  YamlLines lines;
  lines.indent = "  ";
  PlantParams plant = v.plant;
  plant.visit(lines);
  out << lines.out.str();
  return out.str();
}

nlohmann::json to_json(const CalibrationEvaluation& e, const ValveParams& v) {
  nlohmann::json j;
  j["valve"] = v.name;
  j["a"] = e.a;
  j["b1"] = e.b1;
  j["b2"] = e.b2;
  j["a_std"] = e.a_std;
  j["b1_std"] = e.b1_std;
  j["b2_std"] = e.b2_std;
  nlohmann::json per_seed = nlohmann::json::array();
  for (const auto& m : e.models)
    per_seed.push_back(
        {{"a", m.a}, {"b1", m.b1}, {"b2", m.b2}, {"rmse", m.rmse}, {"mean_angle", m.mean_angle}});
  j["per_seed"] = per_seed;
  const StaircaseResult& s = e.staircase;
  auto num = [](double x) { return std::isnan(x) ? nlohmann::json(nullptr) : nlohmann::json(x); };
  j["closing_pwm"] = num(s.closing_pwm);
  j["closing_crossing"] = num(s.closing_crossing);
  j["release_pwm"] = num(s.release_pwm);
  j["max_gap"] = s.max_gap;
  j["max_gap_pwm"] = s.max_gap_pwm;
  j["stop_lag"] = num(s.stop_lag);
  j["rest_lag"] = num(s.rest_lag);
  j["gap_low"] = s.gap_low;
  j["gap_high"] = s.gap_high;
  j["gap_asymmetry"] = s.gap_asymmetry;
  j["spread_mean_std"] = s.spread_mean_std;
  j["spread_max_std"] = s.spread_max_std;
  j["spread_max_range"] = s.spread_max_range;
  j["levels"] = s.levels;
  j["up"] = s.up;
  j["down"] = s.down;
  j["up_by_repeat"] = s.up_by_repeat;
  j["down_by_repeat"] = s.down_by_repeat;
  j["up_std"] = s.up_std;
  j["down_std"] = s.down_std;
  j["objective"] = e.objective;
  j["target"] = {
      {"a", v.paper.a}, {"b1", v.paper.b1}, {"b2", v.paper.b2}, {"pwm_max", v.paper.pwm_max}};
  const CalibrationVerdict verdict = judge_calibration(e, v.paper);
  j["arx_ok"] = verdict.arx;
  j["closing_ok"] = verdict.closing;
  j["hysteresis_ok"] = verdict.hysteresis;
  return j;
}

void print_evaluation(const CalibrationEvaluation& e, const ValveParams& v,
                      const std::string& what) {
  const StaircaseResult& s = e.staircase;
  std::cout << fmt::format("{} ({}):\n", v.name, what);
  std::cout << fmt::format(
      "  ARX over {} seeds: a = {:.3f} +/- {:.3f}  b1 = {:.3f} +/- {:.3f}  "
      "b2 = {:.3f} +/- {:.3f}   (paper {:.2f} {:.2f} {:.2f})\n",
      e.models.size(), e.a, e.a_std, e.b1, e.b1_std, e.b2, e.b2_std, v.paper.a, v.paper.b1,
      v.paper.b2);
  std::cout << fmt::format(
      "  staircase: closing PWM {} (crossing {:.3f}, paper {:.2f}), release "
      "PWM {}, lag at stop/rest {}/{}, max gap {:.3f} at {:.2f}, gap low/high "
      "{:.3f}/{:.3f} (asymmetry {:.2f}), spread std mean {:.3f} max {:.3f}, max "
      "range {:.3f}\n",
      format_number(s.closing_pwm), s.closing_crossing, v.paper.pwm_max,
      format_number(s.release_pwm), format_number(s.stop_lag), format_number(s.rest_lag), s.max_gap,
      s.max_gap_pwm, s.gap_low, s.gap_high, s.gap_asymmetry, s.spread_mean_std, s.spread_max_std,
      s.spread_max_range);
  std::cout << "  level:";
  for (double l : s.levels) std::cout << fmt::format(" {:5.2f}", l);
  std::cout << "\n  up:   ";
  for (double x : s.up) std::cout << fmt::format(" {:5.3f}", x);
  std::cout << "\n  down: ";
  for (double x : s.down) std::cout << fmt::format(" {:5.3f}", x);
  std::cout << "\n  objective J = " << fmt::format("{:.4f}", e.objective) << "\n";
}

int run_calibrate(int argc, char** argv) {
  cxxopts::Options opts("valverl calibrate",
                        "Evaluate a simulated valve against the paper's targets (ARX from a PRBS, "
                        "staircase closing PWM, hysteresis, trial spread) and optionally search "
                        "free plant parameters to meet them.");
  opts.add_options()("valve", "valve name (valve1, valve2, valve3) or parameter file",
                     cxxopts::value<std::string>())("seeds",
                                                    "identification seeds for the evaluation",
                                                    cxxopts::value<int>()->default_value("5"))(
      "seed-base", "first evaluation seed", cxxopts::value<uint64_t>()->default_value("1"))(
      "search", "search the free parameters (Nelder-Mead)")(
      "free", "comma-separated free parameters for --search",
      cxxopts::value<std::string>()->default_value("spring_rise,spring_cubic,viscous,latency_s"))(
      "calibration-seeds", "identification seeds used by the search",
      cxxopts::value<int>()->default_value("20"))(
      "calibration-seed-base", "first search seed (disjoint from the evaluation seeds)",
      cxxopts::value<uint64_t>()->default_value("1001"))(
      "max-evals", "objective evaluations for the search",
      cxxopts::value<int>()->default_value("250"))("amplitude", "PRBS amplitude",
                                                   cxxopts::value<double>()->default_value("0.05"))(
      "staircase-max",
      "top PWM of the evaluation staircase (default: PWM_MAX + 0.10; the "
      "paper's own test stops at PWM_MAX)",
      cxxopts::value<double>())(
      "set", "override a plant parameter before evaluating: key=value (repeatable)",
      cxxopts::value<std::vector<std::string>>())(
      "out", "write the (calibrated) valve parameter file here", cxxopts::value<std::string>())(
      "note", "a comment line for the written file's header (e.g. where --valve came from)",
      cxxopts::value<std::vector<std::string>>())(
      "pi", "also run the paper's PI (published gains) on the 5 s schedule for N episodes",
      cxxopts::value<int>()->default_value("0"))(
      "pi-trace", "write the PI runs as CSV (episode,time_s,reference,angle,control)",
      cxxopts::value<std::string>())(
      "groups",
      "robustness: also evaluate N disjoint seed groups (ARX over --seeds seeds and one "
      "staircase each, seeds from 5000) and count how many meet each target",
      cxxopts::value<int>()->default_value("0"))("json", "print one JSON object on stdout")(
      "h,help", "print this help");
  const auto args = opts.parse(argc, argv);
  if (args.count("help") || !args.count("valve")) {
    std::cout << opts.help() << "\n";
    return args.count("help") ? 0 : 2;
  }
  ValveParams valve = load_valve(args["valve"].as<std::string>());
  if (args.count("set")) {
    YAML::Node plant = to_yaml(valve.plant);
    for (const auto& kv : args["set"].as<std::vector<std::string>>()) {
      const auto eq = kv.find('=');
      if (eq == std::string::npos) throw ConfigError("--set '" + kv + "': expected key=value");
      plant[kv.substr(0, eq)] = YAML::Load(kv.substr(eq + 1));
    }
    valve.plant = read_config<PlantParams>(plant, "--set", "plant");
  }
  CalibrationSetup setup;
  setup.identification.amplitude = args["amplitude"].as<double>();
  if (args.count("staircase-max")) {
    if (args.count("search"))
      throw ConfigError(
          "--staircase-max: not with --search (the search needs headroom above PWM_MAX)");
    setup.staircase_top = args["staircase-max"].as<double>();
  }
  setup.seeds = args["seeds"].as<int>();
  setup.seed_base = args["seed-base"].as<uint64_t>();
  setup.staircase_seed = setup.seed_base + 100;
  const IdentificationConfig& id = setup.identification;
  const int seeds = setup.seeds;
  const uint64_t seed_base = setup.seed_base;
  const bool json = args.count("json") > 0;
  std::ostringstream log;

  nlohmann::json report;
  if (args.count("search")) {
    CalibrationSearch search;
    search.free.clear();
    std::stringstream ss(args["free"].as<std::string>());
    for (std::string item; std::getline(ss, item, ',');) search.free.push_back(item);
    search.identification = setup.identification;
    search.seeds = args["calibration-seeds"].as<int>();
    search.seed_base = args["calibration-seed-base"].as<uint64_t>();
    search.max_evals = args["max-evals"].as<int>();
    auto progress = [&](int evals, double best) {
      if (!json)
        std::fprintf(stderr, "  nelder-mead: %3d evaluations, best J = %.4f\n", evals, best);
    };
    CalibrationSearchResult r;
    try {
      r = search_calibration(valve, search, progress);
    } catch (const ConfigError& e) {
      throw ConfigError(std::string("--free: ") + e.what());
    }
    valve = r.valve;
    const double j0 = r.objective_before, j1 = r.objective_after;
    const int evals = r.evaluations;
    const uint64_t cal_base = search.seed_base;
    if (!json)
      std::cout << fmt::format("search: J {:.4f} -> {:.4f} in {} evaluations\n", j0, j1, evals);
    log << fmt::format("# search over {} on seeds {}..{}: J {:.4f} -> {:.4f} in {} evaluations\n",
                       args["free"].as<std::string>(), cal_base, cal_base + search.seeds - 1, j0,
                       j1, evals);
    for (size_t i = 0; i < search.free.size(); ++i) {
      if (!json) std::cout << fmt::format("  {} = {}\n", search.free[i], format_number(r.best[i]));
      report["search"][search.free[i]] = r.best[i];
    }
    report["search"]["objective_before"] = j0;
    report["search"]["objective_after"] = j1;
    report["search"]["evaluations"] = evals;
  }

  const CalibrationEvaluation e = evaluate_calibration(valve, setup);
  nlohmann::json ej = to_json(e, valve);
  for (auto it = report.begin(); it != report.end(); ++it) ej[it.key()] = it.value();
  ej["amplitude"] = id.amplitude;
  if (const int episodes = args["pi"].as<int>(); episodes > 0) {
    std::ofstream trace;
    if (args.count("pi-trace")) {
      trace.open(args["pi-trace"].as<std::string>());
      if (!trace)
        throw ConfigError("--pi-trace: cannot write " + args["pi-trace"].as<std::string>());
      trace << "episode,time_s,reference,angle,control\n";
    }
    // The published gains (section V-A: the PI oscillates, especially at low angles).
    const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
    const auto policy = [&](const Observation& x) { return pi.control(x); };
    for (const TrackingBand& b :
         tracking_bands(valve, policy, episodes, seed_base, trace.is_open() ? &trace : nullptr)) {
      ej["pi"][b.name] = {
          {"holds", b.holds}, {"oscillating", b.oscillating}, {"rmse", b.rmse}, {"p2p", b.p2p}};
      if (!json)
        std::cout << fmt::format(
            "PI {:<20} holds {:3d}  oscillating {:3d}  steady rmse {:.4f}  "
            "mean peak-to-peak {:.4f}\n",
            b.name, b.holds, b.oscillating, b.rmse, b.p2p);
    }
  }
  if (const int groups = args["groups"].as<int>(); groups > 0) {
    const CalibrationRobustness g = calibration_robustness(valve, setup, groups);
    ej["groups"] = {
        {"groups", g.groups},
        {"arx_ok", g.arx_ok},
        {"closing_ok", g.closing_ok},
        {"hysteresis_ok", g.hysteresis_ok},
        {"spread_ok", g.spread_ok},
        {"worst_abs_error", {{"a", g.worst_a}, {"b1", g.worst_b1}, {"b2", g.worst_b2}}}};
    if (!json)
      std::cout << fmt::format(
          "robustness over {} disjoint seed groups: ARX within tolerance {}, "
          "closing PWM {}, asymmetric hysteresis (gap > {}) {}, spread > {} {}; "
          "worst |error| a {:.3f} b1 {:.3f} b2 {:.3f}\n",
          groups, g.arx_ok, g.closing_ok, kCalibrationMinGap, g.hysteresis_ok,
          kCalibrationMinSpread, g.spread_ok, g.worst_a, g.worst_b1, g.worst_b2);
  }
  if (json) {
    std::cout << ej.dump() << "\n";
  } else {
    print_evaluation(e, valve,
                     fmt::format("evaluation seeds {}..{}, PRBS {:.2f} +/- {:.2f}", seed_base,
                                 seed_base + seeds - 1, id.centre, id.amplitude));
  }

  if (args.count("out")) {
    std::ostringstream cmd;
    cmd << "valverl";
    for (int i = 0; i < argc; ++i) {
      const std::string a = argv[i];
      cmd << " " << (a.find(' ') == std::string::npos ? a : "'" + a + "'");
    }
    std::ostringstream header;
    header << fmt::format(
        "# {}: simulated valve of the paper (Daoudi et al.), calibrated by valverl {} ({}).\n",
        valve.name, kVersion, git_describe());
    header << "# Reproduce: " << cmd.str() << "\n";
    if (args.count("note"))
      for (const auto& n : args["note"].as<std::vector<std::string>>()) header << "# " << n << "\n";
    header << log.str();
    header << fmt::format(
        "# Evaluation (seeds {}..{}, PRBS {:.2f} +/- {:.2f}): a {:.3f}+/-{:.3f}, b1 "
        "{:.3f}+/-{:.3f}, "
        "b2 {:.3f}+/-{:.3f}; closing PWM {}; max gap {:.3f}; spread std {:.3f}.\n",
        seed_base, seed_base + seeds - 1, id.centre, id.amplitude, e.a, e.a_std, e.b1, e.b1_std,
        e.b2, e.b2_std, format_number(e.staircase.closing_pwm), e.staircase.max_gap,
        e.staircase.spread_mean_std);
    header << "# The model and the method: docs/valve-model.md.\n";
    const std::string path = args["out"].as<std::string>();
    std::ofstream f(path);
    if (!f) throw ConfigError("--out '" + path + "': cannot write");
    f << valve_yaml(valve, header.str());
    if (!json) std::cout << "wrote " << path << "\n";
  }
  return 0;
}

}  // namespace

VALVERL_COMMAND(calibrate, "Evaluate or calibrate a simulated valve against the paper's targets",
                run_calibrate);

}  // namespace valverl
