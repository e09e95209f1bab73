// SAC's fast path: the modules' parameters live in one flat buffer per network (the twin
// critics in one, q1 then q2, as the autograd path's critic optimiser holds them) and the
// hand-written kernels of agents/fast/ train them: the MLP forward and backward, flat Adam and
// Polyak, and the squashed Gaussian (simd::Kernels::squash: its own exp and log1p, so the bits
// depend on neither the CPU nor the libm). The squash's backward is written out below
// (agents/sac_nets.h gives the formulas).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>

#include "agents/fast/adam_state.h"
#include "agents/fast/flat_params.h"
#include "agents/fast/mlp_kernel.h"
#include "agents/fast/packed_weights.h"
#include "agents/fast/simd.h"
#include "agents/fast/squashed_gaussian.h"
#include "agents/fast/winner_rows.h"
#include "agents/sac_nets.h"
#include "agents/serialize.h"

namespace valverl {

namespace {

// The twin critics as one module, so that FlatParams puts q1's and q2's parameters in one
// buffer, in that order.
struct TwinModule : torch::nn::Module {
  TwinModule(const std::shared_ptr<Network>& a, const std::shared_ptr<Network>& b) {
    register_module("q1", a);
    register_module("q2", b);
  }
};

class FastSacNets : public SacNets {
 public:
  FastSacNets(SacModules m, const SacNetsOptions& o, const std::vector<int>& actor_hidden,
              const std::vector<int>& critic_hidden)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        critic_(std::make_shared<TwinModule>(m_.q1, m_.q2)),
        critic_target_(std::make_shared<TwinModule>(m_.q1_target, m_.q2_target)),
        actor_flat_(*m_.actor),
        critic_flat_(*critic_),
        critic_target_flat_(*critic_target_),
        actor_kernel_(o.obs_size, actor_hidden, 2 * o.action_size, false,
                      o.native_kernels ? Gemm::native : Gemm::blas),
        critic_kernel_(o.obs_size + o.action_size, critic_hidden, 1, false,
                       o.native_kernels ? Gemm::native : Gemm::blas),
        actor_adam_(actor_kernel_.num_params(), o.actor_lr),
        critic_adam_(2 * critic_kernel_.num_params(), o.critic_lr),
        alpha_adam_(1, o.alpha_lr),
        log_alpha_(static_cast<float>(std::log(o.initial_alpha))) {
    critic_half_ = critic_kernel_.num_params();
    if (actor_flat_.size() != actor_kernel_.num_params() || critic_flat_.size() != 2 * critic_half_)
      throw std::logic_error("FastSacNets: module layout differs from the kernel's");
    std::memcpy(critic_target_flat_.data(), critic_flat_.data(),
                sizeof(float) * critic_flat_.size());  // the targets start as copies
    for (torch::nn::Module* mod : {static_cast<torch::nn::Module*>(m_.actor.get()),
                                   static_cast<torch::nn::Module*>(critic_.get()),
                                   static_cast<torch::nn::Module*>(critic_target_.get())})
      for (auto& p : mod->parameters()) p.set_requires_grad(false);  // trained by the kernels
    const int n = o.batch_size;
    aw_ = actor_kernel_.make_work(n);
    cw1_ = critic_kernel_.make_work(n);
    cw2_ = critic_kernel_.make_work(n);
    for (auto* v : {&a_, &u_, &du_da_, &du1_, &du2_}) v->resize(static_cast<std::size_t>(n) * na_);
    rows_ = critic_kernel_.make_work(n);
    rows_.input_grad = true;
    rows_.input_grad_from = obs_;
    rows_idx_.resize(n);
    actor_grad_.resize(actor_flat_.size());
    critic_grad_.resize(critic_flat_.size());
  }

  void sample(const float* x, int n, const float* eps, float* a, float* log_prob) override {
    squash(x, n, eps, a, log_prob);
  }

  void mean_action(const float* x, int n, float* a) override {
    const float* out = actor_forward(x, n);
    if (na_ > 1) {
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < na_; ++k) a[na_ * i + k] = out[2 * na_ * i + k];
      simd::kernels().tanh(n * na_, a, a);
      return;
    }
    for (int i = 0; i < n; ++i) a[i] = out[2 * i];
    simd::kernels().tanh(n, a, a);
  }

  void target_q_max(const float* x, const float* u, int n, float* q) override {
    MlpKernel::Work& w1 = n == cw1_.n ? cw1_ : cq1_;
    MlpKernel::Work& w2 = n == cw1_.n ? cw2_ : cq2_;
    if (w1.n != n) {
      w1 = critic_kernel_.make_work(n);
      w2 = critic_kernel_.make_work(n);
    }
    critic_forward(critic_target_flat_.data(), critic_packed(true), x, u, n, w1, w2);
    const float* q1 = w1.act.back().data();
    const float* q2 = w2.act.back().data();
    for (int i = 0; i < n; ++i) q[i] = std::max(q1[i], q2[i]);
  }

