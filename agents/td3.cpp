#include "agents/td3.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>

// Fortran BLAS, whichever libblas.so.3 the system selects (OpenBLAS after setup.sh).
extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n,
                       const int* k, const float* alpha, const float* a, const int* lda,
                       const float* b, const int* ldb, const float* beta, float* c,
                       const int* ldc);

namespace valverl {

namespace {

// Row-major C (m x n) = op(A) op(B) + beta C, through column-major sgemm on the transposes.
// trans_a: A is stored (k x m) row-major instead of (m x k).
void gemm_rm(bool trans_a, bool trans_b, int m, int n, int k, const float* a, const float* b,
             float beta, float* c) {
  // Row-major C = A B  <=>  column-major C^T = B^T A^T.
  const char ta = trans_b ? 'T' : 'N', tb = trans_a ? 'T' : 'N';
  const int lda = trans_b ? k : n, ldb = trans_a ? m : k, ldc = n;
  const float one = 1.0f;
  sgemm_(&ta, &tb, &n, &m, &k, &one, b, &lda, a, &ldb, &beta, c, &ldc);
}

// Element-wise passes over the activations, four floats at a time (SSE2 is baseline on
// x86-64; GCC leaves these loops scalar and branchy, a third of the step's time).
#if defined(__SSE2__)
void bias_relu(float* y, const float* b, int n, int out) {
  const __m128 zero = _mm_setzero_ps();
  for (int i = 0; i < n; ++i, y += out) {
    int j = 0;
    for (; j + 4 <= out; j += 4)
      _mm_storeu_ps(y + j, _mm_max_ps(_mm_add_ps(_mm_loadu_ps(y + j), _mm_loadu_ps(b + j)), zero));
    for (; j < out; ++j) y[j] = std::max(y[j] + b[j], 0.0f);
  }
}
void relu_mask(float* dz, const float* y, int total) {
  const __m128 zero = _mm_setzero_ps();
  int i = 0;
  for (; i + 4 <= total; i += 4)
    _mm_storeu_ps(dz + i, _mm_and_ps(_mm_loadu_ps(dz + i), _mm_cmpgt_ps(_mm_loadu_ps(y + i), zero)));
  for (; i < total; ++i) dz[i] = y[i] > 0.0f ? dz[i] : 0.0f;
}
// Dot product and axpy for the single-output layers (Q and the actor's output), where an
// sgemm call costs 3-8 us of packing for 16k multiply-adds (measured, OpenBLAS 0.3.21).
float dot(const float* a, const float* b, int n) {
  __m128 s0 = _mm_setzero_ps(), s1 = _mm_setzero_ps();
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    s0 = _mm_add_ps(s0, _mm_mul_ps(_mm_loadu_ps(a + k), _mm_loadu_ps(b + k)));
    s1 = _mm_add_ps(s1, _mm_mul_ps(_mm_loadu_ps(a + k + 4), _mm_loadu_ps(b + k + 4)));
  }
  float t[4];
  _mm_storeu_ps(t, _mm_add_ps(s0, s1));
  float r = (t[0] + t[1]) + (t[2] + t[3]);
  for (; k < n; ++k) r += a[k] * b[k];
  return r;
}
void axpy(float alpha, const float* x, float* y, int n) {
  const __m128 a = _mm_set1_ps(alpha);
  int k = 0;
  for (; k + 4 <= n; k += 4) _mm_storeu_ps(y + k, _mm_add_ps(_mm_loadu_ps(y + k), _mm_mul_ps(a, _mm_loadu_ps(x + k))));
  for (; k < n; ++k) y[k] += alpha * x[k];
}
#else
float dot(const float* a, const float* b, int n) {
  float r = 0.0f;
  for (int k = 0; k < n; ++k) r += a[k] * b[k];
  return r;
}
void axpy(float alpha, const float* x, float* y, int n) {
  for (int k = 0; k < n; ++k) y[k] += alpha * x[k];
}
void bias_relu(float* y, const float* b, int n, int out) {
  for (int i = 0; i < n; ++i, y += out)
    for (int j = 0; j < out; ++j) y[j] = std::max(y[j] + b[j], 0.0f);
}
void relu_mask(float* dz, const float* y, int total) {
  for (int i = 0; i < total; ++i) dz[i] = y[i] > 0.0f ? dz[i] : 0.0f;
}
#endif

constexpr uint64_t kCheckpointMagic = 0x31334454564c4156ULL;  // "VALVTD31"

template <class T>
void put(std::ostream& o, const T& v) {
  o.write(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
void get(std::istream& i, T& v) {
  i.read(reinterpret_cast<char*>(&v), sizeof(T));
}
void put_floats(std::ostream& o, const float* p, int64_t n) {
  put(o, n);
  o.write(reinterpret_cast<const char*>(p), static_cast<std::streamsize>(sizeof(float) * n));
}
void get_floats(std::istream& i, float* p, int64_t n, const char* what) {
  int64_t stored = -1;
  get(i, stored);
  if (stored != n)
    throw std::runtime_error(fmt::format("checkpoint: {} has {} values, this agent {} (different "
                                         "network sizes?)", what, stored, n));
  i.read(reinterpret_cast<char*>(p), static_cast<std::streamsize>(sizeof(float) * n));
}

}  // namespace

// ---- networks ----------------------------------------------------------------------------

MlpImpl::MlpImpl(int in, const std::vector<int>& hidden, int out, bool tanh_output_)
    : tanh_output(tanh_output_) {
  int width = in;
  std::vector<int> sizes = hidden;
  sizes.push_back(out);
  for (std::size_t l = 0; l < sizes.size(); ++l) {
    layers.push_back(register_module("fc" + std::to_string(l), torch::nn::Linear(width, sizes[l])));
    width = sizes[l];
  }
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  for (std::size_t l = 0; l < layers.size(); ++l) {
    x = layers[l]->forward(x);
    if (l + 1 < layers.size()) x = torch::relu(x);
  }
  return tanh_output ? torch::tanh(x) : x;
}

ActorImpl::ActorImpl(int obs_size, const std::vector<int>& hidden)
    : net(register_module("net", Mlp(obs_size, hidden, 1, true))) {}

TwinCriticImpl::TwinCriticImpl(int obs_size, const std::vector<int>& hidden)
    : q1(register_module("q1", Mlp(obs_size + 1, hidden, 1, false))),
      q2(register_module("q2", Mlp(obs_size + 1, hidden, 1, false))) {}

std::pair<torch::Tensor, torch::Tensor> TwinCriticImpl::forward(torch::Tensor x, torch::Tensor u) {
  const auto xu = torch::cat({x, u}, 1);
  return {q1->forward(xu), q2->forward(xu)};
}

FlatParams::FlatParams(torch::nn::Module& module) {
  int64_t total = 0;
  for (const auto& p : module.parameters()) total += p.numel();
  flat_ = torch::zeros({total}, torch::kFloat32);
  rebind(module);
}

void FlatParams::rebind(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  int64_t offset = 0;
  for (auto& p : module.parameters()) {
    const int64_t n = p.numel();
    auto view = flat_.narrow(0, offset, n).view(p.sizes());
    view.copy_(p);
    p.set_data(view);
    offset += n;
  }
}

MlpKernel::MlpKernel(int in, const std::vector<int>& hidden, int out, bool tanh_output)
    : tanh_output_(tanh_output) {
  sizes_.push_back(in);
  sizes_.insert(sizes_.end(), hidden.begin(), hidden.end());
  sizes_.push_back(out);
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    weight_offset_.push_back(num_params_);
    num_params_ += int64_t{sizes_[l]} * sizes_[l + 1];
    bias_offset_.push_back(num_params_);
    num_params_ += sizes_[l + 1];
  }
}

MlpKernel::Work MlpKernel::make_work(int n) const {
  Work w;
  w.n = n;
  for (int s : sizes_) {
    w.act.emplace_back(static_cast<std::size_t>(n) * s, 0.0f);
    w.grad.emplace_back(static_cast<std::size_t>(n) * s, 0.0f);
  }
  return w;
}

void MlpKernel::forward(const float* params, Work& w) const {
  const int n = w.n;
  const int layers = static_cast<int>(sizes_.size()) - 1;
  for (int l = 0; l < layers; ++l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    const float* b = params + bias_offset_[l];
    float* y = w.act[l + 1].data();
    // y (n x out) = x (n x in) W^T, W stored (out x in); then bias and activation in one
    // branch-free pass (ReLU as max: a branch mispredicts on half the units).
    const float* x = w.act[l].data();
    const float* wt = params + weight_offset_[l];
    if (out == 1) {
      for (int i = 0; i < n; ++i) y[i] = dot(x + i * in, wt, in);
    } else {
      gemm_rm(false, true, n, out, in, x, wt, 0.0f, y);
    }
    if (l + 1 < layers) {
      bias_relu(y, b, n, out);
    } else {
      for (int i = 0; i < n; ++i, y += out)
        for (int j = 0; j < out; ++j) y[j] = tanh_output_ ? std::tanh(y[j] + b[j]) : y[j] + b[j];
    }
  }
}

void MlpKernel::backward(const float* params, Work& w, float* param_grad) const {
  const int n = w.n;
  const int layers = static_cast<int>(sizes_.size()) - 1;
  for (int l = layers - 1; l >= 0; --l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    float* dz = w.grad[l + 1].data();  // becomes d loss / d pre-activation, in place
    const float* y = w.act[l + 1].data();
    const int total = n * out;
    if (l + 1 < layers) {
      relu_mask(dz, y, total);
    } else if (tanh_output_) {
      for (int i = 0; i < total; ++i) dz[i] *= 1.0f - y[i] * y[i];
    }
    const float* wt = params + weight_offset_[l];
    if (out == 1) {
      if (param_grad) {
        float* dw = param_grad + weight_offset_[l];
        std::fill(dw, dw + in, 0.0f);
        float db = 0.0f;
        for (int i = 0; i < n; ++i) {
          axpy(dz[i], w.act[l].data() + i * in, dw, in);
          db += dz[i];
        }
        param_grad[bias_offset_[l]] = db;
      }
      if (l > 0 || w.input_grad) {
        float* dx = w.grad[l].data();
        for (int i = 0; i < n; ++i)
          for (int k = 0; k < in; ++k) dx[i * in + k] = dz[i] * wt[k];
      }
      continue;
    }
    if (param_grad) {
      // dW (out x in) = dz^T (out x n) x (n x in); db = column sums of dz.
      gemm_rm(true, false, out, in, n, dz, w.act[l].data(), 0.0f, param_grad + weight_offset_[l]);
      float* db = param_grad + bias_offset_[l];
      std::fill(db, db + out, 0.0f);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < out; ++j) db[j] += dz[i * out + j];
    }
    // dx (n x in) = dz (n x out) W (out x in); the input's gradient only if asked for.
    if (l > 0 || w.input_grad)
      gemm_rm(false, false, n, in, out, dz, wt, 0.0f, w.grad[l].data());
  }
}

