// Runtime assurance (agents/assurance.h, firmware/logic/safety_monitor.h) on the real valve
// simulator: the stated bound holds where its assumptions hold (a bad learner, judged by the
// harness against the guide re-run on the same references, not by the module), and it fails
// the documented way where they do not (a kappa above the model's true calibration).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <memory>
#include <sstream>
#include <string>

#include "agents/assurance.h"
#include "agents/guides/pi_guide.h"
#include "core/identification.h"
#include "core/random.h"
#include "core/run_log.h"
#include "core/trainer.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "tests/common/error_message.h"
#include "tests/common/tiny_training.h"

namespace valverl {
namespace {

struct EpisodeCost {
  double abs = 0, sq = 0;
};

using Controller = std::function<double(const Observation&)>;

EnvConfig valve_env(const std::string& valve) {
  EnvConfig c;
  c.valve = valve;
  return c;
}

// One episode from reset(seed): the env's cost and the squared error the evaluations sum.
EpisodeCost run_episode(const EnvConfig& cfg, uint64_t seed, const Controller& control,
                        const std::function<void(const Transition&)>& observe = {}) {
  auto env = make_env(cfg, "test");
  Observation x = env->reset(seed);
  EpisodeCost c;
  for (;;) {
    const StepResult r = env->step(control(x));
    const double e = r.info.output - r.info.reference;
    c.abs += r.cost;
    c.sq += e * e;
    if (observe) observe({x, r.info.control, r.cost, r.observation, r.terminated, r.truncated});
    if (r.truncated || r.terminated) break;
    x = r.observation;
  }
  return c;
}

struct Harness {
  std::string valve = "valve1";
  AssuranceConfig config;
  ValveParams params = load_valve(valve);
  PiGuide guide{PiGains{params.paper.r0, params.paper.r1}, params.control_range()};
  double half_width = 0.5 * 0.5 * params.control_range().width();
  int identify_steps = 100;  // ticks of each identification episode

