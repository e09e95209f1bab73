// The runtime-assurance module on the board, on the host: the model format's version 2 (the
// module's block, covered by the CRC; version 1 still loads; a damaged block refused), the
// board's integer module against the host's float one on recorded traces, and on-board mode
// in the firmware's logic running it between the inference and the PWM, on the simulated
// valve. The real firmware runs the same code in the emulator (tests/fil).
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "agents/assurance.h"
#include "agents/guides/pi_guide.h"
#include "core/random.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "export/policy_export.h"
#include "firmware/logic/board_monitor.h"
#include "firmware/logic/firmware_core.h"
#include "tests/common/firmware_bench.h"

namespace valverl {
namespace {

using namespace proto;

// The module's parameters as a run gets them (10 episodes to identify, 20 to calibrate, the
// shipped keys), on valve 1, with a learner that overspends (the guide +- half of S(U)).
struct Calibrated {
  ValveParams valve = load_valve("valve1");
  PiGuide guide{PiGains{valve.paper.r0, valve.paper.r1}, valve.control_range()};
  double h = 0.5 * 0.5 * valve.control_range().width();
  fw::MonitorParams params;
  Calibrated() {
    AssuranceConfig cfg;
    cfg.enabled = true;
    RuntimeAssurance ra(cfg, AssuredGuide{guide.gains(), valve.control_range(), {}}, h, 7);
    Rng rng(5);
    for (int k = 0; k < 30; ++k) {
      auto env = make_env(EnvConfig{}, "test");
      Observation x = env->reset(100 + k);
      for (;;) {
        const double u = ra.act_training(
            x,
            [&] {
              return valve.control_range().clamp(guide.control(x) + (rng.uniform() < 0.5 ? -h : h));
            },
            [&] { return guide.control(x); });
        const StepResult r = env->step(u);
        ra.observe({x, r.info.control, r.cost, r.observation, false, r.truncated});
        if (r.truncated) break;
        x = r.observation;
      }
    }
    EXPECT_TRUE(ra.assured());
    params = ra.params();
  }
};
const Calibrated& calibrated() {
  static const Calibrated c;
  return c;
}

// A 4x64x64x1 PI-RL actor with random weights, on valve 1's range; `damaged`: its output
// bias so large that a = 1 everywhere (the PI plus the whole of S(U)'s half-width).
TrainedActor actor(bool assured, bool damaged = false, bool latch = false) {
  const Calibrated& c = calibrated();
  TrainedActor a;
  a.run_dir = "synthetic";
  a.kind = policy::kGuided;
  a.agent_type = "pirl";
  a.range = c.valve.control_range();
  a.r0 = c.valve.paper.r0;
  a.r1 = c.valve.paper.r1;
  a.eta = 0.5;
  a.sizes = {4, 64, 64, 1};
  std::mt19937_64 gen(3);
  for (size_t l = 0; l + 1 < a.sizes.size(); ++l) {
    std::normal_distribution<double> w(0.0, 0.3 / std::sqrt(a.sizes[l]));
    a.weight.emplace_back(a.sizes[l] * a.sizes[l + 1]);
    a.bias.emplace_back(a.sizes[l + 1]);
    for (double& v : a.weight.back()) v = w(gen);
    for (double& v : a.bias.back()) v = 0.1 * w(gen);
  }
  if (damaged) a.bias.back()[0] = 40.0;
  a.assured = assured;
  a.monitor = c.params;
  a.monitor.latch = latch ? 1 : 0;
  return a;
}

policy::Status parse(const std::vector<uint8_t>& m, policy::Model& md,
                     RangePayload range = {0, 8000}) {
  policy::RamMem mem{m.data()};
  return policy::parse(mem, static_cast<uint16_t>(m.size()), range, md);
}

void fix_crc(std::vector<uint8_t>& m) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i + 2 < m.size(); ++i) crc = crc16_update(crc, m[i]);
  m[m.size() - 2] = static_cast<uint8_t>(crc);
  m[m.size() - 1] = static_cast<uint8_t>(crc >> 8);
}

