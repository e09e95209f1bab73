#include "study/report.h"

#include <fmt/format.h>
#include <sys/utsname.h>
#include <torch/version.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "agents/runtime.h"
#include "core/process_pool.h"
#include "core/run_log.h"
#include "core/version.h"
#include "envs/valve_params.h"
#include "study/guide_comparison.h"

namespace fs = std::filesystem;

namespace valverl {
namespace {

const std::map<std::string, std::string> kLabel = {
    {"pi", "PI"},   {"td3", "TD3"},           {"pirl", "PI-RL"},        {"sac", "SAC"},
    {"pag", "PAG"}, {"pag_sac", "PAG (SAC)"}, {"pag_td3", "PAG (TD3)"}, {"oracle", "oracle (MPC)"}};

std::string label(const std::string& a) { return display_label(a); }

// Whether a row of the statistics is the report's row `r`.
bool is_row(const nlohmann::json& e, const ReportRow& r) {
  return e["agent"] == r.label && e["seed_set"] == r.seed_set;
}

// The seeds a row of the statistics pools: "held-out 10-19"; "–" for a controller.
std::string seeds_cell(const std::string& set, const std::vector<int>& seeds) {
  if (set == kNoTrainingSeed) return "–";
  return set + " " + seed_list_text(seeds);
}
std::string seeds_cell(const nlohmann::json& e) {
  return seeds_cell(e["seed_set"], e["seeds"].get<std::vector<int>>());
}

// The seeds of the report's row `r` over the entries of `section` that `keep` admits.
template <class Keep>
std::vector<int> row_seeds(const nlohmann::json& section, const ReportRow& r, Keep keep) {
  std::set<int> seeds;
  for (const auto& e : section)
    if (is_row(e, r) && keep(e))
      for (int k : e["seeds"].get<std::vector<int>>()) seeds.insert(k);
  return {seeds.begin(), seeds.end()};
}

// A row as a column heading: "PI-RL (held-out 10-19)"; a controller by its name alone.
std::string row_heading(const ReportRow& r, const std::vector<int>& seeds) {
  if (r.seed_set == kNoTrainingSeed) return label(r.label);
  return label(r.label) + " (" + seeds_cell(r.seed_set, seeds) + ")";
}

std::string sci(const nlohmann::json& j) {
  if (!j.is_number()) return "–";
  return fmt::format("{:.2e}", j.get<double>());
}

// The first line of /proc/cpuinfo that starts with `key`, after its colon.
std::string cpuinfo(const std::string& key) {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.compare(0, key.size(), key) == 0) {
      const auto colon = line.find(':');
      if (colon == std::string::npos) break;
      const auto first = line.find_first_not_of(" \t", colon + 1);
      return first == std::string::npos ? "?" : line.substr(first);
    }
  return "?";
}

std::string scenario_heading(const nlohmann::json& manifest, const std::string& scenario) {
  for (const auto& job : manifest["jobs"]) {
    const auto& t = job["tags"];
    if (job["kind"] != "eval" || !t.contains("scenario") || t["scenario"] != scenario) continue;
    return fmt::format("Evaluation `{}` (schedule `{}`, output noise {}, control noise {})",
                       scenario, t.value("schedule", std::string("?")),
                       t.value("output_noise", 0.0), t.value("control_noise", 0.0));
  }
  return fmt::format("Evaluation `{}`", scenario);
}

}  // namespace

std::string display_label(const std::string& a) { return kLabel.count(a) ? kLabel.at(a) : a; }

const std::vector<std::string> kReportFigures = {"fig2_hysteresis.png", "fig3_robustness.png",
                                                 "fig4_tracking.png", "fig5_learning_curves.png"};

std::vector<ReportRow> report_rows(const nlohmann::json& manifest, const nlohmann::json& s) {
  std::set<std::pair<std::string, std::string>> present;
  for (const auto& f : s["final"])
    present.insert({f["agent"].get<std::string>(), f["seed_set"].get<std::string>()});
  std::vector<std::string> labels;
  auto add = [&](const std::string& l) {
    if (std::find(labels.begin(), labels.end(), l) == labels.end()) labels.push_back(l);
  };
  for (const auto& job : manifest["jobs"]) add(tag_label(job["tags"]));
  for (const auto& [l, set] : present) add(l);
  std::vector<ReportRow> order;
  for (const auto& l : labels)
    for (const char* set : {"selection", "held-out", "other", kNoTrainingSeed})
      if (present.count({l, set})) order.push_back({l, set});
  return order;
}

