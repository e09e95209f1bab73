#include "envs/valve_env.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "core/env_test_config.h"
#include "envs/simulated_valve.h"

namespace valverl {

namespace {
// Sub-stream ids of the episode generator.
constexpr uint64_t kReferenceStream = 1, kPlantStream = 2, kNoiseStream = 3;
}  // namespace

ValveEnv::ValveEnv(const EnvConfig& config, const ValveParams& valve,
                   std::unique_ptr<ValveBackend> backend)
    : config_(config), valve_(valve), range_(valve.control_range()), backend_(std::move(backend)) {
  ScheduleContext ctx = config_.schedule_context("env config", "schedule");
  ctx.period_s = backend_->period_s();
  schedule_ = make_schedule(config_.schedule, ctx);
  spec_.name = backend_->describe();
  spec_.observation_names = valve_observation_names();
  if (config_.observe_supply) {
    if (!backend_->supply_scale())
      throw ConfigError("key 'env.observe_supply': " + backend_->describe() +
                        " does not measure its supply (only simulated valves do)");
    spec_.observation_names.push_back("supply");
  }
  spec_.set_actions({{"pwm", range_}});
  spec_.period_s = backend_->period_s();
  spec_.max_episode_steps = config_.episode_steps;
  spec_.metadata = valve_metadata(valve_);
}

std::map<std::string, double> valve_metadata(const ValveParams& v) {
  return {{"pi.r0", v.preset_r0()},
          {"pi.r1", v.preset_r1()},
          {"arx.a", v.paper.a},
          {"arx.b1", v.paper.b1},
          {"arx.b2", v.paper.b2}};
}

ScheduleContext EnvConfig::schedule_context(const std::string& file, const std::string& key) const {
  ScheduleContext ctx;
  ctx.period_s = kValvePeriodS;
  ctx.episode_steps = episode_steps;
  ctx.reference_min = reference_min;
  ctx.reference_max = reference_max;
  ctx.file = file;
  ctx.key = key;
  return ctx;
}

void ValveEnv::settle(double pwm) {
  ValveSample s{};
  for (int k = 0; k < config_.settle_steps; ++k) s = backend_->apply(pwm, plant_rng_);
  if (config_.settle_steps > 0) sensor_angle_ = s.angle;
}

Observation ValveEnv::reset(std::optional<uint64_t> seed) {
  if (seed || !seeded_) {
    const Rng root(seed.value_or(0));
    reference_rng_ = root.split(kReferenceStream);
    plant_rng_ = root.split(kPlantStream);
    noise_rng_ = root.split(kNoiseStream);
    seeded_ = true;
    // Without this the plate's state (and its hysteresis) would carry over from whatever
    // ran before, and reset(seed) would not define the episode.
    backend_->restart();
  }
  failed_ = false;
  backend_->begin_episode(plant_rng_);
  // Drawn whatever the start mode, so the references do not depend on it.
  const double start_pwm = reference_rng_.uniform(range_.min, range_.max);
  if (config_.initial == "rest") {
    previous_control_ = range_.clamp(0.0);
    settle(previous_control_);
  } else if (config_.initial == "random") {
    previous_control_ = start_pwm;
    settle(previous_control_);
  }
  t_ = 0;
  clamp_count_ = 0;
  reference_ = schedule_->reference(0, reference_rng_);
  observed_angle_ = sensor_angle_ + config_.noise.output_std * noise_rng_.normal();
  previous_observed_angle_ = observed_angle_;
  Observation x;
  observe(x);
  return x;
}

void ValveEnv::observe(Observation& x) const {
  x.resize(config_.observe_supply ? 5 : 4);
  x[valve_obs::kReference] = reference_;
  x[valve_obs::kPreviousAngle] = previous_observed_angle_;
  x[valve_obs::kAngle] = observed_angle_;
  x[valve_obs::kPreviousControl] = previous_control_;
  if (config_.observe_supply) x[4] = *backend_->supply_scale();
}

const StepResult& ValveEnv::step(const Action& action) {
  if (failed_)
    throw BackendError(backend_->describe() + ": the episode ended in the error state (" +
                       backend_->error() + "); reset() starts a new one");
  if (action.size() != 1)
    throw std::invalid_argument(backend_->describe() + ": an action of " +
                                std::to_string(action.size()) +
                                " channels; the valve has one (pwm)");
  StepResult& r = result_;
  StepInfo& info = r.info;
  info = StepInfo{};
  const double control = action[0];
  info.commanded_control = control;
  const double u = std::isfinite(control) ? range_.clamp(control) : range_.min;
  info.clamped = u != control;
  clamp_count_ += info.clamped;
  info.control = u;
  const double noisy = u + config_.noise.control_std * noise_rng_.normal();
  const double applied = range_.clamp(noisy);
  info.applied_control = applied;

  ValveSample s;
  if (backend_->write_read(applied, plant_rng_, s) != ReturnType::kOk) {
    // The backend's error state (it has commanded PWM 0): this episode is over.
    failed_ = true;
    throw BackendError(backend_->error());
  }
  ++t_;
  sensor_angle_ = s.angle;
  previous_observed_angle_ = observed_angle_;
  observed_angle_ = s.angle + config_.noise.output_std * noise_rng_.normal();
  previous_control_ = u;
  // The cost is that of the state reached under the reference it was aimed at.
  r.cost = std::abs(s.angle - reference_);
  info.reference = reference_;
  reference_ = schedule_->reference(t_, reference_rng_);

  observe(r.observation);
  r.truncated = t_ >= config_.episode_steps;
  r.terminated = false;  // the valve has no terminal states
  info.step = t_;
  info.time_s = t_ * backend_->period_s();
  info.output = s.angle;
  info.true_output = s.plate_angle;
  info.observed_output = observed_angle_;
  info.clamp_count = clamp_count_;
  info.faults = s.faults;
  return r;
}

std::unique_ptr<Env> make_env(const EnvConfig& config, const std::string& file) {
  return make_env(EnvContext{to_yaml(config), file, "env"});
}

EnvSpec valve_spec(const ValveParams& valve, const EnvConfig& config) {
  return ValveEnv(config, valve, std::make_unique<SimulatedValve>(valve)).spec();
}

EnvConfig read_valve_env_config(const YAML::Node& env, const std::string& file) {
  return read_config<EnvConfig>(env, file, "env");
}

VALVERL_REGISTER_CONFIG(EnvRegistry, "valve", EnvConfig,
                        [](const EnvContext& ctx) -> std::unique_ptr<Env> {
                          const auto c = read_config<EnvConfig>(ctx.config, ctx.file, ctx.key);
                          const ValveParams valve = load_valve(c.valve);
                          return std::make_unique<ValveEnv>(
                              c, valve, std::make_unique<SimulatedValve>(valve));
                        });

// The tests' configs: each embedded valve, driven by its PI.
VALVERL_ENV_TEST("valve", "{type: pi}", [] {
  std::vector<std::string> sections;
  for (const auto& v : embedded_valve_names())
    sections.push_back("{type: valve, valve: " + v + ", episode_steps: 30}");
  return sections;
}());

}  // namespace valverl
