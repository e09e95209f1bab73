// A discrete PID with a filtered derivative, in velocity form, a guide with memory:
//
//   D_t = a D_{t-1} - c (y_t - y_{t-1}),   a = T_f / (T_f + T),  c = k_d / (T_f + T)
//   u_t = clamp_U(u_{t-1} - k_p (y_t - y_{t-1}) + k_i T (y_ref_t - y_t) + D_t - D_{t-1})
//
// D is k_d s / (T_f s + 1) acting on -y (derivative on the measurement, so that a reference
// step gives no derivative kick), discretised by backward Euler at the env's period T. The
// proportional and integral parts are the PI's velocity form (eq. 1 with r0 = k_p + k_i T,
// r1 = -k_p): with k_d = 0 this is the PI, and u_{t-1} being the clamped control the loop
// applied is the anti-windup. `gains: preset` takes k_p and k_i from the env's published PI.
//
// The filter's state D_{t-1} is the guide's memory (core/observation_memory.h): the entry
// `pid.previous_derivative` appended to the observation, reset to 0 each episode, so the
// guide stays a pure function of the observation it is given and PAG's guide action at a
// stored next observation is exact.
#pragma once

#include <string>

#include "agents/guides/guide.h"

namespace valverl {

struct PidGuideConfig {
  std::string type = "pid";
  std::string gains = "preset";      // preset: k_p, k_i from the env's pi.r0, pi.r1; manual: below
  double kp = 0.0;                   // proportional gain (manual) [control / output]
  double ki = 0.0;                   // integral gain (manual) [control / (output s)]
  double kd = 0.0;                   // derivative gain [control s / output]
  double derivative_filter_s = 0.1;  // T_f, the derivative's filter time constant [s]

  template <class V>
  void visit(V& v) {
    v("type", type, "guide type (registered name)");
    v("gains", gains, "where k_p and k_i come from", OneOf{"preset", "manual"});
    v("kp", kp, "proportional gain (manual)", Range{-1e3, 1e3});
    v("ki", ki, "integral gain [1/s] (manual)", Range{-1e4, 1e4});
    v("kd", kd, "derivative gain [s]", Range{-1e3, 1e3});
    v("derivative_filter_s", derivative_filter_s,
      "time constant T_f of the derivative's first-order filter [s] (0: none)", Range{0.0, 1e3});
  }
};

// The derivative filter's one step, shared by the guide and its memory.
struct PidFilter {
  double a = 0.0, c = 0.0;
  double next(double previous_derivative, double y, double previous_y) const {
    return a * previous_derivative - c * (y - previous_y);
  }
};

// Where the PID reads its inputs: the generic entries of the spec (core/env.h) and its memory.
struct PidLayout {
  int reference = -1, output = -1, previous_output = -1, previous_control = -1;
  int previous_derivative = -1;  // -1 when built for the env's own spec (the memory's view)
  static PidLayout from(const EnvSpec& spec, const std::string& who, bool with_memory);
};

constexpr const char* kPidMemoryEntry = "pid.previous_derivative";

class PidGuide : public Guide {
 public:
  PidGuide(double kp, double ki_t, const PidFilter& filter, const ControlRange& range,
           const PidLayout& at)
      : kp_(kp), ki_t_(ki_t), filter_(filter), range_(range), at_(at) {}
  double control(const Observation& x) const override {
    const double d_prev = x[at_.previous_derivative];
    const double d = filter_.next(d_prev, x[at_.output], x[at_.previous_output]);
    return range_.clamp(x[at_.previous_control] - kp_ * (x[at_.output] - x[at_.previous_output]) +
                        ki_t_ * (x[at_.reference] - x[at_.output]) + d - d_prev);
  }
  std::string describe() const override;

 private:
  double kp_, ki_t_;  // k_p and k_i T
  PidFilter filter_;
  ControlRange range_;
  PidLayout at_;
};

}  // namespace valverl
