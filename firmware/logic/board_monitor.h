// The runtime-assurance decision module on the board: safety_monitor.h's Simplex check in the
// policy's integer arithmetic, so that it fits beside the inference in the tick's cycle budget.
// Same equations, same decisions up to rounding (the host's float module defines the shipped
// runs; tests/export and tests/fil measure how often the two disagree), per episode only: no
// cumulative credit on the board.
//
// Units: angles in Q14 (16384 = the normalised angle 1; the board's 1/65535 units >> 2, with
// rounding), controls in the board's 1/10000. All state s16, products 16 x 16 -> 32 (MULS on
// the AVR), every shift a constant 14 or 8. One model step (eq. 2 with the offset c, eq. 1):
//   u  = clamp_U(u_{t-1} + round((G0 (r - x_t) + G1 (r - x_{t-1})) 2^-14))
//   x' = round((A x_t + B1 u + B2 u_{t-1} + C) 2^-14)
//   e  = x' - r: |e| (Q14) and e^2 (Q20: e^2 >> 8) add to the costs
// with A = a 2^14, B = b 2^14 16384 / 10000, C = c 2^28, G = r 2^14 10000 / 16384 (the
// exporter's quantisation of POLICY.assurance, export/policy_export.cpp).
//
// The nominal rollout (the simulated guide from its own state) is kept as a window of its
// horizon + 1 terms: while the reference stays the same, the simulated guide one tick later is
// that rollout's first step, so the next window is this one without its first term plus one
// step from its end (integer sums: exactly the full rollout's). A reference change, an episode
// start or a skipped tick recomputes it whole. The proposed control's rollout is computed every
// tick that asks.
#pragma once

#include <stdint.h>

#include "policy.h"

