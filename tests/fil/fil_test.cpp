// Firmware in the loop: the real firmware ELF in simavr (valve_fil), UART0 on a real
// pseudo-terminal, the host's SerialValve on the other end, the valve plant on the ADC, in
// virtual time: the host's and the machine's speed cost no simulated time, so every number
// here is the same on an idle and on a saturated machine.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "agents/guides/pi_guide.h"
#include "cli/command.h"
#include "core/evaluation.h"
#include "core/identification.h"
#include "core/run_log.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"
#include "hardware/bench_build.h"
#include "hardware/bench_setup.h"
#include "hardware/serial_valve.h"
#include "tests/fil/emulator.h"

namespace valverl {
namespace {

using testing_bench::Emulator;
using testing_bench::TraceEvent;

// Simulated seconds per wall second of the speed-paced mode (Emulator::Options::virtual_time
// false); the tests run in virtual time, where it is unused. VALVERL_FIL_SPEED overrides it.
const double kSpeed = [] {
  const char* s = std::getenv("VALVERL_FIL_SPEED");
  return s ? std::atof(s) : 1.0;
}();

std::string temp_path(const std::string& name) {
  return std::string(VALVERL_BINARY_DIR) + "/firmware/test_" + name + "_" +
         std::to_string(getpid());
}

// The host's own timeouts are wall time: generous, for an emulator on a loaded machine.
const std::string kLoadedTimeouts = "sample_timeout_ms: 60000, boot_timeout_ms: 60000";

HardwareConfig config_for(const Emulator& emu) {
  HardwareConfig h;
  h.port = emu.pty();
  // A safety net only: in virtual time the emulator waits for the host, so the host never
  // waits long, and a lost sample is given up by the emulator after 60 s of wall time. The
  // timeout's own test sets 200.
  h.sample_timeout_ms = 60000;
  h.boot_timeout_ms = 60000;  // the emulator starting on a loaded machine
  return h;
}

EnvConfig step_task(double reference, int steps) {
  EnvConfig c;
  c.type = "hardware";
  c.valve = "valve1";
  c.schedule = "random";  // one reference per episode: a step from rest
  c.reference_min = c.reference_max = reference;
  c.initial = "rest";
  c.settle_steps = 20;
  c.episode_steps = steps;
  return c;
}

struct Tracking {
  double mean_error = 0.0;   // mean |alpha - alpha_ref| over the episode
  double final_error = 0.0;  // mean over the last quarter: steady state
  std::vector<double> angles;
};

Tracking run_pi(Env& env, const ValveParams& valve, uint64_t seed) {
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(seed);
  Tracking t;
  const int n = env.max_episode_steps();
  for (int k = 0; k < n; ++k) {
    const StepResult r = env.step(pi.control(x));
    t.mean_error += r.cost / n;
    if (k >= n - n / 4) t.final_error += r.cost / (n / 4);
    t.angles.push_back(r.info.output);
    x = r.observation;
    if (r.truncated || r.terminated) break;
  }
  return t;
}

// Steps until the angle has covered 90 % of the way from rest (1) to `ref`.
int rise_steps(const std::vector<double>& angles, double ref) {
  for (size_t k = 0; k < angles.size(); ++k)
    if (std::abs(angles[k] - ref) <= 0.1 * std::abs(1.0 - ref)) return static_cast<int>(k) + 1;
  return static_cast<int>(angles.size()) + 1;
}

TEST(Fil, PiTracksAStepLikeOnTheSimulator) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  const std::string trace = temp_path("tracking");
  Emulator emu({"valve1", kSpeed, false, trace, {}});
  const HardwareConfig h = config_for(emu);
  for (double ref : {0.3, 0.6}) {
    const EnvConfig task = step_task(ref, 100);  // 5 s
    ValveEnv bench(task, valve, std::make_unique<SerialValve>(h, valve));
    ValveEnv sim(task, valve, std::make_unique<SimulatedValve>(valve));
    const Tracking on_bench = run_pi(bench, valve, 11);
    const Tracking on_sim = run_pi(sim, valve, 11);
    auto& sv = static_cast<SerialValve&>(bench.backend());
    std::printf(
        "[ measured ] step to %.1f: mean |error| bench %.4f, simulator %.4f; steady state "
        "bench %.4f, simulator %.4f; missed samples %llu, stale %llu\n",
        ref, on_bench.mean_error, on_sim.mean_error, on_bench.final_error, on_sim.final_error,
        static_cast<unsigned long long>(sv.stats().missed),
        static_cast<unsigned long long>(sv.stats().stale));
    const int rise_bench = rise_steps(on_bench.angles, ref),
              rise_sim = rise_steps(on_sim.angles, ref);
    std::printf(
        "[ measured ] step to %.1f: 90 %% rise in %d steps on the bench, %d on the simulator\n",
        ref, rise_bench, rise_sim);
    // The PI reaches the reference on the emulated bench...
    EXPECT_LT(on_bench.final_error, 0.02);
    // ...and tracks as on the simulator alone. The loops differ in their sample-to-PWM
    // delay (modelled 19.8 ms vs the emulated link's own) and in their noise draws.
    EXPECT_NEAR(on_bench.mean_error, on_sim.mean_error, 0.01);
    EXPECT_NEAR(rise_bench, rise_sim, 3);
    // A loaded machine makes the host late for a few ticks (counted, not hidden); a broken
    // acknowledgement would make every other sample stale.
    EXPECT_LE(sv.stats().missed, 12u);
  }
  const std::string out = emu.stop();
  std::printf("[ measured ] emulator speed %.2fx real time\n", Emulator::achieved_speed(out));
  // The sample-to-PWM delay in simulated time: the firmware's tick starts at reset, so a
  // PWM write's phase in the 50 ms period is the time since the sample it answers.
  std::vector<double> phase;
  for (const TraceEvent& e : Emulator::read_trace(trace))
    if (e.kind == "pwm" && e.t > 0.1) phase.push_back(1e3 * std::fmod(e.t, 0.05));
  ASSERT_GT(phase.size(), 100u);
  std::sort(phase.begin(), phase.end());
  std::printf(
      "[ measured ] tick-to-PWM delay (simulated ms): min %.1f, median %.1f, p90 %.1f, max %.1f "
      "over %zu commands\n",
      phase.front(), phase[phase.size() / 2], phase[phase.size() * 9 / 10], phase.back(),
      phase.size());
  std::remove(trace.c_str());
}

TEST(Fil, LinkSilenceDrivesPwmToZeroWithinThreeTicks) {
  REQUIRE_EMULATOR();
  const std::string trace = temp_path("silence");
  Emulator emu({"valve1", kSpeed, false, trace, {}});
  SerialLink link(config_for(emu));
  link.handshake();
  proto::SamplePayload s;
  for (int k = 0; k < 20; ++k) s = hold_one_tick(link, 5000);
  ASSERT_EQ(s.pwm, 5000);
  const uint32_t last_acked = s.tick;
  // Silence: 500 ms of simulated time pass without a command; then read the samples.
  emu.run_for(500);
  proto::Frame f;
  proto::SamplePayload zero;
  bool dropped = false;
  const auto deadline = SerialLink::Clock::now() + std::chrono::seconds(30);
  while (!dropped && link.next_frame(f, deadline) == LinkStatus::kOk) {
    if (proto::parse_sample(f, zero) != proto::kOk) continue;
    if (zero.pwm == 0)
      dropped = true;
    else
      EXPECT_FALSE(zero.flags & proto::kFlagLinkTimeout);
  }
  ASSERT_TRUE(dropped) << "the firmware kept driving the motor";
  EXPECT_TRUE(zero.flags & proto::kFlagLinkTimeout);
  // The acknowledged sample was the first tick after the last command: the third tick after
  // it is at most two samples later.
  EXPECT_LE(zero.tick - last_acked, proto::kWatchdogTicks - 1u);
  std::printf("[ measured ] PWM 0 in the sample %u ticks after the last acknowledged command\n",
              zero.tick - last_acked);
  emu.stop();
  // In simulated time: from the last byte received to the OCR3C write of 0.
  const auto ev = Emulator::read_trace(trace);
  double last_rx = -1.0, zero_at = -1.0;
  for (const TraceEvent& e : ev) {
    if (e.kind == "rx") last_rx = e.t;
  }
  for (const TraceEvent& e : ev) {
    if (e.kind == "pwm" && e.t > last_rx && e.value == 0.0) {
      zero_at = e.t;
      break;
    }
  }
  ASSERT_GT(last_rx, 0.0);
  ASSERT_GT(zero_at, 0.0) << "no PWM 0 write after the link went silent";
  const double dt = zero_at - last_rx;
  std::printf("[ measured ] PWM 0 written %.1f ms of simulated time after the last received byte\n",
              1e3 * dt);
  EXPECT_GT(dt, 0.100);              // at least two ticks held (the watchdog is not trigger-happy)
  EXPECT_LE(dt, 3 * 0.050 + 0.005);  // within three ticks (+ the tick's ADC sampling)
  std::remove(trace.c_str());
}

TEST(Fil, FirmwareClampsToItsEepromRange) {
  REQUIRE_EMULATOR();
  const std::string trace = temp_path("clamp");
  Emulator emu({"valve1", kSpeed, false, trace, {}});
  SerialLink link(config_for(emu));  // no host clamp on this path: the firmware's alone
  link.handshake();
  proto::SamplePayload s;
  for (int k = 0; k < 5; ++k) s = hold_one_tick(link, proto::kPwmScale);  // duty 1.0 asked
  EXPECT_EQ(s.pwm, 8000);                                                 // valve1's control_max
  EXPECT_TRUE(s.flags & proto::kFlagClamped);
  s = hold_one_tick(link, 4000);
  EXPECT_EQ(s.pwm, 4000);
  EXPECT_FALSE(s.flags & proto::kFlagClamped);
  hold_one_tick(link, 0);
  emu.stop();
  double max_duty = 0.0;
  for (const TraceEvent& e : Emulator::read_trace(trace))
    if (e.kind == "pwm") max_duty = std::max(max_duty, e.value);
  EXPECT_NEAR(max_duty, 0.8, 1e-9);  // OCR3C / ICR3 never exceeded the range
  std::remove(trace.c_str());
}

TEST(Fil, GarbageBurstIsSurvivedWithoutLosingTheEpisode) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  // Garbage on the firmware's transmit line at 3 s of simulated time (between frames) and
  // at 5.007 s (inside the sample frame sent 5.9-8.5 ms after the tick: it is lost)...
  Emulator emu({"valve1", kSpeed, false, "", {"--garbage", "3:64", "--garbage", "5.007:64"}});
  HardwareConfig h = config_for(emu);
  h.max_missed_samples = 60;  // a burst may cost a sample; a loaded machine a few more
  const EnvConfig task = step_task(0.5, 200);
  ValveEnv env(task, valve, std::make_unique<SerialValve>(h, valve));
  auto& sv = static_cast<SerialValve&>(env.backend());
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(3);
  Rng garbage(9);
  double final_error = 0.0;
  for (int k = 0; k < 200; ++k) {
    // ...and on the host's transmit line, in the middle of the episode.
    if (k == 60 || k == 120) {
      std::vector<uint8_t> junk(64);
      for (size_t i = 0; i < junk.size(); ++i)
        junk[i] = i % 5 == 0 ? proto::kStart : static_cast<uint8_t>(garbage.below(256));
      ASSERT_EQ(sv.link()->write_raw(junk.data(), junk.size()).status, LinkStatus::kOk);
    }
    StepResult r;
    try {
      r = env.step(pi.control(x));
    } catch (const BackendError& e) {
      FAIL() << "step " << k << ": " << e.what();
    }
    if (k >= 150) final_error += r.cost / 50;
    x = r.observation;
  }
  const uint32_t host_errors = sv.link()->decoder().frame_errors();
  const uint32_t host_garbage = sv.link()->decoder().errors(proto::kErrGarbage);
  const uint16_t firmware_errors = sv.last_sample().rx_errors;
  std::printf(
      "[ measured ] garbage bursts: host rejected %u frames (%s), firmware rejected %u "
      "frames; %llu samples missed; steady-state error %.4f\n",
      host_errors, sv.link()->error_summary().c_str(), firmware_errors,
      static_cast<unsigned long long>(sv.stats().missed), final_error);
  EXPECT_GT(host_garbage, 64u);  // both bursts reached the host's decoder...
  EXPECT_GE(sv.link()->decoder().errors(proto::kErrBadCrc), 1u);  // one split a sample...
  EXPECT_GE(sv.stats().missed, 1u);                               // ...which was missed...
  EXPECT_GT(firmware_errors, 0);  // ...and the host's bursts the firmware's
  EXPECT_LT(final_error, 0.03);   // the loop kept tracking
}

