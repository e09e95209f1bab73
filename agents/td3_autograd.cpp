// TD3's autograd path: any registered network, LibTorch autograd and torch::optim::Adam.
#include <cstring>
#include <sstream>

#include "agents/autograd.h"
#include "agents/serialize.h"
#include "agents/td3_nets.h"

namespace valverl {

Td3Modules make_td3_modules(const NetworkContext& actor, const NetworkContext& critic) {
  // One statement each: the order torch's generator is drawn in is the order written here
  // (function arguments have no evaluation order).
  Td3Modules m;
  m.actor = Actor(make_network(actor));
  auto q1 = make_network(critic);
  auto q2 = make_network(critic);
  m.critic = TwinCritic(q1, q2);
  m.actor_target = Actor(make_network(actor));
  auto q1_target = make_network(critic);
  auto q2_target = make_network(critic);
  m.critic_target = TwinCritic(q1_target, q2_target);
  return m;
}

namespace {

constexpr uint64_t kAutogradMagic = 0x4441524754445456ULL;  // "VTDTGRAD"

void copy_params(torch::nn::Module& to, const torch::nn::Module& from) {
  torch::NoGradGuard no_grad;
  auto t = to.parameters();
  const auto f = from.parameters();
  for (std::size_t k = 0; k < t.size(); ++k) t[k].copy_(f[k]);
}

class AutogradTd3Nets : public Td3Nets {
 public:
  AutogradTd3Nets(Td3Modules m, const Td3NetsOptions& o)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        actor_opt_(m_.actor->parameters(), torch::optim::AdamOptions(o.actor_lr)),
        critic_opt_(m_.critic->parameters(), torch::optim::AdamOptions(o.critic_lr)) {
    copy_params(*m_.actor_target, *m_.actor);
    copy_params(*m_.critic_target, *m_.critic);
    for (auto& p : m_.actor_target->parameters()) p.set_requires_grad(false);
    for (auto& p : m_.critic_target->parameters()) p.set_requires_grad(false);
  }

  void actor(const float* x, int n, bool target, float* a) override {
    torch::NoGradGuard no_grad;
    const auto out = (target ? m_.actor_target : m_.actor)->forward(rows(x, n, obs_)).contiguous();
    std::memcpy(a, out.data_ptr<float>(), sizeof(float) * n * na_);
  }

  void target_q_max(const float* x, const float* u, int n, float* q) override {
    torch::NoGradGuard no_grad;
    const auto xu = torch::cat({rows(x, n, obs_), rows(u, n, na_)}, 1);
    const auto out =
        torch::max(m_.critic_target->q1->forward(xu), m_.critic_target->q2->forward(xu))
            .contiguous();
    std::memcpy(q, out.data_ptr<float>(), sizeof(float) * n);
  }

  std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                        int n) override {
    const auto xu = torch::cat({rows(x, n, obs_), rows(u, n, na_)}, 1);
    const auto target = rows(y, n, 1);
    const auto q1 = m_.critic->q1->forward(xu), q2 = m_.critic->q2->forward(xu);
    const auto loss = torch::mse_loss(q1, target) + torch::mse_loss(q2, target);
    critic_opt_.zero_grad();
    loss.backward();
    critic_opt_.step();
    return {loss.item<double>(), q1.mean().item<double>()};
  }

  double actor_step(const float* x, int n, const ControlMap& map) override {
    const auto xt = rows(x, n, obs_);
    const auto a = m_.actor->forward(xt);
    // u = map(x, a) with its exact derivative du/da (agents/control_map.h).
    const auto a_val = a.detach().contiguous();
    std::vector<float> u(n * na_), du_da(n * na_);
    map.to_control(x, a_val.data_ptr<float>(), n, u.data(), du_da.data());
    const auto u_t =
        rows(u.data(), n, na_).clone() + rows(du_da.data(), n, na_).clone() * (a - a_val);
    const auto loss = m_.critic->q1->forward(torch::cat({xt, u_t}, 1)).mean();
    actor_opt_.zero_grad();
    loss.backward();  // the critics' gradients it leaves are cleared by the next critic step
    actor_opt_.step();
    return loss.item<double>();
  }

  void polyak(double tau) override {
    valverl::polyak(*m_.actor_target, *m_.actor, tau);
    valverl::polyak(*m_.critic_target, *m_.critic, tau);
  }

  void zero_actor_output() override {
    torch::NoGradGuard no_grad;
    for (Actor* a : {&m_.actor, &m_.actor_target}) {
      auto p = (*a)->parameters();
      p[p.size() - 1].zero_();
      p[p.size() - 2].zero_();
    }
  }

  void save(std::ostream& o) const override {
    torch::serialize::OutputArchive archive;
    for (const auto& [name, mod] : named()) {
      torch::serialize::OutputArchive sub;
      mod->save(sub);
      archive.write(name, sub);
    }
    torch::serialize::OutputArchive aopt, copt;
    actor_opt_.save(aopt);
    critic_opt_.save(copt);
    archive.write("actor_opt", aopt);
    archive.write("critic_opt", copt);
    std::ostringstream blob;
    archive.save_to(blob);
    const std::string s = blob.str();
    put(o, kAutogradMagic);
    put(o, static_cast<int64_t>(s.size()));
    o.write(s.data(), static_cast<std::streamsize>(s.size()));
  }

  void load(std::istream& i, const std::string& path) override {
    uint64_t magic = 0;
    get(i, magic);
    if (!i || magic != kAutogradMagic)
      throw ConfigError(path +
                        ": not an autograd-path TD3 checkpoint (written by the fast path, "
                        "another version, or damaged)");
    const std::string s = get_sized(i, path, "networks archive");
    try {
      std::istringstream blob(s);
      torch::serialize::InputArchive archive;
      archive.load_from(blob);
      for (const auto& [name, mod] : named()) {
        torch::serialize::InputArchive sub;
        archive.read(name, sub);
        mod->load(sub);
      }
      torch::serialize::InputArchive aopt, copt;
      archive.read("actor_opt", aopt);
      archive.read("critic_opt", copt);
      actor_opt_.load(aopt);
      critic_opt_.load(copt);
    } catch (const c10::Error& e) {
      std::string first = e.what();
      throw ConfigError(path +
                        ": the checkpoint's networks do not load (another network shape, "
                        "another version, or damage): " +
                        first.substr(0, first.find('\n')));
    }
  }

  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override { load_module(m_.actor, path, "policy"); }
  Td3Modules& modules() override { return m_; }
  const char* path() const override { return "autograd"; }

 private:
  std::vector<std::pair<std::string, torch::nn::Module*>> named() const {
    return {{"actor", m_.actor.get()},
            {"critic", m_.critic.get()},
            {"actor_target", m_.actor_target.get()},
            {"critic_target", m_.critic_target.get()}};
  }

  mutable Td3Modules m_;  // saving a module is not const in LibTorch
  int obs_;
  int na_;  // action channels
  torch::optim::Adam actor_opt_, critic_opt_;
};

}  // namespace

std::unique_ptr<Td3Nets> make_autograd_td3_nets(Td3Modules m, const Td3NetsOptions& o) {
  return std::make_unique<AutogradTd3Nets>(std::move(m), o);
}

}  // namespace valverl