namespace valverl {
namespace fw {

constexpr uint8_t kBoardMaxHorizon = policy::kMonitorMaxHorizon;  // the window (RAM)
// The range every model state must stay in (Q14: -0.5 to 1.75): e = x - r and |e| fit s16, and
// the ARX's accumulator stays below 2^29.
constexpr int16_t kAngleLo = -8192, kAngleHi = 28672;

// The module's parameters in the board's integers: the model file's module block.
struct BoardMonitorParams {
  int16_t a = 0, b1 = 0, b2 = 0;  // ARX, Q14 per Q14 angle / per 1/10000 PWM
  int32_t c = 0;                  // ARX offset, Q28
  int16_t g0 = 0, g1 = 0;         // the guide's PI (eq. 1): 1/10000 PWM per Q14 angle, Q14
  uint16_t u_min = 0, u_max = 0;  // U, 1/10000
  uint16_t k_abs = 0, k_sq = 0;   // (1 + alpha) kappa per cost, Q14
  int32_t s_abs = 0, s_sq = 0;    // slack per cost: Q14 angle, Q20 angle^2 (< 0 with
                                  // kappa 0: a guarded run's module, which accepts nothing)
  uint16_t excess = 0;            // excess_factor, Q8
  uint8_t horizon = 20;           // ticks of the predicted recovery (<= kBoardMaxHorizon)
  uint8_t latch = 0;              // 1: a rejection hands over for the episode's rest
  // Kappa per operating region (safety_monitor.h): the step and level edges (Q14; 0: that
  // bit 0) and (1 + alpha) kappa_r per cost (Q14). regions 0: one kappa, k_abs and k_sq.
  uint8_t regions = 0;
  int16_t region_step = 0, region_reference = 0;
  uint16_t k_abs_r[4] = {}, k_sq_r[4] = {};
};

// 16 x 16 -> 32 signed. avr-gcc 5.4 calls its 32 x 32 routine for this; MULS/MULSU do it in
// ~20 cycles (Atmel AVR201's muls16x16_32).
inline int32_t mul_s16(int16_t a, int16_t b) {
#ifdef __AVR__
  int32_t r;
  const uint8_t zero = 0;  // r1 holds the products' high bytes: a zero of its own
  asm("muls %B1, %B2\n\t"
      "movw %C0, r0\n\t"
      "mul %A1, %A2\n\t"
      "movw %A0, r0\n\t"
      "mulsu %B1, %A2\n\t"
      "sbc %D0, %3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %3\n\t"
      "mulsu %B2, %A1\n\t"
      "sbc %D0, %3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %3\n\t"
      "clr __zero_reg__\n\t"
      : "=&r"(r)
      : "a"(a), "a"(b), "r"(zero)
      : "r0");
  return r;
#else
  return static_cast<int32_t>(a) * b;
#endif
}

// acc + a b, 16 x 16 signed, into a 32-bit accumulator (modulo 2^32).
inline int32_t mac_s16(int32_t acc, int16_t a, int16_t b) {
#ifdef __AVR__
  const uint8_t zero = 0;  // r1 holds the products' high bytes: a zero of its own
  asm("muls %B1, %B2\n\t"  // bits 16-31, signed
      "add %C0, r0\n\t"
      "adc %D0, r1\n\t"
      "mul %A1, %A2\n\t"  // bits 0-15
      "add %A0, r0\n\t"
      "adc %B0, r1\n\t"
      "adc %C0, %3\n\t"
      "adc %D0, %3\n\t"
      "mulsu %B1, %A2\n\t"  // bits 8-23, signed: the sign (carry) off the top, then add
      "sbc %D0, %3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %3\n\t"
      "mulsu %B2, %A1\n\t"
      "sbc %D0, %3\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "adc %D0, %3\n\t"
      "clr __zero_reg__\n\t"
      : "+r"(acc)
      : "a"(a), "a"(b), "r"(zero)
      : "r0");
  return acc;
#else
  return acc + static_cast<int32_t>(a) * b;
#endif
}

// round(v 2^-14) for |v| < 2^29: the accumulator's bytes 1-3 shifted left twice (no 32-bit
// shift by 14, which avr-gcc makes a loop).
inline int16_t q14(int32_t v) {
#ifdef __AVR__
  int16_t r;
  asm("subi %B1, 0xE0\n\t"  // + 8192: 0x20 into byte 1, with its carry
      "sbci %C1, 0xFF\n\t"
      "sbci %D1, 0xFF\n\t"
      "lsl %B1\n\t"
      "rol %C1\n\t"
      "rol %D1\n\t"
      "lsl %B1\n\t"
      "rol %C1\n\t"
      "rol %D1\n\t"
      "movw %A0, %C1\n\t"
      : "=r"(r), "+d"(v));
  return r;
#else
  return static_cast<int16_t>((v + 8192) >> 14);
#endif
}

// The PI's control step round(v 2^-14), saturated to [-16384, 16383] (so that u_{t-1} plus it
// fits s16 before the clamp to U).
inline int16_t pi_step(int32_t v) {
  const int16_t hi = static_cast<int16_t>(v >> 16);
  if (hi >= 4096) return 16383;
  if (hi < -4096) return -16384;
  return q14(v);
}

// The board's 1/65535 angle in Q14.
inline int16_t angle_q14(uint16_t a) {
  return static_cast<int16_t>((static_cast<uint32_t>(a) + 2) >> 2);
}

inline uint32_t add_sat(uint32_t s, uint32_t v) {
  const uint32_t t = s + v;
  return t < s ? 0xFFFFFFFFu : t;
}

// (v k) >> 14 for u32 v, u16 k, saturated; two 16 x 16 multiplies (a 64-bit product is a
// library call on the AVR).
inline uint32_t scale_q14(uint32_t v, uint16_t k) {
  const uint32_t hi = policy::mul_u16(static_cast<uint16_t>(v >> 16), k);
  const uint32_t lo = policy::mul_u16(static_cast<uint16_t>(v), k);
  if (hi >= (1ul << 30)) return 0xFFFFFFFFu;
  // lo >> 14 from its high word and the top two bits of its low one (a 32-bit shift by 14 is
  // a loop of 14 turns on the AVR).
  const uint32_t lo14 = (static_cast<uint32_t>(static_cast<uint16_t>(lo >> 16)) << 2) |
                        (static_cast<uint16_t>(lo) >> 14);
  return add_sat(hi << 2, lo14);
}
// round(v k 2^-8), saturated.
inline uint32_t scale_q8(uint32_t v, uint16_t k) {
  const uint32_t hi = policy::mul_u16(static_cast<uint16_t>(v >> 16), k);
  const uint32_t lo = policy::mul_u16(static_cast<uint16_t>(v), k);
  if (hi >= (1ul << 24)) return 0xFFFFFFFFu;
  return add_sat(hi << 8, (lo + 128) >> 8);
}

// What the module did at the last tick it was asked (for the board's sample frame).
enum BoardDecision : uint8_t {
  kDecisionNone = 0,      // no module, or not asked
  kDecisionAccepted = 1,  // the learned control acted
  kDecisionRejected = 2,  // the guide acted this tick
  kDecisionSwitched = 3,  // the guide acts for the episode's rest (latched)
};

// The module's block of a parsed model (policy::Model::monitor != 0), in the model's range U.
template <class Mem>
BoardMonitorParams read_monitor(const Mem& m, const policy::Model& md) {
  const uint16_t o = md.monitor;
  auto s16 = [&](uint16_t at) {
    return static_cast<int16_t>(policy::get_u16(m, static_cast<uint16_t>(o + at)));
  };
  auto u32 = [&](uint16_t at) { return policy::get_u32(m, static_cast<uint16_t>(o + at)); };
  BoardMonitorParams p;
  p.a = s16(0);
  p.b1 = s16(2);
  p.b2 = s16(4);
  p.c = static_cast<int32_t>(u32(6));
  p.g0 = s16(10);
  p.g1 = s16(12);
  p.k_abs = static_cast<uint16_t>(s16(14));
  p.k_sq = static_cast<uint16_t>(s16(16));
  p.s_abs = static_cast<int32_t>(u32(18));
  p.s_sq = static_cast<int32_t>(u32(22));
  p.excess = static_cast<uint16_t>(s16(26));
  p.horizon = m.u8(static_cast<uint16_t>(o + 28));
  p.latch = m.u8(static_cast<uint16_t>(o + 29));
  p.u_min = md.pwm_min;
  p.u_max = md.pwm_max;
  if (md.regions) {
    const uint16_t r = md.regions;
    auto r16 = [&](uint16_t at) { return policy::get_u16(m, static_cast<uint16_t>(r + at)); };
    p.regions = 1;
    p.region_step = static_cast<int16_t>(r16(0));
    p.region_reference = static_cast<int16_t>(r16(2));
    for (uint8_t k = 0; k < 4; ++k) {
      p.k_abs_r[k] = r16(static_cast<uint16_t>(4 + 2 * k));
      p.k_sq_r[k] = r16(static_cast<uint16_t>(12 + 2 * k));
    }
  }
  return p;
}

#ifdef __AVR__
#define VALVERL_MONITOR_NOINLINE __attribute__((noinline))
#else
#define VALVERL_MONITOR_NOINLINE
#endif

class BoardMonitor {
 public:
  void configure(const BoardMonitorParams& p) {
    p_ = p;
    if (p_.horizon > kBoardMaxHorizon) p_.horizon = kBoardMaxHorizon;
    ng0_ = static_cast<int16_t>(-p_.g0);
    ng1_ = static_cast<int16_t>(-p_.g1);
    started_ = false;
  }
  const BoardMonitorParams& params() const { return p_; }
  void begin() { started_ = false; }

