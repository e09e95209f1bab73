// A guide controller (section IV): a fixed controller that PI-RL perturbs.
//
// A guide is a pure function of the observation x (laid out as the env's spec names it:
// [alpha_ref, alpha_{t-1}, alpha_t, u_{t-1}] for the valves). That is what PAG needs: the critic's
// Bellman target evaluates the guide at stored next observations x' of any past transition, so a
// guide may not keep state between calls. The PI's velocity form satisfies it (its memory u_{t-1}
// is in x).
//
// Adding a guide: one source pair in agents/guides/ and one VALVERL_REGISTER_GUIDE line (below),
// which also documents its keys and the channel keys for `valverl config --describe`.
//
// A guide computes one control. On an env of several input channels it drives one of them,
// and every other channel is held at a value (control_action()); make_guide reads both from
// two keys every guide section takes:
//   channel   the name of the channel it drives (EnvSpec::actions; default: the first)
//   hold      the other channels' values, in channel order without the driven one (default:
//             each at its rest value, 0 clamped into its range, i.e. its minimum when 0 lies
//             below it)
// The guide itself is built on the env as the single-input plant of its channel: the
// channel's range is its U, its previous control (previous_control.j) is the observation's
// previous_control, and the metadata the env publishes for that channel (key.j, e.g. the ARX
// env's arx.b1.1) is under the plain key (arx.b1): a guide designed from the env's model
// designs from that channel's.
#pragma once

#include <yaml-cpp/yaml.h>

#include <memory>
#include <string>
#include <vector>

#include "core/env.h"
#include "core/registry.h"

namespace valverl {

class Guide {
 public:
  static constexpr const char* kKind = "guide";
  virtual ~Guide() = default;
  // The guide's control for observation x, clamped to the control range U.
  virtual double control(const Observation& x) const = 0;
  // Batched form for the critic target: `n` rows of `observation_size` floats in, `n`
  // controls out.
  virtual void control_batch(const float* x, int n, int observation_size, float* out) const {
    Observation row(observation_size);
    for (int i = 0; i < n; ++i, x += observation_size) {
      for (int k = 0; k < observation_size; ++k) row[k] = x[k];
      out[i] = static_cast<float>(control(row));
    }
  }
  virtual std::string describe() const = 0;

  // Every input channel's control: control(x) on the channel it drives, each other channel
  // at its held value.
  Action control_action(const Observation& x) const {
    if (held_.empty()) return control(x);
    Action u = held_;
    u[channel_] = control(x);
    return u;
  }
  int channel() const { return channel_; }
  // Every channel's value when held (empty: a single-input env); the driven one's is unused.
  const Action& held() const { return held_; }
  // The channel it drives and every channel's held value (make_guide; the driven one's is
  // overwritten).
  void drive(int channel, const Action& held) {
    channel_ = channel;
    held_ = held;
  }

 private:
  int channel_ = 0;
  Action held_;  // empty: a single-input env
};

// What a guide's factory receives: its YAML section and the spec of the env it will drive
// (its observation names, U, and metadata such as the paper's gains for that valve).
struct GuideContext {
  YAML::Node config;  // the `guide:` mapping of the experiment (may be empty)
  std::string file;   // for error messages
  std::string key = "guide";
  EnvSpec spec;
};

using GuideRegistry = Registry<Guide, const GuideContext&>;

// The keys every guide section takes beside its own (above), read by make_guide; documented
// here so that `valverl config --describe guide.NAME` lists them with the guide's keys.
struct GuideChannelKeys {
  std::string channel;       // empty: the first channel
  std::vector<double> hold;  // empty: every other channel at rest
  template <class V>
  void visit(V& v) {
    v("channel", channel,
      "the input channel the guide drives, by name (EnvSpec::actions; empty: the first)");
    v("hold", hold,
      "the other channels' values, in channel order without the driven one, each within its "
      "range (empty: each at rest, 0 clamped into its range)");
  }
};

// A guide's documentation: its config's keys, then the channel keys.
template <class ConfigType>
PluginDoc document_guide() {
  PluginDoc d = document_plugin<ConfigType>();
  for (auto& row : document_config(GuideChannelKeys{})) d.keys.push_back(std::move(row));
  return d;
}

// Registers a guide documented by its config struct and the channel keys:
//   VALVERL_REGISTER_GUIDE("pi", PiGuideConfig, [](const GuideContext& c) { ... });
#define VALVERL_REGISTER_GUIDE(name, ConfigType, ...)                                      \
  static const bool VALVERL_CONCAT(valverl_registered_guide_, __LINE__) [[maybe_unused]] = \
      ::valverl::GuideRegistry::instance().add(name, __VA_ARGS__,                          \
                                               &::valverl::document_guide<ConfigType>)

// Creates the guide named by `ctx.config["type"]` (default "pi"), on the channel its section's
// `channel` names with the others at `hold` (above).
std::unique_ptr<Guide> make_guide(const GuideContext& ctx);

// Example sections of a registered guide beyond its defaults, one per way its keys change
// what it computes: the tests that iterate the guide registry drive every env with each
// (tests/agents/test_every_agent.cpp), and fail for a guide that registers none. Beside the
// guide's registration: VALVERL_GUIDE_EXAMPLES("pi", "{type: pi, gains: design}", ...);
const std::vector<std::string>& guide_examples(const std::string& name);
bool add_guide_examples(const std::string& name, std::vector<std::string> examples);
#define VALVERL_GUIDE_EXAMPLES(name, ...)                                                \
  static const bool VALVERL_CONCAT(valverl_guide_examples_, __LINE__) [[maybe_unused]] = \
      ::valverl::add_guide_examples(name, {__VA_ARGS__})

}  // namespace valverl
