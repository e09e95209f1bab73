#include "envs/arx_plant.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace valverl {

void ArxParams::validate(const YamlReader& r) const {
  if (b.empty()) r.fail("b", "is empty: the control must reach the output (at least b_1)");
  if (!(output_min < output_max))
    r.fail("output_max",
           fmt::format("value {} must exceed output_min ({})", output_max, output_min));
}

double ArxParams::sum_a() const { return std::accumulate(a.begin(), a.end(), 0.0); }
double ArxParams::sum_b() const { return std::accumulate(b.begin(), b.end(), 0.0); }

double ArxParams::static_gain() const {
  const double d = 1.0 - sum_a();
  return d == 0.0 ? std::numeric_limits<double>::quiet_NaN() : sum_b() / d;
}

double ArxParams::steady_output(double u) const {
  const double d = 1.0 - sum_a();
  return d == 0.0 ? std::numeric_limits<double>::quiet_NaN() : (c + u * sum_b()) / d;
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

ArxState ArxPlant::steady_state(double u, double y_if_integrator) const {
  const double y = p_.steady_output(u);
  ArxState s;
  s.y.assign(ny_, clamp(std::isnan(y) ? y_if_integrator : y));
  s.u.assign(nu_, u);
  return s;
}

ArxState ArxPlant::step(const ArxState& s, double u, Rng& rng) const {
  ArxState next;
  step(s, u, rng, next);
  return next;
}

void ArxPlant::step(const ArxState& s, double u, Rng& rng, ArxState& next) const {
  next.u.resize(nu_);
  next.u[0] = u;  // u_t, now applied
  std::copy(s.u.begin(), s.u.begin() + (nu_ - 1), next.u.begin() + 1);
  // y_{t+1} = sum a_i y_{t+1-i} + sum b_j u_{t+1-j} + c + e
  double y = p_.c;
  for (int i = 0; i < p_.na(); ++i) y += p_.a[i] * s.y[i];
  for (int j = 0; j < p_.nb(); ++j) y += p_.b[j] * next.u[j];
  if (p_.process_noise > 0.0) y += p_.process_noise * rng.normal();
  next.y.resize(ny_);
  next.y[0] = clamp(y);
  std::copy(s.y.begin(), s.y.begin() + (ny_ - 1), next.y.begin() + 1);
}

double ArxPlant::measure(const ArxState& s, Rng& rng) const {
  return p_.sensor_noise > 0.0 ? s.y[0] + p_.sensor_noise * rng.normal() : s.y[0];
}

}  // namespace valverl
