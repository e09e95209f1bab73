// TD3's fast path: the modules' parameters live in one flat buffer per network and the
// hand-written kernels (agents/fast/mlp_kernel.h) train them. The arithmetic and its order
// are fixed (the published runs depend on them), so runs reproduce bit for bit.
//
// Every call goes through lockstep::kernel (core/lockstep.h): alone it runs at once; with
// `valverl train --seeds --batched` the calls of all seeds run in one pass, seed by seed, so
// each seed's weights stay in cache through its forward, backward and Adam.
#include <fmt/format.h>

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
#include "agents/serialize.h"
#include "agents/td3_nets.h"
#include "core/lockstep.h"

namespace valverl {

namespace {

class FastTd3Nets : public Td3Nets {
 public:
  FastTd3Nets(Td3Modules m, const Td3NetsOptions& o, const std::vector<int>& actor_hidden,
              const std::vector<int>& critic_hidden)
      : m_(std::move(m)),
        obs_(o.obs_size),
        na_(o.action_size),
        actor_flat_(*m_.actor),
        critic_flat_(*m_.critic),
        actor_target_flat_(*m_.actor_target),
        critic_target_flat_(*m_.critic_target),
        actor_kernel_(o.obs_size, actor_hidden, o.action_size, true,
                      o.native_kernels ? Gemm::native : Gemm::blas),
        critic_kernel_(o.obs_size + o.action_size, critic_hidden, 1, false,
                       o.native_kernels ? Gemm::native : Gemm::blas),
        actor_adam_(actor_kernel_.num_params(), o.actor_lr),
        critic_adam_(2 * critic_kernel_.num_params(), o.critic_lr) {
    critic_half_ = critic_kernel_.num_params();
    if (actor_flat_.size() != actor_kernel_.num_params() || critic_flat_.size() != 2 * critic_half_)
      throw std::logic_error("FastTd3Nets: module layout differs from the kernel's");
    // The targets start as copies of the online networks.
    std::memcpy(actor_target_flat_.data(), actor_flat_.data(), sizeof(float) * actor_flat_.size());
    std::memcpy(critic_target_flat_.data(), critic_flat_.data(),
                sizeof(float) * critic_flat_.size());
    for (torch::nn::Module* mod : {static_cast<torch::nn::Module*>(m_.actor.get()),
                                   static_cast<torch::nn::Module*>(m_.critic.get()),
                                   static_cast<torch::nn::Module*>(m_.actor_target.get()),
                                   static_cast<torch::nn::Module*>(m_.critic_target.get())})
      for (auto& p : mod->parameters()) p.set_requires_grad(false);  // trained by the kernels
    const int n = o.batch_size;
    aw_ = actor_kernel_.make_work(n);
    cw1_ = critic_kernel_.make_work(n);
    cw2_ = critic_kernel_.make_work(n);
    act_w_ = actor_kernel_.make_work(1);
    u_pi_.resize(static_cast<std::size_t>(n) * na_);
    du_da_.resize(static_cast<std::size_t>(n) * na_);
    critic_grad_.resize(critic_flat_.size());
    actor_grad_.resize(actor_flat_.size());
    lockstep::mark_batched();
  }

  // ---- Td3Nets: each call one lockstep kernel (core/lockstep.h) -----------------------
  void actor(const float* x, int n, bool target, float* a) override {
    lockstep::kernel([&] { actor_now(x, n, target, a); });
  }
  void target_q_max(const float* x, const float* u, int n, float* q) override {
    lockstep::kernel([&] { target_q_max_now(x, u, n, q); });
  }
  std::pair<double, double> critic_step(const float* x, const float* u, const float* y,
                                        int n) override {
    std::pair<double, double> r;
    lockstep::kernel([&] { r = critic_step_now(x, u, y, n); });
    return r;
  }
  double actor_step(const float* x, int n, const ControlMap& map) override {
    double r = 0.0;
    lockstep::kernel([&] { r = actor_step_now(x, n, map); });
    return r;
  }
  void polyak(double tau) override {
    lockstep::kernel([&] { polyak_now(tau); });
  }

  void zero_actor_output() override {
    // The output layer's weight and bias are the actor's last parameters; the target too.
    const auto params = m_.actor->parameters();
    const int64_t last = params[params.size() - 1].numel() + params[params.size() - 2].numel();
    for (FlatParams* f : {&actor_flat_, &actor_target_flat_})
      std::fill(f->data() + f->size() - last, f->data() + f->size(), 0.0f);
    weights_changed();
  }

  void save(std::ostream& o) const override {
    put_floats(o, actor_flat_.data(), actor_flat_.size());
    put_floats(o, critic_flat_.data(), critic_flat_.size());
    put_floats(o, actor_target_flat_.data(), actor_target_flat_.size());
    put_floats(o, critic_target_flat_.data(), critic_target_flat_.size());
    put_adams(o, {&actor_adam_, &critic_adam_});
  }

