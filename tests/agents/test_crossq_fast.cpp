// CrossQ's fast path (agents/crossq_fast.cpp, agents/fast/batch_renorm_kernel.cpp) against its
// autograd path (agents/crossq_autograd.cpp) on the same modules, fed the same transitions and
// the same noise (the agent draws every eps from its own stream and hands it to the nets), in
// the batch-renormalisation warm-up and past it (the r/d corrections on); and the kernels'
// bits on every instruction set this CPU runs.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "agents/crossq.h"
#include "agents/crossq_nets.h"
#include "agents/fast/batch_renorm_kernel.h"
#include "core/random.h"

namespace valverl {
namespace {

// `channels` 2: a second input channel on [0, 1].
EnvSpec spec(int obs, int channels = 1) {
  EnvSpec s;
  s.name = "test";
  for (int k = 0; k < obs; ++k) s.observation_names.push_back("x" + std::to_string(k));
  s.control = {0.0, 0.8};
  if (channels == 2) s.set_actions({{"control", {0.0, 0.8}}, {"control.1", {0.0, 1.0}}});
  return s;
}

std::unique_ptr<CrossQAgent> make(CrossQConfig c, const std::string& backend, uint64_t seed,
                                  int channels = 1, TargetMix mix = nullptr) {
  c.backend = backend;
  AgentContext ctx;
  ctx.file = "test.yaml";
  ctx.spec = spec(4, channels);
  ctx.seed = seed;
  return std::make_unique<CrossQAgent>(c, ctx, nullptr, std::move(mix));
}

// The shipped shapes (experiments/crossq_valve1.yaml) on a small batch; `warmup` training
// passes of plain batch normalisation before the r/d corrections.
CrossQConfig shipped_shapes(int64_t warmup) {
  CrossQConfig c;
  c.network = parse_yaml(
      "{type: batch_renorm_mlp, hidden: [64, 64], warmup_steps: " + std::to_string(warmup) + "}",
      "test.yaml");
  c.batch_size = 64;
  c.buffer_size = 2000;
  c.learning_starts = 0;
  c.initial_alpha = 0.1;
  return c;
}

// Parameters, then buffers (running mean, variance and the pass counts), as one vector.
torch::Tensor flat(const torch::nn::Module& m, bool buffers) {
  std::vector<torch::Tensor> ps;
  for (const auto& p : buffers ? m.buffers() : m.parameters())
    ps.push_back(p.detach().flatten().to(torch::kFloat64));
  return torch::cat(ps);
}

double relative(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).norm().item<double>() / b.norm().item<double>();
}

double worst(CrossQAgent& f, CrossQAgent& a, bool buffers) {
  const CrossQModules& mf = f.nets().modules();
  const CrossQModules& ma = a.nets().modules();
  double w = 0.0;
  for (auto [x, y] :
       {std::pair{mf.actor, ma.actor}, std::pair{mf.q1, ma.q1}, std::pair{mf.q2, ma.q2}})
    w = std::max(w, relative(flat(*x, buffers), flat(*y, buffers)));
  return w;
}

struct Drift {
  double early = 0.0;      // worst relative loss difference over the first 10 updates
  double params10 = 0.0;   // worst relative parameter difference after 10 updates
  double stats10 = 0.0;    // ... running statistics
  double loss200 = 0.0;    // worst relative loss difference over 200 updates
  double params200 = 0.0;  // ... parameters after 200
  double stats200 = 0.0;   // ... running statistics after 200
  double alpha200 = 0.0;   // relative difference of alpha after 200
  double peer10 = 0.0;     // the rounding peer's parameters after 10
  double peer200 = 0.0;    // ... after 200
  int64_t passes = 0;      // the critics' first layer's training passes after 200
};

Drift run_both(const CrossQConfig& c, TargetMix mix = nullptr, int channels = 1) {
  auto fast = make(c, "fast", 7, channels, mix), autograd = make(c, "autograd", 7, channels, mix);
  // The rounding peer: the autograd path with q1's first-layer weights one ulp off, whose drift
  // after 200 updates is what float rounding alone grows to on this problem.
  auto nudged = make(c, "autograd", 7, channels, mix);
  {
    torch::NoGradGuard no_grad;
    auto w = nudged->nets().modules().q1->parameters()[2];
    float* p = w.data_ptr<float>();
    for (int64_t i = 0; i < w.numel(); ++i) p[i] = std::nextafter(p[i], 1.0f);
  }
  EXPECT_STREQ(fast->backend(), "fast");
  EXPECT_STREQ(autograd->backend(), "autograd");
  EXPECT_EQ(worst(*fast, *autograd, false), 0.0);  // the same initial weights
  Rng rng(5);
  for (int k = 0; k < 300; ++k) {
    Observation x(4), nx(4);
    for (auto& v : x) v = rng.uniform(0.0, 1.0);
    for (auto& v : nx) v = rng.uniform(0.0, 1.0);
    Action u = rng.uniform(0, 0.8);
    if (channels == 2) u = Action{u[0], rng.uniform(0, 1)};
    const Transition t{x, u, std::abs(x[2] - x[0]), nx, k % 37 == 0, k % 100 == 99};
    fast->observe(t);
    autograd->observe(t);
    nudged->observe(t);
  }
  Drift d;
  auto rel = [](double a, double b) { return std::abs(a - b) / std::max(0.1, std::abs(b)); };
  for (int k = 0; k < 200; ++k) {
    const UpdateStats a = fast->update(), b = autograd->update();
    nudged->update();
    const double w = std::max({rel(a.critic_loss, b.critic_loss), rel(a.actor_loss, b.actor_loss),
                               rel(a.q_mean, b.q_mean), rel(fast->alpha(), autograd->alpha())});
    if (k < 10) d.early = std::max(d.early, w);
    d.loss200 = std::max(d.loss200, w);
    if (k == 49 || k == 99)
      std::printf("after %d updates: parameters %.3g, the peer's %.3g\n", k + 1,
                  worst(*fast, *autograd, false), worst(*nudged, *autograd, false));
    if (k == 9) {
      d.peer10 = worst(*nudged, *autograd, false);
      d.params10 = worst(*fast, *autograd, false);
      d.stats10 = worst(*fast, *autograd, true);
    }
    if (k == 0 || k == 9 || k == 199)
      std::printf("update %d: critic loss fast %.9g autograd %.9g, actor %.9g / %.9g\n", k + 1,
                  a.critic_loss, b.critic_loss, a.actor_loss, b.actor_loss);
  }
  d.params200 = worst(*fast, *autograd, false);
  d.peer200 = worst(*nudged, *autograd, false);
  d.stats200 = worst(*fast, *autograd, true);
  d.alpha200 = std::abs(fast->alpha() - autograd->alpha()) / autograd->alpha();
  d.passes = fast->nets().modules().q1->named_buffers()["brn0.steps"].item<int64_t>();
  EXPECT_EQ(d.passes, autograd->nets().modules().q1->named_buffers()["brn0.steps"].item<int64_t>());
  std::printf(
      "fast vs autograd: losses within %.3g over 10 updates, %.3g over 200; parameters "
      "within %.3g after 10, %.3g after 200; running statistics %.3g / %.3g; alpha %.3g; the "
      "one-ulp autograd peer's parameters %.3g after 10, %.3g after 200\n",
      d.early, d.loss200, d.params10, d.params200, d.stats10, d.stats200, d.alpha200, d.peer10,
      d.peer200);
  return d;
}

// Every loss, alpha, parameter and running statistic to 1e-5 (relative) over the first 10
// updates, past a warm-up of 5 passes (the r/d corrections then act on every later pass: the
// critics take 200, the actor 67) and in it. After 200 updates the parameters are held to 0.1:
// the difference stays near 1e-7 for about 70 updates, then a choice that rounding decides
// (which twin is the larger on a row, a unit's ReLU at zero) steps it up and the training
// amplifies it (Adam's step is lr m / sqrt(v): a gradient near zero moves its parameter by about
// lr whatever its size), to 0.9-2.5 % after 200 (the printed figures); a lost term of the
// batch statistics' backward moves the first 10 updates by far more than 1e-5.
void expect_agreement_past_the_warmup(const Drift& d) {
  EXPECT_EQ(d.passes, 200);
  EXPECT_LT(d.early, 1e-5);
  EXPECT_LT(d.params10, 1e-5);
  EXPECT_LT(d.stats10, 1e-5);
  EXPECT_LT(d.loss200, 0.2);
  EXPECT_LT(d.params200, 0.1);
  EXPECT_LT(d.stats200, 1e-3);
  EXPECT_LT(d.alpha200, 1e-3);
}

TEST(CrossQFast, FastAndAutogradPathsAgreePastTheWarmup) {
  torch::set_num_threads(1);
  expect_agreement_past_the_warmup(run_both(shipped_shapes(5)));
}

// On two channels, past the warm-up, held as the one-channel run.
TEST(CrossQFast, FastAndAutogradPathsAgreeOnTwoChannels) {
  torch::set_num_threads(1);
  expect_agreement_past_the_warmup(run_both(shipped_shapes(5), nullptr, 2));
}

// In the warm-up throughout (the shipped 100000 passes): batch statistics alone.
TEST(CrossQFast, FastAndAutogradPathsAgreeInTheWarmup) {
  torch::set_num_threads(1);
  const Drift d = run_both(shipped_shapes(100000));
  EXPECT_LT(d.early, 1e-5);
  EXPECT_LT(d.params10, 1e-5);
  EXPECT_LT(d.stats10, 1e-5);
  EXPECT_LT(d.params200, 0.1);
  EXPECT_LT(d.stats200, 1e-3);
}

// With PAG's target mix (the critics in evaluation mode at the guide's action) and a fixed
// temperature. This problem is touchier: the autograd path with q1's first layer one ulp off
// is 5e-5 away after 10 updates (the printed peer), so the fast path is held to 3e-4 there.
TEST(CrossQFast, FastAndAutogradPathsAgreeWithTheGuideMixAndFixedAlpha) {
  torch::set_num_threads(1);
  CrossQConfig c = shipped_shapes(5);
  c.autotune = false;
  auto mix = [](const float* x, int n, float* lambda, float* ug) {
    for (int i = 0; i < n; ++i) {
      lambda[i] = 0.3f;
      ug[i] = 0.8f * x[4 * i];
    }
  };
  const Drift d = run_both(c, mix);
  EXPECT_LT(d.early, 3e-4);
  EXPECT_LT(d.params10, 3e-4);
  EXPECT_LT(d.params200, 0.1);
  EXPECT_EQ(d.alpha200, 0.0);
}

TEST(CrossQFast, ChosenForBatchRenormReluNetworksOnly) {
  CrossQConfig c = shipped_shapes(5);
  EXPECT_STREQ(make(c, "auto", 1)->backend(), "fast");
  EXPECT_STREQ(make(c, "autograd", 1)->backend(), "autograd");
  c.network = parse_yaml("{type: batch_renorm_mlp, hidden: [16], activation: tanh}", "test.yaml");
  EXPECT_STREQ(make(c, "auto", 1)->backend(), "autograd");
  try {
    make(c, "fast", 1);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("agent.backend"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("batch_renorm_mlp"), std::string::npos) << e.what();
  }
}

// A checkpoint round trip on the fast path continues with the same numbers (the running
// statistics and the pass counts included); an autograd checkpoint on it says so.
TEST(CrossQFast, CheckpointsRoundTripAndAnAutogradOneSaysSo) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "valverl_test_crossq_paths.ckpt").string();
  CrossQConfig c = shipped_shapes(5);
  auto a = make(c, "fast", 3), b = make(c, "fast", 3);
  Rng rng(2);
  for (int k = 0; k < 100; ++k) {
    Observation x(4), nx(4);
    for (auto& v : x) v = rng.uniform(0.0, 1.0);
    for (auto& v : nx) v = rng.uniform(0.0, 1.0);
    const Transition t{x, rng.uniform(0, 0.8), x[1], nx, false, false};
    a->observe(t);
    b->observe(t);
  }
  for (int k = 0; k < 12; ++k) a->update();
  a->save_checkpoint(path);
  b->load_checkpoint(path);
  EXPECT_EQ(worst(*a, *b, false), 0.0);
  EXPECT_EQ(worst(*a, *b, true), 0.0);
  const UpdateStats sa = a->update(), sb = b->update();
  EXPECT_EQ(sa.critic_loss, sb.critic_loss);
  make(c, "autograd", 3)->save_checkpoint(path);
  try {
    make(c, "fast", 3)->load_checkpoint(path);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("agent.backend: autograd"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

// The batch-renormalisation kernel's forward (training and evaluation mode, in and past the
// warm-up) and backward give the same bits on every instruction set (the products are
// simd.h's; the element-wise passes one compilation).
TEST(CrossQFast, TheKernelsGiveTheSameBitsOnEveryIsa) {
  using simd::Isa;
  std::vector<const simd::Kernels*> isas{&simd::kernels(Isa::plain),
                                         &simd::plain_baseline_kernels()};
  for (Isa isa : {Isa::avx2, Isa::avx512}) try {
      isas.push_back(&simd::kernels(isa));
    } catch (const std::runtime_error&) {
      std::printf("this CPU lacks %s: not compared\n", simd::isa_name(isa));
    }
  const BatchRenormOptions o{0.1, 1e-3, 2, 3.0, 5.0};
  auto run = [&](const simd::Kernels& k) {
    BatchRenormMlpKernel net(5, {64, 37}, 1, o, k);
    Rng rng(11);
    std::vector<float> p(net.num_params()), g(net.num_params()), out;
    for (auto& v : p) v = static_cast<float>(0.3 * rng.normal());
    std::vector<std::vector<float>> mean, var;
    std::vector<int64_t> steps(net.layers(), 0);
    BatchRenormState s;
    for (int l = 0; l < net.layers(); ++l) {
      mean.emplace_back(net.size(l), 0.0f);
      var.emplace_back(net.size(l), 1.0f);
    }
    for (int l = 0; l < net.layers(); ++l) {
      s.mean.push_back(mean[l].data());
      s.var.push_back(var[l].data());
      s.steps.push_back(&steps[l]);
    }
    auto w = net.make_work(77);
    for (int pass = 0; pass < 5; ++pass) {  // passes 4 and 5 past the warm-up of 2
      for (auto& v : w.act[0]) v = static_cast<float>(rng.normal() * 2.0 + 1.0);
      net.forward(p.data(), nullptr, w, s, pass != 2);
      for (auto& v : w.grad.back()) v = static_cast<float>(rng.normal());
      w.input_grad = true;
      net.backward(p.data(), w, g.data());
      for (const auto* v : {&w.act.back(), &g, &w.grad[0]})
        out.insert(out.end(), v->begin(), v->end());
      for (int l = 0; l < net.layers(); ++l)
        for (const auto* v : {&mean[l], &var[l]}) out.insert(out.end(), v->begin(), v->end());
    }
    return out;
  };
  const std::vector<float> reference = run(*isas[0]);
  for (const float v : reference) ASSERT_TRUE(std::isfinite(v));
  for (std::size_t i = 1; i < isas.size(); ++i) {
    const std::vector<float> other = run(*isas[i]);
    ASSERT_EQ(other.size(), reference.size());
    EXPECT_EQ(std::memcmp(other.data(), reference.data(), sizeof(float) * other.size()), 0)
        << "kernel table " << i << " differs from plain";
  }
}

}  // namespace
}  // namespace valverl