FlatAdam::FlatAdam(int64_t n, double lr, double beta1, double beta2, double eps)
    : m(n, 0.0f), v(n, 0.0f), lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps) {}

// torch::optim::Adam (1.13, no weight decay, no amsgrad):
//   m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//   p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
void FlatAdam::step(float* p, const float* g) {
  ++t;
  const float b1 = static_cast<float>(beta1_), b2 = static_cast<float>(beta2_);
  const float step_size = static_cast<float>(lr_ / (1.0 - std::pow(beta1_, static_cast<double>(t))));
  const float inv_bc2 = static_cast<float>(1.0 / std::sqrt(1.0 - std::pow(beta2_, static_cast<double>(t))));
  const float eps = static_cast<float>(eps_);
  const int64_t n = static_cast<int64_t>(m.size());
  float* mm = m.data();
  float* vv = v.data();
  int64_t i = 0;
#if defined(__SSE2__)
  // Four at a time (sqrtps): the scalar loop calls sqrtf, which GCC will not vectorise
  // without -fno-math-errno, and that flag would invalidate the precompiled header.
  const __m128 vb1 = _mm_set1_ps(b1), vb2 = _mm_set1_ps(b2), c1 = _mm_set1_ps(1.0f - b1),
               c2 = _mm_set1_ps(1.0f - b2), vs = _mm_set1_ps(step_size), vbc = _mm_set1_ps(inv_bc2),
               ve = _mm_set1_ps(eps);
  for (; i + 4 <= n; i += 4) {
    const __m128 gi = _mm_loadu_ps(g + i);
    const __m128 mi = _mm_add_ps(_mm_mul_ps(vb1, _mm_loadu_ps(mm + i)), _mm_mul_ps(c1, gi));
    const __m128 vi = _mm_add_ps(_mm_mul_ps(vb2, _mm_loadu_ps(vv + i)), _mm_mul_ps(c2, _mm_mul_ps(gi, gi)));
    _mm_storeu_ps(mm + i, mi);
    _mm_storeu_ps(vv + i, vi);
    const __m128 denom = _mm_add_ps(_mm_mul_ps(_mm_sqrt_ps(vi), vbc), ve);
    _mm_storeu_ps(p + i, _mm_sub_ps(_mm_loadu_ps(p + i), _mm_div_ps(_mm_mul_ps(vs, mi), denom)));
  }
#endif
  for (; i < n; ++i) {
    mm[i] = b1 * mm[i] + (1.0f - b1) * g[i];
    vv[i] = b2 * vv[i] + (1.0f - b2) * g[i] * g[i];
    p[i] -= step_size * mm[i] / (std::sqrt(vv[i]) * inv_bc2 + eps);
  }
}

