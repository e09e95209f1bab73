#include "agents/guides/pi_guide.h"

#include <fmt/format.h>

#include <map>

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

std::unique_ptr<Guide> make_guide(const GuideContext& ctx) {
  std::string type = "pi";
  if (ctx.config && ctx.config.IsMap() && ctx.config["type"])
    type = ctx.config["type"].as<std::string>();
  // A guide's control is one number (Guide::control): it drives a single-input env.
  if (ctx.spec.action_size() > 1)
    throw ConfigError(
        fmt::format("{}: key '{}.type': guide '{}' drives one input channel; env '{}' has {}",
                    ctx.file, ctx.key, type, ctx.spec.name, ctx.spec.action_size()));
  return GuideRegistry::instance().create(type, ctx.file + ": key '" + ctx.key + ".type'", ctx);
}

VALVERL_REGISTER_CONFIG(GuideRegistry, "pi", PiGuideConfig,
                        [](const GuideContext& ctx) -> std::unique_ptr<Guide> {
                          const auto c = read_config<PiGuideConfig>(ctx.config, ctx.file, ctx.key);
                          const std::string who = ctx.file + ": guide '" + c.type + "'";
                          return std::make_unique<PiGuide>(
                              resolve_pi_gains(c, ctx.spec, who), ctx.spec.control,
                              PiLayout::from(ctx.spec, who, c.supply_compensation));
                        });
VALVERL_GUIDE_EXAMPLES("pi", "{type: pi, gains: design, zeta: 0.8, rise_time_s: 0.5}",
                       "{type: pi, gains: manual, r0: 0.3, r1: -0.25}");

}  // namespace valverl
