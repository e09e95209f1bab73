// A physical model of an electronic throttle body (Deur et al. 2004; Pavković et al. 2006),
// calibrated per valve in envs/valves/*.yaml (docs/valve-model.md). Plate angle theta [rad]
// from the rest stop (0) towards the driven stop (travel). The normalised angle of the paper
// (section II-B) is alpha = 1 - theta / travel: 1 at rest with PWM 0, 0 at the driven stop.
//
//   motor      L di/dt = u V - R(T) i - Km w                [V]   u: PWM duty in [0, 1], V = 12 V
//   winding    R(T) = R0 (1 + k_T dT),  C dT/dt = R(T) i^2 - dT / R_th    [K]   (self-heating)
//   plate      J dw/dt = Km i - T_spring(theta) - T_friction - B w        [N m]
//   spring     T_spring = T_pre + dT_s ((1 - c) x + c x^3),  x = theta / travel   (progressive,
//              with preload: the limp-home spring of the literature)
//   friction   Karnopp stick-slip: while w = 0 the plate stays put as long as
//              |Km i - T_spring| <= s(x) F(x, dir); sliding, T_friction = F(x, sign w) sign w,
//              F(x, dir) = F_dir (1 + g x) f,  F_open != F_close (asymmetric hysteresis, II-B),
//              s(x) = s_0 + (s_1 - s_0) x^2: breakaway grows towards the driven stop, where the
//              spring loads the shaft bearings most (the PI's hunting at low angles, V-A)
//   variation  f = exp(z_trial + z_walk): z_trial ~ N(0, sigma_trial) drawn per episode,
//              z_walk an Ornstein-Uhlenbeck process (stationary std sigma_walk, time constant
//              tau_walk) within the episode; the winding starts each episode dT0 ~ U(0, dT_max)
//              above ambient (the valve was used before). These give the trial-to-trial
//              spread of the staircase test ("angles vary significantly between each trial").
//   stops      inelastic at theta = 0 and theta = travel
//   latency    the command computed from a sample reaches the motor `latency` later (serial
//              link and computation on the bench): what makes |b2| > |b1| in the ARX models
//   sensor     alpha + N(0, sigma_s), quantised to `sensor_levels` levels, clipped to [0, 1]
//
// Integration: current exactly over each internal step with w frozen (L / R = 1 ms is stiff),
// then semi-implicit Euler for the plate (viscous term implicit). The latency boundary falls
// inside one internal step, whose voltage is the time-weighted mix of the two commands, so the
// latency is a continuous parameter. R(T), the current's decay factor and the friction level
// are updated once per sample period (they change over seconds), which keeps the inner loop
// free of transcendental functions.
#pragma once

#include <cmath>

#include "core/config.h"
#include "core/random.h"

namespace valverl {

// The bench's control period (section II-A: the Arduino samples and commands every 50 ms).
// Everything else reads it from the backend or the env's spec (EnvSpec::period_s).
constexpr double kValvePeriodS = 0.05;

struct PlantParams {
  double supply_voltage = 12.0;       // motor shield supply [V]
  double inertia = 0.0021;            // J, plate + rotor at the plate shaft [kg m^2]
  double torque_constant = 0.383;     // Km = Kb at the plate shaft (gearbox folded in) [N m / A]
  double resistance = 1.5;            // R0, armature resistance at ambient temperature [ohm]
  double inductance = 1.5e-3;         // L [H]
  double viscous = 0.08;              // B [N m s / rad]
  double travel = 1.4;                // angle between the two stops [rad]
  double spring_preload = 0.237;      // T_pre, spring torque at rest [N m]
  double spring_rise = 1.63;          // dT_s, spring torque added over the travel [N m]
  double spring_cubic = 0.30;         // c, progressive part of the spring in [0, 1]
  double coulomb_opening = 0.025;     // F_open, Coulomb friction driven away from rest [N m]
  double coulomb_closing = 0.050;     // F_close, Coulomb friction returning to rest [N m]
  double coulomb_growth = 0.99;       // g, relative growth of friction over the travel
  double stiction_ratio = 1.3;        // s_0, static / Coulomb friction at rest
  double stiction_ratio_stop = 1.3;   // s_1, static / Coulomb friction at the driven stop
  double latency_s = 0.0198;          // sample-to-motor delay [s]
  double internal_dt = 1e-3;          // integration step [s]
  double sensor_noise = 0.003;        // std of the sensor reading, normalised units
  int sensor_levels = 1024;           // quantisation levels over [0, 1] (10-bit ADC)
  double friction_trial_std = 0.2;    // sigma_trial, lognormal std of friction per episode
  double friction_walk_std = 0.1;     // sigma_walk, stationary std of the within-episode walk
  double friction_walk_time_s = 5.0;  // tau_walk, correlation time of the walk [s]
  double temp_coefficient = 0.00393;  // k_T, copper resistance coefficient [1/K]
  double thermal_capacity = 60.0;     // C, winding heat capacity [J/K]
  double thermal_resistance = 0.8;    // R_th, winding to valve body [K/W]
  double winding_temp_spread = 50.0;  // dT_max, episode start temperature above ambient [K]
  double supply_spread = 0.0;         // s_V, episode supply uniform in V (1 +/- s_V)