// ---- TD3 ---------------------------------------------------------------------------------

Td3Agent::Td3Agent(const Td3Config& c, int obs_size, const ControlRange& range, uint64_t seed)
    : range_(range),
      obs_(obs_size),
      config_(c),
      rng_(Rng(seed).split(0x7d3)),
      actor_kernel_(obs_size, c.hidden, 1, true),
      critic_kernel_(obs_size + 1, c.hidden, 1, false),
      actor_adam_(actor_kernel_.num_params(), c.actor_lr),
      critic_adam_(2 * critic_kernel_.num_params(), c.critic_lr),
      buffer_(c.buffer_size, obs_size),
      batch_(c.batch_size, obs_size) {
  // LibTorch's default initialisation (Kaiming-uniform weights), from the run's seed.
  torch::manual_seed(seed);
  actor_ = Actor(obs_size, c.hidden);
  critic_ = TwinCritic(obs_size, c.hidden);
  actor_target_ = Actor(obs_size, c.hidden);
  critic_target_ = TwinCritic(obs_size, c.hidden);
  actor_flat_ = std::make_unique<FlatParams>(*actor_);
  critic_flat_ = std::make_unique<FlatParams>(*critic_);
  actor_target_flat_ = std::make_unique<FlatParams>(*actor_target_);
  critic_target_flat_ = std::make_unique<FlatParams>(*critic_target_);
  critic_half_ = critic_kernel_.num_params();
  if (actor_flat_->size() != actor_kernel_.num_params() || critic_flat_->size() != 2 * critic_half_)
    throw std::logic_error("Td3Agent: module layout differs from the kernel's");
  if (c.zero_init_output) {
    // The output layer's weight and bias are the last parameters of the actor.
    const int64_t last = int64_t{c.hidden.back()} + 1;
    std::fill(actor_flat_->data() + actor_flat_->size() - last, actor_flat_->data() + actor_flat_->size(), 0.0f);
  }
  std::memcpy(actor_target_flat_->data(), actor_flat_->data(), sizeof(float) * actor_flat_->size());
  std::memcpy(critic_target_flat_->data(), critic_flat_->data(), sizeof(float) * critic_flat_->size());
  for (torch::nn::Module* m : std::initializer_list<torch::nn::Module*>{actor_.get(), critic_.get(), actor_target_.get(), critic_target_.get()})
    for (auto& p : m->parameters()) p.set_requires_grad(false);  // trained by the kernels

  const int n = c.batch_size;
  aw_ = actor_kernel_.make_work(n);
  aw1_ = actor_kernel_.make_work(n);
  cw1_ = critic_kernel_.make_work(n);
  cw2_ = critic_kernel_.make_work(n);
  tw1_ = critic_kernel_.make_work(n);
  tw2_ = critic_kernel_.make_work(n);
  act_w_ = actor_kernel_.make_work(1);
  y_.resize(n);
  u_next_.resize(n);
  u_pi_.resize(n);
  du_da_.resize(n);
  critic_grad_.resize(critic_flat_->size());
  actor_grad_.resize(actor_flat_->size());
}

