#include "export/policy_export.h"

#include <fmt/format.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>

#include "agents/assurance.h"
#include "agents/guided.h"
#include "agents/guides/pi_guide.h"
#include "agents/networks/network.h"
#include "agents/serialize.h"
#include "agents/td3.h"
#include "agents/td3_nets.h"
#include "core/config.h"
#include "core/observation_names.h"
#include "core/trainer.h"

namespace valverl {

namespace fs = std::filesystem;

namespace {

uint16_t file_crc(const std::vector<uint8_t>& bytes) {
  uint16_t crc = 0xFFFFu;
  for (uint8_t b : bytes) crc = proto::crc16_update(crc, b);
  return crc;
}

void put16(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v));
  out.push_back(static_cast<uint8_t>(v >> 8));
}
void put32(std::vector<uint8_t>& out, uint32_t v) {
  put16(out, static_cast<uint16_t>(v));
  put16(out, static_cast<uint16_t>(v >> 16));
}
void set16(std::vector<uint8_t>& out, size_t at, uint16_t v) {
  out[at] = static_cast<uint8_t>(v);
  out[at + 1] = static_cast<uint8_t>(v >> 8);
}

// m = M 2^-(16 + S), M in [2^15, 2^16).
std::pair<uint16_t, uint8_t> multiplier(double m, const std::string& what) {
  if (!(m > 0.0) || !std::isfinite(m)) return {0, 0};
  if (m >= 1.0)
    throw ConfigError(what + ": requantisation multiplier " + std::to_string(m) + " >= 1");
  int s = static_cast<int>(std::floor(-std::log2(m)));
  s = std::min(s, 30);
  long mm = std::lround(std::ldexp(m, 16 + s));
  if (mm >= 65536) {
    --s;
    mm = std::lround(std::ldexp(m, 16 + s));
  }
  return {static_cast<uint16_t>(std::clamp(mm, 0L, 65535L)), static_cast<uint8_t>(std::max(s, 0))};
}

std::vector<double> forward(const TrainedActor& a, const Observation& x,
                            std::vector<std::vector<double>>* acts = nullptr) {
  std::vector<double> h(x.begin(), x.end());
  const size_t layers = a.weight.size();
  for (size_t l = 0; l < layers; ++l) {
    const int n_in = a.sizes[l], n_out = a.sizes[l + 1];
    std::vector<double> y(n_out);
    for (int i = 0; i < n_out; ++i) {
      double z = a.bias[l][i];
      for (int j = 0; j < n_in; ++j) z += a.weight[l][i * n_in + j] * h[j];
      y[i] = l + 1 < layers ? std::max(0.0, z) : z;
    }
    h = std::move(y);
    if (acts) acts->push_back(h);
  }
  return h;
}

}  // namespace

// ---- reading a run directory: the one place ----------------------------------------------

