// TD3 and PI-RL internals: the hand-written kernels against LibTorch's autograd, flat Adam
// against torch::optim::Adam, PI-RL's start and bound, the Bellman target on known weights,
// terminal vs truncated, checkpoint and policy round trips.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "agents/fast/flat_params.h"
#include "agents/fast/mlp_kernel.h"
#include "agents/guided.h"
#include "agents/guides/pi_guide.h"
#include "agents/networks/network.h"
#include "agents/td3.h"
#include "agents/td3_nets.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

std::vector<float> random_floats(Rng& rng, int n, double lo, double hi) {
  std::vector<float> v(n);
  for (auto& x : v) x = static_cast<float>(rng.uniform(lo, hi));
  return v;
}

// The kernel's output, weight gradients and input gradient equal autograd's on the module.
void check_kernel_against_autograd(bool tanh_output, Gemm gemm = Gemm::blas,
                                   std::vector<int> hidden = {6, 4}) {
  torch::manual_seed(3);
  const int in = 5, n = 7;
  YAML::Node section(YAML::NodeType::Map);
  section["hidden"] = hidden;
  auto net = make_network({section, "test", "network", in, 1});
  FlatParams flat(*net);
  MlpKernel kernel(in, hidden, 1, tanh_output, gemm);
  ASSERT_EQ(kernel.num_params(), flat.size());

  Rng rng(1);
  auto x = random_floats(rng, n * in, -1.0, 1.0);
  auto upstream = random_floats(rng, n, -1.0, 1.0);
  auto w = kernel.make_work(n);
  w.input_grad = true;
  std::copy(x.begin(), x.end(), w.act[0].begin());
  kernel.forward(flat.data(), w);
  std::copy(upstream.begin(), upstream.end(), w.grad.back().begin());
  std::vector<float> grad(flat.size());
  kernel.backward(flat.data(), w, grad.data());

  auto xt = torch::from_blob(x.data(), {n, in}).clone().requires_grad_(true);
  auto y = tanh_output ? torch::tanh(net->forward(xt)) : net->forward(xt);
  auto loss = (y.squeeze(1) * torch::from_blob(upstream.data(), {n})).sum();
  loss.backward();
  for (int i = 0; i < n; ++i) EXPECT_NEAR(w.act.back()[i], y[i][0].item<float>(), 1e-5);
  int64_t off = 0;
  for (const auto& p : net->parameters()) {
    auto g = p.grad().flatten();
    for (int64_t k = 0; k < g.numel(); ++k)
      EXPECT_NEAR(grad[off + k], g[k].item<float>(), 1e-5) << "param " << off + k;
    off += g.numel();
  }
  auto gx = xt.grad().flatten();
  for (int k = 0; k < n * in; ++k) EXPECT_NEAR(w.grad[0][k], gx[k].item<float>(), 1e-5);
}

TEST(MlpKernel, MatchesAutogradLinearOutput) { check_kernel_against_autograd(false); }
TEST(MlpKernel, MatchesAutogradTanhOutput) { check_kernel_against_autograd(true); }
// The native kernels, on widths that use their vector blocks and their tails (40 = 16 + 16
// + 8 columns on AVX-512) as well as the small ones.
TEST(MlpKernel, NativeMatchesAutograd) {
  for (bool tanh_output : {false, true})
    for (const auto& hidden :
         {std::vector<int>{6, 4}, std::vector<int>{40, 64}, std::vector<int>{64, 40}}) {
      SCOPED_TRACE(::testing::Message() << "tanh " << tanh_output << " width " << hidden[0]);
      check_kernel_against_autograd(tanh_output, Gemm::native, hidden);
    }
}