void Td3Agent::to_control(const float* x, const float* a, int n, float* u, float* du_da) const {
  const float lo = static_cast<float>(range_.min), half = static_cast<float>(0.5 * range_.width());
  for (int i = 0; i < n; ++i) {
    u[i] = lo + (a[i] + 1.0f) * half;
    if (du_da) du_da[i] = half;
  }
}

double Td3Agent::act(const Observation& x, bool explore) {
  float a;
  if (explore && env_steps_ < config_.learning_starts) {
    a = static_cast<float>(rng_.uniform(-1.0, 1.0));  // uniform over the searched range
  } else {
    float* in = act_w_.act[0].data();
    for (int k = 0; k < obs_; ++k) in[k] = static_cast<float>(x[k]);
    actor_kernel_.forward(actor_flat_->data(), act_w_);
    a = act_w_.act.back()[0];
    if (explore) a = std::clamp(a + static_cast<float>(config_.exploration_noise * rng_.normal()), -1.0f, 1.0f);
  }
  return to_control(x, a);
}

double Td3Agent::to_control(const Observation&, double a) const {
  return range_.min + (a + 1.0) * 0.5 * range_.width();
}

void Td3Agent::observe(const Transition& t) {
  buffer_.add(t);
  ++env_steps_;
}

void Td3Agent::critic_forward(const float* params, MlpKernel::Work& w1, MlpKernel::Work& w2) const {
  // Both critics read the same [x, u] rows.
  std::memcpy(w2.act[0].data(), w1.act[0].data(), sizeof(float) * w1.act[0].size());
  critic_kernel_.forward(params, w1);
  critic_kernel_.forward(params + critic_half_, w2);
}

