// `valverl board`: set up and inspect a bench board (or the emulator) over its serial link.
//
//   valverl board info    --port /dev/ttyACM0              firmware version, range, calibration
//   valverl board setup   --port /dev/ttyACM0 --valve valve1  store the range, calibrate the sensor
//   valverl board monitor --port /dev/ttyACM0 --seconds 5  print samples (sends no command:
//                                                           the firmware holds PWM 0)
#include <cstdio>
#include <cxxopts.hpp>
#include <string>

#include "envs/valve_params.h"
#include "experiments/src/command.h"
#include "hardware/bench_setup.h"
#include "hardware/serial_valve.h"

namespace valverl {
namespace {

void print_info(const proto::InfoPayload& i) {
  std::printf("protocol version %u, tick %u ms\n", i.version, i.period_ms);
  std::printf("control range [%.4f, %.4f] (EEPROM)\n", i.pwm_min / double(proto::kPwmScale),
              i.pwm_max / double(proto::kPwmScale));
  std::printf("calibration: raw %u at rest (angle 1), raw %u at the stop (angle 0)\n", i.raw_rest,
              i.raw_stop);
  std::printf("flags 0x%02x%s%s\n", i.flags,
              (i.flags & proto::kFlagDefaults) ? " (no settings: run setup)" : "",
              (i.flags & proto::kFlagWatchdogReset) ? " (reset by the AVR watchdog)" : "");
}

int run_board(int argc, char** argv) {
  cxxopts::Options opts("valverl board",
                        "Set up and inspect a bench board: info | setup | monitor");
  opts.add_options()("action", "info, setup or monitor", cxxopts::value<std::string>())(
      "port", "serial device (or the emulator's pty)",
      cxxopts::value<std::string>()->default_value("/dev/ttyACM0"))(
      "baud", "serial rate", cxxopts::value<int>()->default_value("115200"))(
      "valve", "valve whose range is stored (setup)",
      cxxopts::value<std::string>()->default_value("valve1"))(
      "hold", "seconds at each stop while calibrating (setup)",
      cxxopts::value<double>()->default_value("1.5"))(
      "seconds", "how long to print samples (monitor)",
      cxxopts::value<double>()->default_value("5"))("h,help", "this help");
  opts.parse_positional({"action"});
  opts.positional_help("info|setup|monitor");
  const auto args = opts.parse(argc, argv);
  if (args.count("help") || !args.count("action")) {
    std::printf("%s\n", opts.help().c_str());
    return args.count("help") ? 0 : 2;
  }
  HardwareConfig h;
  h.port = args["port"].as<std::string>();
  h.baud = args["baud"].as<int>();
  if (!supported_baud(h.baud))
    throw ConfigError("--baud: " + std::to_string(h.baud) + " is not a termios rate");
  const std::string action = args["action"].as<std::string>();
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
      std::printf("%u %u %.4f %.4f %u 0x%02x %u\n", s.tick, s.raw,
                  s.angle / double(proto::kAngleScale), s.pwm / double(proto::kPwmScale),
                  s.current_raw, s.flags, s.rx_errors);
    }
    std::printf("host decoder: %s\n", link.error_summary().c_str());
    return 0;
  }
  throw ConfigError("unknown bench action '" + action + "' (info, setup, monitor)");
}

}  // namespace

VALVERL_COMMAND(board, "Set up and inspect a bench board over its serial link (info, setup, monitor)", run_board);

}  // namespace valverl