TEST(Fil, KilledEmulatorEndsTheEpisodeWithAClearError) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  Emulator emu({"valve1", kSpeed, false, "", {}});
  const EnvConfig task = step_task(0.5, 100);
  ValveEnv env(task, valve, std::make_unique<SerialValve>(config_for(emu), valve));
  auto& sv = static_cast<SerialValve&>(env.backend());
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(1);
  for (int k = 0; k < 30; ++k) x = env.step(pi.control(x)).observation;
  EXPECT_GT(sv.last_commanded_pwm(), 0.0);
  emu.stop(/*kill=*/true);
  std::string message;
  try {
    for (int k = 0; k < 5; ++k) x = env.step(pi.control(x)).observation;
  } catch (const BackendError& e) {
    message = e.what();
  }
  std::printf("[ measured ] error: %s\n", message.c_str());
  EXPECT_NE(message.find("serial link lost"), std::string::npos) << message;
  EXPECT_NE(message.find("bench valve1 on " + config_for(emu).port), std::string::npos) << message;
  EXPECT_NE(message.find("PWM 0"), std::string::npos) << message;
  EXPECT_EQ(sv.last_commanded_pwm(), 0.0);
  EXPECT_FALSE(sv.connected());
  // The next episode tries to reconnect and says why it cannot.
  EXPECT_THROW(env.reset(), BackendError);
}

