// `valverl calibrate`: evaluates a simulated valve against the paper's published behaviour
// (sections II-B and III-A) and, with --search, fits a few free plant parameters to it.
//
// Targets (issue 2, item 2):
//   identification: mean over seeds of (a, b1, b2) within +/-0.04 (a) and +/-0.05 (b1, b2) of
//                   the paper's ARX model, PRBS of 1022 samples centred at 16 %;
//   staircase:      the plate reaches the stop at PWM_MAX (+/-0.05), an asymmetric hysteresis
//                   (up branch above the down branch, gap changing along the range) and a
//                   visible trial-to-trial spread.
//
// The search is Nelder-Mead on the free parameters (the others stay at their physical
// values), minimising
//   J = sum_k ((mean_k - target_k) / tol_k)^2 + ((u_cross - (PWM_MAX - 0.025)) / 0.05)^2
// with u_cross the PWM where the mean up branch crosses the stop threshold (interpolated
// between levels, so J is not a step function of the parameters). The calibration seeds are
// disjoint from the evaluation seeds, so the reported figures are out of sample.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <cxxopts.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "agents/guides/pi_guide.h"
#include "core/version.h"
#include "envs/valve_env.h"
#include "envs/procedures.h"
#include "envs/simulated_valve.h"
#include "envs/valve_params.h"
#include "experiments/src/command.h"

