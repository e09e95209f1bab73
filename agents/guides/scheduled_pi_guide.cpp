// A gain-scheduled PI guide: the paper's velocity-form PI (eq. 1) whose gains are scaled by
// a factor interpolated over the current angle,
//   u_t = clamp_U(u_{t-1} - s(alpha_t) [r0 alpha_t + r1 alpha_{t-1} - (r0 + r1) alpha_ref_t]),
// so that, e.g., the low-angle region where section V-A sees the PI oscillate can get softer
// gains. Still a pure function of the observation, as PAG's critic target needs.
//
//   guide: {type: scheduled_pi, gains: preset, angles: [0.0, 0.5, 1.0], scales: [0.6, 1.0, 1.0]}
//
// Adding this guide took this file and the registration line at its end.
#include <fmt/format.h>

#include <algorithm>

#include "agents/guides/pi_guide.h"

namespace valverl {
namespace {

struct ScheduledPiConfig {
  PiGuideConfig pi;
  std::vector<double> angles = {0.0, 1.0};  // breakpoints on alpha_t, increasing
  std::vector<double> scales = {1.0, 1.0};  // gain factor at each breakpoint

  ScheduledPiConfig() { pi.type = "scheduled_pi"; }
  template <class V>
  void visit(V& v) {
    pi.visit(v);  // the PI's keys (gains, r0, r1, ...), flat in the same mapping
    v("angles", angles, "angle breakpoints of the schedule (increasing)", Range{0.0, 1.0});
    v("scales", scales, "gain factor at each breakpoint", Range{0.0, 10.0});
  }
  void validate(const YamlReader& r) const {
    if (angles.size() != scales.size() || angles.empty())
      r.fail("scales", fmt::format("needs one value per angle breakpoint ({} angles, {} scales)",
                                   angles.size(), scales.size()));
    for (std::size_t i = 1; i < angles.size(); ++i)
      if (angles[i] <= angles[i - 1]) r.fail("angles", "must be strictly increasing");
  }
};

class ScheduledPiGuide : public Guide {
 public:
  ScheduledPiGuide(const ScheduledPiConfig& c, const PiGains& g, const ControlRange& range,
                   const PiLayout& at)
      : c_(c), g_(g), range_(range), at_(at) {}

  double scale(double angle) const {
    const auto& a = c_.angles;
    const auto& s = c_.scales;
    if (angle <= a.front()) return s.front();
    if (angle >= a.back()) return s.back();
    const std::size_t k = std::upper_bound(a.begin(), a.end(), angle) - a.begin();
    const double w = (angle - a[k - 1]) / (a[k] - a[k - 1]);
    return (1 - w) * s[k - 1] + w * s[k];
  }
  double control(const Observation& x) const override {
    const double du =
        g_.r0 * x[at_.angle] + g_.r1 * x[at_.previous_angle] - (g_.r0 + g_.r1) * x[at_.reference];
    return range_.clamp(x[at_.previous_control] - scale(x[at_.angle]) * du);
  }
  std::string describe() const override {
    return fmt::format("scheduled_pi(r0={:.4f}, r1={:.4f}, {} breakpoints)", g_.r0, g_.r1,
                       c_.angles.size());
  }

 private:
  ScheduledPiConfig c_;
  PiGains g_;
  ControlRange range_;
  PiLayout at_;
};

}  // namespace

VALVERL_REGISTER_GUIDE("scheduled_pi", ScheduledPiConfig,
                       [](const GuideContext& ctx) -> std::unique_ptr<Guide> {
                         const auto c =
                             read_config<ScheduledPiConfig>(ctx.config, ctx.file, ctx.key);
                         const std::string who = ctx.file + ": guide 'scheduled_pi'";
                         return std::make_unique<ScheduledPiGuide>(
                             c, resolve_pi_gains(c.pi, ctx.spec, who), ctx.spec.control,
                             PiLayout::from(ctx.spec, who));
                       });
VALVERL_GUIDE_EXAMPLES(
    "scheduled_pi", "{type: scheduled_pi, angles: [0.0, 0.5, 1.0], scales: [0.6, 1.0, 1.0]}",
    "{type: scheduled_pi, gains: design, angles: [0.0, 1.0], scales: [0.5, 2.0]}");

}  // namespace valverl
