// The paper's tracking task (section II-C) on any valve backend, simulated or real.
//
// The task owns everything that is not the valve: references, injected noise, clamping to
// the control range U, the observation, the cost, the episode's time limit. The backend
// only holds a PWM for one period and returns the next sample.
//
//   cost        c_t = |alpha_t - alpha_ref_t|, alpha_t the sensor reading without the
//               injected output noise (the noise disturbs what the controller sees, not
//               what the valve does)
//   observation [alpha_ref_t, alpha~_{t-1}, alpha~_t, u_{t-1}], alpha~ = alpha + N(0, s_out)
//               (then the episode's supply / nominal with observe_supply)
//   applied PWM clamp_U(clamp_U(u) + N(0, s_ctl)); a commanded u outside U is counted
//   action      one channel, "pwm" (the duty u in U)
#pragma once

#include <yaml-cpp/yaml.h>

#include <map>
#include <memory>
#include <optional>
#include <string>

#include "core/config.h"
#include "core/env.h"
#include "core/random.h"
#include "core/registry.h"
#include "core/schedule.h"
#include "envs/valve_backend.h"
#include "envs/valve_params.h"

namespace valverl {

struct NoiseConfig {
  double output_std = 0.0;   // std of the noise added to the observed angle
  double control_std = 0.0;  // std of the noise added to the applied PWM

  template <class V>
  void visit(V& v) {
    v("output_std", output_std, "std of noise on the observed angle", Range{0.0, 1.0});
    v("control_std", control_std, "std of noise on the applied PWM", Range{0.0, 1.0});
  }
};

struct EnvConfig {
  std::string type = "valve";    // registered env: "valve" (simulator), "hardware" (bench)
  std::string valve = "valve1";  // embedded valve name or parameter-file path
  // A registered schedule spec (core/schedule.h, docs/schedules.md): random (one reference
  // per episode, training, section II-C), 5s / 2.5s (the tracking tests of section V-A),
  // steps:1.5s, sine:4s, ...
  std::string schedule = "random";
  int episode_steps = 100;     // time limit; 100 steps = 5 s
  double reference_min = 0.1;  // references are uniform in [reference_min, reference_max]
  double reference_max = 0.9;
  // How an episode starts: rest (PWM 0 for settle_steps), random (a random PWM in U for
  // settle_steps: a random start angle), continue (where the last episode left the plate).
  std::string initial = "random";
  int settle_steps = 20;
  NoiseConfig noise;
  // The episode's supply over the valve's nominal as a fifth observation entry, "supply" (what
  // an ECU's battery-voltage input gives it; envs/valves/*_vehicle.yaml draw it per episode).
  bool observe_supply = false;
  YAML::Node hardware;  // the bench's options (port, baud, ...), read by the hardware env
  std::string port;     // shorthand for hardware.port: env: {type: hardware, port: /dev/ttyACM0}

  template <class V>
  void visit(V& v) {
    v("type", type, "environment type (registered name)");
    v("valve", valve, "valve name (valve1, valve2, valve3) or parameter file");
    v("schedule", schedule, "reference schedule: name[:argument][,key=value] (docs/schedules.md)");
    v("episode_steps", episode_steps, "steps per episode (one control period each)", Range{1, 1e7});
    v("reference_min", reference_min, "lowest reference angle", Range{0.0, 1.0});
    v("reference_max", reference_max, "highest reference angle", Range{0.0, 1.0});
    v("initial", initial, "episode start", OneOf{"rest", "random", "continue"});
    v("settle_steps", settle_steps, "steps to settle before an episode", Range{0, 10000});
    v("noise", noise, "noise injected by the task");
    v("observe_supply", observe_supply,
      "append the episode's motor supply / the valve's nominal to the observation (\"supply\"; "
      "simulated valves only: the bench has no supply input)");
    v("hardware", hardware, "bench options (hardware env only)");
    v("port", port, "bench serial device, shorthand for hardware.port (hardware env only)");
  }
  void validate(const YamlReader& r) const {
    if (reference_max < reference_min)
      r.fail("reference_max", "must be >= reference_min (" + std::to_string(reference_min) + ")");
    make_schedule(schedule, schedule_context(r.file(), r.key_path("schedule")));
  }
  // What the schedule is built for, checked before a backend exists: the valves' period
  // (kValvePeriodS); ValveEnv builds it again for its backend's own period.
  ScheduleContext schedule_context(const std::string& file, const std::string& key) const;
};

// The observation's entries, in order (section II-C), and where each one is.
namespace valve_obs {
constexpr int kReference = 0, kPreviousAngle = 1, kAngle = 2, kPreviousControl = 3;
}
inline const std::vector<std::string>& valve_observation_names() {
  static const std::vector<std::string> names = {"reference", "previous_angle", "angle",
                                                 "previous_control"};
  return names;
}

class ValveEnv : public Env {
 public:
  ValveEnv(const EnvConfig& config, const ValveParams& valve,
           std::unique_ptr<ValveBackend> backend);

  Observation reset(std::optional<uint64_t> seed = std::nullopt) override;
  const StepResult& step(const Action& u) override;
  // Metadata: the paper's PI gains (pi.r0, pi.r1) and ARX model (arx.a, arx.b1, arx.b2).
  const EnvSpec& spec() const override { return spec_; }
  YAML::Node resolved_config() const override { return to_yaml(config_); }

  const EnvConfig& config() const { return config_; }
  const ValveParams& valve() const { return valve_; }
  ValveBackend& backend() { return *backend_; }
  double reference() const { return reference_; }
  int64_t clamp_count() const { return clamp_count_; }

 private:
  void settle(double pwm);
  void observe(Observation& x) const;  // writes in place (sized once)

  EnvConfig config_;
  ValveParams valve_;
  ControlRange range_;
  std::unique_ptr<ValveBackend> backend_;
  EnvSpec spec_;
  Rng reference_rng_;  // references and start PWMs: the same for every controller
  Rng plant_rng_;      // the valve's own randomness
  Rng noise_rng_;      // injected noise
  int t_ = 0;
  std::unique_ptr<Schedule> schedule_;  // draws from reference_rng_
  double reference_ = 0.5;
  double sensor_angle_ = 1.0;
  double observed_angle_ = 1.0;
  double previous_observed_angle_ = 1.0;
  double previous_control_ = 0.0;
  int64_t clamp_count_ = 0;
  bool seeded_ = false;
  bool failed_ = false;  // the backend returned kError: no step until reset()
  StepResult result_;    // what step() returns, rewritten in place
};

// The registered env `config.type` names ("valve", "hardware"), built from a typed config;
// `file` names the config file in error messages.
std::unique_ptr<Env> make_env(const EnvConfig& config, const std::string& file);
// The valve task's config from an experiment's `env:` section (ConfigError if it is not
// one: the CLI's valve-only commands use it).
EnvConfig read_valve_env_config(const YAML::Node& env, const std::string& file);
// The spec of the simulated task on `valve` (tests and valve-only commands).
EnvSpec valve_spec(const ValveParams& valve, const EnvConfig& config = {});
// What a valve publishes for guides (EnvSpec::metadata).
std::map<std::string, double> valve_metadata(const ValveParams& valve);

}  // namespace valverl