  // Every tick, first: the observation in the board's units (policy::Input's fields).
  VALVERL_MONITOR_NOINLINE void observe(uint16_t ref, uint16_t prev_angle, uint16_t angle,
                                        uint16_t prev_control) {
    const int16_t r = angle_q14(ref), xp = angle_q14(prev_angle), x = angle_q14(angle);
    const int16_t u1 = static_cast<int16_t>(prev_control);
    const bool fresh = !started_ || xp != last_x_ || u1 != last_u_;
    if (fresh) {
      start(xp, x, u1);
    } else {
      accumulate(x);
    }
    if (p_.regions && (fresh || r != ref_)) region_ = region_of(r, x);  // a step starts
    if (r != ref_) {
      ref_ = r;
      kr_ = mul_s16(static_cast<int16_t>(p_.g0 + p_.g1), r);
      window_ok_ = false;
    }
    x_ = x;
    xp_ = xp;
    u1_ = u1;
    last_x_ = x;
  }

  // Then, unless switched(): may the learned controller apply `proposed` (1/10000) this tick?
  VALVERL_MONITOR_NOINLINE bool accept(uint16_t proposed) {
    if (switched_ && p_.latch) {
      decision_ = kDecisionSwitched;
      return false;
    }
    uint32_t budget_abs, budget_sq;
    // The excess is never negative: a cost already past its budget rejects without the
    // rollouts (the same decision).
    const uint32_t kg_abs =
        p_.regions ? scale_regions(guide_abs_r_, p_.k_abs_r) : scale_q14(guide_abs_, p_.k_abs);
    const uint32_t kg_sq =
        p_.regions ? scale_regions(guide_sq_r_, p_.k_sq_r) : scale_q14(guide_sq_, p_.k_sq);
    bool ok = budget(kg_abs, p_.s_abs, budget_abs) && budget(kg_sq, p_.s_sq, budget_sq) &&
              cost_abs_ <= budget_abs && cost_sq_ <= budget_sq;
    if (ok) {
      nominal();
      uint32_t real_abs, real_sq;
      rollout(x_, xp_, u1_, clamp(static_cast<int16_t>(proposed)), true, real_abs, real_sq);
      const uint32_t ex_abs = real_abs > nom_abs_ ? excess(real_abs - nom_abs_) : 0;
      const uint32_t ex_sq = real_sq > nom_sq_ ? excess(real_sq - nom_sq_) : 0;
      ok = add_sat(cost_abs_, ex_abs) <= budget_abs && add_sat(cost_sq_, ex_sq) <= budget_sq;
    }
    if (!ok) switched_ = true;
    decision_ = ok ? kDecisionAccepted : (p_.latch ? kDecisionSwitched : kDecisionRejected);
    return ok;
  }

