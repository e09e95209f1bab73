// A tracking task on a linear ARX plant of any order (envs/arx_plant.h): the second env
// family, registered as `arx`. The same task as the valve's (section II-C) on a plant that
// is exactly the model class of section III-A:
//
//   env: {type: arx, preset: valve1}                      # the paper's valve-1 model
//   env: {type: arx, preset: none, a: [1.2, -0.4], b: [0.1, 0.05, 0.02], c: 0.1}
//   env: {type: arx, preset: none, a: [0.8], b: [[0.05, 0.08], [0.03, 0.0]], c: 0.0,
//         control_min: 0, control_max: 1, input_min: [0], input_max: [1]}   # two inputs
//
//   cost        c_t = |y_t - y_ref_t|, y_t the plant's output before the sensor noise
//   observation [y_ref_t, y~_{t-1}, y~_t, u_{t-1}, y~_{t-2}, ..., y~_{t-na+1},
//                u_{t-2}, ..., u_{t-nb+1}],  y~ = y + N(0, sensor_noise)
//               named reference, previous_output, output, previous_control, then
//               output[t-k] and control[t-k] (core/observation_names.h; the valve's names
//               angle, previous_angle, angle[t-k] find the same entries): with the lags the
//               window is the plant's whole state. Each input j >= 1 of a multi-input model
//               appends u_{j,t-1}, u_{j,t-2}, ..., u_{j,t-nb+1}, named previous_control.j,
//               control.j[t-k]
//   control     one channel per column of b (control, control.1, ...), each clamp_U(u) on its
//               own range; a non-finite u applies its minimum; clamps are counted
//   references  from the schedule registry (core/schedule.h), drawn from their own stream
//
// A preset names a valve (valve1, valve2, valve3 or a valve file): its `paper:` ARX model in
// the valve's units (c = 1 - a: rest at 1 with u = 0; stops at 0 and 1), its control range
// U, its sensor noise and the paper's PI gains. Any key given overrides the preset's value.
// The spec publishes pi.r0, pi.r1 (if known) and, for models of order (1, 2) or less,
// arx.a, arx.b1, arx.b2: what the PI guide needs (`gains: preset` or `gains: design`); of a
// multi-input model, input j's column of b also as arx.b1.j, arx.b2.j, which a guide on
// channel j designs from (agents/guides/guide.h). pi.r0, pi.r1 are one pair for the env.
#pragma once

#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/env.h"
#include "core/random.h"
#include "core/schedule.h"
#include "envs/arx_plant.h"
#include "envs/valve_plant.h"

namespace valverl {

struct ArxEnvConfig {
  std::string type = "arx";
  std::string preset = "valve1";  // a valve whose paper model fills the defaults; none: none
  ArxParams model;                // a, b, c, output_min, output_max, process_noise, sensor_noise
  double control_min = 0.0;       // control range U (of the first input)
  double control_max = 0.8;
  // The ranges of the inputs after the first, one entry each (empty: [control_min,
  // control_max] for every input).
  std::vector<double> input_min, input_max;
  double pi_r0 = std::numeric_limits<double>::quiet_NaN();  // published as pi.r0 (nan: none)
  double pi_r1 = std::numeric_limits<double>::quiet_NaN();
  std::string schedule = "random";  // reference schedule spec (docs/schedules.md)
  int episode_steps = 100;          // time limit
  double reference_min = 0.1;  // the schedule's references lie in [reference_min, reference_max]
  double reference_max = 0.9;
  double period_s = kValvePeriodS;  // sample period T [s]: dates the samples for the schedule
  std::string initial = "random";   // random: at rest under a random u in U; rest: under u = 0

  template <class V>
  void visit(V& v) {
    v("type", type, "environment type (registered name)");
    v("preset", preset,
      "valve whose paper ARX model, U, sensor noise and PI gains are the defaults (none: no "
      "preset)");
    model.visit(v);
    v("control_min", control_min, "lower end of the control range U", Range{-1e6, 1e6});
    v("control_max", control_max, "upper end of the control range U", Range{-1e6, 1e6});
    v("input_min", input_min,
      "lower ends of the ranges of inputs 2.. of a multi-input b, one each (empty: control_min)",
      Range{-1e6, 1e6});
    v("input_max", input_max,
      "upper ends of the ranges of inputs 2.. of a multi-input b, one each (empty: control_max)",
      Range{-1e6, 1e6});
    v("pi_r0", pi_r0, "PI gain r0 published as pi.r0 (nan: none)");
    v("pi_r1", pi_r1, "PI gain r1 published as pi.r1 (nan: none)");
    v("schedule", schedule, "reference schedule: name[:argument][,key=value] (docs/schedules.md)");
    v("episode_steps", episode_steps, "steps per episode", Range{1, 1e7});
    v("reference_min", reference_min, "lowest reference", Range{-1e6, 1e6});
    v("reference_max", reference_max, "highest reference", Range{-1e6, 1e6});
    v("period_s", period_s, "sample period [s]", Range{1e-6, 1e3});
    v("initial", initial, "episode start", OneOf{"rest", "random"});
  }
  void validate(const YamlReader& r) const;
  // The range of input k (0: U).
  ControlRange input_range(int k) const;
  ScheduleContext schedule_context(const std::string& file, const std::string& key) const;
};

// Reads an `arx` env section: the preset's values first, then every key given over them.
ArxEnvConfig read_arx_env_config(const YAML::Node& node, const std::string& file,
                                 const std::string& key = "env");

class ArxEnv : public Env {
 public:
  explicit ArxEnv(const ArxEnvConfig& config);

  Observation reset(std::optional<uint64_t> seed = std::nullopt) override;
  const StepResult& step(const Action& u) override;
  const EnvSpec& spec() const override { return spec_; }
  YAML::Node resolved_config() const override;

  const ArxPlant& plant() const { return plant_; }
  const ArxState& state() const { return state_; }
  double reference() const { return reference_; }

 private:
  void observe(Observation& x) const;  // writes in place (sized once)

  ArxEnvConfig config_;
  ArxPlant plant_;
  ControlRange range_;
  std::vector<ControlRange> ranges_;  // every input's, range_ first
  EnvSpec spec_;
  std::unique_ptr<Schedule> schedule_;  // draws from reference_rng_
  Rng reference_rng_;  // references and start controls: the same for every controller
  Rng plant_rng_;      // process noise
  Rng noise_rng_;      // sensor noise
  ArxState state_;
  ArxState next_state_;           // step()'s output buffer, swapped with state_
  std::vector<double> measured_;  // y~_t, y~_{t-1}, ...: the observed output lags
  double reference_ = 0.5;
  int t_ = 0;
  int64_t clamp_count_ = 0;
  bool seeded_ = false;
  StepResult result_;              // what step() returns, rewritten in place
  double u_[kMaxActionSize] = {};  // step()'s clamped controls
};

}  // namespace valverl