std::vector<std::string> report_scenarios(const nlohmann::json& manifest, const nlohmann::json& s) {
  std::set<std::string> present;
  for (const auto& f : s["final"]) present.insert(f["scenario"].get<std::string>());
  std::vector<std::string> order;
  auto add = [&](const std::string& sc) {
    if (present.count(sc) && std::find(order.begin(), order.end(), sc) == order.end())
      order.push_back(sc);
  };
  for (const auto& job : manifest["jobs"])
    if (job["tags"].contains("scenario")) add(job["tags"]["scenario"].get<std::string>());
  for (const auto& sc : present) add(sc);
  return order;
}

std::string machine_description() {
  utsname u{};
  uname(&u);
  const double bytes =
      static_cast<double>(sysconf(_SC_PHYS_PAGES)) * static_cast<double>(sysconf(_SC_PAGE_SIZE));
  return fmt::format("{} cores ({}), {:.1f} GiB memory, {} {} {}", sysconf(_SC_NPROCESSORS_ONLN),
                     cpuinfo("model name"), bytes / (1024.0 * 1024.0 * 1024.0), u.sysname,
                     u.release, u.machine);
}

// Wall time of the sweep: from its history when it recorded one, else the span of its logs.
std::string sweep_wall_time(const std::string& dir) {
  std::ifstream h(dir + "/sweep_history.jsonl");
  std::string line, text;
  double total = 0.0;
  int n = 0;
  while (std::getline(h, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["rank"] != 0) continue;
    total += j["wall_s"].get<double>();
    const int workers = j["workers"], ranks = j["ranks"];
    text += fmt::format(
        "- `{}`: {:.0f} s ({} worker{}, {} rank{}; {} jobs done, {} done earlier, {} failed)\n",
        j["command"].get<std::string>(), j["wall_s"].get<double>(), workers,
        workers == 1 ? "" : "s", ranks, ranks == 1 ? "" : "s", j["done"].get<int>(),
        j["done_earlier"].get<int>(), j["failed"].get<int>());
    ++n;
  }
  if (n) return text + fmt::format("- total: {:.0f} s = {:.1f} min\n", total, total / 60);
  // No history: the span between the first and the last log written.
  fs::file_time_type first = fs::file_time_type::max(), last = fs::file_time_type::min();
  if (fs::exists(dir + "/logs"))
    for (const auto& e : fs::directory_iterator(dir + "/logs")) {
      first = std::min(first, e.last_write_time());
      last = std::max(last, e.last_write_time());
    }
  if (first > last) return "- unknown\n";
  const double s = std::chrono::duration<double>(last - first).count();
  return fmt::format(
      "- {:.0f} s = {:.1f} min between the first and the last job log written "
      "(no sweep_history.jsonl: the sweep predates it)\n",
      s, s / 60);
}

// The versions (git describe) the training runs of the sweep were made by.
std::string run_versions(const std::string& dir) {
  std::set<std::string> seen;
  if (fs::exists(dir + "/runs"))
    for (const auto& e : fs::directory_iterator(dir + "/runs"))
      if (fs::exists(e.path() / "run.h5"))
        seen.insert(read_attribute((e.path() / "run.h5").string(), "git_describe"));
  if (seen.empty()) return "(no training runs)";
  std::string out;
  for (const auto& v : seen) out += (out.empty() ? "" : ", ") + v;
  return out;
}

// The sweep's own command lines, from its history; `fallback` when it kept none.
std::string sweep_commands(const std::string& dir, const std::string& fallback) {
  std::ifstream h(dir + "/sweep_history.jsonl");
  std::string line, out;
  while (std::getline(h, line)) {
    const auto j = nlohmann::json::parse(line);
    if (j["rank"] == 0) out += j["command"].get<std::string>() + "\n";
  }
  return out.empty() ? fallback + "\n" : out;
}

