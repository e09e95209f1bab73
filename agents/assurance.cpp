#include "agents/assurance.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <istream>
#include <ostream>
#include <stdexcept>
#include <type_traits>

#include "agents/serialize.h"

namespace valverl {

void ArxAccumulator::add(double next_angle, double angle, double u, double previous_u) {
  const double row[4] = {angle, u, previous_u, 1.0};
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) xtx_[i][j] += row[i] * row[j];
    xty_[i] += row[i] * next_angle;
  }
  ++n_;
}

bool ArxAccumulator::solve(double out[4]) const {
  // Gaussian elimination with partial pivoting on the 4 x 4 normal equations.
  double m[4][5];
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) m[i][j] = xtx_[i][j];
    m[i][4] = xty_[i];
  }
  for (int col = 0; col < 4; ++col) {
    int pivot = col;
    for (int i = col + 1; i < 4; ++i)
      if (std::abs(m[i][col]) > std::abs(m[pivot][col])) pivot = i;
    if (!(std::abs(m[pivot][col]) > 1e-12 * std::max(1.0, std::abs(xtx_[col][col])))) return false;
    for (int j = 0; j < 5; ++j) std::swap(m[col][j], m[pivot][j]);
    for (int i = col + 1; i < 4; ++i) {
      const double f = m[i][col] / m[col][col];
      for (int j = col; j < 5; ++j) m[i][j] -= f * m[col][j];
    }
  }
  for (int i = 3; i >= 0; --i) {
    double s = m[i][4];
    for (int j = i + 1; j < 4; ++j) s -= m[i][j] * out[j];
    out[i] = s / m[i][i];
  }
  return std::isfinite(out[0]) && std::isfinite(out[1]) && std::isfinite(out[2]) &&
         std::isfinite(out[3]);
}

double ArxAccumulator::residual(const double theta[4], double target_sq_sum) const {
  double r = target_sq_sum;
  for (int i = 0; i < 4; ++i) {
    r -= 2.0 * theta[i] * xty_[i];
    for (int j = 0; j < 4; ++j) r += theta[i] * xtx_[i][j] * theta[j];
  }
  return std::max(r, 0.0);
}

void ArxAccumulator::save(std::ostream& o) const {
  for (const auto& row : xtx_)
    for (double v : row) put(o, v);
  for (double v : xty_) put(o, v);
  put(o, n_);
}

void ArxAccumulator::load(std::istream& i) {
  for (auto& row : xtx_)
    for (double& v : row) get(i, v);
  for (double& v : xty_) get(i, v);
  get(i, n_);
}

RuntimeAssurance::RuntimeAssurance(const AssuranceConfig& c, const AssuredGuide& g,
                                   double half_width, uint64_t seed)
    : c_(c),
      g_(g),
      h_(half_width),
      rng_(Rng(seed).split(0x41535552ull /* "ASUR" */)),
      supply_model_(g.supply >= 0) {}

void RuntimeAssurance::follow_supply(fw::SafetyMonitor& m, float& at, const Observation& x) {
  if (!supply_model_) return;
  const float s = static_cast<float>(x[static_cast<size_t>(g_.supply)]);
  if (s == at) return;
  // The saved b1, b2 are per nominal supply; at s the motor sees s times the duty.
  fw::MonitorParams p = params_;
  p.b1 = params_.b1 * s;
  p.b2 = params_.b2 * s;
  if (g_.supply_compensated) {  // u_{t-1} + du / s: eq. 1 with the gains over s
    p.r0 = params_.r0 / s;
    p.r1 = params_.r1 / s;
  }
  m.configure(p);
  at = s;
}

double RuntimeAssurance::step_monitor(fw::SafetyMonitor& m, const Observation& x,
                                      const std::function<double()>& learner,
                                      const std::function<double()>& guide) {
  const PiLayout& at = g_.layout;
  m.observe(static_cast<float>(x[at.reference]), static_cast<float>(x[at.previous_angle]),
            static_cast<float>(x[at.angle]), static_cast<float>(x[at.previous_control]));
  double u = 0;
  if (!m.switched()) {
    u = g_.range.clamp(learner());
    if (!m.accept(static_cast<float>(u))) u = g_.range.clamp(guide());
  } else {
    u = g_.range.clamp(guide());
  }
  m.applied(static_cast<float>(u));
  return u;
}

