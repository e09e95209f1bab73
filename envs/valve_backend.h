// What a valve task talks to: the simulated plant or the real bench behind a serial link.
//
// One call is one control period (50 ms, section II-A): the PWM computed from the last
// sample is held until the next sample, which apply() returns. The identification,
// hysteresis and tracking code only sees this interface, so it runs unchanged on the bench.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/random.h"
#include "envs/valve_plant.h"

namespace valverl {

struct ValveSample {
  double angle = 0.0;  // normalised sensor reading [0, 1]
  double plate_angle = std::numeric_limits<double>::quiet_NaN();  // true angle, simulator only
  double applied_pwm = 0.0;  // duty the driver actually applied (after the firmware's clamp)
  uint32_t faults = 0;       // fault flags (hardware); 0 on the simulator
};

// A backend failure the task cannot recover from (link lost, firmware fault): the backend
// has already commanded PWM 0 when this is thrown.
class BackendError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The status of the real-time path (ros2_control's hardware_interface::return_type).
enum class ReturnType { kOk, kError };

class ValveBackend {
 public:
  virtual ~ValveBackend() = default;
  // A new episode. The simulator draws this episode's friction from `rng`; the bench checks
  // its link. The plate stays where it is: the task settles it if it wants a known start.
  virtual void begin_episode(Rng& rng) = 0;
  // Holds `pwm` for one period and returns the sample at its end.
  virtual ValveSample apply(double pwm, Rng& rng) = 0;
  // The same without exceptions: kError means the backend failed, has already commanded
  // PWM 0, and error() says why. The default wraps apply().
  virtual ReturnType write_read(double pwm, Rng& rng, ValveSample& out) {
    try {
      out = apply(pwm, rng);
      return ReturnType::kOk;
    } catch (const BackendError& e) {
      last_error_ = e.what();
      return ReturnType::kError;
    }
  }
  virtual const std::string& error() const { return last_error_; }
  // Drives the valve to its rest state (PWM 0: the spring returns the plate).
  virtual void rest() = 0;
  // A seeded reset of the task starts from a known state where the backend can: the
  // simulator puts the plate at rest; the bench cannot, and leaves it where it is.
  virtual void restart() {}
  virtual double period_s() const { return kValvePeriodS; }
  virtual std::string describe() const = 0;
  // This episode's motor supply over the valve's nominal, where the backend knows it (an ECU
  // reads its battery voltage; the simulator draws it per episode): the env's `observe_supply`.
  // The bench has no supply input.
  virtual std::optional<double> supply_scale() const { return std::nullopt; }

 private:
  std::string last_error_;
};

}  // namespace valverl
