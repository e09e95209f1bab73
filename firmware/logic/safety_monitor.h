// The decision module of Simplex-style runtime assurance (Sha, IEEE Software 2001; Seto et al.
// 1998) with a conservative cost budget (Garcelon et al., AISTATS 2020) as its safe envelope:
// shared by the guided agent (agents/assurance.h, in training and evaluation) and the board, so
// that both take the same decisions from the same floats. Plain C++: no allocation, no STL,
// float arithmetic, builds for the host and with avr-g++.
//
// Every tick, before the controller acts, the module
//   1. adds the last tick's cost to the episode's actual sums, from what it observes:
//        C_abs += |alpha_t - ref_{t-1}|,  C_sq += (alpha_t - ref_{t-1})^2
//      (the valves' cost, section II-C, on the observed angle, and the squared error the
//      evaluations' MSE sums);
//   2. advances the guide in closed loop on the identified ARX model (eq. 2, with an offset for
//      the operating point), driven by the same references:
//        alpha^_t = a alpha^_{t-1} + b1 u^_{t-1} + b2 u^_{t-2} + c
//        u^_t     = clamp_U(u^_{t-1} - r0 alpha^_t - r1 alpha^_{t-1} + (r0 + r1) ref_t)   (eq. 1)
//      and adds its predicted costs to G_abs, G_sq in the same way;
//   3. hands control to the guide for the rest of the episode as soon as, for either cost,
//        C > (1 + alpha) kappa G + slack + credit
//      kappa: the model's calibration against reality (a lower quantile of actual / predicted
//      guide cost, so that kappa G under-estimates the guide's real cost); with operating
//      regions, kappa G is the sum over the regions of kappa_r G_r, each tick's predicted cost
//      counted in the region of the reference it tracks (below); slack: an absolute
//      allowance (at the start G = 0); credit: in training (<= 0) what earlier episodes
//      overspent of a cumulative budget, in an evaluation with its own budget what its earlier
//      episodes left of it, either sign (the host's; 0 on the board: each episode on its own).
// The guide is the verified controller; in velocity form its memory u_{t-1} is the applied
// control in the observation, so the switch is bumpless.
//
// Episode starts: begin() when the caller knows (the trainer's episode end), and a tick whose
// observation does not continue the last one (previous angle and previous control not the
// last tick's angle and applied control) starts one too: the evaluations and the board call
// step() only. A missed start (a reset to exactly the last state) merges two episodes into one
// budget, whose simulation is then still that of the real state.
#pragma once

#include <stdint.h>

namespace valverl {
namespace fw {

// Operating regions: the ARX's error against the guide's real cost depends on where the valve
// operates (dry friction holds a small step, section II, which the linear model moves at once;
// near the end of the travel the affine model cannot reach a reference the real valve, with its
// non-linear return spring, does), so kappa may be calibrated per region. A reference is in
// region 2 b + c: b = 1 if the step it starts (|reference - angle| at the tick it first appears)
// is at least region_step, c = 1 if the reference is at least region_reference; an edge of 0
// leaves its bit 0. Both 0: one region, kappa_abs and kappa_sq.
constexpr uint8_t kMonitorRegions = 4;

// The identified model, the guide's gains and U, and the budget: what the module needs.
struct MonitorParams {
  float a = 0, b1 = 0, b2 = 0, c = 0;  // ARX (eq. 2) with offset c
  float r0 = 0, r1 = 0;                // the guide's PI (eq. 1)
  float u_min = 0, u_max = 0;          // U
  float alpha = 0;                     // the budget's margin over the guide
  float kappa_abs = 0, kappa_sq = 0;   // model calibration, per cost
  float slack_abs = 0, slack_sq = 0;   // absolute allowances, per cost
  float excess_factor = 1;             // on the model's predicted recovery excess
  uint8_t horizon = 20;                // ticks of the predicted recovery
  uint8_t latch = 1;                   // 1: a rejection hands over for the episode's rest
  // Operating regions (both edges 0: none). Not in visit(): their own block of the saved file.
  float region_step = 0, region_reference = 0;
  float kappa_abs_region[kMonitorRegions] = {}, kappa_sq_region[kMonitorRegions] = {};
  bool regions() const { return region_step > 0 || region_reference > 0; }
  uint8_t region_of(float ref, float angle) const {
    const float d = ref > angle ? ref - angle : angle - ref;
    return static_cast<uint8_t>((region_step > 0 && d >= region_step ? 2 : 0) |
                                (region_reference > 0 && ref >= region_reference ? 1 : 0));
  }