// What the native fast path saves: forward on weights packed once (MlpKernel::pack) and the
// input gradient of the last column only give the same bits as transposing on every call and
// computing every column.
TEST(MlpKernel, NativePackedWeightsAndOneInputColumnGiveTheSameBits) {
  torch::manual_seed(5);
  const int in = 5, n = 37;
  const std::vector<int> hidden = {64, 64};
  YAML::Node section(YAML::NodeType::Map);
  section["hidden"] = hidden;
  auto net = make_network({section, "test", "network", in, 1});
  FlatParams flat(*net);
  MlpKernel kernel(in, hidden, 1, false, Gemm::native);
  ASSERT_GT(kernel.packed_size(), 0);
  std::vector<float> packed(kernel.packed_size());
  kernel.pack(flat.data(), packed.data());
  Rng rng(2);
  const auto x = random_floats(rng, n * in, -1.0, 1.0);
  const auto upstream = random_floats(rng, n, -1.0, 1.0);
  std::vector<float> g_all(flat.size()), g_one(flat.size());
  auto all = kernel.make_work(n), one = kernel.make_work(n);
  for (auto* w : {&all, &one}) {
    std::copy(x.begin(), x.end(), w->act[0].begin());
    w->input_grad = true;
  }
  one.input_grad_from = in - 1;
  kernel.forward(flat.data(), all);
  kernel.forward(flat.data(), one, packed.data());
  EXPECT_EQ(all.act.back(), one.act.back());
  for (auto* w : {&all, &one}) std::copy(upstream.begin(), upstream.end(), w->grad.back().begin());
  kernel.backward(flat.data(), all, g_all.data());
  kernel.backward(flat.data(), one, g_one.data());
  EXPECT_EQ(g_all, g_one);
  for (int i = 0; i < n; ++i) EXPECT_EQ(all.grad[0][i * in + in - 1], one.grad[0][i * in + in - 1]);
  EXPECT_EQ(MlpKernel(in, hidden, 1, false, Gemm::blas).packed_size(), 0);
}

TEST(FlatAdam, MatchesTorchAdam) {
  torch::manual_seed(0);
  auto p = torch::randn({50});
  auto ref = p.clone().requires_grad_(true);
  torch::optim::Adam opt({ref}, torch::optim::AdamOptions(1e-2));
  std::vector<float> mine(p.data_ptr<float>(), p.data_ptr<float>() + 50);
  FlatAdam adam(50, 1e-2);
  for (int step = 0; step < 20; ++step) {
    auto g = torch::randn({50});
    opt.zero_grad();
    ref.mutable_grad() = g.clone();
    opt.step();
    adam.step(mine.data(), g.data_ptr<float>());
  }
  for (int k = 0; k < 50; ++k)
    EXPECT_NEAR(mine[k], ref[k].item<float>(), 1e-5);  // float rounding order
}

EnvSpec spec_of(const ValveParams& valve) { return valve_spec(valve); }

Td3Config small_config() {
  Td3Config c;
  c.hidden = {16, 16};
  c.batch_size = 8;
  c.buffer_size = 1000;
  c.learning_starts = 0;
  return c;
}

// PI-RL as the paper runs it: TD3 with the guided map (beta 0), the valve's published PI.
struct PiRl {
  std::shared_ptr<GuidedMap> map;
  std::unique_ptr<Td3Agent> agent;
  const Guide& guide() const { return map->guide(); }
  Td3Agent* operator->() { return agent.get(); }
};
PiRl make_pirl(const ValveParams& valve, const Td3Config& c, double eta = 0.5) {
  auto guide =
      std::make_shared<PiGuide>(PiGains{valve.paper.r0, valve.paper.r1}, valve.control_range());
  BetaSchedule fixed;
  fixed.initial = 0.0;
  PiRl p;
  p.map = std::make_shared<GuidedMap>(guide, eta, fixed, valve.control_range(), 4);
  p.agent = std::make_unique<Td3Agent>(c, spec_of(valve), 1, p.map);
  return p;
}

Observation random_obs(Rng& rng) {
  return {rng.uniform(0.1, 0.9), rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(0, 0.8)};
}

TEST(PiRl, ZeroPerturbationIsTheGuideExactly) {
  const ValveParams valve = load_valve("valve1");
  Td3Config c = small_config();
  c.zero_init_output = true;
  auto agent = make_pirl(valve, c);
  Rng rng(5);
  for (int k = 0; k < 200; ++k) {
    const Observation x = random_obs(rng);
    EXPECT_EQ(agent->act(x, false)[0], agent.guide().control(x));
  }
}

