#include "envs/calibration.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/config.h"
#include "envs/simulated_valve.h"
#include "envs/valve_env.h"

namespace valverl {
namespace {

double sample_std(const std::vector<double>& v) {
  double m = 0.0, s = 0.0;
  for (double x : v) m += x / v.size();
  for (double x : v) s += (x - m) * (x - m);
  return v.size() > 1 ? std::sqrt(s / (v.size() - 1)) : 0.0;
}

double sq(double x) { return x * x; }

}  // namespace

// ---- one evaluation --------------------------------------------------------------------------

StaircaseConfig calibration_staircase(const ValveParams& v, double top) {
  StaircaseConfig c;
  c.pwm_max =
      std::isnan(top) ? std::min(1.0, v.paper.pwm_max + kCalibrationStaircaseHeadroom) : top;
  return c;
}

CalibrationEvaluation evaluate_calibration(const ValveParams& v, const CalibrationSetup& setup) {
  CalibrationEvaluation e;
  const int seeds = setup.seeds;
  std::vector<double> as, b1s, b2s;
  for (int k = 0; k < seeds; ++k) {
    SimulatedValve valve(v);
    Rng rng(setup.seed_base + k);
    const ArxModel m = run_identification(valve, rng, setup.identification).model;
    e.models.push_back(m);
    as.push_back(m.a);
    b1s.push_back(m.b1);
    b2s.push_back(m.b2);
  }
  for (int k = 0; k < seeds; ++k) {
    e.a += as[k] / seeds;
    e.b1 += b1s[k] / seeds;
    e.b2 += b2s[k] / seeds;
  }
  e.a_std = sample_std(as);
  e.b1_std = sample_std(b1s);
  e.b2_std = sample_std(b2s);
  if (setup.staircase_repeats > 0) {
    SimulatedValve valve(v);
    Rng rng(setup.staircase_seed);
    StaircaseConfig sc = calibration_staircase(v, setup.staircase_top);
    sc.repeats = setup.staircase_repeats;
    e.staircase = run_staircase(valve, rng, sc);
  }
  e.objective = calibration_objective(e, v.paper, setup.staircase_repeats > 0);
  return e;
}

double calibration_objective(const CalibrationEvaluation& e, const PaperValues& paper,
                             bool with_staircase) {
  double j = sq((e.a - paper.a) / kCalibrationTolA) + sq((e.b1 - paper.b1) / kCalibrationTolB) +
             sq((e.b2 - paper.b2) / kCalibrationTolB);
  if (with_staircase) {
    const double cross = e.staircase.closing_crossing;
    j += std::isnan(cross)
             ? 100.0
             : sq((cross - (paper.pwm_max - kCalibrationClosingAim)) / kCalibrationTolClosing);
  }
  return std::isfinite(j) ? j : 1e9;
}

CalibrationVerdict judge_calibration(const CalibrationEvaluation& e, const PaperValues& paper) {
  CalibrationVerdict v;
  const StaircaseResult& s = e.staircase;
  const double da = std::abs(e.a - paper.a), db1 = std::abs(e.b1 - paper.b1),
               db2 = std::abs(e.b2 - paper.b2);
  v.arx = !e.models.empty() && da <= kCalibrationTolA && db1 <= kCalibrationTolB &&
          db2 <= kCalibrationTolB;
  if (!v.arx)
    v.failures.push_back(
        fmt::format("ARX (a, b1, b2) = ({:.3f}, {:.3f}, {:.3f}) over {} seeds, paper ({}, {}, {}): "
                    "tolerances {}, {}, {}",
                    e.a, e.b1, e.b2, e.models.size(), paper.a, paper.b1, paper.b2, kCalibrationTolA,
                    kCalibrationTolB, kCalibrationTolB));
  // The 1e-9: closing_pwm is a sum of PWM steps, PWM_MAX a decimal.
  v.closing = !std::isnan(s.closing_pwm) &&
              std::abs(s.closing_pwm - paper.pwm_max) <= kCalibrationTolClosing + 1e-9;
  if (!v.closing)
    v.failures.push_back(std::isnan(s.closing_pwm)
                             ? std::string("the plate never reached the stop")
                             : fmt::format("closing PWM {} is not within {} of PWM_MAX {}",
                                           s.closing_pwm, kCalibrationTolClosing, paper.pwm_max));
  // Up branch above the down branch (the plate lags its equilibrium in both directions), and
  // asymmetric: the plate lingers longer at the driven stop than at rest, or the loop's width
  // changes along the range (valve 2's width is nearly uniform and valve 3's lags can tie, so
  // either signature counts).
  const bool lags = !std::isnan(s.stop_lag) && !std::isnan(s.rest_lag);
  v.hysteresis =
      s.max_gap > kCalibrationMinGap && s.gap_low > 0.0 && s.gap_high > 0.0 && lags &&
      (s.stop_lag > s.rest_lag || std::abs(s.gap_asymmetry) > kCalibrationMinGapAsymmetry);
  if (!v.hysteresis)
    v.failures.push_back(fmt::format(
        "hysteresis: max gap {:.4f} (needs > {}), gap low/high {:.4f}/{:.4f} (need > 0), stop "
        "lag {} vs rest lag {} (needs stop > rest) or gap asymmetry {:.3f} (needs |.| > {})",
        s.max_gap, kCalibrationMinGap, s.gap_low, s.gap_high, s.stop_lag, s.rest_lag,
        s.gap_asymmetry, kCalibrationMinGapAsymmetry));
  v.spread = s.spread_mean_std > kCalibrationMinSpread;
  if (!v.spread)
    v.failures.push_back(fmt::format("trial-to-trial spread {:.4f} (needs > {})", s.spread_mean_std,
                                     kCalibrationMinSpread));
  return v;
}

// ---- the search ------------------------------------------------------------------------------

const std::map<std::string, FreeParameter>& calibration_free_parameters() {
  static const std::map<std::string, FreeParameter> table = {
      {"spring_preload", {&PlantParams::spring_preload, 0.0, 1.5, 0.05}},
      {"spring_rise", {&PlantParams::spring_rise, 0.2, 5.0, 0.15}},
      {"spring_cubic", {&PlantParams::spring_cubic, 0.0, 1.0, 0.08}},
      {"viscous", {&PlantParams::viscous, 0.0, 0.5, 0.02}},
      {"latency_s", {&PlantParams::latency_s, 0.0, 0.045, 0.003}},
      {"coulomb_opening", {&PlantParams::coulomb_opening, 0.0, 0.3, 0.005}},
      {"coulomb_closing", {&PlantParams::coulomb_closing, 0.0, 0.3, 0.005}},
      {"coulomb_growth", {&PlantParams::coulomb_growth, 0.0, 3.0, 0.1}},
      {"stiction_ratio", {&PlantParams::stiction_ratio, 1.0, 4.0, 0.1}},
      {"stiction_ratio_stop", {&PlantParams::stiction_ratio_stop, 1.0, 5.0, 0.2}},
      {"torque_constant", {&PlantParams::torque_constant, 0.05, 2.0, 0.03}},
  };
  return table;
}

std::vector<double> nelder_mead(const std::function<double(const std::vector<double>&)>& f,
                                std::vector<double> x0, const std::vector<double>& step,
                                const std::vector<double>& lo, const std::vector<double>& hi,
                                int max_evals, double tol,
                                const std::function<void(int evals, double best)>& progress,
                                int* evals_out) {
  const size_t n = x0.size();
  auto clamp = [&](std::vector<double> x) {
    for (size_t i = 0; i < n; ++i) x[i] = std::min(hi[i], std::max(lo[i], x[i]));
    return x;
  };
  std::vector<std::vector<double>> p(n + 1, clamp(x0));
  for (size_t i = 0; i < n; ++i) {
    p[i + 1][i] += step[i];
    if (p[i + 1][i] > hi[i]) p[i + 1][i] = x0[i] - step[i];
    p[i + 1] = clamp(p[i + 1]);
  }
  std::vector<double> fv(n + 1);
  int evals = 0;
  auto eval = [&](const std::vector<double>& x) {
    ++evals;
    return f(x);
  };
  for (size_t i = 0; i <= n; ++i) fv[i] = eval(p[i]);
  while (evals < max_evals) {
    // Order the simplex.
    std::vector<size_t> idx(n + 1);
    for (size_t i = 0; i <= n; ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return fv[a] < fv[b]; });
    std::vector<std::vector<double>> ps;
    std::vector<double> fs;
    for (size_t i : idx) {
      ps.push_back(p[i]);
      fs.push_back(fv[i]);
    }
    p = ps;
    fv = fs;
    if (progress) progress(evals, fv[0]);
    if (fv[n] - fv[0] < tol) break;
    std::vector<double> c(n, 0.0);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j) c[j] += p[i][j] / n;
    auto along = [&](double t) {
      std::vector<double> x(n);
      for (size_t j = 0; j < n; ++j) x[j] = c[j] + t * (p[n][j] - c[j]);
      return clamp(x);
    };
    const auto xr = along(-1.0);
    const double fr = eval(xr);
    if (fr < fv[0]) {
      const auto xe = along(-2.0);
      const double fe = eval(xe);
      if (fe < fr) {
        p[n] = xe;
        fv[n] = fe;
      } else {
        p[n] = xr;
        fv[n] = fr;
      }
    } else if (fr < fv[n - 1]) {
      p[n] = xr;
      fv[n] = fr;
    } else {
      const bool outside = fr < fv[n];
      const auto xc = along(outside ? -0.5 : 0.5);
      const double fc = eval(xc);
      if (fc < (outside ? fr : fv[n])) {
        p[n] = xc;
        fv[n] = fc;
      } else {
        for (size_t i = 1; i <= n; ++i) {
          for (size_t j = 0; j < n; ++j) p[i][j] = p[0][j] + 0.5 * (p[i][j] - p[0][j]);
          fv[i] = eval(p[i]);
        }
      }
    }
  }
  size_t best = 0;
  for (size_t i = 1; i <= n; ++i)
    if (fv[i] < fv[best]) best = i;
  if (evals_out) *evals_out = evals;
  return p[best];
}

