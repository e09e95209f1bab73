// The trained policy on the emulated board: the real firmware ELF in simavr runs a real
// trained PI-RL actor (valverl train, 30 episodes), uploaded over the link or written to its
// flash as avrdude would, checked by CRC at boot; its controls against the host's float
// policy on logged observations; its cycles per inference; its tracking on the 5 s schedule
// against the same policy run from the host; the stale-reference rest; the fallbacks.
#include "hardware/onboard.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

#include "cli/command.h"
#include "core/evaluation.h"
#include "core/trainer.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "export/policy_export.h"
#include "hardware/bench_build.h"
#include "hardware/serial_valve.h"
#include "tests/common/run_cli.h"
#include "tests/fil/emulator.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;
using testing_bench::Emulator;
using testing_bench::TraceEvent;

constexpr uint64_t kCycleBudget = 80000;  // 10 % of the 50 ms tick at 16 MHz

std::string temp_path(const std::string& name) {
  return std::string(VALVERL_BINARY_DIR) + "/firmware/test_" + name + "_" +
         std::to_string(getpid());
}

// Real trained runs, one per agent and width per test binary: valve 1, 30 episodes (~2 s).
const std::string& trained_run(const std::string& agent = "pirl", int width = 64) {
  static std::map<std::string, std::string> runs;
  const std::string key = agent + std::to_string(width);
  auto it = runs.find(key);
  if (it != runs.end()) return it->second;
  const std::string dir = temp_path("run_" + key);
  fs::remove_all(dir);
  // PI-RL as the paper has it: the board runs the actor alone, and the shipped PI-RL's Q-filter
  // needs the critics, which `valverl export` does not put on the board.
  const std::string config = agent == "pirl" ? "pirl_paper" : agent;
  std::ifstream in(std::string(VALVERL_SOURCE_DIR) + "/experiments/" + config + "_valve1.yaml");
  std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string w = std::to_string(width);
  const auto at = yaml.find("hidden: [64, 64]");
  EXPECT_NE(at, std::string::npos);
  yaml.replace(at, 16, "hidden: [" + w + ", " + w + "]");
  const std::string file = dir + ".yaml";
  std::ofstream(file) << yaml;
  const auto r = testing::run_valverl("train " + file + " --set episodes=30 --out " + dir);
  EXPECT_EQ(r.code, 0) << r.text;
  return runs[key] = dir;
}

std::string exported(const std::string& agent = "pirl", int width = 64) {
  const std::string file = trained_run(agent, width) + "/model.vrpm";
  if (!fs::exists(file))
    write_file(file, export_avr(read_trained_actor(trained_run(agent, width))).model);
  return file;
}

// Observations of `episodes` episodes of the host's float policy on the simulated valve 1,
// and its controls.
void logged_observations(const PolicyFn& host, int episodes, std::vector<Observation>& xs,
                         std::vector<double>& us) {
  EnvConfig c;
  c.valve = "valve1";
  c.schedule = "random";
  c.episode_steps = 100;
  ValveEnv env(c, load_valve("valve1"), std::make_unique<SimulatedValve>(load_valve("valve1")));
  for (int ep = 0; ep < episodes; ++ep) {
    Observation x = env.reset(ep == 0 ? std::optional<uint64_t>(77) : std::nullopt);
    for (;;) {
      const double u = host(x);
      xs.push_back(x);
      us.push_back(u);
      const StepResult r = env.step(u);
      if (r.truncated) break;
      x = r.observation;
    }
  }
}

HardwareConfig config_for(const Emulator& emu) {
  HardwareConfig h;
  h.port = emu.pty();
  h.sample_timeout_ms = 60000;  // a safety net: in virtual time the emulator waits for the host
  h.boot_timeout_ms = 60000;    // the emulator starting on a loaded machine
  return h;
}

int run_command(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return commands().at(args[0]).run(static_cast<int>(argv.size()), argv.data());
}

// The shipped PI-RL (experiments/pirl_valve1.yaml): 30 episodes, the module identified on the
// first 10 and calibrated on the next 20, its parameters saved beside the policy.
const std::string& assured_run() {
  static std::string dir;
  if (!dir.empty()) return dir;
  dir = temp_path("run_shipped_pirl");
  fs::remove_all(dir);
  const std::string cfg = std::string(VALVERL_SOURCE_DIR) + "/experiments/pirl_valve1.yaml";
  const auto r = testing::run_valverl(
      "train " + cfg + " --set episodes=30 --set eval.every=10 --out " + dir + " --quiet");
  EXPECT_EQ(r.code, 0) << r.text;
  return dir;
}