TrainedActor read_trained_actor(const std::string& run_dir) {
  TrainedActor a;
  a.run_dir = run_dir;
  const fs::path cfg_path = fs::path(run_dir) / "config.yaml";
  const fs::path pt_path = fs::path(run_dir) / "policy.pt";
  if (!fs::exists(cfg_path)) throw ConfigError(run_dir + ": not a run directory (no config.yaml)");
  if (!fs::exists(pt_path))
    throw ConfigError(run_dir + ": no policy.pt (the run has not finished)");
  const std::string file = cfg_path.string();
  const auto c = read_config<ExperimentConfig>(load_yaml_file(file), file);
  if (!c.agent["type"]) throw ConfigError(file + ": key 'agent.type' is missing");
  a.agent_type = c.agent["type"].as<std::string>();
  if (a.agent_type != "td3" && a.agent_type != "pirl")
    throw ConfigError(file + ": key 'agent.type': '" + a.agent_type +
                      "' cannot go on the board (td3 and pirl can)");

  // The board computes the valve task's observation itself: the run's env must observe the same.
  const std::unique_ptr<Env> env = make_experiment_env(c, file);
  const EnvSpec& spec = env->spec();
  // The board drives one PWM output (firmware/, hardware/: the valve's one channel).
  if (spec.action_size() != 1)
    throw ConfigError(fmt::format(
        "{}: key 'env': the run's env '{}' has {} input channels; the board drives one (the "
        "valve's PWM), so a policy of {} outputs cannot go on it",
        file, spec.name, spec.action_size(), spec.action_size()));
  if (!obs::same_entries(spec.observation_names, valve_observation_names()))
    throw ConfigError(file + ": key 'env': the board observes [" +
                      fmt::format("{}", fmt::join(valve_observation_names(), ", ")) +
                      "], this run's env [" +
                      fmt::format("{}", fmt::join(spec.observation_names, ", ")) + "]");
  a.env_name = spec.name;
  a.range = spec.control;
  if (a.agent_type == "pirl") {
    a.kind = policy::kGuided;
    if (c.agent["q_filter"] && c.agent["q_filter"].as<bool>(false))
      throw ConfigError(file + ": key 'agent.q_filter' is true: the Q-filter acts with the " +
                        "critics, which the board does not hold, so the board would not act as " +
                        "the host does; export a run trained without it (e.g. " +
                        "experiments/pirl_paper_valve1.yaml)");
    const YAML::Node assurance = c.agent["assurance"];
    if (assurance && assurance.IsMap() && assurance["enabled"] &&
        assurance["enabled"].as<bool>(false)) {
      // The run's controller is the actor with its decision module: the model carries it.
      const std::string path = pt_path.string() + ".assurance";
      if (!fs::exists(path))
        throw ConfigError(path + ": missing; key 'agent.assurance.enabled' is true in " + file +
                          ", and the board runs the decision module whose parameters are saved " +
                          "there (retrain the run)");
      const YAML::Node n = load_yaml_file(path);
      if (n["calibrated"] && !n["calibrated"].as<bool>(true))
        throw ConfigError(path + ": the run ended before its module was calibrated (" +
                          "identify_episodes + calibration_episodes in " + file +
                          "): its policy acts as the guide; train it longer");
      a.assured = true;
      a.monitor = RuntimeAssurance::read_params(path);
    }
    // S(U) as the run left it: a trust region (or a beta ramp) acts with (1 - beta) of eta.
    const auto acting = read_guided_acting_state(pt_path.string());
    a.eta = (c.agent["eta"] ? c.agent["eta"].as<double>() : 0.5) *
            (1.0 - (acting ? acting->beta : 0.0));
    const std::unique_ptr<Guide> guide = make_guide(GuideContext{c.guide, file, "guide", spec});
    const auto* pi = dynamic_cast<const PiGuide*>(guide.get());
    if (!pi)
      throw ConfigError(file + ": key 'guide': " + guide->describe() +
                        ": the board runs the PI guide (type pi) only");
    a.r0 = pi->gains().r0;
    a.r1 = pi->gains().r1;
    if (a.assured) {
      const fw::MonitorParams& p = a.monitor;
      const std::string path = pt_path.string() + ".assurance";
      if (std::abs(p.r0 - a.r0) > 1e-5 || std::abs(p.r1 - a.r1) > 1e-5 ||
          std::abs(p.u_min - a.range.min) > 1e-5 || std::abs(p.u_max - a.range.max) > 1e-5)
        throw ConfigError(fmt::format(
            "{}: keys 'r0', 'r1', 'u_min', 'u_max' ({}, {}, {}, {}) are not the run's guide and "
            "range ({}, {}, {}, {}) in {}",
            path, p.r0, p.r1, p.u_min, p.u_max, a.r0, a.r1, a.range.min, a.range.max, file));
      quantise_monitor(p, path);  // refuses values the board cannot hold, naming the key
    }
  }

  // The actor as TD3 builds it (pirl's section is td3's keys and eta): its network from the
  // registry, policy.pt loaded into it.
  YAML::Node td3_keys(YAML::NodeType::Map);
  const YAML::Node known = to_yaml(Td3Config{});
  for (const auto& kv : c.agent)
    if (known[kv.first.Scalar()]) td3_keys[kv.first.Scalar()] = kv.second;
  td3_keys["type"] = "td3";
  const auto td3 = read_config<Td3Config>(td3_keys, file, "agent");
  const int obs = spec.observation_size();
  Actor actor(make_network({td3.actor_section(), file, "agent.network", obs, 1}));
  const auto widths = actor->net->plain_relu_widths();
  if (!widths)
    throw ConfigError(file + ": key 'agent': the actor is " + actor->net->describe() +
                      "; the board runs plain ReLU MLPs only");
  load_module(actor, pt_path.string(), "policy");
  a.sizes.push_back(obs);
  a.sizes.insert(a.sizes.end(), widths->begin(), widths->end());
  a.sizes.push_back(1);
  // plain_relu_widths() promises the parameters in order fc0.weight, fc0.bias, fc1.weight, ...
  const std::vector<torch::Tensor> params = actor->net->parameters();
  if (params.size() != 2 * (a.sizes.size() - 1))
    throw ConfigError(pt_path.string() + ": " + std::to_string(params.size()) +
                      " parameter tensors for a " + actor->net->describe());
  for (size_t l = 0; l + 1 < a.sizes.size(); ++l) {
    const torch::Tensor w = params[2 * l].detach().to(torch::kFloat64).contiguous();
    const torch::Tensor b = params[2 * l + 1].detach().to(torch::kFloat64).contiguous();
    a.weight.emplace_back(w.data_ptr<double>(), w.data_ptr<double>() + w.numel());
    a.bias.emplace_back(b.data_ptr<double>(), b.data_ptr<double>() + b.numel());
  }
  a.source_crc = file_crc(read_file(pt_path.string()));

  // The host's policy is the agent itself; the weights read here must reproduce it (else the
  // reading above has fallen behind the agents' files).
  // An assured run's agent is rebuilt without its module: the actor alone, which the module on
  // the board then checks (the module's state would otherwise make act() history-dependent).
  std::shared_ptr<Agent> agent;
  if (a.assured) {
    auto bare = read_config<ExperimentConfig>(load_yaml_file(file), file);  // c's nodes are shared
    bare.agent["assurance"]["enabled"] = false;
    agent = make_experiment_agent(bare, file, spec);
    agent->load_policy(pt_path.string());
  } else {
    agent = load_agent(run_dir);
  }
  a.host = [agent](const Observation& x) { return agent->act(x, false); };
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0), ctl(a.range.min, a.range.max);
  for (int k = 0; k < 64; ++k) {
    const Observation x{unit(gen), unit(gen), unit(gen), ctl(gen)};
    const double d = std::abs(a.float_control(x) - a.control(x));
    if (d > 1e-4)
      throw ConfigError(pt_path.string() + ": the weights read for the board give u = " +
                        std::to_string(a.float_control(x)) + ", the agent " +
                        std::to_string(a.control(x)) + " (a bug in read_trained_actor)");
  }
  return a;
}

