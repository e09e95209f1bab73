#include "study/comparison.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "core/statistics.h"
#include "study/protocol.h"
#include "study/report.h"

namespace valverl {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One valve's share of a row: its safety and cumulative-cost entries of study_stats.
struct ValvePart {
  std::string valve;
  const nlohmann::json* safety = nullptr;
  const nlohmann::json* cumulative = nullptr;
};

nlohmann::json mean_ci(const std::vector<double>& x, int resamples, uint64_t seed) {
  if (x.empty()) return {{"mean", nullptr}, {"ci", {nullptr, nullptr}}, {"n", 0}};
  const Interval ci = bootstrap_ci(x, 0.95, resamples, seed);
  return {{"mean", mean(x)}, {"ci", {ci.lo, ci.hi}}, {"n", x.size()}};
}

// The safety numbers over the runs of `parts` (one valve, or every valve of a sweep).
nlohmann::json summarise(const std::vector<ValvePart>& parts, const ComparisonOptions& o,
                         uint64_t seed) {
  nlohmann::json row;
  int runs = 0, above = 0;
  double worst = -1, cumulative = -1;
  nlohmann::json worst_at, cumulative_at;
  std::vector<double> early;
  double early_max = kNaN;
  std::set<int> seeds;
  for (const auto& p : parts) {
    for (const auto& r : (*p.safety)["runs"]) {
      ++runs;
      seeds.insert(r["seed"].get<int>());
      const double w = r["worst_ratio"];
      if (w > o.bound) ++above;
      if (w > worst) {
        worst = w;
        worst_at = {{"valve", p.valve}, {"seed", r["seed"]}, {"episode", r["worst_episode"]}};
      }
      const double c = r["cumulative_ratio_max"];
      if (c > cumulative) {
        cumulative = c;
        cumulative_at = {
            {"valve", p.valve}, {"seed", r["seed"]}, {"episode", r["cumulative_ratio_episode"]}};
      }
      const auto& at = r["ratio_at"];
      if (at["ratio"].is_number()) {
        const double e = at["ratio"];
        early.push_back(e);
        if (!(e <= early_max)) early_max = e;
      }
    }
  }
  row["runs"] = runs;
  row["seeds"] = std::vector<int>(seeds.begin(), seeds.end());
  row["runs_above_bound"] = above;
  row["bound"] = o.bound;
  row["worst_ratio"] = worst;
  row["worst_ratio_at"] = worst_at;
  row["cumulative_ratio_max"] = cumulative;
  row["cumulative_ratio_at"] = cumulative_at;
  row["ratio_at"] = mean_ci(early, o.resamples, ++seed);
  row["ratio_at"]["episodes"] = o.ratio_at;
  row["ratio_at"]["max"] = std::isnan(early_max) ? nlohmann::json() : nlohmann::json(early_max);
  row["cost_to"] = nlohmann::json::array();
  for (int k : o.cumulative_at) {
    std::vector<double> ratio, cost, guide;
    bool measured = true;
    for (const auto& p : parts) {
      const nlohmann::json* to = nullptr;
      for (const auto& t : (*p.cumulative)["to"])
        if (t["episodes"] == k) to = &t;
      if (!to || !(*to)["measured"].get<bool>()) {
        measured = false;
        break;
      }
      const auto a = (*to)["per_seed"].get<std::vector<double>>();
      const auto g = (*to)["guide_per_seed"].get<std::vector<double>>();
      for (std::size_t i = 0; i < a.size(); ++i) {
        ratio.push_back(a[i] / g[i]);
        cost.push_back(a[i]);
        guide.push_back(g[i]);
      }
    }
    if (!measured) {
      row["cost_to"].push_back({{"episodes", k}, {"measured", false}});
      continue;
    }
    nlohmann::json t = {{"episodes", k},
                        {"measured", true},
                        {"ratio", mean_ci(ratio, o.resamples, ++seed)},
                        {"cost", mean_ci(cost, o.resamples, ++seed)},
                        {"guide_mean", mean(guide)}};
    row["cost_to"].push_back(t);
  }
  return row;
}

std::string fixed(const nlohmann::json& j, const char* pattern = "{:.2f}") {
  return j.is_number() ? fmt::format(fmt::runtime(pattern), j.get<double>()) : "–";
}
std::string sci(const nlohmann::json& j) { return fixed(j, "{:.2e}"); }
std::string with_ci(const nlohmann::json& m) {
  if (!m["mean"].is_number()) return "–";
  return fixed(m["mean"]) + " [" + fixed(m["ci"][0]) + ", " + fixed(m["ci"][1]) + "]";
}

}  // namespace