// A board lost mid-run: the run's HDF5 log keeps every finished episode and stays readable;
// only the episode in flight is lost.
TEST(Fil, KilledEmulatorLeavesAReadableLog) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  Emulator emu({"valve1", kSpeed, false, "", {}});
  ValveEnv env(step_task(0.5, 30), valve, std::make_unique<SerialValve>(config_for(emu), valve));
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  const std::string path = temp_path("killed_run") + ".h5";
  std::string message;
  {
    RunLog log = RunLog::create(path, {"bench: killed\n", 1, "fil test"});
    int steps = 0;
    const PolicyFn policy = [&](const Observation& x) {
      if (++steps == 45) emu.stop(/*kill=*/true);  // in the second episode
      return pi.control(x);
    };
    try {
      evaluate(env, policy, 3, 1, &log);
    } catch (const BackendError& e) {
      message = e.what();
    }
  }
  EXPECT_NE(message.find("PWM 0"), std::string::npos) << message;
  EXPECT_EQ(read_column(path, "tables/episodes/episode"), (std::vector<double>{0}));
  EXPECT_EQ(read_column(path, "steps/angle").size(), 30u);
  EXPECT_EQ(read_string_dataset(path, "config"), "bench: killed\n");
}

TEST(Fil, StalledFirmwareTimesOutAndPwmZeroIsCommanded) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  const std::string trace = temp_path("stall");
  Emulator emu({"valve1", kSpeed, false, trace, {}});
  HardwareConfig h = config_for(emu);
  // The host's own timeout is wall time: long enough that a loaded machine never reaches it
  // before the stall, short enough to wait for once.
  h.sample_timeout_ms = 2000;
  const EnvConfig task = step_task(0.4, 100);
  ValveEnv env(task, valve, std::make_unique<SerialValve>(h, valve));
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(1);
  for (int k = 0; k < 30; ++k) x = env.step(pi.control(x)).observation;
  emu.signal(SIGSTOP);  // the board hangs: no more samples
  std::string message;
  try {
    env.step(pi.control(x));
  } catch (const BackendError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("no sample within 2000 ms"), std::string::npos) << message;
  EXPECT_NE(message.find("PWM 0 commanded"), std::string::npos) << message;
  emu.signal(SIGCONT);
  // 100 ms of simulated time for the host's PWM 0, waiting for the emulator to say it has run
  // them (a wall-clock sleep was not enough for a resumed emulator on a loaded machine).
  emu.run_for(100);
  emu.stop();
  // The host's PWM 0 reached the firmware at once, well before its watchdog would have.
  const auto ev = Emulator::read_trace(trace);
  double last_drive = -1.0, zero_at = -1.0;
  for (const TraceEvent& e : ev)
    if (e.kind == "pwm" && e.value > 0.0) last_drive = e.t;
  for (const TraceEvent& e : ev)
    if (e.kind == "pwm" && e.t > last_drive && e.value == 0.0) {
      zero_at = e.t;
      break;
    }
  ASSERT_GT(zero_at, 0.0);
  std::printf(
      "[ measured ] stalled board: PWM 0 applied %.1f ms (simulated) after the last drive\n",
      1e3 * (zero_at - last_drive));
  EXPECT_LT(zero_at - last_drive, 0.060);  // the watchdog would take >= 100 ms
  std::remove(trace.c_str());
}

