// Fitting a simulated valve to its own recorded logs: the recorded PWM of each log is replayed
// through the physical plant (valve_plant.h) and the plant's parameters are moved until the
// simulated angle matches the recorded one. `valverl fit` is a command line over this file.
//
// Logs are run logs (core/run_log.h): one episode per trial, /steps/applied_control (else
// /steps/control) the PWM held over the period that ended with /steps/angle, at the valve's
// control period (kFitPeriod, the bench's 50 ms: section II-A). Every episode is replayed from rest
// after kFitWarmupSamples at PWM 0, so an episode must begin with the plate at rest (the paper's
// experiments all do: section II-B's staircase and section III-A's PRBS start from PWM 0).
//
// The plant's randomness is handled in two stages:
//   1. the mean behaviour: the replay has no within-trial friction walk and no sensor noise, so
//      the cost is a deterministic function of the parameters. What differs between trials
//      (each episode's friction level and winding start temperature) is fitted per episode as a
//      nuisance, within 3 sigma of the base's spread, so that the trial-to-trial spread does
//      not bias the valve's parameters. All minimise the squared angle error, each log weighted
//      equally, by NLopt's Sbplx (Rowan 1990) from several starts inside bounds (the
//      documented ranges, narrowed around the base);
//   2. the noise levels from the residuals: the sensor noise from the sample-to-sample changes
//      of the residual while the PWM is held (their std, after a 5-MAD cut of the plate's own
//      motion, less the quantisation's variance); the trial
//      spread of friction from the fitted per-episode levels (their std, 3 episodes or more);
//      the within-trial walk so that replays with it scatter about the mean replay as the logs
//      do.
// Uncertainty: the Gauss-Newton covariance of the weighted least-squares problem at the
// optimum, with the residual variance and the residuals' autocorrelation (effective sample
// size: the friction walk makes neighbouring errors alike), at least the half-range of the
// parameter over the optima of other starts that fit as well (a valley the local curvature
// does not see: a trade-off between parameters). A parameter whose standard
// deviation exceeds kFitIdentifiableRelStd of its value, or which does not move the replay at
// all, is unidentifiable from these logs: it is left at the base's value and the others are
// refitted. Optionally a parametric bootstrap: logs simulated from the fitted valve on each
// log's PWM, refitted as the logs were (one start, from the base), whose spread and bias about
// the fitted values say what the method's error is where the local curvature cannot (kinks,
// valleys, the bias of fitting a noisy plant's mean behaviour).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "core/identification.h"
#include "core/run_log.h"
#include "envs/valve_backend.h"
#include "envs/valve_params.h"
#include "envs/valve_plant.h"

namespace valverl {

constexpr double kFitPeriod = kValvePeriodS;  // the logs' sample period: the control period
constexpr int kFitWarmupSamples = 40;         // PWM 0 before each replayed episode (2 s: at rest)
// A log episode must start within this of the rest angle (1).
constexpr double kFitRestTolerance = 0.05;
// A sample within this of a stop (0 or 1) is "at a stop".
constexpr double kFitStopBand = 0.02;
constexpr double kFitIdentifiableRelStd = 0.25;

// ---- logs ------------------------------------------------------------------------------------

struct LogEpisode {
  int index = 0;              // episode number in the file
  std::vector<double> pwm;    // held over the period that ended with angle[t]
  std::vector<double> angle;  // sensor reading
};

struct ValveLog {
  std::string path;
  std::string experiment;  // prbs, staircase, steps (or the writing command's name)
  int prbs_start = 0;      // first PRBS sample of each episode (prbs logs), for the ARX
  std::vector<LogEpisode> episodes;
  std::vector<std::string> warnings;  // what this log cannot determine
  size_t samples() const;
};

// Reads and checks a run log; ConfigError naming the file (and episode, sample) on a log that
// cannot be replayed: unreadable or truncated file, no PWM or angle, another sample period,
// non-finite values, an episode not starting at rest. Episodes with the plate on a stop
// throughout are dropped with a warning (they determine no dynamics).
ValveLog read_valve_log(const std::string& path);

// The attributes a log of an experiment carries (read back by read_valve_log).
void mark_valve_log(RunLog& log, const std::string& experiment, int prbs_start);

// One episode into `log` as steps: pwm held over the period ending at each sample.
struct LoggedSample {
  double pwm = 0.0, angle = 0.0;
  double plate_angle = std::numeric_limits<double>::quiet_NaN();
};
void write_log_episode(RunLog& log, int episode, const std::vector<LoggedSample>& samples,
                       double period_s, const Row& summary);

// A backend that passes everything to another and keeps every sample it returns: what the
// experiments applied and saw, including their rest and settling parts.
class RecordingValve : public ValveBackend {
 public:
  explicit RecordingValve(ValveBackend& inner) : inner_(inner) {}
  void begin_episode(Rng& rng) override { inner_.begin_episode(rng); }
  ValveSample apply(double pwm, Rng& rng) override {
    const ValveSample s = inner_.apply(pwm, rng);
    samples_.push_back({s.applied_pwm, s.angle, s.plate_angle});
    return s;
  }
  void rest() override { inner_.rest(); }
  void restart() override { inner_.restart(); }
  double period_s() const override { return inner_.period_s(); }
  std::string describe() const override { return inner_.describe(); }
  // The samples since the last take().
  std::vector<LoggedSample> take() { return std::move(samples_); }