namespace valverl {
namespace {

constexpr double kTolA = 0.04;        // issue 2: a within +/-0.04
constexpr double kTolB = 0.05;        // b1, b2 within +/-0.05
constexpr double kTolClosing = 0.05;  // PWM_MAX within +/-0.05
// The crossing sits between the last open level and PWM_MAX, so that PWM_MAX closes and the
// level below it does not.
constexpr double kClosingAim = 0.025;
// What tests/envs/test_calibration.cpp asks of a staircase.
constexpr double kMinGap = 0.03;
constexpr double kMinGapAsymmetry = 0.15;
constexpr double kMinSpread = 0.01;
// The staircase goes this far above PWM_MAX, to see where the plate closes.
constexpr double kStaircaseHeadroom = 0.10;

struct Evaluation {
  std::vector<ArxModel> models;
  double a = 0, b1 = 0, b2 = 0, a_std = 0, b1_std = 0, b2_std = 0;
  StaircaseResult staircase;
  double objective = 0.0;
};

double sample_std(const std::vector<double>& v) {
  double m = 0.0, s = 0.0;
  for (double x : v) m += x / v.size();
  for (double x : v) s += (x - m) * (x - m);
  return v.size() > 1 ? std::sqrt(s / (v.size() - 1)) : 0.0;
}

// Top of the evaluation staircase; NaN: PWM_MAX + kStaircaseHeadroom.
double g_staircase_top = std::numeric_limits<double>::quiet_NaN();

StaircaseConfig calibration_staircase(const ValveParams& v) {
  StaircaseConfig c;
  c.pwm_max = std::isnan(g_staircase_top) ? std::min(1.0, v.paper.pwm_max + kStaircaseHeadroom)
                                          : g_staircase_top;
  return c;
}

// The ARX over `seeds` (seed_base, seed_base + 1, ...) and one staircase (seed staircase_seed).
Evaluation evaluate(const ValveParams& v, const IdentificationConfig& id, uint64_t seed_base,
                    int seeds, uint64_t staircase_seed, int staircase_repeats = 5) {
  Evaluation e;
  std::vector<double> as, b1s, b2s;
  for (int k = 0; k < seeds; ++k) {
    SimulatedValve valve(v);
    Rng rng(seed_base + k);
    const ArxModel m = run_identification(valve, rng, id).model;
    e.models.push_back(m);
    as.push_back(m.a);
    b1s.push_back(m.b1);
    b2s.push_back(m.b2);
  }
  for (int k = 0; k < seeds; ++k) {
    e.a += as[k] / seeds;
    e.b1 += b1s[k] / seeds;
    e.b2 += b2s[k] / seeds;
  }
  e.a_std = sample_std(as);
  e.b1_std = sample_std(b1s);
  e.b2_std = sample_std(b2s);
  auto sq = [](double x) { return x * x; };
  e.objective = sq((e.a - v.paper.a) / kTolA) + sq((e.b1 - v.paper.b1) / kTolB) +
                sq((e.b2 - v.paper.b2) / kTolB);
  if (staircase_repeats > 0) {
    SimulatedValve valve(v);
    Rng rng(staircase_seed);
    StaircaseConfig sc = calibration_staircase(v);
    sc.repeats = staircase_repeats;
    e.staircase = run_staircase(valve, rng, sc);
    const double cross = e.staircase.closing_crossing;
    e.objective += std::isnan(cross) ? 100.0
                                     : sq((cross - (v.paper.pwm_max - kClosingAim)) / kTolClosing);
  }
  if (!std::isfinite(e.objective)) e.objective = 1e9;
  return e;
}

// ---- the free parameters ---------------------------------------------------------------

struct FreeParameter {
  double PlantParams::*field;
  double lo, hi;   // physically sensible bounds for the search
  double step;     // initial simplex step
};

const std::map<std::string, FreeParameter>& free_parameters() {
  static const std::map<std::string, FreeParameter> table = {
      {"spring_preload", {&PlantParams::spring_preload, 0.0, 1.5, 0.05}},
      {"spring_rise", {&PlantParams::spring_rise, 0.2, 5.0, 0.15}},
      {"spring_cubic", {&PlantParams::spring_cubic, 0.0, 1.0, 0.08}},
      {"viscous", {&PlantParams::viscous, 0.0, 0.5, 0.02}},
      {"latency_s", {&PlantParams::latency_s, 0.0, 0.045, 0.003}},
      {"coulomb_opening", {&PlantParams::coulomb_opening, 0.0, 0.3, 0.005}},
      {"coulomb_closing", {&PlantParams::coulomb_closing, 0.0, 0.3, 0.005}},
      {"coulomb_growth", {&PlantParams::coulomb_growth, 0.0, 3.0, 0.1}},
      {"stiction_ratio", {&PlantParams::stiction_ratio, 1.0, 4.0, 0.1}},
      {"stiction_ratio_stop", {&PlantParams::stiction_ratio_stop, 1.0, 5.0, 0.2}},
      {"torque_constant", {&PlantParams::torque_constant, 0.05, 2.0, 0.03}},
  };
  return table;
}

// Nelder-Mead (Lagarias et al. 1998 coefficients) on a box: points are clamped into it.
std::vector<double> nelder_mead(const std::function<double(const std::vector<double>&)>& f,
                                std::vector<double> x0, const std::vector<double>& step,
                                const std::vector<double>& lo, const std::vector<double>& hi,
                                int max_evals, double tol, bool verbose, int* evals_out) {
  const size_t n = x0.size();
  auto clamp = [&](std::vector<double> x) {
    for (size_t i = 0; i < n; ++i) x[i] = std::min(hi[i], std::max(lo[i], x[i]));
    return x;
  };
  std::vector<std::vector<double>> p(n + 1, clamp(x0));
  for (size_t i = 0; i < n; ++i) {
    p[i + 1][i] += step[i];
    if (p[i + 1][i] > hi[i]) p[i + 1][i] = x0[i] - step[i];
    p[i + 1] = clamp(p[i + 1]);
  }
  std::vector<double> fv(n + 1);
  int evals = 0;
  auto eval = [&](const std::vector<double>& x) {
    ++evals;
    return f(x);
  };
  for (size_t i = 0; i <= n; ++i) fv[i] = eval(p[i]);
  while (evals < max_evals) {
    // Order the simplex.
    std::vector<size_t> idx(n + 1);
    for (size_t i = 0; i <= n; ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return fv[a] < fv[b]; });
    std::vector<std::vector<double>> ps;
    std::vector<double> fs;
    for (size_t i : idx) {
      ps.push_back(p[i]);
      fs.push_back(fv[i]);
    }
    p = ps;
    fv = fs;
    if (verbose)
      std::fprintf(stderr, "  nelder-mead: %3d evaluations, best J = %.4f\n", evals, fv[0]);
    if (fv[n] - fv[0] < tol) break;
    std::vector<double> c(n, 0.0);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) c[j] += p[i][j] / n;
    auto along = [&](double t) {
      std::vector<double> x(n);
      for (size_t j = 0; j < n; ++j) x[j] = c[j] + t * (p[n][j] - c[j]);
      return clamp(x);
    };
    const auto xr = along(-1.0);
    const double fr = eval(xr);
    if (fr < fv[0]) {
      const auto xe = along(-2.0);
      const double fe = eval(xe);
      if (fe < fr) {
        p[n] = xe;
        fv[n] = fe;
      } else {
        p[n] = xr;
        fv[n] = fr;
      }
    } else if (fr < fv[n - 1]) {
      p[n] = xr;
      fv[n] = fr;
    } else {
      const bool outside = fr < fv[n];
      const auto xc = along(outside ? -0.5 : 0.5);
      const double fc = eval(xc);
      if (fc < (outside ? fr : fv[n])) {
        p[n] = xc;
        fv[n] = fc;
      } else {
        for (size_t i = 1; i <= n; ++i) {
          for (size_t j = 0; j < n; ++j) p[i][j] = p[0][j] + 0.5 * (p[i][j] - p[0][j]);
          fv[i] = eval(p[i]);
        }
      }
    }
  }
  size_t best = 0;
  for (size_t i = 1; i <= n; ++i)
    if (fv[i] < fv[best]) best = i;
  if (evals_out) *evals_out = evals;
  return p[best];
}