  // Last: the control the loop applied (1/10000). Advances the simulated guide's control.
  void applied(uint16_t u) {
    last_u_ = clamp(static_cast<int16_t>(u));
    const int16_t g = pi(sim_x_, sim_xp_, sim_u1_);
    sim_u2_ = sim_u1_;
    sim_u1_ = g;
    last_ref_ = ref_;
  }

  bool switched() const { return switched_ && p_.latch; }
  uint8_t decision() const { return decision_; }
  // The episode's sums (tests): actual and simulated guide, |e| in Q14 and e^2 in Q20.
  uint32_t cost_abs() const { return cost_abs_; }
  uint32_t cost_sq() const { return cost_sq_; }
  uint32_t guide_abs() const { return guide_abs_; }
  uint32_t guide_sq() const { return guide_sq_; }

 private:
  int16_t clamp(int16_t u) const {
    const int16_t lo = static_cast<int16_t>(p_.u_min), hi = static_cast<int16_t>(p_.u_max);
    return u < lo ? lo : (u > hi ? hi : u);
  }
  int16_t pi(int16_t x, int16_t xp, int16_t u1) const {
    return clamp(static_cast<int16_t>(u1 + pi_step(mac_s16(mac_s16(kr_, ng0_, x), ng1_, xp))));
  }
  // The predicted angle. The exporter has checked that the model keeps every state in
  // [kAngleLo, kAngleHi] (check_monitor_range): no saturation is needed.
  int16_t arx(int16_t x, int16_t u, int16_t u1) const {
    return q14(mac_s16(mac_s16(mac_s16(p_.c, p_.a, x), p_.b1, u), p_.b2, u1));
  }
  // |e| (Q14) and e^2 (Q20) of a predicted angle against the tick's reference.
  static void term(int16_t next, int16_t ref, uint16_t& ab, uint32_t& sq) {
    int16_t e = static_cast<int16_t>(next - ref);
    if (e < 0) e = static_cast<int16_t>(-e);
    ab = static_cast<uint16_t>(e);
    sq = (policy::mul_u16(ab, ab) + 128) >> 8;
  }
  uint32_t excess(uint32_t d) const { return scale_q8(d, p_.excess); }
  // The region of a reference r that starts a step at the angle x (safety_monitor.h).
  uint8_t region_of(int16_t r, int16_t x) const {
    const int16_t d = static_cast<int16_t>(r > x ? r - x : x - r);
    return static_cast<uint8_t>((p_.region_step > 0 && d >= p_.region_step ? 2 : 0) |
                                (p_.region_reference > 0 && r >= p_.region_reference ? 1 : 0));
  }
  // sum_r kappa_r G_r, saturated.
  static uint32_t scale_regions(const uint32_t* g, const uint16_t* k) {
    uint32_t s = 0;
    for (uint8_t r = 0; r < 4; ++r)
      if (g[r]) s = add_sat(s, scale_q14(g[r], k[r]));
    return s;
  }
  // (1 + alpha) kappa G + slack, false if it is below 0 (no cost is within it).
  static bool budget(uint32_t scaled, int32_t slack, uint32_t& out) {
    if (slack >= 0) {
      out = add_sat(scaled, static_cast<uint32_t>(slack));
      return true;
    }
    const uint32_t m = static_cast<uint32_t>(-(slack + 1)) + 1u;
    out = scaled - m;
    return scaled >= m;
  }
  // The model's costs of horizon + 1 ticks from (x, xp, u1) under the guide at the tick's
  // reference, its first control `first` if `has_first`.
  VALVERL_MONITOR_NOINLINE void rollout(int16_t x, int16_t xp, int16_t u1, int16_t first,
                                        bool has_first, uint32_t& ab, uint32_t& sq) const {
    uint32_t sa = 0, ss = 0;  // at most 33 terms of 2^15 and 2^22: no overflow
    int16_t u = has_first ? first : pi(x, xp, u1);
    for (uint8_t k = 0;;) {
      const int16_t n = arx(x, u, u1);
      uint16_t ta;
      uint32_t ts;
      term(n, ref_, ta, ts);
      sa += ta;
      ss += ts;
      if (++k > p_.horizon) break;
      xp = x;
      x = n;
      u1 = u;
      u = pi(x, xp, u1);
    }
    ab = sa;
    sq = ss;
  }
  // The nominal rollout's costs for this tick, from the last tick's window when it can.
  void nominal() {
    const uint8_t n = static_cast<uint8_t>(p_.horizon + 1);
    if (window_ok_ && age_ == 0) return;
    if (window_ok_ && age_ == 1) {  // slide: drop the first term, one step from the end
      nom_abs_ -= win_abs_[head_];
      nom_sq_ -= win_sq_[head_];
      const int16_t u = pi(end_x_, end_xp_, end_u1_);
      const int16_t nx = arx(end_x_, u, end_u1_);
      term(nx, ref_, win_abs_[head_], win_sq_[head_]);
      nom_abs_ += win_abs_[head_];
      nom_sq_ += win_sq_[head_];
      head_ = static_cast<uint8_t>(head_ + 1 == n ? 0 : head_ + 1);
      end_xp_ = end_x_;
      end_x_ = nx;
      end_u1_ = u;
      age_ = 0;
      return;
    }
    int16_t x = sim_x_, xp = sim_xp_, u1 = sim_u1_;
    nom_abs_ = nom_sq_ = 0;
    for (uint8_t k = 0; k < n; ++k) {
      const int16_t u = pi(x, xp, u1);
      const int16_t nx = arx(x, u, u1);
      term(nx, ref_, win_abs_[k], win_sq_[k]);
      nom_abs_ += win_abs_[k];
      nom_sq_ += win_sq_[k];
      xp = x;
      x = nx;
      u1 = u;
    }
    end_x_ = x;
    end_xp_ = xp;
    end_u1_ = u1;
    head_ = 0;
    age_ = 0;
    window_ok_ = true;
  }
  // The last tick's actual and predicted costs, and the model's step of the simulated guide.
  void accumulate(int16_t x) {
    uint16_t ta;
    uint32_t ts;
    term(x, last_ref_, ta, ts);
    cost_abs_ = add_sat(cost_abs_, ta);
    cost_sq_ = add_sat(cost_sq_, ts);
    const int16_t n = arx(sim_x_, sim_u1_, sim_u2_);
    sim_xp_ = sim_x_;
    sim_x_ = n;
    term(n, last_ref_, ta, ts);
    guide_abs_ = add_sat(guide_abs_, ta);
    guide_sq_ = add_sat(guide_sq_, ts);
    if (p_.regions) {  // the last tick's cost, in the region of the reference it tracked
      guide_abs_r_[region_] = add_sat(guide_abs_r_[region_], ta);
      guide_sq_r_[region_] = add_sat(guide_sq_r_[region_], ts);
    }
    if (age_ < 2) ++age_;
  }
  void start(int16_t xp, int16_t x, int16_t u1) {
    started_ = true;
    switched_ = false;
    cost_abs_ = cost_sq_ = guide_abs_ = guide_sq_ = 0;
    for (uint8_t r = 0; r < 4; ++r) guide_abs_r_[r] = guide_sq_r_[r] = 0;
    sim_x_ = x;
    sim_xp_ = xp;
    sim_u1_ = u1;
    sim_u2_ = u1;
    window_ok_ = false;
    decision_ = kDecisionNone;
  }

