// Calibration of a simulated valve against the paper's published behaviour (sections II-B and
// III-A): the measurements, the acceptance rule (what counts as a calibrated valve), the
// search objective and its optimiser. `valverl calibrate` is a command line over this file,
// and tests/envs/test_calibration.cpp applies the same rule (judge_calibration).
//
// Targets:
//   identification: mean over seeds of (a, b1, b2) within +/-0.04 (a) and +/-0.05 (b1, b2) of
//                   the paper's ARX model, PRBS of 1022 samples centred at 16 %;
//   staircase:      the plate reaches the stop at PWM_MAX (+/-0.05), an asymmetric hysteresis
//                   (up branch above the down branch, the two ends of the loop or its width
//                   along the range differing) and a visible trial-to-trial spread.
//
// The search is Nelder-Mead on a few free plant parameters (the others stay at their
// physical values), minimising
//   J = sum_k ((mean_k - target_k) / tol_k)^2 + ((u_cross - (PWM_MAX - 0.025)) / 0.05)^2
// with u_cross the PWM where the mean up branch crosses the stop threshold (interpolated
// between levels, so J is not a step function of the parameters). The calibration seeds are
// disjoint from the evaluation seeds, so the evaluated figures are out of sample.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "core/env.h"
#include "core/identification.h"
#include "envs/procedures.h"
#include "envs/valve_params.h"

