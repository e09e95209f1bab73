// The native kernels of the fast path: small matrix products and the element-wise passes of
// an MLP's forward, backward and Adam, written once (simd_impl.inc) and compiled three times,
// for AVX-512, AVX2+FMA and plain C++; the best one this CPU supports is chosen at run time
// (__builtin_cpu_supports), so one binary runs everywhere.
//
// Every output element is computed in the same order by all three: a product sums over k
// sequentially with fused multiply-adds from zero; a dot product keeps 16 lanes (lane l sums
// k = l, l + 16, ...) and adds them in one fixed tree. So the numbers do not depend on the
// CPU (OpenBLAS's do: it picks its kernel per CPU), only on this code. They do differ from
// sgemm's by float rounding; which one TD3 uses is the `kernels` key (agents/td3.h).
#pragma once

#include <cstdint>

namespace valverl::simd {

enum class Isa { plain, avx2, avx512 };
const char* isa_name(Isa isa);
// The widest instruction set this CPU runs, or VALVERL_ISA (plain, avx2, avx512) if set.
Isa best_isa();

struct Kernels {
  // C (m x n, row stride ldc) = A B with A(i, k) = a[i * a_rs + k * a_cs] and B row-major
  // (k x n, row stride ldb). Then, if bias: C += bias[j]; if relu: C = max(C, 0).
  // sparse_a (here and below): A's rows are mostly exact zeros (a ReLU's output, or a
  // gradient masked by one), so the product skips them row by row (where a_cs = 1 and the
  // vectors fill n): a zero term adds nothing to a sum that started from +0, so C has the
  // bits of the dense product (simd_impl.inc), in less time at half the entries zero.
  void (*gemm)(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
               float* c, int ldc, const float* bias, bool relu, bool sparse_a);
  // gemm (no bias, no ReLU), then the backward of the ReLU before the product on C, in the
  // product's last pass: C = y > 0 ? C : 0 (y: m x n, row stride ldc) and, if db, db[j] =
  // sum_i C[i, j] (from zero, i in order; the bias gradient).
  void (*gemm_relu_back)(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b,
                         int ldb, float* c, int ldc, const float* y, float* db, bool sparse_a);
  // gemm with bias and ReLU (a last hidden layer), and the one-output layer after it begun
  // in the same pass: lanes (m x 16) = dot_rows' 16 lanes of each row of C with w (n), for
  // lane_tree to finish.
  void (*gemm_dot)(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
                   float* c, int ldc, const float* bias, const float* w, float* lanes,
                   bool sparse_a);
  // y[i] = dot(x[i, :], w) + bias for n rows of length k (row stride k): the 16-lane order.
  void (*dot_rows)(int n, int k, const float* x, const float* w, float bias, float* y);
  // dot_rows' last step: y[i] = the tree of lanes[16 i .. 16 i + 15], + bias.
  void (*lane_tree)(int n, const float* lanes, float bias, float* y);
  // torch::optim::Adam's element-wise update, the operations of FlatAdam's vector loop for
  // every element (its scalar tail groups (1 - b2) g g the other way).
  void (*adam)(int64_t n, float* p, const float* g, float* m, float* v, float b1, float b2,
               float step_size, float inv_bc2, float eps);
  // t = keep t + tau o.
  void (*polyak)(int64_t n, float* t, const float* o, float keep, float tau);
  // dst (cols x rows) = src (rows x cols)^T, both row-major.
  void (*transpose)(int rows, int cols, const float* src, float* dst);
  // y[i] = tanh(x[i]) (y may be x) with the bits of Debian 12's std::tanh(float), glibc 2.36's
  // tanhf, on every ISA: its operations, in vectors (simd_impl.inc). The actor's tanh output
  // moved from std::tanh to this and no number changed (benchmarks/check_tanh.cpp compares
  // all 2^32 floats); on another libc, std::tanh may differ from this.
  void (*tanh)(int64_t n, const float* x, float* y);
  // SAC's squashed Gaussian (agents/sac_nets.h) on n rows: from mu, s (the actor's outputs)
  // and the noise eps, t = tanh s, sigma = exp(lo + (hi - lo)(t + 1) / 2), a = tanh(mu + sigma
  // eps) and log pi(a|x). tanh as above; exp and log1p are this file's own (simd_impl.inc),
  // so the bits do not depend on the libm either.
  void (*squash)(int n, const float* mu, const float* s, const float* eps, float* t, float* sigma,
                 float* a, float* log_prob);
  // Batch renormalisation's passes over n rows of f features (agents/fast/batch_renorm_kernel.h),
  // each feature's sum in row order, in double for the statistics:
  // sum[j] = sum_i x[i, j];  sq[j] = sum_i (x[i, j] - mean[j])^2;
  void (*col_sums)(int n, int f, const float* x, double* sum);
  void (*col_sq_dev)(int n, int f, const float* x, const double* mean, double* sq);
  // y[i, j] = a[j] x[i, j] + c[j];
  void (*affine_rows)(int n, int f, const float* x, const float* a, const float* c, float* y);
  // for j in [from, f): sg[j] = sum_i g[i, j], sgx[j] = sum_i g[i, j] x[i, j];
  void (*col_sums_gx)(int n, int f, int from, const float* g, const float* x, double* sg,
                      double* sgx);
  // dx[i, j] = ca[j] g[i, j] (+ (cb[j] x[i, j] + cc[j]) if cb), then with mask (may be null)
  // dx = mask > 0 ? dx : 0 and with db (may be null) db[j] = sum_i dx[i, j] (float).
  void (*affine_back)(int n, int f, int from, const float* g, const float* x, const float* ca,
                      const float* cb, const float* cc, const float* mask, float* dx, float* db);
  // 12 independent chains of `iters` vector fused multiply-adds (12 iters W FMAs): a loop at
  // the core's FMA peak for this ISA. Returns a sum of the chains (so they are computed).
  float (*fma_loop)(int64_t iters);
  int width;  // floats per vector
};
// The log sigma bounds of squash (CleanRL's).
inline constexpr float kSquashLogStdMin = -5.0f, kSquashLogStdMax = 2.0f;
inline constexpr float kSquashHalfRange = 0.5f * (kSquashLogStdMax - kSquashLogStdMin);
const Kernels& kernels(Isa isa);
// The kernels of best_isa(), chosen once.
const Kernels& kernels();
// The plain kernels as compiled for baseline x86-64, whose fused multiply-add is a call into
// libm: what an x86 CPU without FMA runs (kernels(Isa::plain) is them with the FMA instruction
// where the CPU has one). Elsewhere plain's. For the tests: the same bits, slowly.
const Kernels& plain_baseline_kernels();

}  // namespace valverl::simd