// ---- the float policy --------------------------------------------------------------------

double TrainedActor::action(const Observation& x) const { return std::tanh(forward(*this, x)[0]); }

double TrainedActor::control(const Observation& x) const {
  return host ? host(x)[0] : float_control(x);
}

double TrainedActor::float_control(const Observation& x) const {
  using namespace valve_obs;
  const double a = action(x);
  if (kind == policy::kSpan) return range.min + (a + 1.0) * 0.5 * range.width();
  const double pi = range.clamp(x[kPreviousControl] - r0 * x[kAngle] - r1 * x[kPreviousAngle] +
                                (r0 + r1) * x[kReference]);
  return range.clamp(pi + eta * 0.5 * range.width() * a);
}

std::string TrainedActor::describe() const {
  std::string h;
  for (size_t l = 1; l + 1 < sizes.size(); ++l)
    h += (h.empty() ? "" : "x") + std::to_string(sizes[l]);
  if (kind == policy::kSpan) return fmt::format("td3({}, U=[{}, {}])", h, range.min, range.max);
  return fmt::format("pirl({}, eta={}, pi r0={:.4f} r1={:.4f}, U=[{}, {}]{})", h, eta, r0, r1,
                     range.min, range.max,
                     assured
                         ? fmt::format(", decision module: alpha={}, horizon {}{}{}", monitor.alpha,
                                       int(monitor.horizon), monitor.latch ? ", latched" : "",
                                       monitor.regions() ? ", kappa per operating region" : "")
                         : "");
}

// ---- quantisation ------------------------------------------------------------------------

