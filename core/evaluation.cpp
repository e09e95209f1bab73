#include "core/evaluation.h"

#include <cmath>
#include <optional>

namespace valverl {

EvalResult evaluate(Env& env, const PolicyFn& policy, int episodes, uint64_t seed, RunLog* log) {
  EvalTally tally;
  int64_t clamp_count = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    Observation x = env.reset(ep == 0 ? std::optional<uint64_t>(seed) : std::nullopt);
    double ep_sq = 0.0, ep_cost = 0.0;
    int steps = 0;
    int64_t clamps = 0;
    for (;;) {
      const StepResult& r = env.step(policy(x));
      const double reference = r.info.reference;
      const double err = r.info.output - reference;
      ep_sq += err * err;
      ep_cost += r.cost;
      ++steps;
      clamps = r.info.clamp_count;
      if (log) {
        // The first channel's control is the run's "control" column, the others' columns of
        // their own (docs/run-format.md).
        log->record_step(ep, {static_cast<double>(r.info.step), r.info.time_s, reference,
                              r.info.output, r.info.control[0], r.cost, r.info.true_output,
                              r.info.applied_control[0], r.info.observed_output, &r.info.control});
      }
      if (r.terminated || r.truncated) break;
      x = r.observation;
    }
    tally.add_episode(ep_sq, ep_cost, steps);
    clamp_count += clamps;
    if (log) {
      log->end_episode({{"episode", double(ep)},
                        {"steps", double(steps)},
                        {"cost_sum", ep_cost},
                        {"mse", ep_sq / steps},
                        {"l2", std::sqrt(ep_sq)},
                        {"clamp_count", double(clamps)}});
    }
  }
  EvalResult out = tally.result();
  out.clamp_count = clamp_count;
  return out;
}

}  // namespace valverl