  void load(std::istream& i, const std::string& path) override {
    get_floats(i, actor_flat_.data(), actor_flat_.size(), path, "actor");
    get_floats(i, critic_flat_.data(), critic_flat_.size(), path, "critic");
    get_floats(i, actor_target_flat_.data(), actor_target_flat_.size(), path, "target actor");
    get_floats(i, critic_target_flat_.data(), critic_target_flat_.size(), path, "target critic");
    get_adams(i, {&actor_adam_, &critic_adam_}, path);
    weights_changed();
  }

  void save_policy(const std::string& path) const override { torch::save(m_.actor, path); }
  void load_policy(const std::string& path) override {
    load_module(m_.actor, path, "policy");
    actor_flat_.rebind(*m_.actor);
    for (auto& p : m_.actor->parameters()) p.set_requires_grad(false);
    weights_changed();
  }
  Td3Modules& modules() override { return m_; }
  const char* path() const override { return "fast"; }

  // For tests that write known weights: the packed copies follow at the next forward.
  FlatParams& actor_target_params() {
    weights_changed();
    return actor_target_flat_;
  }
  FlatParams& critic_target_params() {
    weights_changed();
    return critic_target_flat_;
  }

 private:
  // ---- the arithmetic of each call (the public ones run it as a lockstep kernel) --------
  void actor_now(const float* x, int n, bool target, float* a) {
    MlpKernel::Work& w = n == 1 ? act_w_ : aw_;
    if (w.n != n) w = actor_kernel_.make_work(n);
    std::memcpy(w.act[0].data(), x, sizeof(float) * obs_ * n);
    const float* params = target ? actor_target_flat_.data() : actor_flat_.data();
    actor_kernel_.forward(params, w, actor_packed(target));
    std::memcpy(a, w.act.back().data(), sizeof(float) * n * na_);
  }

  void target_q_max_now(const float* x, const float* u, int n, float* q) {
    // Another n than the batch's (the Q-filter's one row): on native, buffers of n rows, not
    // the batch's 256 (a row's numbers do not depend on the other rows there). On blas,
    // sgemm may take another kernel for another shape: the batch's buffers, the batch's kernel.
    const bool own = n != cw1_.n && critic_kernel_.gemm() == Gemm::native;
    MlpKernel::Work& w1 = own ? cq1_ : cw1_;
    MlpKernel::Work& w2 = own ? cq2_ : cw2_;
    if (own && w1.n != n) {
      w1 = critic_kernel_.make_work(n);
      w2 = critic_kernel_.make_work(n);
    }
    fill_critic_input(x, u, n, obs_, w1.act[0].data(), na_);
    critic_forward(critic_target_flat_.data(), critic_packed(true), w1, w2);
    const float* q1 = w1.act.back().data();
    const float* q2 = w2.act.back().data();
    for (int i = 0; i < n; ++i) q[i] = std::max(q1[i], q2[i]);
  }

  std::pair<double, double> critic_step_now(const float* x, const float* u, const float* y, int n) {
    fill_critic_input(x, u, n, obs_, cw1_.act[0].data(), na_);
    critic_forward(critic_flat_.data(), critic_packed(false), cw1_, cw2_);
    return twin_critic_regression(critic_kernel_, critic_flat_.data(), critic_half_,
                                  critic_grad_.data(), critic_adam_, cw1_, cw2_, y, n,
                                  critic_packed_);
  }

  double actor_step_now(const float* x, int n, const ControlMap& map) {
    std::memcpy(aw_.act[0].data(), x, sizeof(float) * obs_ * n);
    actor_kernel_.forward(actor_flat_.data(), aw_, actor_packed(false));
    map.to_control(x, aw_.act.back().data(), n, u_pi_.data(), du_da_.data());
    fill_critic_input(x, u_pi_.data(), n, obs_, cw1_.act[0].data(), na_);
    critic_kernel_.forward(critic_flat_.data(), cw1_, critic_packed(false));
    const float* q = cw1_.act.back().data();
    double loss = 0.0;
    float* gq = cw1_.grad.back().data();
    for (int i = 0; i < n; ++i) {
      loss += q[i];
      gq[i] = 1.0f / n;
    }
    // d Q1 / d u only: the input gradient's last na_ columns (all of them on blas).
    cw1_.input_grad = true;
    cw1_.input_grad_from = obs_;
    critic_kernel_.backward(critic_flat_.data(), cw1_, nullptr);
    cw1_.input_grad = false;
    const float* dxu = cw1_.grad[0].data();
    float* ga = aw_.grad.back().data();
    // dQ1/da_k = dQ1/du_k du_k/da_k: each channel's map is its own (du/da is diagonal).
    const int row = obs_ + na_;
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < na_; ++k) ga[na_ * i + k] = dxu[row * i + obs_ + k] * du_da_[na_ * i + k];
    actor_kernel_.backward(actor_flat_.data(), aw_, actor_grad_.data());
    actor_adam_.step(actor_flat_.data(), actor_grad_.data());
    actor_packed_.stale = true;
    return loss / n;
  }

