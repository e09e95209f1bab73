// The simulated valve behind the backend interface: a ValvePlant and its state. A new
// episode draws the friction level and the winding's start temperature (valve_plant.h); the
// plate, current and command in flight carry over, as on the bench.
#pragma once

#include "envs/valve_backend.h"
#include "envs/valve_params.h"

namespace valverl {

class SimulatedValve : public ValveBackend {
 public:
  explicit SimulatedValve(const ValveParams& valve) : valve_(valve), plant_(valve.plant) {}

  void begin_episode(Rng& rng) override { plant_.begin_episode(state_, rng); }
  ValveSample apply(double pwm, Rng& rng) override {
    state_ = plant_.step(state_, pwm, period_s(), rng);
    return {plant_.sensor_reading(state_, rng), plant_.normalised_angle(state_), pwm, 0};
  }
  void restart() override { state_ = plant_.rest_state(); }
  void rest() override { state_.pwm = 0.0; }
  std::string describe() const override { return "simulated " + valve_.name; }
  std::optional<double> supply_scale() const override { return state_.supply_scale; }

  const PlantState& state() const { return state_; }
  void set_state(const PlantState& s) { state_ = s; }
  const ValvePlant& plant() const { return plant_; }

 private:
  ValveParams valve_;
  ValvePlant plant_;
  PlantState state_;
};

}  // namespace valverl
