// CrossQ's fast path: each module's parameters in one flat buffer (the twin critics in one,
// q1 then q2, as the autograd path's critic optimiser holds them), its running statistics in
// the module's own buffers, and the kernels of agents/fast/ to train them: the batch-
// renormalised MLP's forward and backward (batch_renorm_kernel.h), flat Adam, and SAC's
// squashed Gaussian (simd::Kernels::squash; its backward as in agents/sac_fast.cpp).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>

#include "agents/crossq_nets.h"
#include "agents/fast/adam_state.h"
#include "agents/fast/batch_renorm_kernel.h"
#include "agents/fast/flat_params.h"
#include "agents/fast/mlp_kernel.h"
#include "agents/fast/packed_weights.h"
#include "agents/fast/simd.h"
#include "agents/fast/squashed_gaussian.h"
#include "agents/fast/winner_rows.h"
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

// The network's running statistics, where the module keeps them (brnL.running_mean, ...).
BatchRenormState state_of(Network& net, int layers) {
  BatchRenormState s;
  for (int l = 0; l < layers; ++l) {
    const std::string p = "brn" + std::to_string(l) + ".";
    s.mean.push_back(net.named_buffers()[p + "running_mean"].data_ptr<float>());
    s.var.push_back(net.named_buffers()[p + "running_var"].data_ptr<float>());
    s.steps.push_back(net.named_buffers()[p + "steps"].data_ptr<int64_t>());
  }
  return s;
}

class FastCrossQNets : public CrossQNets {
 public:
  FastCrossQNets(CrossQModules m, const CrossQNetsOptions& o, const BatchRenormShape& actor,
                 const BatchRenormShape& critic)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        critic_(std::make_shared<TwinModule>(m_.q1, m_.q2)),
        actor_flat_(*m_.actor),
        critic_flat_(*critic_),
        actor_kernel_(o.obs_size, actor.hidden, 2 * o.action_size, actor.options),
        critic_kernel_(o.obs_size + o.action_size, critic.hidden, 1, critic.options),
        actor_adam_(actor_kernel_.num_params(), o.actor_lr, o.adam_beta1),
        critic_adam_(2 * critic_kernel_.num_params(), o.critic_lr, o.adam_beta1),
        alpha_adam_(1, o.alpha_lr, o.adam_beta1),
        log_alpha_(static_cast<float>(std::log(o.initial_alpha))) {
    critic_half_ = critic_kernel_.num_params();
    if (actor_flat_.size() != actor_kernel_.num_params() || critic_flat_.size() != 2 * critic_half_)
      throw std::logic_error("FastCrossQNets: module layout differs from the kernel's");
    for (torch::nn::Module* mod : {static_cast<torch::nn::Module*>(m_.actor.get()),
                                   static_cast<torch::nn::Module*>(critic_.get())})
      for (auto& p : mod->parameters()) p.set_requires_grad(false);  // trained by the kernels
    bind_states();
    const int n = o.batch_size;
    aw_ = actor_kernel_.make_work(n);
    for (auto* v : {&a_, &u_, &du_da_, &du1_, &du2_}) v->resize(static_cast<std::size_t>(n) * na_);
    rows_idx_.resize(n);
    actor_grad_.resize(actor_flat_.size());
    critic_grad_.resize(critic_flat_.size());
  }

  void sample(const float* x, int n, const float* eps, float* a, float* log_prob) override {
    squash(actor_forward(x, n, false), n, eps, a, log_prob);
  }

  void mean_action(const float* x, int n, float* a) override {
    const float* out = actor_forward(x, n, false);
    if (na_ > 1) {
      for (int i = 0; i < n; ++i)
        for (int k = 0; k < na_; ++k) a[na_ * i + k] = out[2 * na_ * i + k];
      simd::kernels().tanh(n * na_, a, a);
      return;
    }
    for (int i = 0; i < n; ++i) a[i] = out[2 * i];
    simd::kernels().tanh(n, a, a);
  }

