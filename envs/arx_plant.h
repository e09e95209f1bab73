// A linear ARX plant of any order and any number of inputs (section III-A's model class,
// eq. 2, generalised):
//
//   y_t = sum_{i=1..na} a_i y_{t-i} + sum_{j=1..nb} sum_{k=1..m} b_jk u_{k,t-j} + c + e_t,
//   e_t ~ N(0, s_p); one input (m = 1): sum_j b_j u_{t-j}, eq. 2's form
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
//   y_ss(u) = (c + sum_k u_k sum_j b_jk) / (1 - sum a),  static gain of input k
//   K_k = sum_j b_jk / (1 - sum a)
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
  std::vector<double> a{0.78};  // a_1..a_na, output lags (na >= 0)
  // b_jk, control lags (nb >= 1) by inputs (m >= 1), row-major: b[m j + k] (one input: b_j).
  // An env section gives several inputs as one row per lag, one column per input.
  std::vector<double> b{-0.18, -0.23};
  int inputs = 1;   // m, the columns of b (not a key: the shape of `b`)
  double c = 0.22;  // constant term [output units]
  double output_min = -std::numeric_limits<double>::infinity();  // lower stop
  double output_max = std::numeric_limits<double>::infinity();   // upper stop
  double process_noise = 0.0;  // s_p, std of the equation error e_t [output units]
  double sensor_noise = 0.0;   // s_s, std of the measurement noise [output units]

  template <class V>
  void visit(V& v) {
    v("a", a, "output lag coefficients a_1..a_na of y_t = sum a_i y_{t-i} + sum b_j u_{t-j} + c",
      Range{-10.0, 10.0});
    v("b", b,
      "control lag coefficients b_1..b_nb (at least one); several inputs: one row per lag, one "
      "column per input, [[b_11, b_12], [b_21, b_22]]",
      Range{-100.0, 100.0});
    v("c", c, "constant term (operating point) [output units]", Range{-100.0, 100.0});
    v("output_min", output_min, "lower stop of the output (-inf: none)");
    v("output_max", output_max, "upper stop of the output (inf: none)");
    v("process_noise", process_noise, "std of the equation error e_t", Range{0.0, 10.0});
    v("sensor_noise", sensor_noise, "std of the measurement noise", Range{0.0, 10.0});
  }
  void validate(const YamlReader& r) const;

  int na() const { return static_cast<int>(a.size()); }
  int nb() const { return static_cast<int>(b.size()) / inputs; }
  double b_at(int lag, int input) const {
    return b[static_cast<std::size_t>(inputs * lag + input)];
  }
  double sum_a() const;
  double sum_b(int input = 0) const;  // sum_j b_j,input
  // K_k = sum_j b_jk / (1 - sum a); NaN if sum a == 1 (an integrator).
  double static_gain(int input = 0) const;
  // y_ss(u) between the stops (not clamped); NaN if sum a == 1. One entry per input.
  double steady_output(const double* u) const;
  double steady_output(double u) const { return steady_output(&u); }  // one input
};

// The paper's first-order model alpha_t = a alpha_{t-1} + b1 u_{t-1} + b2 u_{t-2} in the
// valve's units: c = 1 - a puts the rest (u = 0) at alpha = 1, and the stops at 0 and 1.
ArxParams paper_arx_params(double a, double b1, double b2);

// The lag window after sample t: y[0] = y_t, y[1] = y_{t-1}, ... (at least max(na, 2)
// entries) and u[0] = u_{t-1}, u[1] = u_{t-2}, ... (at least max(nb, 2) entries): the
// controls already applied, the newest first; with m inputs u[m j + k] = u_{k,t-1-j}.
struct ArxState {
  std::vector<double> y;
  std::vector<double> u;
};

class ArxPlant {
 public:
  explicit ArxPlant(ArxParams p);

  const ArxParams& params() const { return p_; }
  int inputs() const { return p_.inputs; }
  // The equilibrium under a constant control u (one entry per input; the output clamped to
  // the stops). For an integrator (sum a == 1) the output rests at `y_if_integrator` instead.
  ArxState steady_state(const double* u, double y_if_integrator = 0.0) const;
  ArxState steady_state(double u, double y_if_integrator = 0.0) const;  // one input
  // Applies u_t (one entry per input) for one sample into `next` (not `s`), whose storage is
  // reused: a step that allocates nothing. Draws one normal from `rng` if process_noise > 0,
  // none otherwise.
  void step(const ArxState& s, const double* u, Rng& rng, ArxState& next) const;
  // One input: the same, and the window after sample t+1 returned.
  ArxState step(const ArxState& s, double u, Rng& rng) const;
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