  BoardMonitorParams p_;
  bool started_ = false, switched_ = false, window_ok_ = false;
  uint8_t decision_ = kDecisionNone;
  uint8_t age_ = 0, head_ = 0;
  int16_t ref_ = -1, x_ = 0, xp_ = 0, u1_ = 0;  // this tick's observation (Q14, 1/10000)
  int32_t kr_ = 0;                              // (G0 + G1) r
  int16_t ng0_ = 0, ng1_ = 0;                   // -G0, -G1
  int16_t last_ref_ = 0, last_x_ = 0, last_u_ = 0;
  int16_t sim_x_ = 0, sim_xp_ = 0, sim_u1_ = 0, sim_u2_ = 0;
  uint32_t cost_abs_ = 0, cost_sq_ = 0, guide_abs_ = 0, guide_sq_ = 0;
  uint32_t nom_abs_ = 0, nom_sq_ = 0;
  uint8_t region_ = 0;  // the operating region of the reference tracked now
  uint32_t guide_abs_r_[4] = {}, guide_sq_r_[4] = {};
  int16_t end_x_ = 0, end_xp_ = 0, end_u1_ = 0;
  uint16_t win_abs_[kBoardMaxHorizon + 1] = {};
  uint32_t win_sq_[kBoardMaxHorizon + 1] = {};
};

}  // namespace fw
}  // namespace valverl
