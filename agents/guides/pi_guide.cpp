#include "agents/guides/pi_guide.h"

#include <fmt/format.h>

#include <map>
#include <set>

#include "core/observation_names.h"

namespace valverl {

PiGains resolve_pi_gains(const PiGuideConfig& c, const EnvSpec& spec, const std::string& who) {
  if (c.gains == "preset") return {spec.meta("pi.r0", who), spec.meta("pi.r1", who)};
  if (c.gains == "manual") return {c.r0, c.r1};
  ArxModel m;
  m.a = spec.meta("arx.a", who);
  m.b1 = spec.meta("arx.b1", who);
  m.b2 = spec.meta("arx.b2", who);
  return design_pi(m, c.zeta, c.rise_time_s, spec.period(who)).gains;  // the env's sample time
}

PiLayout PiLayout::from(const EnvSpec& spec, const std::string& who, bool supply) {
  PiLayout l;
  if (supply)
    l.supply = spec.index("supply", who + " (supply_compensation: set env.observe_supply)");
  // By the generic names (core/observation_names.h): a valve's angle is its output.
  l.reference = spec.index(obs::kReference, who);
  l.previous_angle = spec.index(obs::kPreviousOutput, who);
  l.angle = spec.index(obs::kOutput, who);
  l.previous_control = spec.index(obs::kPreviousControl, who);
  return l;
}

void PiGuide::control_batch(const float* x, int n, int observation_size, float* out) const {
  const float r0 = static_cast<float>(g_.r0), r1 = static_cast<float>(g_.r1);
  const float lo = static_cast<float>(range_.min), hi = static_cast<float>(range_.max);
  for (int i = 0; i < n; ++i, x += observation_size) {
    if (at_.supply >= 0) {  // control()'s arithmetic, in float
      const float du =
          -r0 * x[at_.angle] - r1 * x[at_.previous_angle] + (r0 + r1) * x[at_.reference];
      const float u = x[at_.previous_control] + du / x[at_.supply];
      out[i] = u < lo ? lo : (u > hi ? hi : u);
      continue;
    }
    const float u = x[at_.previous_control] - r0 * x[at_.angle] - r1 * x[at_.previous_angle] +
                    (r0 + r1) * x[at_.reference];
    out[i] = u < lo ? lo : (u > hi ? hi : u);
  }
}

std::string PiGuide::describe() const {
  return fmt::format("pi(r0={:.4f}, r1={:.4f}{})", g_.r0, g_.r1,
                     at_.supply >= 0 ? ", supply-compensated" : "");
}

namespace {
std::map<std::string, std::vector<std::string>>& examples() {
  static std::map<std::string, std::vector<std::string>> m;
  return m;
}
}  // namespace

const std::vector<std::string>& guide_examples(const std::string& name) {
  static const std::vector<std::string> none;
  const auto it = examples().find(name);
  return it == examples().end() ? none : it->second;
}

bool add_guide_examples(const std::string& name, std::vector<std::string> e) {
  auto& v = examples()[name];
  v.insert(v.end(), e.begin(), e.end());
  return true;
}

namespace {
// The channel a metadata key is published for: i of `key.i` (i >= 1), 0 for a plain key.
int metadata_channel(const std::string& key, std::string* plain) {
  const auto dot = key.rfind('.');
  if (dot == std::string::npos || dot + 1 == key.size()) return 0;
  for (std::size_t c = dot + 1; c < key.size(); ++c)
    if (key[c] < '0' || key[c] > '9') return 0;
  *plain = key.substr(0, dot);
  return std::stoi(key.substr(dot + 1));
}

// The env as the single-input plant of channel j: its range is U, channel j's previous
// control and lags take the names of channel 0's (which take j's), so the guide's layout finds
// them by the generic names, and channel j's metadata (key.j) is under the plain key. A key
// published per channel (some key.i) that channel j lacks is dropped: a guide needing it then
// fails naming it instead of reading the first channel's.
EnvSpec channel_view(const EnvSpec& spec, int j) {
  EnvSpec v = spec;
  const ActionChannel ch = spec.actions[j];
  v.set_actions({ch});
  if (j == 0) return v;
  std::set<std::string> per_channel;
  for (const auto& kv : spec.metadata) {
    std::string plain;
    if (metadata_channel(kv.first, &plain) > 0) per_channel.insert(plain);
  }
  v.metadata.clear();
  for (const auto& [key, value] : spec.metadata) {
    std::string plain;
    const int i = metadata_channel(key, &plain);
    if (i == 0 && !per_channel.count(key)) v.metadata[key] = value;
    if (i == j) v.metadata[plain] = value;
  }
  for (auto& name : v.observation_names) {
    std::string swapped;
    if (name == obs::kPreviousControl) swapped = obs::previous_control_of(j);
    if (name == obs::previous_control_of(j)) swapped = obs::kPreviousControl;
    for (int k = 2; k < 64 && swapped.empty(); ++k) {
      if (name == obs::control_lag(k)) swapped = obs::control_lag_of(j, k);
      if (name == obs::control_lag_of(j, k)) swapped = obs::control_lag(k);
    }
    if (!swapped.empty()) name = swapped;
  }
  return v;
}
}  // namespace

std::unique_ptr<Guide> make_guide(const GuideContext& ctx) {
  std::string type = "pi";
  const bool section = ctx.config && ctx.config.IsMap();
  if (section && ctx.config["type"]) type = ctx.config["type"].as<std::string>();
  const std::string where = ctx.file + ": key '" + ctx.key;
  const EnvSpec& spec = ctx.spec;
  const int m = spec.action_size();
  const bool keyed = section && (ctx.config["channel"] || ctx.config["hold"]);
  if (!keyed && m == 1)  // a single-input env: the guide's section as it is
    return GuideRegistry::instance().create(type, where + ".type'", ctx);

  // The channel keys (guide.h), read here for every guide; the rest of the section is its own.
  int j = 0;
  if (section && ctx.config["channel"]) {
    const std::string name = ctx.config["channel"].Scalar();
    j = spec.find_action(name);
    if (j < 0) {
      std::string names;
      for (const auto& ch : spec.actions) names += (names.empty() ? "" : ", ") + ch.name;
      throw ConfigError(fmt::format("{}.channel': env '{}' has no input channel '{}' (it has: {})",
                                    where, spec.name, name, names.empty() ? "one" : names));
    }
  }
  const std::vector<ControlRange> ranges = [&] {
    std::vector<ControlRange> r;
    if (spec.actions.empty()) r.push_back(spec.control);
    for (const auto& ch : spec.actions) r.push_back(ch.range);
    return r;
  }();
  Action held = Action::filled(m, 0.0);
  for (int k = 0; k < m; ++k) held[k] = ranges[k].clamp(0.0);  // each at rest
  if (section && ctx.config["hold"]) {
    const YAML::Node h = ctx.config["hold"];
    if (!h.IsSequence() || static_cast<int>(h.size()) != m - 1)
      throw ConfigError(fmt::format(
          "{}.hold': expected a list of {} values, one per channel other than the driven one "
          "(env '{}' has {} input channels)",
          where, m - 1, spec.name, m));
    for (int k = 0, i = 0; k < m; ++k) {
      if (k == j) continue;
      const std::string at = fmt::format("{}.hold[{}]'", where, i);
      double v = 0.0;
      try {
        v = h[i].as<double>();
      } catch (const YAML::Exception&) {
        throw ConfigError(at + ": value '" + (h[i].IsScalar() ? h[i].Scalar() : "") +
                          "' is not a number");
      }
      if (!ranges[k].contains(v))
        throw ConfigError(fmt::format("{}: value {} is outside channel '{}''s range [{}, {}]", at,
                                      v, spec.actions[k].name, ranges[k].min, ranges[k].max));
      held[k] = v;
      ++i;
    }
  }
  GuideContext own = ctx;
  if (section) {
    own.config.reset(YAML::Clone(ctx.config));  // rebinds: `=` would write into the caller's
    own.config.remove("channel");
    own.config.remove("hold");
  }
  if (m > 1) own.spec = channel_view(spec, j);
  auto guide = GuideRegistry::instance().create(type, where + ".type'", own);
  if (m > 1) guide->drive(j, held);
  return guide;
}

VALVERL_REGISTER_GUIDE("pi", PiGuideConfig, [](const GuideContext& ctx) -> std::unique_ptr<Guide> {
  const auto c = read_config<PiGuideConfig>(ctx.config, ctx.file, ctx.key);
  const std::string who = ctx.file + ": guide '" + c.type + "'";
  return std::make_unique<PiGuide>(resolve_pi_gains(c, ctx.spec, who), ctx.spec.control,
                                   PiLayout::from(ctx.spec, who, c.supply_compensation));
});
VALVERL_GUIDE_EXAMPLES("pi", "{type: pi, gains: design, zeta: 0.8, rise_time_s: 0.5}",
                       "{type: pi, gains: manual, r0: 0.3, r1: -0.25}");

}  // namespace valverl