CalibrationSearchResult search_calibration(const ValveParams& v, const CalibrationSearch& search,
                                           const std::function<void(int, double)>& progress) {
  const auto& table = calibration_free_parameters();
  std::vector<double> x0, step, lo, hi;
  for (const auto& name : search.free) {
    auto it = table.find(name);
    if (it == table.end()) {
      std::string known;
      for (const auto& kv : table) known += (known.empty() ? "" : ", ") + kv.first;
      throw ConfigError("unknown parameter '" + name + "' (known: " + known + ")");
    }
    x0.push_back(v.plant.*(it->second.field));
    step.push_back(it->second.step);
    lo.push_back(it->second.lo);
    hi.push_back(it->second.hi);
  }
  auto with = [&](const std::vector<double>& x) {
    ValveParams out = v;
    for (size_t i = 0; i < search.free.size(); ++i)
      out.plant.*(table.at(search.free[i]).field) = x[i];
    return out;
  };
  CalibrationSetup setup;
  setup.identification = search.identification;
  setup.seed_base = search.seed_base;
  setup.seeds = search.seeds;
  setup.staircase_seed = search.seed_base + 500;
  setup.staircase_repeats = search.staircase_repeats;
  auto objective = [&](const std::vector<double>& x) {
    return evaluate_calibration(with(x), setup).objective;
  };
  CalibrationSearchResult r;
  r.objective_before = objective(x0);
  r.best = nelder_mead(objective, x0, step, lo, hi, search.max_evals, search.tol, progress,
                       &r.evaluations);
  r.valve = with(r.best);
  r.objective_after = objective(r.best);
  return r;
}

