// valverl export RUN_DIR --target avr --out FILE: a trained actor as the board's fixed-point
// model (firmware/logic/policy.h), written to FILE for `valverl board upload-policy` or for
// avrdude (--hex: Intel HEX at the model region's flash address).
#include <cstdio>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "export/policy_export.h"

namespace valverl {
namespace {

int run_export(int argc, char** argv) {
  cxxopts::Options options("valverl export",
                           "Export a trained actor (td3, pirl) as the board's fixed-point model");
  options.add_options()("run_dir", "run directory (valverl train --out)",
                        cxxopts::value<std::string>())(
      "target", "avr: the ATmega2560 firmware's format",
      cxxopts::value<std::string>()->default_value("avr"))("out", "model file",
                                                           cxxopts::value<std::string>())(
      "hex", "also write this Intel HEX file for avrdude (the model region at flash 0x8000)",
      cxxopts::value<std::string>())("json", "one JSON object on stdout");
  options.parse_positional({"run_dir"});
  options.positional_help("RUN_DIR");
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("run_dir")) throw ConfigError("export: RUN_DIR is required");
  if (!r.count("out")) throw ConfigError("export: --out FILE is required");
  const std::string target = r["target"].as<std::string>();
  if (target != "avr") throw ConfigError("--target: '" + target + "' (the only target is avr)");
  const TrainedActor actor = read_trained_actor(r["run_dir"].as<std::string>());
  const ExportReport e = export_avr(actor);
  write_file(r["out"].as<std::string>(), e.model);
  if (r.count("hex")) {
    const std::string hex = intel_hex(e.model, 0x8000);
    write_file(r["hex"].as<std::string>(), std::vector<uint8_t>(hex.begin(), hex.end()));
  }
  const nlohmann::json j = {{"run_dir", actor.run_dir},
                            {"actor", actor.describe()},
                            {"out", r["out"].as<std::string>()},
                            {"bytes", e.model.size()},
                            {"parameters", e.parameters},
                            {"crc", e.crc},
                            {"max_control_error", e.max_control_error},
                            {"calibration_points", e.calibration_points}};
  if (r.count("json")) {
    print_json(j);
  } else {
    std::printf("%s -> %s: %s, %d parameters, %zu bytes, CRC 0x%04x\n", actor.run_dir.c_str(),
                r["out"].as<std::string>().c_str(), actor.describe().c_str(), e.parameters,
                e.model.size(), e.crc);
    std::printf("fixed point vs float over %d observations of the box: max |du| %.5f PWM\n",
                e.calibration_points, e.max_control_error);
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(export, "Export a trained actor as the board's fixed-point model (--target avr)",
                run_export);
}  // namespace valverl
