// The paper's discrete PI in velocity form (eq. 1), a guide for PI-RL:
//   u_t = clamp_U(u_{t-1} - r0 alpha_t - r1 alpha_{t-1} + (r0 + r1) alpha_ref_t).
// Anti-windup comes with the form: u_{t-1} is the clamped control the loop applied, so the
// integral cannot run away while the output saturates.
// supply_compensation: the increment divided by the observed supply s (the env's "supply",
// env.observe_supply: the episode's supply over the nominal), so that the loop's gain in volts
// stays the nominal one whatever the battery gives; s is constant in an episode, and a duty of
// u at s drives what u s does at the nominal supply.
#pragma once

#include <string>

#include "agents/guides/guide.h"
#include "core/identification.h"

namespace valverl {

struct PiGuideConfig {
  std::string type = "pi";
  // preset: the paper's published gains for this valve; design: pole placement (see
  // design_pi) on the valve's published ARX model; manual: r0 and r1 below.
  std::string gains = "preset";
  double r0 = 0.0;
  double r1 = 0.0;
  double zeta = 1.0;         // damping ratio for `design`
  double rise_time_s = 0.8;  // 10-90 % rise time for `design`
  bool supply_compensation = false;

  template <class V>
  void visit(V& v) {
    v("type", type, "guide type (registered name)");
    v("gains", gains, "where the gains come from", OneOf{"preset", "design", "manual"});
    v("r0", r0, "PI gain r0 (manual)", Range{-100.0, 100.0});
    v("r1", r1, "PI gain r1 (manual)", Range{-100.0, 100.0});
    v("zeta", zeta, "damping ratio (design)", Range{0.1, 5.0});
    v("rise_time_s", rise_time_s, "rise time [s] (design)", Range{0.05, 20.0});
    v("supply_compensation", supply_compensation,
      "divide the PI's increment by the observed supply (needs env.observe_supply)");
  }
};

// The gains a config asks for on an env: `preset` reads the env's published pi.r0, pi.r1,
// `design` places the poles on its published ARX model (arx.a, arx.b1, arx.b2).
PiGains resolve_pi_gains(const PiGuideConfig& c, const EnvSpec& spec, const std::string& who);

// Where eq. 1 reads alpha_ref_t, alpha_{t-1}, alpha_t and u_{t-1} in the observation: by
// name from the env's spec; the default is the valve's layout.
struct PiLayout {
  int reference = 0, previous_angle = 1, angle = 2, previous_control = 3;
  int supply = -1;  // supply_compensation: the observed supply's entry; -1: none
  static PiLayout from(const EnvSpec& spec, const std::string& who, bool supply = false);
};

class PiGuide : public Guide {
 public:
  PiGuide(const PiGains& gains, const ControlRange& range, const PiLayout& layout = {})
      : g_(gains), range_(range), at_(layout) {}
  double control(const Observation& x) const override {
    if (at_.supply >= 0) {
      const double du = -g_.r0 * x[at_.angle] - g_.r1 * x[at_.previous_angle] +
                        (g_.r0 + g_.r1) * x[at_.reference];
      return range_.clamp(x[at_.previous_control] + du / x[at_.supply]);
    }
    return range_.clamp(x[at_.previous_control] - g_.r0 * x[at_.angle] -
                        g_.r1 * x[at_.previous_angle] + (g_.r0 + g_.r1) * x[at_.reference]);
  }
  void control_batch(const float* x, int n, int observation_size, float* out) const override;
  std::string describe() const override;
  const PiGains& gains() const { return g_; }

 private:
  PiGains g_;
  ControlRange range_;
  PiLayout at_;
};

}  // namespace valverl
