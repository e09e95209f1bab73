#include "agents/fast/batch_renorm_kernel.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "agents/fast/narrow_product.h"

namespace valverl {

namespace {
// A last layer this narrow runs as dot products, one per output (as MlpKernel's).
constexpr int kFewOutputs = 4;
}  // namespace

BatchRenormMlpKernel::BatchRenormMlpKernel(int in, const std::vector<int>& hidden, int out,
                                           const BatchRenormOptions& o, const simd::Kernels& k)
    : k_(k), o_(o) {
  sizes_.push_back(in);
  sizes_.insert(sizes_.end(), hidden.begin(), hidden.end());
  sizes_.push_back(out);
  for (int l = 0; l < layers(); ++l) {
    const int64_t i = sizes_[l], j = sizes_[l + 1];
    scale_off_.push_back(num_params_);
    shift_off_.push_back(num_params_ + i);
    weight_off_.push_back(num_params_ + 2 * i);
    bias_off_.push_back(num_params_ + 2 * i + i * j);
    num_params_ += 2 * i + i * j + j;
    const bool packed = j > (l + 1 == layers() ? kFewOutputs : 1);
    packed_off_.push_back(packed ? packed_size_ : -1);
    if (packed) packed_size_ += i * j;
  }
}

BatchRenormMlpKernel::Work BatchRenormMlpKernel::make_work(int n) const {
  Work w;
  w.n = n;
  std::size_t largest = 0;
  for (int l = 0; l <= layers(); ++l) {
    const std::size_t f = static_cast<std::size_t>(sizes_[l]);
    w.act.emplace_back(n * f, 0.0f);
    w.grad.emplace_back(n * f, 0.0f);
    if (l == layers()) break;
    w.norm.emplace_back(n * f, 0.0f);
    w.gnorm.emplace_back(n * f, 0.0f);
    for (auto* v : {&w.mu, &w.sd, &w.batch_mu, &w.batch_var, &w.r, &w.d}) v->emplace_back(f, 0.0f);
    largest = std::max(largest, f * sizes_[l + 1]);
  }
  w.renorm.assign(layers(), false);
  const std::size_t widest = *std::max_element(sizes_.begin(), sizes_.end());
  for (auto* v : {&w.a, &w.c, &w.c2}) v->assign(widest, 0.0f);
  for (auto* v : {&w.sum, &w.sum_sq, &w.coef}) v->assign(widest, 0.0);
  w.scratch.assign(largest, 0.0f);
  w.narrow_t.assign(widest * 16, 0.0f);
  w.narrow_c.assign(static_cast<std::size_t>(n) * 16, 0.0f);
  w.lanes.assign(static_cast<std::size_t>(n) * 16, 0.0f);
  return w;
}

void BatchRenormMlpKernel::pack(const float* params, float* packed) const {
  for (int l = 0; l < layers(); ++l)
    if (packed_off_[l] >= 0)
      k_.transpose(sizes_[l + 1], sizes_[l], params + weight_off_[l], packed + packed_off_[l]);
}

// norm[l] = BRN_l(act[l]), with the operations of the autograd layer in its order:
// scale (h - mu') / sqrt(var' + eps) + bias, the corrections and the running statistics in
// float as LibTorch rounds them; the batch sums in double.
void BatchRenormMlpKernel::normalise(int l, Work& w, const BatchRenormState& s, bool training,
                                     const float* scale, const float* bias) const {
  const int n = w.n, f = sizes_[l];
  const float* x = w.act[l].data();
  float* y = w.norm[l].data();
  float *mu = w.mu[l].data(), *sd = w.sd[l].data();
  const float eps = static_cast<float>(o_.eps);
  float* running_mean = s.mean[l];
  float* running_var = s.var[l];
  if (!training) {
    for (int j = 0; j < f; ++j) {
      mu[j] = running_mean[j];
      sd[j] = std::sqrt(running_var[j] + eps);
    }
  } else {
    std::vector<double>& sum = w.sum;
    std::vector<double>& sq = w.sum_sq;
    std::vector<double>& mean = w.coef;
    k_.col_sums(n, f, x, sum.data());
    for (int j = 0; j < f; ++j) mean[j] = sum[j] / n;
    k_.col_sq_dev(n, f, x, mean.data(), sq.data());
    const bool renorm = *s.steps[l] > o_.warmup_steps;
    w.renorm[l] = renorm;
    const float r_max = static_cast<float>(o_.r_max), d_max = static_cast<float>(o_.d_max);
    const float momentum = static_cast<float>(o_.momentum);
    for (int j = 0; j < f; ++j) {
      const float bm = static_cast<float>(mean[j]);
      const float bv = static_cast<float>(sq[j] / (n - 1));  // unbiased, as torch's var
      w.batch_mu[l][j] = bm;
      w.batch_var[l][j] = bv;
      float r = 1.0f, d = 0.0f, m = bm, v = bv;
      if (renorm) {
        const float sigma = std::sqrt(running_var[j] + eps);
        r = std::clamp(std::sqrt(bv + eps) / sigma, 1.0f / r_max, r_max);
        d = std::clamp((bm - running_mean[j]) / sigma, -d_max, d_max);
        m = bm - d * std::sqrt(bv) / r;
        v = bv / (r * r);
      }
      w.r[l][j] = r;
      w.d[l][j] = d;
      mu[j] = m;
      sd[j] = std::sqrt(v + eps);
      running_mean[j] += momentum * (bm - running_mean[j]);
      running_var[j] += momentum * (bv - running_var[j]);
    }
    *s.steps[l] += 1;
  }
  // y = a x + c per feature, a = scale / sd and c = bias - a mu: one multiply and one add an
  // element.
  float* a = w.a.data();
  float* c = w.c.data();
  for (int j = 0; j < f; ++j) {
    a[j] = scale[j] / sd[j];
    c[j] = bias[j] - a[j] * mu[j];
  }
  k_.affine_rows(n, f, x, a, c, y);
}

// grad[l] (columns from `from` on, if dx) and the BRN's parameter gradients from gnorm[l].
// With mask (act[l], a ReLU's output: l > 0), the ReLU's backward goes on grad[l] in the same
// pass, and with db the bias gradient of layer l - 1 (its column sums).
void BatchRenormMlpKernel::normalise_back(int l, Work& w, const float* scale, float* dscale,
                                          float* dbias, int from, bool want_dx, const float* mask,
                                          float* db) const {
  const int n = w.n, f = sizes_[l];
  const float* x = w.act[l].data();
  const float* g = w.gnorm[l].data();
  float* dx = w.grad[l].data();
  const float* mu = w.mu[l].data();
  const float* sd = w.sd[l].data();
  // sum_i g and sum_i g (x - mu') per feature, in double; sum_i g x - mu' sum_i g is that
  // second sum without a subtraction an element. In evaluation mode only dscale reads them.
  std::vector<double>& sg = w.sum;
  std::vector<double>& sgx = w.sum_sq;
  if (dscale || w.training) {
    k_.col_sums_gx(n, f, from, g, x, sg.data(), sgx.data());
    for (int j = from; j < f; ++j) sgx[j] -= double{mu[j]} * sg[j];
  }
  if (dscale)
    for (int j = from; j < f; ++j) {
      dbias[j] = static_cast<float>(sg[j]);
      dscale[j] = static_cast<float>(sgx[j] / sd[j]);
    }
  if (!want_dx) return;
  float* ca = w.a.data();
  float* cb = w.c.data();
  float* cc = w.c2.data();
  if (!w.training) {  // an affine map per feature
    for (int j = from; j < f; ++j) ca[j] = scale[j] / sd[j];
    k_.affine_back(n, f, from, g, x, ca, nullptr, nullptr, mask, dx, db);
    return;
  }
  // Through the batch statistics: y = scale (x - mu') / sd', mu' and sd' functions of
  // mu_B = mean x and var_B = sum (x - mu_B)^2 / (n - 1), r and d held fixed.
  for (int j = from; j < f; ++j) {
    const double s = sd[j], c = scale[j];
    const double dmu = -c / s * sg[j];                    // d loss / d mu'
    const double dvar = -c * sgx[j] / (s * s) / (2 * s);  // d loss / d var'
    const double r = w.r[l][j], d = w.d[l][j], bv = w.batch_var[l][j];
    const double dbv = w.renorm[l] ? dvar / (r * r) - dmu * d / (2 * r * std::sqrt(bv)) : dvar;
    // dx = (c / s) g + dmu / n + 2 dbv (x - mu_B) / (n - 1) = ca g + cb x + cc
    const double per_dev = 2 * dbv / (n - 1);
    ca[j] = static_cast<float>(c / s);
    cb[j] = static_cast<float>(per_dev);
    cc[j] = static_cast<float>(dmu / n - per_dev * w.batch_mu[l][j]);
  }
  k_.affine_back(n, f, from, g, x, ca, cb, cc, mask, dx, db);
}

void BatchRenormMlpKernel::forward(const float* params, const float* packed, Work& w,
                                   const BatchRenormState& state, bool training) const {
  const int n = w.n;
  w.training = training;
  for (int l = 0; l < layers(); ++l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    const bool hidden = l + 1 < layers();
    normalise(l, w, state, training, params + scale_off_[l], params + shift_off_[l]);
    const float* x = w.norm[l].data();
    const float* wt = params + weight_off_[l];
    const float* b = params + bias_off_[l];
    float* y = w.act[l + 1].data();
    if (packed_off_[l] < 0) {  // dot products, 16 lanes wide, one output at a time
      float* col = w.lanes.data();
      for (int j = 0; j < out; ++j) {
        k_.dot_rows(n, in, x, wt + static_cast<int64_t>(j) * in, b[j], col);
        for (int i = 0; i < n; ++i) y[i * out + j] = hidden ? std::max(col[i], 0.0f) : col[i];
      }
    } else {
      const float* w_t = packed ? packed + packed_off_[l] : w.scratch.data();
      if (!packed) k_.transpose(out, in, wt, w.scratch.data());
      k_.gemm(n, out, in, x, in, 1, w_t, out, y, out, b, hidden, false);
    }
  }
}

void BatchRenormMlpKernel::backward(const float* params, Work& w, float* param_grad) const {
  const int n = w.n;
  for (int l = layers() - 1; l >= 0; --l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    const bool hidden = l + 1 < layers();
    // d loss / d pre-activation: below the top layer, the layer above's normalise_back did
    // the ReLU's backward and this layer's bias gradient in its last pass.
    float* dz = w.grad[l + 1].data();
    const float* x = w.norm[l].data();
    const float* wt = params + weight_off_[l];
    if (param_grad) {
      float* dw = param_grad + weight_off_[l];
      if (out == 1) {
        k_.gemm(1, in, n, dz, 0, 1, x, in, dw, in, nullptr, false, false);  // dw = dz^T x
      } else if (in >= out) {
        k_.gemm(out, in, n, dz, 1, out, x, in, dw, in, nullptr, false, hidden);
      } else {  // dW^T = x^T dz, the batch inner (a narrow input's rows are short vectors)
        k_.gemm(in, out, n, x, 1, in, dz, out, w.scratch.data(), out, nullptr, false, false);
        k_.transpose(in, out, w.scratch.data(), dw);
      }
      if (!hidden) {
        float* db = param_grad + bias_off_[l];
        std::fill(db, db + out, 0.0f);
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < out; ++j) db[j] += dz[i * out + j];
      }
    }
    // d loss / d norm[l] = dz W, then back through BRN_l; on the first layer only what is
    // asked for: its parameters' gradients (every column) and the input's (from
    // input_grad_from on).
    const bool dx = l > 0 || w.input_grad;
    if (!dx && !param_grad) continue;
    const int from = l == 0 && !param_grad ? std::clamp(w.input_grad_from, 0, in) : 0;
    const int cols = in - from;
    if (cols > 0 && cols < k_.width && out > 1) {  // the first layer's: its input is [x, u]
      gemm_narrow(k_, n, cols, out, dz, out, wt + from, in, w.gnorm[l].data() + from, in, hidden,
                  w.narrow_t.data(), w.narrow_c.data());
    } else {
      k_.gemm(n, cols, out, dz, out, 1, wt + from, in, w.gnorm[l].data() + from, in, nullptr, false,
              hidden);
    }
    normalise_back(l, w, params + scale_off_[l], param_grad ? param_grad + scale_off_[l] : nullptr,
                   param_grad ? param_grad + shift_off_[l] : nullptr, from, dx,
                   l > 0 ? w.act[l].data() : nullptr,
                   l > 0 && param_grad ? param_grad + bias_off_[l - 1] : nullptr);
  }
}

}  // namespace valverl