namespace {
// Critic input rows [x, u]: obs entries, then the control.
void fill_critic_input(const float* x, const float* u, int n, int obs, float* xu) {
  for (int i = 0; i < n; ++i) {
    std::memcpy(xu + (obs + 1) * i, x + obs * i, sizeof(float) * obs);
    xu[(obs + 1) * i + obs] = u[i];
  }
}
}  // namespace

void Td3Agent::compute_targets(const BatchView& b, bool smoothing, float* y) {
  const int n = b.n;
  // Target policy at x': the target actor, smoothed with clipped noise (TD3's third trick),
  // mapped through the hook, so PI-RL's target is guide(x') + xi_target(x').
  std::memcpy(aw1_.act[0].data(), b.next_x, sizeof(float) * obs_ * n);
  actor_kernel_.forward(actor_target_flat_->data(), aw1_);
  float* a = aw1_.act.back().data();
  if (smoothing) {
    const double clip = config_.target_noise_clip;
    for (int i = 0; i < n; ++i) {
      const double eps = std::clamp(config_.target_noise * rng_.normal(), -clip, clip);
      a[i] = std::clamp(a[i] + static_cast<float>(eps), -1.0f, 1.0f);
    }
  }
  to_control(b.next_x, a, n, u_next_.data(), nullptr);
  fill_critic_input(b.next_x, u_next_.data(), n, obs_, tw1_.act[0].data());
  critic_forward(critic_target_flat_->data(), tw1_, tw2_);
  const float gamma = static_cast<float>(config_.gamma);
  const float* q1 = tw1_.act.back().data();
  const float* q2 = tw2_.act.back().data();
  for (int i = 0; i < n; ++i) y[i] = b.cost[i] + gamma * b.not_terminal[i] * std::max(q1[i], q2[i]);
}

double Td3Agent::train_step(const BatchView& b, std::vector<float>* targets) {
  const int n = b.n;
  if (n != config_.batch_size) throw std::invalid_argument("train_step: batch size differs from config");
  compute_targets(b, true, y_.data());
  if (targets) targets->assign(y_.begin(), y_.end());

  // Critic step: minimise sum_k mean (Q_k(x, u) - y)^2.
  fill_critic_input(b.x, b.u, n, obs_, cw1_.act[0].data());
  critic_forward(critic_flat_->data(), cw1_, cw2_);
  const float* q1 = cw1_.act.back().data();
  const float* q2 = cw2_.act.back().data();
  double loss = 0.0, q_sum = 0.0;
  float* g1 = cw1_.grad.back().data();
  float* g2 = cw2_.grad.back().data();
  for (int i = 0; i < n; ++i) {
    const float e1 = q1[i] - y_[i], e2 = q2[i] - y_[i];
    loss += double{e1} * e1 + double{e2} * e2;
    q_sum += q1[i];
    g1[i] = 2.0f * e1 / n;
    g2[i] = 2.0f * e2 / n;
  }
  loss /= n;
  last_q_mean_ = q_sum / n;
  critic_kernel_.backward(critic_flat_->data(), cw1_, critic_grad_.data());
  critic_kernel_.backward(critic_flat_->data() + critic_half_, cw2_, critic_grad_.data() + critic_half_);
  critic_adam_.step(critic_flat_->data(), critic_grad_.data());
  ++gradient_steps_;

  // Delayed actor and target updates (TD3's second trick).
  if (gradient_steps_ % config_.policy_delay == 0) {
    actor_step(b);
    polyak();
  }
  return loss;
}

