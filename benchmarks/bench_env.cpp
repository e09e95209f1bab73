// Simulated env steps per second, single-threaded (target >= 500,000/s so the
// simulator never limits training). One iteration is one full ValveEnv::step: noise,
// clamping, 50 internal plant steps of 1 ms, the sensor, the cost and the observation.
//
//   ninja -C build benchmarks/bench_env && build/benchmarks/bench_env
#include <benchmark/benchmark.h>

#include <memory>
#include <string>

#include "envs/simulated_valve.h"
#include "envs/valve_env.h"

namespace valverl {
namespace {

void BM_ValveEnvStep(benchmark::State& state, const std::string& name) {
  const ValveParams valve = load_valve(name);
  EnvConfig c;
  c.valve = name;
  c.noise.output_std = 0.01;  // exercise the noise paths too
  c.noise.control_std = 0.01;
  ValveEnv env(c, valve, std::make_unique<SimulatedValve>(valve));
  env.reset(1);
  // A control sweeping the whole range U, so stuck, sliding and at-the-stop phases all occur.
  const ControlRange u = env.control_range();
  int t = 0;
  for (auto _ : state) {
    const double control = u.min + u.width() * (0.5 + 0.5 * ((t / 20) % 2 ? 0.8 : -0.6));
    StepResult r = env.step(control);
    benchmark::DoNotOptimize(r);
    if (r.truncated) env.reset();
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["steps_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The plant alone (no env bookkeeping): one control period of the valve.
void BM_PlantPeriod(benchmark::State& state) {
  const ValveParams valve = load_valve("valve1");
  const ValvePlant plant(valve.plant);
  PlantState s = plant.rest_state();
  Rng rng(1);
  plant.begin_episode(s, rng);
  int t = 0;
  for (auto _ : state) {
    s = plant.step(s, (t / 20) % 2 ? 0.6 : 0.1, kValvePeriodS, rng);
    benchmark::DoNotOptimize(s);
    ++t;
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_CAPTURE(BM_ValveEnvStep, valve1, std::string("valve1"));
BENCHMARK_CAPTURE(BM_ValveEnvStep, valve2, std::string("valve2"));
BENCHMARK_CAPTURE(BM_ValveEnvStep, valve3, std::string("valve3"));
BENCHMARK(BM_PlantPeriod);

}  // namespace
}  // namespace valverl

BENCHMARK_MAIN();