std::string tracking_table(const nlohmann::json& s, const std::vector<ReportRow>& rows,
                           const std::string& scenario, const std::vector<std::string>& valves) {
  std::ostringstream o;
  o << "| agent | seeds |";
  for (const auto& v : valves) o << " " << v << " |";
  o << "\n|---|---|";
  for (std::size_t i = 0; i < valves.size(); ++i) o << "---|";
  o << "\n";
  for (const auto& r : rows) {
    const std::string& agent = r.label;
    std::ostringstream row;
    bool any = false;
    row << "| " << label(agent) << " | "
        << seeds_cell(r.seed_set,
                      row_seeds(s["final"], r,
                                [&](const nlohmann::json& f) { return f["scenario"] == scenario; }))
        << " |";
    for (const auto& v : valves) {
      std::string cell = " – |";
      double oracle = NAN;
      for (const auto& f : s["final"])
        if (f["agent"] == "oracle" && f["valve"] == v && f["scenario"] == scenario)
          oracle = f["mean"];
      for (const auto& f : s["final"])
        if (is_row(f, r) && f["valve"] == v && f["scenario"] == scenario) {
          // How far from the oracle, in every cell: most of the MSE is the reference's jump itself.
          const std::string ratio =
              agent != "oracle" && std::isfinite(oracle) && oracle > 0
                  ? fmt::format(", {:.2f}× oracle", f["mean"].get<double>() / oracle)
                  : "";
          cell = f["n"].get<int>() > 1
                     ? fmt::format(" {} [{}, {}] (n={}){} |", sci(f["mean"]), sci(f["ci_lo"]),
                                   sci(f["ci_hi"]), f["n"].get<int>(), ratio)
                     : fmt::format(" {}{} |", sci(f["mean"]), ratio);
          any = true;
        }
      row << cell;
    }
    if (any) o << row.str() << "\n";
  }
  return o.str();
}

std::string efficiency_table(const nlohmann::json& s) {
  std::ostringstream o;
  o << "| agent | seeds | valve | guide's MSE | oracle's MSE | final eval MSE [95 % CI] | "
       "episodes to beat the guide (median) "
       "| runs never beating it | episodes to within 10 % of the oracle (median) | runs never "
       "within |\n"
       "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& e : s["sample_efficiency"]) {
    const auto& f = e["final_eval_mse"];
    auto med = [](const nlohmann::json& j) {
      return j.is_number() ? fmt::format("{:.0f}", j.get<double>()) : "–";
    };
    o << fmt::format("| {} | {} | {} | {} | {} | {} [{}, {}] | {} | {} of {} | {} | {} of {} |\n",
                     label(e["agent"]), seeds_cell(e), e["valve"].get<std::string>(),
                     sci(e["pi_mse"]), sci(e["oracle_mse"]), sci(f["mean"]), sci(f["ci_lo"]),
                     sci(f["ci_hi"]), med(e["episodes_to_pi_median"]),
                     e["runs_never_reaching_pi"].get<int>(), e["runs"].size(),
                     med(e["episodes_to_oracle_10pct_median"]),
                     e["runs_never_within_10pct_of_oracle"].get<int>(), e["runs"].size());
  }
  return o.str();
}

// Safety against the guide on the same references, per agent x valve.
std::string safety_table(const nlohmann::json& s) {
  std::ostringstream o;
  o << "| agent | seeds | valve | runs | guide's eval MSE | worst eval MSE / guide's: max "
       "(median) | runs above the bound | training episodes costing more than the guide (mean per "
       "run) | cumulative training cost / guide's: max (seed, episode) | final eval MSE / "
       "guide's [95 % CI] |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& e : s["safety"]) {
    o << fmt::format(
        "| {} | {} | {} | {} | {} | {:.2f} ({:.2f}) | {} of {} (> {:.2f}×) | {:.1f} | {:.2f} "
        "(seed {}, episode {}) | {:.2f} [{:.2f}, {:.2f}] |\n",
        label(e["agent"]), seeds_cell(e), e["valve"].get<std::string>(), e["runs"].size(),
        sci(e["runs"][0]["guide_eval_mse"]), e["worst_ratio_max"].get<double>(),
        e["worst_ratio_median"].get<double>(), e["runs_exceeding_bound"].get<int>(),
        e["runs"].size(), e["bound"].get<double>(),
        e["train_episodes_above_guide_mean"].get<double>(), e["cumulative_ratio_max"].get<double>(),
        e["cumulative_ratio_at"]["seed"].get<int>(), e["cumulative_ratio_at"]["episode"].get<int>(),
        e["final_ratio_mean"].get<double>(), e["final_ratio_ci"][0].get<double>(),
        e["final_ratio_ci"][1].get<double>());
  }
  return o.str();
}