double RuntimeAssurance::act_training(const Observation& x, const std::function<double()>& learner,
                                      const std::function<double()>& guide) {
  evaluation_open_ = false;  // the next greedy call starts an evaluation
  if (episode_ < c_.identify_episodes)
    return g_.range.clamp(guide() + c_.identify_noise * h_ * rng_.normal());
  follow_supply(train_, train_supply_, x);
  if (!assured_) {  // calibrating: the module predicts, the guide acts
    const auto never = [&]() -> double { return guide(); };
    return step_monitor(train_, x, never, guide);
  }
  return step_monitor(train_, x, learner, guide);
}

double RuntimeAssurance::act_greedy(const Observation& x, const std::function<double()>& learner,
                                    const std::function<double()>& guide) {
  if (!assured_) return guide();
  if (c_.evaluation_budget) carry_evaluation_balance(x);
  follow_supply(greedy_, greedy_supply_, x);
  return step_monitor(greedy_, x, learner, guide);
}

void RuntimeAssurance::carry_evaluation_balance(const Observation& x) {
  const PiLayout& at = g_.layout;
  if (!evaluation_open_) {
    evaluation_open_ = true;
    evaluation_episode_ = false;
    evaluation_balance_abs_ = evaluation_balance_sq_ = 0;
  }
  if (greedy_.continues(static_cast<float>(x[at.previous_angle]),
                        static_cast<float>(x[at.previous_control])))
    return;
  // A guarded run's module accepts nothing (kappa 0, a negative slack): no balance either.
  const fw::MonitorParams& p = params_;
  const bool carries = p.kappa_abs > 0 && p.kappa_sq > 0 && p.slack_abs >= 0 && p.slack_sq >= 0;
  if (evaluation_episode_ && carries) {
    // The episode just ended: its budget (1 + alpha) B + slack, B = kappa G^ where the learner
    // acted, the episode's own cost where the guide acted throughout (it was the guide's cost:
    // Garcelon et al.'s baseline earns alpha of its own), less what it cost.
    const fw::MonitorSums& s = greedy_.sums();
    const bool guide_only = s.accepted == 0;
    const double a = 1.0 + p.alpha;
    // Only what is left carries, never an overspend (a recovery slower than the model's): the
    // evaluation's bound is then the per-episode budget's, (1 + alpha) its guide's plus 2 n
    // slacks, with the savings of its better episodes open to the later ones.
    evaluation_balance_abs_ = std::max(
        0.0, evaluation_balance_abs_ + a * (guide_only ? s.cost_abs : fw::kappa_guide_abs(p, s)) +
                 p.slack_abs - s.cost_abs);
    evaluation_balance_sq_ = std::max(
        0.0, evaluation_balance_sq_ + a * (guide_only ? s.cost_sq : fw::kappa_guide_sq(p, s)) +
                 p.slack_sq - s.cost_sq);
  }
  evaluation_episode_ = true;
  if (carries)
    greedy_.set_balance(static_cast<float>(evaluation_balance_abs_),
                        static_cast<float>(evaluation_balance_sq_));
}

void RuntimeAssurance::add_guard_row(const Transition& t) {
  const PiLayout& at = g_.layout;
  const double next = t.next_x[at.angle], s = supply_of(t.x);
  episode_arx_.add(next, t.x[at.angle], s * t.u[0], s * t.x[at.previous_control]);
  episode_yy_ += next * next;
}

