// Setting up a board for a valve (`valverl board setup`): store the valve's control range
// in the firmware's EEPROM, then calibrate the angle sensor by holding the plate at its two
// stops: PWM 0 (the spring holds it at rest, normalised angle 1) and the top of the control
// range (the motor holds it at the driven stop, angle 0; the paper's staircase test closes
// the plate at pwm_max < control_max).
#pragma once

#include <string>

#include "envs/valve_params.h"
#include "firmware/protocol/protocol.h"
#include "hardware/serial_valve.h"

namespace valverl {

struct CalibrationReport {
  proto::CalibrationPayload calibration;
  double rest_std = 0.0;  // std of the raw reading at each stop (sensor noise)
  double stop_std = 0.0;
};

// Writes the valve's control range; returns the firmware's answer. Throws BackendError.
proto::InfoPayload write_range(SerialLink& link, const ValveParams& valve);
// Holds PWM 0 then control_max for `hold_s` each (in ticks of the period the board reports)
// and averages the raw readings of the second half of each hold. Leaves the PWM at 0. Throws
// BackendError.
CalibrationReport measure_calibration(SerialLink& link, const ValveParams& valve,
                                      double hold_s = 1.5);
proto::InfoPayload write_calibration(SerialLink& link, const proto::CalibrationPayload& c);
// Stores the fallback PI of on-board mode (all zero: none). Throws BackendError.
proto::InfoPayload write_pi(SerialLink& link, const proto::PiPayload& g);

// Holds `pwm` (1/10000) for one tick: sends it and waits for the sample that acknowledges it.
// Throws BackendError on timeout or link loss.
proto::SamplePayload hold_one_tick(SerialLink& link, uint16_t pwm);

}  // namespace valverl
