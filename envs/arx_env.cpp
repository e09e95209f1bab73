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
  const int m = model.inputs;
  if (m > kMaxActionSize)
    r.fail("b", fmt::format("{} inputs (columns); valverl takes at most {}", m, kMaxActionSize));
  for (const auto* v : {&input_min, &input_max}) {
    const char* key = v == &input_min ? "input_min" : "input_max";
    if (!v->empty() && static_cast<int>(v->size()) != m - 1)
      r.fail(key, m == 1 ? std::string("the model has one input (b is one list): give none")
                         : fmt::format("{} entries; the model has {} inputs after the first "
                                       "(columns of b), one entry each",
                                       v->size(), m - 1));
  }
  for (int k = 1; k < m; ++k)
    if (!(input_range(k).max > input_range(k).min))
      r.fail("input_max", fmt::format("input {}'s range [{}, {}] is empty", k + 1,
                                      input_range(k).min, input_range(k).max));
  make_schedule(schedule, schedule_context(r.file(), r.key_path("schedule")));
}

ControlRange ArxEnvConfig::input_range(int k) const {
  if (k == 0) return {control_min, control_max};
  return {input_min.empty() ? control_min : input_min[k - 1],
          input_max.empty() ? control_max : input_max[k - 1]};
}

namespace {
// `b` of several inputs, one row per lag and one column per input, into the model's
// row-major coefficients; a list of numbers is one input and is left to the reader.
bool read_input_rows(const YAML::Node& b, const std::string& file, const std::string& key,
                     ArxParams& model) {
  if (!b.IsSequence() || b.size() == 0 || !b[0].IsSequence()) return false;
  const std::string where = file + ": key '" + key + ".b";
  std::vector<double> flat;
  const std::size_t m = b[0].size();
  for (std::size_t j = 0; j < b.size(); ++j) {
    const std::string at = where + "[" + std::to_string(j) + "]";
    if (!b[j].IsSequence() || b[j].size() != m || m == 0)
      throw ConfigError(fmt::format(
          "{}': expected a row of {} numbers (one row per lag, one column per input)", at, m));
    for (std::size_t k = 0; k < m; ++k) {
      const std::string text = b[j][k].IsScalar() ? b[j][k].Scalar() : "";
      double x = 0.0;
      std::size_t used = 0;
      try {
        x = std::stod(text, &used);
      } catch (...) {
        used = 0;
      }
      if (text.empty() || used != text.size())
        throw ConfigError(fmt::format("{}[{}]': value '{}' is not a number", at, k, text));
      if (!(x >= -100.0 && x <= 100.0))
        throw ConfigError(
            fmt::format("{}[{}]': value {} is out of range [-100, 100]", at, k, text));
      flat.push_back(x);
    }
  }
  model.b = flat;
  model.inputs = static_cast<int>(m);
  return true;
}
}  // namespace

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
  YAML::Node rest = node;
  if (node && node.IsMap() && node["b"] && read_input_rows(node["b"], file, key, c.model)) {
    rest = YAML::Clone(node);  // the reader takes the other keys
    rest.remove("b");
  }
  YamlReader reader(rest, file, key);
  c.visit(reader);
  reader.finish();
  c.validate(reader);
  return c;
}