TEST(PiRl, PerturbationNeverLeavesItsBound) {
  for (const char* name : {"valve1", "valve3"}) {
    const ValveParams valve = load_valve(name);
    Td3Config c = small_config();
    c.zero_init_output = false;
    c.actor_lr = 0.5;  // drive the actor into saturation
    auto agent = make_pirl(valve, c);
    const double bound = 0.5 * valve.control_range().width() / 2;  // 0.2 (valve 1), 0.15 (valve 3)
    Rng rng(9);
    for (int k = 0; k < 300; ++k) {
      const Observation x = random_obs(rng);
      agent->observe({x, rng.uniform(0, 0.6), rng.uniform(0, 50), random_obs(rng), false, false});
      agent->update();
      const Observation q = random_obs(rng);
      for (bool explore : {false, true}) {
        const double u = agent->act(q, explore)[0];
        EXPECT_LE(std::abs(u - agent.guide().control(q)), bound + 1e-6) << name;
        EXPECT_TRUE(valve.control_range().contains(u));
      }
    }
  }
}

// Known weights: the target actor outputs a = 0.5 everywhere; both target critics compute
// Q(x, u) = k u (one ReLU unit passing u through).
void set_known_target_weights(Td3Agent& agent, float k1, float k2) {
  auto& at = *fast_actor_target_params(agent.nets());
  std::fill(at.data(), at.data() + at.size(), 0.0f);
  at.data()[at.size() - 1] = std::atanh(0.5f);  // output bias
  auto& ct = *fast_critic_target_params(agent.nets());
  std::fill(ct.data(), ct.data() + ct.size(), 0.0f);
  // Layout per critic (hidden {2}): W1 (2 x 5), b1 (2), W2 (1 x 2), b2 (1) = 15 values.
  for (int q = 0; q < 2; ++q) {
    float* p = ct.data() + 15 * q;
    p[4] = 1.0f;                   // W1[0][4]: unit 0 = relu(u)
    p[10 + 2] = q == 0 ? k1 : k2;  // W2[0][0]
  }
}

Td3Config known_config() {
  Td3Config c;
  c.hidden = {2};
  c.batch_size = 4;
  c.buffer_size = 16;
  c.learning_starts = 0;
  c.target_noise = 0.0;  // no smoothing: the target is exact
  c.gamma = 0.9;
  return c;
}

struct KnownBatch {
  ReplayBuffer::Batch b{4, 4};
  KnownBatch() {
    for (int i = 0; i < 4; ++i) {
      // Next states where the PI is not saturated: guide(x') = u_{t-1} = 0.2 ... 0.5.
      const Observation x{0.5, 0.5, 0.5, 0.7 - 0.05 * i}, x2{0.5, 0.5, 0.5, 0.2 + 0.1 * i};
      std::copy(x.begin(), x.end(), b.x.begin() + 4 * i);
      std::copy(x2.begin(), x2.end(), b.next_x.begin() + 4 * i);
      b.u[i] = 0.3f;
      b.cost[i] = 0.1f * (i + 1);
      b.not_terminal[i] = i == 3 ? 0.0f : 1.0f;  // the last one is a true terminal
    }
  }
};

TEST(PiRl, CriticTargetUsesTheCombinedPolicyAtTheNextState) {
  const ValveParams valve = load_valve("valve1");
  auto agent = make_pirl(valve, known_config());
  set_known_target_weights(*agent.agent, 1.0f, 1.0f);
  KnownBatch kb;
  const BatchView b = kb.b.view();
  std::vector<float> y(4), g(4);
  agent->compute_targets(b, false, y.data());
  agent.guide().control_batch(b.next_x, 4, 4, g.data());
  const double h = 0.5 * 0.8 / 2;  // eta |U| / 2
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(g[i], 0.2 + 0.1 * i, 1e-6);
    const double u_next = std::clamp(g[i] + h * 0.5, 0.0, 0.8);  // guide(x') + xi_target(x')
    EXPECT_NEAR(y[i], b.cost[i] + 0.9 * b.not_terminal[i] * u_next, 1e-6) << i;
  }
  // Not the perturbation alone, not the guide at x.
  std::vector<float> g_now(4);
  agent.guide().control_batch(b.x, 4, 4, g_now.data());
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(std::abs(y[i] - (b.cost[i] + 0.9 * h * 0.5)), 1e-3);
    EXPECT_GT(std::abs(y[i] - (b.cost[i] + 0.9 * (g_now[i] + h * 0.5))), 1e-3);
  }
}