// ---- the paper's PI on the simulator (section V-A: "oscillations around the reference
// angle ... especially for low-angle references") ----------------------------------------

struct PiBand {
  std::string name;
  double lo, hi;       // reference band
  int holds = 0;
  int oscillating = 0;  // holds whose steady part swings across the reference
  double rmse = 0.0;    // RMS tracking error over the steady parts
  double p2p = 0.0;     // mean peak-to-peak of the angle over the steady parts
};

// The published PI gains on ValveEnv with the 5 s schedule (references held 100 steps).
// A hold's steady part is its last 3 s; it "oscillates" when the angle's peak-to-peak there
// exceeds kOscillationP2p (10x the sensor noise) and the error changes sign at least twice.
std::vector<PiBand> pi_check(const ValveParams& v, int episodes, uint64_t seed,
                             std::ostream* trace = nullptr) {
  constexpr double kOscillationP2p = 0.03;
  constexpr int kHold = 100, kSteadyFrom = 40;
  std::vector<PiBand> bands = {{"low (ref < 0.35)", 0.0, 0.35}, {"mid", 0.35, 0.65},
                               {"high (ref >= 0.65)", 0.65, 1.01}};
  EnvConfig ec;
  ec.schedule = "5s";
  ec.episode_steps = 4 * kHold;
  ec.initial = "rest";
  ValveEnv env(ec, v, std::make_unique<SimulatedValve>(v));
  PiGuide pi({v.paper.r0, v.paper.r1}, v.control_range());
  std::vector<double> se(bands.size(), 0.0);
  std::vector<int> n(bands.size(), 0);
  for (int ep = 0; ep < episodes; ++ep) {
    Observation x = env.reset(seed + ep);
    for (int h = 0; h < 4; ++h) {
      const double ref = x[valve_obs::kReference];
      std::vector<double> err;
      for (int k = 0; k < kHold; ++k) {
        const double u = pi.control(x);
        const StepResult r = env.step(u);
        if (trace)
          *trace << ep << "," << r.info.time_s << "," << ref << "," << r.info.output << "," << u
                 << "\n";
        if (k >= kSteadyFrom) err.push_back(r.info.output - ref);
        x = r.observation;
      }
      size_t b = 0;
      while (b + 1 < bands.size() && ref >= bands[b].hi) ++b;
      PiBand& band = bands[b];
      const auto [mn, mx] = std::minmax_element(err.begin(), err.end());
      int crossings = 0;
      for (size_t k = 1; k < err.size(); ++k) crossings += (err[k] > 0) != (err[k - 1] > 0);
      ++band.holds;
      band.p2p += *mx - *mn;
      band.oscillating += (*mx - *mn > kOscillationP2p && crossings >= 2);
      for (double e : err) se[b] += e * e;
      n[b] += static_cast<int>(err.size());
    }
  }
  for (size_t b = 0; b < bands.size(); ++b) {
    if (bands[b].holds) bands[b].p2p /= bands[b].holds;
    bands[b].rmse = n[b] ? std::sqrt(se[b] / n[b]) : 0.0;
  }
  return bands;
}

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
  out << "plant:\n";
  YamlLines lines;
  lines.indent = "  ";
  PlantParams plant = v.plant;
  plant.visit(lines);
  out << lines.out.str();
  return out.str();
}

