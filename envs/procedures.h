// The paper's two open-loop experiments on any valve backend (simulated or the bench):
// the staircase test of section II-B and the PRBS identification of section III-A.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "core/config.h"
#include "core/identification.h"
#include "core/random.h"
#include "envs/valve_backend.h"

namespace valverl {

// ---- staircase (section II-B) --------------------------------------------------------------

struct StaircaseConfig {
  double pwm_max = 0.65;   // top of the staircase (the paper uses the valve's PWM_MAX)
  double pwm_step = 0.05;  // 5 % steps
  int hold_samples = 40;   // samples per level (2 s at the bench's 50 ms)
  int repeats = 5;         // the paper repeats the test 5 times
  int rest_samples = 40;   // PWM 0 before each repeat, so each starts at rest
  // A level's mean angle is taken over the last `steady_fraction` of its hold (after the
  // transient).
  double steady_fraction = 0.5;
  // "At the stop": a level's mean angle below this (normalised units; sensor noise is 0.003).
  double stop_threshold = 0.02;
  bool new_episode_per_repeat = true;  // each repeat is a trial: friction and winding redrawn

  template <class V>
  void visit(V& v) {
    v("pwm_max", pwm_max, "top PWM of the staircase", Range{0.0, 1.0});
    v("pwm_step", pwm_step, "PWM increment between levels", Range{0.001, 1.0});
    v("hold_samples", hold_samples, "samples (control periods) each level is held",
      Range{2, 100000});
    v("repeats", repeats, "number of up-and-down repeats", Range{1, 1000});
    v("rest_samples", rest_samples, "samples at PWM 0 before each repeat", Range{0, 100000});
    v("steady_fraction", steady_fraction, "share of each hold averaged for the level's angle",
      Range{0.01, 1.0});
    v("stop_threshold", stop_threshold, "mean angle below which the plate is at the stop",
      Range{0.0, 0.5});
    v("new_episode_per_repeat", new_episode_per_repeat,
      "start a new backend episode (friction draw) for each repeat");
  }
};

struct StaircaseRecord {
  double time_s = 0.0;  // since the first level of the first repeat
  double pwm = 0.0;     // commanded during the period that ended with this sample
  double angle = 0.0;   // sensor reading
  double plate_angle = std::numeric_limits<double>::quiet_NaN();  // true angle (simulator)
  int repeat = 0;
  int level = 0;   // index into StaircaseResult::levels
  int branch = 0;  // 0 up, 1 down
};

struct StaircaseResult {
  std::vector<StaircaseRecord> records;
  std::vector<double> levels;  // PWM of each level, 0 .. pwm_max
  // Mean steady angle per repeat and level: [repeat][level]. The top level belongs to both
  // branches (the down branch starts from it).
  std::vector<std::vector<double>> up_by_repeat, down_by_repeat;
  std::vector<double> up, down;          // means over the repeats
  std::vector<double> up_std, down_std;  // std over the repeats (trial-to-trial spread)
  double max_gap = 0.0;                  // largest up - down over the levels
  double max_gap_pwm = 0.0;              // where it is
  // Lowest PWM whose mean up-branch angle is below stop_threshold (NaN: never reached).
  double closing_pwm = std::numeric_limits<double>::quiet_NaN();
  // Highest PWM on the down branch still at the stop (the plate lingers there on the way
  // down when it is at or above closing_pwm; NaN: the down branch never is at the stop).
  double release_pwm = std::numeric_limits<double>::quiet_NaN();
  // The rest end of the loop: the highest up-branch level still at rest and the highest
  // down-branch level back at rest (NaN when never at rest).
  double rest_last_up_pwm = std::numeric_limits<double>::quiet_NaN();
  double rest_first_down_pwm = std::numeric_limits<double>::quiet_NaN();
  // How much longer (in PWM) the plate stays pinned on its way out of each end:
  // stop_lag = closing_pwm - release_pwm, rest_lag = rest_last_up_pwm - rest_first_down_pwm.
  // Unequal lags are an asymmetric loop (stiction and Coulomb friction differ at the ends).
  double stop_lag = std::numeric_limits<double>::quiet_NaN();
  double rest_lag = std::numeric_limits<double>::quiet_NaN();
  // Where the up branch crosses stop_threshold, linearly interpolated between levels: a
  // continuous stand-in for closing_pwm used by the calibration.
  double closing_crossing = std::numeric_limits<double>::quiet_NaN();
  // Mean gap over the levels strictly between rest and the stop in the lower and upper half
  // of that span, and (low - high) / (low + high): the loop's asymmetry along the range.
  double gap_low = 0.0, gap_high = 0.0, gap_asymmetry = 0.0;
  // Trial-to-trial spread over the levels strictly between rest and the stop: the mean and
  // the largest std over the repeats, and the largest max - min over the repeats.
  double spread_mean_std = 0.0, spread_max_std = 0.0, spread_max_range = 0.0;
};

// PWM 0 .. pwm_max and back by pwm_step, each level held, `repeats` times.
StaircaseResult run_staircase(ValveBackend& valve, Rng& rng, const StaircaseConfig& c);

// ---- identification (section III-A) --------------------------------------------------------

struct IdentificationConfig {
  double centre = 0.16;     // PRBS centre (the paper: 16 %)
  double amplitude = 0.05;  // PRBS swing, centre +/- amplitude (see docs/valve-model.md)
  int length = 1022;        // PRBS samples (the paper: 1022)
  int bits = 10;            // LFSR length (period 1023)
  int samples_per_bit = 1;  // samples each PRBS bit is held
  int lfsr_seed = 1;        // LFSR start register
  int rest_samples = 20;    // PWM 0 first, so every run starts from the same state
  int settle_samples = 40;  // then the centre PWM, to reach the operating point

  template <class V>
  void visit(V& v) {
    v("centre", centre, "PRBS centre PWM", Range{0.0, 1.0});
    v("amplitude", amplitude, "PRBS amplitude (PWM)", Range{0.0, 0.5});
    v("length", length, "PRBS samples", Range{10, 1000000});
    v("bits", bits, "LFSR register length", Range{2, 17});
    v("samples_per_bit", samples_per_bit, "samples each bit is held", Range{1, 1000});
    v("lfsr_seed", lfsr_seed, "LFSR start register (non-zero)", Range{1, 131071});
    v("rest_samples", rest_samples, "samples at PWM 0 before settling", Range{0, 100000});
    v("settle_samples", settle_samples, "samples at the centre PWM before the PRBS",
      Range{0, 100000});
  }
  PrbsConfig prbs_config() const;
};

struct IdentificationRecord {
  double time_s = 0.0;  // since the PRBS started (the first record is the last settle sample)
  double pwm = 0.0;     // applied from this sample on (NaN-free: the last one repeats)
  double angle = 0.0;   // sensor reading
};

struct IdentificationResult {
  ArxModel model;
  std::vector<IdentificationRecord> records;
};

// Settles at the PRBS centre, applies the PRBS and fits eq. (2) by least squares.
IdentificationResult run_identification(ValveBackend& valve, Rng& rng,
                                        const IdentificationConfig& c);

}  // namespace valverl
