// Runtime assurance for the guided agent: Simplex (Sha, IEEE Software 2001; Seto et al. 1998)
// with a conservative cost budget as its envelope (Garcelon et al., AISTATS 2020). The run
// identifies its own model of the plant, no copy of it:
//
//   episodes [0, K)        identify:  act as the guide (plus Gaussian exploration if
//                          identify_noise > 0); every transition is a row of the ARX least
//                          squares (eq. 2, with an offset)
//   episodes [K, K + M)    calibrate: act as the guide exactly; the decision module predicts
//                          the guide's cost on the ARX, and kappa is a lower quantile of
//                          actual / predicted over these episodes (per cost)
//   episodes K + M, ...    assured:   the decision module (firmware/logic/safety_monitor.h)
//                          beside the learner every tick, in training and evaluation
//
// The guard (`guard` > 0) tests at the calibration's end the premise of both assumptions, that
// one plant is behind every episode: if the run's ARX leaves, summed over the calibration
// episodes, more than `guard` times the residual of each episode's own ARX fit, the episodes
// are not one plant's (a vehicle valve's supply, unobserved by the model, changes from episode
// to episode), and the module never hands a tick to the learner: the run acts as the guide.
//
// Where the observation has the vehicle valves' "supply" entry (env.observe_supply: the
// episode's supply over the nominal, s), the model's input is the effective voltage u s: the
// motor sees duty x supply (envs/valve_plant.cpp), so eq. 2 becomes
//   alpha_{t+1} = a alpha_t + s (b1 u_t + b2 u_{t-1}) + c,
// in the identification, the guard's rows, the simulated guide (its gains over s where the guide
// is supply-compensated) and the recovery prediction alike, with s as observed at the tick and held
// over the prediction horizon (the env draws it per episode, so within an episode this is exact). A
// plant that varies only by its supply is then one plant to the guard. Host-side only: the board's
// observation has no supply (the bench's is fixed, at s = 1 the saved b1, b2 are the model), and
// `valverl export` refuses it.
//
// The guarantee (docs/safety.md, "Runtime assurance"): with the model, scaled by kappa, not
// over-predicting the guide's cost, and the real recovery after a learned tick within the
// module's predicted excess plus the slack, each episode costs at most (1 + alpha) its guide's
// plus two slacks, and the cumulative training cost after the calibration at most (1 + alpha)
// the guide's plus two slacks, for both the cost |e| and the squared error the evaluations' MSE
// sums. With the evaluation's budget (evaluation_budget) an evaluation episode may also spend
// what the evaluation's earlier episodes left unspent (never an overspend): the evaluation, n
// episodes, then costs at most (1 + alpha) its guide's plus 2 n slacks, the per-episode budget's
// bound on it, and single episodes may cost more than their own bound.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "agents/guides/pi_guide.h"
#include "core/agent.h"
#include "core/config.h"
#include "core/random.h"
#include "firmware/logic/safety_monitor.h"

namespace valverl {

struct AssuranceConfig {
  bool enabled = false;
  double alpha = 0.1;
  int64_t identify_episodes = 10;
  int64_t calibration_episodes = 20;
  double identify_noise = 0.0;
  double kappa_quantile = 0.0;
  double kappa = 0.0;
  double slack = 0.05;
  double excess_factor = 2.0;
  int64_t horizon = 20;
  bool latch = false;
  bool cumulative = true;
  bool evaluation_budget = false;
  double guard = 0.0;
  double region_step = 0.0;
  double region_reference = 0.0;
  int64_t region_min_episodes = 5;

  bool regions() const { return region_step > 0 || region_reference > 0; }