// ---- PI-RL's safety mechanisms ------------------------------------------------------

// n rows at most the batch size (the fast path's buffers are sized for a batch).
std::vector<float> actor_outputs(Td3Agent& a, const std::vector<float>& x, int n) {
  std::vector<float> out(n);
  a.nets().actor(x.data(), n, false, out.data());
  return out;
}
std::vector<float> target_q(Td3Agent& a, const std::vector<float>& x, int n) {
  std::vector<float> u(n, 0.3f), q(n);
  a.nets().target_q_max(x.data(), u.data(), n, q.data());
  return q;
}

TEST(PiRl, CriticWarmupLeavesTheActorAloneWhileTheCriticsLearn) {
  const ValveParams valve = load_valve("valve1");
  for (int64_t warmup : {0, 40}) {
    Td3Config c = small_config();
    c.zero_init_output = false;  // an actor whose change is visible
    auto agent = make_pirl(valve, c);
    agent->set_critic_warmup(warmup);
    Rng rng(3);
    std::vector<float> probe;
    for (int k = 0; k < c.batch_size; ++k)
      for (double v : random_obs(rng)) probe.push_back(static_cast<float>(v));
    const auto actor0 = actor_outputs(*agent.agent, probe, c.batch_size);
    const auto q0 = target_q(*agent.agent, probe, c.batch_size);
    bool actor_changed = false;
    for (int step = 1; step <= 60; ++step) {
      const Observation x = random_obs(rng);
      agent->observe({x, rng.uniform(0, 0.6), rng.uniform(0, 50), random_obs(rng), false, false});
      agent->update();
      const bool same = actor_outputs(*agent.agent, probe, c.batch_size) == actor0;
      if (step <= warmup) {
        EXPECT_TRUE(same) << "gradient step " << step;
      }
      if (!same && !actor_changed) {
        actor_changed = true;
        // The first actor step: the first delayed policy update after the warm-up.
        EXPECT_EQ(step, warmup + c.policy_delay) << "warmup " << warmup;
      }
    }
    EXPECT_TRUE(actor_changed);
    EXPECT_NE(target_q(*agent.agent, probe, c.batch_size),
              q0);  // the critics (and targets) learned
  }
}

TEST(PiRl, CriticWarmupActsAsTheGuidePlusNoiseNotUniformly) {
  const ValveParams valve = load_valve("valve1");
  Td3Config c = small_config();
  c.learning_starts = 1000;
  c.zero_init_output = true;
  c.exploration_noise = 0.1;
  auto agent = make_pirl(valve, c);
  agent->set_critic_warmup(100);
  Rng rng(4);
  const double h = 0.5 * valve.control_range().width() / 2;
  double sum_sq = 0.0;
  for (int k = 0; k < 400; ++k) {
    const Observation x = random_obs(rng);
    const double d = (agent->act(x, true)[0] - agent.guide().control(x)) / h;
    sum_sq += d * d;
  }
  // a = 0 + N(0, 0.1) (a few clamped at U's edges): far below uniform's variance of 1/3.
  EXPECT_LT(sum_sq / 400, 0.02);
  EXPECT_GT(sum_sq / 400, 0.002);
}

