#include "envs/valve_plant.h"

#include <algorithm>

namespace valverl {

ValvePlant::ValvePlant(const PlantParams& p)
    : p_(p),
      dt_over_j_(p.internal_dt / p.inertia),
      viscous_factor_(1.0 / (1.0 + p.internal_dt * p.viscous / p.inertia)),
      inv_travel_(1.0 / p.travel),
      spring_linear_(p.spring_rise * (1.0 - p.spring_cubic)),
      spring_cubic_(p.spring_rise * p.spring_cubic),
      stiction_slope_(p.stiction_ratio_stop - p.stiction_ratio) {}

void ValvePlant::begin_episode(PlantState& s, Rng& rng) const {
  s.friction_trial = p_.friction_trial_std * rng.normal();
  // The walk starts from its stationary distribution: no episode begins "fresh".
  s.friction_walk = p_.friction_walk_std * rng.normal();
  s.friction_scale = std::exp(s.friction_trial + s.friction_walk);
  s.winding_rise = p_.winding_temp_spread * rng.uniform();
  // Drawn only where it varies, so that fixed-supply valves keep their random streams.
  if (p_.supply_spread > 0.0) s.supply_scale = 1.0 + p_.supply_spread * (2.0 * rng.uniform() - 1.0);
}

double ValvePlant::spring_torque(double theta) const {
  const double x = theta * inv_travel_;
  return p_.spring_preload + x * (spring_linear_ + spring_cubic_ * x * x);
}

double ValvePlant::coulomb(const PlantState& s, double dir) const {
  const double x = s.theta * inv_travel_;
  return (dir > 0.0 ? p_.coulomb_opening : p_.coulomb_closing) * (1.0 + p_.coulomb_growth * x) *
         s.friction_scale;
}

double ValvePlant::substep(PlantState& s, double pwm, const PeriodConstants& k) const {
  const double km = p_.torque_constant;
  // Exact current over dt with the speed frozen (electrical time constant ~1 ms).
  const double i_ss = (pwm * p_.supply_voltage * s.supply_scale - km * s.omega) * k.inv_r;
  s.current = i_ss + (s.current - i_ss) * k.decay;
  const double x = s.theta * inv_travel_;
  const double x2 = x * x;
  const double drive =
      km * s.current - (p_.spring_preload + x * (spring_linear_ + spring_cubic_ * x2));
  const double growth = 1.0 + p_.coulomb_growth * x;
  double dir;
  if (s.omega == 0.0) {
    // Karnopp: stuck until the net torque exceeds the static friction of its direction.
    dir = drive > 0.0 ? 1.0 : -1.0;
    const double f_static =
        (p_.stiction_ratio + stiction_slope_ * x2) * growth * (drive > 0.0 ? k.f_open : k.f_close);
    if (std::abs(drive) <= f_static) return s.current * s.current;
  } else {
    dir = s.omega > 0.0 ? 1.0 : -1.0;
  }
  const double friction = growth * (dir > 0.0 ? k.f_open : k.f_close);
  double omega = (s.omega + dt_over_j_ * (drive - friction * dir)) * viscous_factor_;
  if (omega * dir < 0.0) omega = 0.0;  // friction stops the plate, it cannot reverse it
  s.omega = omega;
  s.theta += p_.internal_dt * omega;
  if (s.theta <= 0.0) {
    s.theta = 0.0;
    s.omega = 0.0;  // inelastic: the stop absorbs the plate's energy
  } else if (s.theta >= p_.travel) {
    s.theta = p_.travel;
    s.omega = 0.0;
  }
  return s.current * s.current;
}

PlantState ValvePlant::step(const PlantState& s0, double pwm, double period_s, Rng& rng) const {
  PlantState s = s0;
  const double dt = p_.internal_dt;
  const double r = resistance(s);
  const PeriodConstants k{std::exp(-r * dt / p_.inductance), 1.0 / r,
                          p_.coulomb_opening * s.friction_scale,
                          p_.coulomb_closing * s.friction_scale};
  const int n = static_cast<int>(std::lround(period_s / dt));
  // The previous command is still in flight for `latency`; the step holding the switch sees
  // the time-weighted mix of both (the motor responds to the average voltage).
  const double late = std::min(p_.latency_s / dt, static_cast<double>(n));
  const int n_late = static_cast<int>(late);
  const double frac = late - n_late;
  double i2 = 0.0;
  for (int j = 0; j < n_late; ++j) i2 += substep(s, s0.pwm, k);
  if (n_late < n) {
    i2 += substep(s, frac * s0.pwm + (1.0 - frac) * pwm, k);
    for (int j = n_late + 1; j < n; ++j) i2 += substep(s, pwm, k);
  }
  s.pwm = pwm;
  // Winding heat balance over the period, exact for the period's mean Joule power.
  if (p_.temp_coefficient > 0.0 && p_.thermal_resistance > 0.0) {
    const double power = r * i2 / std::max(n, 1);
    const double relax = std::exp(-period_s / (p_.thermal_resistance * p_.thermal_capacity));
    s.winding_rise =
        power * p_.thermal_resistance + (s.winding_rise - power * p_.thermal_resistance) * relax;
  }
  // Friction drifts within an episode: an Ornstein-Uhlenbeck walk in log friction, pulled
  // back to the episode's level with time constant tau_walk (exact discretisation).
  if (p_.friction_walk_std > 0.0) {
    const double rho = std::exp(-period_s / p_.friction_walk_time_s);
    s.friction_walk =
        rho * s.friction_walk + p_.friction_walk_std * std::sqrt(1.0 - rho * rho) * rng.normal();
  }
  s.friction_scale = std::exp(s.friction_trial + s.friction_walk);
  return s;
}

double ValvePlant::sensor_reading(const PlantState& s, Rng& rng) const {
  double a = normalised_angle(s) + p_.sensor_noise * rng.normal();
  const double levels = static_cast<double>(p_.sensor_levels - 1);
  a = std::round(a * levels) / levels;
  return std::clamp(a, 0.0, 1.0);
}

}  // namespace valverl
