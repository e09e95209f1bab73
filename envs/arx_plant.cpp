#include "envs/arx_plant.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace valverl {

void ArxParams::validate(const YamlReader& r) const {
  if (b.empty()) r.fail("b", "is empty: the control must reach the output (at least b_1)");
  if (inputs < 1 || b.size() % inputs != 0)
    r.fail("b", fmt::format("{} coefficients are not whole rows of {} inputs", b.size(), inputs));
  if (!(output_min < output_max))
    r.fail("output_max",
           fmt::format("value {} must exceed output_min ({})", output_max, output_min));
}

double ArxParams::sum_a() const { return std::accumulate(a.begin(), a.end(), 0.0); }
double ArxParams::sum_b(int input) const {
  double s = 0.0;
  for (int j = 0; j < nb(); ++j) s += b_at(j, input);
  return s;
}

double ArxParams::static_gain(int input) const {
  const double d = 1.0 - sum_a();
  return d == 0.0 ? std::numeric_limits<double>::quiet_NaN() : sum_b(input) / d;
}

double ArxParams::steady_output(const double* u) const {
  const double d = 1.0 - sum_a();
  if (d == 0.0) return std::numeric_limits<double>::quiet_NaN();
  double y = c;
  for (int k = 0; k < inputs; ++k) y += u[k] * sum_b(k);
  return y / d;
}

ArxParams paper_arx_params(double a, double b1, double b2) {
  ArxParams p;
  p.a = {a};
  p.b = {b1, b2};
  p.c = 1.0 - a;
  p.output_min = 0.0;
  p.output_max = 1.0;
  return p;
}

ArxPlant::ArxPlant(ArxParams p)
    : p_(std::move(p)), ny_(std::max(p_.na(), 2)), nu_(std::max(p_.nb(), 2)) {}

double ArxPlant::clamp(double y) const {
  return std::min(std::max(y, p_.output_min), p_.output_max);
}

ArxState ArxPlant::steady_state(const double* u, double y_if_integrator) const {
  const double y = p_.steady_output(u);
  const int m = p_.inputs;
  ArxState s;
  s.y.assign(ny_, clamp(std::isnan(y) ? y_if_integrator : y));
  s.u.resize(static_cast<std::size_t>(nu_) * m);
  for (int j = 0; j < nu_; ++j) std::copy(u, u + m, s.u.begin() + m * j);
  return s;
}

ArxState ArxPlant::steady_state(double u, double y_if_integrator) const {
  if (p_.inputs != 1) throw std::invalid_argument("ArxPlant: one control for a multi-input plant");
  return steady_state(&u, y_if_integrator);
}

ArxState ArxPlant::step(const ArxState& s, double u, Rng& rng) const {
  ArxState next;
  step(s, u, rng, next);
  return next;
}

void ArxPlant::step(const ArxState& s, double u, Rng& rng, ArxState& next) const {
  if (p_.inputs != 1) throw std::invalid_argument("ArxPlant: one control for a multi-input plant");
  step(s, &u, rng, next);
}

void ArxPlant::step(const ArxState& s, const double* u, Rng& rng, ArxState& next) const {
  const int m = p_.inputs;
  next.u.resize(static_cast<std::size_t>(nu_) * m);
  std::copy(u, u + m, next.u.begin());  // u_t, now applied
  std::copy(s.u.begin(), s.u.begin() + (nu_ - 1) * m, next.u.begin() + m);
  // y_{t+1} = sum a_i y_{t+1-i} + sum_j sum_k b_jk u_{k,t+1-j} + c + e
  double y = p_.c;
  for (int i = 0; i < p_.na(); ++i) y += p_.a[i] * s.y[i];
  for (int j = 0; j < p_.nb(); ++j)
    for (int k = 0; k < m; ++k) y += p_.b[m * j + k] * next.u[m * j + k];
  if (p_.process_noise > 0.0) y += p_.process_noise * rng.normal();
  next.y.resize(ny_);
  next.y[0] = clamp(y);
  std::copy(s.y.begin(), s.y.begin() + (ny_ - 1), next.y.begin() + 1);
}

double ArxPlant::measure(const ArxState& s, Rng& rng) const {
  return p_.sensor_noise > 0.0 ? s.y[0] + p_.sensor_noise * rng.normal() : s.y[0];
}

}  // namespace valverl