TEST(Fil, HostTooLateForTheWatchdogEndsTheEpisode) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  Emulator emu({"valve1", kSpeed, false, "", {}});
  HardwareConfig h = config_for(emu);
  h.max_missed_samples = 1000;  // so that the firmware's own verdict is what ends it
  const EnvConfig task = step_task(0.5, 100);
  ValveEnv env(task, valve, std::make_unique<SerialValve>(h, valve));
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(2);
  for (int k = 0; k < 20; ++k) x = env.step(pi.control(x)).observation;
  // A host stalled for 1 s of simulated time (a long gradient step, say): the firmware's
  // watchdog drops the PWM, and the samples say so.
  emu.run_for(1000);
  std::string message;
  try {
    env.step(pi.control(x));
  } catch (const BackendError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("link watchdog tripped"), std::string::npos) << message;
  // The next episode resumes the link.
  EXPECT_NO_THROW(env.reset());
}

TEST(Fil, HungFirmwareIsResetByTheAvrWatchdog) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  const std::string trace = temp_path("hang");
  // At 3 s of simulated time the firmware's tick stops being serviced, as in a hung main
  // loop: nothing resets the AVR watchdog any more.
  Emulator emu({"valve1", kSpeed, false, trace, {"--hang-at", "3"}});
  HardwareConfig h = config_for(emu);
  // Longer than the AVR watchdog (250 ms of simulated time, run at full speed while no
  // sample waits for the host): the host sees the board come back rather than timing out.
  const EnvConfig task = step_task(0.5, 100);
  ValveEnv env(task, valve, std::make_unique<SerialValve>(h, valve));
  const PiGuide pi({valve.paper.r0, valve.paper.r1}, valve.control_range());
  Observation x = env.reset(5);
  std::string message;
  int steps = 0;
  try {
    for (; steps < 100; ++steps) x = env.step(pi.control(x)).observation;
  } catch (const BackendError& e) {
    message = e.what();
  }
  std::printf("[ measured ] hung firmware, step %d: %s\n", steps, message.c_str());
  EXPECT_LT(steps, 100);
  EXPECT_NE(message.find("the firmware restarted (tick went from"), std::string::npos) << message;
  // The board came back with its EEPROM settings: the next episode runs.
  auto& sv = static_cast<SerialValve&>(env.backend());
  ASSERT_NO_THROW(x = env.reset());
  EXPECT_TRUE(sv.firmware_info().flags & proto::kFlagWatchdogReset);  // reported on reconnect
  for (int k = 0; k < 20; ++k) ASSERT_NO_THROW(x = env.step(pi.control(x)).observation);
  emu.stop();
  double hang = -1.0, reset = -1.0, zero_after_hang = -1.0;
  for (const TraceEvent& e : Emulator::read_trace(trace)) {
    if (e.kind == "hang") hang = e.t;
    if (e.kind == "reset") reset = e.t;
    if (e.kind == "pwm" && hang > 0.0 && zero_after_hang < 0.0 && e.value == 0.0)
      zero_after_hang = e.t;
  }
  ASSERT_GT(hang, 0.0);
  ASSERT_GT(reset, hang);
  std::printf("[ measured ] AVR watchdog reset %.1f ms after the hang; PWM 0 %.1f ms after it\n",
              1e3 * (reset - hang), 1e3 * (zero_after_hang - hang));
  EXPECT_LE(reset - hang, 0.050 + 0.250 + 0.010);  // last wdt_reset at a tick + 250 ms
  EXPECT_LE(zero_after_hang - hang, 0.310);
  std::remove(trace.c_str());
}

