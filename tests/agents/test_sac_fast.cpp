// SAC's fast path (agents/sac_fast.cpp) against its autograd path (agents/sac_autograd.cpp)
// on the same modules, fed the same transitions and the same noise.
//
// The noise is the same by construction: the agent draws every eps from its own stream
// (OffPolicyAgent::rng_, seeded from the run's seed) and hands it to the nets, so two agents
// of one seed draw the same batches and the same eps in the same order, whichever path runs
// their arithmetic. What differs is float rounding: the kernels' summation order against
// LibTorch's, std::tanh/exp/log1p against LibTorch's vectorised ones, and the squash's
// backward written out (d log pi/dz = 2 tanh z) against autograd's chain through softplus.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "agents/sac.h"
#include "agents/sac_nets.h"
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

std::unique_ptr<SacAgent> make(SacConfig c, const std::string& backend, uint64_t seed,
                               int channels = 1, TargetMix mix = nullptr) {
  c.backend = backend;
  AgentContext ctx;
  ctx.file = "test.yaml";
  ctx.spec = spec(4, channels);
  ctx.seed = seed;
  return std::make_unique<SacAgent>(c, ctx, nullptr, std::move(mix));
}

SacConfig paper_shapes() {
  SacConfig c;
  c.hidden = {64, 64};  // the 2 x 64 ReLU networks of every learner's benchmark
  c.batch_size = 64;
  c.buffer_size = 2000;
  c.learning_starts = 0;
  return c;
}

torch::Tensor flat(const torch::nn::Module& m) {
  std::vector<torch::Tensor> ps;
  for (const auto& p : m.parameters()) ps.push_back(p.detach().flatten());
  return torch::cat(ps);
}

double relative(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).norm().item<double>() / b.norm().item<double>();
}

struct Drift {
  double early = 0.0;      // worst relative loss difference over the first 10 updates
  double params10 = 0.0;   // worst relative parameter difference after 10 updates
  double loss200 = 0.0;    // worst relative loss difference over 200 updates
  double params200 = 0.0;  // ... parameters after 200
  double alpha200 = 0.0;   // relative difference of alpha after 200
  double peer10 = 0.0;     // the rounding peer's parameters after 10
  double peer200 = 0.0;    // ... after 200
};

double worst_params(SacAgent& f, SacAgent& a) {
  const SacModules& mf = f.nets().modules();
  const SacModules& ma = a.nets().modules();
  double worst = 0.0;
  for (auto [x, y] :
       {std::pair{mf.actor, ma.actor}, std::pair{mf.q1, ma.q1}, std::pair{mf.q2, ma.q2},
        std::pair{mf.q1_target, ma.q1_target}, std::pair{mf.q2_target, ma.q2_target}})
    worst = std::max(worst, relative(flat(*x), flat(*y)));
  return worst;
}

Drift run_both(const SacConfig& c, TargetMix mix = nullptr, int channels = 1) {
  auto fast = make(c, "fast", 7, channels, mix), autograd = make(c, "autograd", 7, channels, mix);
  // The rounding peer: the autograd path with q1's first-layer weights one ulp off, whose drift
  // is what float rounding alone grows to on this problem.
  auto nudged = make(c, "autograd", 7, channels, mix);
  {
    torch::NoGradGuard no_grad;
    auto w = nudged->nets().modules().q1->parameters()[0];
    float* p = w.data_ptr<float>();
    for (int64_t i = 0; i < w.numel(); ++i) p[i] = std::nextafter(p[i], 1.0f);
  }
  EXPECT_STREQ(fast->backend(), "fast");
  EXPECT_STREQ(autograd->backend(), "autograd");
  EXPECT_EQ(worst_params(*fast, *autograd), 0.0);  // the same initial weights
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
    const double worst =
        std::max({rel(a.critic_loss, b.critic_loss), rel(a.actor_loss, b.actor_loss),
                  rel(a.q_mean, b.q_mean), rel(fast->alpha(), autograd->alpha())});
    if (k < 10) d.early = std::max(d.early, worst);
    d.loss200 = std::max(d.loss200, worst);
    if (k == 9) {
      d.params10 = worst_params(*fast, *autograd);
      d.peer10 = worst_params(*nudged, *autograd);
    }
    if (k == 0 || k == 9 || k == 199)
      std::printf("update %d: critic loss fast %.9g autograd %.9g, actor %.9g / %.9g\n", k + 1,
                  a.critic_loss, b.critic_loss, a.actor_loss, b.actor_loss);
  }
  d.params200 = worst_params(*fast, *autograd);
  d.peer200 = worst_params(*nudged, *autograd);
  d.alpha200 = std::abs(fast->alpha() - autograd->alpha()) / autograd->alpha();
  std::printf(
      "fast vs autograd: losses within %.3g over 10 updates, %.3g over 200; parameters "
      "within %.3g after 10, %.3g after 200; alpha %.3g; the one-ulp autograd peer's parameters "
      "%.3g after 10, %.3g after 200\n",
      d.early, d.loss200, d.params10, d.params200, d.alpha200, d.peer10, d.peer200);
  return d;
}

