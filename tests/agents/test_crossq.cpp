// CrossQ (agents/crossq.h) against a direct LibTorch computation: its critic target is the
// online critics' joint pass over (x, u) and (x', u') (no target networks), terminals cut the
// bootstrap, and past the batch-renormalisation warm-up the r/d corrections (Ioffe 2017,
// agents/networks/batch_renorm.cpp) are what the critics normalise with.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <sstream>

#include "agents/autograd.h"
#include "agents/crossq.h"
#include "agents/crossq_nets.h"
#include "agents/networks/network.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

// The run's generator (the policy's noise), which the test replays.
struct Probe : CrossQAgent {
  using CrossQAgent::CrossQAgent;
  Rng& rng() { return rng_; }
};

YAML::Node brn(int64_t warmup) {
  return YAML::Load("{type: batch_renorm_mlp, hidden: [8], momentum: 0.1, warmup_steps: " +
                    std::to_string(warmup) + "}");
}

// The layer by hand: one batch_renorm_mlp layer past its warm-up, from its own running
// statistics, against the paper's r and d (Ioffe 2017, Algorithm 1).
TEST(BatchRenorm, PastTheWarmupTheCorrectionsRAndDAreApplied) {
  torch::manual_seed(1);
  auto net = make_network({brn(2), "exp.yaml", "network", 2, 1});
  net->train();
  for (int k = 0; k < 3; ++k) net->forward(torch::randn({16, 2}));  // 3 passes > warm-up 2
  std::map<std::string, torch::Tensor> p;
  for (const auto& kv : net->named_parameters()) p[kv.key()] = kv.value().detach().clone();
  for (const auto& kv : net->named_buffers()) p[kv.key()] = kv.value().detach().clone();
  ASSERT_EQ(p["brn0.steps"].item<int64_t>(), 3);
  // A batch far from the running statistics: r and d are clipped.
  const auto x = torch::randn({16, 2}) * 4.0 + 2.0;
  const auto out = net->forward(x).detach();

  const double eps = 0.001, r_max = 3.0, d_max = 5.0;
  auto renorm = [&](const std::string& l, const torch::Tensor& h) {
    const auto mu_b = h.mean(0), var_b = h.var(0);
    const auto sigma = (p[l + ".running_var"] + eps).sqrt();
    const auto r = ((var_b + eps).sqrt() / sigma).clamp(1.0 / r_max, r_max);
    const auto d = ((mu_b - p[l + ".running_mean"]) / sigma).clamp(-d_max, d_max);
    // mean and variance that turn the batch-normalised h into r h_hat + d
    const auto mean = mu_b - d * var_b.sqrt() / r, var = var_b / (r * r);
    return p[l + ".scale"] * (h - mean) / (var + eps).sqrt() + p[l + ".bias"];
  };
  auto linear = [&](const std::string& l, const torch::Tensor& h) {
    return torch::matmul(h, p[l + ".weight"].t()) + p[l + ".bias"];
  };
  const auto h = torch::relu(linear("fc0", renorm("brn0", x)));
  const auto expected = linear("fc1", renorm("brn1", h));
  EXPECT_TRUE(torch::allclose(out, expected, 1e-5, 1e-6)) << out << expected;
  // The corrections mattered: plain batch normalisation gives another output.
  auto plain = [&](const std::string& l, const torch::Tensor& v) {
    return p[l + ".scale"] * (v - v.mean(0)) / (v.var(0) + eps).sqrt() + p[l + ".bias"];
  };
  const auto bn = linear("fc1", plain("brn1", torch::relu(linear("fc0", plain("brn0", x)))));
  EXPECT_GT((out - bn).abs().max().item<double>(), 1e-3);
}

// Copies of a CrossQ agent's networks (parameters and running statistics, which both paths
// keep in the modules), built here with another batch-renormalisation section.
struct Nets {
  std::shared_ptr<Network> actor, q1, q2;
  double alpha = 0.0;
};
Nets copy_nets(CrossQAgent& agent, const YAML::Node& section, int obs) {
  Nets n;
  n.actor = make_network({section, "exp.yaml", "network", obs, 2});
  n.q1 = make_network({section, "exp.yaml", "network", obs + 1, 1});
  n.q2 = make_network({section, "exp.yaml", "network", obs + 1, 1});
  const CrossQModules& m = agent.nets().modules();
  torch::NoGradGuard no_grad;
  for (auto [to, from] :
       {std::pair{n.actor, m.actor}, std::pair{n.q1, m.q1}, std::pair{n.q2, m.q2}}) {
    auto dst = to->named_parameters();
    for (const auto& kv : from->named_parameters()) dst[kv.key()].copy_(kv.value());
    auto dbuf = to->named_buffers();
    for (const auto& kv : from->named_buffers()) dbuf[kv.key()].copy_(kv.value());
  }
  n.alpha = agent.alpha();
  return n;
}

