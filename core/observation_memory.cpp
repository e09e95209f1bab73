#include "core/observation_memory.h"

#include <algorithm>

namespace valverl {

namespace {

// The env with the memory's entries appended; the wrapper holds the only state.
class MemoryEnv : public Env {
 public:
  MemoryEnv(std::unique_ptr<Env> inner, std::unique_ptr<ObservationMemory> memory,
            const std::string& who)
      : inner_(std::move(inner)), memory_(std::move(memory)), spec_(inner_->spec()) {
    const std::vector<std::string> names = memory_->names();
    if (names.empty()) throw ConfigError(who + ": the guide's memory declares no entries");
    for (const auto& n : names) {
      if (spec_.find(n) >= 0)
        throw ConfigError(who + ": the guide's memory entry '" + n +
                          "' is already an entry of env '" + spec_.name + "'");
      spec_.observation_names.push_back(n);
    }
    size_ = inner_->spec().observation_size();
  }

  Observation reset(std::optional<uint64_t> seed) override {
    Observation x = inner_->reset(seed);
    x.resize(spec_.observation_names.size());
    memory_->reset(x, x.data() + size_);
    last_ = x;
    return x;
  }

  // The inner result copied into this wrapper's own, whose storage is reused step to step.
  const StepResult& step(const Action& u) override {
    const StepResult& inner = inner_->step(u);
    result_.cost = inner.cost;
    result_.terminated = inner.terminated;
    result_.truncated = inner.truncated;
    result_.info = inner.info;
    Observation& x = result_.observation;
    x.resize(spec_.observation_names.size());
    std::copy(inner.observation.begin(), inner.observation.end(), x.begin());
    memory_->update(last_, inner.observation, x.data() + size_);
    last_ = x;
    return result_;
  }

  const EnvSpec& spec() const override { return spec_; }
  YAML::Node resolved_config() const override { return inner_->resolved_config(); }

 private:
  std::unique_ptr<Env> inner_;
  std::unique_ptr<ObservationMemory> memory_;
  EnvSpec spec_;
  std::size_t size_ = 0;  // the env's own entries
  Observation last_;      // x_t, memory included: what update() reads
  StepResult result_;
};

}  // namespace

std::unique_ptr<Env> with_guide_memory(std::unique_ptr<Env> env, const YAML::Node& guide,
                                       const std::string& file, const std::string& key) {
  if (!guide || !guide.IsMap() || !guide["type"] || !guide["type"].IsScalar()) return env;
  const std::string type = guide["type"].Scalar();
  auto& registry = ObservationMemoryRegistry::instance();
  if (!registry.contains(type)) return env;
  MemoryContext ctx{guide, file, key, env->spec()};
  const std::string who = file + ": key '" + key + "'";
  auto memory = registry.create(type, who, ctx);
  return std::make_unique<MemoryEnv>(std::move(env), std::move(memory), who);
}

}  // namespace valverl
