// `valverl board`: set up and inspect a bench board (or the emulator) over its serial link.
//
//   valverl board info    --port /dev/ttyACM0              firmware version, range, calibration
//   valverl board setup   --port /dev/ttyACM0 --valve valve1  store the range, calibrate the sensor
//   valverl board monitor --port /dev/ttyACM0 --seconds 5  print samples (sends no command:
//                                                           the firmware holds PWM 0)
//   valverl board upload-policy RUN_DIR --port /dev/ttyACM0  export the run's actor and store
//                                                           it in the board's flash
//   valverl board run --port /dev/ttyACM0 --schedule 5s     episodes on the board's own policy
//                                                           (the host sends references, logs)
//   valverl board record --port /dev/ttyACM0 --valve valve1 --experiment prbs --out LOG.h5
//                                                           the paper's experiments from the
//                                                           host, as a run log for valverl fit
#include <fmt/format.h>

#include <cstdio>
#include <cxxopts.hpp>
#include <filesystem>
#include <memory>
#include <string>

#include "agents/guides/pi_guide.h"
#include "cli/cli_common.h"
#include "cli/command.h"
#include "envs/fitting.h"
#include "envs/procedures.h"
#include "envs/valve_params.h"
#include "export/policy_export.h"
#include "hardware/bench_setup.h"
#include "hardware/onboard.h"
#include "hardware/serial_valve.h"