TEST(PiRl, QFilterActsAsTheGuideWhereTheCriticsSayNo) {
  const ValveParams valve = load_valve("valve1");
  Td3Config c = small_config();
  c.zero_init_output = false;
  auto agent = make_pirl(valve, c);
  agent->set_action_filter(q_filter(*agent.agent, *agent.map));
  Rng rng(6);
  int gated = 0, perturbed = 0;
  for (int k = 0; k < 400; ++k) {
    const Observation x = random_obs(rng);
    std::vector<float> xf(x.begin(), x.end());
    float a;
    agent->nets().actor(xf.data(), 1, false, &a);
    const float u_pert = static_cast<float>(agent.map->to_control(x, a));
    const float u_guide = static_cast<float>(agent.guide().control(x));
    float q_pert, q_guide;
    agent->nets().target_q_max(xf.data(), &u_pert, 1, &q_pert);
    agent->nets().target_q_max(xf.data(), &u_guide, 1, &q_guide);
    const double u = agent->act(x, false)[0];
    if (q_pert < q_guide) {  // the perturbation lowers the expected cost-to-go: applied
      EXPECT_EQ(u, agent.map->to_control(x, a));
      ++perturbed;
    } else {
      EXPECT_EQ(u, agent.guide().control(x));
      ++gated;
    }
  }
  // Both sides of the gate were exercised (the random critics disagree across states).
  EXPECT_GT(gated, 10);
  EXPECT_GT(perturbed, 10);
}

TEST(PiRl, TrustRegionOpensOnGoodEvaluationsAndClosesOnBadOnes) {
  const ValveParams valve = load_valve("valve1");
  AgentContext ctx;
  ctx.config = YAML::Load(
      "{type: pirl, hidden: [16, 16], zero_init_output: false, "
      "trust_region: {step: 0.25, initial: 0.25, ratio: 1.2}}");
  ctx.guide = YAML::Load("{type: pi, gains: preset}");
  ctx.file = "trust.yaml";
  ctx.spec = spec_of(valve);
  ctx.seed = 2;
  auto agent = make_agent(ctx);
  const auto guide = make_guide({ctx.guide, ctx.file, "guide", ctx.spec});
  const Observation x{0.4, 0.5, 0.45, 0.3};
  const auto offset = [&] { return agent->act(x, false)[0] - guide->control(x); };
  const double quarter = offset();  // a quarter of S(U) open at the start
  EXPECT_NE(quarter, 0.0);
  agent->on_evaluation({0, 0, 1.2, 1.0});  // exactly ratio x the guide's: no evidence, holds
  EXPECT_NEAR(offset(), quarter, 1e-12);
  agent->on_evaluation({5, 500, 1.1, 1.0});  // below ratio 1.2: wider
  EXPECT_NEAR(offset(), 2 * quarter, 1e-12);
  agent->on_evaluation({10, 1000, 1.3, 1.0});  // above: narrower
  EXPECT_NEAR(offset(), quarter, 1e-12);
  agent->on_evaluation({15, 1500, 2.0, 1.0});  // closed: the guide
  EXPECT_EQ(offset(), 0.0);
  agent->on_evaluation({20, 2000, 0.5, 1.0});
  EXPECT_NEAR(offset(), quarter, 1e-12);
  // The open fraction survives a checkpoint.
  const fs::path p = fs::temp_directory_path() / "valverl_trust_region.bin";
  agent->save_checkpoint(p.string());
  auto again = make_agent(ctx);
  again->load_checkpoint(p.string());
  EXPECT_EQ(again->act(x, false)[0], agent->act(x, false)[0]);
  fs::remove(p);
  // So does a saved policy: a reloaded trust-region policy acts with its open fraction.
  const fs::path pol = fs::temp_directory_path() / "valverl_trust_region.pt";
  agent->save_policy(pol.string());
  auto loaded = make_agent(ctx);
  loaded->load_policy(pol.string());
  EXPECT_EQ(loaded->act(x, false)[0], agent->act(x, false)[0]);
  EXPECT_NE(loaded->act(x, false)[0], guide->control(x));
  fs::remove(pol);
  fs::remove(pol.string() + ".guided");
}