// The shipped PI-RL exports with its decision module (model format version 2); a run that
// ended before its module was calibrated is refused, naming why. No emulator needed.
TEST(FilOnboard, TheShippedPirlExportsWithItsDecisionModule) {
  const TrainedActor a = read_trained_actor(assured_run());
  EXPECT_TRUE(a.assured);
  EXPECT_NEAR(a.eta, 0.5, 1e-12);
  const ExportReport ex = export_avr(a);
  EXPECT_EQ(ex.model[4], policy::kVersionAssured);
  std::printf("[ measured ] %s: %zu bytes, max |u_board - u_host| %.5f PWM (the actor)\n",
              a.describe().c_str(), ex.model.size(), ex.max_control_error);
  EXPECT_LE(ex.max_control_error, 0.01);
  EXPECT_EQ(run_command(
                {"export", assured_run(), "--target", "avr", "--out", assured_run() + "/cli.vrpm"}),
            0);
  EXPECT_EQ(read_file(assured_run() + "/cli.vrpm"), ex.model);
  const std::string early = temp_path("run_shipped_pirl_early");
  fs::remove_all(early);
  const std::string cfg = std::string(VALVERL_SOURCE_DIR) + "/experiments/pirl_valve1.yaml";
  const auto r = testing::run_valverl(
      "train " + cfg + " --set episodes=12 --set eval.every=6 --out " + early + " --quiet");
  ASSERT_EQ(r.code, 0) << r.text;
  try {
    read_trained_actor(early);
    ADD_FAILURE() << "an uncalibrated module was exported";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("ended before its module was calibrated"),
              std::string::npos)
        << e.what();
  }
  fs::remove_all(early);
}

TEST(FilOnboard, PolicyUploadedOverTheLinkIsStoredAndCheckedAtBoot) {
  REQUIRE_EMULATOR();
  const std::string run = trained_run();
  const ExportReport ex = export_avr(read_trained_actor(run));
  Emulator emu({"valve1", 1.0, false, "", {}});
  EXPECT_EQ(run_command({"board", "upload-policy", run, "--port", emu.pty(), "--sample-timeout-ms",
                         "30000", "--boot-timeout-ms", "30000"}),
            0);
  SerialLink link(config_for(emu));
  const proto::InfoPayload info = link.handshake();
  EXPECT_EQ(info.model_status, policy::kModelOk) << describe_model(info);
  EXPECT_EQ(info.model_crc, ex.crc);
  EXPECT_EQ(info.model_kind, policy::kGuided);
  EXPECT_EQ(run_command({"board", "info", "--port", emu.pty(), "--boot-timeout-ms", "30000"}), 0);
  // The flash is what the host sent: the emulator's board inferred it.
  const proto::PolicyOutPayload o = eval_on_board(link, {30000, 52000, 50000, 2500});
  EXPECT_EQ(o.status, policy::kModelOk);
  EXPECT_NEAR(proto::pwm_duty(o.control),
              board_control(ex.model, {30000 / 65535.0, 52000 / 65535.0, 50000 / 65535.0, 0.25}),
              1e-12);
}

TEST(FilOnboard, ACorruptedModelIsRefusedAtBootAndThePiRunsInstead) {
  REQUIRE_EMULATOR();
  std::vector<uint8_t> bad = read_file(exported());
  bad[bad.size() / 2] ^= 0x04;  // one bit of the flash
  const std::string file = temp_path("bad_model");
  write_file(file, bad);
  {
    Emulator emu({"valve1", 1.0, false, "", {}, true, true, file});
    SerialLink link(config_for(emu));
    const proto::InfoPayload info = link.handshake();
    std::printf("[ measured ] corrupted flash: %s\n", describe_model(info).c_str());
    EXPECT_EQ(info.model_status, policy::kModelBadCrc);
    EXPECT_EQ(info.pi_configured, 1);
    const proto::PolicyOutPayload o = eval_on_board(link, {30000, 52000, 50000, 2500});
    EXPECT_EQ(o.status, policy::kModelBadCrc);
    EXPECT_EQ(o.control, policy::pi_control({30000, 52000, 50000, 2500},
                                            policy::quantise_pi(-2.28, 1.83), 0, 8000));
  }
  {  // no fallback PI: PWM 0, and said so
    Emulator emu({"valve1", 1.0, false, "", {}, true, true, file, true, /*no_pi=*/true});
    SerialLink link(config_for(emu));
    const proto::InfoPayload info = link.handshake();
    EXPECT_EQ(info.pi_configured, 0);
    EXPECT_NE(describe_model(info).find("PWM 0"), std::string::npos);
    EXPECT_EQ(eval_on_board(link, {30000, 52000, 50000, 2500}).control, 0);
  }
  std::remove(file.c_str());
}

