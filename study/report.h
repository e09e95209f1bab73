// The report of a sweep directory: the paper's Figs. 2-5 for its runs, the statistics tables
// (study_stats.h), the machine, the versions, the sweep's wall time and its commands. The
// tables' rows are the sweep's own (its manifest's labels, in the order the sweep lists
// them, one per seed set of the protocol, study/protocol.h) and their columns its valves and
// scenarios. Every row says which seeds it pools and whether they are selection or held-out.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "study/protocol.h"

namespace valverl {

// A row of the report's tables: a label's runs on one seed set.
struct ReportRow {
  std::string label;     // the sweep's label of the runs, or a controller's type
  std::string seed_set;  // selection, held-out, other, or kNoTrainingSeed (a controller)
  bool operator==(const ReportRow& o) const { return label == o.label && seed_set == o.seed_set; }
};

// The rows of the report's tables: the labels of the manifest's jobs (training runs, then
// controllers) in the order the sweep file lists them, then any label the statistics hold
// that the manifest does not (a manifest written before labels); a label's seed sets in the
// order selection, held-out, other.
std::vector<ReportRow> report_rows(const nlohmann::json& manifest, const nlohmann::json& stats);
// The evaluation scenarios, in the order of the sweep's `evaluations:`.
std::vector<std::string> report_scenarios(const nlohmann::json& manifest,
                                          const nlohmann::json& stats);

// A label as the tables print it: PI-RL for pirl, PAG (SAC) for pag_sac, ...; else itself.
std::string display_label(const std::string& label);

// Markdown tables of the statistics of sweep_statistics().
std::string tracking_table(const nlohmann::json& stats, const std::vector<ReportRow>& rows,
                           const std::string& scenario, const std::vector<std::string>& valves);
std::string efficiency_table(const nlohmann::json& stats);
std::string safety_table(const nlohmann::json& stats);
std::string cumulative_table(const nlohmann::json& stats);
// P(row beats column) for every pair of rows, per scenario, and each row's MSE over the
// oracle's.
// Rows of another seed set than a comparison's are left out of it.
std::string probability_table(const nlohmann::json& stats, const std::vector<ReportRow>& rows);
std::string robustness_table(const nlohmann::json& stats, const std::vector<ReportRow>& rows);

// "N cores (model), M GiB memory, Linux release", from /proc/cpuinfo, sysconf and uname(2).
std::string machine_description();
// The sweep's wall time (its sweep_history.jsonl, else the span of its logs), as list items.
std::string sweep_wall_time(const std::string& sweep_dir);
// The versions (git describe) the sweep's training runs were made by.
std::string run_versions(const std::string& sweep_dir);
// The sweep's command lines from its history; `fallback` when it kept none.
std::string sweep_commands(const std::string& sweep_dir, const std::string& fallback);

struct ReportFigures {
  std::string valverl;     // the valverl binary that runs the staircase tests
  std::string script_dir;  // experiments/plots: report_figures.py, plot_curves.py
  int workers = 2;
};
// Runs the staircase test of each valve of the sweep and the plotting scripts into `out`
// (fig2_hysteresis.png ... fig5_learning_curves.png). A staircase failure throws; a plot
// failure is a warning on stderr (the tables do not need it).
void make_report_figures(const std::string& sweep_dir, const std::string& out,
                         const nlohmann::json& stats, const ReportFigures& how);

struct Report {
  std::string summary;   // the results section (what `report --readme` writes)
  std::string markdown;  // report.md
};
// `stats` is sweep_statistics(sweep_dir); `command` the report's own command line.
Report build_report(const std::string& sweep_dir, const nlohmann::json& stats,
                    const std::string& command);

// The figures report.md links.
extern const std::vector<std::string> kReportFigures;

}  // namespace valverl
