// Memory a guide declares beyond the env's observation: entries a wrapper env appends to
// every observation, updated after each step from the observations alone.
//
// A guide stays a pure function of the observation it is given (agents/guides/guide.h): that
// is what PAG's critic target needs, which evaluates the guide at the stored next observations
// x' of past transitions. A guide with memory (a PID's derivative filter) declares its state
// as observation entries instead of keeping it: the wrapper computes them, the replay buffer
// stores them with x and x', the critics and the actor see them, and the guide read at x' is
// exactly what it would have computed acting there. Reset with the env, each episode.
//
//   x_0     = [env.reset(seed), memory.reset(env's x_0)]
//   x_{t+1} = [env.step(u_t).observation, memory.update(x_t, env's x_{t+1})]
//
// A guide registers its memory under its own type name beside its registration (the guide's
// factory then finds the entries by name in the augmented spec):
//
//   VALVERL_REGISTER(ObservationMemoryRegistry, "pid", [](const MemoryContext& c) { ... });
#pragma once

#include <yaml-cpp/yaml.h>

#include <memory>
#include <string>
#include <vector>

#include "core/env.h"
#include "core/registry.h"

namespace valverl {

class ObservationMemory {
 public:
  static constexpr const char* kKind = "observation memory";
  virtual ~ObservationMemory() = default;
  // The appended entries' names, in order ("pid.previous_derivative"); not empty.
  virtual std::vector<std::string> names() const = 0;
  // The entries at reset, from the env's first observation; writes names().size() values.
  virtual void reset(const Observation& first, double* memory) const = 0;
  // The entries of the next observation, from the observation before the step (the env's
  // entries, then this memory's) and the env's own observation after it.
  virtual void update(const Observation& before, const Observation& after,
                      double* memory) const = 0;
};

// What a memory's factory receives: the guide's section and the spec of the env it wraps.
struct MemoryContext {
  YAML::Node config;  // the `guide:` mapping
  std::string file;   // for error messages
  std::string key = "guide";
  EnvSpec spec;  // the env's own spec, before the memory is appended
};

using ObservationMemoryRegistry = Registry<ObservationMemory, const MemoryContext&>;

// `env` with the memory its guide section declares appended to the observation; `env` itself
// if the section is absent or its guide type registers no memory.
std::unique_ptr<Env> with_guide_memory(std::unique_ptr<Env> env, const YAML::Node& guide,
                                       const std::string& file, const std::string& key = "guide");

}  // namespace valverl