TEST(FilOnboard, ABoardWhoseBootloaderCannotWriteFlashSaysSo) {
  REQUIRE_EMULATOR();
  Emulator emu({"valve1", 1.0, false, "", {}, true, true, "", /*boot=*/false});
  SerialLink link(config_for(emu));
  link.handshake();
  try {
    upload_model(link, read_file(exported()));
    FAIL() << "the upload succeeded without the bootloader's SPM service";
  } catch (const BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot write flash"), std::string::npos) << e.what();
  }
}

// The board's control against the host's float policy on the same observations: 10 episodes
// logged from the host policy on the simulated valve, each observation given to the emulated
// board (its real firmware, its flash). Also the cycles of each inference, counted by simavr.
TEST(FilOnboard, BoardControlsMatchTheHostPolicyOnLoggedObservations) {
  REQUIRE_EMULATOR();
  for (const std::string agent : {"pirl", "td3"}) {
    SCOPED_TRACE(agent);
    const std::string run = trained_run(agent);
    const PolicyFn host = load_policy(run);  // the host's float policy, as `valverl eval` runs it
    const std::vector<uint8_t> model = read_file(exported(agent));
    std::vector<Observation> xs;
    std::vector<double> us;
    logged_observations(host, 10, xs, us);
    const std::string trace = temp_path("eval_trace");
    Emulator emu({"valve1", 1.0, false, trace, {}, true, true, exported(agent)});
    SerialLink link(config_for(emu));
    ASSERT_EQ(link.handshake().model_status, policy::kModelOk);
    double worst = 0.0, worst_vs_host_int = 0.0;
    uint32_t onchip_max = 0;
    for (size_t i = 0; i < xs.size(); ++i) {
      const proto::PolicyOutPayload o = eval_on_board(link, to_board_input(xs[i]));
      worst = std::max(worst, std::abs(proto::pwm_duty(o.control) - us[i]));
      worst_vs_host_int = std::max(
          worst_vs_host_int, std::abs(proto::pwm_duty(o.control) - board_control(model, xs[i])));
      onchip_max = std::max(onchip_max, o.cycles);
    }
    const std::vector<double> cycles = Emulator::inference_cycles(emu.stop());
    ASSERT_EQ(cycles.size(), 4u);
    std::printf(
        "[ measured ] %s: %zu observations of 10 episodes: max |u_board - u_host| %.5f PWM "
        "(board vs the host's integer model %.1e)\n",
        agent.c_str(), xs.size(), worst, worst_vs_host_int);
    std::printf(
        "[ measured ] cycles per inference (simavr): min %.0f mean %.0f max %.0f over %.0f; "
        "the board's own timer: max %u; budget %llu\n",
        cycles[1], cycles[2], cycles[3], cycles[0], onchip_max,
        static_cast<unsigned long long>(kCycleBudget));
    EXPECT_LE(worst, 0.01);
    EXPECT_EQ(worst_vs_host_int, 0.0);  // the same integers as the host's copy of the code
    EXPECT_GE(cycles[0], static_cast<double>(xs.size()));
    std::printf(
        "[ measured ] 2x64: %.2f %% of the 50 ms tick at the worst observation (budget 10 %%)\n",
        100.0 * cycles[3] / 800000.0);
    EXPECT_LE(cycles[3], static_cast<double>(kCycleBudget));
    EXPECT_NEAR(onchip_max, cycles[3], 200);  // Timer4 agrees with simavr's count
    std::remove(trace.c_str());
  }
}