TEST(AssuredModel, TheFileCarriesTheModuleAndVersionOneStillLoads) {
  const ExportReport plain = export_avr(actor(false));
  const ExportReport assured = export_avr(actor(true));
  policy::Model md;
  // A run without the module: version 1, as before.
  ASSERT_EQ(parse(plain.model, md), policy::kModelOk);
  EXPECT_EQ(plain.model[4], policy::kVersion);
  EXPECT_EQ(md.monitor, 0);
  // With it: version 2, the block after the layers, read back as exported.
  ASSERT_EQ(parse(assured.model, md), policy::kModelOk);
  EXPECT_EQ(assured.model[4], policy::kVersionAssured);
  EXPECT_EQ(assured.model.size(), plain.model.size() + policy::kMonitorSize);
  ASSERT_NE(md.monitor, 0);
  policy::RamMem mem{assured.model.data()};
  const fw::BoardMonitorParams got = fw::read_monitor(mem, md);
  const fw::BoardMonitorParams want = quantise_monitor(calibrated().params, "test");
  EXPECT_EQ(got.a, want.a);
  EXPECT_EQ(got.b1, want.b1);
  EXPECT_EQ(got.b2, want.b2);
  EXPECT_EQ(got.c, want.c);
  EXPECT_EQ(got.g0, want.g0);
  EXPECT_EQ(got.g1, want.g1);
  EXPECT_EQ(got.k_abs, want.k_abs);
  EXPECT_EQ(got.k_sq, want.k_sq);
  EXPECT_EQ(got.s_abs, want.s_abs);
  EXPECT_EQ(got.s_sq, want.s_sq);
  EXPECT_EQ(got.excess, want.excess);
  EXPECT_EQ(got.horizon, 20);
  EXPECT_EQ(got.latch, 0);
  EXPECT_EQ(got.u_min, 0);
  EXPECT_EQ(got.u_max, 8000);
  // The block is covered by the CRC: any flipped bit is caught.
  for (size_t k = 0; k < policy::kMonitorSize; ++k) {
    std::vector<uint8_t> bad = assured.model;
    bad[md.monitor + k] ^= 0x01;
    EXPECT_EQ(parse(bad, md), policy::kModelBadCrc) << k;
  }
  // A block the board cannot run, with a valid CRC: refused as a bad format.
  ASSERT_EQ(parse(assured.model, md), policy::kModelOk);
  const uint16_t block = md.monitor;
  for (uint8_t horizon : {uint8_t{0}, uint8_t{policy::kMonitorMaxHorizon + 1}}) {
    std::vector<uint8_t> bad = assured.model;
    bad[block + 28] = horizon;
    fix_crc(bad);
    EXPECT_EQ(parse(bad, md), policy::kModelBadFormat) << int(horizon);
  }
  std::vector<uint8_t> v1_with_flag = assured.model;  // version 1 has no block
  v1_with_flag[4] = policy::kVersion;
  fix_crc(v1_with_flag);
  EXPECT_EQ(parse(v1_with_flag, md), policy::kModelBadFormat);
  std::vector<uint8_t> v3 = plain.model;
  v3[4] = 3;
  fix_crc(v3);
  EXPECT_EQ(parse(v3, md), policy::kModelBadFormat);
  std::vector<uint8_t> truncated = assured.model;  // the flag without the block
  truncated.erase(truncated.begin() + block, truncated.begin() + block + policy::kMonitorSize);
  truncated[8] = static_cast<uint8_t>(truncated.size());
  truncated[9] = static_cast<uint8_t>(truncated.size() >> 8);
  fix_crc(truncated);
  EXPECT_EQ(parse(truncated, md), policy::kModelBadFormat);
}

TEST(AssuredModel, ParametersTheBoardCannotHoldAreRefusedByName) {
  fw::MonitorParams p = calibrated().params;
  p.horizon = 40;
  try {
    quantise_monitor(p, "run/policy.pt.assurance");
    ADD_FAILURE() << "a 40-tick horizon was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("run/policy.pt.assurance: key 'horizon'"),
              std::string::npos)
        << e.what();
  }
  p = calibrated().params;
  p.a = 1.05;  // an unstable model: its states leave the module's range
  try {
    quantise_monitor(p, "run/policy.pt.assurance");
    ADD_FAILURE() << "an unstable ARX was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("keys 'a', 'b1', 'b2', 'c'"), std::string::npos)
        << e.what();
  }
}