ArxEnv::ArxEnv(const ArxEnvConfig& config)
    : config_(config), plant_(config.model), range_{config.control_min, config.control_max} {
  schedule_ = make_schedule(config_.schedule, config_.schedule_context("env config", "schedule"));
  const ArxParams& p = config_.model;
  for (int k = 0; k < p.inputs; ++k) ranges_.push_back(config_.input_range(k));
  for (int k = 0; k < p.inputs; ++k) u_[k] = ranges_[k].clamp(0.0);  // each input at rest
  state_ = plant_.steady_state(u_);
  measured_.assign(state_.y.size(), 0.0);

  spec_.name = config_.preset == "none" ? fmt::format("arx(na={}, nb={})", p.na(), p.nb())
                                        : fmt::format("arx({})", config_.preset);
  // The generic vocabulary (core/observation_names.h); a guide asking for the valve's
  // `angle` finds `output`.
  spec_.observation_names = {obs::kReference, obs::kPreviousOutput, obs::kOutput,
                             obs::kPreviousControl};
  for (int k = 2; k < p.na(); ++k) spec_.observation_names.push_back(obs::output_lag(k));
  for (int k = 2; k < p.nb(); ++k) spec_.observation_names.push_back(obs::control_lag(k));
  std::vector<ActionChannel> channels{{obs::kControl, range_}};
  for (int j = 1; j < p.inputs; ++j) {
    spec_.observation_names.push_back(obs::previous_control_of(j));
    for (int k = 2; k < p.nb(); ++k) spec_.observation_names.push_back(obs::control_lag_of(j, k));
    channels.push_back({obs::control_channel(j), ranges_[j]});
  }
  spec_.set_actions(channels);
  spec_.period_s = config_.period_s;
  spec_.max_episode_steps = config_.episode_steps;
  if (!std::isnan(config_.pi_r0)) {
    spec_.metadata["pi.r0"] = config_.pi_r0;
    spec_.metadata["pi.r1"] = config_.pi_r1;
  }
  // The PI design (core/identification.h) is for alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2}:
  // published only when the model is of that form (missing terms are zero). Of several inputs,
  // each input j's column of b as arx.b1.j, arx.b2.j (j >= 1; the first's under the plain
  // keys): the loop a PI on input j closes with the others held, whose constant contribution
  // the PI's integral absorbs. A guide on channel j reads them as arx.b1, arx.b2 (guide.h).
  if (p.na() <= 1 && p.nb() <= 2) {
    spec_.metadata["arx.a"] = p.na() ? p.a[0] : 0.0;
    for (int j = 0; j < p.inputs; ++j) {
      const std::string suffix = j == 0 ? "" : "." + std::to_string(j);
      spec_.metadata["arx.b1" + suffix] = p.b_at(0, j);
      spec_.metadata["arx.b2" + suffix] = p.nb() > 1 ? p.b_at(1, j) : 0.0;
    }
  }
}

YAML::Node ArxEnv::resolved_config() const {
  YAML::Node n = to_yaml(config_);
  const ArxParams& p = config_.model;
  if (p.inputs > 1) {  // as it was given: one row per lag, one column per input
    YAML::Node rows(YAML::NodeType::Sequence);
    for (int j = 0; j < p.nb(); ++j) {
      YAML::Node row(YAML::NodeType::Sequence);
      row.SetStyle(YAML::EmitterStyle::Flow);
      for (int k = 0; k < p.inputs; ++k) row.push_back(p.b_at(j, k));
      rows.push_back(row);
    }
    n["b"] = rows;
  }
  return n;
}

// In place: the observation's size is fixed by the model, so after the first step no step
// allocates.
void ArxEnv::observe(Observation& x) const {
  const ArxParams& p = config_.model;
  const int m = p.inputs, lags = std::max(0, p.nb() - 2);
  x.resize(4 + std::max(0, p.na() - 2) + lags + (m - 1) * (1 + lags));
  x[0] = reference_;
  x[1] = measured_[1];
  x[2] = measured_[0];
  x[3] = state_.u[0];
  std::size_t i = 4;
  for (int k = 2; k < p.na(); ++k) x[i++] = measured_[k];
  for (int k = 2; k < p.nb(); ++k) x[i++] = state_.u[m * (k - 1)];
  for (int j = 1; j < m; ++j) {
    x[i++] = state_.u[j];
    for (int k = 2; k < p.nb(); ++k) x[i++] = state_.u[m * (k - 1) + j];
  }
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
  // The other inputs of a multi-input model start at rest.
  u_[0] = config_.initial == "rest" ? range_.clamp(0.0) : start;
  for (int k = 1; k < plant_.inputs(); ++k) u_[k] = ranges_[k].clamp(0.0);
  state_ = plant_.steady_state(u_, 0.5 * (config_.reference_min + config_.reference_max));
  std::fill(measured_.begin(), measured_.end(), plant_.measure(state_, noise_rng_));
  t_ = 0;
  clamp_count_ = 0;
  reference_ = schedule_->reference(0, reference_rng_);
  Observation x;
  observe(x);
  return x;
}

const StepResult& ArxEnv::step(const Action& action) {
  const int m = plant_.inputs();
  if (action.size() != m)
    throw std::invalid_argument(spec_.name + ": an action of " + std::to_string(action.size()) +
                                " channels; the env has " + std::to_string(m));
  StepResult& r = result_;
  StepInfo& info = r.info;
  info = StepInfo{};
  info.commanded_control = action;
  for (int k = 0; k < m; ++k) {
    const double control = action[k];
    u_[k] = std::isfinite(control) ? ranges_[k].clamp(control) : ranges_[k].min;
    info.clamped = info.clamped || u_[k] != control;
  }
  clamp_count_ += info.clamped;
  info.control.assign(u_, u_ + m);
  info.applied_control = info.control;

  plant_.step(state_, u_, plant_rng_, next_state_);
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