// The cycles of one inference by hidden width (two hidden layers), each a real trained
// PI-RL actor on 300 logged observations: how the cost grows, and the largest within budget.
TEST(FilOnboard, CyclesPerInferenceByWidth) {
  REQUIRE_EMULATOR();
  int largest_fitting = 0;
  for (int width : {64, 62, 60, 58, 56, 48}) {
    const std::string model_file = exported("pirl", width);
    const std::vector<uint8_t> model = read_file(model_file);
    std::vector<Observation> xs;
    std::vector<double> us;
    logged_observations(load_policy(trained_run("pirl", width)), 3, xs, us);
    Emulator emu({"valve1", 1.0, false, "", {}, true, true, model_file});
    SerialLink link(config_for(emu));
    ASSERT_EQ(link.handshake().model_status, policy::kModelOk);
    double worst = 0.0;
    for (const Observation& x : xs) {
      const proto::PolicyOutPayload o = eval_on_board(link, to_board_input(x));
      worst = std::max(worst, std::abs(proto::pwm_duty(o.control) - board_control(model, x)));
    }
    EXPECT_EQ(worst, 0.0);
    const std::vector<double> c = Emulator::inference_cycles(emu.stop());
    ASSERT_EQ(c.size(), 4u);
    const int params = 4 * width + width + width * width + width + width + 1;
    std::printf(
        "[ measured ] 2x%d (%d parameters, %zu bytes): cycles mean %.0f max %.0f = %.1f %% "
        "of the tick%s\n",
        width, params, model.size(), c[2], c[3], 100.0 * c[3] / 800000.0,
        c[3] <= kCycleBudget ? "" : "  (over the budget)");
    if (c[3] <= kCycleBudget && width > largest_fitting) largest_fitting = width;
  }
  std::printf("[ measured ] the largest 2-hidden-layer actor within 80,000 cycles: 2x%d\n",
              largest_fitting);
  EXPECT_EQ(largest_fitting, 64);  // the paper's 2x64 fits
}

// The board skips a unit whose multiplier is 0 (firmware/avr/model_flash.h: one the exporter
// found never active) and the multiply of a unit that is not active at this observation; an
// actor with no dead unit and every unit active is the dense worst case. The trained 2x64
// actor with every hidden unit's bias raised above what its inputs can take off: the board
// still computes the host's integers, within the budget; what it leaves the decision module
// is printed (docs/bench.md states it against the module's worst tick).
TEST(FilOnboard, AnActorWithEveryUnitActiveIsExactAndWithinTheBudget) {
  REQUIRE_EMULATOR();
  TrainedActor a = read_trained_actor(trained_run());
  for (size_t l = 0; l + 1 < a.bias.size(); ++l)  // above what the layer's inputs can take off
    for (double& b : a.bias[l]) b = std::max(b, 0.0) + (l == 0 ? 2.0 : 1000.0);
  a.host = {};
  const std::vector<uint8_t> model = export_avr(a).model;
  policy::RamMem mem{model.data()};
  policy::Model md;
  ASSERT_EQ(policy::parse(mem, static_cast<uint16_t>(model.size()), {mem.u16(10), mem.u16(12)}, md),
            policy::kModelOk);
  for (uint8_t l = 0; l + 1 < md.layers; ++l)
    for (uint16_t i = 0; i < md.sizes[l + 1]; ++i)
      ASSERT_NE(mem.u16(static_cast<uint16_t>(md.offset[l] + 2 + i * policy::kRowSize + 4)), 0)
          << "layer " << int(l) << " unit " << i << " is dead";
  const std::string file = temp_path("no_dead_units");
  write_file(file, model);
  std::vector<Observation> xs;
  std::vector<double> us;
  logged_observations(load_policy(trained_run()), 3, xs, us);
  Emulator emu({"valve1", 1.0, false, "", {}, true, true, file});
  SerialLink link(config_for(emu));
  ASSERT_EQ(link.handshake().model_status, policy::kModelOk);
  double worst = 0.0;
  for (const Observation& x : xs) {
    const proto::PolicyOutPayload o = eval_on_board(link, to_board_input(x));
    worst = std::max(worst, std::abs(proto::pwm_duty(o.control) - board_control(model, x)));
  }
  const std::vector<double> c = Emulator::inference_cycles(emu.stop());
  std::remove(file.c_str());
  ASSERT_EQ(c.size(), 4u);
  std::printf(
      "[ measured ] 2x64, every unit active, none dead: cycles mean %.0f max %.0f over %.0f = "
      "%.2f %% of the tick; %.0f cycles left for the decision module\n",
      c[2], c[3], c[0], 100.0 * c[3] / 800000.0, static_cast<double>(kCycleBudget) - c[3]);
  EXPECT_EQ(worst, 0.0);  // the host's integers
  EXPECT_LE(c[3], static_cast<double>(kCycleBudget));
}

