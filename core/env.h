// The environment interface, Gymnasium-like, on the ground floor: it knows nothing of valves.
//
//   Observation x = env.reset(seed);
//   for (;;) {
//     const StepResult& r = env.step(policy(x));   // valid until the next step() or reset()
//     ...
//     if (r.terminated || r.truncated) break;   // the paper's episodes end truncated
//     x = r.observation;                         // a copy into x's storage: no allocation
//   }
//
// An env describes itself once in its EnvSpec: the observation's size and names, its input
// channels (name and range U each), the period and the time limit, and metadata (numbers a
// guide may need, such as the paper's PI gains for the valve it drives). Agents and guides are
// built from the spec, never from the env's own types.
//
// step() returns the env's own result, rewritten in place each step: a step allocates
// nothing, which is what a training loop of millions of steps needs.
//
// The cost is minimised (section II-C): c_t = |y_t - y_ref_t| for the tracking tasks.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/action.h"
#include "core/registry.h"

namespace valverl {

// The observation x_t, laid out as the env's spec names it (section II-C for the valves:
// [alpha_ref_t, alpha_{t-1}, alpha_t, u_{t-1}]).
using Observation = std::vector<double>;

// The control range U (for the valves: PWM duty as a fraction of the 12 V supply).
struct ControlRange {
  double min = 0.0;
  double max = 0.8;
  double clamp(double u) const { return u < min ? min : (u > max ? max : u); }
  bool contains(double u) const { return u >= min && u <= max; }
  double width() const { return max - min; }
};

// One input channel of the plant: its name (the valve's "pwm"; generic: "control",
// "control.<k>") and its range.
struct ActionChannel {
  std::string name;
  ControlRange range;
};

struct EnvSpec {
  std::string name;                            // what runs: "valve1 (simulated)", "arx(...)"
  std::vector<std::string> observation_names;  // one per observation entry
  // The input channels, in the order of an Action's entries (at most kMaxActionSize); set
  // with set_actions(), which keeps `control` equal to the first channel's range.
  std::vector<ActionChannel> actions;
  ControlRange control;  // U of the first channel (the whole U of a single-input env)
  // The control period T [s]. No default: every env sets its own (the valves' comes from
  // their backend, the ARX model's from its config), and period() refuses an unset one.
  double period_s = std::numeric_limits<double>::quiet_NaN();
  int max_episode_steps = 100;  // time limit (the episode ends truncated)
  // Numbers the env publishes for guides: the paper's PI gains ("pi.r0", "pi.r1") and its
  // identified ARX model ("arx.a", "arx.b1", "arx.b2") for the valves.
  std::map<std::string, double> metadata;

  int observation_size() const { return static_cast<int>(observation_names.size()); }
  // A spec that sets only `control` (one built by hand) has one channel.
  int action_size() const { return actions.empty() ? 1 : static_cast<int>(actions.size()); }
  // Sets the channels (1 to kMaxActionSize of them; std::invalid_argument otherwise).
  void set_actions(std::vector<ActionChannel> channels);
  // Index of a named channel; -1 if the env has none.
  int find_action(const std::string& channel) const;
  // Index of a named observation entry; -1 if the env has none.
  int find(const std::string& observation_name) const;
  // As find(), but throws ConfigError naming `who` and the available names if absent.
  int index(const std::string& observation_name, const std::string& who) const;
  bool has_meta(const std::string& key) const { return metadata.count(key) > 0; }
  // Throws ConfigError naming `who` and the published keys if absent.
  double meta(const std::string& key, const std::string& who) const;
  // The control period; throws ConfigError naming `who` and the env if it never set one.
  double period(const std::string& who) const;
};

struct StepInfo {
  int step = 0;            // steps since reset, after this one
  double time_s = 0.0;     // time of the new sample since reset [s]
  double reference = 0.0;  // the reference the step's cost was measured against
  double output = 0.0;     // the measured output y (before injected output noise)
  double true_output = std::numeric_limits<double>::quiet_NaN();  // simulators only
  double observed_output = 0.0;  // y as the observation reports it (with output noise)
  // One entry per channel (EnvSpec::actions).
  Action commanded_control;  // what the controller asked for
  Action control;            // after clamping to U: what the observation reports
  Action applied_control;    // after injected control noise: what reached the plant
  bool clamped = false;      // a commanded control was outside its channel's U
  int64_t clamp_count = 0;   // clamped controls since reset
  uint32_t faults = 0;       // backend fault flags (hardware)
};

struct StepResult {
  Observation observation;
  double cost = 0.0;
  bool terminated = false;  // a true terminal state: never bootstrap through it
  bool truncated = false;   // a time limit: bootstrap through it
  StepInfo info;
};

class Env {
 public:
  static constexpr const char* kKind = "env";
  virtual ~Env() = default;
  // Starts an episode. A seed re-seeds the environment's generator; without one the
  // generator continues, so a sequence of resets after one seeded reset is reproducible.
  virtual Observation reset(std::optional<uint64_t> seed = std::nullopt) = 0;
  // Applies `u` (one entry per EnvSpec::actions channel; std::invalid_argument otherwise) for
  // one period. The result is the env's own, valid until the next step() or reset().
  virtual const StepResult& step(const Action& u) = 0;
  virtual const EnvSpec& spec() const = 0;
  // The env's config with every default filled in (recorded with the run).
  virtual YAML::Node resolved_config() const = 0;

  ControlRange control_range() const { return spec().control; }
  int max_episode_steps() const { return spec().max_episode_steps; }
  double period_s() const { return spec().period("a caller of Env::period_s()"); }
  const std::string& name() const { return spec().name; }
};

// What an env's factory receives: its YAML section (`env:` of an experiment).
struct EnvContext {
  YAML::Node config;
  std::string file;  // for error messages
  std::string key = "env";
};

using EnvRegistry = Registry<Env, const EnvContext&>;

// Creates the env named by `ctx.config["type"]` (default "valve"); ConfigError if unknown.
std::unique_ptr<Env> make_env(const EnvContext& ctx);

}  // namespace valverl