  void polyak_now(double tau_d) {
    const float tau = static_cast<float>(tau_d), keep = 1.0f - tau;
    // keep t + tau o element by element: the same bits on every vector width.
    auto mix = [&](FlatParams& target, FlatParams& online) {
      simd::kernels().polyak(target.size(), target.data(), online.data(), keep, tau);
    };
    mix(actor_target_flat_, actor_flat_);
    mix(critic_target_flat_, critic_flat_);
    // The targets' packed W^T take the same element-wise mix from the online ones' (packed
    // now if stale: the next act and critic step read them anyway): the bits a pack of the
    // mixed weights would give, without transposing them.
    auto mix_packed = [&](PackedWeights& target, const float* online) {
      if (target.stale || !online) {
        target.stale = true;
        return;
      }
      simd::kernels().polyak(static_cast<int64_t>(target.wt.size()), target.wt.data(), online, keep,
                             tau);
    };
    mix_packed(actor_target_packed_, actor_packed(false));
    mix_packed(critic_target_packed_, critic_packed(false));
  }

  void critic_forward(const float* params, const float* packed, MlpKernel::Work& w1,
                      MlpKernel::Work& w2) const {
    // Both critics read the same [x, u] rows.
    std::memcpy(w2.act[0].data(), w1.act[0].data(), sizeof(float) * w1.act[0].size());
    critic_kernel_.forward(params, w1, packed);
    critic_kernel_.forward(params + critic_half_, w2,
                           packed ? packed + critic_kernel_.packed_size() : nullptr);
  }
  const float* actor_packed(bool target) {
    return target ? actor_target_packed_.get(actor_kernel_, actor_target_flat_.data(), 1, 0)
                  : actor_packed_.get(actor_kernel_, actor_flat_.data(), 1, 0);
  }
  const float* critic_packed(bool target) {
    return target ? critic_target_packed_.get(critic_kernel_, critic_target_flat_.data(), 2,
                                              critic_half_)
                  : critic_packed_.get(critic_kernel_, critic_flat_.data(), 2, critic_half_);
  }
  void weights_changed() {
    for (PackedWeights* p :
         {&actor_packed_, &critic_packed_, &actor_target_packed_, &critic_target_packed_})
      p->stale = true;
  }

  Td3Modules m_;
  int obs_;
  int na_;  // action channels: the actor's outputs, the critics' last inputs
  FlatParams actor_flat_, critic_flat_, actor_target_flat_, critic_target_flat_;
  MlpKernel actor_kernel_, critic_kernel_;
  int64_t critic_half_ = 0;  // parameters of one critic; q2 starts there in the flat buffer
  FlatAdam actor_adam_, critic_adam_;
  // One set of activation buffers per shape, shared by the online and the target networks
  // (no call leaves anything in them that another reads): a step touches 0.8 MB of them
  // instead of 1.2 MB (2 x 64 networks, batch 256).
  MlpKernel::Work aw_, cw1_, cw2_, act_w_, cq1_, cq2_;
  PackedWeights actor_packed_, critic_packed_, actor_target_packed_, critic_target_packed_;
  std::vector<float> u_pi_, du_da_, critic_grad_, actor_grad_;
};

}  // namespace

bool fast_path_applies(const Td3Modules& m) {
  return m.actor->net->plain_relu_widths() && m.critic->q1->plain_relu_widths() &&
         m.critic->q2->plain_relu_widths() &&
         *m.critic->q1->plain_relu_widths() == *m.critic->q2->plain_relu_widths();
}

std::unique_ptr<Td3Nets> make_fast_td3_nets(Td3Modules m, const Td3NetsOptions& o) {
  if (!fast_path_applies(m)) return nullptr;
  const auto actor_hidden = *m.actor->net->plain_relu_widths();
  const auto critic_hidden = *m.critic->q1->plain_relu_widths();
  return std::make_unique<FastTd3Nets>(std::move(m), o, actor_hidden, critic_hidden);
}

FlatParams* fast_actor_target_params(Td3Nets& nets) {
  auto* f = dynamic_cast<FastTd3Nets*>(&nets);
  return f ? &f->actor_target_params() : nullptr;
}
FlatParams* fast_critic_target_params(Td3Nets& nets) {
  auto* f = dynamic_cast<FastTd3Nets*>(&nets);
  return f ? &f->critic_target_params() : nullptr;
}

}  // namespace valverl