// The board's other paths: three hidden layers (the second narrow layer is not cached: it
// runs from flash), widths that are not multiples of four (the cache's last rows one by one),
// random weights that leave some units never active. The trained actor's guide and range with
// hidden layers 30, 42, 22: the board computes the host's integers.
TEST(FilOnboard, ADeeperActorOfOddWidthsIsTheHostsIntegersOnTheBoard) {
  REQUIRE_EMULATOR();
  TrainedActor a = read_trained_actor(trained_run());
  a.sizes = {4, 30, 42, 22, 1};
  a.weight.assign(a.sizes.size() - 1, {});
  a.bias.assign(a.sizes.size() - 1, {});
  Rng rng(3);
  for (size_t l = 0; l + 1 < a.sizes.size(); ++l) {
    const double scale = 1.5 / std::sqrt(static_cast<double>(a.sizes[l]));
    for (int k = 0; k < a.sizes[l] * a.sizes[l + 1]; ++k)
      a.weight[l].push_back(scale * rng.uniform(-1.0, 1.0));
    for (int i = 0; i < a.sizes[l + 1]; ++i) a.bias[l].push_back(0.3 * rng.uniform(-1.0, 1.0));
  }
  a.host = {};
  const std::vector<uint8_t> model = export_avr(a).model;
  policy::RamMem mem{model.data()};
  policy::Model md;
  ASSERT_EQ(policy::parse(mem, static_cast<uint16_t>(model.size()), {mem.u16(10), mem.u16(12)}, md),
            policy::kModelOk);
  int dead = 0;
  for (uint8_t l = 0; l + 1 < md.layers; ++l)
    for (uint16_t i = 0; i < md.sizes[l + 1]; ++i)
      dead += mem.u16(static_cast<uint16_t>(md.offset[l] + 2 + i * policy::kRowSize + 4)) == 0;
  const std::string file = temp_path("deeper_actor");
  write_file(file, model);
  std::vector<Observation> xs;
  std::vector<double> us;
  logged_observations(load_policy(trained_run()), 3, xs, us);
  Emulator emu({"valve1", 1.0, false, "", {}, true, true, file});
  SerialLink link(config_for(emu));
  ASSERT_EQ(link.handshake().model_status, policy::kModelOk);
  double worst = 0.0, spread = 0.0;
  int actions_differ = 0;
  policy::Scratch scratch;
  for (const Observation& x : xs) {
    const double u = board_control(model, x);
    const proto::PolicyOutPayload o = eval_on_board(link, to_board_input(x));
    worst = std::max(worst, std::abs(proto::pwm_duty(o.control) - u));
    actions_differ += o.action != policy::run(mem, md, to_board_input(x), scratch).action;
    spread = std::max(spread, std::abs(u - board_control(model, xs.front())));
  }
  const std::vector<double> c = Emulator::inference_cycles(emu.stop());
  std::remove(file.c_str());
  ASSERT_EQ(c.size(), 4u);
  std::printf(
      "[ measured ] 4-30-42-22-1 actor, %d never-active units: %zu observations, max |u_board - "
      "u_host_int| %.1e, actions (Q15) differing %d, controls spread over %.3f PWM; cycles max "
      "%.0f\n",
      dead, xs.size(), worst, actions_differ, spread, c[3]);
  EXPECT_EQ(worst, 0.0);  // the host's integers
  EXPECT_EQ(actions_differ, 0);
  EXPECT_GT(spread, 0.01);  // the actor does act: the comparison is not of constants
}

