#include "agents/guides/pid_guide.h"

#include <fmt/format.h>

#include "core/observation_memory.h"
#include "core/observation_names.h"

namespace valverl {

namespace {

PidFilter filter_of(const PidGuideConfig& c, const EnvSpec& spec, const std::string& who) {
  const double T = spec.period(who);
  return {c.derivative_filter_s / (c.derivative_filter_s + T), c.kd / (c.derivative_filter_s + T)};
}

std::string who_of(const std::string& file, const std::string& key) {
  return file + ": key '" + key + "' (guide 'pid')";
}

// D_{t-1}, kept as an observation entry: 0 at reset, then the filter's output of the step
// before.
class PidMemory : public ObservationMemory {
 public:
  PidMemory(const PidFilter& filter, const PidLayout& at) : filter_(filter), at_(at) {}
  std::vector<std::string> names() const override { return {kPidMemoryEntry}; }
  void reset(const Observation&, double* memory) const override { memory[0] = 0.0; }
  void update(const Observation& before, const Observation&, double* memory) const override {
    memory[0] = filter_.next(before[at_.previous_derivative], before[at_.output],
                             before[at_.previous_output]);
  }

 private:
  PidFilter filter_;
  PidLayout at_;
};

}  // namespace

PidLayout PidLayout::from(const EnvSpec& spec, const std::string& who, bool with_memory) {
  PidLayout l;
  l.reference = spec.index(obs::kReference, who);
  l.output = spec.index(obs::kOutput, who);
  l.previous_output = spec.index(obs::kPreviousOutput, who);
  l.previous_control = spec.index(obs::kPreviousControl, who);
  if (with_memory) l.previous_derivative = spec.index(kPidMemoryEntry, who);
  return l;
}

std::string PidGuide::describe() const {
  return fmt::format("pid(kp={:.4f}, ki*T={:.4f}, derivative a={:.4f} c={:.4f})", kp_, ki_t_,
                     filter_.a, filter_.c);
}

VALVERL_REGISTER_GUIDE(
    "pid", PidGuideConfig, [](const GuideContext& ctx) -> std::unique_ptr<Guide> {
      const auto c = read_config<PidGuideConfig>(ctx.config, ctx.file, ctx.key);
      const std::string who = who_of(ctx.file, ctx.key);
      const double T = ctx.spec.period(who);
      // The PI's velocity form u_t - u_{t-1} = r0 e_t + r1 e_{t-1}: k_p = -r1, k_i T = r0 + r1.
      const double kp = c.gains == "preset" ? -ctx.spec.meta("pi.r1", who) : c.kp;
      const double ki_t = c.gains == "preset"
                              ? ctx.spec.meta("pi.r0", who) + ctx.spec.meta("pi.r1", who)
                              : c.ki * T;
      return std::make_unique<PidGuide>(kp, ki_t, filter_of(c, ctx.spec, who), ctx.spec.control,
                                        PidLayout::from(ctx.spec, who, true));
    });
VALVERL_REGISTER(ObservationMemoryRegistry, "pid",
                 [](const MemoryContext& ctx) -> std::unique_ptr<ObservationMemory> {
                   const auto c = read_config<PidGuideConfig>(ctx.config, ctx.file, ctx.key);
                   const std::string who = who_of(ctx.file, ctx.key);
                   PidLayout at = PidLayout::from(ctx.spec, who, false);
                   at.previous_derivative = ctx.spec.observation_size();  // appended last
                   return std::make_unique<PidMemory>(filter_of(c, ctx.spec, who), at);
                 });
VALVERL_GUIDE_EXAMPLES("pid", "{type: pid, kd: 0.05, derivative_filter_s: 0.1}",
                       "{type: pid, gains: manual, kp: -1.5, ki: -8, kd: -0.05}");

}  // namespace valverl