// ---- robustness and the closed loop ----------------------------------------------------------

CalibrationRobustness calibration_robustness(const ValveParams& v, const CalibrationSetup& setup,
                                             int groups) {
  constexpr uint64_t kGroupSeedBase = 5000;
  CalibrationRobustness r;
  r.groups = groups;
  for (int g = 0; g < groups; ++g) {
    CalibrationSetup s = setup;
    s.seed_base = kGroupSeedBase + static_cast<uint64_t>(g) * setup.seeds;
    s.staircase_seed = kGroupSeedBase + 100000 + g;
    const CalibrationEvaluation e = evaluate_calibration(v, s);
    const CalibrationVerdict verdict = judge_calibration(e, v.paper);
    r.arx_ok += verdict.arx;
    r.closing_ok += verdict.closing;
    r.hysteresis_ok += verdict.hysteresis;
    r.spread_ok += verdict.spread;
    r.worst_a = std::max(r.worst_a, std::abs(e.a - v.paper.a));
    r.worst_b1 = std::max(r.worst_b1, std::abs(e.b1 - v.paper.b1));
    r.worst_b2 = std::max(r.worst_b2, std::abs(e.b2 - v.paper.b2));
  }
  return r;
}

std::vector<TrackingBand> tracking_bands(const ValveParams& v,
                                         const std::function<double(const Observation&)>& policy,
                                         int episodes, uint64_t seed, std::ostream* trace) {
  constexpr double kOscillationP2p = 0.03;
  constexpr int kHold = 100, kSteadyFrom = 40;
  std::vector<TrackingBand> bands = {
      {"low (ref < 0.35)", 0.0, 0.35}, {"mid", 0.35, 0.65}, {"high (ref >= 0.65)", 0.65, 1.01}};
  EnvConfig ec;
  ec.schedule = "5s";
  ec.episode_steps = 4 * kHold;
  ec.initial = "rest";
  ValveEnv env(ec, v, std::make_unique<SimulatedValve>(v));
  std::vector<double> se(bands.size(), 0.0);
  std::vector<int> n(bands.size(), 0);
  for (int ep = 0; ep < episodes; ++ep) {
    Observation x = env.reset(seed + ep);
    for (int h = 0; h < 4; ++h) {
      const double ref = x[valve_obs::kReference];
      std::vector<double> err;
      for (int k = 0; k < kHold; ++k) {
        const double u = policy(x);
        const StepResult& r = env.step(u);
        if (trace)
          *trace << ep << "," << r.info.time_s << "," << ref << "," << r.info.output << "," << u
                 << "\n";
        if (k >= kSteadyFrom) err.push_back(r.info.output - ref);
        x = r.observation;
      }
      size_t b = 0;
      while (b + 1 < bands.size() && ref >= bands[b].hi) ++b;
      TrackingBand& band = bands[b];
      const auto [mn, mx] = std::minmax_element(err.begin(), err.end());
      int crossings = 0;
      for (size_t k = 1; k < err.size(); ++k) crossings += (err[k] > 0) != (err[k - 1] > 0);
      ++band.holds;
      band.p2p += *mx - *mn;
      band.oscillating += (*mx - *mn > kOscillationP2p && crossings >= 2);
      for (double e : err) se[b] += e * e;
      n[b] += static_cast<int>(err.size());
    }
  }
  for (size_t b = 0; b < bands.size(); ++b) {
    if (bands[b].holds) bands[b].p2p /= bands[b].holds;
    bands[b].rmse = n[b] ? std::sqrt(se[b] / n[b]) : 0.0;
  }
  return bands;
}

}  // namespace valverl
