// What the fast paths of TD3 and SAC (agents/td3_fast.cpp, agents/sac_fast.cpp) share around
// the native kernels: the critic's input rows and the packed weights the forward reads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "agents/fast/mlp_kernel.h"

namespace valverl {

// Critic input rows [x, u]: the observation, then the control. Element by element: a
// memcpy call per row of 4 floats costs more than the copy.
inline void fill_critic_input(const float* x, const float* u, int n, int obs, float* xu) {
  for (int i = 0; i < n; ++i, x += obs, xu += obs + 1) {
    for (int k = 0; k < obs; ++k) xu[k] = x[k];
    xu[obs] = u[i];
  }
}

// A network's weights as the native forward reads them (MlpKernel::pack: W^T per layer),
// packed again before the next forward after anything changed the weights (an optimiser
// step, Polyak, a load): once per change instead of once per forward. Empty on blas.
struct PackedWeights {
  std::vector<float> wt;
  bool stale = true;
  // `copies` networks of `kernel` one after the other (the twin critics), `stride` apart.
  const float* get(const MlpKernel& kernel, const float* params, int copies, int64_t stride) {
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

}  // namespace valverl