TEST(Fil, FreshBoardIsRefusedUntilSetUp) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  Emulator emu({"valve1", kSpeed, /*blank_eeprom=*/true, "", {}});
  const HardwareConfig h = config_for(emu);
  try {
    SerialValve v(h, valve);
    FAIL() << "a board without settings was accepted";
  } catch (const BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("no settings in EEPROM"), std::string::npos) << e.what();
  }
  {
    // What `valverl board setup` does, through the same pty.
    SerialLink link(h);
    const proto::InfoPayload before = link.handshake();
    EXPECT_TRUE(before.flags & proto::kFlagDefaults);
    EXPECT_EQ(before.pwm_max, 0);
    write_range(link, valve);
    const CalibrationReport cal = measure_calibration(link, valve, 1.0);
    std::printf("[ measured ] calibration: raw at rest %u (std %.1f), at the stop %u (std %.1f)\n",
                cal.calibration.raw_rest, cal.rest_std, cal.calibration.raw_stop, cal.stop_std);
    // The emulated sensor gives 4.5 V at rest and 0.5 V at the stop: 920 and 102 LSB x 16.
    EXPECT_NEAR(cal.calibration.raw_rest, 14720, 48);
    EXPECT_NEAR(cal.calibration.raw_stop, 1632, 48);
    const proto::InfoPayload after = write_calibration(link, cal.calibration);
    EXPECT_FALSE(after.flags & proto::kFlagDefaults);
  }
  SerialValve v(h, valve);
  Rng rng(1);
  v.begin_episode(rng);
  ValveSample s;
  for (int k = 0; k < 10; ++k) s = v.apply(0.0, rng);
  EXPECT_NEAR(s.angle, 1.0, 0.02);
  for (int k = 0; k < 30; ++k) s = v.apply(valve.control_max, rng);
  EXPECT_NEAR(s.angle, 0.0, 0.02);
  EXPECT_NEAR(s.applied_pwm, valve.control_max, 1e-3);
}

