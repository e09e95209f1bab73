#include "agents/fast/mlp_kernel.h"

#if defined(__SSE2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "agents/fast/narrow_product.h"
#include "agents/fast/simd.h"

// Fortran BLAS, whichever libblas.so.3 the system selects (OpenBLAS after setup.sh). A build
// of the kernels alone (VALVERL_NO_BLAS: benchmarks/check_aarch64.sh) has the native ones only.
#ifndef VALVERL_NO_BLAS
extern "C" void sgemm_(const char* transa, const char* transb, const int* m, const int* n,
                       const int* k, const float* alpha, const float* a, const int* lda,
                       const float* b, const int* ldb, const float* beta, float* c, const int* ldc);
#endif

namespace valverl {

namespace {

// Native: an output layer this narrow runs as dot products, one per output (forward_native).
constexpr int kFewOutputs = 4;

// Row-major C (m x n) = op(A) op(B) + beta C, through column-major sgemm on the transposes.
// trans_a: A is stored (k x m) row-major instead of (m x k).
void gemm_rm(bool trans_a, bool trans_b, int m, int n, int k, const float* a, const float* b,
             float beta, float* c) {
  // Row-major C = A B  <=>  column-major C^T = B^T A^T.
  const char ta = trans_b ? 'T' : 'N', tb = trans_a ? 'T' : 'N';
  const int lda = trans_b ? k : n, ldb = trans_a ? m : k, ldc = n;
  const float one = 1.0f;
#ifdef VALVERL_NO_BLAS
  (void)ta, (void)tb, (void)lda, (void)ldb, (void)ldc, (void)one, (void)a, (void)b, (void)c;
  throw std::logic_error("MlpKernel: blas kernels in a build without BLAS (VALVERL_NO_BLAS)");
#else
  sgemm_(&ta, &tb, &n, &m, &k, &one, b, &lda, a, &ldb, &beta, c, &ldc);
#endif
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
    _mm_storeu_ps(dz + i,
                  _mm_and_ps(_mm_loadu_ps(dz + i), _mm_cmpgt_ps(_mm_loadu_ps(y + i), zero)));
  for (; i < total; ++i) dz[i] = y[i] > 0.0f ? dz[i] : 0.0f;
}
// Dot product and axpy for the single-output layers (Q and the actor's output), where an
// sgemm call costs 3-8 us of packing for 16k multiply-adds (OpenBLAS 0.3.21).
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
  for (; k + 4 <= n; k += 4)
    _mm_storeu_ps(y + k, _mm_add_ps(_mm_loadu_ps(y + k), _mm_mul_ps(a, _mm_loadu_ps(x + k))));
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

}  // namespace

MlpKernel::MlpKernel(int in, const std::vector<int>& hidden, int out, bool tanh_output, Gemm gemm)
    : tanh_output_(tanh_output), gemm_(gemm) {
#ifdef VALVERL_NO_BLAS
  if (gemm_ == Gemm::blas)
    throw std::invalid_argument("MlpKernel: this build has no BLAS (VALVERL_NO_BLAS): native only");
#endif
  sizes_.push_back(in);
  sizes_.insert(sizes_.end(), hidden.begin(), hidden.end());
  sizes_.push_back(out);
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    weight_offset_.push_back(num_params_);
    num_params_ += int64_t{sizes_[l]} * sizes_[l + 1];
    bias_offset_.push_back(num_params_);
    num_params_ += sizes_[l + 1];
    const bool last = l + 2 == sizes_.size();
    const bool transposed = gemm_ == Gemm::native && sizes_[l + 1] > (last ? kFewOutputs : 1);
    packed_offset_.push_back(transposed ? packed_size_ : -1);
    if (transposed) packed_size_ += int64_t{sizes_[l]} * sizes_[l + 1];
  }
}

MlpKernel::Work MlpKernel::make_work(int n) const {
  Work w;
  w.n = n;
  for (int s : sizes_) {
    w.act.emplace_back(static_cast<std::size_t>(n) * s, 0.0f);
    w.grad.emplace_back(static_cast<std::size_t>(n) * s, 0.0f);
  }
  std::size_t largest = 0;
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l)
    largest = std::max(largest, static_cast<std::size_t>(sizes_[l]) * sizes_[l + 1]);
  if (gemm_ == Gemm::native) {
    w.scratch.assign(largest, 0.0f);
    w.lanes.assign(static_cast<std::size_t>(n) * 16, 0.0f);
  }
  return w;
}