namespace valverl {

// ---- the acceptance rule ---------------------------------------------------------------------

constexpr double kCalibrationTolA = 0.04;        // |a - a_paper| of the mean over the seeds
constexpr double kCalibrationTolB = 0.05;        // |b1 - b1_paper|, |b2 - b2_paper|
constexpr double kCalibrationTolClosing = 0.05;  // |closing PWM - PWM_MAX|
// The hysteresis must be visible, not sensor noise (0.003).
constexpr double kCalibrationMinGap = 0.03;
// |gap_low - gap_high| / (gap_low + gap_high) above this is a loop whose width changes.
constexpr double kCalibrationMinGapAsymmetry = 0.15;
// "For a given PWM input, the resulting angles vary significantly between each trial"
// (section II-B): mean over the free levels of the std over the repeats, 3x the sensor noise.
constexpr double kCalibrationMinSpread = 0.01;

// ---- one evaluation --------------------------------------------------------------------------

// The crossing is aimed between the last open level and PWM_MAX, so that PWM_MAX closes and the
// level below it does not.
constexpr double kCalibrationClosingAim = 0.025;
// The evaluation staircase goes this far above PWM_MAX, to see where the plate closes.
constexpr double kCalibrationStaircaseHeadroom = 0.10;

// Which seeds an evaluation uses; the defaults are `valverl calibrate`'s and the tests'.
struct CalibrationSetup {
  IdentificationConfig identification;  // the PRBS (the paper's 1022 samples at 16 %)
  uint64_t seed_base = 1;               // identification seeds seed_base, seed_base + 1, ...
  int seeds = 5;
  uint64_t staircase_seed = 101;
  int staircase_repeats = 5;  // 0: no staircase (J is then the ARX terms alone)
  // Top PWM of the staircase; NaN: PWM_MAX + kCalibrationStaircaseHeadroom (at most 1).
  double staircase_top = std::numeric_limits<double>::quiet_NaN();
};

struct CalibrationEvaluation {
  std::vector<ArxModel> models;              // one per identification seed
  double a = 0, b1 = 0, b2 = 0;              // means over the seeds
  double a_std = 0, b1_std = 0, b2_std = 0;  // sample std over the seeds
  StaircaseResult staircase;                 // empty if the setup asked for none
  double objective = 0.0;                    // J (calibration_objective)
};

// The staircase of an evaluation (`top`: see CalibrationSetup::staircase_top).
StaircaseConfig calibration_staircase(const ValveParams& v,
                                      double top = std::numeric_limits<double>::quiet_NaN());

// The ARX over the setup's seeds and one staircase, on the simulator of `v`, and J.
CalibrationEvaluation evaluate_calibration(const ValveParams& v, const CalibrationSetup& setup);

// J of an evaluation against `paper` (the staircase term only if `with_staircase`); 1e9 if
// not finite, 100 for the staircase term if the plate never reached the stop.
double calibration_objective(const CalibrationEvaluation& e, const PaperValues& paper,
                             bool with_staircase);

// What counts as a calibrated valve: each target of the header, and why a failed one failed.
struct CalibrationVerdict {
  bool arx = false;                   // mean (a, b1, b2) within tolerance of the paper's model
  bool closing = false;               // the plate reaches the stop at PWM_MAX
  bool hysteresis = false;            // up above down by a visible gap, and asymmetric
  bool spread = false;                // a visible trial-to-trial spread
  std::vector<std::string> failures;  // one line per failed target, with the values
  bool ok() const { return arx && closing && hysteresis && spread; }
};
CalibrationVerdict judge_calibration(const CalibrationEvaluation& e, const PaperValues& paper);

// ---- the search ------------------------------------------------------------------------------

struct FreeParameter {
  double PlantParams::*field;
  double lo, hi;  // physically sensible bounds for the search
  double step;    // initial simplex step
};
// The plant parameters a search may free, by name.
const std::map<std::string, FreeParameter>& calibration_free_parameters();

// Nelder-Mead (Lagarias et al. 1998 coefficients) on a box: points are clamped into it. Stops
// after `max_evals` evaluations of f or when the simplex's values span less than `tol`;
// `progress` (may be empty) sees the evaluation count and the best value at each iteration.
std::vector<double> nelder_mead(const std::function<double(const std::vector<double>&)>& f,
                                std::vector<double> x0, const std::vector<double>& step,
                                const std::vector<double>& lo, const std::vector<double>& hi,
                                int max_evals, double tol,
                                const std::function<void(int evals, double best)>& progress,
                                int* evals_out);

struct CalibrationSearch {
  std::vector<std::string> free = {"spring_rise", "spring_cubic", "viscous", "latency_s"};
  IdentificationConfig identification;
  int seeds = 20;             // identification seeds per evaluation of J
  uint64_t seed_base = 1001;  // disjoint from the evaluation seeds
  int max_evals = 250;
  double tol = 1e-4;
  // Staircase repeats per evaluation of J: the closing PWM of 5 repeats is too noisy a target.
  int staircase_repeats = 20;
};

struct CalibrationSearchResult {
  ValveParams valve;         // with the best free parameters
  std::vector<double> best;  // in the order of CalibrationSearch::free
  double objective_before = 0.0, objective_after = 0.0;
  int evaluations = 0;
};

// Fits the free parameters of `v` to the targets; ConfigError naming the known parameters if
// one is unknown.
CalibrationSearchResult search_calibration(
    const ValveParams& v, const CalibrationSearch& search,
    const std::function<void(int evals, double best)>& progress = {});

// ---- robustness and the closed loop ----------------------------------------------------------

// How many of `groups` disjoint seed groups (identification seeds from 5000, one staircase
// each) meet each target, and the worst ARX errors.
struct CalibrationRobustness {
  int groups = 0, arx_ok = 0, closing_ok = 0, hysteresis_ok = 0, spread_ok = 0;
  double worst_a = 0.0, worst_b1 = 0.0, worst_b2 = 0.0;  // largest |mean - paper|
};
CalibrationRobustness calibration_robustness(const ValveParams& v, const CalibrationSetup& setup,
                                             int groups);

// A controller on the valve task with the 5 s schedule (references held 100 steps), by
// reference band (section V-A: "oscillations around the reference angle ... especially for
// low-angle references"). A hold's steady part is its last 3 s; it oscillates when the
// angle's peak-to-peak there exceeds 0.03 (10x the sensor noise) and the error changes sign
// at least twice.
struct TrackingBand {
  std::string name;
  double lo, hi;  // reference band
  int holds = 0;
  int oscillating = 0;  // holds whose steady part swings across the reference
  double rmse = 0.0;    // RMS tracking error over the steady parts
  double p2p = 0.0;     // mean peak-to-peak of the angle over the steady parts
};
// `trace` (may be null) gets CSV rows episode,time_s,reference,angle,control.
std::vector<TrackingBand> tracking_bands(const ValveParams& v,
                                         const std::function<double(const Observation&)>& policy,
                                         int episodes, uint64_t seed,
                                         std::ostream* trace = nullptr);

}  // namespace valverl