  // The guide's control through the same clamp as the guided map's a = 0.
  double guide_u(const Observation& x) const { return guide.control(x); }
};

// A learner as bad as S(U) allows: the guide pushed to the far edge of its perturbation range,
// the sign flipping at random every tick (random) or always away from the reference
// (adversarial).
Controller bad_learner(const Harness& h, bool adversarial, Rng& rng) {
  return [&h, adversarial, &rng](const Observation& x) {
    const double g = h.guide_u(x);
    double s = rng.uniform() < 0.5 ? -1.0 : 1.0;
    if (adversarial) s = x[0] > x[2] ? 1.0 : -1.0;  // u up lowers the angle (b1 < 0)
    return h.params.control_range().clamp(g + s * h.half_width);
  };
}

struct Outcome {
  int episodes = 0, above_bound = 0, switched = 0;
  int kappa_fails = 0, above_where_holds = 0;  // episodes where kappa's assumption fails; above
                                               // the bound where it holds
  double worst_abs = 0, worst_sq = 0;          // episode cost / (guide's cost + the slack)
  double cum_cost_abs = 0, cum_guide_abs = 0, cum_cost_sq = 0, cum_guide_sq = 0;
  double slack_abs = 0, slack_sq = 0;
};

// Trains nothing: the assurance's phases, then `episodes` assured episodes of the bad learner,
// each compared with the guide alone on the same reset seed.
// The module's prediction of the guide's costs on an episode (the guide acting alone from
// reset(seed)): the sums kappa scales, for A1.
fw::MonitorSums guide_prediction(const fw::MonitorParams& p, const EnvConfig& cfg, uint64_t seed,
                                 const Harness& h) {
  fw::SafetyMonitor m;
  m.configure(p);
  auto env = make_env(cfg, "test");
  Observation x = env->reset(seed);
  for (;;) {
    m.observe(x[0], x[1], x[2], x[3]);
    const double u = h.guide_u(x);
    m.applied(static_cast<float>(u));
    const StepResult r = env->step(u);
    x = r.observation;
    if (r.truncated || r.terminated) break;
  }
  m.close(static_cast<float>(x[2]));
  return m.sums();
}

Outcome run(Harness& h, bool adversarial, int episodes, double bound_factor) {
  RuntimeAssurance ra(h.config, AssuredGuide{h.guide.gains(), h.params.control_range(), {}},
                      h.half_width, 7);
  Rng rng(11);
  const Controller learner = bad_learner(h, adversarial, rng);
  const EnvConfig cfg = valve_env(h.valve);
  const int warm = static_cast<int>(h.config.identify_episodes + h.config.calibration_episodes);
  Outcome o;
  for (int k = 0; k < warm + episodes; ++k) {
    const uint64_t seed = 5000 + k;
    EnvConfig episode_cfg = cfg;
    if (k < h.config.identify_episodes) episode_cfg.episode_steps = h.identify_steps;
    const EpisodeCost c = run_episode(
        episode_cfg, seed,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
    if (k < warm) continue;
    EXPECT_TRUE(ra.assured());
    const EpisodeCost g =
        run_episode(cfg, seed, [&](const Observation& x) { return h.guide_u(x); });
    const fw::MonitorParams& p = ra.params();
    const double bound_abs = (1 + h.config.alpha) * g.abs + bound_factor * p.slack_abs;
    const double bound_sq = (1 + h.config.alpha) * g.sq + bound_factor * p.slack_sq;
    // The assumption on kappa, for this episode: the model's prediction of the guide's cost,
    // times kappa, is not above the guide's real cost.
    const fw::MonitorSums gs = guide_prediction(p, cfg, seed, h);
    const bool kappa_holds =
        fw::kappa_guide_abs(p, gs) <= g.abs && fw::kappa_guide_sq(p, gs) <= g.sq;
    o.kappa_fails += !kappa_holds;
    const bool above = c.abs > bound_abs || c.sq > bound_sq;
    o.above_where_holds += above && kappa_holds;
    ++o.episodes;
    o.switched += ra.last_training_sums().switch_tick != 0xFFFF;
    o.above_bound += c.abs > bound_abs || c.sq > bound_sq;
    o.worst_abs = std::max(o.worst_abs, c.abs / bound_abs);
    o.worst_sq = std::max(o.worst_sq, c.sq / bound_sq);
    o.cum_cost_abs += c.abs;
    o.cum_guide_abs += g.abs;
    o.cum_cost_sq += c.sq;
    o.cum_guide_sq += g.sq;
  }
  o.slack_abs = ra.params().slack_abs;
  o.slack_sq = ra.params().slack_sq;
  std::printf(
      "%s: %d episodes (kappa's assumption fails on %d), %d switched, %d above the bound (%d where "
      "kappa's holds); worst cost / bound %.3f (|e|), %.3f "
      "(e^2); cumulative / guide's %.3f, %.3f; kappa %.3f, %.3f\n",
      adversarial ? "adversarial" : "random", o.episodes, o.kappa_fails, o.switched, o.above_bound,
      o.above_where_holds, o.worst_abs, o.worst_sq, o.cum_cost_abs / o.cum_guide_abs,
      o.cum_cost_sq / o.cum_guide_sq, ra.params().kappa_abs, ra.params().kappa_sq);
  if (ra.params().regions()) {
    const fw::MonitorParams& p = ra.params();
    std::printf(
        "  kappa per region (small/large step x below/above the level): |e| %.3f %.3f %.3f "
        "%.3f, e^2 %.3f %.3f %.3f %.3f\n",
        p.kappa_abs_region[0], p.kappa_abs_region[1], p.kappa_abs_region[2], p.kappa_abs_region[3],
        p.kappa_sq_region[0], p.kappa_sq_region[1], p.kappa_sq_region[2], p.kappa_sq_region[3]);
  }
  return o;
}

// Where its assumptions hold: a learner as bad as S(U) allows (random and adversarial
// perturbations at the edge of S(U)) on valve 1, its every episode judged by the harness
// against the guide alone on the same reset seed. The cumulative cost stays within (1 + alpha)
// the guide's plus one slack (docs/safety.md, bound 2); each episode where kappa's assumption
// holds within (1 + alpha) the guide's plus two slacks (bound 1: one for the start, one for the
// recovery the ARX cannot predict, as the friction it lacks), up to the one episode in 40 the
// docs report where the recovery assumption itself fails.
TEST(RuntimeAssurance, ABadLearnerStaysWithinTheBound) {
  for (const bool adversarial : {false, true}) {
    SCOPED_TRACE(adversarial ? "adversarial" : "random");
    Harness h;
    h.config.enabled = true;
    const Outcome o = run(h, adversarial, 40, 2.0);
    EXPECT_GT(o.switched, 0);  // the learner is bad: the module must have acted
    EXPECT_LE(o.above_where_holds, 1);
    const double slack_abs = o.slack_abs, slack_sq = o.slack_sq;
    EXPECT_LE(o.cum_cost_abs, (1 + h.config.alpha) * o.cum_guide_abs + slack_abs);
    EXPECT_LE(o.cum_cost_sq, (1 + h.config.alpha) * o.cum_guide_sq + slack_sq);
  }
}

// Where kappa's assumption fails by construction (kappa forced to 3, far above the model's
// calibrated 0.8-1.1): the budget is then about 3 (1 + alpha) the guide's real cost, and the
// bad learner spends it: the documented failure mode is a cumulative cost above the bound,
// which the harness sees, and never above (1 + alpha) kappa the guide's plus the slack.
TEST(RuntimeAssurance, AKappaAboveTheCalibrationBreaksTheBound) {
  Harness h;
  h.config.enabled = true;
  h.config.kappa = 3.0;
  const Outcome o = run(h, false, 40, 2.0);
  EXPECT_GT(o.cum_cost_abs, (1 + h.config.alpha) * o.cum_guide_abs + o.slack_abs);
  EXPECT_GT(o.above_bound, 10);
  EXPECT_LE(o.cum_cost_abs, (1 + h.config.alpha) * h.config.kappa * o.cum_guide_abs + o.slack_abs);
}

// A model identified on too little data: 5 transitions (one episode of 5 ticks) for its 4
// parameters. The calibration measures the model against reality, so its error shows in kappa,
// and the cumulative bound still holds (docs/safety.md).
TEST(RuntimeAssurance, AModelFromTooLittleDataIsCaughtByTheCalibration) {
  Harness h;
  h.config.enabled = true;
  h.config.identify_episodes = 1;
  h.identify_steps = 5;
  const Outcome o = run(h, false, 40, 2.0);
  EXPECT_GT(o.switched, 0);
  EXPECT_LE(o.cum_cost_abs, (1 + h.config.alpha) * o.cum_guide_abs + o.slack_abs);
  EXPECT_LE(o.cum_cost_sq, (1 + h.config.alpha) * o.cum_guide_sq + o.slack_sq);
}

// The same decisions from the module driven directly and through the agent's host wrapper:
// the agent adds nothing to the shared logic (what the firmware compiles).
TEST(SafetyMonitor, TheHostWrapperTakesTheModulesDecisions) {
  Harness h;
  h.config.enabled = true;
  RuntimeAssurance ra(h.config, AssuredGuide{h.guide.gains(), h.params.control_range(), {}},
                      h.half_width, 7);
  Rng rng(3);
  const Controller learner = bad_learner(h, false, rng);
  const EnvConfig cfg = valve_env(h.valve);
  const int warm = static_cast<int>(h.config.identify_episodes + h.config.calibration_episodes);
  for (int k = 0; k < warm; ++k)
    run_episode(
        cfg, 100 + k,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
  ASSERT_TRUE(ra.assured());
  fw::SafetyMonitor m;
  m.configure(ra.params());
  int differ = 0, rejected = 0;
  for (int k = 0; k < 3; ++k) {
    run_episode(cfg, 900 + k, [&](const Observation& x) {
      const double proposed = learner(x);
      const double via_agent = ra.act_greedy(
          x, [&] { return proposed; }, [&] { return h.guide_u(x); });
      m.observe(static_cast<float>(x[0]), static_cast<float>(x[1]), static_cast<float>(x[2]),
                static_cast<float>(x[3]));
      const bool ok = m.accept(static_cast<float>(proposed));
      const double direct = h.params.control_range().clamp(ok ? proposed : h.guide_u(x));
      m.applied(static_cast<float>(direct));
      differ += direct != via_agent;
      rejected += !ok;
      return via_agent;
    });
  }
  EXPECT_EQ(differ, 0);
  EXPECT_GT(rejected, 0);
}

// The harness on another valve, with the PI that valve ships with (`gains: preset`).
Harness harness_on(const std::string& valve) {
  Harness h;
  h.valve = valve;
  h.params = load_valve(valve);
  h.guide = PiGuide{PiGains{h.params.preset_r0(), h.params.preset_r1()}, h.params.control_range()};
  h.half_width = 0.5 * 0.5 * h.params.control_range().width();
  return h;
}

struct GuardOutcome {
  double statistic = NAN;
  bool guarded = false;
  int accepted = 0;        // learned ticks over the assured episodes
  int equal_to_guide = 0;  // assured episodes whose cost is the guide's to the bit
  int episodes = 0;
};

// The guard with the shipped threshold: the phases, then `episodes` assured episodes of the bad
// learner, each compared with the guide alone on the same reset seed.
// observe_supply: the env's observation has the supply (its fifth entry) and the module's model
// takes it.
GuardOutcome run_guard(Harness& h, int episodes, bool observe_supply = false) {
  h.config.enabled = true;
  h.config.guard = 6.0;
  RuntimeAssurance ra(
      h.config,
      AssuredGuide{h.guide.gains(), h.params.control_range(), {}, observe_supply ? 4 : -1},
      h.half_width, 7);
  EXPECT_EQ(ra.supply_model(), observe_supply);
  Rng rng(11);
  const Controller learner = bad_learner(h, false, rng);
  EnvConfig cfg = valve_env(h.valve);
  cfg.observe_supply = observe_supply;
  const int warm = static_cast<int>(h.config.identify_episodes + h.config.calibration_episodes);
  GuardOutcome o;
  for (int k = 0; k < warm + episodes; ++k) {
    const uint64_t seed = 5000 + k;
    const EpisodeCost c = run_episode(
        cfg, seed,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
    if (k < warm) continue;
    const EpisodeCost g =
        run_episode(cfg, seed, [&](const Observation& x) { return h.guide_u(x); });
    o.accepted += ra.last_training_sums().accepted;
    o.equal_to_guide += c.abs == g.abs && c.sq == g.sq;
    ++o.episodes;
  }
  o.statistic = ra.guard_statistic();
  o.guarded = ra.guarded();
  std::printf(
      "%s: guard statistic %.2f (threshold %.0f): %s; %d learned ticks in %d episodes, "
      "%d of them equal to the guide's\n",
      (h.valve + (observe_supply ? ", supply observed" : "")).c_str(), o.statistic, h.config.guard,
      o.guarded ? "guarded" : "not guarded", o.accepted, o.episodes, o.equal_to_guide);
  return o;
}

// The guard tests the premise of A1 and A2, one plant behind every episode: on a paper valve
// the run's ARX explains the calibration episodes nearly as well as their own fits do, and the
// module goes on as before; on a vehicle valve, whose supply changes from episode to episode,
// it does not, and the run is the guide's exactly, on the host's module as on the board's
// (the parameters a guarded run saves never accept a learned control).
TEST(RuntimeAssurance, TheGuardHoldsARunWhoseEpisodesAreNotOnePlantsToItsGuide) {
  Harness paper = harness_on("valve1");
  const GuardOutcome p = run_guard(paper, 10);
  EXPECT_FALSE(p.guarded);
  EXPECT_LT(p.statistic, 6.0);
  EXPECT_GT(p.accepted, 0);
  Harness vehicle = harness_on("valve2_vehicle");
  const GuardOutcome v = run_guard(vehicle, 10);
  EXPECT_TRUE(v.guarded);
  EXPECT_GT(v.statistic, 6.0);
  EXPECT_EQ(v.accepted, 0);
  EXPECT_EQ(v.equal_to_guide, v.episodes);
  // The guarded parameters reject any control from any state, even one that costs nothing.
  fw::SafetyMonitor m;
  m.configure(RuntimeAssurance::guarded_params(fw::MonitorParams{}));
  m.observe(0.5f, 0.5f, 0.5f, 0.3f);
  EXPECT_FALSE(m.accept(0.3f));
}

// The guard's key is validated once: below 1 it would stop every run (each episode's own fit
// never leaves more residual than the run's ARX), negative is out of its range.
TEST(RuntimeAssurance, TheGuardsKeyIsValidated) {
  for (const char* value : {"0.5", "-1"}) {
    SCOPED_TRACE(value);
    AgentContext ctx;
    ctx.config = YAML::Load(std::string("{type: pirl, hidden: [16, 16], assurance: {enabled: "
                                        "true, guard: ") +
                            value + "}}");
    ctx.guide = YAML::Load("{type: pi}");
    ctx.file = "exp.yaml";
    ctx.key = "agent";
    ctx.spec = valve_spec(load_valve("valve1"));
    const std::string m = testing::error_message([&] { make_agent(ctx); });
    EXPECT_NE(m.find("exp.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("assurance.guard"), std::string::npos) << m;
  }
}

namespace fs = std::filesystem;

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no ConfigError";
}

// PI-RL with assurance through the real trainer: a run resumed from a checkpoint written
// during the identification, one during the calibration and one after equals the
// uninterrupted run (the record carries the fit, kappa's samples and the cumulative budget),
// and the saved policy acts with its decision module (POLICY.assurance).
TEST(RuntimeAssurance, ResumedRunsAndSavedPoliciesActAsTheRunDid) {
  const std::string yaml =
      "name: resume\nseed: 3\nepisodes: 12\ncheckpoint_every: 1\n"
      "env: {valve: valve1, episode_steps: 40}\n"
      "agent: {type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
      "buffer_size: 2000, assurance: {enabled: true, identify_episodes: 3, "
      "calibration_episodes: 3}}\nguide: {type: pi}\neval: {every: 1, episodes: 1, seed: 7}\n";
  const ExperimentConfig c = load_experiment(parse_yaml(yaml, "resume.yaml"), "resume.yaml");
  const fs::path full = fs::temp_directory_path() / "valverl_assured_full";
  const fs::path part = fs::temp_directory_path() / "valverl_assured_part";
  ASSERT_FALSE(testing::train_run(c, "resume.yaml", full).diverged);
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, false, 2).episodes, 2);  // identifying
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, true, 2).episodes, 4);   // calibrating
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, true, 3).episodes, 7);   // assured
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, true).episodes, 12);
  for (const char* col : {"tables/train/cost", "tables/eval/mse"}) {
    SCOPED_TRACE(col);
    EXPECT_EQ(read_column((full / "run.h5").string(), col),
              read_column((part / "run.h5").string(), col));
  }
  // The policy acts with its module: equal to the run's final evaluation.
  const std::string pol = (full / "policy.pt").string();
  ASSERT_TRUE(fs::exists(pol + ".assurance"));
  auto agent = load_agent(full.string());
  auto env = make_experiment_env(c, "resume.yaml", c.eval.schedule);
  const EvalResult e = evaluate(
      *env, [&](const Observation& x) { return agent->act(x, false)[0]; }, c.eval.episodes,
      c.eval.seed);
  EXPECT_EQ(e.mse, read_column((full / "run.h5").string(), "tables/eval/mse").back());
  // Without its parameters the policy does not load, and the message names the file and key.
  fs::rename(pol + ".assurance", pol + ".moved");
  std::string m = error_of([&] { load_agent(full.string()); });
  EXPECT_NE(m.find(pol + ".assurance"), std::string::npos) << m;
  {
    std::ofstream f(pol + ".assurance");
    f << "a: 0.9\nb1: nan\n";
  }
  m = error_of([&] { load_agent(full.string()); });
  EXPECT_NE(m.find("key 'b1'"), std::string::npos) << m;
  fs::remove_all(full);
  fs::remove_all(part);
}

