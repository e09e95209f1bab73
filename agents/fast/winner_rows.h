// The twin critics' actor-step backward on the rows where a critic is the larger twin (SAC,
// CrossQ): d loss / d Q_k is +0 on the other rows, so their input gradient is +0 too (every
// term +-0, summed from +0, for finite weights), and a backward over the gathered rows gives
// the full backward's bits in about half its time. These are the gather and scatter steps; each
// algorithm runs its own kernel's backward between them.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

namespace valverl {

// The rows i < n with g[i] != 0, in order, into idx (sized n or more); returns their count.
inline int nonzero_rows(const float* g, int n, std::vector<int>& idx) {
  int m = 0;
  for (int i = 0; i < n; ++i) {
    idx[m] = i;
    m += g[i] != 0.0f;
  }
  return m;
}

// Rows idx[0 .. m) of src (rows of `width` floats) into the first m rows of dst.
inline void gather_rows(const float* src, int width, const std::vector<int>& idx, int m,
                        float* dst) {
  for (int r = 0; r < m; ++r)
    std::memcpy(dst + static_cast<int64_t>(r) * width, src + static_cast<int64_t>(idx[r]) * width,
                sizeof(float) * width);
}

// du (n rows) from the gathered rows' input gradient dx (m rows of `stride` floats): the
// column `column` of gathered row r goes to row idx[r], every other row is +0.
inline void scatter_column(const float* dx, int stride, int column, const std::vector<int>& idx,
                           int m, int n, float* du) {
  for (int i = 0; i < n; ++i) du[i] = 0.0f;
  for (int r = 0; r < m; ++r) du[idx[r]] = dx[static_cast<int64_t>(stride) * r + column];
}

// The same for `cols` columns from `column` on: du is n x cols row-major.
inline void scatter_columns(const float* dx, int stride, int column, int cols,
                            const std::vector<int>& idx, int m, int n, float* du) {
  std::fill(du, du + static_cast<int64_t>(n) * cols, 0.0f);
  for (int r = 0; r < m; ++r)
    for (int k = 0; k < cols; ++k)
      du[static_cast<int64_t>(cols) * idx[r] + k] =
          dx[static_cast<int64_t>(stride) * r + column + k];
}

}  // namespace valverl
