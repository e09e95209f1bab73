// The guide controller run as an agent: the baseline of every comparison.
#include <fmt/format.h>

#include <fstream>

#include "agents/guides/guide.h"
#include "core/agent.h"

namespace valverl {

namespace {

struct GuideAgentConfig {
  static constexpr const char* kDocNote =
      "the controller is the experiment's `guide:` section (see guide.*)";
  std::string type = "guide";
  template <class V>
  void visit(V& v) {
    v("type", type, "agent type (registered name)");
  }
};

// The guide controller behind the agent interface: the baseline of every comparison
// (the paper's PI), trained for zero steps.
class GuideAgent : public Agent {
 public:
  explicit GuideAgent(std::unique_ptr<Guide> guide) : guide_(std::move(guide)) {}
  Action act(const Observation& x, bool) override { return guide_->control_action(x); }
  void observe(const Transition&) override {}
  UpdateStats update() override {
    UpdateStats s;
    s.critic_loss = s.actor_loss = s.q_mean = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  // Nothing to save but a marker that names the guide, so a run directory is complete.
  void save_checkpoint(const std::string& path) const override { write_marker(path); }
  void load_checkpoint(const std::string&) override {}
  void save_policy(const std::string& path) const override { write_marker(path); }
  void load_policy(const std::string&) override {}
  std::string describe() const override { return "guide(" + guide_->describe() + ")"; }
  YAML::Node resolved_config() const override { return to_yaml(GuideAgentConfig{}); }
  bool learns() const override { return false; }

 private:
  void write_marker(const std::string& path) const {
    std::ofstream o(path, std::ios::trunc);
    o << describe() << "\n";
    if (!o) throw std::runtime_error("cannot write " + path);
  }
  std::unique_ptr<Guide> guide_;
};

std::unique_ptr<Guide> guide_for(const AgentContext& ctx) {
  return make_guide(GuideContext{ctx.guide, ctx.file, "guide", ctx.spec});
}

}  // namespace

VALVERL_REGISTER_CONFIG(AgentRegistry, "guide", GuideAgentConfig,
                        [](const AgentContext& ctx) -> std::unique_ptr<Agent> {
                          read_config<GuideAgentConfig>(ctx.config, ctx.file, ctx.key);
                          return std::make_unique<GuideAgent>(guide_for(ctx));
                        });

}  // namespace valverl