nlohmann::json to_json(const Evaluation& e, const ValveParams& v) {
  nlohmann::json j;
  j["valve"] = v.name;
  j["a"] = e.a;
  j["b1"] = e.b1;
  j["b2"] = e.b2;
  j["a_std"] = e.a_std;
  j["b1_std"] = e.b1_std;
  j["b2_std"] = e.b2_std;
  nlohmann::json per_seed = nlohmann::json::array();
  for (const auto& m : e.models) per_seed.push_back({{"a", m.a}, {"b1", m.b1}, {"b2", m.b2}, {"rmse", m.rmse}, {"mean_angle", m.mean_angle}});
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
  j["target"] = {{"a", v.paper.a}, {"b1", v.paper.b1}, {"b2", v.paper.b2}, {"pwm_max", v.paper.pwm_max}};
  const bool arx_ok = std::abs(e.a - v.paper.a) <= kTolA && std::abs(e.b1 - v.paper.b1) <= kTolB &&
                      std::abs(e.b2 - v.paper.b2) <= kTolB;
  const bool closing_ok = !std::isnan(s.closing_pwm) &&
                          std::abs(s.closing_pwm - v.paper.pwm_max) <= kTolClosing + 1e-9;
  j["arx_ok"] = arx_ok;
  j["closing_ok"] = closing_ok;
  j["hysteresis_ok"] = s.max_gap > 0.0 && s.gap_low > 0.0 && s.gap_high > 0.0 &&
                       s.stop_lag != s.rest_lag;
  return j;
}