namespace valverl {
namespace {

void print_info(const proto::InfoPayload& i) {
  std::printf("protocol version %u, tick %u ms\n", i.version, i.period_ms);
  std::printf("control range [%.4f, %.4f] (EEPROM)\n", proto::pwm_duty(i.pwm_min),
              proto::pwm_duty(i.pwm_max));
  std::printf("calibration: raw %u at rest (angle 1), raw %u at the stop (angle 0)\n", i.raw_rest,
              i.raw_stop);
  std::printf("flags 0x%02x%s%s\n", i.flags,
              (i.flags & proto::kFlagDefaults) ? " (no settings: run setup)" : "",
              (i.flags & proto::kFlagWatchdogReset) ? " (reset by the AVR watchdog)" : "");
  std::printf("mode %s\n", i.mode == proto::kModeOnboard ? "on-board" : "host");
  std::printf("%s\n", describe_model(i).c_str());
  std::printf("fallback PI %s\n", i.pi_configured ? "configured (EEPROM)" : "none");
}

// The tracking experiment: from rest, the valve's PI on held references. The host runs it
// through PiGuide, the PI of eq. (1) every other command runs, with the gains `board setup`
// stores as the on-board fallback: the host must send each tick's PWM itself, since a log for
// a fit holds what the host commanded, tick by tick (the board's own fallback PI runs only
// when the host is silent, in on-board mode).
constexpr double kRecordReferences[] = {0.8, 0.5, 0.3, 0.65, 0.2, 0.9, 0.4};
constexpr int kRecordHold = 100;  // samples per reference (5 s)

std::vector<LoggedSample> record_steps(ValveBackend& valve, const PiGuide& pi,
                                       const ControlRange& pi_range, Rng& rng) {
  RecordingValve rec(valve);
  valve.begin_episode(rng);
  double angle = 1.0;
  for (int k = 0; k < kFitWarmupSamples; ++k) angle = rec.apply(0.0, rng).angle;
  // The observation eq. (1) reads: [alpha_ref, alpha_{t-1}, alpha_t, u_{t-1}] (PiLayout's
  // default, the valve env's layout).
  Observation x = {0.0, angle, angle, pi_range.clamp(0.0)};
  for (double ref : kRecordReferences)
    for (int k = 0; k < kRecordHold; ++k) {
      x[0] = ref;
      const double u = pi.control(x);
      x[1] = x[2];
      x[2] = rec.apply(u, rng).angle;
      x[3] = u;
    }
  valve.rest();
  // The warm-up at PWM 0 is part of the log: the replay starts at rest like the run.
  return rec.take();
}

int record(const cxxopts::ParseResult& args, const HardwareConfig& h, int argc, char** argv) {
  std::string source;
  const EnvConfig env = env_config_from_options(args, &source);
  const ValveParams valve = load_valve(env.valve);
  if (!args.count("experiment"))
    throw ConfigError("record: --experiment prbs|staircase|steps is required");
  if (!args.count("out")) throw ConfigError("record: --out LOG.h5 is required");
  const std::string experiment = args["experiment"].as<std::string>();
  if (experiment != "prbs" && experiment != "staircase" && experiment != "steps")
    throw ConfigError("--experiment: '" + experiment + "' is not one of prbs, staircase, steps");
  const int repeats = args["repeats"].as<int>();
  if (repeats < 1 || repeats > 100)
    throw ConfigError("--repeats: value " + std::to_string(repeats) + " is out of range [1, 100]");
  const uint64_t seed = args["seed"].as<uint64_t>();
  // A log for a fit must hold every tick: a late host leaves the last PWM on for a tick the log
  // would not show, shifting the replay, so one missed sample fails the recording instead.
  HardwareConfig strict = h;
  strict.max_missed_samples = 0;
  SerialValve board(strict, valve);
  RecordingValve rec(board);
  const PiGuide pi({valve.preset_r0(), valve.preset_r1()}, valve.control_range());
  YAML::Node resolved;
  resolved["command"] = "board record";
  resolved["experiment"] = experiment;
  resolved["valve"] = env.valve;
  resolved["port"] = h.port;
  resolved["repeats"] = repeats;
  IdentificationConfig id;
  StaircaseConfig stair;
  stair.repeats = 1;  // one trial per log episode, each from rest
  stair.pwm_max = std::min(valve.control_max, valve.paper.pwm_max + 0.10);
  if (experiment == "prbs") resolved["identification"] = to_yaml(id);
  if (experiment == "staircase") resolved["staircase"] = to_yaml(stair);
  if (experiment == "steps") {
    YAML::Node t;
    t["pi_r0"] = pi.gains().r0;
    t["pi_r1"] = pi.gains().r1;
    t["pi_gains"] = valve.pi.set() ? "the valve's own (pi:)" : "the paper's (paper:)";
    for (double ref : kRecordReferences) t["references"].push_back(ref);
    t["hold_samples"] = kRecordHold;
    t["warmup_samples"] = kFitWarmupSamples;
    resolved["tracking"] = t;
  }
  // Written under another name and renamed when every episode is in: a recording the link or
  // the board cut short never takes the place of the log that was asked for, and says so.
  const std::string out = args["out"].as<std::string>();
  const std::string partial = out + ".partial";
  auto log = std::make_unique<RunLog>(
      RunLog::create(partial, {yaml_to_string(resolved), seed, command_line(argc, argv)}));
  mark_valve_log(*log, experiment, experiment == "prbs" ? id.rest_samples + id.settle_samples : 0);
  auto progress = [&](int done) {
    log->set_attribute("recording",
                       fmt::format("incomplete: {} of {} episode(s) recorded", done, repeats));
    log->flush();
  };
  progress(0);
  Rng rng(seed);
  int k = 0;
  try {
    for (; k < repeats; ++k) {
      Row summary = {{"episode", double(k)}};
      std::vector<LoggedSample> samples;
      if (experiment == "prbs") {
        const IdentificationResult res = run_identification(rec, rng, id);
        board.rest();
        samples = rec.take();
        summary.push_back({"a", res.model.a});
        summary.push_back({"b1", res.model.b1});
        summary.push_back({"b2", res.model.b2});
        std::printf("PRBS %d: a %.4f   b1 %.4f   b2 %.4f\n", k, res.model.a, res.model.b1,
                    res.model.b2);
      } else if (experiment == "staircase") {
        const StaircaseResult res = run_staircase(rec, rng, stair);
        board.rest();
        samples = rec.take();
        summary.push_back({"closing_pwm", res.closing_pwm});
        std::printf("staircase %d: closing PWM %.2f, largest gap %.3f\n", k, res.closing_pwm,
                    res.max_gap);
      } else {
        samples = record_steps(board, pi, valve.control_range(), rng);
        std::printf("tracking %d: %zu samples under the PI r0 %.3f r1 %.3f\n", k, samples.size(),
                    pi.gains().r0, pi.gains().r1);
      }
      write_log_episode(*log, k, samples, board.period_s(), summary);
      progress(k + 1);
      // A bench recording runs for minutes: each episode is reported as it ends, also when
      // stdout is a pipe.
      std::fflush(stdout);
    }
  } catch (const std::exception&) {
    log->flush();
    log.reset();
    std::fprintf(stderr,
                 "valverl board record: stopped in episode %d of %d; the %d complete episode(s) "
                 "are in %s (marked incomplete), %s was not written\n",
                 k + 1, repeats, k, partial.c_str(), out.c_str());
    throw;
  }
  log->set_attribute("recording", "complete");
  log.reset();  // closed before it takes the name asked for
  std::filesystem::rename(partial, out);
  std::printf("wrote %s (%d episode(s), experiment %s)\n", out.c_str(), repeats,
              experiment.c_str());
  return 0;
}

int run_board(int argc, char** argv) {
  cxxopts::Options opts(
      "valverl board",
      "Set up and inspect a bench board: info | setup | monitor | upload-policy RUN_DIR | run | "
      "record");
  add_env_options(opts);
  opts.add_options()("action", "info, setup, monitor, upload-policy or run",
                     cxxopts::value<std::string>())("run_dir", "the run directory (upload-policy)",
                                                    cxxopts::value<std::string>())(
      "no-pi", "setup: store no fallback PI (on-board mode without a model then holds PWM 0)")(
      "episodes", "run: episodes", cxxopts::value<int>()->default_value("1"))(
      "seed", "run: the same seed as `valverl eval` gives the same references",
      cxxopts::value<uint64_t>()->default_value("0"))(
      "out", "run, record: HDF5 file for the per-step log", cxxopts::value<std::string>())(
      "json", "run, upload-policy: one JSON object on stdout")(
      "experiment", "record: prbs (section III-A), staircase (II-B) or steps (the PI tracking)",
      cxxopts::value<std::string>())("repeats", "record: trials, one log episode each",
                                     cxxopts::value<int>()->default_value("1"))(
      "port", "serial device (or the emulator's pty)",
      cxxopts::value<std::string>()->default_value("/dev/ttyACM0"))(
      "baud", "serial rate", cxxopts::value<int>()->default_value("115200"))(
      "sample-timeout-ms", "wait for a sample or an answer",
      cxxopts::value<int>()->default_value("200"))(
      "boot-timeout-ms", "wait for the firmware after opening the port (the Mega resets)",
      cxxopts::value<int>()->default_value("3000"))(
      "hold", "seconds at each stop while calibrating (setup)",
      cxxopts::value<double>()->default_value("1.5"))(
      "seconds", "how long to print samples (monitor)",
      cxxopts::value<double>()->default_value("5"))("h,help", "this help");
  opts.parse_positional({"action", "run_dir"});
  opts.positional_help("info|setup|monitor|upload-policy RUN_DIR|run");
  const auto args = opts.parse(argc, argv);
  if (args.count("help") || !args.count("action")) {
    std::printf("%s\n", opts.help().c_str());
    return args.count("help") ? 0 : 2;
  }
  HardwareConfig h;
  h.port = args["port"].as<std::string>();
  h.baud = args["baud"].as<int>();
  h.sample_timeout_ms = args["sample-timeout-ms"].as<int>();
  h.boot_timeout_ms = args["boot-timeout-ms"].as<int>();
  if (!supported_baud(h.baud))
    throw ConfigError("--baud: " + std::to_string(h.baud) + " is not a termios rate");
  const std::string action = args["action"].as<std::string>();
  if (action == "record") return record(args, h, argc, argv);
  if (action == "run") {
    std::string source;
    const EnvConfig env = env_config_from_options(args, &source);
    const ValveParams valve = load_valve(env.valve);
    OnboardBench bench(h, valve);
    std::unique_ptr<RunLog> log;
    if (args.count("out"))
      log = std::make_unique<RunLog>(RunLog::create(
          args["out"].as<std::string>(),
          {yaml_to_string(to_yaml(env)), args["seed"].as<uint64_t>(), command_line(argc, argv)}));
    uint8_t flags = 0;
    uint64_t pi_ticks = 0;
    const EvalResult e =
        evaluate_onboard(bench, env, valve, args["episodes"].as<int>(), args["seed"].as<uint64_t>(),
                         log.get(), &flags, &pi_ticks);
    if (log) log->flush();
    const nlohmann::json j = {
        {"valve", valve.name},
        {"controller", "on-board: " + describe_model(bench.info())},
        {"schedule", env.schedule},
        {"episodes", e.episodes},
        {"steps", e.steps},
        {"mse", e.mse},
        {"l2", e.l2},
        {"mean_cost", e.mean_cost},
        {"fallback", (flags & (proto::kOnboardFallback | proto::kOnboardNoController)) != 0},
        {"stale", (flags & proto::kOnboardStale) != 0},
        {"pi_ticks", pi_ticks}};
    if (args.count("json")) {
      print_json(j);
    } else {
      std::printf("on-board: %s\n", describe_model(bench.info()).c_str());
      std::printf("mse %.6f   l2 %.4f   mean_cost %.5f   (%d episodes, %lld steps)%s\n", e.mse,
                  e.l2, e.mean_cost, e.episodes, static_cast<long long>(e.steps),
                  (flags & proto::kOnboardStale) ? "   reference went stale" : "");
      if (bench.info().model_kind & policy::kAssuredKind)
        std::printf("the model's decision module gave %llu of %lld ticks to its PI\n",
                    static_cast<unsigned long long>(pi_ticks), static_cast<long long>(e.steps));
    }
    return 0;
  }
  SerialLink link(h);
  const proto::InfoPayload info = link.handshake();
  if (action == "info") {
    print_info(info);
    return 0;
  }
  if (action == "setup") {
    const ValveParams valve = load_valve(args["valve"].as<std::string>());
    write_range(link, valve);
    std::printf("stored control range [%.4f, %.4f] of %s\n", valve.control_min, valve.control_max,
                valve.name.c_str());
    proto::PiPayload pi;
    if (!args.count("no-pi")) {
      const policy::PiGains g = policy::quantise_pi(valve.preset_r0(), valve.preset_r1());
      pi = {g.r0q, g.r1q, g.shift};
      std::printf("stored the fallback PI of on-board mode: %s r0 %.3f, r1 %.3f\n",
                  valve.pi.set() ? "the valve's own" : "the paper's", valve.preset_r0(),
                  valve.preset_r1());
    }
    write_pi(link, pi);
    std::printf("calibrating: PWM 0 (rest), then PWM %.3f (driven stop), %.1f s each...\n",
                valve.control_max, args["hold"].as<double>());
    const CalibrationReport cal = measure_calibration(link, valve, args["hold"].as<double>());
    std::printf("raw at rest %u (std %.1f), at the stop %u (std %.1f)\n", cal.calibration.raw_rest,
                cal.rest_std, cal.calibration.raw_stop, cal.stop_std);
    print_info(write_calibration(link, cal.calibration));
    return 0;
  }
  if (action == "monitor") {
    const auto end =
        SerialLink::Clock::now() + std::chrono::duration_cast<SerialLink::Clock::duration>(
                                       std::chrono::duration<double>(args["seconds"].as<double>()));
    std::printf("tick raw angle pwm current_raw flags rx_errors\n");
    proto::Frame f;
    while (link.next_frame(f, end) == LinkStatus::kOk) {
      proto::SamplePayload s;
      if (proto::parse_sample(f, s) != proto::kOk) continue;
      std::printf("%u %u %.4f %.4f %u 0x%02x %u\n", s.tick, s.raw, proto::angle_value(s.angle),
                  proto::pwm_duty(s.pwm), s.current_raw, s.flags, s.rx_errors);
    }
    std::printf("host decoder: %s\n", link.error_summary().c_str());
    return 0;
  }
  if (action == "upload-policy") {
    if (!args.count("run_dir")) throw ConfigError("upload-policy needs a RUN_DIR");
    const TrainedActor actor = read_trained_actor(args["run_dir"].as<std::string>());
    const ExportReport ex = export_avr(actor);
    const UploadReport up = upload_model(link, ex.model);
    if (args.count("json")) {
      print_json({{"run_dir", actor.run_dir},
                  {"actor", actor.describe()},
                  {"bytes", ex.model.size()},
                  {"crc", ex.crc},
                  {"chunks", up.chunks},
                  {"seconds", up.seconds},
                  {"max_control_error", ex.max_control_error},
                  {"model_status", up.info.model_status}});
    } else {
      std::printf("%s: %s, %zu bytes, CRC 0x%04x\n", actor.run_dir.c_str(),
                  actor.describe().c_str(), ex.model.size(), ex.crc);
      std::printf("uploaded in %d chunks, %.2f s; the board: %s\n", up.chunks, up.seconds,
                  describe_model(up.info).c_str());
    }
    return 0;
  }
  throw ConfigError("unknown board action '" + action +
                    "' (info, setup, monitor, upload-policy, run, record)");
}

}  // namespace

VALVERL_COMMAND(
    board, "Set up and inspect a bench board (info, setup, monitor, upload-policy, run, record)",
    run_board);

}  // namespace valverl