TEST(PiRl, TrustRegionAndBetaRampAreExclusive) {
  AgentContext ctx;
  ctx.config = YAML::Load("{type: pirl, beta: {initial: 1}, trust_region: {step: 0.2}}");
  ctx.guide = YAML::Load("{type: pi, gains: preset}");
  ctx.file = "both.yaml";
  ctx.spec = spec_of(load_valve("valve1"));
  EXPECT_THROW(make_agent(ctx), ConfigError);
}

TEST(Td3, TargetTakesThePessimisticTwinAndStopsAtTerminals) {
  const ValveParams valve = load_valve("valve1");
  Td3Agent agent(known_config(), spec_of(valve), 1);
  set_known_target_weights(agent, 1.0f, 2.0f);  // Q2 = 2 Q1 > Q1: the max is Q2
  KnownBatch kb;
  const BatchView b = kb.b.view();
  std::vector<float> y(4);
  agent.compute_targets(b, false, y.data());
  const double u_next = 0.0 + (0.5 + 1.0) * 0.8 / 2;  // a = 0.5 mapped onto U
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(y[i], b.cost[i] + 0.9 * 2.0 * u_next, 1e-6);
  EXPECT_NEAR(y[3], b.cost[3], 1e-7);  // terminated: no bootstrap
}

TEST(ReplayBuffer, TruncatedBootstrapsTerminatedDoesNot) {
  ReplayBuffer buf(4, 4);
  Transition t;
  t.x = t.next_x = Observation(4, 0.0);
  t.u = 0.1;
  t.truncated = true;
  buf.add(t);
  t.truncated = false;
  t.terminated = true;
  buf.add(t);
  ReplayBuffer::Batch batch(64, 4);
  Rng rng(0);
  buf.sample(rng, batch.view());
  int ones = 0, zeros = 0;
  for (float v : batch.not_terminal) (v == 1.0f ? ones : zeros) += 1;
  EXPECT_GT(ones, 0);
  EXPECT_GT(zeros, 0);
  EXPECT_TRUE(buf.at(0).truncated);
  EXPECT_TRUE(buf.at(1).terminated);
  EXPECT_FALSE(buf.at(1).truncated);
}

TEST(ReplayBuffer, RefusesAnObservationOfAnotherSize) {
  ReplayBuffer buf(4, 5);
  Transition t;
  t.x = t.next_x = Observation(4, 0.0);
  EXPECT_THROW(buf.add(t), std::invalid_argument);
}

TEST(ReplayBuffer, WrapsAroundAndRoundTrips) {
  ReplayBuffer buf(3, 4);
  for (int i = 0; i < 5; ++i) {
    Transition t;
    t.x = t.next_x = Observation(4, 0.0);
    t.u = 0.1 * i;
    t.cost = i;
    buf.add(t);
  }
  EXPECT_EQ(buf.size(), 3);
  EXPECT_EQ(buf.at(0).cost, 2);
  EXPECT_EQ(buf.at(2).cost, 4);
  std::stringstream ss;
  buf.save(ss);
  ReplayBuffer back(3, 4);
  back.load(ss);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(back.at(i).cost, buf.at(i).cost);
  ReplayBuffer wrong(4, 4);
  std::stringstream ss2;
  buf.save(ss2);
  EXPECT_THROW(wrong.load(ss2), std::runtime_error);
}

void feed(Agent& a, Rng& rng, int steps, std::vector<double>* out) {
  for (int k = 0; k < steps; ++k) {
    const Observation x = random_obs(rng);
    const double u = a.act(x, true)[0];
    a.observe({x, u, std::abs(x[valve_obs::kAngle] - x[valve_obs::kReference]), random_obs(rng),
               false, k % 10 == 9});
    const UpdateStats s = a.update();
    if (out) {
      out->push_back(u);
      out->push_back(s.critic_loss);
    }
  }
}

