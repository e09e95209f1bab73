// valverl report: a self-contained Markdown report of a sweep directory (study/report.h).
// --readme FILE replaces the block between FILE's results markers with the report's summary.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "core/process_pool.h"
#include "study/comparison.h"
#include "study/report.h"
#include "study/study_stats.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

// --compare: the sweeps' statistics (without the oracle, which the table does not show), one
// table; nothing is written into the sweeps.
int run_compare(const std::vector<std::string>& dirs, const cxxopts::ParseResult& r) {
  std::vector<nlohmann::json> manifests, stats;
  StatsOptions so;
  so.reference_controllers = false;
  so.protocol = protocol_from_options(r);
  for (const auto& d : dirs) {
    std::cerr << "[report] statistics of " << d << "\n";
    manifests.push_back(nlohmann::json::parse(std::ifstream(d + "/manifest.json")));
    stats.push_back(sweep_statistics(d, so));
  }
  const nlohmann::json c = comparison(manifests, stats, {});
  if (r.count("out")) {
    const std::string out = r["out"].as<std::string>();
    for (const auto& d : dirs)
      if (fs::weakly_canonical(out) == fs::weakly_canonical(d))
        throw ConfigError("--out " + out + ": is one of the compared sweeps (they are only read)");
    fs::create_directories(out);
    write_json_file(out + "/comparison.json", c);
    std::string sources;
    for (const auto& d : dirs) sources += " " + d;
    std::ofstream(out + "/comparison.md")
        << "# Comparison of" << sources << "\n\nShort form:\n\n"
        << comparison_table(c, false) << "\nWhole form (95 % bootstrap CIs over runs; a row per "
        << "valve after each sweep's):\n\n"
        << comparison_table(c, true);
  }
  std::cout << comparison_table(c, r.count("whole") > 0);
  return 0;
}

int run_report(int argc, char** argv) {
  cxxopts::Options options("valverl report", "Markdown report with figures of a sweep directory");
  options.positional_help("DIR | --compare DIR [DIR ...]");
  options.add_options()("dirs", "Sweep directory (several with --compare)",
                        cxxopts::value<std::vector<std::string>>())(
      "compare",
      "One comparison table of these sweeps (rows: sweep x label x seed set): the short form "
      "on stdout, and with --out the whole form in OUT/comparison.md (the sweeps are only read)")(
      "whole", "--compare: print the whole form (CIs, absolute costs, a row per valve)")(
      "out", "Report directory (default DIR/report)", cxxopts::value<std::string>())(
      "readme", "Replace the block between this Markdown file's results markers with the summary",
      cxxopts::value<std::string>())("figures-to", "Copy the figures here too (e.g. docs/figures)",
                                     cxxopts::value<std::string>());
  add_protocol_options(options);
  options.parse_positional({"dirs"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("dirs")) throw ConfigError("a sweep directory is required");
  const auto dirs = r["dirs"].as<std::vector<std::string>>();
  for (const auto& d : dirs)
    if (!fs::exists(d + "/manifest.json"))
      throw ConfigError(d + ": not a sweep directory (no manifest.json)");
  if (r.count("compare")) return run_compare(dirs, r);
  if (dirs.size() != 1)
    throw ConfigError("one sweep directory, or several with --compare (got " +
                      std::to_string(dirs.size()) + ")");
  const std::string dir = fs::absolute(dirs[0]).string();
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
