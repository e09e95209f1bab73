#include "agents/guides/pi_guide.h"

#include <fmt/format.h>

namespace valverl {

PiGains resolve_pi_gains(const PiGuideConfig& c, const ValveParams& valve) {
  if (c.gains == "preset") return {valve.paper.r0, valve.paper.r1};
  if (c.gains == "manual") return {c.r0, c.r1};
  ArxModel m;
  m.a = valve.paper.a;
  m.b1 = valve.paper.b1;
  m.b2 = valve.paper.b2;
  return design_pi(m, c.zeta, c.rise_time_s).gains;
}

void PiGuide::control_batch(const float* x, int n, float* out) const {
  const float r0 = static_cast<float>(g_.r0), r1 = static_cast<float>(g_.r1);
  const float lo = static_cast<float>(range_.min), hi = static_cast<float>(range_.max);
  for (int i = 0; i < n; ++i, x += 4) {
    const float u = x[3] - r0 * x[2] - r1 * x[1] + (r0 + r1) * x[0];
    out[i] = u < lo ? lo : (u > hi ? hi : u);
  }
}

std::string PiGuide::describe() const { return fmt::format("pi(r0={:.4f}, r1={:.4f})", g_.r0, g_.r1); }

std::unique_ptr<Guide> make_guide(const GuideContext& ctx) {
  std::string type = "pi";
  if (ctx.config && ctx.config.IsMap() && ctx.config["type"]) type = ctx.config["type"].as<std::string>();
  return GuideRegistry::instance().create(type, ctx.file + ": key '" + ctx.key + ".type'", ctx);
}

VALVERL_REGISTER(GuideRegistry, "pi", [](const GuideContext& ctx) -> std::unique_ptr<Guide> {
  const auto c = read_config<PiGuideConfig>(ctx.config, ctx.file, ctx.key);
  return std::make_unique<PiGuide>(resolve_pi_gains(c, ctx.valve), ctx.valve.control_range());
});

}  // namespace valverl