void MlpKernel::forward(const float* params, Work& w, const float* packed) const {
  if (gemm_ == Gemm::native) return forward_native(params, w, packed);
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
  if (gemm_ == Gemm::native) return backward_native(params, w, param_grad);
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
    if (l > 0 || w.input_grad) gemm_rm(false, false, n, in, out, dz, wt, 0.0f, w.grad[l].data());
  }
}

namespace {
// dst (cols x rows) = src (rows x cols)^T.
void transpose(const float* src, int rows, int cols, float* dst) {
  simd::kernels().transpose(rows, cols, src, dst);
}
}  // namespace

int64_t MlpKernel::packed_size() const { return packed_size_; }

void MlpKernel::pack(const float* params, float* packed) const {
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l)
    if (packed_offset_[l] >= 0)
      transpose(params + weight_offset_[l], sizes_[l + 1], sizes_[l], packed + packed_offset_[l]);
}

void MlpKernel::forward_native(const float* params, Work& w, const float* packed) const {
  const simd::Kernels& k = simd::kernels();
  const int n = w.n;
  const int layers = static_cast<int>(sizes_.size()) - 1;
  bool lanes_ready = false;
  for (int l = 0; l < layers; ++l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    const bool hidden = l + 1 < layers;
    const float* x = w.act[l].data();
    const float* wt = params + weight_offset_[l];
    const float* b = params + bias_offset_[l];
    float* y = w.act[l + 1].data();
    if (out == 1) {
      // One output (Q, the actor's a): a dot product per row, 16 lanes wide; begun by the
      // layer below if it was a product (its lanes in w.lanes).
      if (lanes_ready)
        k.lane_tree(n, w.lanes.data(), b[0], y);
      else
        k.dot_rows(n, in, x, wt, b[0], y);
      lanes_ready = false;
      if (hidden)
        for (int i = 0; i < n; ++i) y[i] = y[i] > 0.0f ? y[i] : 0.0f;
    } else if (!hidden && out <= kFewOutputs) {
      // A few outputs (SAC's mu and s): a 16-lane dot product each, into w.lanes, then to its
      // column (a product this narrow would leave the vectors of gemm's columns empty).
      float* col = w.lanes.data();
      for (int j = 0; j < out; ++j) {
        k.dot_rows(n, in, x, wt + static_cast<int64_t>(j) * in, b[j], col);
        for (int i = 0; i < n; ++i) y[i * out + j] = col[i];
      }
    } else {
      // y = x W^T + b, ReLU'd, in one pass: W^T (in x out) puts a row of outputs in a few
      // vector registers, and the activations never leave them before bias and ReLU. Before
      // a one-output layer, its dot products start there too (not one more pass over y).
      const float* w_t = packed ? packed + packed_offset_[l] : w.scratch.data();
      if (!packed) transpose(wt, out, in, w.scratch.data());
      // Above the first layer, x is a ReLU's output: about half of it zeros, skipped.
      const bool sparse = l > 0;
      if (hidden && sizes_[l + 2] == 1) {
        k.gemm_dot(n, out, in, x, in, 1, w_t, out, y, out, b, params + weight_offset_[l + 1],
                   w.lanes.data(), sparse);
        lanes_ready = true;
      } else {
        k.gemm(n, out, in, x, in, 1, w_t, out, y, out, b, hidden, sparse);
      }
    }
    // glibc's tanhf in vectors: std::tanh's bits, a scalar call per element no more.
    if (!hidden && tanh_output_) k.tanh(static_cast<int64_t>(n) * out, y, y);
  }
}