  // Every field by its name, floats then the two counts: the one list that the saved file
  // (agents/assurance.cpp) and generated code read and write.
  template <class P, class F>
  static void visit(P& p, F&& f) {
    f("a", p.a);
    f("b1", p.b1);
    f("b2", p.b2);
    f("c", p.c);
    f("r0", p.r0);
    f("r1", p.r1);
    f("u_min", p.u_min);
    f("u_max", p.u_max);
    f("alpha", p.alpha);
    f("kappa_abs", p.kappa_abs);
    f("kappa_sq", p.kappa_sq);
    f("slack_abs", p.slack_abs);
    f("slack_sq", p.slack_sq);
    f("excess_factor", p.excess_factor);
    f("horizon", p.horizon);
    f("latch", p.latch);
  }
};

// The episode's sums and decision, for logging and tests.
struct MonitorSums {
  float cost_abs = 0, cost_sq = 0;    // actual, so far
  float guide_abs = 0, guide_sq = 0;  // the simulated guide's, so far
  uint16_t ticks = 0;
  uint16_t switch_tick = 0xFFFF;  // the first rejected tick; 0xFFFF: none
  uint16_t rejected = 0;          // ticks whose learned control was rejected
  uint16_t accepted = 0;          // ticks the learned controller acted
  // Per operating region (MonitorParams::region_of): the same sums, for the calibration.
  uint8_t region = 0;  // the region of the reference the episode tracks now
  float cost_abs_region[kMonitorRegions] = {}, cost_sq_region[kMonitorRegions] = {};
  float guide_abs_region[kMonitorRegions] = {}, guide_sq_region[kMonitorRegions] = {};
};

// kappa G: the simulated guide's cost scaled by the model's calibration, per region if any.
inline float kappa_guide_abs(const MonitorParams& p, const MonitorSums& s) {
  if (!p.regions()) return p.kappa_abs * s.guide_abs;
  float k = 0;
  for (uint8_t r = 0; r < kMonitorRegions; ++r) k += p.kappa_abs_region[r] * s.guide_abs_region[r];
  return k;
}
inline float kappa_guide_sq(const MonitorParams& p, const MonitorSums& s) {
  if (!p.regions()) return p.kappa_sq * s.guide_sq;
  float k = 0;
  for (uint8_t r = 0; r < kMonitorRegions; ++r) k += p.kappa_sq_region[r] * s.guide_sq_region[r];
  return k;
}

class SafetyMonitor {
 public:
  void configure(const MonitorParams& p) {
    p_ = p;
    started_ = false;
  }
  const MonitorParams& params() const { return p_; }
  // The cumulative budget's carry-over for the next episode (<= 0; 0: per episode only).
  void set_credit(float credit_abs, float credit_sq) {
    credit_abs_ = credit_abs < 0 ? credit_abs : 0;
    credit_sq_ = credit_sq < 0 ? credit_sq : 0;
  }
  // An evaluation's balance for this episode, of either sign: what its earlier episodes left
  // of the evaluation's budget (the host's evaluation budget; the board budgets each episode).
  void set_balance(float balance_abs, float balance_sq) {
    credit_abs_ = balance_abs;
    credit_sq_ = balance_sq;
  }
  // The next observe() starts an episode.
  void begin() { started_ = false; }
  // Whether a tick with this observation continues the episode (else observe() starts one).
  bool continues(float prev_angle, float prev_control) const {
    return started_ && prev_angle == last_angle_ && prev_control == last_control_;
  }

  // Every tick, first: the tick's observation (eq. 1's inputs). Adds the last tick's actual
  // and predicted costs, and advances the simulated guide.
  void observe(float ref, float prev_angle, float angle, float prev_control) {
    if (!started_ || prev_angle != last_angle_ || prev_control != last_control_) {
      start(prev_angle, angle, prev_control);
      s_.region = p_.region_of(ref, angle);
    } else {
      accumulate(angle);
      if (ref != ref_) s_.region = p_.region_of(ref, angle);  // a step starts: its region
    }
    ref_ = ref;
    angle_ = angle;
    prev_angle_ = prev_angle;
    prev_control_ = prev_control;
    last_angle_ = angle;
  }
  // Then, unless switched(): may the learned controller apply `proposed` this tick? Simplex's
  // check: the cost so far plus the recovery excess the model predicts for it (the guide from
  // the state after `proposed`, against the guide from the simulated guide's own state, over
  // `horizon` ticks at the tick's reference) must stay within the budget, for both costs.
  // false: the guide acts, from now to the episode's end.
  bool accept(float proposed) {
    if (switched_ && p_.latch) return false;
    float real_abs, real_sq, nominal_abs, nominal_sq;
    rollout(angle_, prev_angle_, prev_control_, clamp(proposed), true, real_abs, real_sq);
    rollout(sim_angle_, sim_prev_angle_, sim_u1_, 0, false, nominal_abs, nominal_sq);
    const float excess_abs =
        real_abs > nominal_abs ? p_.excess_factor * (real_abs - nominal_abs) : 0;
    const float excess_sq = real_sq > nominal_sq ? p_.excess_factor * (real_sq - nominal_sq) : 0;
    const bool ok =
        !over(s_.cost_abs + excess_abs, kappa_guide_abs(p_, s_), p_.slack_abs, credit_abs_) &&
        !over(s_.cost_sq + excess_sq, kappa_guide_sq(p_, s_), p_.slack_sq, credit_sq_);
    if (!ok) {
      if (!switched_) s_.switch_tick = s_.ticks;
      switched_ = true;
      if (s_.rejected < 0xFFFF) ++s_.rejected;
    } else if (s_.accepted < 0xFFFF) {
      ++s_.accepted;
    }
    return ok;
  }
  // Last: the control the loop applied this tick (clamped to U, as the observation reports it).
  // Advances the simulated guide's control on the same reference.
  void applied(float u) {
    last_control_ = clamp(u);
    const float g =
        clamp(sim_u1_ - p_.r0 * sim_angle_ - p_.r1 * sim_prev_angle_ + (p_.r0 + p_.r1) * ref_);
    sim_u2_ = sim_u1_;
    sim_u1_ = g;
    last_ref_ = ref_;
  }
  // The episode's last tick: its cost, from the angle the episode ended at; the next observe()
  // starts an episode.
  void close(float angle) {
    if (started_) accumulate(angle);
    started_ = false;
  }