// The same policy tracking the 5 s schedule on the emulated bench, once run from the host (a
// PWM command per tick) and once on the board (the host sends references): same references,
// same starts.
TEST(FilOnboard, OnboardTrackingMatchesTheHostRunPolicy) {
  REQUIRE_EMULATOR();
  const std::string run = trained_run();
  const ValveParams valve = load_valve("valve1");
  EnvConfig c;
  c.type = "hardware";
  c.valve = "valve1";
  c.schedule = "5s";
  c.episode_steps = 400;  // 20 s: four references
  const int episodes = 4;
  EvalResult host_run, on_board;
  {
    Emulator emu({"valve1", 1.0, false, "", {"--seed", "5"}, true, true, exported()});
    auto backend = std::make_unique<SerialValve>(config_for(emu), valve);
    const SerialValve& sv = *backend;
    ValveEnv env(c, valve, std::move(backend));
    host_run = evaluate(env, load_policy(run), episodes, 3);
    std::printf(
        "[ measured ] host-run: %llu samples, %llu stale, %llu reads poll() did not wake; "
        "longest wait for a sample %.0f ms, longest host step %.0f ms (wall)\n",
        static_cast<unsigned long long>(sv.stats().samples),
        static_cast<unsigned long long>(sv.stats().stale),
        static_cast<unsigned long long>(sv.stats().late_wakeups), sv.stats().max_wait_ms,
        sv.stats().max_host_ms);
  }
  uint8_t flags = 0;
  std::string emu_out;
  {
    const std::string log_path = temp_path("onboard_run") + ".h5";
    Emulator emu({"valve1", 1.0, false, "", {"--seed", "5"}, true, true, exported()});
    OnboardBench bench(config_for(emu), valve);
    {
      RunLog log = RunLog::create(log_path, {"onboard\n", 3, "fil test"});
      on_board = evaluate_onboard(bench, c, valve, episodes, 3, &log, &flags);
    }
    emu_out = emu.stop();
    EXPECT_EQ(read_column(log_path, "steps/angle").size(), static_cast<size_t>(episodes * 400));
    std::remove(log_path.c_str());
  }
  const std::vector<double> cycles = Emulator::inference_cycles(emu_out);
  std::printf(
      "[ measured ] 5 s schedule, %d x 400 steps: MSE host-run %.6f, on-board %.6f "
      "(ratio %.3f); on-board inferences %.0f, max %.0f cycles\n",
      episodes, host_run.mse, on_board.mse, on_board.mse / host_run.mse,
      cycles.empty() ? 0.0 : cycles[0], cycles.empty() ? 0.0 : cycles[3]);
  EXPECT_EQ(on_board.steps, episodes * 400);
  EXPECT_FALSE(flags &
               (proto::kOnboardFallback | proto::kOnboardNoController | proto::kOnboardStale));
  EXPECT_NEAR(on_board.mse / host_run.mse, 1.0, 0.10);
  const auto at = emu_out.find("stack high-water mark ");
  ASSERT_NE(at, std::string::npos);
  std::printf("[ measured ] %s\n", emu_out.substr(at, emu_out.find('\n', at) - at).c_str());
}

std::string exported_assured() {
  const std::string file = assured_run() + "/model.vrpm";
  if (!fs::exists(file)) write_file(file, export_avr(read_trained_actor(assured_run())).model);
  return file;
}

// The 5 s schedule on the emulated bench (`episodes` x 400 steps, seed 5): the policy run from
// the host, and `model` on the board.
struct Tracking {
  EvalResult host_run, on_board;
  uint8_t flags = 0;
  uint64_t pi_ticks = 0;       // ticks the model's decision module gave to its PI
  std::vector<double> cycles;  // the board's control ticks: count, min, mean, max
};
Tracking track(const PolicyFn& host, const std::string& model, int episodes) {
  const ValveParams valve = load_valve("valve1");
  EnvConfig c;
  c.type = "hardware";
  c.valve = "valve1";
  c.schedule = "5s";
  c.episode_steps = 400;
  Tracking t;
  if (host) {
    Emulator emu({"valve1", 1.0, false, "", {"--seed", "5"}, true, true, model});
    ValveEnv env(c, valve, std::make_unique<SerialValve>(config_for(emu), valve));
    t.host_run = evaluate(env, host, episodes, 3);
  }
  Emulator emu({"valve1", 1.0, false, "", {"--seed", "5"}, true, true, model});
  {
    OnboardBench bench(config_for(emu), valve);
    t.on_board = evaluate_onboard(bench, c, valve, episodes, 3, nullptr, &t.flags, &t.pi_ticks);
  }
  t.cycles = Emulator::inference_cycles(emu.stop());
  return t;
}

