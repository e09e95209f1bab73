// The policy on the board (firmware/logic/policy.h): uploading a model over the link, one
// inference on a given observation, and episodes run by the board's own policy while the
// host only sends references and logs samples.
//
// An on-board episode, as evaluate() runs one on the host (core/evaluation.h):
//   settle    host mode: the episode's settle PWM for settle_steps ticks (the last sample,
//             tick T0, is alpha_0)
//   start     [Start(r_0, u_{-1}, timeout), Reference(r_1 from tick T0 + 1)] in one write: the
//             board computes u_0 from alpha_0 at once, as the host would have
//   steps     each sample T0 + k + 1 brings alpha_{k+1} and u_k (last_control); the host
//             answers it with Reference(r_{k+2} from tick T0 + k + 2): the board switches
//             references at the tick the host's task would, and the reference stays fresh
//   stop      back to host mode, PWM 0
// A late host only delays a reference change by a tick; a lost host leaves the board
// controlling with the last reference until reference_timeout_ms, then at rest.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/evaluation.h"
#include "core/run_log.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "firmware/logic/policy.h"
#include "hardware/serial_valve.h"

namespace valverl {

struct UploadReport {
  int chunks = 0;
  double seconds = 0.0;
  proto::InfoPayload info;  // the firmware's answer to the commit
};

// Writes `model` into the board's flash (host mode; the valve at rest). Throws BackendError
// if the board refuses it or cannot store it; the answer's model status must be ok.
UploadReport upload_model(SerialLink& link, const std::vector<uint8_t>& model);

// One inference of the board's controller on `x` (host mode). Throws BackendError.
proto::PolicyOutPayload eval_on_board(SerialLink& link, const policy::Input& x);

// "model ok (pirl 4x64x64x1, CRC 0x1234, id 0xabcd)", "model missing: fallback PI", ...
std::string describe_model(const proto::InfoPayload& info);

struct OnboardEpisode {
  std::vector<StepRecord> steps;  // as evaluate() logs them (plate angle NaN)
  uint64_t missed = 0;            // samples the host did not receive
  uint8_t onboard_flags = 0;      // OR of the samples' OnboardFlag bits (fallback, stale)
  uint64_t pi_ticks = 0;          // ticks the model's decision module gave to its PI
  uint64_t infer_cycles_max = 0;  // not measured here (the emulator does): 0
};

class OnboardBench {
 public:
  // Connects; the board's range must be the valve's. Throws BackendError.
  OnboardBench(const HardwareConfig& config, const ValveParams& valve);
  ~OnboardBench();

  // One episode on the board's policy. kError: error() says why (PWM 0 commanded).
  ReturnType run_episode(double settle_pwm, int settle_steps, const std::vector<double>& references,
                         OnboardEpisode& out);
  const std::string& error() const { return error_; }
  const proto::InfoPayload& info() const { return info_; }
  SerialLink& link() { return *link_; }

 private:
  ReturnType fail(const std::string& why);

  HardwareConfig config_;
  ValveParams valve_;
  std::unique_ptr<SerialLink> link_;
  proto::InfoPayload info_;
  std::string error_;
};

// The episodes evaluate(env, ...) would run for this env config and seed (the same settle
// PWMs and references, taken from the task itself on a dry backend), run on the board.
EvalResult evaluate_onboard(OnboardBench& bench, const EnvConfig& env, const ValveParams& valve,
                            int episodes, uint64_t seed, RunLog* log = nullptr,
                            uint8_t* onboard_flags = nullptr, uint64_t* pi_ticks = nullptr);

}  // namespace valverl
