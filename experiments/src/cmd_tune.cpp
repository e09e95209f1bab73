// valverl tune: PI gains from an ARX model (section III-A), by pole placement.
#include <cstdio>
#include <string>
#include <vector>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/identification.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

int run_tune(int argc, char** argv) {
  cxxopts::Options options("valverl tune",
                           "PI gains (r0, r1) of eq. 1 from an ARX model (a, b1, b2) for a damping "
                           "ratio and a rise time");
  options.add_options()("a,pole", "ARX pole a (--a A)", cxxopts::value<double>())(
      "b1", "ARX gain b1", cxxopts::value<double>())("b2", "ARX gain b2", cxxopts::value<double>())(
      "valve", "Take (a, b1, b2) from this valve's published model instead",
      cxxopts::value<std::string>())("zeta", "Damping ratio",
                                     cxxopts::value<double>()->default_value("1.0"))(
      "rise-time", "10-90 % rise time [s]", cxxopts::value<double>()->default_value("0.8"))(
      "json", "Print one JSON object on stdout");
  // cxxopts takes no one-letter long options, but the paper's name for the pole is `a`:
  // read `--a X` / `--a=X` as the short option `-a`.
  std::vector<std::string> args(argv, argv + argc);
  std::vector<char*> argv2;
  for (auto& a : args) {
    if (a == "--a")
      a = "-a";
    else if (a.rfind("--a=", 0) == 0)
      a = "--pole=" + a.substr(4);
    argv2.push_back(a.data());
  }
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv2.data(), r)) return 0;
  ArxModel m;
  if (r.count("valve")) {
    const ValveParams v = load_valve(r["valve"].as<std::string>());
    m.a = v.paper.a;
    m.b1 = v.paper.b1;
    m.b2 = v.paper.b2;
  } else {
    for (const char* k : {"a", "b1", "b2"})
      if (!r.count(k)) throw ConfigError(std::string("--") + k + " is required (or give --valve)");
    m.a = r["a"].as<double>();
    m.b1 = r["b1"].as<double>();
    m.b2 = r["b2"].as<double>();
  }
  const double zeta = r["zeta"].as<double>(), rise = r["rise-time"].as<double>();
  if (!(zeta >= 0.1 && zeta <= 5.0))
    throw ConfigError("--zeta: value " + std::to_string(zeta) + " is out of range [0.1, 5]");
  if (!(rise >= 0.05 && rise <= 20.0))
    throw ConfigError("--rise-time: value " + std::to_string(rise) + " is out of range [0.05, 20]");
  if (!(m.a > -1.0 && m.a < 1.0))
    throw ConfigError("--a: value " + std::to_string(m.a) +
                      " is out of range (-1, 1): the model must be stable");
  if (m.b1 + m.b2 == 0.0) throw ConfigError("--b1, --b2: the static gain b1 + b2 must not be zero");
  const PiDesign d = design_pi(m, zeta, rise);
  const StepMetrics s = arx_step_response(m, d.gains);
  if (r.count("json")) {
    print_json({{"r0", d.gains.r0},
                {"r1", d.gains.r1},
                {"a", m.a},
                {"b1", m.b1},
                {"b2", m.b2},
                {"zeta", zeta},
                {"rise_time_s", rise},
                {"dominant_pole", d.dominant_pole_radius},
                {"third_pole", d.third_pole},
                {"arx_rise_time_s", s.rise_time_s},
                {"arx_overshoot", s.overshoot},
                {"arx_settling_time_s", s.settling_time_s}});
  } else {
    std::printf("r0 %.4f   r1 %.4f\n", d.gains.r0, d.gains.r1);
    std::printf(
        "on the ARX model: rise %.2f s, overshoot %.1f %%, settling (2 %%) %.2f s; "
        "poles %.3f (double), %.3f\n",
        s.rise_time_s, 100 * s.overshoot, s.settling_time_s, d.dominant_pole_radius, d.third_pole);
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(tune, "PI gains from an ARX model (pole placement for zeta, t_R)", run_tune);
}  // namespace valverl