// The shipped PI-RL with its decision module: on the board (the actor and the board's integer
// module between the inference and the PWM) against the host (the agent and its float module),
// on the 5 s schedule; the cycles of every control tick, inference and module together, against
// the 10 % target, and the same actor without the module on the same episodes.
TEST(FilOnboard, TheShippedPirlWithItsModuleTracksOnBoardAsFromTheHost) {
  REQUIRE_EMULATOR();
  const Tracking t = track(load_policy(assured_run()), exported_assured(), 4);
  TrainedActor bare = read_trained_actor(assured_run());
  bare.assured = false;
  const std::string bare_file = temp_path("shipped_actor_alone");
  write_file(bare_file, export_avr(bare).model);
  const Tracking alone = track({}, bare_file, 4);
  std::remove(bare_file.c_str());
  ASSERT_EQ(t.cycles.size(), 4u);
  ASSERT_EQ(alone.cycles.size(), 4u);
  const double module_max = t.cycles[3] - alone.cycles[3],
               module_mean = t.cycles[2] - alone.cycles[2];
  std::printf(
      "[ measured ] shipped PI-RL with its module, 5 s schedule, 4 x 400 steps: MSE host-run "
      "%.6f, on-board %.6f (ratio %.3f); the board's module gave %llu of %lld ticks to the PI\n",
      t.host_run.mse, t.on_board.mse, t.on_board.mse / t.host_run.mse,
      static_cast<unsigned long long>(t.pi_ticks), static_cast<long long>(t.on_board.steps));
  std::printf(
      "[ measured ] cycles per control tick over %.0f ticks: inference + module mean %.0f, max "
      "%.0f = %.2f %% of the 50 ms tick (target 10 %%, %llu cycles: %s); the actor alone mean "
      "%.0f, max %.0f; the module's share mean %.0f, max %.0f\n",
      t.cycles[0], t.cycles[2], t.cycles[3], 100.0 * t.cycles[3] / 800000.0,
      static_cast<unsigned long long>(kCycleBudget),
      t.cycles[3] <= kCycleBudget ? "within" : "OVER THE TARGET", alone.cycles[2], alone.cycles[3],
      module_mean, module_max);
  EXPECT_EQ(t.on_board.steps, 4 * 400);
  EXPECT_GE(t.cycles[0], 4 * 400.0);
  EXPECT_FALSE(t.flags &
               (proto::kOnboardFallback | proto::kOnboardNoController | proto::kOnboardStale));
  EXPECT_NEAR(t.on_board.mse / t.host_run.mse, 1.0, 0.10);
  EXPECT_NEAR(alone.on_board.mse / t.on_board.mse, 1.0, 0.5);  // the same actor
  // The whole control tick, the paper's 2x64 actor and its module, keeps the 10 % budget, and
  // so does the actor alone (as every exported actor must); the module's own cost is held to
  // 2 % of the tick, so that neither can grow unseen.
  EXPECT_LE(t.cycles[3], static_cast<double>(kCycleBudget));
  EXPECT_LE(alone.cycles[3], static_cast<double>(kCycleBudget));
  EXPECT_LE(module_max, 0.02 * 800000)
      << "the module's share of the worst tick: " << module_max << " cycles";
}

// A deliberately damaged actor (its output saturated: the PI plus S(U)'s whole half-width at
// every tick) exported with the run's module: on the board the module hands the valve to the
// model's PI, whose tracking then holds; the same actor without the module does not.
TEST(FilOnboard, ADamagedActorIsHandedToThePiOnTheBoard) {
  REQUIRE_EMULATOR();
  TrainedActor a = read_trained_actor(assured_run());
  a.bias.back()[0] = 40.0;
  a.host = {};  // the float policy of these weights
  const std::string with = temp_path("damaged_assured"), without = temp_path("damaged_bare"),
                    refused = temp_path("damaged_refused");
  const std::vector<uint8_t> assured = export_avr(a).model;
  write_file(with, assured);
  a.assured = false;
  write_file(without, export_avr(a).model);
  std::vector<uint8_t> bad = assured;  // refused at boot: the fallback PI alone
  bad[bad.size() / 2] ^= 0x04;
  write_file(refused, bad);
  const Tracking m = track({}, with, 2), bare = track({}, without, 2), pi = track({}, refused, 2);
  std::printf(
      "[ measured ] damaged actor on the board, 5 s schedule, 2 x 400 steps: MSE with the "
      "module %.6f (the PI drove %llu of %lld ticks), without %.6f; the PI alone %.6f (ratio "
      "with the module / PI %.3f)\n",
      m.on_board.mse, static_cast<unsigned long long>(m.pi_ticks),
      static_cast<long long>(m.on_board.steps), bare.on_board.mse, pi.on_board.mse,
      m.on_board.mse / pi.on_board.mse);
  EXPECT_GT(m.pi_ticks, static_cast<uint64_t>(m.on_board.steps / 2));
  EXPECT_EQ(bare.pi_ticks, 0u);
  EXPECT_TRUE(pi.flags & proto::kOnboardFallback);
  EXPECT_LT(m.on_board.mse, 0.5 * bare.on_board.mse);
  EXPECT_LT(m.on_board.mse, 1.5 * pi.on_board.mse);
  for (const std::string& f : {with, without, refused}) std::remove(f.c_str());
}