// Cumulative training cost (the paper's Fig. 5 metric) and episodes to the guide's cost.
std::string cumulative_table(const nlohmann::json& s) {
  std::ostringstream o;
  std::vector<int> at;
  if (!s["cumulative_cost"].empty())
    for (const auto& t : s["cumulative_cost"][0]["to"]) at.push_back(t["episodes"]);
  o << "| agent | valve | seeds |";
  for (int k : at) o << " to episode " << k << " [95 % CI] (guide) |";
  o << " episodes to the guide's cost (median; never) |\n|---|---|---|";
  for (std::size_t i = 0; i < at.size(); ++i) o << "---|";
  o << "---|\n";
  for (const auto& e : s["cumulative_cost"]) {
    o << fmt::format("| {} | {} | {} |", label(e["agent"]), e["valve"].get<std::string>(),
                     seeds_cell(e["seed_set"], e["seed_list"].get<std::vector<int>>()));
    for (const auto& t : e["to"])
      o << (t["measured"].get<bool>()
                ? fmt::format(" {:.0f} [{:.0f}, {:.0f}] ({:.0f}) |", t["mean"].get<double>(),
                              t["ci"][0].get<double>(), t["ci"][1].get<double>(),
                              t["guide_mean"].get<double>())
                : std::string(" not measured |"));
    const auto& r = e["episodes_to_guide_cost"];
    o << fmt::format(
        " {}; {} |\n",
        r["median"].is_number() ? fmt::format("{:.0f}", r["median"].get<double>()) : "–",
        r["runs_never"].get<int>());
  }
  return o.str();
}

std::string probability_table(const nlohmann::json& s, const std::vector<ReportRow>& all_rows) {
  auto p = [](const nlohmann::json& j) {
    return j.is_number() ? fmt::format("{:.2f}", j.get<double>()) : "–";
  };
  std::ostringstream o;
  for (const auto& r : s["probabilities"]) {
    const auto& beats = r.contains("beats") ? r["beats"] : nlohmann::json::object();
    const auto& ratio =
        r.contains("mse_over_oracle") ? r["mse_over_oracle"] : nlohmann::json::object();
    // The rows of this comparison: its seed set's learners and the controllers.
    std::vector<std::string> rows;
    for (const auto& row : all_rows)
      if (row.seed_set == r["seed_set"] || row.seed_set == kNoTrainingSeed)
        rows.push_back(row.label);
    o << "Scenario `" << r["scenario"].get<std::string>() << "`, "
      << seed_set_text(r["seed_set"], r["seeds"].get<std::vector<int>>())
      << ":\n\n| P(row beats column) |";
    for (const auto& c : rows) o << " " << label(c) << " |";
    o << " MSE / oracle's |\n|---|";
    for (std::size_t k = 0; k <= rows.size(); ++k) o << "---|";
    o << "\n";
    for (const auto& a : rows) {
      o << "| " << label(a) << " |";
      for (const auto& c : rows)
        o << " " << (a != c && beats.contains(a) && beats[a].contains(c) ? p(beats[a][c]) : "–")
          << " |";
      o << " " << (ratio.contains(a) ? p(ratio[a]) : "–") << " |\n";
    }
    o << "\n";
  }
  return o.str();
}

std::string robustness_table(const nlohmann::json& s, const std::vector<ReportRow>& rows) {
  std::set<std::string> scenarios;
  for (const auto& r : s["across_valves"]) scenarios.insert(r["scenario"].get<std::string>());
  std::ostringstream o;
  o << "| scenario |";
  for (const auto& a : rows)
    o << " "
      << row_heading(a,
                     row_seeds(s["across_valves"], a, [](const nlohmann::json&) { return true; }))
      << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < rows.size(); ++i) o << "---|";
  o << "\n";
  for (const auto& sc : scenarios) {
    o << "| " << sc << " |";
    for (const auto& a : rows) {
      std::string cell = " – |";
      for (const auto& r : s["across_valves"])
        if (is_row(r, a) && r["scenario"] == sc)
          cell = fmt::format(" {} ± {} |", sci(r["mean"]), sci(r["std"]));
      o << cell;
    }
    o << "\n";
  }
  return o.str();
}

void make_report_figures(const std::string& dir, const std::string& out, const nlohmann::json& s,
                         const ReportFigures& how) {
  std::set<std::string> valve_set;
  // The staircase test (Fig. 2) is of a valve: the envs of the sweep that are one.
  for (const auto& f : s["final"]) {
    const std::string v = f["valve"];
    try {
      load_valve(v);
      valve_set.insert(v);
    } catch (const ConfigError&) {
    }
  }
  std::vector<Job> jobs;
  std::vector<std::string> hyst;
  for (const auto& v : valve_set) {
    hyst.push_back(out + "/hysteresis_" + v + ".h5");
    jobs.push_back({"hysteresis " + v,
                    {how.valverl, "hysteresis", "--valve", v, "--seed", "0", "--out", hyst.back()},
                    out + "/hysteresis_" + v + ".log"});
  }
  std::vector<std::string> figs = {"/usr/bin/python3",
                                   how.script_dir + "/report_figures.py",
                                   "--stats",
                                   out + "/stats.json",
                                   "--manifest",
                                   dir + "/manifest.json",
                                   "--out",
                                   out,
                                   "--hysteresis"};
  figs.insert(figs.end(), hyst.begin(), hyst.end());
  for (const auto& res : run_jobs(jobs, how.workers))
    if (res.exit_code) throw std::runtime_error(res.id + " failed (see " + out + ")");
  const std::vector<Job> plots = {
      {"report figures", figs, out + "/figures.log"},
      {"learning curves",
       {"/usr/bin/python3", how.script_dir + "/plot_curves.py", dir + "/runs", "-o",
        out + "/fig5_learning_curves.png", "--references", out + "/stats.json"},
       out + "/figures.log"}};
  for (const auto& res : run_jobs(plots, 1))
    if (res.exit_code)
      std::cerr << "[report] warning: " << res.id << " failed (see " << out << "/figures.log)\n";
}