TEST(Td3, CheckpointRoundTripContinuesBitForBit) {
  const ValveParams valve = load_valve("valve2");
  const fs::path path = fs::temp_directory_path() / "valverl_td3_ckpt.bin";
  Td3Config c = small_config();
  c.learning_starts = 20;
  Td3Agent a(c, spec_of(valve), 4);
  Rng rng(11);
  feed(a, rng, 60, nullptr);
  a.save_checkpoint(path.string());
  Td3Agent b(c, spec_of(valve), 99);  // different init: everything must come from the file
  b.load_checkpoint(path.string());
  Rng rng_b = rng;
  std::vector<double> ya, yb;
  feed(a, rng, 40, &ya);
  feed(b, rng_b, 40, &yb);
  EXPECT_EQ(ya, yb);
  Td3Config other = c;
  other.hidden = {8};
  Td3Agent wrong(other, spec_of(valve), 1);
  EXPECT_THROW(wrong.load_checkpoint(path.string()), std::runtime_error);
  fs::remove(path);
}

TEST(Td3, PolicyRoundTrip) {
  const ValveParams valve = load_valve("valve1");
  const fs::path path = fs::temp_directory_path() / "valverl_td3_policy.pt";
  Td3Agent a(small_config(), spec_of(valve), 4);
  Rng rng(3);
  feed(a, rng, 50, nullptr);
  a.save_policy(path.string());
  Td3Agent b(small_config(), spec_of(valve), 8);
  b.load_policy(path.string());
  for (int k = 0; k < 20; ++k) {
    const Observation x = random_obs(rng);
    EXPECT_EQ(a.act(x, false)[0], b.act(x, false)[0]);
  }
  fs::remove(path);
}

// The fast kernels and LibTorch autograd on the same modules, fed the same transitions: the
// same losses and parameters, to float rounding. Rounding differs (summation order inside
// sgemm vs LibTorch's kernels) and Adam amplifies it: the critic losses agree
// to 1e-8 at update 1, 7e-6 at update 10 and 4.5e-4 at update 200. So the losses are held to
// 1e-5 for 10 updates and the parameters to 1e-3 after 200; a real difference in the
// arithmetic (a swapped critic, a missing term) is orders of magnitude larger. With
// `channels` 2 the valve gets a second input (a bypass on [0, 1]): the actor has two outputs
// and the critics take obs + 2 inputs on both paths.
void check_fast_against_autograd(const std::string& kernels, int channels = 1) {
  const ValveParams valve = load_valve("valve1");
  EnvSpec spec = spec_of(valve);
  if (channels == 2) spec.set_actions({spec.actions[0], {"bypass", {0.0, 1.0}}});
  Td3Config c;  // the paper's networks: mlp 2 x 64 ReLU
  c.kernels = kernels;
  c.batch_size = 64;
  c.buffer_size = 2000;
  c.learning_starts = 0;
  Td3Config ca = c;
  ca.backend = "autograd";
  Td3Agent fast(c, spec, 7), autograd(ca, spec, 7);
  ASSERT_STREQ(fast.backend(), "fast");
  ASSERT_STREQ(autograd.backend(), "autograd");
  Rng rng(5);
  for (int k = 0; k < 300; ++k) {
    const Observation x = random_obs(rng);
    Action u = rng.uniform(0, 0.8);
    if (channels == 2) u = Action{u[0], rng.uniform(0, 1)};
    const Transition t{x, u, std::abs(x[2] - x[0]), random_obs(rng), false, k % 100 == 99};
    fast.observe(t);
    autograd.observe(t);
  }
  double worst_loss = 0.0, worst_early = 0.0;
  for (int k = 0; k < 200; ++k) {
    const UpdateStats a = fast.update(), b = autograd.update();
    const double critic_rel = std::abs(a.critic_loss - b.critic_loss) / std::abs(b.critic_loss);
    if (k < 10) worst_early = std::max(worst_early, critic_rel);
    worst_loss = std::max(worst_loss, critic_rel);
    if (k == 0 || k == 9 || k == 49 || k == 99 || k == 199)
      std::printf("update %d: critic loss fast %.9g autograd %.9g\n", k + 1, a.critic_loss,
                  b.critic_loss);
    if (std::isfinite(b.actor_loss))
      worst_loss = std::max(worst_loss, std::abs(a.actor_loss - b.actor_loss) /
                                            std::max(0.1, std::abs(b.actor_loss)));
  }
  EXPECT_LT(worst_early, 1e-5);
  EXPECT_LT(worst_loss, 1e-2);
  auto flat = [](torch::nn::Module& m) {
    std::vector<torch::Tensor> ps;
    for (auto& p : m.parameters()) ps.push_back(p.detach().flatten());
    return torch::cat(ps);
  };
  auto& mf = fast.nets().modules();
  auto& ma = autograd.nets().modules();
  for (auto [f, a] :
       {std::pair{flat(*mf.actor), flat(*ma.actor)}, std::pair{flat(*mf.critic), flat(*ma.critic)},
        std::pair{flat(*mf.critic_target), flat(*ma.critic_target)}}) {
    const double rel = (f - a).norm().item<double>() / a.norm().item<double>();
    EXPECT_LT(rel, 1e-3);
  }
  std::printf(
      "fast (%s, %d channels) vs autograd after 200 updates: worst relative loss difference "
      "%.3g, in the first 10 %.3g\n",
      kernels.c_str(), channels, worst_loss, worst_early);
}

