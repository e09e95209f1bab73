// valverl fit: a valve file from a valve's own logs (envs/fitting.h, docs/fitting.md).
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "cli/cli_common.h"
#include "cli/command.h"
#include "envs/fitting.h"

namespace valverl {
namespace {
namespace fs = std::filesystem;

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else if (c != ' ') {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

nlohmann::json log_json(const LogFit& f, const LogFit* truth) {
  nlohmann::json j = {{"log", f.path},
                      {"experiment", f.experiment},
                      {"samples", f.samples},
                      {"rmse_mean", f.rmse_mean},
                      {"rmse_realisation", f.rmse_realisation},
                      {"floor_fitted", f.floor}};
  if (truth) {
    j["floor_true"] = truth->floor;
    j["rmse_realisation_true"] = truth->rmse_realisation;
    j["rmse_mean_true"] = truth->rmse_mean;
    // The floor as the log sees it: what the true valve itself scores on this very log (its
    // noisy replays against the log). A perfect fit scores it; unlike the replay-against-
    // replay floor it holds for a log whose PWM a feedback loop computed from that log's own
    // realisation (a tracking run), and for a single trial (docs/fitting.md, "The error
    // floor").
    j["ratio_to_truth"] = f.rmse_realisation / std::max(truth->rmse_realisation, 1e-12);
    j["ratio_to_true_floor"] = f.rmse_realisation / std::max(truth->floor, 1e-12);
  }
  if (f.has_arx) {
    j["arx_log"] = {{"a", f.arx_log.a}, {"b1", f.arx_log.b1}, {"b2", f.arx_log.b2}};
    j["arx_fit"] = {{"a", f.arx_fit.a}, {"b1", f.arx_fit.b1}, {"b2", f.arx_fit.b2}};
  }
  return j;
}

// Each log's episodes against the fitted valve's mean and one noisy replay, for the figure.
void write_traces(std::ofstream& out, const std::string& set, const ValveLog& log,
                  const PlantParams& p) {
  for (const auto& ep : log.episodes) {
    const std::vector<double> mean = replay_mean(p, ep);
    const std::vector<double> noisy = replay_noisy(p, ep, 7001 + uint64_t(ep.index));
    for (std::size_t t = 0; t < ep.pwm.size(); ++t)
      out << set << ',' << log.path << ',' << log.experiment << ',' << ep.index << ',' << t << ','
          << ep.pwm[t] << ',' << ep.angle[t] << ',' << mean[t] << ',' << noisy[t] << '\n';
  }
}

std::string markdown(const FitResult& fit, const std::vector<LogFit>& validation,
                     const std::vector<LogFit>& truth_train, const std::vector<LogFit>& truth_val,
                     const ValveParams* truth, const std::string& base,
                     const PlantParams& base_plant, const std::string& cmd, bool have_png) {
  std::ostringstream md;
  md << "# Fit of " << fit.valve.name << " (base " << base << ")\n\n";
  md << "Command: `" << cmd << "`\n\n";
  md << fmt::format(
      "Mean-behaviour cost (weighted MSE of the noise-free replay): base {:.6g}, fitted {:.6g} "
      "({} evaluations; the fitted cost with each episode's friction level and winding "
      "temperature fitted). From the residuals: sensor noise {:.4f}, friction trial spread "
      "{:.3f}, friction walk {:.3f} (base: {:.4f}, {:.3f}, {:.3f}).\n\n",
      fit.cost_base, fit.cost, fit.evaluations, fit.sensor_noise,
      fit.valve.plant.friction_trial_std, fit.valve.plant.friction_walk_std,
      base_plant.sensor_noise, base_plant.friction_trial_std, base_plant.friction_walk_std);
  md << fmt::format(
      "Uncertainty: residual std {:.4f}, variance inflated {:.1f}x for the residuals' "
      "autocorrelation (1 + 2 sum of rho_k).\n\n",
      fit.residual_std, fit.ess_factor);
  if (have_png) md << "![fit](fit.png)\n\n";
  bool boot = false;
  for (const auto& p : fit.parameters) boot = boot || std::isfinite(p.boot_std);
  md << "## Parameters\n\n| parameter | base | fitted | std |"
     << (boot ? " bootstrap std / bias / RMS |" : "") << " search box |"
     << (truth ? " true | error / std |" : "") << " note |\n|---|---|---|---|---|"
     << (boot ? "---|" : "") << (truth ? "---|---|" : "") << "---|\n";
  for (const auto& p : fit.parameters) {
    md << fmt::format("| {} | {:.5g} | {} | {} |", p.name, p.base,
                      p.identifiable ? fmt::format("{:.5g}", p.value) : "(base)",
                      p.identifiable ? fmt::format("{:.2g}", p.std) : "not identifiable");
    if (boot)
      md << (std::isfinite(p.boot_std) ? fmt::format(" {:.2g} / {:+.2g} / {:.2g} |", p.boot_std,
                                                     p.boot_bias, p.boot_rmse())
                                       : std::string(" |"));
    md << fmt::format(" {:.4g} .. {:.4g} |", p.lo, p.hi);
    if (truth) {
      const double tv = plant_value(truth->plant, p.name);
      md << fmt::format(" {:.5g} | {} |", tv,
                        p.identifiable ? fmt::format("{:+.2f}", (p.value - tv) / p.std) : "");
    }
    md << " " << p.note << " |\n";
  }
  auto table = [&](const char* title, const std::vector<LogFit>& rows,
                   const std::vector<LogFit>& true_rows) {
    md << "\n## " << title << "\n\n"
       << "| log | experiment | samples | RMSE mean replay | RMSE noisy replay | floor (fitted) |"
       << (true_rows.empty() ? ""
                             : " floor (true) | noisy / true floor | true valve's noisy RMSE | "
                               "noisy / true valve's |")
       << "\n|---|---|---|---|---|---|" << (true_rows.empty() ? "" : "---|---|---|---|") << "\n";
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& f = rows[i];
      md << fmt::format("| {} | {} | {} | {:.4f} | {:.4f} | {:.4f} |", f.path, f.experiment,
                        f.samples, f.rmse_mean, f.rmse_realisation, f.floor);
      if (!true_rows.empty())
        md << fmt::format(" {:.4f} | {:.2f} | {:.4f} | {:.2f} |", true_rows[i].floor,
                          f.rmse_realisation / std::max(true_rows[i].floor, 1e-12),
                          true_rows[i].rmse_realisation,
                          f.rmse_realisation / std::max(true_rows[i].rmse_realisation, 1e-12));
      md << "\n";
    }
    bool arx = false;
    for (const auto& f : rows) arx = arx || f.has_arx;
    if (arx) {
      md << "\nARX model of eq. (2) on the PRBS part, log against noisy replays of the fit:\n\n"
         << "| log | a (log / fit) | b1 | b2 |\n|---|---|---|---|\n";
      for (const auto& f : rows)
        if (f.has_arx)
          md << fmt::format("| {} | {:.3f} / {:.3f} | {:.3f} / {:.3f} | {:.3f} / {:.3f} |\n",
                            f.path, f.arx_log.a, f.arx_fit.a, f.arx_log.b1, f.arx_fit.b1,
                            f.arx_log.b2, f.arx_fit.b2);
    }
  };
  table("Fitted logs", fit.logs, truth_train);
  if (!validation.empty()) table("Validation logs (not fitted)", validation, truth_val);
  md << "\nRMSE mean replay: the log against the fitted valve's noise-free replay. RMSE noisy "
        "replay: against replays with all of the plant's randomness (mean square over seeds). "
        "Floor: two such replays against each other, on the same PWM; the noisy RMSE cannot be "
        "expected below it on an open-loop log (PRBS, staircase).\n";
  if (truth)
    md << "\nTrue valve's noisy RMSE: the true valve's noisy replays against the log, the floor "
          "as the log sees it (a perfect fit scores it, also on a tracking run, whose PWM the "
          "loop computed from the log's own realisation, and on a single trial).\n";
  if (!fit.warnings.empty()) {
    md << "\n## What the logs cannot determine\n\n";
    for (const auto& w : fit.warnings) md << "- " << w << "\n";
  }
  return md.str();
}

int run_fit(int argc, char** argv) {
  cxxopts::Options options(
      "valverl fit",
      "Fit a valve's plant parameters to its logs (replaying each log's PWM), write a valve file "
      "and a report");
  options.positional_help("LOG.h5 [LOG.h5 ...]");
  options.add_options()("logs", "run logs to fit (identify/hysteresis/eval/board record --out)",
                        cxxopts::value<std::vector<std::string>>())(
      "base", "valve to start from (embedded name or file); unfitted keys keep its values",
      cxxopts::value<std::string>())("out", "fitted valve file to write",
                                     cxxopts::value<std::string>())(
      "free", "plant keys to fit, comma-separated",
      cxxopts::value<std::string>()->default_value(
          "inertia,viscous,spring_preload,spring_rise,spring_cubic,coulomb_opening,coulomb_"
          "closing,latency_s"))("validate", "logs to validate on (not fitted)",
                                cxxopts::value<std::vector<std::string>>())(
      "truth",
      "the valve that made the logs, where known (simulator, emulator): parameter "
      "errors and its error floor",
      cxxopts::value<std::string>())("name", "name of the fitted valve (default: the file's stem)",
                                     cxxopts::value<std::string>())(
      "report", "report directory (default: OUT without .yaml, + _report)",
      cxxopts::value<std::string>())("starts", "optimiser starts (the base, then random)",
                                     cxxopts::value<int>()->default_value("4"))(
      "max-evals", "cost evaluations per start", cxxopts::value<int>()->default_value("2000"))(
      "algorithm", "NLopt local method: sbplx or bobyqa",
      cxxopts::value<std::string>()->default_value("sbplx"))(
      "seed", "seed of the random starts", cxxopts::value<uint64_t>()->default_value("1"))(
      "noise-seeds", "noisy replays per log (noise levels, floor)",
      cxxopts::value<int>()->default_value("6"))(
      "bootstrap",
      "parametric bootstrap: refits on N sets of logs simulated from the fitted valve (0: none)",
      cxxopts::value<int>()->default_value("0"))("no-plot", "skip the PNG")(
      "json", "print one JSON object on stdout");
  options.parse_positional({"logs"});
  cxxopts::ParseResult r;
  if (!parse_or_help(options, argc, argv, r)) return 0;
  if (!r.count("logs"))
    throw ConfigError("fit: no log given (valverl fit LOG.h5 ... --base V --out F)");
  if (!r.count("base")) throw ConfigError("--base: required (the valve the fit starts from)");
  if (!r.count("out")) throw ConfigError("--out: required (the fitted valve file)");
  FitOptions o;
  o.free = split_list(r["free"].as<std::string>());
  o.starts = r["starts"].as<int>();
  o.max_evals = r["max-evals"].as<int>();
  o.seed = r["seed"].as<uint64_t>();
  o.algorithm = r["algorithm"].as<std::string>();
  o.noise_seeds = r["noise-seeds"].as<int>();
  o.bootstrap = r["bootstrap"].as<int>();
  if (o.bootstrap < 0 || o.bootstrap > 1000)
    throw ConfigError("--bootstrap: value " + std::to_string(o.bootstrap) +
                      " is out of range [0, 1000]");
  if (o.starts < 1 || o.starts > 100)
    throw ConfigError("--starts: value " + std::to_string(o.starts) + " is out of range [1, 100]");
  if (o.max_evals < 10)
    throw ConfigError("--max-evals: value " + std::to_string(o.max_evals) + " is below 10");
  if (o.noise_seeds < 2 || o.noise_seeds > 1000)
    throw ConfigError("--noise-seeds: value " + std::to_string(o.noise_seeds) +
                      " is out of range [2, 1000]");

  const ValveParams base = load_valve(r["base"].as<std::string>());
  std::unique_ptr<ValveParams> truth;
  if (r.count("truth"))
    truth = std::make_unique<ValveParams>(load_valve(r["truth"].as<std::string>()));
  std::vector<ValveLog> logs, val;
  for (const auto& p : r["logs"].as<std::vector<std::string>>()) logs.push_back(read_valve_log(p));
  if (r.count("validate"))
    for (const auto& p : r["validate"].as<std::vector<std::string>>())
      val.push_back(read_valve_log(p));
  for (const auto& l : val)
    for (const auto& w : l.warnings) std::cerr << "warning: " << w << "\n";

  const std::string out = r["out"].as<std::string>();
  FitResult fit = fit_valve(logs, base, o);
  fit.valve.name = r.count("name") ? r["name"].as<std::string>() : fs::path(out).stem().string();
  for (const auto& w : fit.warnings) std::cerr << "warning: " << w << "\n";

  std::vector<LogFit> validation, truth_train, truth_val;
  for (const auto& l : val)
    if (!l.episodes.empty()) validation.push_back(evaluate_log(l, fit.valve.plant, o.noise_seeds));
  if (truth) {
    for (const auto& l : logs)
      if (!l.episodes.empty()) truth_train.push_back(evaluate_log(l, truth->plant, o.noise_seeds));
    for (const auto& l : val)
      if (!l.episodes.empty()) truth_val.push_back(evaluate_log(l, truth->plant, o.noise_seeds));
  }

  // The valve file.
  std::string header = fmt::format("# {}: fitted by valverl fit to {} log(s), base {}.\n",
                                   fit.valve.name, logs.size(), r["base"].as<std::string>());
  header += "# Reproduce: " + command_line(argc, argv) + "\n";
  std::string fixed;
  for (const auto& p : fit.parameters)
    if (!p.identifiable) fixed += (fixed.empty() ? "" : ", ") + p.name;
  header += "# Fitted: " + r["free"].as<std::string>() +
            (fixed.empty() ? "" : "; not identifiable, left at the base's value: " + fixed) + "\n";
  header += fmt::format(
      "# Noise from the residuals: sensor_noise {:.4g}, friction_trial_std {:.4g}, "
      "friction_walk_std {:.4g}.\n",
      fit.sensor_noise, fit.valve.plant.friction_trial_std, fit.valve.plant.friction_walk_std);
  header += "# The method: docs/fitting.md.\n";
  {
    const std::string tmp = out + ".tmp";
    std::ofstream f(tmp);
    f << fitted_valve_yaml(fit.valve, header);
    f.close();
    if (!f) throw std::runtime_error(out + ": cannot write the fitted valve file");
    // It must read back as a valve (every command takes it with --valve) before it replaces
    // whatever file was there.
    load_valve(tmp);
    fs::rename(tmp, out);
  }

  // The report.
  std::string report = r.count("report") ? r["report"].as<std::string>() : "";
  if (report.empty()) {
    fs::path p(out);
    report = (p.parent_path() / (p.stem().string() + "_report")).string();
  }
  fs::create_directories(report);
  nlohmann::json j;
  j["valve"] = out;
  j["base"] = r["base"].as<std::string>();
  j["cost_base"] = fit.cost_base;
  j["cost"] = fit.cost;
  j["evaluations"] = fit.evaluations;
  j["residual_std"] = fit.residual_std;
  j["ess_factor"] = fit.ess_factor;
  j["sensor_noise"] = fit.sensor_noise;
  j["friction_trial_std"] = fit.valve.plant.friction_trial_std;
  j["friction_walk_std"] = fit.valve.plant.friction_walk_std;
  j["warnings"] = fit.warnings;
  for (const auto& p : fit.parameters) {
    nlohmann::json pj = {
        {"name", p.name}, {"base", p.base}, {"value", p.value}, {"identifiable", p.identifiable},
        {"lo", p.lo},     {"hi", p.hi},     {"note", p.note}};
    pj["std"] = std::isfinite(p.std) ? nlohmann::json(p.std) : nlohmann::json();
    if (std::isfinite(p.boot_std)) {
      pj["bootstrap_std"] = p.boot_std;
      pj["bootstrap_bias"] = p.boot_bias;
      pj["bootstrap_rmse"] = p.boot_rmse();
    }
    if (truth) {
      pj["true"] = plant_value(truth->plant, p.name);
    }
    j["parameters"].push_back(pj);
  }
  for (std::size_t i = 0; i < fit.logs.size(); ++i)
    j["fitted_logs"].push_back(log_json(fit.logs[i], truth ? &truth_train[i] : nullptr));
  for (std::size_t i = 0; i < validation.size(); ++i)
    j["validation_logs"].push_back(log_json(validation[i], truth ? &truth_val[i] : nullptr));
  write_json_file(report + "/fit.json", j);
  {
    std::ofstream tr(report + "/traces.csv");
    tr << "set,log,experiment,episode,t,pwm,angle,mean,noisy\n";
    for (const auto& l : logs) write_traces(tr, "fit", l, fit.valve.plant);
    for (const auto& l : val) write_traces(tr, "validate", l, fit.valve.plant);
  }
  bool have_png = false;
  if (!r.count("no-plot")) {
    const std::string script = std::string(VALVERL_SOURCE_DIR) + "/tools/fit/fit_report.py";
    const std::string cmd =
        "/usr/bin/python3 '" + script + "' '" + report + "' > '" + report + "/plot.log' 2>&1";
    have_png = std::system(cmd.c_str()) == 0;
    if (!have_png) std::cerr << "warning: the figure failed (see " << report << "/plot.log)\n";
  }
  {
    std::ofstream md(report + "/fit.md");
    md << markdown(fit, validation, truth_train, truth_val, truth.get(),
                   r["base"].as<std::string>(), base.plant, command_line(argc, argv), have_png);
  }
  j["report"] = report + "/fit.md";

  if (r.count("json")) {
    print_json(j);
  } else {
    std::printf("%s: fitted %zu parameter(s) to %zu log(s); cost %.6g -> %.6g (%d evaluations)\n",
                out.c_str(), fit.parameters.size(), logs.size(), fit.cost_base, fit.cost,
                fit.evaluations);
    for (const auto& p : fit.parameters)
      std::printf(
          "  %-20s base %-10.5g fitted %-10.5g std %s%s\n", p.name.c_str(), p.base, p.value,
          p.identifiable ? fmt::format("{:.2g}", p.std).c_str() : "not identifiable",
          std::isfinite(p.boot_std)
              ? fmt::format("   bootstrap std {:.2g} bias {:+.2g}", p.boot_std, p.boot_bias).c_str()
              : "");
    std::printf("  residual std %.4f, autocorrelation factor %.1f\n", fit.residual_std,
                fit.ess_factor);
    std::printf("  sensor_noise %.4f   friction_trial_std %.3f   friction_walk_std %.3f\n",
                fit.sensor_noise, fit.valve.plant.friction_trial_std,
                fit.valve.plant.friction_walk_std);
    for (const auto& f : fit.logs)
      std::printf("  fit      %s: rmse %.4f (mean replay) %.4f (noisy), floor %.4f\n",
                  f.path.c_str(), f.rmse_mean, f.rmse_realisation, f.floor);
    for (const auto& f : validation)
      std::printf("  validate %s: rmse %.4f (mean replay) %.4f (noisy), floor %.4f\n",
                  f.path.c_str(), f.rmse_mean, f.rmse_realisation, f.floor);
    std::printf("report: %s/fit.md\n", report.c_str());
  }
  return 0;
}

}  // namespace
VALVERL_COMMAND(fit, "Fit a valve file to a valve's own logs (record, then fit)", run_fit);
}  // namespace valverl
