#include "envs/valve_plant.h"

#include <algorithm>

namespace valverl {

ValvePlant::ValvePlant(const PlantParams& p)
    : p_(p), current_decay_(std::exp(-p.resistance * p.internal_dt / p.inductance)) {}

void ValvePlant::begin_episode(PlantState& s, Rng& rng) const {
  s.friction_scale = std::exp(p_.friction_trial_std * rng.normal());
}

double ValvePlant::spring_torque(double theta) const {
  const double x = theta / p_.travel;
  return p_.spring_preload + p_.spring_rise * ((1.0 - p_.spring_cubic) * x + p_.spring_cubic * x * x * x);
}

void ValvePlant::substep(PlantState& s, double pwm) const {
  const double dt = p_.internal_dt;
  const double km = p_.torque_constant;
  // Exact current over dt with the speed frozen (electrical time constant ~1 ms).
  const double i_ss = (pwm * p_.supply_voltage - km * s.omega) / p_.resistance;
  s.current = i_ss + (s.current - i_ss) * current_decay_;
  const double x = s.theta / p_.travel;
  const double drive = km * s.current - spring_torque(s.theta);
  const double growth = 1.0 + p_.coulomb_growth * x;
  const bool opening = s.omega > 0.0 || (s.omega == 0.0 && drive > 0.0);
  const double coulomb =
      (opening ? p_.coulomb_opening : p_.coulomb_closing) * growth * s.friction_scale;
  if (s.omega == 0.0 && std::abs(drive) <= p_.stiction_ratio * coulomb) return;  // stuck
  const double dir = s.omega != 0.0 ? (s.omega > 0.0 ? 1.0 : -1.0) : (drive > 0.0 ? 1.0 : -1.0);
  const double accel_dt = dt / p_.inertia * (drive - coulomb * dir);
  double omega = (s.omega + accel_dt) / (1.0 + dt * p_.viscous / p_.inertia);
  if (omega * dir < 0.0) omega = 0.0;  // friction stops the plate, it cannot reverse it
  s.omega = omega;
  s.theta += dt * omega;
  if (s.theta <= 0.0) {
    s.theta = 0.0;
    s.omega = std::max(0.0, s.omega);
  } else if (s.theta >= p_.travel) {
    s.theta = p_.travel;
    s.omega = std::min(0.0, s.omega);
  }
}

PlantState ValvePlant::step(const PlantState& s0, double pwm, double period_s, Rng& rng) const {
  PlantState s = s0;
  const int n = static_cast<int>(std::lround(period_s / p_.internal_dt));
  const int n_late = std::min(n, static_cast<int>(std::lround(p_.latency_s / p_.internal_dt)));
  for (int k = 0; k < n_late; ++k) substep(s, s.pwm);
  for (int k = n_late; k < n; ++k) substep(s, pwm);
  s.pwm = pwm;
  // Friction drifts within an episode: a lognormal walk pulled back to the episode's level.
  s.friction_scale *= std::exp(p_.friction_walk_std * std::sqrt(period_s) * rng.normal());
  return s;
}

double ValvePlant::sensor_reading(const PlantState& s, Rng& rng) const {
  double a = normalised_angle(s) + p_.sensor_noise * rng.normal();
  const double levels = static_cast<double>(p_.sensor_levels - 1);
  a = std::round(a * levels) / levels;
  return std::clamp(a, 0.0, 1.0);
}

}  // namespace valverl
