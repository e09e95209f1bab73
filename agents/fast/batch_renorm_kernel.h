// The fast path of a batch-renormalised ReLU MLP (agents/networks/batch_renorm.cpp, CrossQ's
// actor and critics): its forward and backward in training mode (batch statistics, the r/d
// corrections of Ioffe 2017 after the warm-up, the running statistics' update) and in
// evaluation mode (the running statistics), on flat buffers, with the native products of
// simd.h. No LibTorch here, as mlp_kernel.h.
//
// Layer l (in_l features to out_l), h_0 = x:
//   BRN_l(h) = scale (h - mu') / sqrt(var' + eps) + bias   per feature
//   h_{l+1} = relu(W_l BRN_l(h_l) + b_l),  the last layer linear
// Training mode: mu_B and var_B (unbiased) of the batch; while steps <= warmup_steps mu' = mu_B
// and var' = var_B, after it, with sigma = sqrt(running_var + eps) and no gradient through r, d,
//   r = clip(sqrt(var_B + eps) / sigma, 1/r_max, r_max),  d = clip((mu_B - running_mean) / sigma,
//   -d_max, d_max),  mu' = mu_B - d sqrt(var_B) / r,  var' = var_B / r^2;
// the running statistics then move by `momentum` towards (mu_B, var_B), and steps += 1.
// The batch statistics are sums in double over the rows in order, and the element-wise passes
// are plain loops in one compilation: the same bits whichever ISA the products run on.
#pragma once

#include <cstdint>
#include <vector>

#include "agents/fast/simd.h"

namespace valverl {

struct BatchRenormOptions {
  double momentum = 0.01;
  double eps = 0.001;
  int64_t warmup_steps = 100000;
  double r_max = 3.0;
  double d_max = 5.0;
};

// One network's running statistics, per layer: its input features' mean and variance and the
// count of training passes (the module's buffers, which the caller points at).
struct BatchRenormState {
  std::vector<float*> mean, var;
  std::vector<int64_t*> steps;
};

class BatchRenormMlpKernel {
 public:
  // Parameters laid out as the module's parameters(): per layer scale (in), bias (in),
  // weight (out x in, row-major), bias (out).
  BatchRenormMlpKernel(int in, const std::vector<int>& hidden, int out, const BatchRenormOptions& o,
                       const simd::Kernels& k = simd::kernels());
  struct Work {
    int n = 0;
    bool training = false;
    std::vector<std::vector<float>> act;    // act[l]: layer l's input (ReLU'd); act.back(): output
    std::vector<std::vector<float>> norm;   // norm[l]: BRN_l(act[l])
    std::vector<std::vector<float>> grad;   // d loss / d act[l] (and d / d output)
    std::vector<std::vector<float>> gnorm;  // d loss / d norm[l]
    // Per layer and input feature: mu', sqrt(var' + eps), mu_B, var_B, and r and d (1 and 0 in
    // the warm-up; marks whether the corrections were on).
    std::vector<std::vector<float>> mu, sd, batch_mu, batch_var, r, d;
    std::vector<bool> renorm;
    std::vector<float> scratch, lanes;
    std::vector<float> narrow_t, narrow_c;  // a narrow layer's W and input gradient, padded
    std::vector<float> a, c, c2;            // per-feature coefficients of a pass
    std::vector<double> sum, sum_sq, coef;  // per-feature sums of a pass
    bool input_grad = false;                // compute grad[0] in backward()
    int input_grad_from = 0;                // only its columns from this one on
  };
  Work make_work(int n) const;
  int64_t num_params() const { return num_params_; }
  // The forward's W^T per layer of more than one output (as MlpKernel::pack).
  int64_t packed_size() const { return packed_size_; }
  void pack(const float* params, float* packed) const;
  // Reads w.act[0], writes w.act.back(); `packed`: pack() of params, or null. Training mode:
  // batch statistics, and `state`'s running ones updated; evaluation mode: `state`'s used.
  void forward(const float* params, const float* packed, Work& w, const BatchRenormState& state,
               bool training) const;
  // d loss / d output in w.grad.back(); overwrites param_grad (if not null); leaves d loss /
  // d input in w.grad[0] if w.input_grad. Through the mode of the last forward on w.
  void backward(const float* params, Work& w, float* param_grad) const;
  int layers() const { return static_cast<int>(sizes_.size()) - 1; }
  int size(int l) const { return sizes_[l]; }

 private:
  void normalise(int l, Work& w, const BatchRenormState& s, bool training, const float* scale,
                 const float* bias) const;
  void normalise_back(int l, Work& w, const float* scale, float* dscale, float* dbias, int from,
                      bool want_dx, const float* mask, float* db) const;

  const simd::Kernels& k_;
  BatchRenormOptions o_;
  std::vector<int> sizes_;
  std::vector<int64_t> scale_off_, shift_off_, weight_off_, bias_off_, packed_off_;
  int64_t num_params_ = 0, packed_size_ = 0;
};

}  // namespace valverl