fw::BoardMonitorParams quantise_monitor(const fw::MonitorParams& p, const std::string& what) {
  // Q14 angles: the board's 1/65535 >> 2, so the normalised angle 1 is 65535 / 4 units.
  const double q = 65535.0 / 4.0;
  auto fit = [&](const char* key, double v, double lo, double hi, double scale) {
    if (!(v * scale >= lo && v * scale <= hi) || !std::isfinite(v))
      throw ConfigError(fmt::format(
          "{}: key '{}' = {} is outside what the board's module holds ([{}, {}]); the board "
          "cannot run this module",
          what, key, v, lo / scale, hi / scale));
    return std::llround(v * scale);
  };
  fw::BoardMonitorParams b;
  b.a = static_cast<int16_t>(fit("a", p.a, -32767, 32767, 16384.0));
  b.b1 = static_cast<int16_t>(fit("b1", p.b1, -32767, 32767, 16384.0 * q / 10000.0));
  b.b2 = static_cast<int16_t>(fit("b2", p.b2, -32767, 32767, 16384.0 * q / 10000.0));
  b.c = static_cast<int32_t>(fit("c", p.c, -1073741823.0, 1073741823.0, 16384.0 * q));
  b.g0 = static_cast<int16_t>(fit("r0", p.r0, -32767, 32767, 16384.0 * 10000.0 / q));
  b.g1 = static_cast<int16_t>(fit("r1", p.r1, -32767, 32767, 16384.0 * 10000.0 / q));
  if (std::abs(b.g0 + b.g1) > 32767)
    throw ConfigError(
        fmt::format("{}: keys 'r0' + 'r1' = {} is outside what the board's module "
                    "holds ([-3.27, 3.27])",
                    what, p.r0 + p.r1));
  b.u_min = proto::pwm_units(p.u_min);
  b.u_max = proto::pwm_units(p.u_max);
  b.k_abs =
      static_cast<uint16_t>(fit("kappa_abs", (1.0 + p.alpha) * p.kappa_abs, 0, 65535, 16384.0));
  b.k_sq = static_cast<uint16_t>(fit("kappa_sq", (1.0 + p.alpha) * p.kappa_sq, 0, 65535, 16384.0));
  b.s_abs = static_cast<int32_t>(fit("slack_abs", p.slack_abs, -2147483647.0, 2147483647.0, q));
  b.s_sq =
      static_cast<int32_t>(fit("slack_sq", p.slack_sq, -2147483647.0, 2147483647.0, q * q / 256.0));
  b.excess = static_cast<uint16_t>(fit("excess_factor", p.excess_factor, 0, 65535, 256.0));
  b.horizon = static_cast<uint8_t>(fit("horizon", p.horizon, 1, policy::kMonitorMaxHorizon, 1.0));
  b.latch = p.latch ? 1 : 0;
  if (p.regions()) {  // kappa per operating region (safety_monitor.h)
    b.regions = 1;
    b.region_step = static_cast<int16_t>(fit("regions.step", p.region_step, 0, 32767, q));
    b.region_reference =
        static_cast<int16_t>(fit("regions.reference", p.region_reference, 0, 32767, q));
    for (int r = 0; r < 4; ++r) {
      const std::string ka = fmt::format("regions.kappa_abs[{}]", r),
                        ks = fmt::format("regions.kappa_sq[{}]", r);
      b.k_abs_r[r] = static_cast<uint16_t>(
          fit(ka.c_str(), (1.0 + p.alpha) * p.kappa_abs_region[r], 0, 65535, 16384.0));
      b.k_sq_r[r] = static_cast<uint16_t>(
          fit(ks.c_str(), (1.0 + p.alpha) * p.kappa_sq_region[r], 0, 65535, 16384.0));
    }
  }
  // Every state the board's module simulates stays in [kAngleLo, kAngleHi] (Q14), where its
  // arithmetic needs no saturation: the smallest interval holding the measured angles [0, 1]
  // that the ARX maps into itself for any controls in U.
  double lo = 0, hi = 16384;
  const double ul = b.u_min, uh = b.u_max;
  for (int k = 0; k < 10000; ++k) {
    const double base = b.c / 16384.0;
    auto range = [&](double coef, double x0, double x1, double& mn, double& mx) {
      mn = std::min(coef * x0, coef * x1) / 16384.0;
      mx = std::max(coef * x0, coef * x1) / 16384.0;
    };
    double a0, a1, b10, b11, b20, b21;
    range(b.a, lo, hi, a0, a1);
    range(b.b1, ul, uh, b10, b11);
    range(b.b2, ul, uh, b20, b21);
    const double nlo = std::min(lo, std::floor(base + a0 + b10 + b20) - 1);
    const double nhi = std::max(hi, std::ceil(base + a1 + b11 + b21) + 1);
    if (nlo < fw::kAngleLo || nhi > fw::kAngleHi)
      throw ConfigError(fmt::format(
          "{}: keys 'a', 'b1', 'b2', 'c' ({}, {}, {}, {}): the identified model's states leave "
          "[{}, {}] (normalised angles) for controls in U, outside what the board's module "
          "computes without saturation (|a| must be well below 1)",
          what, p.a, p.b1, p.b2, p.c, fw::kAngleLo / 16384.0, fw::kAngleHi / 16384.0));
    if (nlo == lo && nhi == hi) break;
    lo = nlo;
    hi = nhi;
  }
  return b;
}

