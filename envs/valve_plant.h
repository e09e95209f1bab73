// A physical model of an electronic throttle body (first cut; calibrated per valve in
// envs/valves/*.yaml). Plate angle theta [rad] from the rest stop (0) towards the driven
// stop (travel). The normalised angle of the paper is alpha = 1 - theta / travel.
//
//   motor:   L di/dt = u V - R i - Kb w                 (u: PWM duty in [0, 1], V = 12 V)
//   plate:   J dw/dt = Km i - T_spring(theta) - T_friction - B w
//   spring:  T_spring = T_pre + dT ((1 - c) x + c x^3),  x = theta / travel
//   friction (Karnopp): stuck while |Km i - T_spring| <= s Fc, else Fc sign(w), with the
//            Coulomb level Fc different when opening and closing and growing with x
//   stops:   inelastic at theta = 0 and theta = travel
//
// The command computed from a sample reaches the motor `latency` later (serial link and
// computation on the bench), which is what makes |b2| > |b1| in the identified ARX models.
// Current is integrated exactly over each internal step (it is stiff: L / R = 1 ms).
#pragma once

#include <cmath>

#include "core/config.h"
#include "core/random.h"

namespace valverl {

struct PlantParams {
  double supply_voltage = 12.0;  // motor shield supply [V]
  double inertia = 0.0021;       // J, plate + rotor at the plate shaft [kg m^2]
  double torque_constant = 0.383;  // Km = Kb at the plate shaft (gearbox folded in) [N m / A]
  double resistance = 1.5;       // R [ohm]
  double inductance = 1.5e-3;    // L [H]
  double viscous = 0.08;         // B [N m s / rad]
  double travel = 1.4;           // angle between the two stops [rad]
  double spring_preload = 0.237;  // T_pre, spring torque at rest [N m]
  double spring_rise = 1.63;     // dT, spring torque added over the travel [N m]
  double spring_cubic = 0.30;    // c, progressive part of the spring in [0, 1]
  double coulomb_opening = 0.025;  // Coulomb friction while driven away from rest [N m]
  double coulomb_closing = 0.050;  // Coulomb friction while returning to rest [N m]
  double coulomb_growth = 0.99;  // relative growth of friction over the travel
  double stiction_ratio = 1.3;   // static / Coulomb friction
  double latency_s = 0.0198;     // sample-to-motor delay [s]
  double internal_dt = 1e-3;     // integration step [s]
  double sensor_noise = 0.003;   // std of the sensor reading, normalised units
  int sensor_levels = 1024;      // quantisation levels over [0, 1] (10-bit ADC)
  double friction_trial_std = 0.08;  // lognormal std of friction from episode to episode
  double friction_walk_std = 0.03;   // lognormal random-walk std per second within an episode

  template <class V>
  void visit(V& v) {
    v("supply_voltage", supply_voltage, "motor shield supply [V]", Range{1.0, 48.0});
    v("inertia", inertia, "plate + rotor inertia at the plate shaft [kg m^2]", Range{1e-6, 1.0});
    v("torque_constant", torque_constant, "Km = Kb at the plate shaft [N m/A]", Range{1e-4, 10.0});
    v("resistance", resistance, "armature resistance [ohm]", Range{0.01, 100.0});
    v("inductance", inductance, "armature inductance [H]", Range{1e-6, 1.0});
    v("viscous", viscous, "viscous friction B [N m s/rad]", Range{0.0, 10.0});
    v("travel", travel, "angle between rest and driven stops [rad]", Range{0.1, 3.2});
    v("spring_preload", spring_preload, "spring torque at rest [N m]", Range{0.0, 10.0});
    v("spring_rise", spring_rise, "spring torque added over the travel [N m]", Range{0.0, 10.0});
    v("spring_cubic", spring_cubic, "progressive (cubic) share of the spring", Range{0.0, 1.0});
    v("coulomb_opening", coulomb_opening, "Coulomb friction driven away from rest [N m]",
      Range{0.0, 5.0});
    v("coulomb_closing", coulomb_closing, "Coulomb friction returning to rest [N m]",
      Range{0.0, 5.0});
    v("coulomb_growth", coulomb_growth, "relative growth of friction over the travel",
      Range{0.0, 10.0});
    v("stiction_ratio", stiction_ratio, "static / Coulomb friction", Range{1.0, 5.0});
    v("latency_s", latency_s, "sample-to-motor delay [s]", Range{0.0, 0.05});
    v("internal_dt", internal_dt, "integration step [s]", Range{1e-5, 1e-3});
    v("sensor_noise", sensor_noise, "sensor noise std, normalised angle", Range{0.0, 0.2});
    v("sensor_levels", sensor_levels, "sensor quantisation levels over [0, 1]", Range{2, 1 << 20});
    v("friction_trial_std", friction_trial_std, "lognormal std of friction per episode",
      Range{0.0, 2.0});
    v("friction_walk_std", friction_walk_std, "lognormal random walk of friction per sqrt(s)",
      Range{0.0, 2.0});
  }
};

struct PlantState {
  double theta = 0.0;      // plate angle from rest [rad]
  double omega = 0.0;      // plate speed [rad/s]
  double current = 0.0;    // armature current [A]
  double pwm = 0.0;        // duty reaching the motor now
  double friction_scale = 1.0;  // this moment's friction level relative to nominal
};

// A const model: parameters in, (state, command, generator) -> next state out.
class ValvePlant {
 public:
  explicit ValvePlant(const PlantParams& p);

  const PlantParams& params() const { return p_; }
  PlantState rest_state() const { return PlantState{}; }
  // Draws this episode's friction level.
  void begin_episode(PlantState& s, Rng& rng) const;
  // One sample period of `period_s` with `pwm` commanded at its start.
  PlantState step(const PlantState& s, double pwm, double period_s, Rng& rng) const;
  double normalised_angle(const PlantState& s) const { return 1.0 - s.theta / p_.travel; }
  // The sensor's reading: noise, then quantisation, within [0, 1].
  double sensor_reading(const PlantState& s, Rng& rng) const;

  // The net torque on the plate at rest in `s` under a steady current (for tests).
  double spring_torque(double theta) const;

 private:
  void substep(PlantState& s, double pwm) const;
  PlantParams p_;
  double current_decay_;  // exp(-R dt / L)
};

}  // namespace valverl