  template <class V>
  void visit(V& v) {
    v("enabled", enabled,
      "runtime assurance: an ARX identified from the run's first episodes predicts the guide's "
      "cost, and the guide acts for any tick whose learned control, with its predicted "
      "recovery, would take the episode's cost past (1 + alpha) of it plus the slack");
    v("alpha", alpha, "the budget's margin over the guide's cost (0.1: within 1.1x plus slack)",
      Range{0.0, 10.0});
    v("identify_episodes", identify_episodes,
      "first episodes acting as the guide (plus identify_noise); their transitions fit the ARX",
      Range{1, 1e6});
    v("calibration_episodes", calibration_episodes,
      "next episodes acting as the guide exactly, calibrating kappa (actual / predicted cost)",
      Range{1, 1e6});
    v("identify_noise", identify_noise, "exploration std while identifying, in half-widths of S(U)",
      Range{0.0, 1.0});
    v("kappa_quantile", kappa_quantile,
      "kappa: this quantile of the calibration episodes' actual / predicted guide cost (0: the "
      "smallest; lower is more conservative)",
      Range{0.0, 1.0});
    v("kappa", kappa,
      "a fixed kappa for both costs instead of the calibrated one (0: calibrate); above the "
      "true ratio the bound no longer holds",
      Range{0.0, 1e3});
    v("slack", slack,
      "absolute allowance per episode, as a fraction of the guide's mean calibration-episode "
      "cost",
      Range{0.0, 10.0});
    v("excess_factor", excess_factor,
      "factor on the model's predicted recovery excess of the learner's control (the ARX has "
      "no dry friction: the real recovery is slower)",
      Range{0.0, 100.0});
    v("horizon", horizon, "ticks over which the recovery excess is predicted", Range{1, 200});
    v("latch", latch,
      "a rejected control hands the rest of the episode to the guide (false: only that tick's; "
      "the learner proposes again at the next)");
    v("cumulative", cumulative,
      "also keep the training cost since the calibration within (1 + alpha) of the guide's plus "
      "one slack (Garcelon et al.'s budget), not only each episode's");
    v("evaluation_budget", evaluation_budget,
      "an evaluation's episodes share one budget: each episode may also spend what the earlier "
      "ones left unspent of theirs, so the evaluation's cost (its MSE), not each episode's, "
      "stays within (1 + alpha) the guide's plus two slacks per episode (false: each episode "
      "on its own budget)");
    v("guard", guard,
      "0: off; else at least 1: if the run's ARX leaves more than this times the residual of "
      "each calibration episode's own ARX fit (summed over them), the episodes are not one "
      "plant's, the assumptions fail, and the guide acts for every tick of the run",
      Range{0.0, 1e6});
    v("region_step", region_step,
      "0: one kappa; else kappa per operating region: a reference whose step (|reference - "
      "angle| where it starts) is at least this is a large step, a smaller one a small step "
      "(dry friction holds small steps, which the ARX moves at once)",
      Range{0.0, 1.0});
    v("region_reference", region_reference,
      "0: no split by level; else references at least this are the upper region, apart from "
      "those below (the affine ARX's reach ends before the valve's travel does)",
      Range{0.0, 1.0});
    v("region_min_episodes", region_min_episodes,
      "a region calibrated on fewer calibration episodes than this takes the one kappa of all "
      "of them (the smallest ratio over the calibration episodes)",
      Range{1, 1e6});
  }
};

// The guide's PI and U as the decision module simulates them (the guide must be a `pi`).
struct AssuredGuide {
  PiGains gains;
  ControlRange range;
  PiLayout layout;
  int supply = -1;  // the observation's "supply" entry: the model's input is u s; -1: none
  // The guide divides its increment by the observed supply (guide.supply_compensation): the
  // simulated PI's gains are r0 / s, r1 / s.
  bool supply_compensated = false;
};

// The least-squares ARX alpha_{t+1} = a alpha_t + b1 u_t + b2 u_{t-1} + c from transitions.
class ArxAccumulator {
 public:
  void add(double next_angle, double angle, double u, double previous_u);
  int64_t rows() const { return n_; }
  // a, b1, b2, c; false if the normal equations are singular.
  bool solve(double out[4]) const;
  // The rows' squared residual under theta, given the sum of their squared targets.
  double residual(const double theta[4], double target_sq_sum) const;
  void save(std::ostream& o) const;
  void load(std::istream& i);

 private:
  double xtx_[4][4] = {};
  double xty_[4] = {};
  int64_t n_ = 0;
};

class RuntimeAssurance {
 public:
  RuntimeAssurance(const AssuranceConfig& c, const AssuredGuide& g, double half_width,
                   uint64_t seed);

  // The training control for x: the guide plus noise (identifying), the guide (calibrating,
  // or after a switch), or the learner's while the module allows it.
  double act_training(const Observation& x, const std::function<double()>& learner,
                      const std::function<double()>& guide);
  // The evaluation control: the guide until calibrated, then the module beside the learner.
  double act_greedy(const Observation& x, const std::function<double()>& learner,
                    const std::function<double()>& guide);
  // Every training transition (the ARX rows, the episode's end).
  void observe(const Transition& t);

