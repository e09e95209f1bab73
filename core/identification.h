// Identification and PI design (section III-A), as in Witrant et al. 2023:
// a PRBS around an operating point, a least-squares ARX fit, then a PI in velocity form.
#pragma once

#include <cstdint>
#include <vector>

namespace valverl {

// Maximal-length PRBS from a Fibonacci LFSR. `bits` = 10 gives period 1023; the paper
// uses 1022 samples of it. Values are centre +/- amplitude.
struct PrbsConfig {
  int length = 1022;
  int bits = 10;
  double centre = 0.16;
  double amplitude = 0.05;
  int samples_per_bit = 1;
  uint32_t lfsr_seed = 1;  // any non-zero register start
};
std::vector<double> prbs(const PrbsConfig& c);

// alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2} (eq. 2), fitted on deviations from the
// record's means (the model has no offset term; the operating point is removed).
struct ArxModel {
  double a = 0.0, b1 = 0.0, b2 = 0.0;
  double rmse = 0.0;        // one-step-ahead residual RMS on the fitted record
  double mean_angle = 0.0;  // operating point removed before the fit
  double mean_control = 0.0;
  double static_gain() const { return (b1 + b2) / (1.0 - a); }
};
// Fits the model to aligned records (angle[t] sampled after control[t-1] was applied).
ArxModel fit_arx(const std::vector<double>& angle, const std::vector<double>& control);

// u_t = u_{t-1} - r0 alpha_t - r1 alpha_{t-1} + (r0 + r1) alpha_ref_t (eq. 1).
struct PiGains {
  double r0 = 0.0, r1 = 0.0;
};

// Pole placement on the full ARX loop. With the PI, the closed-loop characteristic
// polynomial is
//   z^3 + (b1 r0 - 1 - a) z^2 + (a + b1 r1 + b2 r0) z + b2 r1.
// Two gains cannot place three poles, so we ask for a double pole p = exp(-w_n T) (zeta = 1)
// and let the third pole q fall where it must: matching (z - p)^2 (z - q) gives q = -b2 r1 / p^2
// and a linear 2x2 system in (r0, r1). w_n = 3.358 / t_R, the 10-90 % rise time of a
// critically damped second-order system. The double pole dominates when |q| < p, which the
// result reports; the tests check the rise time and overshoot on the ARX step response.
// zeta != 1 places the complex pair exp((-zeta w_n +/- j w_n sqrt(1 - zeta^2)) T) instead,
// with w_n from the rise-time approximation t_R = (1 - 0.4167 zeta + 2.917 zeta^2) / w_n.
struct PiDesign {
  PiGains gains;
  double dominant_pole_radius = 0.0;
  double third_pole = 0.0;
};
PiDesign design_pi(const ArxModel& m, double zeta, double rise_time_s, double period_s);

// The ARX loop under a PI: closed-loop poles (moduli) and the step response's properties.
struct StepMetrics {
  double rise_time_s = 0.0;      // 10-90 %
  double overshoot = 0.0;        // relative to the step
  double settling_time_s = 0.0;  // within 2 %
  double final_value = 0.0;
};
// `period_s` is the model's sample time T (it dates the samples: rise and settling in s).
StepMetrics arx_step_response(const ArxModel& m, const PiGains& g, double period_s,
                              int steps = 400);

}  // namespace valverl