TEST(Fil, HardwareEnvFromYaml) {
  REQUIRE_EMULATOR();
  Emulator emu({"valve1", kSpeed, false, "", {}});
  const YAML::Node node = YAML::Load(
      "{type: hardware, valve: valve1, episode_steps: 20, settle_steps: 5, "
      "hardware: {port: " +
      emu.pty() + ", " + kLoadedTimeouts + "}}");
  const EnvConfig c = read_config<EnvConfig>(node, "exp.yaml", "env");
  std::unique_ptr<Env> env = make_env(c, "exp.yaml");
  EXPECT_EQ(env->name(), "bench valve1 on " + emu.pty());
  EXPECT_DOUBLE_EQ(env->period_s(), 0.05);
  Observation x = env->reset(4);
  StepResult r;
  for (int k = 0; k < 20; ++k) r = env->step(0.3);
  EXPECT_TRUE(r.truncated);
  EXPECT_NEAR(r.info.applied_control[0], 0.3, 1e-3);
  EXPECT_LT(r.observation[valve_obs::kAngle], 0.95);  // the plate moved
}

// The flat form `env: {type: hardware, port: ..., valve: ...}` names the same bench.
TEST(Fil, HardwareEnvFromFlatYaml) {
  REQUIRE_EMULATOR();
  Emulator emu({"valve1", kSpeed, false, "", {}});
  const YAML::Node node = YAML::Load(
      "{type: hardware, port: " + emu.pty() +
      ", valve: valve1, episode_steps: 5, settle_steps: 2, hardware: {" + kLoadedTimeouts + "}}");
  const EnvConfig c = read_config<EnvConfig>(node, "exp.yaml", "env");
  std::unique_ptr<Env> env = make_env(c, "exp.yaml");
  EXPECT_EQ(env->name(), "bench valve1 on " + emu.pty());
  env->reset(1);
  EXPECT_NEAR(env->step(0.2).info.applied_control[0], 0.2, 1e-3);
}