void print_evaluation(const Evaluation& e, const ValveParams& v, const std::string& what) {
  const StaircaseResult& s = e.staircase;
  std::cout << fmt::format("{} ({}):\n", v.name, what);
  std::cout << fmt::format("  ARX over {} seeds: a = {:.3f} +/- {:.3f}  b1 = {:.3f} +/- {:.3f}  "
                           "b2 = {:.3f} +/- {:.3f}   (paper {:.2f} {:.2f} {:.2f})\n",
                           e.models.size(), e.a, e.a_std, e.b1, e.b1_std, e.b2, e.b2_std, v.paper.a,
                           v.paper.b1, v.paper.b2);
  std::cout << fmt::format("  staircase: closing PWM {} (crossing {:.3f}, paper {:.2f}), release "
                           "PWM {}, lag at stop/rest {}/{}, max gap {:.3f} at {:.2f}, gap low/high "
                           "{:.3f}/{:.3f} (asymmetry {:.2f}), spread std mean {:.3f} max {:.3f}, max "
                           "range {:.3f}\n",
                           format_number(s.closing_pwm), s.closing_crossing, v.paper.pwm_max,
                           format_number(s.release_pwm), format_number(s.stop_lag),
                           format_number(s.rest_lag), s.max_gap, s.max_gap_pwm, s.gap_low,
                           s.gap_high, s.gap_asymmetry, s.spread_mean_std, s.spread_max_std,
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
  opts.add_options()
      ("valve", "valve name (valve1, valve2, valve3) or parameter file", cxxopts::value<std::string>())
      ("seeds", "identification seeds for the evaluation", cxxopts::value<int>()->default_value("5"))
      ("seed-base", "first evaluation seed", cxxopts::value<uint64_t>()->default_value("1"))
      ("search", "search the free parameters (Nelder-Mead)")
      ("free", "comma-separated free parameters for --search",
       cxxopts::value<std::string>()->default_value("spring_rise,spring_cubic,viscous,latency_s"))
      ("calibration-seeds", "identification seeds used by the search",
       cxxopts::value<int>()->default_value("20"))
      ("calibration-seed-base", "first search seed (disjoint from the evaluation seeds)",
       cxxopts::value<uint64_t>()->default_value("1001"))
      ("max-evals", "objective evaluations for the search", cxxopts::value<int>()->default_value("250"))
      ("amplitude", "PRBS amplitude", cxxopts::value<double>()->default_value("0.05"))
      ("staircase-max", "top PWM of the evaluation staircase (default: PWM_MAX + 0.10; the "
       "paper's own test stops at PWM_MAX)", cxxopts::value<double>())
      ("set", "override a plant parameter before evaluating: key=value (repeatable)",
       cxxopts::value<std::vector<std::string>>())
      ("out", "write the (calibrated) valve parameter file here", cxxopts::value<std::string>())
      ("note", "a comment line for the written file's header (e.g. where --valve came from)",
       cxxopts::value<std::vector<std::string>>())
      ("pi", "also run the paper's PI (published gains) on the 5 s schedule for N episodes",
       cxxopts::value<int>()->default_value("0"))
      ("pi-trace", "write the PI runs as CSV (episode,time_s,reference,angle,control)",
       cxxopts::value<std::string>())
      ("groups", "robustness: also evaluate N disjoint seed groups (ARX over --seeds seeds and one "
       "staircase each, seeds from 5000) and count how many meet each target",
       cxxopts::value<int>()->default_value("0"))
      ("json", "print one JSON object on stdout")
      ("h,help", "print this help");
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
  IdentificationConfig id;
  id.amplitude = args["amplitude"].as<double>();
  if (args.count("staircase-max")) {
    if (args.count("search")) throw ConfigError("--staircase-max: not with --search (the search needs headroom above PWM_MAX)");
    g_staircase_top = args["staircase-max"].as<double>();
  }
  const int seeds = args["seeds"].as<int>();
  const uint64_t seed_base = args["seed-base"].as<uint64_t>();
  const bool json = args.count("json") > 0;
  std::ostringstream log;

  nlohmann::json report;
  if (args.count("search")) {
    std::vector<std::string> names;
    std::stringstream ss(args["free"].as<std::string>());
    for (std::string item; std::getline(ss, item, ',');) {
      if (!free_parameters().count(item)) {
        std::string known;
        for (const auto& kv : free_parameters()) known += (known.empty() ? "" : ", ") + kv.first;
        throw ConfigError("--free: unknown parameter '" + item + "' (known: " + known + ")");
      }
      names.push_back(item);
    }
    std::vector<double> x0, step, lo, hi;
    for (const auto& n : names) {
      const FreeParameter& f = free_parameters().at(n);
      x0.push_back(valve.plant.*(f.field));
      step.push_back(f.step);
      lo.push_back(f.lo);
      hi.push_back(f.hi);
    }
    const int cal_seeds = args["calibration-seeds"].as<int>();
    const uint64_t cal_base = args["calibration-seed-base"].as<uint64_t>();
    auto with = [&](const std::vector<double>& x) {
      ValveParams v = valve;
      for (size_t i = 0; i < names.size(); ++i) v.plant.*(free_parameters().at(names[i]).field) = x[i];
      return v;
    };
    auto objective = [&](const std::vector<double>& x) {
      // 20 staircase repeats: the closing PWM of 5 repeats is too noisy a target.
      return evaluate(with(x), id, cal_base, cal_seeds, cal_base + 500, 20).objective;
    };
    const double j0 = objective(x0);
    int evals = 0;
    const auto best = nelder_mead(objective, x0, step, lo, hi, args["max-evals"].as<int>(), 1e-4,
                                  !json, &evals);
    valve = with(best);
    const double j1 = objective(best);
    if (!json) std::cout << fmt::format("search: J {:.4f} -> {:.4f} in {} evaluations\n", j0, j1, evals);
    log << fmt::format("# search over {} on seeds {}..{}: J {:.4f} -> {:.4f} in {} evaluations\n",
                       args["free"].as<std::string>(), cal_base, cal_base + cal_seeds - 1, j0, j1, evals);
    for (size_t i = 0; i < names.size(); ++i) {
      if (!json) std::cout << fmt::format("  {} = {}\n", names[i], format_number(best[i]));
      report["search"][names[i]] = best[i];
    }
    report["search"]["objective_before"] = j0;
    report["search"]["objective_after"] = j1;
    report["search"]["evaluations"] = evals;
  }

  const Evaluation e = evaluate(valve, id, seed_base, seeds, seed_base + 100);
  nlohmann::json ej = to_json(e, valve);
  for (auto it = report.begin(); it != report.end(); ++it) ej[it.key()] = it.value();
  ej["amplitude"] = id.amplitude;
  if (const int episodes = args["pi"].as<int>(); episodes > 0) {
    std::ofstream trace;
    if (args.count("pi-trace")) {
      trace.open(args["pi-trace"].as<std::string>());
      if (!trace) throw ConfigError("--pi-trace: cannot write " + args["pi-trace"].as<std::string>());
      trace << "episode,time_s,reference,angle,control\n";
    }
    for (const PiBand& b : pi_check(valve, episodes, seed_base, trace.is_open() ? &trace : nullptr)) {
      ej["pi"][b.name] = {{"holds", b.holds}, {"oscillating", b.oscillating}, {"rmse", b.rmse}, {"p2p", b.p2p}};
      if (!json)
        std::cout << fmt::format("PI {:<20} holds {:3d}  oscillating {:3d}  steady rmse {:.4f}  "
                                 "mean peak-to-peak {:.4f}\n",
                                 b.name, b.holds, b.oscillating, b.rmse, b.p2p);
    }
  }
  if (const int groups = args["groups"].as<int>(); groups > 0) {
    constexpr uint64_t kGroupSeedBase = 5000;
    int arx_ok = 0, closing_ok = 0, hysteresis_ok = 0, spread_ok = 0;
    double worst_a = 0, worst_b1 = 0, worst_b2 = 0;
    for (int g = 0; g < groups; ++g) {
      const uint64_t base = kGroupSeedBase + static_cast<uint64_t>(g) * seeds;
      const Evaluation ge = evaluate(valve, id, base, seeds, kGroupSeedBase + 100000 + g);
      const nlohmann::json gj = to_json(ge, valve);
      arx_ok += gj["arx_ok"].get<bool>();
      closing_ok += gj["closing_ok"].get<bool>();
      const StaircaseResult& st = ge.staircase;
      hysteresis_ok += st.max_gap > kMinGap && st.gap_low > 0 && st.gap_high > 0 &&
                       (st.stop_lag > st.rest_lag || std::abs(st.gap_asymmetry) > kMinGapAsymmetry);
      spread_ok += st.spread_mean_std > kMinSpread;
      worst_a = std::max(worst_a, std::abs(ge.a - valve.paper.a));
      worst_b1 = std::max(worst_b1, std::abs(ge.b1 - valve.paper.b1));
      worst_b2 = std::max(worst_b2, std::abs(ge.b2 - valve.paper.b2));
    }
    ej["groups"] = {{"groups", groups}, {"arx_ok", arx_ok}, {"closing_ok", closing_ok},
                    {"hysteresis_ok", hysteresis_ok}, {"spread_ok", spread_ok},
                    {"worst_abs_error", {{"a", worst_a}, {"b1", worst_b1}, {"b2", worst_b2}}}};
    if (!json)
      std::cout << fmt::format("robustness over {} disjoint seed groups: ARX within tolerance {}, "
                               "closing PWM {}, asymmetric hysteresis (gap > {}) {}, spread > {} {}; "
                               "worst |error| a {:.3f} b1 {:.3f} b2 {:.3f}\n",
                               groups, arx_ok, closing_ok, kMinGap, hysteresis_ok, kMinSpread,
                               spread_ok, worst_a, worst_b1, worst_b2);
  }
  if (json) {
    std::cout << ej.dump() << "\n";
  } else {
    print_evaluation(e, valve, fmt::format("evaluation seeds {}..{}, PRBS {:.2f} +/- {:.2f}",
                                           seed_base, seed_base + seeds - 1, id.centre, id.amplitude));
  }

  if (args.count("out")) {
    std::ostringstream cmd;
    cmd << "valverl";
    for (int i = 0; i < argc; ++i) {
      const std::string a = argv[i];
      cmd << " " << (a.find(' ') == std::string::npos ? a : "'" + a + "'");
    }
    std::ostringstream header;
    header << fmt::format("# {}: simulated valve of the paper (Daoudi et al.), calibrated by valverl {} ({}).\n",
                          valve.name, kVersion, git_describe());
    header << "# Reproduce: " << cmd.str() << "\n";
    if (args.count("note"))
      for (const auto& n : args["note"].as<std::vector<std::string>>()) header << "# " << n << "\n";
    header << log.str();
    header << fmt::format(
        "# Evaluation (seeds {}..{}, PRBS {:.2f} +/- {:.2f}): a {:.3f}+/-{:.3f}, b1 {:.3f}+/-{:.3f}, "
        "b2 {:.3f}+/-{:.3f}; closing PWM {}; max gap {:.3f}; spread std {:.3f}.\n",
        seed_base, seed_base + seeds - 1, id.centre, id.amplitude, e.a, e.a_std, e.b1, e.b1_std, e.b2,
        e.b2_std, format_number(e.staircase.closing_pwm), e.staircase.max_gap,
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
