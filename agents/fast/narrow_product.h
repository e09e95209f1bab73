// A product with fewer output columns than one vector (a first layer's input gradient: the
// critic's input is [x, u], 5 wide, or its control column alone), on the vector path.
#pragma once

#include <cstdint>

#include "agents/fast/simd.h"

namespace valverl {

// C (m x cols, row stride ldc) = A (m x k, row stride a_rs, columns contiguous) B (k x cols,
// row stride ldb), cols < kern.width: B's columns padded with zeros to one vector (into b_pad,
// k x width), the product into c_pad (m x width), the padding dropped. The scalar columns' path
// of simd::Kernels::gemm is several times slower; each element of C is the same chain of fused
// multiply-adds over k, in order, from zero, so C has its bits. sparse_a as for gemm.
inline void gemm_narrow(const simd::Kernels& kern, int m, int cols, int k, const float* a, int a_rs,
                        const float* b, int ldb, float* c, int ldc, bool sparse_a, float* b_pad,
                        float* c_pad) {
  const int pw = kern.width;
  for (int kk = 0; kk < k; ++kk)
    for (int j = 0; j < pw; ++j)
      b_pad[kk * pw + j] = j < cols ? b[static_cast<int64_t>(kk) * ldb + j] : 0.0f;
  kern.gemm(m, pw, k, a, a_rs, 1, b_pad, pw, c_pad, pw, nullptr, false, sparse_a);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < cols; ++j)
      c[static_cast<int64_t>(i) * ldc + j] = c_pad[static_cast<int64_t>(i) * pw + j];
}

}  // namespace valverl