// Every loss, alpha and parameter to 1e-5 (relative) over the first 10 updates. Float rounding
// grows through Adam (whose step is lr m / sqrt(v): a gradient near zero has its sign and
// size decided by rounding) so after 200 updates the parameters are held to 1e-3; a real
// difference in the arithmetic (a lost entropy term, a swapped twin, the squash's derivative
// off) moves them by far more.
TEST(SacFast, FastAndAutogradPathsAgree) {
  torch::set_num_threads(1);
  const Drift d = run_both(paper_shapes());
  EXPECT_LT(d.early, 1e-5);
  EXPECT_LT(d.params10, 1e-5);
  EXPECT_LT(d.loss200, 1e-2);
  EXPECT_LT(d.params200, 1e-3);
  EXPECT_LT(d.alpha200, 1e-4);
}

// On two channels (the actor's (mu, s) pairs, the critics' obs + 2 inputs, log pi summed
// over the channels). The losses differ by about twice the one-channel run's (1.0-1.2e-5 over
// 10 updates on the transitions of Rng seeds 1-6: two channels' log pi roundings add up), so
// they are held to 2e-5. The parameters are 1.6e-7 apart after 10 updates on seeds 1, 2, 3
// and 6; on this seed's a choice rounding decides at update 4 (a near-zero gradient whose sign
// Adam's first steps turn into a step of about lr) puts them 3e-5 apart, as the same kind of
// event does on one channel for seed 4 (7e-6): held to 1e-4 after 10 and 1e-2 after 200
// (1.6e-3 here). A wrong layout of the (mu, s) pairs or of the critic's input would show at
// the first update, which agrees to 8e-7 (losses) and 3e-8 (parameters).
TEST(SacFast, FastAndAutogradPathsAgreeOnTwoChannels) {
  torch::set_num_threads(1);
  const Drift d = run_both(paper_shapes(), nullptr, 2);
  EXPECT_LT(d.early, 2e-5);
  EXPECT_LT(d.params10, 1e-4);
  EXPECT_LT(d.loss200, 1e-2);
  EXPECT_LT(d.params200, 1e-2);
  EXPECT_LT(d.alpha200, 1e-4);
}

// The same with PAG's target mix and a fixed temperature.
TEST(SacFast, FastAndAutogradPathsAgreeWithTheGuideMixAndFixedAlpha) {
  torch::set_num_threads(1);
  SacConfig c = paper_shapes();
  c.autotune = false;
  c.initial_alpha = 0.2;
  auto mix = [](const float* x, int n, float* lambda, float* ug) {
    for (int i = 0; i < n; ++i) {
      lambda[i] = 0.3f;
      ug[i] = 0.8f * x[4 * i];
    }
  };
  const Drift d = run_both(c, mix);
  EXPECT_LT(d.early, 1e-5);
  EXPECT_LT(d.params10, 1e-5);
  EXPECT_LT(d.params200, 1e-3);
  EXPECT_EQ(d.alpha200, 0.0);
}

TEST(SacFast, ChosenForPlainReluMlpsOnly) {
  SacConfig c = paper_shapes();
  EXPECT_STREQ(make(c, "auto", 1)->backend(), "fast");
  c.hidden.clear();
  c.network = parse_yaml("{type: mlp, hidden: [16, 16], activation: tanh}", "test.yaml");
  EXPECT_STREQ(make(c, "auto", 1)->backend(), "autograd");
  try {
    make(c, "fast", 1);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("agent.backend"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("plain ReLU MLP"), std::string::npos) << e.what();
  }
}

// A checkpoint of the autograd path (every SAC run before the fast path) loaded on the fast
// one: an error that names the file and the key that reads it, not a count mismatch.
TEST(SacFast, AnAutogradCheckpointOnTheFastPathSaysSo) {
  const std::string path =
      (std::filesystem::temp_directory_path() / "valverl_test_sac_paths.ckpt").string();
  SacConfig c = paper_shapes();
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

}  // namespace
}  // namespace valverl