  void q_max(const float* x, const float* u, int n, float* q) override {
    critic_forward(x, u, n, false);
    const float* q1 = ce1_.act.back().data();
    const float* q2 = ce2_.act.back().data();
    for (int i = 0; i < n; ++i) q[i] = std::max(q1[i], q2[i]);
  }

  void joint_forward(const float* x, const float* u, const float* next_x, const float* next_u,
                     int n, float* q_next) override {
    if (cj1_.n != 2 * n) {
      cj1_ = critic_kernel_.make_work(2 * n);
      cj2_ = critic_kernel_.make_work(2 * n);
    }
    float* rows = cj1_.act[0].data();
    fill_critic_input(x, u, n, obs_, rows, na_);
    fill_critic_input(next_x, next_u, n, obs_, rows + static_cast<int64_t>(n) * (obs_ + na_), na_);
    cj2_.act[0] = cj1_.act[0];
    const float* packed = critic_packed();
    critic_kernel_.forward(critic_flat_.data(), packed, cj1_, q1_state_, true);
    critic_kernel_.forward(critic_flat_.data() + critic_half_,
                           packed ? packed + critic_kernel_.packed_size() : nullptr, cj2_,
                           q2_state_, true);
    const float* q1 = cj1_.act.back().data() + n;
    const float* q2 = cj2_.act.back().data() + n;
    for (int i = 0; i < n; ++i) q_next[i] = std::max(q1[i], q2[i]);
  }

  std::pair<double, double> critic_step(const float* y, int n) override {
    // L = 1/2 sum_k mean_i (Q_k - y)^2 over the first half; the second half's rows get no
    // gradient of their own, only through the batch statistics they share.
    const float* q1 = cj1_.act.back().data();
    const float* q2 = cj2_.act.back().data();
    float* g1 = cj1_.grad.back().data();
    float* g2 = cj2_.grad.back().data();
    double loss = 0.0, q_sum = 0.0;
    for (int i = 0; i < n; ++i) {
      const float e1 = q1[i] - y[i], e2 = q2[i] - y[i];
      loss += double{e1} * e1 + double{e2} * e2;
      q_sum += q1[i];
      g1[i] = e1 / n;
      g2[i] = e2 / n;
    }
    std::fill(g1 + n, g1 + 2 * n, 0.0f);
    std::fill(g2 + n, g2 + 2 * n, 0.0f);
    critic_kernel_.backward(critic_flat_.data(), cj1_, critic_grad_.data());
    critic_kernel_.backward(critic_flat_.data() + critic_half_, cj2_,
                            critic_grad_.data() + critic_half_);
    critic_adam_.step(critic_flat_.data(), critic_grad_.data());
    critic_packed_.stale = true;
    return {0.5 * loss / n, q_sum / n};
  }