void RuntimeAssurance::observe(const Transition& t) {
  const PiLayout& at = g_.layout;
  if (episode_ < c_.identify_episodes) {
    const double s = supply_of(t.x);  // the effective voltage's rows (1: the plain ARX's)
    arx_.add(t.next_x[at.angle], t.x[at.angle], s * t.u[0], s * t.x[at.previous_control]);
  } else if (!assured_ && c_.guard > 0)
    add_guard_row(t);
  if (!(t.terminated || t.truncated)) return;
  const bool identifying = episode_ < c_.identify_episodes;
  if (!identifying) train_.close(static_cast<float>(t.next_x[at.angle]));
  ++episode_;
  if (identifying) {
    if (episode_ == c_.identify_episodes) end_identification();
    return;
  }
  const fw::MonitorSums& s = train_.sums();
  last_sums_ = s;
  if (!assured_) {
    ratio_abs_.push_back(s.guide_abs > 0 ? s.cost_abs / s.guide_abs : INFINITY);
    ratio_sq_.push_back(s.guide_sq > 0 ? s.cost_sq / s.guide_sq : INFINITY);
    cost_abs_.push_back(s.cost_abs);
    cost_sq_.push_back(s.cost_sq);
    if (c_.regions())
      for (uint8_t r = 0; r < fw::kMonitorRegions; ++r) {
        if (s.guide_abs_region[r] > 0)
          region_abs_[r].push_back(s.cost_abs_region[r] / s.guide_abs_region[r]);
        if (s.guide_sq_region[r] > 0)
          region_sq_[r].push_back(s.cost_sq_region[r] / s.guide_sq_region[r]);
      }
    if (c_.guard > 0) {
      // An episode too flat for its own fit (singular) says nothing about the plant: left out.
      // The floor (1e-9 per row, far below the ADC's quantisation) keeps an exactly linear
      // plant at a ratio of 1.
      double own[4];
      if (episode_arx_.solve(own)) {
        const double floor = 1e-9 * static_cast<double>(episode_arx_.rows());
        rss_model_.push_back(episode_arx_.residual(model_, episode_yy_) + floor);
        rss_own_.push_back(episode_arx_.residual(own, episode_yy_) + floor);
      }
      episode_arx_ = ArxAccumulator{};
      episode_yy_ = 0;
    }
    if (episode_ == c_.identify_episodes + c_.calibration_episodes) end_calibration();
    return;
  }
  ++assured_episodes_;
  if (s.switch_tick != 0xFFFF) ++switched_episodes_;
  total_cost_abs_ += s.cost_abs;
  total_cost_sq_ += s.cost_sq;
  // An episode the guide acted throughout cost exactly the guide's: its budget is then known,
  // (1 + alpha) times that cost (Garcelon et al.: playing the baseline earns alpha of its own
  // cost), not the model's conservative estimate, below it by design.
  const bool guide_only = s.accepted == 0;
  total_budget_abs_ +=
      (1.0 + c_.alpha) * (guide_only ? s.cost_abs : fw::kappa_guide_abs(params_, s));
  total_budget_sq_ += (1.0 + c_.alpha) * (guide_only ? s.cost_sq : fw::kappa_guide_sq(params_, s));
  if (c_.cumulative)
    train_.set_credit(static_cast<float>(total_budget_abs_ - total_cost_abs_),
                      static_cast<float>(total_budget_sq_ - total_cost_sq_));
}

void RuntimeAssurance::end_identification() {
  if (!arx_.solve(model_))
    throw std::runtime_error(fmt::format(
        "runtime assurance: the ARX fit on the {} transitions of the first {} episodes is "
        "singular (no excitation): raise agent.assurance.identify_episodes or identify_noise",
        arx_.rows(), c_.identify_episodes));
  if (!(std::abs(model_[0]) < 1.0))
    throw std::runtime_error(fmt::format(
        "runtime assurance: the ARX identified on the first {} episodes is unstable (a = {:.4f}, "
        "|a| must be below 1): its predictions of the guide's cost would mean nothing; raise "
        "agent.assurance.identify_episodes",
        c_.identify_episodes, model_[0]));
  fw::MonitorParams p;
  p.a = static_cast<float>(model_[0]);
  p.b1 = static_cast<float>(model_[1]);
  p.b2 = static_cast<float>(model_[2]);
  p.c = static_cast<float>(model_[3]);
  p.r0 = static_cast<float>(g_.gains.r0);
  p.r1 = static_cast<float>(g_.gains.r1);
  p.u_min = static_cast<float>(g_.range.min);
  p.u_max = static_cast<float>(g_.range.max);
  p.alpha = static_cast<float>(c_.alpha);
  p.kappa_abs = p.kappa_sq = 1.0f;  // predicting only, until calibrated
  p.excess_factor = static_cast<float>(c_.excess_factor);
  p.horizon = static_cast<uint8_t>(c_.horizon);
  p.latch = c_.latch ? 1 : 0;
  if (c_.regions()) {
    p.region_step = static_cast<float>(c_.region_step);
    p.region_reference = static_cast<float>(c_.region_reference);
    for (uint8_t r = 0; r < fw::kMonitorRegions; ++r)
      p.kappa_abs_region[r] = p.kappa_sq_region[r] = 1.0f;
  }
  params_ = p;
  train_.configure(p);
  train_supply_ = NAN;
}