// The board's integer module against the host's float one on traces of 20 episodes of the
// simulated valve under a learner that overspends (the host's decisions drive the trace).
TEST(AssuredModel, TheBoardsModuleTakesTheHostsDecisions) {
  // The shipped module, a latching one, and one the guard holds to its guide (kappa 0, a
  // negative slack: it accepts nothing).
  for (int variant = 0; variant < 3; ++variant) {
    SCOPED_TRACE(variant);
    const Calibrated& c = calibrated();
    fw::MonitorParams params = c.params;
    params.latch = variant == 1 ? 1 : 0;
    if (variant == 2) params = RuntimeAssurance::guarded_params(params);
    const fw::BoardMonitorParams bp = quantise_monitor(params, "test");
    fw::SafetyMonitor host;
    host.configure(params);
    fw::BoardMonitor board;
    board.configure(bp);
    Rng rng(11);
    int ticks = 0, differ = 0, accepted = 0;
    for (int k = 0; k < 20; ++k) {
      auto env = make_env(EnvConfig{}, "test");
      Observation x = env->reset(900 + k);
      host.begin();
      board.begin();
      for (;;) {
        const double proposed =
            c.valve.control_range().clamp(c.guide.control(x) + (rng.uniform() < 0.5 ? -c.h : c.h));
        host.observe(float(x[0]), float(x[1]), float(x[2]), float(x[3]));
        const bool ok = !host.switched() && host.accept(float(proposed));
        const double u = ok ? proposed : c.guide.control(x);
        host.applied(float(u));
        board.observe(angle_units(x[0]), angle_units(x[1]), angle_units(x[2]), pwm_units(x[3]));
        const bool board_ok = !board.switched() && board.accept(pwm_units(proposed));
        board.applied(pwm_units(u));
        ++ticks;
        differ += ok != board_ok;
        accepted += ok;
        const StepResult r = env->step(u);
        if (r.truncated) break;
        x = r.observation;
      }
    }
    std::printf(
        "[ measured ] the board's integer module vs the host's float module, %s: %d ticks "
        "(%d accepted by the host), %d decisions differ\n",
        variant == 0   ? "shipped"
        : variant == 1 ? "latching"
                       : "guarded",
        ticks, accepted, differ);
    if (variant == 2)
      EXPECT_EQ(accepted, 0);
    else
      EXPECT_GT(accepted, 0);
    EXPECT_LT(accepted, ticks);
    EXPECT_LE(differ, ticks / 100);  // at most 1 % of the ticks
  }
}

// ---- on-board mode in the firmware's logic, on the simulated valve ------------------------

// The tests' board with the paper's PI, booted.
struct Bench : testing::FirmwareBench {
  Bench() { boot(); }
};

struct Episode {
  double mse = 0;
  int pi_ticks = 0, switched_ticks = 0, ticks = 0;
  int first_pi = -1;             // the first tick the PI drove
  bool controls_as_host = true;  // every tick's control as the host's copy of the board's code
};