TEST(Td3, FastAndAutogradPathsAgreeAfter200Updates) { check_fast_against_autograd("blas"); }
TEST(Td3, NativeKernelsAndAutogradAgreeAfter200Updates) { check_fast_against_autograd("native"); }
TEST(Td3, FastAndAutogradPathsAgreeOnTwoChannels) { check_fast_against_autograd("blas", 2); }
TEST(Td3, NativeKernelsAndAutogradAgreeOnTwoChannels) { check_fast_against_autograd("native", 2); }

// A damaged file is named in a plain error, not a LibTorch trace or "-1 values".
TEST(Td3, DamagedPolicyAndCheckpointFilesGetAPlainMessage) {
  const ValveParams valve = load_valve("valve1");
  Td3Agent a(small_config(), spec_of(valve), 4);
  Rng rng(3);
  feed(a, rng, 30, nullptr);
  const fs::path policy = fs::temp_directory_path() / "valverl_damaged_policy.pt";
  const fs::path ckpt = fs::temp_directory_path() / "valverl_damaged_ckpt.bin";
  {
    std::ofstream o(policy, std::ios::binary);
    o << "this is not a policy";
  }
  a.save_checkpoint(ckpt.string());
  fs::resize_file(ckpt, fs::file_size(ckpt) / 3);  // truncated mid-write
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no ConfigError");
  };
  const std::string p = message([&] { a.load_policy(policy.string()); });
  EXPECT_NE(p.find(policy.string()), std::string::npos) << p;
  EXPECT_NE(p.find("damaged"), std::string::npos) << p;
  EXPECT_EQ(p.find("frame #"), std::string::npos) << p;  // no C++ stack trace
  const std::string c = message([&] { a.load_checkpoint(ckpt.string()); });
  EXPECT_NE(c.find(ckpt.string()), std::string::npos) << c;
  EXPECT_NE(c.find("truncated"), std::string::npos) << c;
  EXPECT_EQ(c.find("-1 values"), std::string::npos) << c;
  fs::remove(policy);
  fs::remove(ckpt);
}

TEST(Td3, ExplorationStaysInURandomBeforeLearningStarts) {
  const ValveParams valve = load_valve("valve3");  // U = [0, 0.6]
  Td3Config c = small_config();
  c.learning_starts = 100;
  Td3Agent a(c, spec_of(valve), 1);
  Rng rng(0);
  double lo = 1, hi = 0;
  for (int k = 0; k < 100; ++k) {
    const double u = a.act(random_obs(rng), true)[0];
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    EXPECT_TRUE(valve.control_range().contains(u));
  }
  EXPECT_LT(lo, 0.05);
  EXPECT_GT(hi, 0.55);
  EXPECT_TRUE(std::isnan(a.update().critic_loss));  // still warming up: no gradient step
}

}  // namespace
}  // namespace valverl