namespace {
double lower_quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const auto k = static_cast<size_t>(std::floor(q * static_cast<double>(v.size() - 1)));
  return v[k];
}
double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}
}  // namespace

void RuntimeAssurance::end_calibration() {
  fw::MonitorParams p = params_;
  const double ka = c_.kappa > 0 ? c_.kappa : lower_quantile(ratio_abs_, c_.kappa_quantile);
  const double ks = c_.kappa > 0 ? c_.kappa : lower_quantile(ratio_sq_, c_.kappa_quantile);
  if (!(std::isfinite(ka) && ka > 0 && std::isfinite(ks) && ks > 0))
    throw std::runtime_error(fmt::format(
        "runtime assurance: the calibration episodes give kappa = {} (cost) and {} (squared "
        "error), which must be finite and positive: the identified ARX predicts no guide cost",
        ka, ks));
  p.kappa_abs = static_cast<float>(ka);
  p.kappa_sq = static_cast<float>(ks);
  if (c_.regions()) {
    // A1 per region: kappa_r the same quantile of the ratios of the calibration episodes that
    // tracked a reference in region r; a region too few of them saw keeps the one kappa.
    const auto min_n = static_cast<size_t>(c_.region_min_episodes);
    for (uint8_t r = 0; r < fw::kMonitorRegions; ++r) {
      const bool own_abs = c_.kappa <= 0 && region_abs_[r].size() >= min_n;
      const bool own_sq = c_.kappa <= 0 && region_sq_[r].size() >= min_n;
      const double ra = own_abs ? lower_quantile(region_abs_[r], c_.kappa_quantile) : ka;
      const double rs = own_sq ? lower_quantile(region_sq_[r], c_.kappa_quantile) : ks;
      p.kappa_abs_region[r] = static_cast<float>(std::isfinite(ra) && ra > 0 ? ra : ka);
      p.kappa_sq_region[r] = static_cast<float>(std::isfinite(rs) && rs > 0 ? rs : ks);
    }
  }
  p.slack_abs = static_cast<float>(c_.slack * mean(cost_abs_));
  p.slack_sq = static_cast<float>(c_.slack * mean(cost_sq_));
  if (c_.guard > 0) {
    // A1 and A2 take the ARX as the plant of every episode. Each episode's own least squares
    // leaves less residual than the run's ARX by construction; by a large factor only when the
    // episodes' dynamics differ from each other (the supply of a vehicle valve), which no
    // kappa calibrates and no single model's recovery prediction follows.
    double model = 0, own = 0;
    for (size_t k = 0; k < rss_model_.size(); ++k) {
      model += rss_model_[k];
      own += rss_own_[k];
    }
    guard_statistic_ = rss_model_.empty() ? INFINITY : model / own;
    guarded_ = !(guard_statistic_ <= c_.guard);
    if (guarded_) {
      p = guarded_params(p);
      std::fprintf(stderr,
                   "runtime assurance: the guard holds the run to its guide: the run's ARX leaves "
                   "%.2f times the residual of the calibration episodes' own fits (above "
                   "agent.assurance.guard = %g): the episodes are not one plant's\n",
                   guard_statistic_, c_.guard);
    }
  }
  set_params(p);
}