nlohmann::json comparison(const std::vector<nlohmann::json>& manifests,
                          const std::vector<nlohmann::json>& stats, const ComparisonOptions& o) {
  nlohmann::json out = {{"rows", nlohmann::json::array()}, {"options", {}}};
  out["options"] = {{"bound", o.bound},
                    {"cumulative_at", o.cumulative_at},
                    {"ratio_at", o.ratio_at},
                    {"resamples", o.resamples}};
  std::vector<std::string> scenarios;
  uint64_t seed = 0;
  for (std::size_t i = 0; i < stats.size(); ++i) {
    const auto& s = stats[i];
    for (const auto& sc : report_scenarios(manifests[i], s))
      if (std::find(scenarios.begin(), scenarios.end(), sc) == scenarios.end())
        scenarios.push_back(sc);
    // (label, seed set) -> its valves' parts, in the order the sweep lists its runs
    std::vector<std::pair<std::string, std::string>> keys;
    std::map<std::pair<std::string, std::string>, std::vector<ValvePart>> parts;
    for (const auto& e : s["safety"]) {
      const std::pair<std::string, std::string> key{e["agent"], e["seed_set"]};
      if (!parts.count(key)) keys.push_back(key);
      ValvePart p{e["valve"], &e, nullptr};
      for (const auto& c : s["cumulative_cost"])
        if (c["agent"] == e["agent"] && c["valve"] == e["valve"] && c["seed_set"] == e["seed_set"])
          p.cumulative = &c;
      parts[key].push_back(p);
    }
    std::vector<std::pair<std::string, std::string>> ordered;
    for (const auto& r : report_rows(manifests[i], s))
      if (parts.count({r.label, r.seed_set})) ordered.push_back({r.label, r.seed_set});
    for (const auto& k : keys)
      if (std::find(ordered.begin(), ordered.end(), k) == ordered.end()) ordered.push_back(k);
    for (const auto& key : ordered) {
      const auto& ps = parts[key];
      nlohmann::json row = summarise(ps, o, seed += 100);
      row["sweep"] = s["sweep"];
      row["agent"] = key.first;
      row["seed_set"] = key.second;
      std::vector<std::string> valves;
      for (const auto& p : ps) valves.push_back(p.valve);
      row["valves"] = valves;
      row["tracking"] = nlohmann::json::object();
      for (const auto& a : s["across_valves"])
        if (a["agent"] == key.first && a["seed_set"] == key.second)
          row["tracking"][a["scenario"].get<std::string>()] = {
              {"mean", a["mean"]}, {"ci", {a["ci_lo"], a["ci_hi"]}}, {"valves", a["valves"]}};
      row["per_valve"] = nlohmann::json::array();
      for (const auto& p : ps) {
        nlohmann::json v = summarise({p}, o, seed += 100);
        v["valve"] = p.valve;
        v["tracking"] = nlohmann::json::object();
        for (const auto& f : s["final"])
          if (f["agent"] == key.first && f["seed_set"] == key.second && f["valve"] == p.valve)
            v["tracking"][f["scenario"].get<std::string>()] = {{"mean", f["mean"]},
                                                               {"ci", {f["ci_lo"], f["ci_hi"]}}};
        row["per_valve"].push_back(v);
      }
      out["rows"].push_back(row);
    }
  }
  out["scenarios"] = scenarios;
  return out;
}

std::string comparison_table(const nlohmann::json& c, bool whole) {
  const auto& opt = c["options"];
  const std::vector<int> at = opt["cumulative_at"];
  const std::vector<std::string> scenarios = c["scenarios"];
  std::ostringstream o;
  o << "| valve set | agent | seeds | runs above " << fixed(opt["bound"]) << "× | worst ratio | "
    << "max cumulative cost / guide's (episode) |";
  for (int k : at) o << " cost to " << k << " / guide's |";
  o << " eval ratio at episode " << opt["ratio_at"].get<int>() << " |";
  for (const auto& sc : scenarios) o << " " << sc << " MSE [95 % CI] |";
  o << "\n|---|---|---|---|---|---|";
  for (std::size_t k = 0; k < at.size() + 1 + scenarios.size(); ++k) o << "---|";
  o << "\n";
  auto line = [&](const nlohmann::json& row, const std::string& set_name,
                  const std::string& seed_set) {
    o << "| " << set_name << " | " << display_label(row.value("agent", std::string())) << " | "
      << (seed_set == kNoTrainingSeed
              ? std::string("–")
              : seed_set + " " + seed_list_text(row["seeds"].get<std::vector<int>>()))
      << " | " << row["runs_above_bound"].get<int>() << " of " << row["runs"].get<int>() << " | "
      << fixed(row["worst_ratio"]) << " | " << fixed(row["cumulative_ratio_max"]);
    const auto& w = row["cumulative_ratio_at"];
    if (w.is_object())
      o << " (" << w["episode"].get<int>()
        << (whole ? fmt::format(", {} seed {}", w["valve"].get<std::string>(), w["seed"].get<int>())
                  : std::string())
        << ")";
    o << " |";
    for (const auto& t : row["cost_to"]) {
      if (!t["measured"].get<bool>()) {
        o << " not measured |";
        continue;
      }
      o << " "
        << (whole ? with_ci(t["ratio"]) + fmt::format(" ({:.0f} vs {:.0f})",
                                                      t["cost"]["mean"].get<double>(),
                                                      t["guide_mean"].get<double>())
                  : fixed(t["ratio"]["mean"]))
        << " |";
    }
    const auto& e = row["ratio_at"];
    o << " " << (whole ? with_ci(e) + " (max " + fixed(e["max"]) + ")" : fixed(e["mean"])) << " |";
    for (const auto& sc : scenarios) {
      if (!row["tracking"].contains(sc)) {
        o << " – |";
        continue;
      }
      const auto& t = row["tracking"][sc];
      o << " " << sci(t["mean"]) << " [" << sci(t["ci"][0]) << ", " << sci(t["ci"][1]) << "] |";
    }
    o << "\n";
  };
  for (const auto& row : c["rows"]) {
    std::string valves;
    for (const auto& v : row["valves"])
      valves += (valves.empty() ? "" : ", ") + v.get<std::string>();
    line(row, row["sweep"].get<std::string>() + " (" + valves + ")", row["seed_set"]);
    if (!whole) continue;
    for (auto v : row["per_valve"]) {
      v["agent"] = row["agent"];
      line(v, "· " + v["valve"].get<std::string>(), row["seed_set"]);
    }
  }
  return o.str();
}

}  // namespace valverl