 private:
  ValveBackend& inner_;
  std::vector<LoggedSample> samples_;
};

// ---- replay ----------------------------------------------------------------------------------

// What differs between the trials of one valve: the episode's log friction level (z_trial)
// and its winding start temperature (NaN: the middle of the spread).
struct EpisodeStart {
  double friction_log = 0.0;
  double winding_rise = std::numeric_limits<double>::quiet_NaN();
};
// The plant's mean behaviour on an episode's PWM (stage 1 above): true normalised angles,
// with the trial's friction level and temperature `start`, no walk, no sensor noise.
std::vector<double> replay_mean(const PlantParams& p, const LogEpisode& ep,
                                const EpisodeStart& start = {});
// The same trial with the within-trial friction walk and the sensor, from `seed`.
std::vector<double> replay_walk(const PlantParams& p, const LogEpisode& ep,
                                const EpisodeStart& start, uint64_t seed);
// One realisation with all of the plant's randomness and its sensor, from `seed`.
std::vector<double> replay_noisy(const PlantParams& p, const LogEpisode& ep, uint64_t seed);

double rmse(const std::vector<double>& a, const std::vector<double>& b);

// ---- the fit ---------------------------------------------------------------------------------

// The plant parameters the fit may free and the default set.
std::vector<std::string> fit_parameter_names();
std::vector<std::string> default_fit_free();
// The value of a fittable plant key (ConfigError naming the known keys otherwise).
double plant_value(const PlantParams& p, const std::string& key);

struct FitOptions {
  std::vector<std::string> free = default_fit_free();
  int starts = 4;        // the base, then random points in the box
  int max_evals = 2000;  // per start
  // NLopt's LN_SBPLX (Rowan 1990: Nelder-Mead on subspaces, robust to the kinks stiction
  // puts in the cost), or bobyqa (LN_BOBYQA, Powell 2009: quadratic models, fewer
  // evaluations on smooth costs).
  std::string algorithm = "sbplx";
  uint64_t seed = 1;        // of the random starts
  int noise_seeds = 6;      // realisations per log for the noise levels and the error floor
  double box_factor = 3.0;  // bounds: base / f .. base * f within the documented range
  // Parametric bootstrap: refits on this many sets of logs simulated from the fitted valve
  // (each log's PWM replayed with all of its randomness), 0: none.
  int bootstrap = 0;
};

struct FitParameter {
  std::string name;
  double base = 0.0, value = 0.0;
  double std = std::numeric_limits<double>::quiet_NaN();  // 1-sigma, NaN if not identifiable
  double lo = 0.0, hi = 0.0;                              // the search box
  bool identifiable = true;
  std::string note;  // why not, or that it hit a bound
  // Parametric bootstrap (FitOptions::bootstrap, identifiable parameters): the spread of the
  // refits and their mean minus `value` (the method's bias at the fitted valve); NaN if none.
  double boot_std = std::numeric_limits<double>::quiet_NaN();
  double boot_bias = std::numeric_limits<double>::quiet_NaN();
  // sqrt(boot_std^2 + boot_bias^2): the refits' RMS error about the valve that made their logs.
  double boot_rmse() const { return std::sqrt(boot_std * boot_std + boot_bias * boot_bias); }
};

struct LogFit {
  std::string path, experiment;
  size_t samples = 0;
  double rmse_mean = 0.0;         // log against the fitted mean replay
  double rmse_realisation = 0.0;  // log against noisy replays of the fitted valve (mean)
  double floor = 0.0;  // noisy replays of the fitted valve against each other (mean RMSE)
  // PRBS logs: eq. (2) identified on the log and on noisy replays of the fitted valve (means
  // over episodes and replays).
  bool has_arx = false;
  ArxModel arx_log, arx_fit;
};

struct FitResult {
  ValveParams valve;  // the base with the fitted values
  std::vector<FitParameter> parameters;
  double cost_base = 0.0, cost = 0.0;  // weighted MSE of the mean replay, base and fitted
  int evaluations = 0;
  double sensor_noise = 0.0;         // estimated
  double friction_scale = 1.0;       // fitted / base friction walk
  std::vector<EpisodeStart> starts;  // per fitted episode, in log order
  double residual_std = 0.0;         // of the mean replay at the optimum
  double ess_factor = 1.0;           // the residuals' autocorrelation inflation of the variance
  std::vector<LogFit> logs;          // the fitted logs
  std::vector<std::string> warnings;
};

// Fits `base`'s free plant parameters to `logs`; ConfigError on an unknown parameter or
// logs that determine nothing.
FitResult fit_valve(const std::vector<ValveLog>& logs, const ValveParams& base,
                    const FitOptions& options);

// A log's metrics against a valve (validation: logs the fit did not see).
LogFit evaluate_log(const ValveLog& log, const PlantParams& p, int noise_seeds);

// The fitted valve file: the base's header, name, range, published values and PI, and
// every plant key, with `header` (comment lines) on top.
std::string fitted_valve_yaml(const ValveParams& v, const std::string& header);

}  // namespace valverl