// 1/2 sum_k mean (Q_k(x, u) - y)^2 with y = c + gamma (1 - d) (max_k Q_k(x', u') + alpha log pi),
// Q_k of the online critics in one training-mode pass over [x; x'], [u; u'].
double critic_loss(const Nets& n, const BatchView& b, const ControlMap& map, Rng rng, double gamma,
                   bool with_terminals) {
  const int obs = b.obs_size;
  torch::NoGradGuard no_grad;
  const auto x = rows(b.x, b.n, obs), u = rows(b.u, b.n, 1), nx = rows(b.next_x, b.n, obs);
  n.actor->eval();
  const SquashedSample next = squashed_gaussian(n.actor->forward(nx), rng);
  std::vector<float> a(b.n), un(b.n);
  std::copy(next.a.data_ptr<float>(), next.a.data_ptr<float>() + b.n, a.begin());
  map.to_control(b.next_x, a.data(), b.n, un.data(), nullptr);
  n.q1->train();
  n.q2->train();
  const auto xu = torch::cat({torch::cat({x, nx}), torch::cat({u, rows(un.data(), b.n, 1)})}, 1);
  const auto q1 = n.q1->forward(xu), q2 = n.q2->forward(xu);
  const auto soft =
      torch::max(q1.narrow(0, b.n, b.n), q2.narrow(0, b.n, b.n)) + n.alpha * next.log_prob;
  const auto not_terminal = with_terminals ? rows(b.not_terminal, b.n, 1) : torch::ones({b.n, 1});
  const auto y = rows(b.cost, b.n, 1) + gamma * not_terminal * soft;
  const auto l =
      0.5 * ((q1.narrow(0, 0, b.n) - y).pow(2).mean() + (q2.narrow(0, 0, b.n) - y).pow(2).mean());
  return l.item<double>();
}

// On both paths: the fast one (the default) and autograd.
TEST(CrossQ, TheCriticTargetIsTheOnlineJointPassWithTerminalsAndRenormCorrections) {
  for (const std::string backend : {"fast", "autograd"}) {
    SCOPED_TRACE(backend);
    AgentContext ctx;
    ctx.file = "exp.yaml";
    ctx.spec = valve_spec(load_valve("valve1"));
    ctx.seed = 3;
    YAML::Node agent = YAML::Load(
        "{type: crossq, batch_size: 8, buffer_size: 200, learning_starts: 0, policy_delay: 1}");
    agent["network"] = brn(4);
    agent["backend"] = backend;
    const auto c = read_config<CrossQConfig>(agent, "exp.yaml", "agent");
    Probe q(c, ctx);
    ASSERT_EQ(q.backend(), backend);
    const int obs = ctx.spec.observation_size();
    Rng data(7);
    auto observation = [&] {
      return Observation{data.uniform(0.1, 0.9), data.uniform(0, 1), data.uniform(0, 1),
                         data.uniform(0, 0.8)};
    };
    for (int k = 0; k < 40; ++k) {
      const Observation x = observation(), nx = observation();
      q.observe({x, q.act(x, true)[0], std::abs(x[0] - x[2]), nx, k % 3 == 0, false});
    }
    for (int k = 0; k < 6; ++k) q.update();  // 6 joint passes: past the critics' warm-up of 4

    ReplayBuffer::Batch batch(8, obs);
    const BatchView b = batch.view();
    q.buffer().sample(data, b);
    int terminals = 0;
    for (int i = 0; i < b.n; ++i) terminals += b.not_terminal[i] == 0.0f;
    ASSERT_GT(terminals, 0);
    const Nets now = copy_nets(q, brn(4), obs);
    {
      std::map<std::string, torch::Tensor> buffers;
      for (const auto& kv : now.q1->named_buffers()) buffers[kv.key()] = kv.value();
      ASSERT_EQ(buffers["brn0.steps"].item<int64_t>(), 6);  // corrections active
    }
    const double expected = critic_loss(now, b, q.control_map(), q.rng(), c.gamma, true);
    // The same networks without the corrections (warm-up not over), and without terminals.
    const double no_renorm =
        critic_loss(copy_nets(q, brn(1000), obs), b, q.control_map(), q.rng(), c.gamma, true);
    const double no_terminals =
        critic_loss(copy_nets(q, brn(4), obs), b, q.control_map(), q.rng(), c.gamma, false);

    const StepLosses l = q.train_step(b);
    EXPECT_NEAR(l.critic, expected, 1e-5 * std::abs(expected));
    EXPECT_GT(std::abs(no_renorm - expected), 1e-3 * std::abs(expected));
    EXPECT_GT(std::abs(no_terminals - expected), 1e-3 * std::abs(expected));
  }
}

}  // namespace
}  // namespace valverl