  // The guide has the rest of the episode (latched after a rejection).
  bool switched() const { return switched_ && p_.latch; }
  const MonitorSums& sums() const { return s_; }

 private:
  float clamp(float u) const { return u < p_.u_min ? p_.u_min : (u > p_.u_max ? p_.u_max : u); }
  bool over(float cost, float guide, float slack, float credit) const {
    return cost > (1.0f + p_.alpha) * guide + slack + credit;
  }
  // The model's costs of horizon + 1 ticks from (alpha_t, alpha_{t-1}, u_{t-1}) under the
  // guide at the reference ref_, its first control `first` if `has_first`.
  void rollout(float angle, float prev_angle, float u1, float first, bool has_first, float& abs_sum,
               float& sq_sum) const {
    abs_sum = sq_sum = 0;
    for (int k = 0; k <= p_.horizon; ++k) {
      const float u = (k == 0 && has_first)
                          ? first
                          : clamp(u1 - p_.r0 * angle - p_.r1 * prev_angle + (p_.r0 + p_.r1) * ref_);
      const float next = p_.a * angle + p_.b1 * u + p_.b2 * u1 + p_.c;
      const float e = next - ref_;
      abs_sum += e < 0 ? -e : e;
      sq_sum += e * e;
      prev_angle = angle;
      angle = next;
      u1 = u;
    }
  }
  // The last tick's actual and predicted costs, and the model's step to alpha^_t from
  // alpha^_{t-1}, u^_{t-1}, u^_{t-2}.
  void accumulate(float angle) {
    const float e = angle - last_ref_, ea = e < 0 ? -e : e;
    s_.cost_abs += ea;
    s_.cost_sq += e * e;
    const float next = p_.a * sim_angle_ + p_.b1 * sim_u1_ + p_.b2 * sim_u2_ + p_.c;
    sim_prev_angle_ = sim_angle_;
    sim_angle_ = next;
    const float g = sim_angle_ - last_ref_, ga = g < 0 ? -g : g;
    s_.guide_abs += ga;
    s_.guide_sq += g * g;
    // The last tick's cost belongs to the region of the reference it tracked.
    const uint8_t r = s_.region;
    s_.cost_abs_region[r] += ea;
    s_.cost_sq_region[r] += e * e;
    s_.guide_abs_region[r] += ga;
    s_.guide_sq_region[r] += g * g;
    if (s_.ticks < 0xFFFE) ++s_.ticks;
  }
  // The simulated guide starts where the plant is.
  void start(float prev_angle, float angle, float prev_control) {
    started_ = true;
    switched_ = false;
    s_ = MonitorSums{};
    sim_angle_ = angle;
    sim_prev_angle_ = prev_angle;
    sim_u1_ = prev_control;  // u^_{t-1}: what the loop applied before the episode
    sim_u2_ = prev_control;
  }

  MonitorParams p_;
  MonitorSums s_;
  bool started_ = false, switched_ = false;
  float credit_abs_ = 0, credit_sq_ = 0;
  float ref_ = 0, angle_ = 0, prev_angle_ = 0, prev_control_ = 0;  // this tick's observation
  float last_ref_ = 0, last_angle_ = 0, last_control_ = 0;         // the last tick's
  float sim_angle_ = 0, sim_prev_angle_ = 0, sim_u1_ = 0, sim_u2_ = 0;
};

}  // namespace fw
}  // namespace valverl