  template <class V>
  void visit(V& v) {
    v("supply_voltage", supply_voltage, "motor shield supply [V]", Range{1.0, 48.0});
    v("inertia", inertia, "plate + rotor inertia at the plate shaft [kg m^2]", Range{1e-6, 1.0});
    v("torque_constant", torque_constant, "Km = Kb at the plate shaft [N m/A]", Range{1e-4, 10.0});
    v("resistance", resistance, "armature resistance at ambient temperature [ohm]",
      Range{0.01, 100.0});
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
    v("stiction_ratio", stiction_ratio, "static / Coulomb friction at rest", Range{1.0, 5.0});
    v("stiction_ratio_stop", stiction_ratio_stop, "static / Coulomb friction at the driven stop",
      Range{1.0, 5.0});
    v("latency_s", latency_s, "sample-to-motor delay [s]", Range{0.0, 0.049});
    v("internal_dt", internal_dt, "integration step [s] (must divide the 50 ms period)",
      Range{1e-5, 1e-3});
    v("sensor_noise", sensor_noise, "sensor noise std, normalised angle", Range{0.0, 0.2});
    v("sensor_levels", sensor_levels, "sensor quantisation levels over [0, 1]", Range{2, 1 << 20});
    v("friction_trial_std", friction_trial_std, "lognormal std of friction per episode",
      Range{0.0, 2.0});
    v("friction_walk_std", friction_walk_std,
      "stationary lognormal std of the within-episode friction walk", Range{0.0, 2.0});
    v("friction_walk_time_s", friction_walk_time_s, "correlation time of the friction walk [s]",
      Range{0.1, 1e4});
    v("temp_coefficient", temp_coefficient, "winding resistance temperature coefficient [1/K]",
      Range{0.0, 0.01});
    v("thermal_capacity", thermal_capacity, "winding heat capacity [J/K]", Range{0.1, 1e4});
    v("thermal_resistance", thermal_resistance, "winding to body thermal resistance [K/W]",
      Range{0.0, 100.0});
    v("winding_temp_spread", winding_temp_spread,
      "episode start winding temperature above ambient, uniform in [0, this] [K]",
      Range{0.0, 100.0});
    v("supply_spread", supply_spread,
      "episode supply voltage uniform in supply_voltage x (1 +/- this) (0: fixed)",
      Range{0.0, 0.5});
  }
  // The internal step must divide the bench's 50 ms period (section II-A), or every period
  // would be rounded to a whole number of steps.
  void validate(const YamlReader& r) const {
    const double n = kValvePeriodS / internal_dt;
    if (std::abs(n - std::round(n)) > 1e-6)
      r.fail("internal_dt",
             "value " + std::to_string(internal_dt) + " does not divide the 50 ms period");
  }
};

struct PlantState {
  double theta = 0.0;           // plate angle from rest [rad]
  double omega = 0.0;           // plate speed [rad/s]
  double current = 0.0;         // armature current [A]
  double pwm = 0.0;             // duty reaching the motor now (the last command, in flight)
  double winding_rise = 0.0;    // winding temperature above ambient [K]
  double friction_trial = 0.0;  // z_trial, this episode's log friction level
  double friction_walk = 0.0;   // z_walk, the within-episode log deviation
  double friction_scale = 1.0;  // f = exp(z_trial + z_walk)
  double supply_scale = 1.0;    // this episode's supply / supply_voltage
};

// A const model: parameters in, (state, command, generator) -> next state out.
class ValvePlant {
 public:
  explicit ValvePlant(const PlantParams& p);

  const PlantParams& params() const { return p_; }
  PlantState rest_state() const { return PlantState{}; }
  // Draws this episode's friction level and winding start temperature. The plate, current
  // and command stay where they are.
  void begin_episode(PlantState& s, Rng& rng) const;
  // One sample period of `period_s` with `pwm` commanded at its start. Draws from `rng` only
  // for the friction walk: with friction_walk_std = 0 the step is a pure function of its
  // inputs (model-based rollouts, e.g. envs/oracle, rely on that).
  PlantState step(const PlantState& s, double pwm, double period_s, Rng& rng) const;
  double normalised_angle(const PlantState& s) const { return 1.0 - s.theta / p_.travel; }
  // The sensor's reading: noise, then quantisation, within [0, 1].
  double sensor_reading(const PlantState& s, Rng& rng) const;

  // T_spring(theta) [N m].
  double spring_torque(double theta) const;
  // Coulomb friction level F(x, dir) of state `s` [N m] (dir > 0: opening).
  double coulomb(const PlantState& s, double dir) const;
  // R(T) of state `s` [ohm].
  double resistance(const PlantState& s) const {
    return p_.resistance * (1.0 + p_.temp_coefficient * s.winding_rise);
  }

 private:
  // What stays constant over one sample period.
  struct PeriodConstants {
    double decay;    // exp(-R dt / L)
    double inv_r;    // 1 / R
    double f_open;   // F_open f
    double f_close;  // F_close f
  };
  // One internal step; returns i^2 for the winding's heat balance.
  double substep(PlantState& s, double pwm, const PeriodConstants& k) const;

  PlantParams p_;
  // Precomputed from p_ (the inner loop only multiplies).
  double dt_over_j_ = 0.0;
  double viscous_factor_ = 1.0;  // 1 / (1 + dt B / J)
  double inv_travel_ = 1.0;
  double spring_linear_ = 0.0;   // dT_s (1 - c)
  double spring_cubic_ = 0.0;    // dT_s c
  double stiction_slope_ = 0.0;  // s_1 - s_0
};

}  // namespace valverl
