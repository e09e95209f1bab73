// The fast path's kernels: a hand-written forward/backward of plain ReLU MLPs on flat float
// buffers with BLAS sgemm or the native kernels, and a flat Adam. No LibTorch here (the
// modules' flat buffers are flat_params.h), so the kernels build where LibTorch does not
// (benchmarks/check_aarch64.sh). On 256 x 64 x 64 products LibTorch's dispatch,
// autograd and allocation cost more than the arithmetic (issue 3); these kernels are what
// TD3 and PI-RL run on when their networks are plain ReLU MLPs. The autograd path on the
// same modules is the reference they are tested against (tests/agents/test_td3.cpp).
#pragma once

#include <cstdint>
#include <vector>

namespace valverl {

// How the kernels multiply matrices: through BLAS sgemm (the numbers of every run so far),
// or with the native kernels (agents/fast/simd.h: bias and ReLU fused into the product, the
// same numbers on every CPU, different from sgemm's by float rounding).
enum class Gemm { blas, native };

// The hand-written forward/backward of an Mlp on a flat parameter buffer laid out as the
// module's parameters() (weight [out, in] row-major, then bias, per layer).
class MlpKernel {
 public:
  MlpKernel(int in, const std::vector<int>& hidden, int out, bool tanh_output,
            Gemm gemm = Gemm::blas);
  // Every buffer a pass needs, allocated once per batch size.
  struct Work {
    int n = 0;
    std::vector<std::vector<float>> act;   // act[0] = input, act[l+1] = layer l's output
    std::vector<std::vector<float>> grad;  // d loss / d act[l]
    std::vector<float> scratch;            // native: a transposed weight or weight gradient
    std::vector<float> lanes;              // native: n x 16 partial sums of a one-output layer
    bool input_grad = false;               // compute grad[0] in backward()
    // Native: grad[0]'s columns from this one on only (TD3's actor step needs d Q / d u,
    // the critic input's last column); blas computes them all.
    int input_grad_from = 0;
  };
  Work make_work(int n) const;
  // Native: the forward's products read the weights transposed (W^T, in x out, for every
  // layer with more than one output but an output layer of at most 4, which dots the rows). pack()
  // writes them to a buffer of packed_size() floats; a caller that keeps one up to date with its
  // weights passes it to forward(), which otherwise transposes into w.scratch on each call. 0 and
  // nothing on blas.
  int64_t packed_size() const;
  void pack(const float* params, float* packed) const;
  // Writes the output to w.act.back(); reads the input from w.act[0]; `packed`: pack() of
  // `params`, or null.
  void forward(const float* params, Work& w, const float* packed = nullptr) const;
  // d loss / d output in w.grad.back(); adds nothing, *overwrites* param_grad (if not null);
  // leaves d loss / d input in w.grad[0] if w.input_grad.
  void backward(const float* params, Work& w, float* param_grad) const;
  int64_t num_params() const { return num_params_; }
  int in() const { return sizes_.front(); }
  Gemm gemm() const { return gemm_; }

 private:
  void forward_native(const float* params, Work& w, const float* packed) const;
  void backward_native(const float* params, Work& w, float* param_grad) const;

  std::vector<int> sizes_;
  std::vector<int64_t> weight_offset_, bias_offset_;
  std::vector<int64_t> packed_offset_;  // layer l's W^T in pack()'s buffer (-1: out == 1)
  int64_t packed_size_ = 0;
  int64_t num_params_ = 0;
  bool tanh_output_;
  Gemm gemm_;
};

// Adam (Kingma & Ba 2015) over a flat buffer, the same arithmetic as torch::optim::Adam
// (the widest vectors the CPU has; the same bits on any of them).
class FlatAdam {
 public:
  FlatAdam(int64_t n, double lr, double beta1 = 0.9, double beta2 = 0.999, double eps = 1e-8);
  void step(float* params, const float* grad);
  std::vector<float> m, v;
  int64_t t = 0;

 private:
  double lr_, beta1_, beta2_, eps_;
};

}  // namespace valverl
