// One valve of the family: a parameter file envs/valves/<name>.yaml, embedded in the binary
// so that `--valve valve1` works from any directory; a path to a file works too.
#pragma once

#include <string>
#include <vector>

#include "core/env.h"
#include "envs/valve_plant.h"

namespace valverl {

// What the paper published for this valve (sections II-B and III-A): the calibration
// targets and the PI presets.
struct PaperValues {
  double pwm_max = 0.65;  // PWM that drives the plate to its stop in the staircase test
  double a = 0.78;        // ARX model alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2}
  double b1 = -0.18;
  double b2 = -0.23;
  double r0 = -2.28;  // published PI gains (zeta = 1, t_R = 0.8 s)
  double r1 = 1.83;

  template <class V>
  void visit(V& v) {
    v("pwm_max", pwm_max, "PWM closing the plate in the staircase test", Range{0.0, 1.0});
    v("a", a, "published ARX pole", Range{-1.0, 1.0});
    v("b1", b1, "published ARX gain on u_{t-1}", Range{-10.0, 10.0});
    v("b2", b2, "published ARX gain on u_{t-2}", Range{-10.0, 10.0});
    v("r0", r0, "published PI gain r0", Range{-100.0, 100.0});
    v("r1", r1, "published PI gain r1", Range{-100.0, 100.0});
  }
};

// The PI this valve ships with where it is not the paper's: a variant valve (e.g. the vehicle
// set) gets a PI tuned for it (tools/pi_grid.py), since the paper's gains were tuned for the
// paper's valves. r0 = r1 = 0 (the default; a PI with no gains) means the paper's.
struct PiPreset {
  double r0 = 0.0;
  double r1 = 0.0;
  std::string tuned_by;  // how the gains were found (free text, for the record)

  bool set() const { return r0 != 0.0 || r1 != 0.0; }
  template <class V>
  void visit(V& v) {
    v("r0", r0, "this valve's PI gain r0 (0 with r1 = 0: the paper's)", Range{-100.0, 100.0});
    v("r1", r1, "this valve's PI gain r1", Range{-100.0, 100.0});
    v("tuned_by", tuned_by, "how these gains were found");
  }
};

struct ValveParams {
  std::string name = "valve";
  double control_min = 0.0;  // control range U (section II-C) [PWM duty]
  double control_max = 0.8;
  PaperValues paper;
  PiPreset pi;
  PlantParams plant;
  std::string source;  // where it was loaded from (not a YAML key)

  ControlRange control_range() const { return {control_min, control_max}; }
  // The PI preset (`gains: preset`): the valve's own if it has one, else the paper's.
  double preset_r0() const { return pi.set() ? pi.r0 : paper.r0; }
  double preset_r1() const { return pi.set() ? pi.r1 : paper.r1; }

  template <class V>
  void visit(V& v) {
    v("name", name, "valve name");
    v("control_min", control_min, "lower end of the control range U", Range{0.0, 1.0});
    v("control_max", control_max, "upper end of the control range U", Range{0.0, 1.0});
    v("paper", paper, "values published in the paper for this valve");
    v("pi", pi, "the PI preset where it is not the paper's (variant valves)");
    v("plant", plant, "physical parameters of the simulator");
  }
  void validate(const YamlReader& r) const {
    if (control_max <= control_min)
      r.fail("control_max", "must exceed control_min (" + std::to_string(control_min) + ")");
  }
};

// The names of the embedded valve files.
std::vector<std::string> embedded_valve_names();
// `name_or_path` is an embedded name (valve1) or a YAML file path. Throws ConfigError.
ValveParams load_valve(const std::string& name_or_path);
// Parses a valve from YAML text; `source` names it in errors.
ValveParams parse_valve(const std::string& yaml_text, const std::string& source);

}  // namespace valverl
