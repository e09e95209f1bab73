// The generic vocabulary of observation entries (EnvSpec::observation_names), so that a guide,
// a wrapper or an export reads any single-output plant's observation by meaning:
//
//   reference          y_ref_t, the reference the next cost is measured against
//   output             y_t, the measured output (with the sensor's noise)
//   previous_output    y_{t-1}; output[t-k] for y_{t-k}, k >= 2
//   previous_control   u_{t-1}, the clamped control applied over the last period; control[t-k]
//   <name>.<j>         the same of input channel j >= 1 of a multi-input plant (channel 0 keeps
//                      the plain names): control.1 (the channel), previous_control.1,
//                      control.1[t-k]
//   <guide>.<name>     a guide's memory (core/observation_memory.h), e.g. pid.previous_derivative
//
// The valves keep the paper's names (section II-C: angle, previous_angle, angle[t-k]): the
// published runs and every config read them. EnvSpec::find() takes either spelling, so a guide
// asking for `output` reads a valve's `angle`, and one asking for `angle` an ARX env's `output`.
#pragma once

#include <string>
#include <vector>

namespace valverl::obs {

constexpr const char* kReference = "reference";
constexpr const char* kOutput = "output";
constexpr const char* kPreviousOutput = "previous_output";
constexpr const char* kPreviousControl = "previous_control";
// The input channel of a single-input plant (EnvSpec::actions; the valves call theirs "pwm").
constexpr const char* kControl = "control";

// output[t-k] and control[t-k], k >= 2 (k = 1 is previous_output, previous_control).
std::string output_lag(int k);
std::string control_lag(int k);
// Input channel j's names: the channel (control, control.j), its previous control
// (previous_control, previous_control.j) and its lags k >= 2 (control[t-k], control.j[t-k]).
std::string control_channel(int j);
std::string previous_control_of(int j);
std::string control_lag_of(int j, int k);

// The other spelling of `name` (output <-> angle, previous_output <-> previous_angle,
// output[t-k] <-> angle[t-k]); empty if it has none.
std::string alias_of(const std::string& name);

// Whether two layouts name the same entries in the same order, either spelling allowed (an ARX
// env's [reference, previous_output, output, previous_control] is the valve's layout).
bool same_entries(const std::vector<std::string>& a, const std::vector<std::string>& b);

}  // namespace valverl::obs
