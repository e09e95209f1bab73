// The environment interface, Gymnasium-like: reset(seed) -> first observation,
// step(control) -> observation, cost, terminated, truncated, info.
//
//   Observation x = env.reset(seed);
//   for (;;) {
//     StepResult r = env.step(policy(x));
//     ...
//     if (r.terminated || r.truncated) break;   // the paper's episodes end truncated
//     x = r.observation;
//   }
//
// The cost is minimised (section II-C): c_t = |alpha_t - alpha_ref_t|.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

namespace valverl {

// x_t = [alpha_ref_t, alpha_{t-1}, alpha_t, u_{t-1}] (section II-C). Angles are the sensor
// reading normalised to [0, 1]: 1 at rest with zero PWM, 0 with the plate at its stop.
struct Observation {
  static constexpr int kSize = 4;
  double reference = 0.0;
  double previous_angle = 0.0;
  double angle = 0.0;
  double previous_control = 0.0;

  std::array<float, kSize> as_floats() const {
    return {static_cast<float>(reference), static_cast<float>(previous_angle),
            static_cast<float>(angle), static_cast<float>(previous_control)};
  }
  static Observation from_floats(const float* x) {
    return {x[0], x[1], x[2], x[3]};
  }
};

// The valve's control range U: PWM duty as a fraction of the 12 V supply.
struct ControlRange {
  double min = 0.0;
  double max = 0.8;
  double clamp(double u) const { return u < min ? min : (u > max ? max : u); }
  bool contains(double u) const { return u >= min && u <= max; }
  double width() const { return max - min; }
};

struct StepInfo {
  int step = 0;                       // steps since reset, after this one
  double time_s = 0.0;                // time of the new sample since reset [s]
  double sensor_angle = 0.0;          // the sensor's reading, before injected output noise
  double plate_angle = std::numeric_limits<double>::quiet_NaN();  // true angle (simulator only)
  double commanded_control = 0.0;     // what the controller asked for
  double control = 0.0;               // after clamping to U: what the observation reports
  double applied_control = 0.0;       // after injected control noise: what reached the driver
  bool clamped = false;               // the commanded control was outside U
  int64_t clamp_count = 0;            // clamped controls since reset
  uint32_t faults = 0;                // backend fault flags (hardware)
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
  virtual StepResult step(double control) = 0;
  virtual ControlRange control_range() const = 0;
  virtual int max_episode_steps() const = 0;
  virtual double period_s() const = 0;
  virtual std::string name() const = 0;
};

}  // namespace valverl