  std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                        int n) override {
    critic_forward(critic_flat_.data(), critic_packed(false), x, u, n, cw1_, cw2_);
    return twin_critic_regression(critic_kernel_, critic_flat_.data(), critic_half_,
                                  critic_grad_.data(), critic_adam_, cw1_, cw2_, y, n,
                                  critic_packed_);
  }

  double actor_step(const float* x, int n, const float* eps, const ControlMap& map, float alpha,
                    float* log_prob) override {
    // Forward: a = tanh(mu + sigma eps), u = map(x, a), Q_k(x, u).
    squash(x, n, eps, a_.data(), log_prob);
    map.to_control(x, a_.data(), n, u_.data(), du_da_.data());
    critic_forward(critic_flat_.data(), critic_packed(false), x, u_.data(), n, cw1_, cw2_);
    const double loss =
        max_twin_actor_loss(cw1_.act.back().data(), cw2_.act.back().data(), log_prob, alpha, n,
                            cw1_.grad.back().data(), cw2_.grad.back().data());
    // dL/du through both critics, the input gradient's last column only; no critic step.
    // Each critic on the rows where it is the larger twin only: the others have dL/dQ_k = 0.
    for (auto* v : {&du1_, &du2_}) v->resize(static_cast<std::size_t>(n) * na_);
    winners_input_grad(critic_flat_.data(), cw1_, n, du1_.data());
    winners_input_grad(critic_flat_.data() + critic_half_, cw2_, n, du2_.data());
    gaussian_.backward(n, na_, du1_.data(), du2_.data(), du_da_.data(), a_.data(), eps, alpha,
                       aw_.grad.back().data());
    actor_kernel_.backward(actor_flat_.data(), aw_, actor_grad_.data());
    actor_adam_.step(actor_flat_.data(), actor_grad_.data());
    actor_packed_.stale = true;
    return loss;
  }

  // In double, then rounded: the same float whichever libm's expf (a correctly rounded exp).
  float alpha() const override { return static_cast<float>(std::exp(double{log_alpha_})); }

  void temperature_step(const float* log_prob, int n, double target_entropy) override {
    const float grad = temperature_grad(alpha(), log_prob, n, target_entropy);
    alpha_adam_.step(&log_alpha_, &grad);
  }

  void polyak(double tau_d) override {
    const float tau = static_cast<float>(tau_d), keep = 1.0f - tau;
    simd::kernels().polyak(critic_target_flat_.size(), critic_target_flat_.data(),
                           critic_flat_.data(), keep, tau);
    // The targets' packed W^T take the same element-wise mix (agents/td3_fast.cpp).
    if (critic_target_packed_.stale || !critic_packed(false)) {
      critic_target_packed_.stale = true;
      return;
    }
    simd::kernels().polyak(static_cast<int64_t>(critic_target_packed_.wt.size()),
                           critic_target_packed_.wt.data(), critic_packed(false), keep, tau);
  }

  void save(std::ostream& o) const override {
    put_floats(o, actor_flat_.data(), actor_flat_.size());
    put_floats(o, critic_flat_.data(), critic_flat_.size());
    put_floats(o, critic_target_flat_.data(), critic_target_flat_.size());
    put_adams(o, {&actor_adam_, &critic_adam_, &alpha_adam_});
    put_floats(o, &log_alpha_, 1);
  }

  void load(std::istream& i, const std::string& path) override {
    refuse_autograd_archive(i, path, "SAC");
    get_floats(i, actor_flat_.data(), actor_flat_.size(), path, "actor");
    get_floats(i, critic_flat_.data(), critic_flat_.size(), path, "critic");
    get_floats(i, critic_target_flat_.data(), critic_target_flat_.size(), path, "target critic");
    get_adams(i, {&actor_adam_, &critic_adam_, &alpha_adam_}, path);
    get_floats(i, &log_alpha_, 1, path, "log alpha");
    weights_changed();
  }

  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override {
    load_module(m_.actor, path, "SAC policy");
    actor_flat_.rebind(*m_.actor);
    for (auto& p : m_.actor->parameters()) p.set_requires_grad(false);
    weights_changed();
  }
  const SacModules& modules() const override { return m_; }
  const char* path() const override { return "fast"; }

