// What the fast paths of TD3 and SAC (agents/td3_fast.cpp, agents/sac_fast.cpp) share around
// the native kernels: the critic's input rows, the packed weights the forward reads, and the
// twin critics' regression step.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "agents/fast/mlp_kernel.h"

namespace valverl {

// Critic input rows [x, u]: the observation, then the `m` controls (u: m floats a row).
// Element by element: a memcpy call per row of 4 floats costs more than the copy.
inline void fill_critic_input(const float* x, const float* u, int n, int obs, float* xu,
                              int m = 1) {
  if (m == 1) {
    for (int i = 0; i < n; ++i, x += obs, xu += obs + 1) {
      for (int k = 0; k < obs; ++k) xu[k] = x[k];
      xu[obs] = u[i];
    }
    return;
  }
  for (int i = 0; i < n; ++i, x += obs, u += m, xu += obs + m) {
    for (int k = 0; k < obs; ++k) xu[k] = x[k];
    for (int k = 0; k < m; ++k) xu[obs + k] = u[k];
  }
}

// A network's weights as the native forward reads them (MlpKernel::pack: W^T per layer),
// packed again before the next forward after anything changed the weights (an optimiser
// step, Polyak, a load): once per change instead of once per forward. Empty on blas.
struct PackedWeights {
  std::vector<float> wt;
  bool stale = true;
  // `copies` networks of `kernel` one after the other (the twin critics), `stride` apart.
  // Kernel: MlpKernel or BatchRenormMlpKernel (packed_size() and pack()).
  template <class Kernel>
  const float* get(const Kernel& kernel, const float* params, int copies, int64_t stride) {
    if (kernel.packed_size() == 0) return nullptr;
    if (stale) {
      wt.resize(static_cast<std::size_t>(copies * kernel.packed_size()));
      for (int c = 0; c < copies; ++c)
        kernel.pack(params + c * stride, wt.data() + c * kernel.packed_size());
      stale = false;
    }
    return wt.data();
  }
};

// The twin critics' regression onto the targets y, after their forward into w1 and w2 (q1 at
// `params`, q2 `half` floats on): the loss mean_i[(q1 - y)^2 + (q2 - y)^2], its gradient
// through both, one Adam step; the packed weights go stale. Returns {loss, mean q1}.
inline std::pair<double, double> twin_critic_regression(const MlpKernel& kernel, float* params,
                                                        int64_t half, float* grad, FlatAdam& adam,
                                                        MlpKernel::Work& w1, MlpKernel::Work& w2,
                                                        const float* y, int n,
                                                        PackedWeights& packed) {
  const float* q1 = w1.act.back().data();
  const float* q2 = w2.act.back().data();
  float* g1 = w1.grad.back().data();
  float* g2 = w2.grad.back().data();
  double loss = 0.0, q_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const float e1 = q1[i] - y[i], e2 = q2[i] - y[i];
    loss += double{e1} * e1 + double{e2} * e2;
    q_sum += q1[i];
    g1[i] = 2.0f * e1 / n;
    g2[i] = 2.0f * e2 / n;
  }
  kernel.backward(params, w1, grad);
  kernel.backward(params + half, w2, grad + half);
  adam.step(params, grad);
  packed.stale = true;
  return {loss / n, q_sum / n};
}

}  // namespace valverl