fw::MonitorParams RuntimeAssurance::guarded_params(fw::MonitorParams p) {
  p.kappa_abs = p.kappa_sq = 0.0f;
  for (uint8_t r = 0; r < fw::kMonitorRegions; ++r)
    p.kappa_abs_region[r] = p.kappa_sq_region[r] = 0;
  p.slack_abs = p.slack_sq = -1.0f;
  return p;
}

void RuntimeAssurance::set_params(const fw::MonitorParams& p) {
  params_ = p;
  train_.configure(p);
  greedy_.configure(p);
  train_supply_ = greedy_supply_ = NAN;
  train_.set_credit(0, 0);
  greedy_.set_credit(0, 0);
  assured_ = true;
}

void RuntimeAssurance::load_policy_file(const std::string& path) {
  const bool supply = read_supply_model(path);
  if (supply && g_.supply < 0)
    throw ConfigError(path +
                      ": key 'supply': the decision module's model takes the observed supply, "
                      "and this env's observation has none (set env.observe_supply: true)");
  set_params(read_params(path));
  supply_model_ = supply;
}

namespace {
// Version 2 adds the guard's sums and decision after version 1's fields; a version-1 record
// (no guard) still loads. Version 3 is version 2 of a model that takes the observed supply (its
// sums are in the effective voltage's rows), and only such a run reads or writes it.
constexpr uint32_t kRecordVersion = 2;
constexpr uint32_t kSupplyRecordVersion = 3;
// Version 4 (a run with operating regions): version 2's fields, whether the model takes the
// supply, then the regions' calibration ratios.
constexpr uint32_t kRegionRecordVersion = 4;
void put_vec(std::ostream& o, const std::vector<double>& v) {
  put(o, static_cast<uint64_t>(v.size()));
  for (double x : v) put(o, x);
}
void get_vec(std::istream& i, std::vector<double>& v) {
  uint64_t n = 0;
  get(i, n);
  if (!i || n > (1u << 24)) {
    i.setstate(std::ios::failbit);
    return;
  }
  v.resize(n);
  for (double& x : v) get(i, x);
}
}  // namespace

void RuntimeAssurance::save(std::ostream& o) const {
  put(o, c_.regions() ? kRegionRecordVersion
                      : (supply_model_ ? kSupplyRecordVersion : kRecordVersion));
  put(o, episode_);
  arx_.save(o);
  for (double v : model_) put(o, v);
  put_vec(o, ratio_abs_);
  put_vec(o, ratio_sq_);
  put_vec(o, cost_abs_);
  put_vec(o, cost_sq_);
  put(o, static_cast<uint8_t>(assured_));
  put(o, params_);
  put(o, total_cost_abs_);
  put(o, total_cost_sq_);
  put(o, total_budget_abs_);
  put(o, total_budget_sq_);
  put(o, assured_episodes_);
  put(o, switched_episodes_);
  put(o, rng_.state());
  put_vec(o, rss_model_);
  put_vec(o, rss_own_);
  put(o, guard_statistic_);
  put(o, static_cast<uint8_t>(guarded_));
  if (c_.regions()) {
    put(o, static_cast<uint8_t>(supply_model_));
    for (uint8_t r = 0; r < fw::kMonitorRegions; ++r) {
      put_vec(o, region_abs_[r]);
      put_vec(o, region_sq_[r]);
    }
  }
}

