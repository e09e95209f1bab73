#include "envs/fitting.h"

#include <H5Cpp.h>
#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <nlopt.hpp>
#include <sstream>

#include "core/config.h"

namespace valverl {

size_t ValveLog::samples() const {
  size_t n = 0;
  for (const auto& e : episodes) n += e.pwm.size();
  return n;
}

// ---- logs ------------------------------------------------------------------------------------

namespace {

bool link_exists(const H5::H5File& f, const std::string& name) {
  // Each component must exist before the next can be asked about.
  std::string at;
  std::stringstream ss(name);
  std::string part;
  while (std::getline(ss, part, '/')) {
    at += (at.empty() ? "" : "/") + part;
    if (H5Lexists(f.getId(), at.c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return true;
}

std::vector<double> read_doubles(const H5::H5File& f, const std::string& path,
                                 const std::string& name) {
  try {
    H5::DataSet ds = f.openDataSet(name);
    hsize_t n[1] = {0};
    if (ds.getSpace().getSimpleExtentNdims() != 1)
      throw ConfigError(path + ": dataset '" + name + "' is not one column");
    ds.getSpace().getSimpleExtentDims(n);
    std::vector<double> out(n[0]);
    if (n[0]) ds.read(out.data(), H5::PredType::NATIVE_DOUBLE);
    return out;
  } catch (const H5::Exception& e) {
    throw ConfigError(path + ": cannot read '" + name + "' (" + e.getDetailMsg() +
                      "): a truncated or damaged log?");
  }
}

std::string read_string_attribute(const H5::H5File& f, const std::string& name) {
  if (!f.attrExists(name)) return "";
  H5::Attribute a = f.openAttribute(name);
  std::string s;
  a.read(a.getStrType(), s);
  return s;
}

bool all_finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

void mark_valve_log(RunLog& log, const std::string& experiment, int prbs_start) {
  log.set_attribute("experiment", experiment);
  log.set_attribute("prbs_start", std::to_string(prbs_start));
}

void write_log_episode(RunLog& log, int episode, const std::vector<LoggedSample>& samples,
                       double period_s, const Row& summary) {
  for (std::size_t t = 0; t < samples.size(); ++t) {
    StepRecord s;
    s.t = double(t);
    s.time_s = double(t + 1) * period_s;
    s.reference = NAN;
    s.angle = s.observed_angle = samples[t].angle;
    s.control = s.applied_control = samples[t].pwm;
    s.plate_angle = samples[t].plate_angle;
    s.cost = NAN;
    log.record_step(episode, s);
  }
  log.end_episode(summary);
}

namespace {

// The integer attribute `name` (a string, as RunLog writes them) within [lo, hi].
int int_attribute(const std::string& path, const std::string& name, const std::string& text, int lo,
                  int hi) {
  std::size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || v < lo || v > hi)
    throw ConfigError(fmt::format("{}: attribute '{}' is '{}', not an integer in [{}, {}]", path,
                                  name, text, lo, hi));
  return v;
}

ValveLog read_checked(const std::string& path);

}  // namespace

ValveLog read_valve_log(const std::string& path) {
  // Whatever the file holds, the error names it: an HDF5, YAML or number error deep in a
  // damaged log would otherwise reach the user without the file's name.
  try {
    return read_checked(path);
  } catch (const ConfigError&) {
    throw;
  } catch (const H5::Exception& e) {
    throw ConfigError(path + ": not a readable HDF5 run log, truncated or damaged (" +
                      e.getFuncName() + ": " + e.getDetailMsg() + ")");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path + ": dataset 'config' is not the YAML a run log holds (" + e.what() +
                      ")");
  } catch (const std::exception& e) {
    throw ConfigError(path + ": not a readable run log (" + e.what() + ")");
  }
}

namespace {
ValveLog read_checked(const std::string& path) {
  namespace fs = std::filesystem;
  if (!fs::exists(path)) throw ConfigError(path + ": no such log file");
  H5::Exception::dontPrint();
  ValveLog log;
  log.path = path;
  H5::H5File f;
  try {
    f = H5::H5File(path, H5F_ACC_RDONLY);
  } catch (const H5::Exception& e) {
    throw ConfigError(path + ": not a readable HDF5 run log, truncated or damaged (" +
                      e.getDetailMsg() + ")");
  }
  for (const char* c : {"steps/episode", "steps/time_s", "steps/angle"})
    if (!link_exists(f, c))
      throw ConfigError(path + ": no dataset '" + c + "': not a run log of a valve experiment");
  const std::vector<double> episode = read_doubles(f, path, "steps/episode");
  const std::vector<double> time = read_doubles(f, path, "steps/time_s");
  const std::vector<double> angle = read_doubles(f, path, "steps/angle");
  // The PWM the valve got: after injected control noise where the run had it.
  std::vector<double> pwm;
  std::string pwm_name;
  for (const char* c : {"steps/applied_control", "steps/control"}) {
    if (!link_exists(f, c)) continue;
    std::vector<double> v = read_doubles(f, path, c);
    if (!v.empty() && all_finite(v)) {
      pwm = std::move(v);
      pwm_name = c;
      break;
    }
  }
  if (pwm.empty())
    throw ConfigError(path + ": no PWM: neither 'steps/applied_control' nor 'steps/control' " +
                      "holds a finite value for every sample");
  if (episode.size() != angle.size() || time.size() != angle.size() || pwm.size() != angle.size())
    throw ConfigError(path + ": the step columns have different lengths (" +
                      std::to_string(angle.size()) + " angles, " + std::to_string(pwm.size()) +
                      " PWM): a truncated log?");
  if (angle.empty()) throw ConfigError(path + ": the log has no samples");
  for (std::size_t k = 0; k < episode.size(); ++k)
    if (!(episode[k] >= 0.0 && episode[k] < 1e9 && episode[k] == std::floor(episode[k])))
      throw ConfigError(fmt::format(
          "{}: dataset 'steps/episode', sample {}: {} is not an episode number (an integer >= 0)",
          path, k, episode[k]));

  log.experiment = read_string_attribute(f, "experiment");
  const std::string start = read_string_attribute(f, "prbs_start");
  if (!start.empty())
    log.prbs_start = int_attribute(path, "prbs_start", start, 0, int(angle.size()) - 1);
  // board record marks a log it could not finish (the link lost, the board faulted): its
  // complete episodes are usable, but it is not the experiment that was asked for.
  const std::string recording = read_string_attribute(f, "recording");
  if (!recording.empty() && recording != "complete")
    log.warnings.push_back(
        fmt::format("{}: an incomplete recording ({}): only the episodes it completed are used",
                    path, recording));
  if (log.experiment.empty() && link_exists(f, "config")) {
    // Logs written before the experiment attribute: the writing command names it.
    H5::DataSet ds = f.openDataSet("config");
    std::string text;
    ds.read(text, ds.getStrType());
    const YAML::Node cfg = YAML::Load(text);
    const std::string cmd = cfg["command"] ? cfg["command"].as<std::string>() : "";
    log.experiment = cmd == "hysteresis" ? "staircase" : cmd == "eval" ? "steps" : cmd;
  }

  std::size_t i = 0;
  while (i < angle.size()) {
    std::size_t j = i;
    while (j < angle.size() && episode[j] == episode[i]) ++j;
    LogEpisode ep;
    ep.index = static_cast<int>(episode[i]);
    const std::string where = fmt::format("{}: episode {}", path, ep.index);
    for (std::size_t k = i; k < j; ++k) {
      if (!std::isfinite(angle[k]))
        throw ConfigError(fmt::format("{}, sample {}: 'steps/angle' is not finite", where, k - i));
      if (pwm[k] < 0.0 || pwm[k] > 1.0)
        throw ConfigError(fmt::format("{}, sample {}: PWM ('{}') {} is outside [0, 1]", where,
                                      k - i, pwm_name, pwm[k]));
      if (k > i) {
        const double dt = time[k] - time[k - 1];
        if (!(std::abs(dt - kFitPeriod) <= 1e-3 * kFitPeriod + 1e-9))
          throw ConfigError(fmt::format(
              "{}, sample {}: 'steps/time_s' is {:.4g} s after the previous sample; the valve "
              "is sampled every {} s (section II-A): a log at another sample period cannot be "
              "replayed",
              where, k - i, dt, kFitPeriod));
      }
    }
    ep.pwm.assign(pwm.begin() + i, pwm.begin() + j);
    ep.angle.assign(angle.begin() + i, angle.begin() + j);
    i = j;
    const bool on_stop = std::all_of(ep.angle.begin(), ep.angle.end(), [](double a) {
      return a <= kFitStopBand || a >= 1.0 - kFitStopBand;
    });
    if (on_stop) {
      log.warnings.push_back(fmt::format(
          "{}: the plate is on a stop throughout ({} samples): it determines no parameter and "
          "is left out",
          where, ep.angle.size()));
      continue;
    }
    if (ep.angle.size() < 10) {
      log.warnings.push_back(fmt::format("{}: only {} samples, left out", where, ep.angle.size()));
      continue;
    }
    if (ep.angle.front() < 1.0 - kFitRestTolerance)
      throw ConfigError(fmt::format(
          "{}: starts at angle {:.3f}, not at rest (1): each episode is replayed from rest, so "
          "record it from rest (eval --initial rest; identify, hysteresis and board record do)",
          where, ep.angle.front()));
    log.episodes.push_back(std::move(ep));
  }
  if (log.episodes.empty())
    log.warnings.push_back(path + ": no episode moves the plate off its stops: this log " +
                           "determines no parameter");
  return log;
}
}  // namespace

// ---- replay ----------------------------------------------------------------------------------

namespace {
PlantState trial_state(const ValvePlant& plant, const PlantParams& p, const EpisodeStart& start) {
  PlantState s = plant.rest_state();
  s.friction_trial = start.friction_log;
  s.friction_walk = 0.0;
  s.friction_scale = std::exp(start.friction_log);
  s.winding_rise =
      std::isnan(start.winding_rise) ? 0.5 * p.winding_temp_spread : start.winding_rise;
  return s;
}

// The replay every form shares: the warm-up at rest, then the log's PWM sample by sample,
// each sample's output read by `read(state)`.
template <class Read>
std::vector<double> replay(const ValvePlant& plant, PlantState s, const LogEpisode& ep, Rng& rng,
                           Read read) {
  for (int k = 0; k < kFitWarmupSamples; ++k) s = plant.step(s, 0.0, kFitPeriod, rng);
  std::vector<double> out(ep.pwm.size());
  for (std::size_t t = 0; t < ep.pwm.size(); ++t) {
    s = plant.step(s, ep.pwm[t], kFitPeriod, rng);
    out[t] = read(s);
  }
  return out;
}
}  // namespace

std::vector<double> replay_mean(const PlantParams& p, const LogEpisode& ep,
                                const EpisodeStart& start) {
  PlantParams q = p;
  q.friction_walk_std = 0.0;
  const ValvePlant plant(q);
  PlantState s = trial_state(plant, p, start);
  Rng rng(0);  // unused: the walk is off
  return replay(plant, s, ep, rng, [&](const PlantState& x) { return plant.normalised_angle(x); });
}

std::vector<double> replay_walk(const PlantParams& p, const LogEpisode& ep,
                                const EpisodeStart& start, uint64_t seed) {
  const ValvePlant plant(p);
  Rng rng(seed);
  PlantState s = trial_state(plant, p, start);
  s.friction_walk = p.friction_walk_std * rng.normal();  // the walk's stationary start
  s.friction_scale = std::exp(s.friction_trial + s.friction_walk);
  return replay(plant, s, ep, rng,
                [&](const PlantState& x) { return plant.sensor_reading(x, rng); });
}

std::vector<double> replay_noisy(const PlantParams& p, const LogEpisode& ep, uint64_t seed) {
  const ValvePlant plant(p);
  Rng rng(seed);
  PlantState s = plant.rest_state();
  plant.begin_episode(s, rng);
  return replay(plant, s, ep, rng,
                [&](const PlantState& x) { return plant.sensor_reading(x, rng); });
}

double rmse(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return a.empty() ? 0.0 : std::sqrt(s / a.size());
}

// ---- the fit ---------------------------------------------------------------------------------

namespace {

struct FreeSpec {
  double PlantParams::*field;
  bool log_scale;         // searched in log space (a positive scale); else linear
  double lin_lo, lin_hi;  // the linear box (within the documented range)
};

const std::map<std::string, FreeSpec>& free_table() {
  static const std::map<std::string, FreeSpec> t = {
      {"inertia", {&PlantParams::inertia, true, 0, 0}},
      {"viscous", {&PlantParams::viscous, true, 0, 0}},
      {"torque_constant", {&PlantParams::torque_constant, true, 0, 0}},
      {"resistance", {&PlantParams::resistance, true, 0, 0}},
      {"spring_preload", {&PlantParams::spring_preload, true, 0, 0}},
      {"spring_rise", {&PlantParams::spring_rise, true, 0, 0}},
      {"spring_cubic", {&PlantParams::spring_cubic, false, 0.0, 1.0}},
      {"coulomb_opening", {&PlantParams::coulomb_opening, true, 0, 0}},
      {"coulomb_closing", {&PlantParams::coulomb_closing, true, 0, 0}},
      {"coulomb_growth", {&PlantParams::coulomb_growth, false, 0.0, 3.0}},
      {"stiction_ratio", {&PlantParams::stiction_ratio, false, 1.0, 5.0}},
      {"stiction_ratio_stop", {&PlantParams::stiction_ratio_stop, false, 1.0, 5.0}},
      {"latency_s", {&PlantParams::latency_s, false, 0.0, 0.049}},
  };
  return t;
}

// The documented range of a plant key (PlantParams::visit).
struct RangeOf {
  std::string key;
  Range found;
  void grab() {}
  void grab(const Range& r) { found = r; }
  template <class X>
  void grab(const X&) {}
  template <class T, class... C>
  void operator()(const char* k, T&, const char*, const C&... c) {
    if (key == k) grab(c...);
  }
};

Range documented_range(const std::string& key) {
  RangeOf r{key, {}};
  PlantParams p;
  p.visit(r);
  return r.found;
}

struct Axis {
  std::string name;
  FreeSpec spec;
  double base, lo, hi;
  double value(double z) const {
    z = std::clamp(z, 0.0, 1.0);
    return spec.log_scale ? std::exp(std::log(lo) + z * (std::log(hi) - std::log(lo)))
                          : lo + z * (hi - lo);
  }
  double z_of(double v) const {
    return spec.log_scale ? (std::log(v) - std::log(lo)) / (std::log(hi) - std::log(lo))
                          : (v - lo) / (hi - lo);
  }
  double dvalue_dz(double z) const {
    return spec.log_scale ? value(z) * (std::log(hi) - std::log(lo)) : hi - lo;
  }
};

Axis make_axis(const std::string& name, const PlantParams& base, double factor) {
  const auto it = free_table().find(name);
  if (it == free_table().end()) {
    std::string known;
    for (const auto& kv : free_table()) known += (known.empty() ? "" : ", ") + kv.first;
    throw ConfigError("--free: '" + name + "' is not a plant parameter the fit can free (" + known +
                      ")");
  }
  Axis a{name, it->second, base.*(it->second.field), 0, 0};
  const Range doc = documented_range(name);
  if (a.spec.log_scale) {
    if (!(a.base > 0.0))
      throw ConfigError("--free: '" + name + "' is 0 in the base valve; a scale cannot be " +
                        "searched from 0 (give the base a positive value)");
    a.lo = std::max(doc.lo > 0.0 ? doc.lo : 0.0, a.base / factor);
    a.hi = std::min(doc.hi, a.base * factor);
  } else {
    a.lo = std::max(doc.lo, a.spec.lin_lo);
    a.hi = std::min(doc.hi, std::max(a.spec.lin_hi, a.base));
  }
  return a;
}

// One log's data for the fit: its episodes and its weight (each log counts equally).
struct FitData {
  std::vector<const ValveLog*> logs;
  std::vector<double> weight;  // per log: 1 / (samples x logs)
};

// The per-episode nuisances: log friction level within 3 sigma of the base's trial spread,
// winding start temperature within the base's spread (each only where the base varies it).
struct Nuisance {
  bool friction = false, winding = false;
  double friction_half = 0.0, winding_max = 0.0;
  int per_episode() const { return int(friction) + int(winding); }
  static Nuisance of(const PlantParams& base) {
    Nuisance n;
    n.friction = base.friction_trial_std > 0.0;
    n.friction_half = 3.0 * base.friction_trial_std;
    n.winding = base.winding_temp_spread > 0.0;
    n.winding_max = base.winding_temp_spread;
    return n;
  }
  EpisodeStart start(const double* z) const {
    EpisodeStart e;
    int k = 0;
    if (friction) e.friction_log = -friction_half + 2.0 * friction_half * z[k++];
    if (winding) e.winding_rise = winding_max * z[k++];
    return e;
  }
};

class Problem {
 public:
  Problem(const FitData& d, const PlantParams& base, std::vector<Axis> axes, Nuisance nuisance)
      : d_(d), base_(base), axes_(std::move(axes)), nuisance_(nuisance) {
    for (const ValveLog* l : d_.logs) episodes_ += l->episodes.size();
  }

  std::size_t size() const { return axes_.size() + episodes_ * nuisance_.per_episode(); }
  PlantParams params(const std::vector<double>& z) const {
    PlantParams p = base_;
    for (std::size_t i = 0; i < axes_.size(); ++i) p.*(axes_[i].spec.field) = axes_[i].value(z[i]);
    return p;
  }
  // The nuisances are centred over the episodes: the mean log friction level is 0 and the
  // mean start temperature the middle of the spread, as in the plant's own draws. Otherwise
  // a common friction level would trade with the Coulomb levels (only their product acts) and
  // a common temperature with the motor's gain.
  std::vector<EpisodeStart> starts(const std::vector<double>& z) const {
    std::vector<EpisodeStart> out;
    for (std::size_t e = 0; e < episodes_; ++e)
      out.push_back(nuisance_.start(z.data() + axes_.size() + e * nuisance_.per_episode()));
    if (out.empty()) return out;
    double mf = 0.0, mt = 0.0;
    for (const auto& s : out) {
      mf += s.friction_log / out.size();
      if (nuisance_.winding) mt += s.winding_rise / out.size();
    }
    for (auto& s : out) {
      s.friction_log -= mf;
      if (nuisance_.winding)
        s.winding_rise = std::clamp(s.winding_rise - mt + 0.5 * nuisance_.winding_max, 0.0,
                                    nuisance_.winding_max);
    }
    return out;
  }
  // Weighted residuals sqrt(w) (sim - log), and the raw ones.
  void residuals(const std::vector<double>& z, std::vector<double>& weighted,
                 std::vector<double>* raw = nullptr) const {
    const PlantParams p = params(z);
    const std::vector<EpisodeStart> st = starts(z);
    weighted.clear();
    if (raw) raw->clear();
    std::size_t e = 0;
    for (std::size_t l = 0; l < d_.logs.size(); ++l) {
      const double sw = std::sqrt(d_.weight[l]);
      for (const auto& ep : d_.logs[l]->episodes) {
        const std::vector<double> sim = replay_mean(p, ep, st[e++]);
        for (std::size_t t = 0; t < sim.size(); ++t) {
          const double r = sim[t] - ep.angle[t];
          weighted.push_back(sw * r);
          if (raw) raw->push_back(r);
        }
      }
    }
  }
  double cost(const std::vector<double>& z) {
    ++evals_;
    std::vector<double> r;
    residuals(z, r);
    double s = 0.0;
    for (double x : r) s += x * x;
    if (!std::isfinite(s)) s = 1e9;
    if (s < best_) {
      best_ = s;
      best_z_ = z;
    }
    return s;
  }
  const std::vector<Axis>& axes() const { return axes_; }
  int evals() const { return evals_; }
  double best() const { return best_; }
  const std::vector<double>& best_z() const { return best_z_; }
  void reset_best() {
    best_ = std::numeric_limits<double>::infinity();
    best_z_.clear();
  }

 private:
  const FitData& d_;
  PlantParams base_;
  std::vector<Axis> axes_;
  Nuisance nuisance_;
  std::size_t episodes_ = 0;
  int evals_ = 0;
  double best_ = std::numeric_limits<double>::infinity();
  std::vector<double> best_z_;
};

double nlopt_cost(unsigned n, const double* x, double*, void* data) {
  return static_cast<Problem*>(data)->cost(std::vector<double>(x, x + n));
}

// The NLopt local method (`algorithm`) from `z0` inside the unit box; the best point seen (an NLopt
// stop by roundoff still leaves a usable point).
std::vector<double> local_fit(Problem& pr, const std::vector<double>& z0, int max_evals,
                              const std::string& algorithm) {
  const unsigned n = static_cast<unsigned>(z0.size());
  pr.reset_best();
  nlopt::opt opt(algorithm == "sbplx" ? nlopt::LN_SBPLX : nlopt::LN_BOBYQA, n);
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_min_objective(nlopt_cost, &pr);
  opt.set_maxeval(max_evals);
  opt.set_xtol_abs(1e-5);
  opt.set_ftol_rel(1e-9);
  opt.set_initial_step(std::vector<double>(n, 0.08));
  std::vector<double> x = z0;
  for (double& v : x) v = std::clamp(v, 0.0, 1.0);
  double f = 0.0;
  try {
    opt.optimize(x, f);
  } catch (const nlopt::roundoff_limited&) {
  } catch (const std::runtime_error&) {
  }
  return pr.best_z().empty() ? x : pr.best_z();
}

// Gauss-Newton covariance of z at `z` (see the header), and each column's norm.
struct Curvature {
  std::vector<double> std_z;
  std::vector<double> column_norm;
  double sigma = 0.0;       // residual std
  double ess_factor = 1.0;  // 1 + 2 sum of the residual autocorrelations
};

Curvature curvature(const Problem& pr, const std::vector<double>& z, const FitData& d) {
  const std::size_t n = z.size();
  std::vector<double> r0, raw;
  pr.residuals(z, r0, &raw);
  const std::size_t m = r0.size();
  Eigen::MatrixXd J(m, n);
  for (std::size_t i = 0; i < n; ++i) {
    const double h = 0.01;
    std::vector<double> zp = z, zm = z;
    zp[i] = std::min(1.0, z[i] + h);
    zm[i] = std::max(0.0, z[i] - h);
    std::vector<double> rp, rm;
    pr.residuals(zp, rp);
    pr.residuals(zm, rm);
    for (std::size_t k = 0; k < m; ++k) J(k, i) = (rp[k] - rm[k]) / (zp[i] - zm[i]);
  }
  Curvature c;
  // Weighted least squares: cov = A^-1 (sum_l c_l s_l^2 J_l' W_l^2 J_l) A^-1 with A = J'WJ
  // (J is already scaled by sqrt(W)), each log l with its own residual variance s_l^2 and
  // autocorrelation inflation c_l: a noisy staircase does not blur what a clean PRBS pins down.
  const Eigen::MatrixXd A = J.transpose() * J;
  Eigen::MatrixXd meat = Eigen::MatrixXd::Zero(n, n);
  std::size_t row = 0;
  double ss_all = 0.0, c_all = 0.0;
  for (std::size_t l = 0; l < d.logs.size(); ++l) {
    const std::size_t rows = d.logs[l]->samples();
    double ss = 0.0;
    for (std::size_t k = row; k < row + rows; ++k) ss += raw[k] * raw[k];
    const double var = ss / std::max<std::size_t>(rows, 1);
    // Autocorrelation pooled over the log's episodes, summed until it falls below 0.05.
    double factor = 1.0;
    for (int lag = 1; lag <= 400 && var > 0.0; ++lag) {
      double s = 0.0;
      std::size_t cnt = 0, o = row;
      for (const auto& ep : d.logs[l]->episodes) {
        for (std::size_t t = lag; t < ep.pwm.size(); ++t, ++cnt) s += raw[o + t] * raw[o + t - lag];
        o += ep.pwm.size();
      }
      if (!cnt) break;
      const double rho = s / cnt / var;
      if (rho < 0.05) break;
      factor += 2.0 * rho;
    }
    const Eigen::MatrixXd Jl = J.middleRows(row, rows) * std::sqrt(d.weight[l]);
    meat += factor * var * (Jl.transpose() * Jl);
    ss_all += ss;
    c_all += factor * double(rows);
    row += rows;
  }
  c.sigma = std::sqrt(ss_all / std::max<double>(1.0, double(m)));
  c.ess_factor = c_all / std::max<double>(1.0, double(m));
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(A);
  const Eigen::VectorXd lam = es.eigenvalues();
  const double lmax = lam.cwiseAbs().maxCoeff();
  Eigen::VectorXd inv(n);
  for (std::size_t i = 0; i < n; ++i)
    inv(i) = lam(i) > 1e-10 * std::max(lmax, 1e-300) ? 1.0 / lam(i) : 1e20;
  const Eigen::MatrixXd Ainv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  const Eigen::MatrixXd cov = Ainv * meat * Ainv;
  for (std::size_t i = 0; i < n; ++i) {
    c.std_z.push_back(std::sqrt(std::max(0.0, cov(i, i))));
    c.column_norm.push_back(J.col(i).norm());
  }
  return c;
}

}  // namespace

std::vector<std::string> fit_parameter_names() {
  std::vector<std::string> out;
  for (const auto& kv : free_table()) out.push_back(kv.first);
  return out;
}

double plant_value(const PlantParams& p, const std::string& key) {
  const auto it = free_table().find(key);
  if (it == free_table().end()) throw ConfigError("'" + key + "' is not a fittable plant key");
  return p.*(it->second.field);
}

std::vector<std::string> default_fit_free() {
  return {"inertia",      "viscous",         "spring_preload",  "spring_rise",
          "spring_cubic", "coulomb_opening", "coulomb_closing", "latency_s"};
}

LogFit evaluate_log(const ValveLog& log, const PlantParams& p, int noise_seeds) {
  LogFit f;
  f.path = log.path;
  f.experiment = log.experiment;
  f.samples = log.samples();
  double sm = 0.0, sr = 0.0, sf = 0.0;
  int pairs = 0;
  for (const auto& ep : log.episodes) {
    const std::vector<double> mean = replay_mean(p, ep);
    const double n = double(ep.pwm.size());
    const double e = rmse(mean, ep.angle);
    sm += e * e * n;
    double er = 0.0, ef = 0.0;
    std::vector<std::vector<double>> noisy;
    for (int s = 0; s < noise_seeds; ++s) {
      noisy.push_back(replay_noisy(p, ep, 7001 + 7919 * uint64_t(s) + uint64_t(ep.index)));
      const double x = rmse(noisy.back(), ep.angle);
      er += x * x;
    }
    for (int s = 0; s + 1 < noise_seeds; s += 2) {
      const double x = rmse(noisy[s], noisy[s + 1]);
      ef += x * x;
    }
    sr += er / std::max(noise_seeds, 1) * n;
    sf += ef / std::max(noise_seeds / 2, 1) * n;
    pairs = std::max(pairs, noise_seeds / 2);
  }
  if (log.experiment == "prbs" && log.prbs_start > 0) {
    // angle[t] follows pwm[t]; fit_arx wants the sample before the first control too.
    auto arx = [&](const std::vector<double>& angle, const std::vector<double>& pwm) {
      const std::size_t s0 = static_cast<std::size_t>(log.prbs_start);
      std::vector<double> a(angle.begin() + (s0 - 1), angle.end());
      std::vector<double> u(pwm.begin() + s0, pwm.end());
      return fit_arx(a, u);
    };
    int k_log = 0, k_fit = 0;
    ArxModel sum_log, sum_fit;
    auto add = [](ArxModel& acc, const ArxModel& m) {
      acc.a += m.a;
      acc.b1 += m.b1;
      acc.b2 += m.b2;
      acc.rmse += m.rmse;
    };
    for (const auto& ep : log.episodes) {
      if (ep.pwm.size() <= static_cast<std::size_t>(log.prbs_start) + 10) continue;
      add(sum_log, arx(ep.angle, ep.pwm));
      ++k_log;
      for (int s = 0; s < std::max(noise_seeds, 1); ++s) {
        add(sum_fit,
            arx(replay_noisy(p, ep, 9001 + 7919 * uint64_t(s) + uint64_t(ep.index)), ep.pwm));
        ++k_fit;
      }
    }
    if (k_log) {
      f.has_arx = true;
      for (auto [m, k] : {std::pair<ArxModel*, int>{&sum_log, k_log}, {&sum_fit, k_fit}}) {
        m->a /= k;
        m->b1 /= k;
        m->b2 /= k;
        m->rmse /= k;
      }
      f.arx_log = sum_log;
      f.arx_fit = sum_fit;
    }
  }
  const double n = std::max<double>(1.0, double(f.samples));
  f.rmse_mean = std::sqrt(sm / n);
  f.rmse_realisation = std::sqrt(sr / n);
  f.floor = pairs ? std::sqrt(sf / n) : 0.0;
  return f;
}

FitResult fit_valve(const std::vector<ValveLog>& logs, const ValveParams& base,
                    const FitOptions& o) {
  FitResult res;
  FitData d;
  std::size_t total = 0;
  for (const auto& l : logs) {
    for (const auto& w : l.warnings) res.warnings.push_back(w);
    if (l.episodes.empty()) continue;
    d.logs.push_back(&l);
    total += l.samples();
  }
  if (d.logs.empty())
    throw ConfigError(
        "fit: none of the logs moves the plate off its stops: they determine no "
        "parameter");
  for (const ValveLog* l : d.logs)
    d.weight.push_back(1.0 / (double(l->samples()) * double(d.logs.size())));
  if (o.free.empty()) throw ConfigError("--free: no parameter to fit");
  if (o.algorithm != "bobyqa" && o.algorithm != "sbplx")
    throw ConfigError("--algorithm: '" + o.algorithm + "' is not one of bobyqa, sbplx");

  std::vector<Axis> axes;
  for (const auto& name : o.free) axes.push_back(make_axis(name, base.plant, o.box_factor));
  const Nuisance nuisance = Nuisance::of(base.plant);
  Problem pr(d, base.plant, axes, nuisance);
  const std::size_t n = axes.size(), nz = pr.size();
  std::vector<double> z_base(nz, 0.5);  // nuisances: median friction, mid temperature
  for (std::size_t i = 0; i < n; ++i) z_base[i] = std::clamp(axes[i].z_of(axes[i].base), 0.0, 1.0);
  {
    // The base with its mean trial (what a user has without a fit).
    Problem plain(d, base.plant, {}, Nuisance{});
    res.cost_base = plain.cost({});
  }

  // Stage 1: the mean behaviour, from the base and random starts (the nuisances start at
  // their middle every time).
  Rng rng(o.seed);
  std::vector<double> best_z = z_base;
  double best = std::numeric_limits<double>::infinity();
  std::vector<std::pair<double, std::vector<double>>> optima;
  for (int s = 0; s < o.starts; ++s) {
    std::vector<double> z0 = z_base;
    if (s > 0)
      for (std::size_t i = 0; i < n; ++i) z0[i] = rng.uniform();
    const std::vector<double> z = local_fit(pr, z0, o.max_evals, o.algorithm);
    const double f = pr.best();
    optima.push_back({f, z});
    if (f < best) {
      best = f;
      best_z = z;
    }
  }

  // Uncertainty; the unidentifiable go back to the base's value, the others are refitted.
  Curvature c = curvature(pr, best_z, d);
  // The curvature is local. Optima of other starts that fit as well as the best, within the
  // cost's own sampling spread (relative std sqrt(2 / N_eff) of a mean square over N_eff
  // effectively independent samples, twice that), show a valley the curvature does not: a
  // parameter's half-range over them is a floor on its std.
  std::vector<double> valley(n, 0.0);
  {
    const double n_eff = std::max(1.0, double(total) / c.ess_factor);
    const double tol = best * (1.0 + 2.0 * std::sqrt(2.0 / n_eff));
    for (std::size_t i = 0; i < n; ++i) {
      double lo = axes[i].value(best_z[i]), hi = lo;
      for (const auto& [f, z] : optima)
        if (f <= tol) {
          lo = std::min(lo, axes[i].value(z[i]));
          hi = std::max(hi, axes[i].value(z[i]));
        }
      valley[i] = 0.5 * (hi - lo);
    }
  }
  std::vector<bool> ident(n, true);
  std::vector<std::string> notes(n);
  auto judge = [&](const Curvature& cv, const std::vector<double>& z) {
    bool any = false;
    for (std::size_t i = 0; i < n; ++i) {
      if (!ident[i]) continue;
      const double v = axes[i].value(z[i]);
      const double sd = std::max(cv.std_z[i] * axes[i].dvalue_dz(z[i]), valley[i]);
      const double scale = std::max(std::abs(v), 0.1 * (axes[i].hi - axes[i].lo));
      if (cv.column_norm[i] < 1e-9) {
        ident[i] = false;
        notes[i] = "does not change the replay of these logs";
        any = true;
      } else if (!(sd <= kFitIdentifiableRelStd * scale)) {
        ident[i] = false;
        notes[i] = fmt::format("std {:.3g} is more than {:.0f} % of its value", sd,
                               100 * kFitIdentifiableRelStd);
        any = true;
      }
    }
    return any;
  };
  if (judge(c, best_z)) {
    // Refit the identifiable ones (and the nuisances) with the others at the base's value.
    std::vector<Axis> kept;
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i)
      if (ident[i]) {
        kept.push_back(axes[i]);
        idx.push_back(i);
      }
    for (std::size_t i = 0; i < n; ++i)
      if (!ident[i]) best_z[i] = z_base[i];
    const PlantParams fixed = pr.params(best_z);
    Problem sub(d, fixed, kept, nuisance);
    std::vector<double> z0;
    for (std::size_t i : idx) z0.push_back(best_z[i]);
    z0.insert(z0.end(), best_z.begin() + n, best_z.end());
    const std::vector<double> z = local_fit(sub, z0, o.max_evals, o.algorithm);
    for (std::size_t k = 0; k < idx.size(); ++k) best_z[idx[k]] = z[k];
    std::copy(z.begin() + idx.size(), z.end(), best_z.begin() + n);
    const Curvature cs = curvature(sub, z, d);
    for (std::size_t k = 0; k < idx.size(); ++k) {
      c.std_z[idx[k]] = cs.std_z[k];
      c.column_norm[idx[k]] = cs.column_norm[k];
    }
    c.sigma = cs.sigma;
    c.ess_factor = cs.ess_factor;
    res.evaluations += sub.evals();
    // Flag, without another refit, what the smaller problem still cannot pin down.
    if (!kept.empty()) judge(c, best_z);
  }
  res.evaluations += pr.evals();
  PlantParams fitted = pr.params(best_z);
  for (std::size_t i = 0; i < n; ++i)
    if (!ident[i]) fitted.*(axes[i].spec.field) = axes[i].base;
  res.starts = pr.starts(best_z);
  res.residual_std = c.sigma;
  res.ess_factor = c.ess_factor;
  {
    std::vector<double> zn(best_z.begin() + n, best_z.end());
    Problem final_pr(d, fitted, {}, nuisance);
    res.cost = final_pr.cost(zn);
  }
  for (std::size_t i = 0; i < n; ++i) {
    FitParameter fp;
    fp.name = axes[i].name;
    fp.base = axes[i].base;
    fp.value = fitted.*(axes[i].spec.field);
    fp.lo = axes[i].lo;
    fp.hi = axes[i].hi;
    fp.identifiable = ident[i];
    fp.note = notes[i];
    if (ident[i]) {
      fp.std = std::max(c.std_z[i] * axes[i].dvalue_dz(best_z[i]), valley[i]);
      if (best_z[i] < 1e-3 || best_z[i] > 1.0 - 1e-3)
        fp.note =
            fmt::format("at the {} bound of the search box", best_z[i] < 0.5 ? "lower" : "upper");
    } else {
      res.warnings.push_back(
          fmt::format("{}: not identifiable from these logs ({}); left at the base's value {:.6g}",
                      fp.name, fp.note, fp.base));
    }
    res.parameters.push_back(fp);
  }

  // Stage 2: the noise levels from the residuals. Sensor: sample-to-sample residual changes
  // while the PWM is held (the plate's own motion is slow there), MAD-based.
  std::vector<double> diffs;
  double target = 0.0;
  {
    std::size_t e = 0;
    for (const ValveLog* l : d.logs) {
      double ss = 0.0;
      for (const auto& ep : l->episodes) {
        const std::vector<double> sim = replay_mean(fitted, ep, res.starts[e++]);
        for (std::size_t t = 0; t < sim.size(); ++t) {
          const double r = ep.angle[t] - sim[t];
          ss += r * r;
          if (t >= 5 && std::all_of(ep.pwm.begin() + (t - 5), ep.pwm.begin() + t + 1,
                                    [&](double u) { return u == ep.pwm[t]; }))
            diffs.push_back(r - (ep.angle[t - 1] - sim[t - 1]));
        }
      }
      target += std::sqrt(ss / l->samples()) / d.logs.size();
    }
  }
  if (diffs.size() >= 20) {
    std::vector<double> v = diffs;
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    const double med = v[v.size() / 2];
    for (double& x : v) x = std::abs(x - med);
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    // The MAD only rejects the changes the plate's own motion makes (beyond 5 MADs); the std
    // of the rest is the estimate, since a MAD of a signal quantised to 3 or 4 levels per
    // sigma is itself quantised. Quantisation's own variance (q^2 / 12 per reading) is taken
    // out.
    const double q = 1.0 / std::max(1, base.plant.sensor_levels - 1);
    const double cut = std::max(5.0 * 1.4826 * v[v.size() / 2], 3.0 * q);
    double ss = 0.0;
    std::size_t kept = 0;
    for (double x : diffs)
      if (std::abs(x - med) <= cut) {
        ss += (x - med) * (x - med);
        ++kept;
      }
    const double var = ss / std::max<std::size_t>(kept, 1) / 2.0 - q * q / 12.0;
    const Range doc = documented_range("sensor_noise");
    fitted.sensor_noise = std::clamp(std::sqrt(std::max(0.0, var)), doc.lo, doc.hi);
  } else {
    res.warnings.push_back(
        "sensor_noise: fewer than 20 samples with the PWM held for 6 "
        "samples; left at the base's value");
  }
  res.sensor_noise = fitted.sensor_noise;

  // Trial spread of friction: the std of the fitted per-episode levels.
  if (nuisance.friction) {
    if (res.starts.size() >= 3) {
      double m = 0.0, v = 0.0;
      for (const auto& st : res.starts) m += st.friction_log / res.starts.size();
      for (const auto& st : res.starts) v += (st.friction_log - m) * (st.friction_log - m);
      fitted.friction_trial_std = std::clamp(std::sqrt(v / (res.starts.size() - 1)), 0.0, 2.0);
    } else {
      res.warnings.push_back(fmt::format(
          "friction_trial_std: {} episode(s), fewer than 3: the trial spread of friction is left "
          "at the base's value",
          res.starts.size()));
    }
  }

  // The within-trial walk, scaled by k, so that replays with it (and the sensor) scatter about
  // the mean replay as the logs do (bisection; the scatter grows with k).
  const PlantParams before_k = fitted;
  auto scatter = [&](double k) {
    PlantParams p = before_k;
    p.friction_walk_std = std::min(2.0, k * base.plant.friction_walk_std);
    double out = 0.0;
    std::size_t e = 0;
    for (const ValveLog* l : d.logs) {
      double ss = 0.0;
      for (const auto& ep : l->episodes) {
        const EpisodeStart& st = res.starts[e++];
        const std::vector<double> mean = replay_mean(p, ep, st);
        for (int s = 0; s < o.noise_seeds; ++s) {
          const std::vector<double> y =
              replay_walk(p, ep, st, 3001 + 104729 * uint64_t(s) + uint64_t(ep.index));
          const double r = rmse(y, mean);
          ss += r * r * double(y.size());
        }
      }
      out += std::sqrt(ss / (double(l->samples()) * o.noise_seeds)) / d.logs.size();
    }
    return out;
  };
  if (base.plant.friction_walk_std > 0.0) {
    double lo = 0.0, hi = 4.0;
    if (scatter(lo) >= target) {
      hi = 0.0;
      res.warnings.push_back(fmt::format(
          "friction_walk_std: the sensor alone scatters the replay as much as the logs do (RMSE "
          "{:.4f}); set to 0",
          target));
    } else if (scatter(hi) < target) {
      lo = hi;
      res.warnings.push_back(fmt::format(
          "friction_walk_std: even {}x the base's does not scatter the replay as much as the "
          "logs (RMSE {:.4f}): the rest is model error",
          hi, target));
    } else {
      for (int it = 0; it < 10; ++it) {
        const double mid = 0.5 * (lo + hi);
        (scatter(mid) < target ? lo : hi) = mid;
      }
    }
    res.friction_scale = 0.5 * (lo + hi);
    fitted.friction_walk_std = std::min(2.0, res.friction_scale * base.plant.friction_walk_std);
  }
  res.valve = base;
  res.valve.plant = fitted;
  for (const ValveLog* l : d.logs) res.logs.push_back(evaluate_log(*l, fitted, o.noise_seeds));

  // The parametric bootstrap: the fitted valve makes new logs of the same experiments (the
  // PRBS and the staircase are open loop: their PWM does not depend on the angle), refitted
  // from the base as the first start of the fit was; the refits' spread and bias about the
  // fitted values stand for the fit's error about the unknown valve.
  std::vector<std::size_t> kept_idx;
  std::vector<Axis> kept_axes;
  for (std::size_t i = 0; i < n; ++i)
    if (ident[i]) {
      kept_idx.push_back(i);
      kept_axes.push_back(axes[i]);
    }
  if (o.bootstrap > 0 && !kept_axes.empty()) {
    std::vector<std::vector<double>> draws(kept_axes.size());
    for (int b = 0; b < o.bootstrap; ++b) {
      std::vector<ValveLog> pseudo;
      for (const ValveLog* l : d.logs) {
        ValveLog c = *l;
        for (auto& ep : c.episodes)
          ep.angle = replay_noisy(fitted, ep, 50021 + 15485863 * uint64_t(b) + uint64_t(ep.index));
        pseudo.push_back(std::move(c));
      }
      FitData db;
      for (const auto& l : pseudo) db.logs.push_back(&l);
      db.weight = d.weight;
      Problem pb(db, fitted, kept_axes, nuisance);
      std::vector<double> z0(pb.size(), 0.5);
      for (std::size_t k = 0; k < kept_idx.size(); ++k) z0[k] = z_base[kept_idx[k]];
      const std::vector<double> z = local_fit(pb, z0, o.max_evals, o.algorithm);
      for (std::size_t k = 0; k < kept_axes.size(); ++k)
        draws[k].push_back(kept_axes[k].value(z[k]));
      res.evaluations += pb.evals();
    }
    for (std::size_t k = 0; k < kept_idx.size(); ++k) {
      FitParameter& fp = res.parameters[kept_idx[k]];
      double m = 0.0, v = 0.0;
      for (double x : draws[k]) m += x / draws[k].size();
      for (double x : draws[k]) v += (x - m) * (x - m);
      fp.boot_std = draws[k].size() > 1 ? std::sqrt(v / (draws[k].size() - 1)) : 0.0;
      fp.boot_bias = m - fp.value;
    }
  }
  return res;
}

namespace {
std::string number(double x) { return fmt::format("{:.6g}", x); }

struct YamlLines {
  std::ostringstream out;
  template <class T, class... C>
  void operator()(const char* key, const T& value, const char* doc, const C&...) {
    if constexpr (std::is_floating_point_v<T>)
      out << "  " << key << ": " << number(value) << "  # " << doc << "\n";
    else
      out << "  " << key << ": " << value << "  # " << doc << "\n";
  }
};
}  // namespace

std::string fitted_valve_yaml(const ValveParams& v, const std::string& header) {
  std::ostringstream out;
  out << header;
  out << "name: " << v.name << "\n";
  out << "control_min: " << number(v.control_min) << "\n";
  out << "control_max: " << number(v.control_max) << "\n";
  const PaperValues& p = v.paper;
  out << fmt::format("paper: {{pwm_max: {}, a: {}, b1: {}, b2: {}, r0: {}, r1: {}}}\n",
                     number(p.pwm_max), number(p.a), number(p.b1), number(p.b2), number(p.r0),
                     number(p.r1));
  if (v.pi.set())
    out << fmt::format("pi: {{r0: {}, r1: {}, tuned_by: \"{}\"}}\n", number(v.pi.r0),
                       number(v.pi.r1), v.pi.tuned_by);
  out << "plant:\n";
  YamlLines lines;
  PlantParams plant = v.plant;
  plant.visit(lines);
  out << lines.out.str();
  return out.str();
}

}  // namespace valverl