policy::Input to_board_input(const Observation& x) {
  policy::Input in;
  in.reference = proto::angle_units(x[valve_obs::kReference]);
  in.previous_angle = proto::angle_units(x[valve_obs::kPreviousAngle]);
  in.angle = proto::angle_units(x[valve_obs::kAngle]);
  in.previous_control = proto::pwm_units(x[valve_obs::kPreviousControl]);
  return in;
}

double board_control(const std::vector<uint8_t>& model, const Observation& x) {
  policy::RamMem mem{model.data()};
  policy::Model md;
  const proto::RangePayload range{policy::get_u16(mem, 10), policy::get_u16(mem, 12)};
  const auto st = policy::parse(mem, static_cast<uint16_t>(model.size()), range, md);
  if (st != policy::kModelOk) throw ConfigError(std::string("model: ") + policy::status_name(st));
  policy::Scratch s;
  return proto::pwm_duty(policy::run(mem, md, to_board_input(x), s).control);
}

ExportReport export_avr(const TrainedActor& a) {
  const size_t layers = a.weight.size();
  if (layers > policy::kMaxLayers)
    throw ConfigError(a.run_dir + ": " + std::to_string(layers - 1) +
                      " hidden layers, the board takes at most " +
                      std::to_string(policy::kMaxLayers - 1));
  for (int n : a.sizes)
    if (n > policy::kMaxWidth)
      throw ConfigError(a.run_dir + ": a layer of " + std::to_string(n) +
                        " units, the board takes at most " + std::to_string(policy::kMaxWidth));
  const uint16_t lo = proto::pwm_units(a.range.min), hi = proto::pwm_units(a.range.max);

  // The observation box, sampled, and its corners.
  std::vector<Observation> box;
  std::mt19937_64 gen(20240611);
  std::uniform_real_distribution<double> unit(0.0, 1.0), ctl(a.range.min, a.range.max);
  for (int c = 0; c < 16; ++c)
    box.push_back({double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1),
                   (c >> 3) & 1 ? a.range.max : a.range.min});
  for (int k = 0; k < 20000; ++k) box.push_back({unit(gen), unit(gen), unit(gen), ctl(gen)});
  // The largest activation of each hidden unit: each unit gets its own scale (the next
  // layer's weights take it in, column by column).
  std::vector<std::vector<double>> act_max(layers);
  for (size_t l = 0; l < layers; ++l) act_max[l].assign(a.sizes[l + 1], 0.0);
  for (const Observation& x : box) {
    std::vector<std::vector<double>> acts;
    forward(a, x, &acts);
    for (size_t l = 0; l + 1 < layers; ++l)
      for (size_t i = 0; i < acts[l].size(); ++i)
        act_max[l][i] = std::max(act_max[l][i], acts[l][i]);
  }

  // Layer kinds: the observation (u16) and the output layer are wide; hidden-to-hidden narrow.
  std::vector<policy::LayerKind> kind(layers, policy::kNarrow);
  kind.front() = policy::kWide;
  kind.back() = policy::kWide;
  auto out_bits = [&](size_t l) -> int {
    if (l + 1 == layers) return 0;
    return kind[l + 1] == policy::kWide ? 16 : 8;
  };

  std::vector<uint8_t> m(policy::kHeaderSize, 0);
  m[0] = 'V';
  m[1] = 'R';
  m[2] = 'P';
  m[3] = 'M';
  m[4] = a.assured ? policy::kVersionAssured : policy::kVersion;
  m[7] = a.assured ? static_cast<uint8_t>(policy::kHasMonitor |
                                          (a.monitor.regions() ? policy::kHasRegions : 0))
                   : 0;
  m[5] = static_cast<uint8_t>(a.kind);
  m[6] = static_cast<uint8_t>(layers);
  set16(m, 10, lo);
  set16(m, 12, hi);
  if (a.kind == policy::kGuided) {
    const policy::PiGains g = policy::quantise_pi(a.r0, a.r1);
    set16(m, 14, static_cast<uint16_t>(g.r0q));
    set16(m, 16, static_cast<uint16_t>(g.r1q));
    m[18] = g.shift;
    // xi [1/10000] = a * eta (hi - lo) / 2 = a_q15 * xi_scale >> xi_shift.
    const double h = a.eta * 0.5 * (hi - lo);
    int k2 = 0;
    while (k2 < 15 && h * std::ldexp(1.0, k2 + 1) <= 65535.0) ++k2;
    set16(m, 20, static_cast<uint16_t>(std::lround(std::ldexp(h, k2))));
    m[19] = static_cast<uint8_t>(15 + k2);
  }
  for (size_t l = 0; l < a.sizes.size(); ++l)
    set16(m, 22 + 2 * l, static_cast<uint16_t>(a.sizes[l]));
  set16(m, 36, a.source_crc);

  // Input scales (real value of one input unit) and the largest input of each layer.
  std::vector<double> in_scale = {1.0 / 65535, 1.0 / 65535, 1.0 / 65535, 1.0 / 10000};
  std::vector<double> in_max = {65535, 65535, 65535, double(hi)};
  int parameters = 0;
  for (size_t l = 0; l < layers; ++l) {
    const int n_in = a.sizes[l], n_out = a.sizes[l + 1];
    const int bits = out_bits(l);
    const double qmax = bits == 8 ? 255.0 : 65535.0;
    std::vector<double> out_scale(n_out);
    for (int i = 0; i < n_out; ++i)
      out_scale[i] = bits == 0 ? 1.0 / 4096.0 : std::max(act_max[l][i], 1e-6) / qmax;
    m.push_back(static_cast<uint8_t>(kind[l]));
    m.push_back(static_cast<uint8_t>(bits));
    std::vector<uint8_t> rows, weights;
    std::vector<std::vector<uint8_t>> narrow_rows;
    for (int i = 0; i < n_out; ++i) {
      std::vector<double> w(n_in);
      double wmax = 0.0, bound = 0.0;
      for (int j = 0; j < n_in; ++j) {
        w[j] = a.weight[l][i * n_in + j] * in_scale[j];
        wmax = std::max(wmax, std::abs(w[j]));
        bound += std::abs(w[j]) * in_max[j];
      }
      const double b = a.bias[l][i];
      double sw;
      if (kind[l] == policy::kWide)  // no accumulator overflow for any input
        sw = std::max({wmax / 32767.0, bound / 1073741824.0, std::abs(b) / 536870912.0, 1e-300});
      else
        sw = std::max({wmax / 127.0, std::abs(b) / 536870912.0, 1e-300});
      // A unit that is never active on the box outputs 0; one whose range is finer than its
      // accumulator's step gets the accumulator's step.
      const bool dead = bits != 0 && act_max[l][i] <= 1e-9;
      if (bits != 0) out_scale[i] = std::max(out_scale[i], sw * 1.0001);
      auto [mult, shift] =
          multiplier(sw / out_scale[i], fmt::format("{}: layer {} row {}", a.run_dir, l, i));
      if (dead) {
        mult = 0;
        out_scale[i] = 0.0;  // always 0: the next layer's weights on it are 0
      }
      put32(rows, static_cast<uint32_t>(static_cast<int32_t>(std::lround(b / sw))));
      put16(rows, mult);
      rows.push_back(shift);
      if (kind[l] == policy::kNarrow) narrow_rows.emplace_back();
      for (int j = 0; j < n_in; ++j) {
        const long q = std::lround(w[j] / sw);
        if (kind[l] == policy::kWide)
          put16(weights,
                static_cast<uint16_t>(static_cast<int16_t>(std::clamp(q, -32767L, 32767L))));
        else
          narrow_rows.back().push_back(static_cast<uint8_t>(std::clamp(q, -127L, 127L) + 128));
      }
      parameters += n_in + 1;
    }
    for (const auto& r : narrow_rows) weights.insert(weights.end(), r.begin(), r.end());
    m.insert(m.end(), rows.begin(), rows.end());
    m.insert(m.end(), weights.begin(), weights.end());
    in_scale = out_scale;
    in_max.assign(n_out, qmax);
  }
  if (a.assured) {  // the module's block (policy.h, version 2)
    const fw::BoardMonitorParams b =
        quantise_monitor(a.monitor, a.run_dir + "/policy.pt.assurance");
    for (int16_t v : {b.a, b.b1, b.b2}) put16(m, static_cast<uint16_t>(v));
    put32(m, static_cast<uint32_t>(b.c));
    put16(m, static_cast<uint16_t>(b.g0));
    put16(m, static_cast<uint16_t>(b.g1));
    put16(m, b.k_abs);
    put16(m, b.k_sq);
    put32(m, static_cast<uint32_t>(b.s_abs));
    put32(m, static_cast<uint32_t>(b.s_sq));
    put16(m, b.excess);
    m.push_back(b.horizon);
    m.push_back(b.latch);
    if (b.regions) {  // its operating regions' block (policy.h, kHasRegions)
      put16(m, static_cast<uint16_t>(b.region_step));
      put16(m, static_cast<uint16_t>(b.region_reference));
      for (uint16_t k : b.k_abs_r) put16(m, k);
      for (uint16_t k : b.k_sq_r) put16(m, k);
    }
  }
  if (m.size() + 2 > 65535) throw ConfigError(a.run_dir + ": the model is larger than 64 kB");
  set16(m, 8, static_cast<uint16_t>(m.size() + 2));
  uint16_t crc = 0xFFFFu;
  for (uint8_t byte : m) crc = proto::crc16_update(crc, byte);
  put16(m, crc);

  ExportReport r;
  r.model = std::move(m);
  r.parameters = parameters;
  r.crc = crc;
  r.calibration_points = static_cast<int>(box.size());
  policy::RamMem mem{r.model.data()};
  policy::Model md;
  if (policy::parse(mem, static_cast<uint16_t>(r.model.size()), {lo, hi}, md) != policy::kModelOk)
    throw ConfigError(a.run_dir + ": the exported model does not parse (a bug)");
  policy::Scratch scratch;
  for (const Observation& x : box) {
    // On the board the observation is in its own units: compare on the same quantised input.
    const policy::Input q = to_board_input(x);
    const Observation xq{proto::angle_value(q.reference), proto::angle_value(q.previous_angle),
                         proto::angle_value(q.angle), proto::pwm_duty(q.previous_control)};
    const double u = proto::pwm_duty(policy::run(mem, md, q, scratch).control);
    r.max_control_error = std::max(r.max_control_error, std::abs(u - a.control(xq)));
  }
  return r;
}