void Td3Agent::actor_step(const BatchView& b) {
  const int n = b.n;
  std::memcpy(aw_.act[0].data(), b.x, sizeof(float) * obs_ * n);
  actor_kernel_.forward(actor_flat_->data(), aw_);
  const float* a = aw_.act.back().data();
  to_control(b.x, a, n, u_pi_.data(), du_da_.data());
  // Actor loss: mean Q1(x, u(x, a(x))), minimised (cost-to-go).
  fill_critic_input(b.x, u_pi_.data(), n, obs_, cw1_.act[0].data());
  critic_kernel_.forward(critic_flat_->data(), cw1_);
  const float* q = cw1_.act.back().data();
  double loss = 0.0;
  float* gq = cw1_.grad.back().data();
  for (int i = 0; i < n; ++i) {
    loss += q[i];
    gq[i] = 1.0f / n;
  }
  last_actor_loss_ = loss / n;
  cw1_.input_grad = true;
  critic_kernel_.backward(critic_flat_->data(), cw1_, nullptr);  // d Q1 / d [x, u] only
  cw1_.input_grad = false;
  const float* dxu = cw1_.grad[0].data();
  float* ga = aw_.grad.back().data();
  for (int i = 0; i < n; ++i) ga[i] = dxu[(obs_ + 1) * i + obs_] * du_da_[i];
  actor_kernel_.backward(actor_flat_->data(), aw_, actor_grad_.data());
  actor_adam_.step(actor_flat_->data(), actor_grad_.data());
}

void Td3Agent::polyak() {
  const float tau = static_cast<float>(config_.tau), keep = 1.0f - tau;
  auto mix = [&](FlatParams& target, FlatParams& online) {
    float* t = target.data();
    const float* o = online.data();
    const int64_t n = target.size();
    for (int64_t i = 0; i < n; ++i) t[i] = keep * t[i] + tau * o[i];
  };
  mix(*actor_target_flat_, *actor_flat_);
  mix(*critic_target_flat_, *critic_flat_);
}

UpdateStats Td3Agent::update() {
  UpdateStats s;
  if (env_steps_ < config_.learning_starts || buffer_.size() == 0) {
    s.critic_loss = s.actor_loss = s.q_mean = std::numeric_limits<double>::quiet_NaN();
    return s;
  }
  double loss_sum = 0.0, q_sum = 0.0, actor_sum = 0.0;
  int64_t actor_steps = 0;
  const BatchView b = batch_.view();
  for (int k = 0; k < config_.updates_per_step; ++k) {
    buffer_.sample(rng_, b);
    const double loss = train_step(b);
    if (!std::isfinite(loss) || loss > config_.max_loss)
      throw DivergenceError(fmt::format(
          "critic loss {} at gradient step {} (env step {}) exceeds max_loss {}: training diverged "
          "(lower the learning rates or check the costs)", loss, gradient_steps_, env_steps_, config_.max_loss));
    loss_sum += loss;
    q_sum += last_q_mean_;
    if (gradient_steps_ % config_.policy_delay == 0) {
      actor_sum += last_actor_loss_;
      ++actor_steps;
    }
    ++s.gradient_steps;
  }
  s.critic_loss = s.gradient_steps ? loss_sum / s.gradient_steps : std::numeric_limits<double>::quiet_NaN();
  s.q_mean = s.gradient_steps ? q_sum / s.gradient_steps : std::numeric_limits<double>::quiet_NaN();
  s.actor_loss = actor_steps ? actor_sum / actor_steps : std::numeric_limits<double>::quiet_NaN();
  return s;
}