 private:
  // The actor's (mu, s) rows for x, in the work buffer of n rows.
  const float* actor_forward(const float* x, int n) {
    MlpKernel::Work& w = n == aw_.n ? aw_ : act_w_;
    if (w.n != n) w = actor_kernel_.make_work(n);
    std::memcpy(w.act[0].data(), x, sizeof(float) * obs_ * n);
    actor_kernel_.forward(actor_flat_.data(), w,
                          actor_packed_.get(actor_kernel_, actor_flat_.data(), 1, 0));
    return w.act.back().data();
  }
  // The actor's forward on n rows and the squashed Gaussian of its (mu, s), eps given.
  void squash(const float* x, int n, const float* eps, float* a, float* log_prob) {
    const float* out = actor_forward(x, n);
    gaussian_(out, n, na_, eps, a, log_prob);
  }
  // Both critics (q1 at params, q2 after it) on the rows [x, u].
  void critic_forward(const float* params, const float* packed, const float* x, const float* u,
                      int n, MlpKernel::Work& w1, MlpKernel::Work& w2) const {
    fill_critic_input(x, u, n, obs_, w1.act[0].data(), na_);
    std::memcpy(w2.act[0].data(), w1.act[0].data(), sizeof(float) * w1.act[0].size());
    critic_kernel_.forward(params, w1, packed);
    critic_kernel_.forward(params + critic_half_, w2,
                           packed ? packed + critic_kernel_.packed_size() : nullptr);
  }
  // d loss / d u (du, n) through the critic at `params` after its forward into w, d loss / d Q
  // in w.grad.back(): the backward (input gradient only, no parameter gradient) on the rows
  // where d loss / d Q != 0 (agents/fast/winner_rows.h; a row's input gradient depends on that
  // row only).
  void winners_input_grad(const float* params, const MlpKernel::Work& w, int n, float* du) {
    const float* g = w.grad.back().data();
    if (static_cast<int>(rows_idx_.size()) < n) {  // more rows than the batch's
      rows_ = critic_kernel_.make_work(n);
      rows_.input_grad = true;
      rows_.input_grad_from = obs_;
      rows_idx_.resize(n);
    }
    const int m = nonzero_rows(g, n, rows_idx_);
    if (m > 0) {
      const int hidden = static_cast<int>(w.act.size()) - 2;  // act[1 .. hidden]: ReLU outputs
      for (int l = 1; l <= hidden; ++l)
        gather_rows(w.act[l].data(), static_cast<int>(w.act[l].size()) / w.n, rows_idx_, m,
                    rows_.act[l].data());
      gather_rows(g, 1, rows_idx_, m, rows_.grad.back().data());
      rows_.n = m;
      critic_kernel_.backward(params, rows_, nullptr);
    }
    if (na_ > 1)
      scatter_columns(rows_.grad[0].data(), obs_ + na_, obs_, na_, rows_idx_, m, n, du);
    else
      scatter_column(rows_.grad[0].data(), obs_ + 1, obs_, rows_idx_, m, n, du);
  }
  const float* critic_packed(bool target) {
    return target ? critic_target_packed_.get(critic_kernel_, critic_target_flat_.data(), 2,
                                              critic_half_)
                  : critic_packed_.get(critic_kernel_, critic_flat_.data(), 2, critic_half_);
  }
  void weights_changed() {
    for (PackedWeights* p : {&actor_packed_, &critic_packed_, &critic_target_packed_})
      p->stale = true;
  }

  SacModules m_;
  int obs_;
  int na_;  // action channels: the actor's (mu, s) pairs, the critics' last inputs
  std::shared_ptr<TwinModule> critic_, critic_target_;
  FlatParams actor_flat_, critic_flat_, critic_target_flat_;
  MlpKernel actor_kernel_, critic_kernel_;
  int64_t critic_half_ = 0;  // parameters of one critic; q2 starts there in the flat buffer
  FlatAdam actor_adam_, critic_adam_, alpha_adam_;
  float log_alpha_;
  MlpKernel::Work aw_, act_w_, cw1_, cw2_, cq1_, cq2_;
  PackedWeights actor_packed_, critic_packed_, critic_target_packed_;
  // The squash's rows (its backward reads t = tanh s, sigma and a of the actor step's).
  SquashedGaussian gaussian_;
  std::vector<float> a_, u_, du_da_, actor_grad_, critic_grad_;
  // The actor step's rows of one critic (winners_input_grad) and their dL/du per critic.
  MlpKernel::Work rows_;
  std::vector<int> rows_idx_;
  std::vector<float> du1_, du2_;
};

}  // namespace

bool sac_fast_path_applies(const SacModules& m) {
  return m.actor->plain_relu_widths() && m.q1->plain_relu_widths() && m.q2->plain_relu_widths() &&
         *m.q1->plain_relu_widths() == *m.q2->plain_relu_widths();
}

std::unique_ptr<SacNets> make_fast_sac_nets(SacModules m, const SacNetsOptions& o) {
  if (!sac_fast_path_applies(m)) return nullptr;
  const auto actor_hidden = *m.actor->plain_relu_widths();
  const auto critic_hidden = *m.q1->plain_relu_widths();
  return std::make_unique<FastSacNets>(std::move(m), o, actor_hidden, critic_hidden);
}

}  // namespace valverl