void RuntimeAssurance::load(std::istream& i, const std::string& path) {
  uint32_t version = 0;
  get(i, version);
  if (i && (version < 1 || version > kRegionRecordVersion))
    throw ConfigError(
        fmt::format("{}: runtime-assurance record of version {}, this valverl reads "
                    "versions 1 to {}",
                    path, version, kRegionRecordVersion));
  if (i && (version == kRegionRecordVersion) != c_.regions())
    throw ConfigError(fmt::format(
        "{}: the runtime-assurance record {} operating regions, the run's config {} "
        "(agent.assurance.region_step, region_reference): resume with the config that wrote it",
        path, c_.regions() ? "has no" : "has", c_.regions() ? "has" : "has none"));
  if (i && version != kRegionRecordVersion && (version == kSupplyRecordVersion) != supply_model_)
    throw ConfigError(fmt::format(
        "{}: the runtime-assurance record's model {} the observed supply, the run's config's {} "
        "(env.observe_supply): resume with the config and the valverl that wrote it",
        path, supply_model_ ? "does not take" : "takes", supply_model_ ? "does" : "does not"));
  get(i, episode_);
  arx_.load(i);
  for (double& v : model_) get(i, v);
  get_vec(i, ratio_abs_);
  get_vec(i, ratio_sq_);
  get_vec(i, cost_abs_);
  get_vec(i, cost_sq_);
  uint8_t assured = 0;
  get(i, assured);
  fw::MonitorParams p;
  get(i, p);
  get(i, total_cost_abs_);
  get(i, total_cost_sq_);
  get(i, total_budget_abs_);
  get(i, total_budget_sq_);
  get(i, assured_episodes_);
  get(i, switched_episodes_);
  Rng::State st;
  get(i, st);
  uint8_t guarded = 0;
  guard_statistic_ = NAN;
  if (version >= 2) {  // version 3: the same fields
    get_vec(i, rss_model_);
    get_vec(i, rss_own_);
    get(i, guard_statistic_);
    get(i, guarded);
  }
  if (version == kRegionRecordVersion) {
    uint8_t supply = 0;
    get(i, supply);
    if (i && (supply != 0) != supply_model_)
      throw ConfigError(fmt::format(
          "{}: the runtime-assurance record's model {} the observed supply, the run's config's "
          "{} (env.observe_supply): resume with the config and the valverl that wrote it",
          path, supply_model_ ? "does not take" : "takes", supply_model_ ? "does" : "does not"));
    for (uint8_t r = 0; r < fw::kMonitorRegions; ++r) {
      get_vec(i, region_abs_[r]);
      get_vec(i, region_sq_[r]);
    }
  }
  guarded_ = guarded != 0;
  if (!i) throw ConfigError(path + ": the runtime-assurance record cannot be read (damaged file)");
  rng_.set_state(st);
  params_ = p;
  if (episode_ >= c_.identify_episodes) train_.configure(p);
  if (assured) {
    set_params(p);
    if (c_.cumulative)
      train_.set_credit(static_cast<float>(total_budget_abs_ - total_cost_abs_),
                        static_cast<float>(total_budget_sq_ - total_cost_sq_));
  }
}

void RuntimeAssurance::write_policy_file(const std::string& path) const {
  write_params(path, params_, c_.guard > 0 ? &guard_statistic_ : nullptr, guarded_, c_.guard,
               supply_model_);
}

void RuntimeAssurance::write_params(const std::string& path, const fw::MonitorParams& p,
                                    const double* guard_statistic, bool guarded, double threshold,
                                    bool supply) {
  YAML::Emitter e;
  e.SetFloatPrecision(9);
  e << YAML::BeginMap;
  fw::MonitorParams::visit(p, [&](const char* key, const auto& v) {
    e << YAML::Key << key << YAML::Value << static_cast<float>(v);
  });
  // The model's input is u s (b1, b2 per nominal supply); absent: the plain model's u.
  if (supply) e << YAML::Key << "supply" << YAML::Value << true;
  if (p.regions()) {  // kappa per operating region (safety_monitor.h); absent: one kappa
    e << YAML::Key << "regions" << YAML::Value << YAML::BeginMap;
    e << YAML::Key << "step" << YAML::Value << p.region_step;
    e << YAML::Key << "reference" << YAML::Value << p.region_reference;
    e << YAML::Key << "kappa_abs" << YAML::Value << YAML::Flow << YAML::BeginSeq;
    for (float k : p.kappa_abs_region) e << k;
    e << YAML::EndSeq;
    e << YAML::Key << "kappa_sq" << YAML::Value << YAML::Flow << YAML::BeginSeq;
    for (float k : p.kappa_sq_region) e << k;
    e << YAML::EndSeq << YAML::EndMap;
  }
  if (guard_statistic) {  // for the reader: the module's parameters above already say it all
    e << YAML::Key << "guard" << YAML::Value << YAML::BeginMap;
    e << YAML::Key << "statistic" << YAML::Value << *guard_statistic;
    e << YAML::Key << "threshold" << YAML::Value << threshold;
    e << YAML::Key << "guarded" << YAML::Value << guarded;
    e << YAML::EndMap;
  }
  e << YAML::EndMap;
  std::ofstream o(path);
  o << e.c_str() << "\n";
  o.close();
  if (!o) throw ConfigError(path + ": cannot be written");
}

