// valverl report: a self-contained Markdown report of a sweep directory (study/report.h).
// --readme FILE replaces the block between FILE's results markers with the report's summary.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/process_pool.h"
#include "study/report.h"
#include "study/study_stats.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

int run_report(int argc, char** argv) {
  cxxopts::Options options("valverl report", "Markdown report with figures of a sweep directory");
  options.positional_help("DIR");
  options.add_options()("dir", "Sweep directory", cxxopts::value<std::string>())(
      "out", "Report directory (default DIR/report)", cxxopts::value<std::string>())(
      "readme", "Replace the block between this Markdown file's results markers with the summary",
      cxxopts::value<std::string>())("figures-to", "Copy the figures here too (e.g. docs/figures)",
                                     cxxopts::value<std::string>());
  add_protocol_options(options);
  options.parse_positional({"dir"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("dir")) throw ConfigError("a sweep directory is required");
  const std::string dir = fs::absolute(r["dir"].as<std::string>()).string();
  if (!fs::exists(dir + "/manifest.json"))
    throw ConfigError(dir + ": not a sweep directory (no manifest.json)");
  const std::string out = r.count("out") ? r["out"].as<std::string>() : dir + "/report";
  fs::create_directories(out);

  std::cerr << "[report] statistics\n";
  StatsOptions so;
  so.protocol = protocol_from_options(r);
  const nlohmann::json s = sweep_statistics(dir, so);
  write_json_file(out + "/stats.json", s);
  std::cerr << "[report] staircase tests and figures\n";
  make_report_figures(dir, out, s,
                      {self_executable(), std::string(VALVERL_SOURCE_DIR) + "/experiments/plots"});
  const Report report = build_report(dir, s, command_line(argc, argv));
  std::ofstream(out + "/report.md") << report.markdown;

  if (r.count("figures-to")) {
    const std::string to = r["figures-to"].as<std::string>();
    fs::create_directories(to);
    for (const auto& f : kReportFigures)
      if (fs::exists(out + "/" + f))
        fs::copy_file(out + "/" + f, to + "/" + f, fs::copy_options::overwrite_existing);
  }
  if (r.count("readme")) {
    const std::string path = r["readme"].as<std::string>();
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    std::string t = text.str();
    const std::string begin = "<!-- results:begin -->", end = "<!-- results:end -->";
    const auto b = t.find(begin), e = t.find(end);
    if (b == std::string::npos || e == std::string::npos || e < b)
      throw ConfigError(path + ": no '" + begin + "' ... '" + end + "' section to replace");
    t = t.substr(0, b + begin.size()) + "\n" + report.summary + t.substr(e);
    std::ofstream(path) << t;
  }
  std::cout << out << "/report.md\n";
  return 0;
}

}  // namespace
VALVERL_COMMAND(report,
                "Markdown report with figures of a sweep (Figs. 2-5, tables, machine, commands)",
                run_report);
}  // namespace valverl