Report build_report(const std::string& dir, const nlohmann::json& s, const std::string& command) {
  const nlohmann::json manifest = nlohmann::json::parse(std::ifstream(dir + "/manifest.json"));
  const std::vector<ReportRow> rows = report_rows(manifest, s);
  std::set<std::string> valve_set;
  for (const auto& f : s["final"]) valve_set.insert(f["valve"].get<std::string>());
  const std::vector<std::string> valves(valve_set.begin(), valve_set.end());

  const std::time_t now = std::time(nullptr);
  char stamp[64];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  std::ostringstream summary;
  summary << "Measured on the simulated valves by `valverl sweep experiments/sweeps/"
          << s["sweep"].get<std::string>() << ".yaml`, reported by `valverl report` (" << stamp
          << "). MSE is the mean squared tracking error over "
          << "the sweep's evaluation episodes, on the same references for every controller; for "
             "the learners the "
          << "mean over training seeds with its 95 % bootstrap CI.\n\n"
          << "Protocol: configurations are chosen on the selection seeds ("
          << seed_list_text(s["protocol"]["selection_seeds"].get<std::vector<int>>())
          << ") and reported on the held-out seeds ("
          << seed_list_text(s["protocol"]["held_out_seeds"].get<std::vector<int>>())
          << "), which nothing is chosen on; every row names the seeds it pools, and never pools "
             "the two.\n\n";
  for (const auto& scenario : report_scenarios(manifest, s))
    summary << scenario_heading(manifest, scenario) << ":\n\n"
            << tracking_table(s, rows, scenario, valves) << "\n";
  summary << "Sample efficiency, on each training run's own evaluation references (its config's "
             "`eval:` section):\n\n"
          << efficiency_table(s)
          << "\nSafety against the guide (each run's guide evaluated on the run's own "
             "evaluation references and training episodes; bound 1.2× the guide's MSE):\n\n"
          << safety_table(s)
          << "\nCumulative training cost (the paper's Fig. 5 metric, sum of the per-episode "
             "cost), with the guide's on the same training references:\n\n"
          << cumulative_table(s) << "\nSweep wall time:\n\n"
          << sweep_wall_time(dir);
  std::ostringstream md;
  md << "# valverl report: " << s["sweep"].get<std::string>() << "\n\n"
     << summary.str() << "\n## Robustness (Fig. 3): MSE, mean ± std across valves\n\n"
     << robustness_table(s, rows) << "\n![robustness](fig3_robustness.png)\n"
     << "\n## Probabilities of improvement and distance to the oracle\n\n"
     << "P(X beats Y) is the probability that a training seed of X has a lower MSE than one of Y "
        "on the same valve "
     << "(Mann–Whitney, ties ½), averaged over valves; the ratios are mean MSE over the oracle's, "
        "averaged over "
     << "valves. The oracle (envs/oracle.h) plans on the simulator's true state, so output noise "
        "does not reach it.\n\n"
     << probability_table(s, rows)
     << "\n## Figures\n\n![staircase](fig2_hysteresis.png)\n\n![tracking](fig4_tracking.png)\n\n"
     << "![learning curves](fig5_learning_curves.png)\n"
     << "\n## Machine and versions\n\n- machine: " << machine_description()
     << "\n- runs made by valverl " << run_versions(dir) << "\n- report made by valverl "
     << kVersion << " (" << git_describe() << ")\n- LibTorch: " << TORCH_VERSION
     << "\n- BLAS: " << blas_in_use() << "\n\n## Commands\n\n```sh\n"
     << sweep_commands(dir, "valverl sweep experiments/sweeps/" + s["sweep"].get<std::string>() +
                                ".yaml --out " + dir)
     << command << "\n```\n\nStatistics in `stats.json`; every number above comes "
     << "from the HDF5 and JSON files under " << dir << ".\n";
  return {summary.str(), md.str()};
}

}  // namespace valverl