// One on-board episode of 200 ticks at the reference 0.5 (from rest) on the simulated valve 1:
// each tick's control against the host's own run of policy::run and the module.
Episode run_onboard(const std::vector<uint8_t>& model) {
  Bench b;
  b.upload(model);
  EXPECT_EQ(b.hal.infos.back().model_status, policy::kModelOk);
  policy::Model md;
  EXPECT_EQ(parse(model, md), policy::kModelOk);
  policy::RamMem mem{model.data()};
  fw::BoardMonitor host;
  if (md.monitor) host.configure(fw::read_monitor(mem, md));
  policy::Scratch sc;
  const ValveParams valve = load_valve("valve1");
  SimulatedValve plant(valve);
  Rng rng(3);
  plant.begin_episode(rng);
  double angle = plant.apply(0.0, rng).angle;
  b.core.on_tick(Bench::raw(angle), 0);
  const uint16_t ref = angle_units(0.5);
  Episode e;
  // The host's copy of one control tick: the actor, then the module.
  auto host_tick = [&](const policy::Input& x, uint8_t mode, uint16_t control) {
    const policy::Output y = policy::run(mem, md, x, sc);
    uint16_t u = y.control;
    bool pi_acts = false;
    if (md.monitor) {
      host.observe(x.reference, x.previous_angle, x.angle, x.previous_control);
      if (host.switched() || !host.accept(y.control)) u = y.guide;
      host.applied(u);
      pi_acts =
          host.decision() == fw::kDecisionRejected || host.decision() == fw::kDecisionSwitched;
    }
    e.controls_as_host &= control == u;
    e.controls_as_host &= ((mode & kOnboardPiActs) != 0) == pi_acts;
  };
  const uint16_t a0 = b.hal.samples.back().angle;
  b.feed([&](uint8_t q, uint8_t* f) { return encode_start(q, {ref, 0, 50}, f); });
  host_tick({ref, a0, a0, 0}, kModeOnboard, b.core.pwm());  // the start's control, at once
  for (int k = 0; k < 200; ++k) {
    const SamplePayload before = b.hal.samples.back();
    angle = plant.apply(pwm_duty(b.core.pwm()), rng).angle;
    b.feed([&](uint8_t q, uint8_t* f) { return encode_reference(q, {ref, 0}, f); });
    b.core.on_tick(Bench::raw(angle), 0);
    const SamplePayload s = b.hal.samples.back();
    host_tick({ref, before.angle, s.angle, s.last_control}, s.mode, s.control);
    if ((s.mode & kOnboardPiActs) && e.first_pi < 0) e.first_pi = k;
    e.pi_ticks += (s.mode & kOnboardPiActs) != 0;
    e.switched_ticks += (s.mode & kOnboardSwitched) != 0;
    const double err = angle_value(s.angle) - 0.5;
    e.mse += err * err;
    ++e.ticks;
  }
  e.mse /= e.ticks;
  return e;
}

TEST(AssuredModel, OnboardModeRunsTheModuleAndThePiTakesOverFromABadActor) {
  const Episode good = run_onboard(export_avr(actor(true)).model);
  const Episode bad = run_onboard(export_avr(actor(true, true)).model);
  const Episode bad_alone = run_onboard(export_avr(actor(false, true)).model);
  std::printf(
      "[ measured ] on-board, 200 ticks at 0.5 on the simulated valve 1: random actor with the "
      "module MSE %.5f (PI %d ticks); damaged actor (a = 1) with the module %.5f (PI %d "
      "ticks), without it %.5f\n",
      good.mse, good.pi_ticks, bad.mse, bad.pi_ticks, bad_alone.mse);
  EXPECT_TRUE(good.controls_as_host);
  EXPECT_TRUE(bad.controls_as_host);
  EXPECT_TRUE(bad_alone.controls_as_host);
  EXPECT_EQ(bad_alone.pi_ticks, 0);  // no module, no switch
  EXPECT_GT(bad.pi_ticks, bad.ticks / 2);
  EXPECT_EQ(bad.switched_ticks, 0);  // the shipped module does not latch
  EXPECT_LT(bad.mse, 0.5 * bad_alone.mse);
  // A latching module: from its first rejection the PI has the episode's rest, and says so.
  const Episode latched = run_onboard(export_avr(actor(true, true, true)).model);
  EXPECT_TRUE(latched.controls_as_host);
  ASSERT_GE(latched.first_pi, 0);
  EXPECT_EQ(latched.pi_ticks, latched.ticks - latched.first_pi);
  EXPECT_EQ(latched.switched_ticks, latched.pi_ticks);
  std::printf("[ measured ] latching module, damaged actor: the PI from tick %d on, MSE %.5f\n",
              latched.first_pi, latched.mse);
}

}  // namespace
}  // namespace valverl