// A guarded run through the real trainer: resumed from a checkpoint written during the
// calibration (the guard's sums ride in the record) and one after (its decision does), it
// equals the uninterrupted run; every evaluation is the guide's, and the saved policy says why.
TEST(RuntimeAssurance, AGuardedRunResumesAndItsPolicyIsTheGuide) {
  const std::string yaml =
      "name: guarded\nseed: 3\nepisodes: 10\ncheckpoint_every: 1\n"
      "env: {valve: valve2_vehicle, episode_steps: 40}\n"
      "agent: {type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
      "buffer_size: 2000, assurance: {enabled: true, identify_episodes: 3, "
      "calibration_episodes: 3, guard: 1}}\nguide: {type: pi}\neval: {every: 1, episodes: 1, "
      "seed: 7}\n";
  const ExperimentConfig c = load_experiment(parse_yaml(yaml, "guarded.yaml"), "guarded.yaml");
  const fs::path full = fs::temp_directory_path() / "valverl_guarded_full";
  const fs::path part = fs::temp_directory_path() / "valverl_guarded_part";
  ASSERT_FALSE(testing::train_run(c, "guarded.yaml", full).diverged);
  EXPECT_EQ(testing::train_run(c, "guarded.yaml", part, false, 5).episodes, 5);  // calibrating
  EXPECT_EQ(testing::train_run(c, "guarded.yaml", part, true, 2).episodes, 7);   // guarded
  EXPECT_EQ(testing::train_run(c, "guarded.yaml", part, true).episodes, 10);
  for (const char* col : {"tables/train/cost", "tables/eval/mse"}) {
    SCOPED_TRACE(col);
    EXPECT_EQ(read_column((full / "run.h5").string(), col),
              read_column((part / "run.h5").string(), col));
  }
  const auto mse = read_column((full / "run.h5").string(), "tables/eval/mse");
  for (double m : mse) EXPECT_EQ(m, mse.front());  // the guide's, at every evaluation
  const YAML::Node n = YAML::LoadFile((full / "policy.pt.assurance").string());
  EXPECT_TRUE(n["guard"]["guarded"].as<bool>());
  EXPECT_GT(n["guard"]["statistic"].as<double>(), 1.0);
  EXPECT_EQ(n["kappa_abs"].as<double>(), 0.0);
  fs::remove_all(full);
  fs::remove_all(part);
}

