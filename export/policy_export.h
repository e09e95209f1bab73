// `valverl export RUN_DIR --target avr`: a trained TD3 or PI-RL actor as the fixed-point model
// the board runs (format and inference: firmware/logic/policy.h).
//
// All reading of a run directory for the board is in read_trained_actor() (policy_export.cpp),
// through the agents' own interfaces: the experiment's env spec (observation names, U), the
// guide built from it (pirl: the PI's gains), TD3's actor network from the registry with
// policy.pt loaded into it, and the agent itself (load_agent) as the host's float policy, which
// the weights read must reproduce.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/evaluation.h"
#include "envs/valve_env.h"
#include "firmware/logic/board_monitor.h"
#include "firmware/logic/policy.h"
#include "firmware/logic/safety_monitor.h"

namespace valverl {

// A trained actor in floating point, with what maps its output to a control.
struct TrainedActor {
  std::string run_dir;
  std::string agent_type;  // td3 | pirl
  std::string env_name;    // the run's env (its spec's name)
  policy::Kind kind = policy::kSpan;
  ControlRange range;                       // the valve's U
  double r0 = 0.0, r1 = 0.0;                // the guide's gains (pirl)
  double eta = 0.0;                         // S(U) = eta |U| (pirl)
  std::vector<int> sizes;                   // 4, hidden..., 1
  std::vector<std::vector<double>> weight;  // per layer, [out][in] row-major
  std::vector<std::vector<double>> bias;
  uint16_t source_crc = 0;  // CRC-16 of policy.pt: the model id on the board
  // A run with agent.assurance: the decision module's parameters (POLICY.assurance), which the
  // model file carries (format version 2) and the board runs beside the actor.
  bool assured = false;
  fw::MonitorParams monitor;

  PolicyFn host;  // the trained actor's act(x, explore = false) (without the module); empty:
                  // float_control

  // The host's float policy: the control for x, as the agent's act(x, explore = false).
  double control(const Observation& x) const;
  // The same from the weights read here, in double precision (what the quantiser works on).
  double float_control(const Observation& x) const;
  double action(const Observation& x) const;  // a = tanh(z)
  std::string describe() const;
};

// Reads a finished run directory. Throws ConfigError naming the file and what is wrong.
TrainedActor read_trained_actor(const std::string& run_dir);

struct ExportReport {
  std::vector<uint8_t> model;  // the bytes of firmware/logic/policy.h's format
  int parameters = 0;
  double max_control_error = 0.0;  // max |u_board - u_float| over the calibration set [PWM]
  int calibration_points = 0;
  uint16_t crc = 0;
};

// Quantises the actor. The activation scales come from the observation box (angles and
// reference in [0, 1], u_{t-1} in U), sampled with a fixed seed, plus its corners.
ExportReport export_avr(const TrainedActor& actor);

// The module's parameters in the board's integers (board_monitor.h's units). Throws ConfigError
// naming `what` (the POLICY.assurance file) and the key whose value the board cannot hold.
fw::BoardMonitorParams quantise_monitor(const fw::MonitorParams& p, const std::string& what);

// The board's integer inference on the host (the same code the firmware runs).
policy::Input to_board_input(const Observation& x);
double board_control(const std::vector<uint8_t>& model, const Observation& x);

// `bytes` as Intel HEX records from flash address `base` (16 bytes a record, then the end
// record): what avrdude writes to the board.
std::string intel_hex(const std::vector<uint8_t>& bytes, uint32_t base);

void write_file(const std::string& path, const std::vector<uint8_t>& bytes);
std::vector<uint8_t> read_file(const std::string& path);

}  // namespace valverl
