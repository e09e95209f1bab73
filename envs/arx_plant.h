// A linear ARX plant of any order (section III-A's model class, eq. 2, generalised):
//
//   y_t = sum_{i=1..na} a_i y_{t-i} + sum_{j=1..nb} b_j u_{t-j} + c + e_t,  e_t ~ N(0, s_p)
//   y_t clamped to [output_min, output_max] (inelastic stops; unbounded by default)
//   measured y~_t = y_t + N(0, s_s)
//
//   y     output, in the units of the model (the valves: the normalised angle, 1 at rest with
//         PWM 0, 0 at the driven stop)
//   u     control (the valves: PWM duty, a fraction of the 12 V supply), held for one sample
//   c     constant term: the operating point the model was fitted around (fit_arx removes
//         the means; c = (1 - sum a) y_0 puts the equilibrium at u = 0 on y_0)
//   T     sample period (the valves: 50 ms); the model is in samples, T only dates them
//
// Between the stops the steady state under a constant u is
//   y_ss(u) = (c + u sum b) / (1 - sum a),  static gain K = sum b / (1 - sum a)
// (for sum a != 1). The plant holds no state: ArxState is the lag window, and step() is a
// const function of (state, control, generator).
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "core/config.h"
#include "core/random.h"

namespace valverl {

struct ArxParams {
  std::vector<double> a{0.78};          // a_1..a_na, output lags (na >= 0)
  std::vector<double> b{-0.18, -0.23};  // b_1..b_nb, control lags (nb >= 1)
  double c = 0.22;                      // constant term [output units]
  double output_min = -std::numeric_limits<double>::infinity();  // lower stop
  double output_max = std::numeric_limits<double>::infinity();   // upper stop
  double process_noise = 0.0;  // s_p, std of the equation error e_t [output units]
  double sensor_noise = 0.0;   // s_s, std of the measurement noise [output units]

  template <class V>
  void visit(V& v) {
    v("a", a, "output lag coefficients a_1..a_na of y_t = sum a_i y_{t-i} + sum b_j u_{t-j} + c",
      Range{-10.0, 10.0});
    v("b", b, "control lag coefficients b_1..b_nb (at least one)", Range{-100.0, 100.0});
    v("c", c, "constant term (operating point) [output units]", Range{-100.0, 100.0});
    v("output_min", output_min, "lower stop of the output (-inf: none)");
    v("output_max", output_max, "upper stop of the output (inf: none)");
    v("process_noise", process_noise, "std of the equation error e_t", Range{0.0, 10.0});
    v("sensor_noise", sensor_noise, "std of the measurement noise", Range{0.0, 10.0});
  }
  void validate(const YamlReader& r) const;

  int na() const { return static_cast<int>(a.size()); }
  int nb() const { return static_cast<int>(b.size()); }
  double sum_a() const;
  double sum_b() const;
  // K = sum b / (1 - sum a); NaN if sum a == 1 (an integrator).
  double static_gain() const;
  // y_ss(u) between the stops (not clamped); NaN if sum a == 1.
  double steady_output(double u) const;
};

// The paper's first-order model alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2} in the
// valve's units: c = 1 - a puts the rest (u = 0) at alpha = 1, and the stops at 0 and 1.
ArxParams paper_arx_params(double a, double b1, double b2);

// The lag window after sample t: y[0] = y_t, y[1] = y_{t-1}, ... (at least max(na, 2)
// entries) and u[0] = u_{t-1}, u[1] = u_{t-2}, ... (at least max(nb, 2) entries): the
// controls already applied, the newest first.
struct ArxState {
  std::vector<double> y;
  std::vector<double> u;
};

class ArxPlant {
 public:
  explicit ArxPlant(ArxParams p);

  const ArxParams& params() const { return p_; }
  // The equilibrium under a constant control u (the output clamped to the stops). For an
  // integrator (sum a == 1) the output rests at `y_if_integrator` instead.
  ArxState steady_state(double u, double y_if_integrator = 0.0) const;
  // Applies u_t for one sample: returns the window after sample t+1. Draws one normal
  // from `rng` if process_noise > 0, none otherwise.
  ArxState step(const ArxState& s, double u, Rng& rng) const;
  // The same into `next` (not `s`), whose storage is reused: a step that allocates nothing.
  void step(const ArxState& s, double u, Rng& rng, ArxState& next) const;
  // y~_t = y_t + N(0, sensor_noise): one normal if sensor_noise > 0, none otherwise.
  double measure(const ArxState& s, Rng& rng) const;
  // The noise-free output y_t of a window.
  static double output(const ArxState& s) { return s.y[0]; }

 private:
  double clamp(double y) const;
  ArxParams p_;
  int ny_, nu_;  // window lengths
};

}  // namespace valverl