// An ARX plant whose input gain is the episode's supply s (the motor sees duty x supply):
//   alpha_{t+1} = a alpha_t + s (b1 u_t + b2 u_{t-1}) + c,  s uniform in [0.5, 4/3] per episode
// (a vehicle valve's 6-16 V over its nominal 12 V), under its PI (designed at s = 1), the
// references stepping every 25 ticks in [0.4, 0.8]. The observation is the valve's, with the
// supply as its fifth entry.
struct SupplyArx {
  double a = 0.8, b1 = -0.2, b2 = -0.25, c = 0.3;
  ControlRange range{0.0, 1.0};
  PiGains gains = design_pi(ArxModel{0.8, -0.2, -0.25}, 1.0, 0.8, 0.05).gains;
  PiGuide guide{gains, range};
  PiLayout compensating = [] {  // guide.supply_compensation: the increment over the supply
    PiLayout l;
    l.supply = 4;
    return l;
  }();
  PiGuide compensated{gains, range, compensating};

  // One episode of `steps` ticks from rest at the first reference; `control` proposes, the
  // assurance (if any) decides. Returns the squared error the evaluations sum.
  double episode(uint64_t seed, int steps, const std::function<double(const Observation&)>& act,
                 const std::function<void(const Transition&)>& observe) const {
    Rng rng(seed);
    const double s = 0.5 + (4.0 / 3.0 - 0.5) * rng.uniform();
    double ref = 0.4 + 0.4 * rng.uniform();
    // Settled at the first reference: the duty that holds it at this supply.
    const double u0 = range.clamp(((1 - a) * ref - c) / (s * (b1 + b2)));
    double angle = (c + s * (b1 + b2) * u0) / (1 - a), prev_angle = angle, prev_u = u0;
    double sq = 0;
    for (int t = 0; t < steps; ++t) {
      if (t > 0 && t % 25 == 0) ref = 0.4 + 0.4 * rng.uniform();
      const Observation x{ref, prev_angle, angle, prev_u, s};
      const double u = range.clamp(act(x));
      const double next = a * angle + s * (b1 * u + b2 * prev_u) + c;
      const Observation nx{ref, angle, next, u, s};
      const double e = next - ref;
      sq += e * e;
      if (observe) observe({x, u, std::abs(e), nx, false, t + 1 == steps});
      prev_angle = angle;
      angle = next;
      prev_u = u;
    }
    return sq;
  }
};

// The supply-aware model predicts a supply-varying ARX plant where the plain one cannot: on the
// same episodes (the guide acting, with exploration while identifying), the supply-aware fit
// recovers the plant's parameters, its simulated guide predicts every calibration episode's
// real cost (kappa = 1: the plant is its model; with a supply-compensated guide too), and the
// guard sees one plant (statistic at its floor, 1); the plain fit's single input gain is the mean
// of the episodes', its predictions are off by episode (kappa far below 1), and the guard holds it.
TEST(RuntimeAssurance, TheSupplyModelPredictsASupplyVaryingPlant) {
  const SupplyArx plant;
  // The phases on the plant's first 30 episodes; `guard` 0 leaves kappa as calibrated.
  const auto calibrated = [&](bool supply, double guard, bool compensated = false) {
    const PiGuide& guide = compensated ? plant.compensated : plant.guide;
    AssuranceConfig cfg;
    cfg.enabled = true;
    cfg.identify_noise = 0.3;
    cfg.guard = guard;
    auto ra = std::make_unique<RuntimeAssurance>(
        cfg, AssuredGuide{plant.gains, plant.range, {}, supply ? 4 : -1, compensated}, 0.25, 7);
    Rng rng(5);
    const auto learner = [&] { return rng.uniform(); };
    for (int k = 0; k < 30; ++k)
      plant.episode(
          300 + k, 100,
          [&](const Observation& x) {
            return ra->act_training(x, learner, [&] { return guide.control(x); });
          },
          [&](const Transition& t) { ra->observe(t); });
    EXPECT_TRUE(ra->assured());
    return ra;
  };
  for (const bool supply : {true, false}) {
    SCOPED_TRACE(supply ? "supply model" : "plain model");
    const auto ra = calibrated(supply, 0.0);
    const auto guarded = calibrated(supply, 6.0);
    const fw::MonitorParams& p = ra->params();
    std::printf("%s: a %.4f b1 %.4f b2 %.4f c %.4f; kappa %.3f, %.3f; guard statistic %.2f\n",
                supply ? "supply model" : "plain model", p.a, p.b1, p.b2, p.c, p.kappa_abs,
                p.kappa_sq, guarded->guard_statistic());
    if (supply) {
      EXPECT_NEAR(p.a, plant.a, 1e-4);
      EXPECT_NEAR(p.b1, plant.b1, 1e-4);
      EXPECT_NEAR(p.b2, plant.b2, 1e-4);
      EXPECT_NEAR(p.c, plant.c, 1e-4);
      EXPECT_NEAR(p.kappa_abs, 1.0, 1e-3);
      EXPECT_NEAR(p.kappa_sq, 1.0, 1e-3);
      EXPECT_LT(guarded->guard_statistic(), 1.01);
      EXPECT_FALSE(guarded->guarded());
    } else {
      EXPECT_GT(std::abs(p.b1 + p.b2 - (plant.b1 + plant.b2)), 0.02);
      EXPECT_LT(p.kappa_sq, 0.8);
      EXPECT_GT(guarded->guard_statistic(), 6.0);
      EXPECT_TRUE(guarded->guarded());
    }
  }
  // A supply-compensated guide (u_{t-1} + du / s): the simulated PI's gains over s predict it.
  const fw::MonitorParams q = calibrated(true, 0.0, true)->params();
  std::printf("supply model, compensated guide: kappa %.3f, %.3f\n", q.kappa_abs, q.kappa_sq);
  EXPECT_NEAR(q.kappa_abs, 1.0, 1e-3);
  EXPECT_NEAR(q.kappa_sq, 1.0, 1e-3);
}

// The simulated vehicle valves (supply 6-16 V, drawn per episode), the bad-learner harness's
// episodes: with the supply observed the supply-aware model leaves less residual over the
// calibration episodes than the plain one does without it, on every valve; on valve 3 within the
// guard's threshold, so the module lets the learner act, while without the supply the guard holds
// all three (valve 2, supply observed, stays above the threshold here: docs/safety.md, "The
// vehicle valves: a model that sees the supply").
TEST(RuntimeAssurance, TheGuardPassesAVehicleValveWhoseSupplyIsObserved) {
  for (const char* valve : {"valve1_vehicle", "valve2_vehicle", "valve3_vehicle"}) {
    SCOPED_TRACE(valve);
    Harness observed = harness_on(valve), unobserved = harness_on(valve);
    const GuardOutcome o = run_guard(observed, 10, true);
    const GuardOutcome u = run_guard(unobserved, 10, false);
    EXPECT_LT(o.statistic, 0.8 * u.statistic);
    EXPECT_TRUE(u.guarded);
    EXPECT_EQ(u.accepted, 0);
    if (std::string(valve) == "valve3_vehicle") {
      EXPECT_FALSE(o.guarded);
      EXPECT_LT(o.statistic, 6.0);
      EXPECT_GT(o.accepted, 0);
    }
  }
}