bool RuntimeAssurance::read_supply_model(const std::string& path) {
  const YAML::Node v = load_yaml_file(path)["supply"];
  if (!v) return false;
  try {
    return v.as<bool>();
  } catch (const YAML::Exception&) {
    throw ConfigError(path +
                      ": key 'supply' must be true or false (the decision module's model "
                      "takes the observed supply; retrain if the file is damaged)");
  }
}

fw::MonitorParams RuntimeAssurance::read_params(const std::string& path) {
  const YAML::Node n = load_yaml_file(path);
  fw::MonitorParams p;
  fw::MonitorParams::visit(p, [&](const char* key, auto& field) {
    const YAML::Node v = n[key];
    double d = NAN;
    try {
      if (v) d = v.as<double>();
    } catch (const YAML::Exception&) {
    }
    if (!std::isfinite(d))
      throw ConfigError(
          fmt::format("{}: key '{}' must be a finite number (the runtime-assurance "
                      "parameters saved with the policy; retrain if the file is "
                      "damaged)",
                      path, key));
    using Field = std::remove_reference_t<decltype(field)>;
    if constexpr (std::is_integral_v<Field>) {  // horizon in [1, 200] ticks, latch 0 or 1
      const bool horizon = std::strcmp(key, "horizon") == 0;
      const double lo = horizon ? 1 : 0, hi = horizon ? 200 : 1;
      if (!(d >= lo && d <= hi && d == std::floor(d)))
        throw ConfigError(
            fmt::format("{}: key '{}' must be an integer in [{}, {}]", path, key, lo, hi));
    }
    field = static_cast<Field>(d);
  });
  const YAML::Node reg = n["regions"];
  if (!reg) return p;
  auto bad = [&](const std::string& key, const std::string& what) {
    return ConfigError(
        fmt::format("{}: key 'regions.{}' must be {} (the runtime-assurance "
                    "parameters saved with the policy; retrain if the file is "
                    "damaged)",
                    path, key, what));
  };
  auto number = [&](const YAML::Node& v, const std::string& key, double lo, double hi) {
    double d = NAN;
    try {
      if (v) d = v.as<double>();
    } catch (const YAML::Exception&) {
    }
    if (!(std::isfinite(d) && d >= lo && d <= hi))
      throw bad(key, fmt::format("a number in [{}, {}]", lo, hi));
    return static_cast<float>(d);
  };
  if (!reg.IsMap()) throw bad("step", "a map with step, reference, kappa_abs, kappa_sq");
  p.region_step = number(reg["step"], "step", 0, 1);
  p.region_reference = number(reg["reference"], "reference", 0, 1);
  if (!p.regions()) throw bad("step", "above 0 where regions.reference is 0");
  for (const char* key : {"kappa_abs", "kappa_sq"}) {
    const YAML::Node k = reg[key];
    if (!k || !k.IsSequence() || k.size() != fw::kMonitorRegions)
      throw bad(key, fmt::format("a list of {} numbers", int(fw::kMonitorRegions)));
    float* out = std::strcmp(key, "kappa_abs") == 0 ? p.kappa_abs_region : p.kappa_sq_region;
    for (size_t r = 0; r < fw::kMonitorRegions; ++r)
      out[r] = number(k[r], fmt::format("{}[{}]", key, r), 0, 1e3);
  }
  return p;
}

}  // namespace valverl
