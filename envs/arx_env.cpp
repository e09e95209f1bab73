#include "envs/arx_env.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/env_test_config.h"
#include "core/observation_names.h"
#include "envs/valve_params.h"

namespace valverl {

namespace {
// Sub-stream ids of the episode generator (the valve task's).
constexpr uint64_t kReferenceStream = 1, kPlantStream = 2, kNoiseStream = 3;

// The defaults a preset gives: the valve's published model in its units, U, sensor, PI.
ArxEnvConfig preset_config(const std::string& preset, const std::string& file,
                           const std::string& key) {
  ArxEnvConfig c;
  if (preset == "none") {
    c.preset = "none";
    return c;
  }
  ValveParams valve;
  try {
    valve = load_valve(preset);
  } catch (const ConfigError& e) {
    throw ConfigError(file + ": key '" + key + ".preset': " + e.what() + ", or none");
  }
  c.preset = preset;
  c.model = paper_arx_params(valve.paper.a, valve.paper.b1, valve.paper.b2);
  c.model.sensor_noise = valve.plant.sensor_noise;
  c.control_min = valve.control_min;
  c.control_max = valve.control_max;
  c.pi_r0 = valve.preset_r0();
  c.pi_r1 = valve.preset_r1();
  return c;
}

// What an empty `env: {type: arx}` gets: the default preset's values.
PluginDoc arx_doc() {
  return {document_config(preset_config("valve1", "", "")),
          "the defaults are those of preset valve1; another preset replaces the model, U, the "
          "sensor noise and the PI gains with that valve's, and keys given override them"};
}
}  // namespace

void ArxEnvConfig::validate(const YamlReader& r) const {
  model.validate(r);
  if (!(control_max > control_min))
    r.fail("control_max",
           fmt::format("value {} must exceed control_min ({})", control_max, control_min));
  if (reference_max < reference_min)
    r.fail("reference_max",
           fmt::format("value {} is below reference_min ({})", reference_max, reference_min));
  if (std::isnan(pi_r0) != std::isnan(pi_r1)) r.fail("pi_r1", "pi_r0 and pi_r1 go together");
  make_schedule(schedule, schedule_context(r.file(), r.key_path("schedule")));
}

ScheduleContext ArxEnvConfig::schedule_context(const std::string& file,
                                               const std::string& key) const {
  ScheduleContext ctx;
  ctx.period_s = period_s;
  ctx.episode_steps = episode_steps;
  ctx.reference_min = reference_min;
  ctx.reference_max = reference_max;
  ctx.file = file;
  ctx.key = key;
  return ctx;
}

ArxEnvConfig read_arx_env_config(const YAML::Node& node, const std::string& file,
                                 const std::string& key) {
  if (node && !node.IsNull() && !node.IsMap())
    throw ConfigError(file + ": key '" + key + "': expected a mapping");
  std::string preset = "valve1";
  if (node && node.IsMap() && node["preset"]) {
    if (!node["preset"].IsScalar())
      throw ConfigError(file + ": key '" + key + ".preset': expected a name");
    preset = node["preset"].Scalar();
  }
  ArxEnvConfig c = preset_config(preset, file, key);
  YamlReader reader(node, file, key);
  c.visit(reader);
  reader.finish();
  c.validate(reader);
  return c;
}

ArxEnv::ArxEnv(const ArxEnvConfig& config)
    : config_(config), plant_(config.model), range_{config.control_min, config.control_max} {
  schedule_ = make_schedule(config_.schedule, config_.schedule_context("env config", "schedule"));
  const ArxParams& p = config_.model;
  state_ = plant_.steady_state(range_.clamp(0.0));
  measured_.assign(state_.y.size(), 0.0);

  spec_.name = config_.preset == "none" ? fmt::format("arx(na={}, nb={})", p.na(), p.nb())
                                        : fmt::format("arx({})", config_.preset);
  // The generic vocabulary (core/observation_names.h); a guide asking for the valve's
  // `angle` finds `output`.
  spec_.observation_names = {obs::kReference, obs::kPreviousOutput, obs::kOutput,
                             obs::kPreviousControl};
  for (int k = 2; k < p.na(); ++k) spec_.observation_names.push_back(obs::output_lag(k));
  for (int k = 2; k < p.nb(); ++k) spec_.observation_names.push_back(obs::control_lag(k));
  spec_.set_actions({{obs::kControl, range_}});
  spec_.period_s = config_.period_s;
  spec_.max_episode_steps = config_.episode_steps;
  if (!std::isnan(config_.pi_r0)) {
    spec_.metadata["pi.r0"] = config_.pi_r0;
    spec_.metadata["pi.r1"] = config_.pi_r1;
  }
  // The PI design (core/identification.h) is for alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2}:
  // published only when the model is of that form (missing terms are zero).
  if (p.na() <= 1 && p.nb() <= 2) {
    spec_.metadata["arx.a"] = p.na() ? p.a[0] : 0.0;
    spec_.metadata["arx.b1"] = p.b[0];
    spec_.metadata["arx.b2"] = p.nb() > 1 ? p.b[1] : 0.0;
  }
}

// In place: the observation's size is fixed by the model, so after the first step no step
// allocates.
void ArxEnv::observe(Observation& x) const {
  const ArxParams& p = config_.model;
  x.resize(4 + std::max(0, p.na() - 2) + std::max(0, p.nb() - 2));
  x[0] = reference_;
  x[1] = measured_[1];
  x[2] = measured_[0];
  x[3] = state_.u[0];
  std::size_t i = 4;
  for (int k = 2; k < p.na(); ++k) x[i++] = measured_[k];
  for (int k = 2; k < p.nb(); ++k) x[i++] = state_.u[k - 1];
}

Observation ArxEnv::reset(std::optional<uint64_t> seed) {
  if (seed || !seeded_) {
    const Rng root(seed.value_or(0));
    reference_rng_ = root.split(kReferenceStream);
    plant_rng_ = root.split(kPlantStream);
    noise_rng_ = root.split(kNoiseStream);
    seeded_ = true;
  }
  // Drawn whatever the start mode, so the references do not depend on it.
  const double start = reference_rng_.uniform(range_.min, range_.max);
  const double u0 = config_.initial == "rest" ? range_.clamp(0.0) : start;
  state_ = plant_.steady_state(u0, 0.5 * (config_.reference_min + config_.reference_max));
  std::fill(measured_.begin(), measured_.end(), plant_.measure(state_, noise_rng_));
  t_ = 0;
  clamp_count_ = 0;
  reference_ = schedule_->reference(0, reference_rng_);
  Observation x;
  observe(x);
  return x;
}

const StepResult& ArxEnv::step(const Action& action) {
  if (action.size() != 1)
    throw std::invalid_argument(spec_.name + ": an action of " + std::to_string(action.size()) +
                                " channels; the env has 1");
  StepResult& r = result_;
  StepInfo& info = r.info;
  info = StepInfo{};
  const double control = action[0];
  info.commanded_control = control;
  const double u = std::isfinite(control) ? range_.clamp(control) : range_.min;
  info.clamped = u != control;
  clamp_count_ += info.clamped;
  info.control = u;
  info.applied_control = u;

  plant_.step(state_, u, plant_rng_, next_state_);
  std::swap(state_, next_state_);
  ++t_;
  std::rotate(measured_.rbegin(), measured_.rbegin() + 1, measured_.rend());
  measured_[0] = plant_.measure(state_, noise_rng_);
  const double y = ArxPlant::output(state_);
  // The cost is that of the output reached under the reference it was aimed at.
  r.cost = std::abs(y - reference_);
  info.reference = reference_;
  reference_ = schedule_->reference(t_, reference_rng_);

  observe(r.observation);
  r.truncated = t_ >= config_.episode_steps;
  r.terminated = false;  // a linear plant has no terminal states
  info.step = t_;
  info.time_s = t_ * config_.period_s;
  info.output = y;
  info.true_output = y;
  info.observed_output = measured_[0];
  info.clamp_count = clamp_count_;
  return r;
}

VALVERL_REGISTER(
    EnvRegistry, "arx",
    [](const EnvContext& ctx) -> std::unique_ptr<Env> {
      return std::make_unique<ArxEnv>(read_arx_env_config(ctx.config, ctx.file, ctx.key));
    },
    arx_doc);
// The tests' configs: the ARX model of each embedded valve, driven by its published PI.
VALVERL_ENV_TEST("arx", "{type: pi}", [] {
  std::vector<std::string> sections;
  for (const auto& v : embedded_valve_names())
    sections.push_back("{type: arx, preset: " + v + ", episode_steps: 30}");
  return sections;
}());

}  // namespace valverl
