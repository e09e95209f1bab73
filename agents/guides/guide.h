// A guide controller (section IV): a fixed controller that PI-RL perturbs.
//
// A guide is a pure function of the observation x (laid out as the env's spec names it:
// [alpha_ref, alpha_{t-1}, alpha_t, u_{t-1}] for the valves). That is what PAG needs: the critic's
// Bellman target evaluates the guide at stored next observations x' of any past transition, so a
// guide may not keep state between calls. The PI's velocity form satisfies it (its memory u_{t-1}
// is in x).
//
// Adding a guide: one source pair in agents/guides/ and one VALVERL_REGISTER_CONFIG line
// (core/registry.h), which also documents its keys for `valverl config --describe`.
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

// Creates the guide named by `ctx.config["type"]` (default "pi").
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