void write_file(const std::string& path, const std::vector<uint8_t>& bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    if (!out) throw ConfigError("cannot write " + path);
  }
  fs::rename(tmp, path);
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError("cannot read " + path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string intel_hex(const std::vector<uint8_t>& bytes, uint32_t base) {
  std::string out;
  auto record = [&](uint8_t type, uint16_t addr, const uint8_t* data, uint8_t n) {
    uint8_t sum = static_cast<uint8_t>(n + (addr >> 8) + (addr & 0xFF) + type);
    char line[64];
    std::snprintf(line, sizeof(line), ":%02X%04X%02X", n, addr, type);
    out += line;
    for (uint8_t i = 0; i < n; ++i) {
      std::snprintf(line, sizeof(line), "%02X", data[i]);
      out += line;
      sum = static_cast<uint8_t>(sum + data[i]);
    }
    std::snprintf(line, sizeof(line), "%02X\n", static_cast<uint8_t>(-sum));
    out += line;
  };
  for (size_t at = 0; at < bytes.size(); at += 16) {
    const uint8_t n = static_cast<uint8_t>(std::min<size_t>(16, bytes.size() - at));
    record(0x00, static_cast<uint16_t>(base + at), bytes.data() + at, n);
  }
  record(0x01, 0, nullptr, 0);
  return out;
}

}  // namespace valverl