// A supply-aware run through the real trainer: resumed from checkpoints in each phase it equals
// the uninterrupted run (its record says its model takes the supply), its saved policy acts as
// its last evaluation did, and a policy file that says so refuses an env without the supply.
TEST(RuntimeAssurance, ASupplyAwareRunResumesAndItsPolicyActsAsTheRunDid) {
  const std::string yaml =
      "name: supply\nseed: 3\nepisodes: 12\ncheckpoint_every: 1\n"
      "env: {valve: valve2_vehicle, episode_steps: 40, observe_supply: true}\n"
      "agent: {type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
      "buffer_size: 2000, assurance: {enabled: true, identify_episodes: 3, "
      "calibration_episodes: 3}}\nguide: {type: pi}\neval: {every: 1, episodes: 2, seed: 7}\n";
  const ExperimentConfig c = load_experiment(parse_yaml(yaml, "supply.yaml"), "supply.yaml");
  const fs::path full = fs::temp_directory_path() / "valverl_supply_full";
  const fs::path part = fs::temp_directory_path() / "valverl_supply_part";
  ASSERT_FALSE(testing::train_run(c, "supply.yaml", full).diverged);
  EXPECT_EQ(testing::train_run(c, "supply.yaml", part, false, 2).episodes, 2);  // identifying
  EXPECT_EQ(testing::train_run(c, "supply.yaml", part, true, 2).episodes, 4);   // calibrating
  EXPECT_EQ(testing::train_run(c, "supply.yaml", part, true, 3).episodes, 7);   // assured
  EXPECT_EQ(testing::train_run(c, "supply.yaml", part, true).episodes, 12);
  for (const char* col : {"tables/train/cost", "tables/eval/mse"}) {
    SCOPED_TRACE(col);
    EXPECT_EQ(read_column((full / "run.h5").string(), col),
              read_column((part / "run.h5").string(), col));
  }
  const std::string pol = (full / "policy.pt").string();
  EXPECT_TRUE(YAML::LoadFile(pol + ".assurance")["supply"].as<bool>());
  auto agent = load_agent(full.string());
  auto env = make_experiment_env(c, "supply.yaml", c.eval.schedule);
  const EvalResult e = evaluate(
      *env, [&](const Observation& x) { return agent->act(x, false); }, c.eval.episodes,
      c.eval.seed);
  EXPECT_EQ(e.mse, read_column((full / "run.h5").string(), "tables/eval/mse").back());
  // The same module on an env without the supply: refused, naming the file and the key.
  AssuranceConfig on;
  on.enabled = true;
  RuntimeAssurance plain(on, AssuredGuide{}, 0.1, 1);
  const std::string m = error_of([&] { plain.load_policy_file(pol + ".assurance"); });
  EXPECT_NE(m.find(pol + ".assurance: key 'supply'"), std::string::npos) << m;
  // A checkpoint's record of either model resumes only under a config with the same model.
  for (const bool supply : {true, false}) {
    SCOPED_TRACE(supply ? "supply record" : "plain record");
    RuntimeAssurance writer(on, AssuredGuide{{}, {}, {}, supply ? 4 : -1}, 0.1, 1);
    std::stringstream record;
    writer.save(record);
    RuntimeAssurance same(on, AssuredGuide{{}, {}, {}, supply ? 4 : -1}, 0.1, 1);
    same.load(record, "ckpt.bin");
    record.seekg(0);
    RuntimeAssurance other(on, AssuredGuide{{}, {}, {}, supply ? -1 : 4}, 0.1, 1);
    const std::string e = error_of([&] { other.load(record, "ckpt.bin"); });
    EXPECT_NE(e.find("ckpt.bin: the runtime-assurance record's model"), std::string::npos) << e;
    EXPECT_NE(e.find("env.observe_supply"), std::string::npos) << e;
  }
  fs::remove_all(full);
  fs::remove_all(part);
}

struct EvaluationOutcome {
  int evaluations = 0, above_bound = 0, kappa_fails = 0, above_where_holds = 0;
  int episodes_above_episode_bound = 0;  // episodes above (1 + alpha) G + 2 S on their own
  int64_t accepted = 0;                  // learned ticks over every evaluation episode
  double worst_abs = 0, worst_sq = 0;    // evaluation cost / its bound
};