  bool assured() const { return assured_; }
  const fw::MonitorParams& params() const { return params_; }
  // A loaded policy acts with its saved parameters.
  void set_params(const fw::MonitorParams& p);
  // Both from the policy's companion file (write_policy_file): the parameters, and whether its
  // model takes the observed supply (a file without the key: the plain model).
  void load_policy_file(const std::string& path);
  // The model takes the observed supply (AssuredGuide::supply, or the loaded policy's file).
  bool supply_model() const { return supply_model_; }
  // Training episodes assured so far and those of them with a switch (for tests and docs).
  int64_t assured_episodes() const { return assured_episodes_; }
  int64_t switched_episodes() const { return switched_episodes_; }
  const fw::MonitorSums& last_training_sums() const { return last_sums_; }
  // The guard's statistic (the calibration episodes' residual under the run's ARX over that
  // of their own fits; NaN before the calibration's end) and its decision.
  double guard_statistic() const { return guard_statistic_; }
  bool guarded() const { return guarded_; }

  void save(std::ostream& o) const;
  void load(std::istream& i, const std::string& path);

  // The policy's companion file (POLICY.assurance, YAML): the module's parameters.
  // A guarded run's module: it never accepts a learned control (kappa 0 and a negative slack:
  // the budget is below any cost), on the host and on the board alike.
  static fw::MonitorParams guarded_params(fw::MonitorParams p);
  // The module's parameters; with the guard on, its statistic and decision beside them.
  static void write_params(const std::string& path, const fw::MonitorParams& p,
                           const double* guard_statistic = nullptr, bool guarded = false,
                           double threshold = 0, bool supply = false);
  void write_policy_file(const std::string& path) const;
  static fw::MonitorParams read_params(const std::string& path);
  static bool read_supply_model(const std::string& path);

 private:
  // The observed supply over the nominal (1 without the supply model), and the monitor set to
  // the model at that supply: b1 s, b2 s. The monitor restarts its episode when reconfigured,
  // which is where the supply changes (an episode's start).
  double supply_of(const Observation& x) const {
    return supply_model_ ? x[static_cast<size_t>(g_.supply)] : 1.0;
  }
  void follow_supply(fw::SafetyMonitor& m, float& at, const Observation& x);
  // The evaluation's budget (evaluation_budget): at an evaluation episode's first tick, the
  // balance its earlier episodes left.
  void carry_evaluation_balance(const Observation& x);
  double step_monitor(fw::SafetyMonitor& m, const Observation& x,
                      const std::function<double()>& learner, const std::function<double()>& guide);
  void end_identification();
  void end_calibration();
  void add_guard_row(const Transition& t);

  AssuranceConfig c_;
  AssuredGuide g_;
  double h_;
  Rng rng_;
  int64_t episode_ = 0;  // training episodes completed
  ArxAccumulator arx_;
  double model_[4] = {};
  std::vector<double> ratio_abs_, ratio_sq_, cost_abs_, cost_sq_;  // calibration episodes
  // Per operating region: the ratios of the calibration episodes that spent ticks in it.
  std::vector<double> region_abs_[fw::kMonitorRegions], region_sq_[fw::kMonitorRegions];
  bool assured_ = false;
  fw::MonitorParams params_;
  fw::SafetyMonitor train_, greedy_;
  fw::MonitorSums last_sums_;
  double total_cost_abs_ = 0, total_cost_sq_ = 0;      // since the calibration
  double total_budget_abs_ = 0, total_budget_sq_ = 0;  // (1 + alpha) kappa G, summed
  int64_t assured_episodes_ = 0, switched_episodes_ = 0;
  // The guard: this calibration episode's own ARX rows and the sum of their squared targets,
  // and per calibration episode the squared residuals under the run's ARX and under its own fit.
  ArxAccumulator episode_arx_;
  double episode_yy_ = 0;
  std::vector<double> rss_model_, rss_own_;
  double guard_statistic_ = NAN;
  bool guarded_ = false;
  bool supply_model_ = false;
  float train_supply_ = NAN, greedy_supply_ = NAN;  // the supply each monitor is set to
  // The evaluation's budget: an evaluation is a run of greedy calls with no training call
  // between them (the trainer's periodic evaluations, or one `valverl eval`).
  bool evaluation_open_ = false, evaluation_episode_ = false;
  double evaluation_balance_abs_ = 0, evaluation_balance_sq_ = 0;
};

}  // namespace valverl