void Td3Agent::save_checkpoint(const std::string& path) const {
  std::ofstream o(path, std::ios::binary | std::ios::trunc);
  if (!o) throw std::runtime_error("cannot write checkpoint " + path);
  put(o, kCheckpointMagic);
  put_floats(o, actor_flat_->data(), actor_flat_->size());
  put_floats(o, critic_flat_->data(), critic_flat_->size());
  put_floats(o, actor_target_flat_->data(), actor_target_flat_->size());
  put_floats(o, critic_target_flat_->data(), critic_target_flat_->size());
  for (const FlatAdam* adam : {&actor_adam_, &critic_adam_}) {
    put_floats(o, adam->m.data(), static_cast<int64_t>(adam->m.size()));
    put_floats(o, adam->v.data(), static_cast<int64_t>(adam->v.size()));
    put(o, adam->t);
  }
  put(o, rng_.state());
  put(o, env_steps_);
  put(o, gradient_steps_);
  put(o, last_actor_loss_);
  put(o, last_q_mean_);
  buffer_.save(o);
  if (!o) throw std::runtime_error("error writing checkpoint " + path);
}

void Td3Agent::load_checkpoint(const std::string& path) {
  std::ifstream i(path, std::ios::binary);
  if (!i) throw std::runtime_error("cannot read checkpoint " + path);
  uint64_t magic = 0;
  get(i, magic);
  if (magic != kCheckpointMagic) throw std::runtime_error(path + " is not a TD3/PI-RL checkpoint");
  get_floats(i, actor_flat_->data(), actor_flat_->size(), "actor");
  get_floats(i, critic_flat_->data(), critic_flat_->size(), "critic");
  get_floats(i, actor_target_flat_->data(), actor_target_flat_->size(), "target actor");
  get_floats(i, critic_target_flat_->data(), critic_target_flat_->size(), "target critic");
  for (FlatAdam* adam : {&actor_adam_, &critic_adam_}) {
    get_floats(i, adam->m.data(), static_cast<int64_t>(adam->m.size()), "Adam m");
    get_floats(i, adam->v.data(), static_cast<int64_t>(adam->v.size()), "Adam v");
    get(i, adam->t);
  }
  Rng::State st;
  get(i, st);
  rng_.set_state(st);
  get(i, env_steps_);
  get(i, gradient_steps_);
  get(i, last_actor_loss_);
  get(i, last_q_mean_);
  buffer_.load(i);
  if (!i) throw std::runtime_error("checkpoint " + path + " is truncated");
}

void Td3Agent::save_policy(const std::string& path) const {
  torch::save(actor_, path);
}

void Td3Agent::load_policy(const std::string& path) {
  torch::load(actor_, path);
  actor_flat_->rebind(*actor_);
  for (auto& p : actor_->parameters()) p.set_requires_grad(false);
}

std::string Td3Agent::describe() const {
  std::string h;
  for (int w : config_.hidden) h += (h.empty() ? "" : "x") + std::to_string(w);
  return fmt::format("td3(hidden={}, U=[{}, {}])", h, range_.min, range_.max);
}

// ---- PI-RL -------------------------------------------------------------------------------

PiRlAgent::PiRlAgent(const PiRlConfig& c, std::unique_ptr<Guide> guide, int obs_size,
                     const ControlRange& range, uint64_t seed)
    : Td3Agent(c.td3, obs_size, range, seed), pirl_config_(c), guide_(std::move(guide)), eta_(c.eta) {
  g_.resize(std::max(1, c.td3.batch_size));
}

void PiRlAgent::to_control(const float* x, const float* a, int n, float* u, float* du_da) const {
  if (static_cast<int>(g_.size()) < n) g_.resize(n);
  guide_->control_batch(x, n, obs_, g_.data());
  const float h = static_cast<float>(search_half_width());
  const float lo = static_cast<float>(range_.min), hi = static_cast<float>(range_.max);
  for (int i = 0; i < n; ++i) {
    u[i] = std::clamp(g_[i] + h * a[i], lo, hi);
    if (du_da) du_da[i] = h;
  }
}

double PiRlAgent::to_control(const Observation& x, double a) const {
  return range_.clamp(guide_->control(x) + search_half_width() * a);
}

std::string PiRlAgent::describe() const {
  return fmt::format("pirl(eta={}, guide={}, {})", eta_, guide_->describe(), Td3Agent::describe());
}

}  // namespace valverl