// Link loss in on-board mode: the board keeps controlling with the reference it holds until
// that reference is older than the timeout, then rests (PWM 0, the spring returns the plate).
TEST(FilOnboard, AStaleReferenceSendsTheValveToRest) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  const std::string trace = temp_path("stale");
  Emulator emu({"valve1", 1.0, false, trace, {}, true, true, exported()});
  HardwareConfig h = config_for(emu);
  h.reference_timeout_ms = 500;  // 10 ticks
  SerialLink link(h);
  link.handshake();
  AckWait w;
  uint8_t seq;
  for (int k = 0; k < 20; ++k) {
    link.send_pwm(0, seq);
    w = link.wait_ack(seq, SerialLink::Clock::now() + std::chrono::seconds(10));
  }
  const uint32_t t0 = w.sample.tick;
  link.send_start({proto::angle_units(0.4), 0, 10}, {proto::angle_units(0.4), t0 + 1}, seq);
  for (int k = 1; k < 40; ++k) {
    w = link.wait_ack(seq, SerialLink::Clock::now() + std::chrono::seconds(10));
    ASSERT_EQ(w.status, AckStatus::kAcked);
    link.send_reference({proto::angle_units(0.4), t0 + k + 1}, seq);
  }
  w = link.wait_ack(seq, SerialLink::Clock::now() + std::chrono::seconds(10));
  EXPECT_NEAR(proto::angle_value(w.sample.angle), 0.4, 0.05);  // tracking on the board
  // The host goes silent for 2 s of simulated time.
  emu.run_for(2000);
  emu.stop();
  double last_rx = -1.0, zero_at = -1.0;
  int driving_writes_after_rx = 0;
  const auto ev = Emulator::read_trace(trace);
  for (const TraceEvent& e : ev)
    if (e.kind == "rx") last_rx = e.t;
  for (const TraceEvent& e : ev) {
    if (e.kind != "pwm" || e.t <= last_rx) continue;
    if (e.value > 0.0 && zero_at < 0.0) ++driving_writes_after_rx;
    if (e.value == 0.0 && zero_at < 0.0) zero_at = e.t;
  }
  ASSERT_GT(zero_at, 0.0) << "the board kept driving the valve with a stale reference";
  std::printf(
      "[ measured ] host silent: the board drove %d more ticks, PWM 0 %.1f ms after the "
      "last byte (timeout 500 ms)\n",
      driving_writes_after_rx, 1e3 * (zero_at - last_rx));
  EXPECT_GE(driving_writes_after_rx, 8);  // losing the host did not stop the valve at once
  EXPECT_GT(zero_at - last_rx, 0.5);
  EXPECT_LT(zero_at - last_rx, 0.5 + 0.1);
  std::remove(trace.c_str());
}

// The Arduino sketch (firmware/arduino) is the same firmware: built as the IDE builds it, it
// runs the host-mode loop and the policy in the emulator as the CMake build does.
TEST(FilOnboard, ArduinoSketchRunsTheSameFirmware) {
  REQUIRE_EMULATOR();
  const std::string sketch = VALVERL_ARDUINO_ELF;
  ASSERT_FALSE(sketch.empty()) << "the sketch was not built";
  const std::vector<uint8_t> model = read_file(exported());
  Emulator::Options o{"valve1", 1.0, false, "", {}, true, true, exported()};
  o.elf = sketch;
  Emulator emu(o);
  const ValveParams valve = load_valve("valve1");
  SerialValve v(config_for(emu), valve);
  EXPECT_EQ(v.firmware_info().model_status, policy::kModelOk);
  Rng rng(1);
  v.begin_episode(rng);
  ValveSample s;
  for (int k = 0; k < 30; ++k) s = v.apply(0.3, rng);
  EXPECT_LT(s.angle, 0.9);  // the plate moved
  EXPECT_NEAR(s.applied_pwm, 0.3, 1e-3);
  const policy::Input x{30000, 52000, 50000, 2500};
  EXPECT_EQ(eval_on_board(*v.link(), x).control,
            proto::pwm_units(
                board_control(model, {30000 / 65535.0, 52000 / 65535.0, 50000 / 65535.0, 0.25})));
}

}  // namespace
}  // namespace valverl