void MlpKernel::backward_native(const float* params, Work& w, float* param_grad) const {
  const simd::Kernels& k = simd::kernels();
  const int n = w.n;
  const int layers = static_cast<int>(sizes_.size()) - 1;
  for (int l = layers - 1; l >= 0; --l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    float* dz = w.grad[l + 1].data();  // becomes d loss / d pre-activation, in place
    const float* y = w.act[l + 1].data();
    const float* x = w.act[l].data();
    float* db = param_grad ? param_grad + bias_offset_[l] : nullptr;
    // Below the top layer, the ReLU's backward (its mask and this layer's bias gradient) was
    // done by the layer above's input-gradient product (gemm_relu_back, below), while dz
    // was in its registers.
    if (l + 1 == layers) {
      if (tanh_output_)
        for (int i = 0; i < n * out; ++i) dz[i] *= 1.0f - y[i] * y[i];
      if (db) {
        std::fill(db, db + out, 0.0f);
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < out; ++j) db[j] += dz[i * out + j];
      }
    }
    const float* wt = params + weight_offset_[l];
    if (param_grad) {
      float* dw = param_grad + weight_offset_[l];
      if (out == 1) {
        k.gemm(1, in, n, dz, 0, 1, x, in, dw, in, nullptr, false, false);  // dw = dz^T x
      } else if (in >= out) {
        // dW (out x in) = dz^T x straight into place: rows of x are the vectors. The same
        // products and sums over the batch, in the same order, as the transposed form below.
        // Below the top layer, a unit dead for the whole batch has a zero column of dz: its
        // row of dW is skipped (+0).
        k.gemm(out, in, n, dz, 1, out, x, in, dw, in, nullptr, false, l + 1 < layers);
      } else {
        // dW^T (in x out) = x^T dz: the batch is the inner dimension, rows of dz vectors (a
        // narrow input, e.g. the first layer's, would leave dW's rows too short for them).
        k.gemm(in, out, n, x, 1, in, dz, out, w.scratch.data(), out, nullptr, false, false);
        transpose(w.scratch.data(), in, out, dw);
      }
    }
    // dx (n x in) = dz (n x out) W (out x in); the input's gradient only if asked for, and
    // on the first layer only its columns from input_grad_from on. Below the top layer the
    // input is a ReLU's output: its backward (mask, layer l - 1's bias gradient) goes on dx
    // in the same pass.
    // Below the top layer, dz went through a ReLU's backward: zero wherever its unit was,
    // about two thirds of it, skipped.
    const bool sparse = l + 1 < layers;
    if (l > 0) {
      k.gemm_relu_back(n, in, out, dz, out, 1, wt, in, w.grad[l].data(), in, x,
                       param_grad ? param_grad + bias_offset_[l - 1] : nullptr, sparse);
    } else if (w.input_grad) {
      const int from = std::clamp(w.input_grad_from, 0, in);
      if (in - from > 0 && in - from < k.width && out > 1 &&
          out * 16 <= static_cast<int>(w.scratch.size()))
        gemm_narrow(k, n, in - from, out, dz, out, wt + from, in, w.grad[0].data() + from, in,
                    sparse, w.scratch.data(), w.lanes.data());  // lanes: n x 16, free here
      else
        k.gemm(n, in - from, out, dz, out, 1, wt + from, in, w.grad[0].data() + from, in, nullptr,
               false, sparse);
    }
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
  const float step_size =
      static_cast<float>(lr_ / (1.0 - std::pow(beta1_, static_cast<double>(t))));
  const float inv_bc2 =
      static_cast<float>(1.0 / std::sqrt(1.0 - std::pow(beta2_, static_cast<double>(t))));
  const float eps = static_cast<float>(eps_);
  const int64_t n = static_cast<int64_t>(m.size());
  float* mm = m.data();
  float* vv = v.data();
  // The first n - n % 4 elements as vectors (the widest the CPU has; every width gives the
  // bits of 4-wide SSE), the rest in scalar order.
  int64_t i = n - n % 4;
#if defined(__SSE2__)
  // Denormals flushed to zero, read as zero, in this loop only. The moments of a dead ReLU
  // unit's weights (g = 0) decay by b1 each step until they stick at the smallest denormals
  // (0.9 x 1 ulp rounds back to 1 ulp), and every operation on a denormal costs a microcode
  // assist, many times an ordinary operation's cost. The parameters do not change: an
  // update step_size m / (sqrt(v) inv_bc2 + eps) with |m| < 1.2e-38 is below half an ulp of
  // any |p| > 1e-29; the moments do (their denormals become 0).
  const unsigned csr = _mm_getcsr();
  _mm_setcsr(csr | 0x8040);  // FTZ | DAZ
#elif defined(__aarch64__)
  // FPCR.FZ: denormal inputs and results flushed to zero, x86's FTZ and DAZ in one bit.
  uint64_t fpcr;
  asm volatile("mrs %0, fpcr" : "=r"(fpcr));
  asm volatile("msr fpcr, %0" : : "r"(fpcr | (uint64_t{1} << 24)));
#endif
  simd::kernels().adam(i, p, g, mm, vv, b1, b2, step_size, inv_bc2, eps);
  for (; i < n; ++i) {
    mm[i] = b1 * mm[i] + (1.0f - b1) * g[i];
    vv[i] = b2 * vv[i] + (1.0f - b2) * g[i] * g[i];
    p[i] -= step_size * mm[i] / (std::sqrt(vv[i]) * inv_bc2 + eps);
  }
#if defined(__SSE2__)
  _mm_setcsr(csr);
#elif defined(__aarch64__)
  asm volatile("msr fpcr, %0" : : "r"(fpcr));
#endif
}

}  // namespace valverl