  double actor_step(const float* x, int n, const float* eps, const ControlMap& map, float alpha,
                    float* log_prob) override {
    // Forward: a = tanh(mu + sigma eps) (actor in training mode), u = map(x, a), Q_k(x, u).
    squash(actor_forward(x, n, true), n, eps, a_.data(), log_prob);
    map.to_control(x, a_.data(), n, u_.data(), du_da_.data());
    critic_forward(x, u_.data(), n, false);
    const double loss =
        max_twin_actor_loss(ce1_.act.back().data(), ce2_.act.back().data(), log_prob, alpha, n,
                            ce1_.grad.back().data(), ce2_.grad.back().data());
    // dL/du through both critics (evaluation mode), the input's last column only; each critic
    // on the rows where it is the larger twin only (the others have dL/dQ_k = 0).
    for (auto* v : {&du1_, &du2_}) v->resize(static_cast<std::size_t>(n) * na_);
    winners_input_grad(critic_flat_.data(), ce1_, n, du1_.data());
    winners_input_grad(critic_flat_.data() + critic_half_, ce2_, n, du2_.data());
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

  void save(std::ostream& o) const override {
    put_floats(o, actor_flat_.data(), actor_flat_.size());
    put_floats(o, critic_flat_.data(), critic_flat_.size());
    for (const Network* net : {m_.actor.get(), m_.q1.get(), m_.q2.get()})
      for (const auto& b : net->buffers()) {
        if (b.scalar_type() == torch::kInt64)  // the training passes' count
          put(o, *b.data_ptr<int64_t>());
        else
          put_floats(o, b.data_ptr<float>(), b.numel());
      }
    put_adams(o, {&actor_adam_, &critic_adam_, &alpha_adam_});
    put_floats(o, &log_alpha_, 1);
  }

  void load(std::istream& i, const std::string& path) override {
    refuse_autograd_archive(i, path, "CrossQ");
    get_floats(i, actor_flat_.data(), actor_flat_.size(), path, "actor");
    get_floats(i, critic_flat_.data(), critic_flat_.size(), path, "critic");
    for (Network* net : {m_.actor.get(), m_.q1.get(), m_.q2.get()})
      for (auto& b : net->buffers()) {
        if (b.scalar_type() == torch::kInt64)
          get(i, *b.data_ptr<int64_t>());
        else
          get_floats(i, b.data_ptr<float>(), b.numel(), path, "running statistics");
      }
    get_adams(i, {&actor_adam_, &critic_adam_, &alpha_adam_}, path);
    get_floats(i, &log_alpha_, 1, path, "log alpha");
    actor_packed_.stale = critic_packed_.stale = true;
  }

  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override {
    load_module(m_.actor, path, "CrossQ policy");
    actor_flat_.rebind(*m_.actor);
    for (auto& p : m_.actor->parameters()) p.set_requires_grad(false);
    bind_states();  // loading replaced the buffers' storage
    actor_packed_.stale = true;
  }
  const CrossQModules& modules() const override { return m_; }
  const char* path() const override { return "fast"; }

 private:
  void bind_states() {
    actor_state_ = state_of(*m_.actor, actor_kernel_.layers());
    q1_state_ = state_of(*m_.q1, critic_kernel_.layers());
    q2_state_ = state_of(*m_.q2, critic_kernel_.layers());
  }
  // The actor's (mu, s) rows for x (n rows), in training mode or not.
  const float* actor_forward(const float* x, int n, bool training) {
    BatchRenormMlpKernel::Work& w = n == aw_.n ? aw_ : act_w_;
    if (w.n != n) w = actor_kernel_.make_work(n);
    std::memcpy(w.act[0].data(), x, sizeof(float) * obs_ * n);
    actor_kernel_.forward(actor_flat_.data(),
                          actor_packed_.get(actor_kernel_, actor_flat_.data(), 1, 0), w,
                          actor_state_, training);
    return w.act.back().data();
  }
  // The squashed Gaussian of the actor's (mu, s) rows, eps given.
  void squash(const float* out, int n, const float* eps, float* a, float* log_prob) {
    gaussian_(out, n, na_, eps, a, log_prob);
  }
  // Both critics on the n rows [x, u], into ce1_ and ce2_.
  void critic_forward(const float* x, const float* u, int n, bool training) {
    if (ce1_.n != n) {
      ce1_ = critic_kernel_.make_work(n);
      ce2_ = critic_kernel_.make_work(n);
    }
    fill_critic_input(x, u, n, obs_, ce1_.act[0].data(), na_);
    ce2_.act[0] = ce1_.act[0];
    const float* packed = critic_packed();
    critic_kernel_.forward(critic_flat_.data(), packed, ce1_, q1_state_, training);
    critic_kernel_.forward(critic_flat_.data() + critic_half_,
                           packed ? packed + critic_kernel_.packed_size() : nullptr, ce2_,
                           q2_state_, training);
  }
  // d loss / d u (du, n) through the critic at `params` after its evaluation-mode forward
  // into w, d loss / d Q in w.grad.back(): the backward (input gradient only) on the rows where
  // d loss / d Q != 0 (agents/fast/winner_rows.h). In evaluation mode the normalisation is a
  // fixed affine map per feature, so a row's input gradient depends on that row only.
  void winners_input_grad(const float* params, const BatchRenormMlpKernel::Work& w, int n,
                          float* du) {
    const float* g = w.grad.back().data();
    if (rows_.n < n) {  // the first call, or more rows than before
      rows_ = critic_kernel_.make_work(n);
      rows_.input_grad = true;
      rows_.input_grad_from = obs_;
      rows_idx_.resize(n);
    }
    const int m = nonzero_rows(g, n, rows_idx_);
    if (m > 0) {
      for (int l = 1; l < critic_kernel_.layers(); ++l)  // the ReLU outputs: the masks
        gather_rows(w.act[l].data(), critic_kernel_.size(l), rows_idx_, m, rows_.act[l].data());
      rows_.sd = w.sd;  // the normalisation's sqrt(running_var + eps), per layer and feature
      gather_rows(g, 1, rows_idx_, m, rows_.grad.back().data());
      rows_.n = m;
      rows_.training = false;
      critic_kernel_.backward(params, rows_, nullptr);
      rows_.n = n;
    }
    if (na_ > 1)
      scatter_columns(rows_.grad[0].data(), obs_ + na_, obs_, na_, rows_idx_, m, n, du);
    else
      scatter_column(rows_.grad[0].data(), obs_ + 1, obs_, rows_idx_, m, n, du);
  }
  const float* critic_packed() {
    return critic_packed_.get(critic_kernel_, critic_flat_.data(), 2, critic_half_);
  }

  CrossQModules m_;
  int obs_;
  int na_;  // action channels: the actor's (mu, s) pairs, the critics' last inputs
  std::shared_ptr<TwinModule> critic_;
  FlatParams actor_flat_, critic_flat_;
  BatchRenormMlpKernel actor_kernel_, critic_kernel_;
  int64_t critic_half_ = 0;  // parameters of one critic; q2 starts there in the flat buffer
  BatchRenormState actor_state_, q1_state_, q2_state_;
  FlatAdam actor_adam_, critic_adam_, alpha_adam_;
  float log_alpha_;
  // aw_: the actor step's (its backward reads it); act_w_ other row counts; cj: the joint
  // pass (2n rows); ce: the critics in evaluation mode.
  BatchRenormMlpKernel::Work aw_, act_w_, cj1_, cj2_, ce1_, ce2_;
  PackedWeights actor_packed_, critic_packed_;
  SquashedGaussian gaussian_;
  std::vector<float> a_, u_, du_da_, actor_grad_, critic_grad_;
  // The actor step's rows of one critic (winners_input_grad) and their dL/du per critic.
  BatchRenormMlpKernel::Work rows_;
  std::vector<int> rows_idx_;
  std::vector<float> du1_, du2_;
};

std::optional<BatchRenormShape> shape(const Network& n) { return n.batch_renorm_relu(); }

}  // namespace

bool crossq_fast_path_applies(const CrossQModules& m) {
  const auto a = shape(*m.actor), q1 = shape(*m.q1), q2 = shape(*m.q2);
  if (!a || !q1 || !q2) return false;
  const BatchRenormOptions &o1 = q1->options, &o2 = q2->options;
  return q1->hidden == q2->hidden && o1.momentum == o2.momentum && o1.eps == o2.eps &&
         o1.warmup_steps == o2.warmup_steps && o1.r_max == o2.r_max && o1.d_max == o2.d_max;
}

std::unique_ptr<CrossQNets> make_fast_crossq_nets(CrossQModules m, const CrossQNetsOptions& o) {
  if (!crossq_fast_path_applies(m)) return nullptr;
  const BatchRenormShape actor = *shape(*m.actor), critic = *shape(*m.q1);
  return std::make_unique<FastCrossQNets>(std::move(m), o, actor, critic);
}

}  // namespace valverl