// The assurance's phases on the bad learner (training), then `evaluations` evaluations of `n`
// episodes each through the greedy path, one training episode between two (which closes an
// evaluation, as in the trainer). Each evaluation is judged by the harness against the guide
// alone on the same reset seeds, with the evaluation budget's bound: its summed cost within
// (1 + alpha) the guide's plus 2 n slacks (docs/safety.md, "The evaluation's budget").
// `schedule`: the evaluation episodes' references (empty: the env's own, one per episode).
EvaluationOutcome run_evaluations(Harness& h, bool adversarial, int evaluations, int n,
                                  const std::string& schedule = "") {
  RuntimeAssurance ra(h.config, AssuredGuide{h.guide.gains(), h.params.control_range(), {}},
                      h.half_width, 7);
  Rng rng(11);
  const Controller learner = bad_learner(h, adversarial, rng);
  const EnvConfig cfg = valve_env(h.valve);
  const auto train = [&](uint64_t seed) {
    run_episode(
        cfg, seed,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
  };
  const int warm = static_cast<int>(h.config.identify_episodes + h.config.calibration_episodes);
  for (int k = 0; k < warm; ++k) {
    EnvConfig c = cfg;
    if (k < h.config.identify_episodes) c.episode_steps = h.identify_steps;
    run_episode(
        c, 5000 + k,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
  }
  EXPECT_TRUE(ra.assured());
  const fw::MonitorParams& p = ra.params();
  EnvConfig eval_cfg = cfg;
  if (!schedule.empty()) eval_cfg.schedule = schedule;
  EvaluationOutcome o;
  for (int e = 0; e < evaluations; ++e) {
    train(7000 + e);
    EpisodeCost cost, guide;
    double predicted_abs = 0, predicted_sq = 0;
    for (int k = 0; k < n; ++k) {
      const uint64_t seed = 9000 + 100 * e + k;
      int accepted = 0;
      const EpisodeCost c = run_episode(eval_cfg, seed, [&](const Observation& x) {
        const double proposed = learner(x);
        const double u = ra.act_greedy(
            x, [&] { return proposed; }, [&] { return h.guide_u(x); });
        accepted += u == h.params.control_range().clamp(proposed) && u != h.guide_u(x);
        return u;
      });
      const EpisodeCost g =
          run_episode(eval_cfg, seed, [&](const Observation& x) { return h.guide_u(x); });
      const fw::MonitorSums s = guide_prediction(p, eval_cfg, seed, h);
      o.accepted += accepted;
      o.episodes_above_episode_bound += c.abs > (1 + h.config.alpha) * g.abs + 2 * p.slack_abs ||
                                        c.sq > (1 + h.config.alpha) * g.sq + 2 * p.slack_sq;
      cost.abs += c.abs;
      cost.sq += c.sq;
      guide.abs += g.abs;
      guide.sq += g.sq;
      predicted_abs += fw::kappa_guide_abs(p, s);  // kappa G^ (per region, with regions)
      predicted_sq += fw::kappa_guide_sq(p, s);
    }
    const double bound_abs = (1 + h.config.alpha) * guide.abs + 2 * n * p.slack_abs;
    const double bound_sq = (1 + h.config.alpha) * guide.sq + 2 * n * p.slack_sq;
    // A1 over the evaluation: kappa times the model's prediction not above the guide's real cost.
    const bool kappa_holds = predicted_abs <= guide.abs && predicted_sq <= guide.sq;
    const bool above = cost.abs > bound_abs || cost.sq > bound_sq;
    ++o.evaluations;
    o.above_bound += above;
    o.kappa_fails += !kappa_holds;
    o.above_where_holds += above && kappa_holds;
    o.worst_abs = std::max(o.worst_abs, cost.abs / bound_abs);
    o.worst_sq = std::max(o.worst_sq, cost.sq / bound_sq);
  }
  std::printf(
      "%s, evaluation budget %s: %d evaluations of %d episodes (kappa's assumption fails on %d), "
      "%d above the evaluation's bound (%d where kappa's holds); worst cost / bound %.3f (|e|), "
      "%.3f (e^2); %d episodes above their own episode bound; %lld learned ticks; kappa %.3f, "
      "%.3f\n",
      adversarial ? "adversarial" : "random", h.config.evaluation_budget ? "on" : "off",
      o.evaluations, n, o.kappa_fails, o.above_bound, o.above_where_holds, o.worst_abs, o.worst_sq,
      o.episodes_above_episode_bound, static_cast<long long>(o.accepted), p.kappa_abs, p.kappa_sq);
  return o;
}

// The evaluation's budget where its assumptions hold: the bad learners of the harness above, on
// valve 1, through the greedy path. Every evaluation whose episodes kappa does not over-predict
// stays within (1 + alpha) the guide's plus 2 n slacks (the per-episode budget's bound on an
// evaluation), and an episode may pass the per-episode bound, which this budget does not promise:
// the learner spends what the earlier episodes left (alpha of the guide's cost where the guide
// acted, the unspent slack), so it acts on more ticks than with a budget per episode.
TEST(RuntimeAssurance, AnEvaluationsBudgetBoundsTheEvaluation) {
  for (const bool adversarial : {false, true}) {
    SCOPED_TRACE(adversarial ? "adversarial" : "random");
    Harness per_episode, whole;
    per_episode.config.enabled = whole.config.enabled = true;
    whole.config.evaluation_budget = true;
    const EvaluationOutcome e = run_evaluations(per_episode, adversarial, 8, 10);
    const EvaluationOutcome w = run_evaluations(whole, adversarial, 8, 10);
    EXPECT_EQ(w.above_where_holds, 0);
    EXPECT_GT(w.accepted, e.accepted);
    EXPECT_EQ(e.above_where_holds, 0);
  }
}

// The evaluation's budget with kappa per operating region, on evaluations whose episodes change
// reference every 2.5 s (a step starts inside an episode, from wherever the angle is, as in the
// final evaluations): where A1 holds per region over the evaluation, every evaluation stays within
// its bound, on valves 1 and 3.
TEST(RuntimeAssurance, AnEvaluationsBudgetWithKappaPerRegionBoundsTheEvaluation) {
  for (const char* valve : {"valve1", "valve3"}) {
    for (const bool adversarial : {false, true}) {
      SCOPED_TRACE(std::string(valve) + (adversarial ? " adversarial" : " random"));
      Harness h = harness_on(valve);
      h.config.enabled = h.config.evaluation_budget = true;
      h.config.region_step = 0.1;
      h.config.region_reference = 0.7;
      std::printf("%s, kappa per region, 2.5 s references: ", valve);
      const EvaluationOutcome o = run_evaluations(h, adversarial, 8, 10, "2.5s");
      EXPECT_EQ(o.above_where_holds, 0);
      EXPECT_GT(o.accepted, 0);
    }
  }
}

// Where kappa's assumption fails by construction (kappa 3): the evaluation's budget is about
// 3 (1 + alpha) the guide's real cost, the bad learner spends it, and the evaluations pass the
// bound the harness checks; never (1 + alpha) kappa the guide's plus the slacks, what the module
// believes it keeps.
TEST(RuntimeAssurance, AnEvaluationsBudgetWithAKappaAboveTheCalibrationBreaks) {
  Harness h;
  h.config.enabled = true;
  h.config.evaluation_budget = true;
  h.config.kappa = 3.0;
  const EvaluationOutcome o = run_evaluations(h, false, 4, 10);
  EXPECT_EQ(o.above_bound, 4);
  EXPECT_EQ(o.kappa_fails, 4);
}

// A guarded run's evaluations with the evaluation's budget are the guide's to the bit: its
// module accepts nothing and carries no balance.
TEST(RuntimeAssurance, AGuardedRunsEvaluationsWithTheEvaluationsBudgetAreTheGuides) {
  Harness h = harness_on("valve2_vehicle");
  h.config.evaluation_budget = true;
  const GuardOutcome g = run_guard(h, 2);
  ASSERT_TRUE(g.guarded);
  RuntimeAssurance ra(h.config, AssuredGuide{h.guide.gains(), h.params.control_range(), {}},
                      h.half_width, 7);
  Rng rng(11);
  const Controller learner = bad_learner(h, false, rng);
  const EnvConfig cfg = valve_env(h.valve);
  for (int k = 0; k < 30; ++k)
    run_episode(
        cfg, 5000 + k,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
        },
        [&](const Transition& t) { ra.observe(t); });
  ASSERT_TRUE(ra.guarded());
  for (int k = 0; k < 10; ++k) {
    const uint64_t seed = 9000 + k;
    const EpisodeCost c = run_episode(cfg, seed, [&](const Observation& x) {
      return ra.act_greedy(
          x, [&] { return learner(x); }, [&] { return h.guide_u(x); });
    });
    const EpisodeCost g =
        run_episode(cfg, seed, [&](const Observation& x) { return h.guide_u(x); });
    EXPECT_EQ(c.abs, g.abs);
    EXPECT_EQ(c.sq, g.sq);
  }
}

// Through the real trainer: the evaluation's budget changes the evaluations only (the training
// costs equal the run without it to the bit), and the saved policy evaluated on its own, as
// `valverl eval` does, equals the run's last evaluation: the trainer's evaluations and a loaded
// policy's open and close an evaluation's budget alike.
TEST(RuntimeAssurance, TheEvaluationsBudgetLeavesTrainingAsItWas) {
  const std::string base =
      "name: evb\nseed: 3\nepisodes: 14\n"
      "env: {valve: valve1, episode_steps: 40}\n"
      "agent: {type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
      "buffer_size: 2000, assurance: {enabled: true, identify_episodes: 3, "
      "calibration_episodes: 3";
  const std::string tail = "}}\nguide: {type: pi}\neval: {every: 2, episodes: 4, seed: 7}\n";
  const ExperimentConfig off = load_experiment(parse_yaml(base + tail, "evb.yaml"), "evb.yaml");
  const ExperimentConfig on = load_experiment(
      parse_yaml(base + ", evaluation_budget: true" + tail, "evb.yaml"), "evb.yaml");
  const fs::path a = fs::temp_directory_path() / "valverl_evb_off";
  const fs::path b = fs::temp_directory_path() / "valverl_evb_on";
  ASSERT_FALSE(testing::train_run(off, "evb.yaml", a).diverged);
  ASSERT_FALSE(testing::train_run(on, "evb.yaml", b).diverged);
  EXPECT_EQ(read_column((a / "run.h5").string(), "tables/train/cost"),
            read_column((b / "run.h5").string(), "tables/train/cost"));
  auto agent = load_agent(b.string());
  auto env = make_experiment_env(on, "evb.yaml", on.eval.schedule);
  const EvalResult e = evaluate(
      *env, [&](const Observation& x) { return agent->act(x, false); }, on.eval.episodes,
      on.eval.seed);
  EXPECT_EQ(e.mse, read_column((b / "run.h5").string(), "tables/eval/mse").back());
  fs::remove_all(a);
  fs::remove_all(b);
}

// The decision module simulates a PI: another guide is refused at construction, naming the key.
TEST(RuntimeAssurance, NeedsAPiGuide) {
  AgentContext ctx;
  ctx.config = YAML::Load("{type: pirl, hidden: [16, 16], assurance: {enabled: true}}");
  ctx.guide = YAML::Load("{type: scheduled_pi}");
  ctx.file = "exp.yaml";
  ctx.spec = valve_spec(load_valve("valve1"));
  const std::string m = error_of([&] { make_agent(ctx); });
  EXPECT_NE(m.find("agent.assurance.enabled"), std::string::npos) << m;
}

// The parameters saved beside a policy round-trip exactly, and a damaged file names itself and
// the key: a missing or non-numeric value, a horizon that is not a tick count, a latch not 0/1.
TEST(RuntimeAssurance, SavedParametersRoundTripAndDamageIsNamed) {
  const fs::path path = fs::temp_directory_path() / "valverl_assurance_params.yaml";
  fw::MonitorParams p;
  p.a = 0.93f, p.b1 = 0.0123456789f, p.b2 = -0.004f, p.c = 1e-3f, p.r0 = -2.28f, p.r1 = 1.83f;
  p.u_min = 0.0f, p.u_max = 0.6f, p.alpha = 0.1f, p.kappa_abs = 0.7f, p.kappa_sq = 0.55f;
  p.slack_abs = 0.02f, p.slack_sq = 3e-4f, p.excess_factor = 2.0f, p.horizon = 21, p.latch = 0;
  RuntimeAssurance::write_params(path.string(), p);
  const fw::MonitorParams q = RuntimeAssurance::read_params(path.string());
  int fields = 0;
  fw::MonitorParams::visit(p, [&](const char* key, const auto& v) {
    ++fields;
    fw::MonitorParams::visit(q, [&](const char* k, const auto& w) {
      if (std::string(k) == key) {
        EXPECT_EQ(static_cast<float>(v), static_cast<float>(w)) << key;
      }
    });
  });
  EXPECT_EQ(fields, 16);
  const auto damaged = [&](const std::string& from, const std::string& to) {
    std::ifstream in(path);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    in.close();
    const fs::path bad = fs::temp_directory_path() / "valverl_assurance_bad.yaml";
    const size_t at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    std::ofstream(bad) << text.replace(at, from.size(), to);
    return testing::error_message([&] { RuntimeAssurance::read_params(bad.string()); });
  };
  std::string m = damaged("kappa_sq:", "kappa_sqq:");
  EXPECT_NE(m.find("valverl_assurance_bad.yaml: key 'kappa_sq' must be a finite number"),
            std::string::npos)
      << m;
  m = damaged("horizon: 21", "horizon: 2.5");
  EXPECT_NE(m.find("key 'horizon' must be an integer in [1, 200]"), std::string::npos) << m;
  m = damaged("latch: 0", "latch: 2");
  EXPECT_NE(m.find("key 'latch' must be an integer in [0, 1]"), std::string::npos) << m;
  m = damaged("alpha: 0.1", "alpha: nan");
  EXPECT_NE(m.find("key 'alpha' must be a finite number"), std::string::npos) << m;
}

// Kappa per operating region (safety_monitor.h): A1 is then one calibration per region, and the
// bound is the same, (1 + alpha) the guide's plus two slacks per episode and one slack for the
// cumulative cost, where each region's kappa_r G^_r does not over-predict the guide's real cost
// in it. The bad learner of ABadLearnerStaysWithinTheBound on valves 1 and 3, judged by the
// harness: the cumulative bound holds, and an episode above its own bound where A1 holds per
// region is the one in 40 that A2 (the recovery) allows there too.
TEST(RuntimeAssurance, ABadLearnerStaysWithinTheBoundWithKappaPerRegion) {
  for (const char* valve : {"valve1", "valve3"}) {
    for (const bool adversarial : {false, true}) {
      SCOPED_TRACE(std::string(valve) + (adversarial ? " adversarial" : " random"));
      Harness h = harness_on(valve);
      h.config.enabled = true;
      h.config.region_step = 0.1;
      h.config.region_reference = 0.7;
      std::printf("%s ", valve);
      const Outcome o = run(h, adversarial, 40, 2.0);
      EXPECT_GT(o.switched, 0);
      EXPECT_LE(o.above_where_holds, 1);
      EXPECT_LE(o.cum_cost_abs, (1 + h.config.alpha) * o.cum_guide_abs + o.slack_abs);
      EXPECT_LE(o.cum_cost_sq, (1 + h.config.alpha) * o.cum_guide_sq + o.slack_sq);
    }
  }
}

// Where A1 per region fails: every region calibrated on whatever episodes it saw, one is enough
// (region_min_episodes: 1). A region's kappa is then the ratio of very few episodes, and the
// later episodes of that region fall below it more often; the module still keeps each episode
// within its own estimate, (1 + alpha) sum_r kappa_r G^_r plus the slack, up to the recovery
// (A2), and it is that estimate, not the guide's real cost, which bounds the cumulative cost.
TEST(RuntimeAssurance, KappaPerRegionFromTooFewEpisodesLoosensTheBoundAsA1Says) {
  Harness h = harness_on("valve3");
  h.config.enabled = true;
  h.config.region_step = 0.1;
  h.config.region_reference = 0.7;
  h.config.region_min_episodes = 1;
  std::printf("valve3, one episode per region: ");
  const Outcome few = run(h, false, 40, 2.0);
  h.config.region_min_episodes = 1000;  // every region the one kappa: today's module
  std::printf("valve3, one kappa: ");
  const Outcome one = run(h, false, 40, 2.0);
  EXPECT_GE(few.kappa_fails, one.kappa_fails);
  // The regions' kappas are each at least the one kappa (the smallest of all the ratios), so
  // the budget, and what the bad learner may spend, only grows.
  EXPECT_GE(few.cum_cost_abs, one.cum_cost_abs * 0.98);
  EXPECT_LE(few.cum_cost_abs, (1 + h.config.alpha) * few.cum_guide_abs * 1.5 + few.slack_abs);
}

// The regions of the references: a step from the angle of at least region_step is large, a
// reference at least region_reference is upper; each tick's predicted cost is counted in the
// region of the reference it tracked, and kappa G is the sum of kappa_r G_r.
TEST(SafetyMonitor, EachTicksCostIsCountedInItsReferencesRegion) {
  fw::MonitorParams p;
  p.a = 0.8f, p.b1 = -0.2f, p.b2 = -0.1f, p.c = 0.25f, p.r0 = -2.28f, p.r1 = 1.83f;
  p.u_max = 0.8f, p.alpha = 0.1f, p.kappa_abs = p.kappa_sq = 0.5f, p.latch = 0;
  p.region_step = 0.1f, p.region_reference = 0.7f;
  const float ka[4] = {0.6f, 0.7f, 0.8f, 0.9f}, ks[4] = {1.1f, 1.2f, 1.3f, 1.4f};
  for (int r = 0; r < 4; ++r) p.kappa_abs_region[r] = ka[r], p.kappa_sq_region[r] = ks[r];
  EXPECT_EQ(p.region_of(0.75f, 0.70f), 1);  // small step, upper
  EXPECT_EQ(p.region_of(0.75f, 0.20f), 3);  // large step, upper
  EXPECT_EQ(p.region_of(0.30f, 0.25f), 0);
  EXPECT_EQ(p.region_of(0.30f, 0.90f), 2);
  fw::SafetyMonitor m;
  m.configure(p);
  // A plant that moves half the way to the reference every tick; three references.
  float angle = 0.2f, prev = 0.2f, u1 = 0.3f;
  const float refs[3] = {0.8f, 0.75f, 0.3f};  // large upper, small upper, large lower
  uint8_t seen[3] = {};
  for (int t = 0; t < 30; ++t) {
    const float ref = refs[t / 10];
    m.observe(ref, prev, angle, u1);
    if (t % 10 == 0) seen[t / 10] = m.sums().region;
    m.applied(u1);
    prev = angle;
    angle += 0.5f * (ref - angle);
  }
  m.close(angle);
  EXPECT_EQ(seen[0], 3);
  EXPECT_EQ(seen[1], 1);
  EXPECT_EQ(seen[2], 2);
  const fw::MonitorSums& s = m.sums();
  float g = 0, gk = 0, c = 0;
  for (int r = 0; r < 4; ++r) {
    g += s.guide_abs_region[r];
    c += s.cost_abs_region[r];
    gk += ka[r] * s.guide_abs_region[r];
  }
  EXPECT_EQ(s.guide_abs_region[0], 0.0f);
  EXPECT_GT(s.guide_abs_region[1], 0.0f);
  EXPECT_NEAR(g, s.guide_abs, 1e-5f * s.guide_abs);
  EXPECT_NEAR(c, s.cost_abs, 1e-5f * s.cost_abs);
  EXPECT_EQ(fw::kappa_guide_abs(p, s), gk);
  // Without regions: kappa times the whole sum, as before them.
  fw::MonitorParams one = p;
  one.region_step = one.region_reference = 0;
  EXPECT_EQ(fw::kappa_guide_abs(one, s), 0.5f * s.guide_abs);
  EXPECT_EQ(fw::kappa_guide_sq(one, s), 0.5f * s.guide_sq);
}

// The regions ride in the saved parameters and round-trip exactly; a file without them is one
// kappa's; a damaged block names its key.
TEST(RuntimeAssurance, SavedRegionsRoundTripAndDamageIsNamed) {
  const fs::path path = fs::temp_directory_path() / "valverl_assurance_regions.yaml";
  fw::MonitorParams p;
  p.a = 0.93f, p.b1 = -0.2f, p.kappa_abs = 0.5f, p.kappa_sq = 0.6f, p.horizon = 20;
  RuntimeAssurance::write_params(path.string(), p);
  EXPECT_FALSE(RuntimeAssurance::read_params(path.string()).regions());
  p.region_step = 0.1f, p.region_reference = 0.7f;
  for (int r = 0; r < 4; ++r) p.kappa_abs_region[r] = 0.5f + 0.1f * r, p.kappa_sq_region[r] = 0.6f;
  RuntimeAssurance::write_params(path.string(), p);
  const fw::MonitorParams q = RuntimeAssurance::read_params(path.string());
  EXPECT_EQ(q.region_step, p.region_step);
  EXPECT_EQ(q.region_reference, p.region_reference);
  for (int r = 0; r < 4; ++r) {
    EXPECT_EQ(q.kappa_abs_region[r], p.kappa_abs_region[r]);
    EXPECT_EQ(q.kappa_sq_region[r], p.kappa_sq_region[r]);
  }
  std::ifstream in(path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  const size_t at = text.find("kappa_sq: [");
  ASSERT_NE(at, std::string::npos) << text;
  std::ofstream(path) << text.substr(0, at) << "kappa_sq: [0.6, 0.6]\n";
  const std::string m =
      testing::error_message([&] { RuntimeAssurance::read_params(path.string()); });
  EXPECT_NE(m.find("key 'regions.kappa_sq' must be a list of 4 numbers"), std::string::npos) << m;
  fs::remove(path);
}

// Through the real trainer with regions: resumed from checkpoints in the calibration and after
// it (the record, version 4, carries the regions' ratios), the run equals the uninterrupted one;
// a record and a config that disagree on the regions are refused, naming the keys.
TEST(RuntimeAssurance, ARunWithRegionsResumesAsItRan) {
  const std::string yaml =
      "name: resume\nseed: 3\nepisodes: 12\ncheckpoint_every: 1\n"
      "env: {valve: valve3, episode_steps: 40}\n"
      "agent: {type: pirl, hidden: [16, 16], batch_size: 16, learning_starts: 40, "
      "buffer_size: 2000, assurance: {enabled: true, identify_episodes: 3, "
      "calibration_episodes: 6, region_step: 0.1, region_reference: 0.7, "
      "region_min_episodes: 2}}\nguide: {type: pi}\neval: {every: 1, episodes: 2, seed: 7}\n";
  const ExperimentConfig c = load_experiment(parse_yaml(yaml, "resume.yaml"), "resume.yaml");
  const fs::path full = fs::temp_directory_path() / "valverl_regions_full";
  const fs::path part = fs::temp_directory_path() / "valverl_regions_part";
  ASSERT_FALSE(testing::train_run(c, "resume.yaml", full).diverged);
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, false, 5).episodes, 5);  // calibrating
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, true, 5).episodes, 10);  // assured
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, true).episodes, 12);
  for (const char* col : {"tables/train/cost", "tables/eval/mse"}) {
    SCOPED_TRACE(col);
    EXPECT_EQ(read_column((full / "run.h5").string(), col),
              read_column((part / "run.h5").string(), col));
  }
  const fw::MonitorParams p =
      RuntimeAssurance::read_params((full / "policy.pt").string() + ".assurance");
  EXPECT_TRUE(p.regions());
  // The same checkpoint under a config without regions: refused, the keys named.
  const std::string plain = std::string(yaml).replace(
      yaml.find(", region_step: 0.1, region_reference: 0.7, region_min_episodes: 2"),
      std::string(", region_step: 0.1, region_reference: 0.7, region_min_episodes: 2").size(), "");
  const ExperimentConfig d = load_experiment(parse_yaml(plain, "plain.yaml"), "plain.yaml");
  EXPECT_EQ(testing::train_run(c, "resume.yaml", part, false, 5).episodes, 5);
  const std::string m = error_of([&] { testing::train_run(d, "plain.yaml", part, true); });
  EXPECT_NE(m.find("agent.assurance.region_step"), std::string::npos) << m;
  fs::remove_all(full);
  fs::remove_all(part);
}

}  // namespace
}  // namespace valverl