// The paper's identification (section III-A) on the emulated bench and on the simulator: a
// PRBS around an operating point, an ARX fit. firmware_core.h explains why the delay between
// a sample and the PWM it causes makes |b2| > |b1|. The firmware and the line take 6.9 ms of
// it (lockstep: this host's own time is not counted); the emulator adds 13 ms on the
// host-to-board bytes (the paper's USB link and Python host) so the whole delay is valve1's
// modelled latency_s (19.8 ms).
TEST(Fil, ArxIdentifiedOnTheEmulatedBench) {
  REQUIRE_EMULATOR();
  const ValveParams valve = load_valve("valve1");
  const std::string trace = temp_path("arx");
  Emulator emu({"valve1", kSpeed, false, trace, {"--link-delay-ms", "13"}});
  PrbsConfig p;
  p.bits = 9;
  p.length = 300;  // 15 s
  const std::vector<double> u = prbs(p);
  auto identify = [&](ValveBackend& b) {
    Rng rng(3);
    b.begin_episode(rng);
    for (int k = 0; k < 40; ++k) b.apply(p.centre, rng);  // settle at the operating point
    std::vector<double> angle, control;
    for (double uk : u) {
      control.push_back(uk);
      angle.push_back(b.apply(uk, rng).angle);
    }
    // angle[t] follows control[t]: align as fit_arx expects (angle[t] after control[t-1]).
    angle.insert(angle.begin(), angle.front());
    control.push_back(control.back());
    return fit_arx(angle, control);
  };
  SerialValve bench(config_for(emu), valve);
  SimulatedValve sim(valve);
  const ArxModel on_bench = identify(bench);
  const ArxModel on_sim = identify(sim);
  std::printf(
      "[ measured ] ARX on the emulated bench: a %.3f b1 %.3f b2 %.3f (rmse %.4f, %llu missed)\n",
      on_bench.a, on_bench.b1, on_bench.b2, on_bench.rmse,
      static_cast<unsigned long long>(bench.stats().missed));
  std::printf(
      "[ measured ] ARX on the simulator:      a %.3f b1 %.3f b2 %.3f (rmse %.4f); paper a %.2f "
      "b1 %.2f b2 %.2f\n",
      on_sim.a, on_sim.b1, on_sim.b2, on_sim.rmse, valve.paper.a, valve.paper.b1, valve.paper.b2);
  emu.stop();
  std::vector<double> phase;
  for (const TraceEvent& e : Emulator::read_trace(trace))
    if (e.kind == "pwm" && e.t > 0.1) phase.push_back(1e3 * std::fmod(e.t, 0.05));
  std::sort(phase.begin(), phase.end());
  ASSERT_GT(phase.size(), 100u);
  std::printf("[ measured ] tick-to-PWM delay with the 13 ms link delay: median %.1f ms\n",
              phase[phase.size() / 2]);
  std::remove(trace.c_str());
  // A missed tick holds one command for two periods: one in 300 barely moves the fit, but
  // more would mean the loop was not the one modelled.
  EXPECT_LE(bench.stats().missed, 2u);
  EXPECT_GT(std::abs(on_bench.b2), std::abs(on_bench.b1));  // the paper's signature
  EXPECT_NEAR(on_bench.a, on_sim.a, 0.05);
  EXPECT_NEAR(on_bench.b1, on_sim.b1, 0.05);
  EXPECT_NEAR(on_bench.b2, on_sim.b2, 0.05);
}

int run_command(std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  return commands().at(args[0]).run(static_cast<int>(argv.size()), argv.data());
}

TEST(Fil, BenchCommandSetsUpAFreshBoard) {
  REQUIRE_EMULATOR();
  Emulator emu({"valve1", kSpeed, /*blank_eeprom=*/true, "", {}});
  EXPECT_EQ(run_command({"board", "info", "--port", emu.pty(), "--boot-timeout-ms", "30000"}), 0);
  EXPECT_THROW(SerialValve(config_for(emu), load_valve("valve1")), BackendError);
  EXPECT_EQ(run_command({"board", "setup", "--port", emu.pty(), "--valve", "valve1", "--hold",
                         "0.5", "--boot-timeout-ms", "30000", "--sample-timeout-ms", "30000"}),
            0);
  SerialValve v(config_for(emu), load_valve("valve1"));  // accepted now
  EXPECT_EQ(v.firmware_info().pwm_max, 8000);
  EXPECT_NEAR(v.firmware_info().raw_rest, 14720, 48);
  EXPECT_THROW(run_command({"board", "dance", "--port", emu.pty()}), ConfigError);
}

}  // namespace
}  // namespace valverl
