// The native kernels, written once over a vector type V (simd.cpp compiles this file once per
// instruction set, inside a `#pragma GCC target` region). V provides T (W floats), the tile
// shape R x NV (rows x vectors, what fits the register file), and load, store, bcast, zero,
// add, mul, fma, max0, mask_gt0, sqrt, div, sub. The scalar paths use the same operations in
// the same order, so every ISA computes the same bits (simd.h).

// What happens to an element of C after its last product: + bias[j], ReLU; then, with a
// mask (the backward of a ReLU: its output y, row stride ldm), C = y > 0 ? C : 0 and, with
// db, db[j] = sum_i C[i, j] (from zero, i in order): the ReLU's backward, done while C is
// still in registers instead of one more pass over it.
struct Epilogue {
  const float* bias = nullptr;
  bool relu = false;
  const float* mask = nullptr;
  int ldm = 0;
  float* db = nullptr;
  // After bias and ReLU, with dot_w: the next layer's one-output dot product (dot_rows'
  // lanes) goes on from C: lanes[i * 16 + c % 16] = fma(C[i, c], dot_w[c], that), c = col +
  // the column in this block.
  const float* dot_w = nullptr;
  float* lanes = nullptr;
  int col = 0;
  // The same, for the columns from j on.
  Epilogue at(int j) const {
    Epilogue e = *this;
    if (bias) e.bias += j;
    if (mask) e.mask += j;
    if (db) e.db += j;
    if (dot_w) e.dot_w += j;
    e.col += j;
    return e;
  }
};

// What follows a block's last product (or a partial sum's store): the epilogue on R rows of
// accumulators (rows r at c + r ldc, the mask's and the lanes' rows with them).
template <int R, int NV>
inline void finish_rows(typename V::T (&acc)[R][NV], float* c, int ldc, const Epilogue& e,
                        bool last) {
  if (last && e.mask) {
    typename V::T db[NV];
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) db[v] = e.db ? V::load(e.db + v * V::W) : V::zero();
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r)
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) {
        const typename V::T d = V::mask_gt0(acc[r][v], V::load(e.mask + r * e.ldm + v * V::W));
        V::store(c + r * ldc + v * V::W, d);
        db[v] = V::add(db[v], d);
      }
    if (e.db)
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) V::store(e.db + v * V::W, db[v]);
    return;
  }
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) {
      typename V::T y = acc[r][v];
      if (last && e.bias) y = V::add(y, V::load(e.bias + v * V::W));
      if (last && e.relu) y = V::max0(y);
      V::store(c + r * ldc + v * V::W, y);
      acc[r][v] = y;
    }
  if (!(last && e.dot_w)) return;
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    if constexpr (V::W == 16) {  // one vector holds the row's lanes: in a register across v
      typename V::T lane = e.col == 0 ? V::zero() : V::load(e.lanes + r * 16);
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) lane = V::fma(acc[r][v], V::load(e.dot_w + v * V::W), lane);
      V::store(e.lanes + r * 16, lane);
    } else {
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) {
        float* lane = e.lanes + r * 16 + (e.col + v * V::W) % 16;
        const typename V::T prev = e.col + v * V::W < 16 ? V::zero() : V::load(lane);
        V::store(lane, V::fma(acc[r][v], V::load(e.dot_w + v * V::W), prev));
      }
    }
  }
}

// One R x (NV W) block of C: the accumulators stay in registers over the k loop. `resume`:
// they start from C (a product split over k, see column_block) instead of zero; `last`:
// the epilogue goes on, else C keeps the partial sums.
template <int R, int NV>
inline void tile(int k, const float* a, int a_rs, int a_cs, const float* b, int ldb, float* c,
                 int ldc, const Epilogue& e, bool resume, bool last) {
  typename V::T acc[R][NV];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) acc[r][v] = resume ? V::load(c + r * ldc + v * V::W) : V::zero();
  for (int kk = 0; kk < k; ++kk) {
    const float* bk = b + static_cast<int64_t>(kk) * ldb;
    typename V::T bv[NV];
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = V::load(bk + v * V::W);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const typename V::T av = V::bcast(a[r * a_rs + kk * a_cs]);
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
  finish_rows<R, NV>(acc, c, ldc, e, last);
}

// The last rows (fewer than V::R) as one tile of that many rows: more chains of fused
// multiply-adds in flight than row by row.
template <int NV, int RR>
inline void rest_rows(int rows, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
                      float* c, int ldc, const Epilogue& e, bool resume, bool last) {
  if constexpr (RR > 0) {
    if (rows == RR)
      tile<RR, NV>(k, a, a_rs, a_cs, b, ldb, c, ldc, e, resume, last);
    else
      rest_rows<NV, RR - 1>(rows, k, a, a_rs, a_cs, b, ldb, c, ldc, e, resume, last);
  }
}

// Products over a long k (the weight gradients: k = the batch) in slices of kKSlice: one
// slice of B (kKSlice x NV W) stays in L1 while every row tile reads it, where whole B
// (256 x 64 floats, 64 KB) came from L2 once per row tile. The partial sums wait in C; each
// element still sums k = 0, 1, ... in order, from zero, so the bits do not change.
constexpr int kKSlice = 64;

template <int NV>
inline void column_block(int m, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
                         float* c, int ldc, const Epilogue& e) {
  if (e.db)  // the tiles add their rows to it, top to bottom
    for (int j = 0; j < NV * V::W; ++j) e.db[j] = 0.0f;
  const int slice = k > 2 * kKSlice ? kKSlice : std::max(k, 1);
  for (int k0 = 0; k0 < k || k0 == 0; k0 += slice) {  // k = 0: one pass, C = the epilogue of 0
    const int kn = std::min(slice, k - k0);
    const bool resume = k0 > 0, last = k0 + kn >= k;
    const float* ak = a + static_cast<int64_t>(k0) * a_cs;
    const float* bk = b + static_cast<int64_t>(k0) * ldb;
    int i = 0;
    Epilogue ei = e;
    for (; i + V::R <= m; i += V::R) {
      tile<V::R, NV>(kn, ak + i * a_rs, a_rs, a_cs, bk, ldb, c + i * ldc, ldc, ei, resume, last);
      if (ei.mask) ei.mask += V::R * e.ldm;
      if (ei.lanes) ei.lanes += V::R * 16;
    }
    rest_rows<NV, V::R - 1>(m - i, kn, ak + i * a_rs, a_rs, a_cs, bk, ldb, c + i * ldc, ldc, ei,
                            resume, last);
  }
}

// ---- Products whose A is mostly exact zeros (a ReLU's output, or a gradient masked by one).
// A term a_ik b_kj with a_ik = +-0 and b_kj finite is +-0, and adding it to a sum leaves the
// sum as it was: the sum starts from +0 and a fused multiply-add never rounds to -0 from a
// +0 or a non-zero operand, so x + (+-0) = x at every step. Skipping such terms gives every
// output element the bits of the dense product (the same non-zero terms in the same order).
// The zeros come in columns: a unit that is dead for the whole batch (in training about a
// third of the first hidden layer's and over half of the second's) is zero in every row.
// So each R-row tile skips the k at which all of its rows are zero and runs the dense
// tile's loop over the others. A B with an infinity or a NaN is left to the dense product
// (its 0 x inf would be NaN).

// The k (ascending) at which any of `rows` rows of A (row stride a_rs, k contiguous) is
// non-zero (NaN counts as non-zero); their number.
template <class VV>
inline int nonzero_columns(int rows, int k, const float* a, int a_rs, int* idx) {
  int nk = 0, kk = 0;
  if constexpr (VV::kCompress) kk = VV::compress_nonzero(rows, k, a, a_rs, idx, &nk);
  for (; kk < k; ++kk) {  // branch-free: a branch would mispredict on half the units
    bool any = false;
    for (int r = 0; r < rows; ++r) any = any || a[static_cast<int64_t>(r) * a_rs + kk] != 0.0f;
    idx[nk] = kk;
    nk += any;
  }
  return nk;
}

// Whether every element of B (k x n, row stride ldb) is finite: x 0 is 0 for those only
// (four sums in registers, for four adds in flight).
inline bool all_finite(int k, int n, const float* b, int ldb) {
  typename V::T s0 = V::zero(), s1 = V::zero(), s2 = V::zero(), s3 = V::zero();
  const typename V::T zero = V::zero();
  float tail = 0.0f;
  for (int kk = 0; kk < k; ++kk) {
    const float* bk = b + static_cast<int64_t>(kk) * ldb;
    int j = 0;
    for (; j + 4 * V::W <= n; j += 4 * V::W) {
      s0 = V::add(s0, V::mul(V::load(bk + j), zero));
      s1 = V::add(s1, V::mul(V::load(bk + j + V::W), zero));
      s2 = V::add(s2, V::mul(V::load(bk + j + 2 * V::W), zero));
      s3 = V::add(s3, V::mul(V::load(bk + j + 3 * V::W), zero));
    }
    for (; j + V::W <= n; j += V::W) s0 = V::add(s0, V::mul(V::load(bk + j), zero));
    for (; j < n; ++j) tail = tail + bk[j] * 0.0f;
  }
  float lanes[V::W];
  V::store(lanes, V::add(V::add(s0, s1), V::add(s2, s3)));
  for (int l = 0; l < V::W; ++l) tail = tail + lanes[l];
  return tail == 0.0f;
}

// tile() over the listed k only (ks: nk of them, ascending), from zero, epilogue and all.
template <int R, int NV>
inline void tile_listed(const int* ks, int nk, const float* a, int a_rs, const float* b, int ldb,
                        float* c, int ldc, const Epilogue& e) {
  typename V::T acc[R][NV];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) acc[r][v] = V::zero();
  for (int t = 0; t < nk; ++t) {
    const int kk = ks[t];
    const float* bk = b + static_cast<int64_t>(kk) * ldb;
    typename V::T bv[NV];
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = V::load(bk + v * V::W);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const typename V::T av = V::bcast(a[r * a_rs + kk]);
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
  finish_rows<R, NV>(acc, c, ldc, e, true);
}

template <int NV, int RR>
inline void rest_rows_listed(int rows, const int* ks, int nk, const float* a, int a_rs,
                             const float* b, int ldb, float* c, int ldc, const Epilogue& e) {
  if constexpr (RR > 0) {
    if (rows == RR)
      tile_listed<RR, NV>(ks, nk, a, a_rs, b, ldb, c, ldc, e);
    else
      rest_rows_listed<NV, RR - 1>(rows, ks, nk, a, a_rs, b, ldb, c, ldc, e);
  }
}

// The longest k the sparse path takes (its list lives on the stack).
constexpr int kSparseMaxK = 1024;

// C = A B (+ epilogue) without the k at which a tile's rows of A are all zero (a_cs = 1, n a
// multiple of W); every element of C as the dense product computes it (see above).
void gemm_sparse_a(int m, int n, int k, const float* a, int a_rs, const float* b, int ldb, float* c,
                   int ldc, const Epilogue& e) {
  if (e.db)  // the tiles add their rows to it, top to bottom
    for (int j = 0; j < n; ++j) e.db[j] = 0.0f;
  int ks[kSparseMaxK + 16];  // + 16: compress_nonzero stores whole vectors
  for (int i = 0; i < m; i += V::R) {
    const int rows = std::min(V::R, m - i);
    const float* ai = a + static_cast<int64_t>(i) * a_rs;
    const int nk = nonzero_columns<V>(rows, k, ai, a_rs, ks);
    Epilogue ei = e;
    if (ei.mask) ei.mask += static_cast<int64_t>(i) * e.ldm;
    if (ei.lanes) ei.lanes += static_cast<int64_t>(i) * 16;
    float* ci = c + static_cast<int64_t>(i) * ldc;
    int j = 0;
    for (; j + V::NV * V::W <= n; j += V::NV * V::W) {
      if (rows == V::R)
        tile_listed<V::R, V::NV>(ks, nk, ai, a_rs, b + j, ldb, ci + j, ldc, ei.at(j));
      else
        rest_rows_listed<V::NV, V::R - 1>(rows, ks, nk, ai, a_rs, b + j, ldb, ci + j, ldc,
                                          ei.at(j));
    }
    for (; j < n; j += V::W) {
      if (rows == V::R)
        tile_listed<V::R, 1>(ks, nk, ai, a_rs, b + j, ldb, ci + j, ldc, ei.at(j));
      else
        rest_rows_listed<1, V::R - 1>(rows, ks, nk, ai, a_rs, b + j, ldb, ci + j, ldc, ei.at(j));
    }
  }
}

// A read transposed (a_rs = 1, rows of A are columns of what is stored: the weight
// gradient's dz, batch x units): a dead unit is a row of A that is zero throughout, and its
// row of C is +0 (every term +-0, from +0; no epilogue here). The tiles take the live rows
// only (through a list of them: tile()'s loop, the same sums), the dead rows are set to +0.

// tile() without epilogue on the listed rows of A and C.
template <int R, int NV>
inline void tile_rows(const int* rows, int k, const float* a, int a_cs, const float* b, int ldb,
                      float* c, int ldc, bool resume) {
  const float* ar[R];
  float* cr[R];
  typename V::T acc[R][NV];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    ar[r] = a + rows[r];
    cr[r] = c + static_cast<int64_t>(rows[r]) * ldc;
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) acc[r][v] = resume ? V::load(cr[r] + v * V::W) : V::zero();
  }
  for (int kk = 0; kk < k; ++kk) {
    const float* bk = b + static_cast<int64_t>(kk) * ldb;
    const int64_t ak = static_cast<int64_t>(kk) * a_cs;
    typename V::T bv[NV];
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) bv[v] = V::load(bk + v * V::W);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const typename V::T av = V::bcast(ar[r][ak]);
#pragma GCC unroll 8
      for (int v = 0; v < NV; ++v) acc[r][v] = V::fma(av, bv[v], acc[r][v]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 8
    for (int v = 0; v < NV; ++v) V::store(cr[r] + v * V::W, acc[r][v]);
}

template <int NV, int RR>
inline void rest_rows_listed_rows(int left, const int* rows, int k, const float* a, int a_cs,
                                  const float* b, int ldb, float* c, int ldc, bool resume) {
  if constexpr (RR > 0) {
    if (left == RR)
      tile_rows<RR, NV>(rows, k, a, a_cs, b, ldb, c, ldc, resume);
    else
      rest_rows_listed_rows<NV, RR - 1>(left, rows, k, a, a_cs, b, ldb, c, ldc, resume);
  }
}

// column_block() (its k slices, the same order of sums) over the listed rows.
template <int NV>
inline void column_block_rows(const int* rows, int nl, int k, const float* a, int a_cs,
                              const float* b, int ldb, float* c, int ldc) {
  const int slice = k > 2 * kKSlice ? kKSlice : k;
  for (int k0 = 0; k0 < k; k0 += slice) {
    const int kn = std::min(slice, k - k0);
    const float* ak = a + static_cast<int64_t>(k0) * a_cs;
    const float* bk = b + static_cast<int64_t>(k0) * ldb;
    int t = 0;
    for (; t + V::R <= nl; t += V::R)
      tile_rows<V::R, NV>(rows + t, kn, ak, a_cs, bk, ldb, c, ldc, k0 > 0);
    rest_rows_listed_rows<NV, V::R - 1>(nl - t, rows + t, kn, ak, a_cs, bk, ldb, c, ldc, k0 > 0);
  }
}

constexpr int kSparseMaxM = 1024;

// Whether the listed rows of C (n columns) are all finite: all_finite's sums, row by row.
// (n a multiple of W: four sums in registers, a row's vectors spread over them.)
inline bool rows_finite(const int* rows, int nl, int n, const float* c, int ldc) {
  typename V::T s[4] = {V::zero(), V::zero(), V::zero(), V::zero()};
  const typename V::T zero = V::zero();
  for (int t = 0; t < nl; ++t) {
    const float* ct = c + static_cast<int64_t>(rows[t]) * ldc;
    for (int j = 0; j < n; j += V::W) {
      typename V::T& sv = s[(j / V::W) % 4];
      sv = V::add(sv, V::mul(V::load(ct + j), zero));
    }
  }
  float lanes[V::W];
  V::store(lanes, V::add(V::add(s[0], s[1]), V::add(s[2], s[3])));
  float sum = 0.0f;
  for (int l = 0; l < V::W; ++l) sum = sum + lanes[l];
  return sum == 0.0f;
}

// C = A B for A read transposed (a_rs = 1, n a multiple of W, k > 0), its zero rows skipped.
// False (C to be computed densely) where B has an infinity or a NaN. That is read from C, not
// B: a live row of C sums every k, and a term with a non-finite b_kj makes the sum
// non-finite for good (x inf is inf or NaN, inf + finite = inf, inf - inf = NaN), so live
// rows all finite mean B finite; they are fewer floats than B (64 x 64 against the batch's
// 256 x 64 for a weight gradient, at half the rows live). A live row can also overflow from
// finite terms: then the dense product runs for nothing, with the same result. With no live
// row, B itself is read.
bool gemm_zero_rows(int m, int n, int k, const float* a, int a_cs, const float* b, int ldb,
                    float* c, int ldc) {
  float any[kSparseMaxM];
  int i = 0;
  for (; i + V::W <= m; i += V::W) {
    typename V::T s = V::zero();
    for (int kk = 0; kk < k; ++kk)
      s = V::nonzero_or(s, V::load(a + static_cast<int64_t>(kk) * a_cs + i));
    V::store(any + i, s);
  }
  for (; i < m; ++i) {
    float s = 0.0f;
    for (int kk = 0; kk < k; ++kk) s = a[static_cast<int64_t>(kk) * a_cs + i] != 0.0f ? 1.0f : s;
    any[i] = s;
  }
  int live[kSparseMaxM], nl = 0;
  for (i = 0; i < m; ++i) {
    if (any[i] == 0.0f)  // n is a multiple of W: vector stores, not a memset call per row
      for (int j = 0; j < n; j += V::W) V::store(c + static_cast<int64_t>(i) * ldc + j, V::zero());
    live[nl] = i;
    nl += any[i] != 0.0f;
  }
  if (nl == 0) return all_finite(k, n, b, ldb);
  int j = 0;
  for (; j + V::NV * V::W <= n; j += V::NV * V::W)
    column_block_rows<V::NV>(live, nl, k, a, a_cs, b + j, ldb, c + j, ldc);
  for (; j < n; j += V::W) column_block_rows<1>(live, nl, k, a, a_cs, b + j, ldb, c + j, ldc);
  return rows_finite(live, nl, n, c, ldc);
}

void gemm_epilogue(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
                   float* c, int ldc, const Epilogue& e, bool sparse_a) {
  if (sparse_a && a_cs == 1 && n % V::W == 0 && k > 0 && k <= kSparseMaxK &&
      all_finite(k, n, b, ldb))
    return gemm_sparse_a(m, n, k, a, a_rs, b, ldb, c, ldc, e);
  if (sparse_a && a_rs == 1 && !e.bias && !e.relu && !e.mask && !e.dot_w && k > 0 &&
      m <= kSparseMaxM && n % V::W == 0 && gemm_zero_rows(m, n, k, a, a_cs, b, ldb, c, ldc))
    return;
  int j = 0;
  for (; j + V::NV * V::W <= n; j += V::NV * V::W)
    column_block<V::NV>(m, k, a, a_rs, a_cs, b + j, ldb, c + j, ldc, e.at(j));
  for (; j + V::W <= n; j += V::W)
    column_block<1>(m, k, a, a_rs, a_cs, b + j, ldb, c + j, ldc, e.at(j));
  // Columns left over (fewer than W): scalar, eight rows at a time so that eight chains of
  // fused multiply-adds overlap; each element's order is the vector path's.
  for (; j < n; ++j) {
    int i = 0;
    float db = 0.0f;
    auto finish = [&](float s, int row) {
      if (e.mask) {
        s = e.mask[static_cast<int64_t>(row) * e.ldm + j] > 0.0f ? s : 0.0f;
        db = db + s;
      } else {
        if (e.bias) s = s + e.bias[j];
        if (e.relu) s = s > 0.0f ? s : 0.0f;
      }
      c[row * ldc + j] = s;
      if (e.dot_w) {
        float& lane = e.lanes[row * 16 + (e.col + j) % 16];
        lane = __builtin_fmaf(s, e.dot_w[j], lane);
      }
    };
    for (; i + 8 <= m; i += 8) {
      float s[8] = {};
      for (int kk = 0; kk < k; ++kk) {
        const float bk = b[static_cast<int64_t>(kk) * ldb + j];
#pragma GCC unroll 8
        for (int r = 0; r < 8; ++r) s[r] = __builtin_fmaf(a[(i + r) * a_rs + kk * a_cs], bk, s[r]);
      }
      for (int r = 0; r < 8; ++r) finish(s[r], i + r);
    }
    for (; i < m; ++i) {
      float s = 0.0f;
      for (int kk = 0; kk < k; ++kk)
        s = __builtin_fmaf(a[i * a_rs + kk * a_cs], b[static_cast<int64_t>(kk) * ldb + j], s);
      finish(s, i);
    }
    if (e.db) e.db[j] = db;
  }
}

void gemm(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
          float* c, int ldc, const float* bias, bool relu, bool sparse_a) {
  Epilogue e;
  e.bias = bias;
  e.relu = relu;
  gemm_epilogue(m, n, k, a, a_rs, a_cs, b, ldb, c, ldc, e, sparse_a);
}

void gemm_dot(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b, int ldb,
              float* c, int ldc, const float* bias, const float* w, float* lanes, bool sparse_a) {
  // The vector epilogue starts each row's lanes from zero where it first writes them (a
  // column < 16); only a scalar column tail (n % W) or n < 16 reads lanes it did not write.
  if (n % V::W != 0 || n < 16)
    for (int i = 0; i < m * 16; ++i) lanes[i] = 0.0f;
  Epilogue e;
  e.bias = bias;
  e.relu = true;
  e.dot_w = w;
  e.lanes = lanes;
  gemm_epilogue(m, n, k, a, a_rs, a_cs, b, ldb, c, ldc, e, sparse_a);
}

void gemm_relu_back(int m, int n, int k, const float* a, int a_rs, int a_cs, const float* b,
                    int ldb, float* c, int ldc, const float* y, float* db, bool sparse_a) {
  Epilogue e;
  e.mask = y;
  e.ldm = ldc;
  e.db = db;
  gemm_epilogue(m, n, k, a, a_rs, a_cs, b, ldb, c, ldc, e, sparse_a);
}

// Row i's 16 lanes: lane l sums x[i, k] w[k] over k = l, l + 16, ... (fused, from zero).
inline void dot_lanes(int k, const float* xi, const float* w, float* s) {
  constexpr int kLanes = 16, kVecs = kLanes / V::W;
  typename V::T acc[kVecs];
#pragma GCC unroll 16
  for (int v = 0; v < kVecs; ++v) acc[v] = V::zero();
  int kk = 0;
  for (; kk + kLanes <= k; kk += kLanes)
#pragma GCC unroll 16
    for (int v = 0; v < kVecs; ++v)
      acc[v] = V::fma(V::load(xi + kk + v * V::W), V::load(w + kk + v * V::W), acc[v]);
#pragma GCC unroll 16
  for (int v = 0; v < kVecs; ++v) V::store(s + v * V::W, acc[v]);
  for (int t = 0; kk + t < k; ++t) s[t] = __builtin_fmaf(xi[kk + t], w[kk + t], s[t]);
}

// 16 rows at once where V has a 16-lane register and the tree across rows (V::row_tree16):
// the lanes' fused chains of 16 rows overlap, and the tree's adds (the same pairs as below)
// run 16 rows to an instruction instead of one.
template <class VV>
inline int dot_rows16(int n, int k, const float* x, const float* w, float bias, float* y) {
  int i = 0;
  if constexpr (VV::kRowTree) {
    float s[16 * 16];
    for (; i + 16 <= n; i += 16) {
      for (int r = 0; r < 16; ++r) dot_lanes(k, x + static_cast<int64_t>(i + r) * k, w, s + 16 * r);
      VV::row_tree16(s, bias, y + i);
    }
  }
  return i;
}

// The tree of one row's 16 lanes, + bias.
inline float lane_tree1(const float* lanes, float bias) {
  float s[16];
  for (int l = 0; l < 16; ++l) s[l] = lanes[l];
  for (int h = 8; h >= 1; h /= 2)
    for (int l = 0; l < h; ++l) s[l] = s[l] + s[l + h];
  return s[0] + bias;
}

void dot_rows(int n, int k, const float* x, const float* w, float bias, float* y) {
  for (int i = dot_rows16<V>(n, k, x, w, bias, y); i < n; ++i) {
    float s[16];
    dot_lanes(k, x + static_cast<int64_t>(i) * k, w, s);
    y[i] = lane_tree1(s, bias);
  }
}

template <class VV>
inline void lane_tree_t(int n, const float* lanes, float bias, float* y) {
  int i = 0;
  if constexpr (VV::kRowTree)
    for (; i + 16 <= n; i += 16) VV::row_tree16(lanes + 16 * i, bias, y + i);
  for (; i < n; ++i) y[i] = lane_tree1(lanes + 16 * i, bias);
}
void lane_tree(int n, const float* lanes, float bias, float* y) {
  lane_tree_t<V>(n, lanes, bias, y);
}

void adam(int64_t n, float* p, const float* g, float* m, float* v, float b1, float b2,
          float step_size, float inv_bc2, float eps) {
  const typename V::T vb1 = V::bcast(b1), vb2 = V::bcast(b2), c1 = V::bcast(1.0f - b1),
                      c2 = V::bcast(1.0f - b2), vs = V::bcast(step_size), vbc = V::bcast(inv_bc2),
                      ve = V::bcast(eps);
  int64_t i = 0;
  for (; i + V::W <= n; i += V::W) {
    const typename V::T gi = V::load(g + i);
    const typename V::T mi = V::add(V::mul(vb1, V::load(m + i)), V::mul(c1, gi));
    const typename V::T vi = V::add(V::mul(vb2, V::load(v + i)), V::mul(c2, V::mul(gi, gi)));
    V::store(m + i, mi);
    V::store(v + i, vi);
    const typename V::T denom = V::add(V::mul(V::sqrt(vi), vbc), ve);
    V::store(p + i, V::sub(V::load(p + i), V::div(V::mul(vs, mi), denom)));
  }
  for (; i < n; ++i) {
    m[i] = b1 * m[i] + (1.0f - b1) * g[i];
    v[i] = b2 * v[i] + (1.0f - b2) * (g[i] * g[i]);
    p[i] -= step_size * m[i] / (__builtin_sqrtf(v[i]) * inv_bc2 + eps);
  }
}

void polyak(int64_t n, float* t, const float* o, float keep, float tau) {
  const typename V::T vk = V::bcast(keep), vt = V::bcast(tau);
  int64_t i = 0;
  for (; i + V::W <= n; i += V::W)
    V::store(t + i, V::add(V::mul(vk, V::load(t + i)), V::mul(vt, V::load(o + i))));
  for (; i < n; ++i) t[i] = keep * t[i] + tau * o[i];
}

// dst (cols x rows) = src (rows x cols)^T: 16 x 16 blocks in registers where V has them.
template <class VV>
inline void transpose_t(int rows, int cols, const float* src, float* dst) {
  int r16 = 0, c16 = 0;
  if constexpr (VV::kTranspose16) {
    r16 = rows - rows % 16;
    c16 = cols - cols % 16;
    for (int r = 0; r < r16; r += 16)
      for (int c = 0; c < c16; c += 16)
        VV::transpose16(src + static_cast<int64_t>(r) * cols + c, cols,
                        dst + static_cast<int64_t>(c) * rows + r, rows);
  }
  for (int r = 0; r < rows; ++r)
    for (int c = r < r16 ? c16 : 0; c < cols; ++c)
      dst[static_cast<int64_t>(c) * rows + r] = src[static_cast<int64_t>(r) * cols + c];
}
void transpose(int rows, int cols, const float* src, float* dst) {
  transpose_t<V>(rows, cols, src, dst);
}

// ---- tanh: glibc 2.36's tanhf, operation for operation (sysdeps/ieee754/flt-32/s_tanhf.c and
// s_expm1f.c, fdlibm's algorithm; Debian 12's libm has this one only, no FMA variant), so the
// actor's outputs keep the bits std::tanh gave them. Every lane computes every branch of the
// scalar code and keeps its own (V::select); the thresholds on the bits of |x| are compares
// of |x| with the floats of those bits (the same order for non-negative floats). This file is
// built without contraction (simd.cpp): each a * b + c rounds twice, as in glibc's SSE code.
// V adds: M (a mask), lt, le, eq (ordered), and_mask, or_mask, select, abs, xor_sign, trunc,
// add_exponent (simd.cpp).

constexpr float bits_f(uint32_t b) { return __builtin_bit_cast(float, b); }

// expm1f(x) for the x tanhf passes it, x in [2, 44) or (-2, -2^-54]: there glibc's first
// filter (x < -27 ln2, |x| >= 88.7, not finite) never fires, and the reduction's k is 0, -1,
// -2, -3 or 3 .. 63, never 1 or 2 (their branches are left out).
inline typename V::T expm1f_for_tanh(typename V::T x) {
  using T = typename V::T;
  using M = typename V::M;
  const T one = V::bcast(1.0f), half = V::bcast(0.5f), ax = V::abs(x);
  // x = k ln2 + r. |x| <= ln2 / 2 (hx <= 0x3eb17218): k = 0; below 3 ln2 / 2 (hx <
  // 0x3f851592, here x < 0 only): k = -1 with hi = x + ln2_hi, lo = -ln2_lo, which are the
  // general formulas' x - (-1) ln2_hi and (-1) ln2_lo; else k = (int)(invln2 x +- 0.5). With
  // k = 0 they give r = x (glibc skips them; its k = 0 result does not read c).
  T k = V::trunc(V::add(V::mul(V::bcast(bits_f(0x3fb8aa3b)), x),
                        V::select(V::lt(x, V::zero()), V::bcast(-0.5f), half)));
  k = V::select(V::lt(ax, V::bcast(bits_f(0x3f851592))), V::bcast(-1.0f), k);
  k = V::select(V::le(ax, V::bcast(bits_f(0x3eb17218))), V::zero(), k);
  const T hi = V::sub(x, V::mul(k, V::bcast(bits_f(0x3f317180))));  // ln2_hi: k ln2_hi is exact
  const T lo = V::mul(k, V::bcast(bits_f(0x3717f7d1)));             // ln2_lo
  const T r = V::sub(hi, lo);
  const T c = V::sub(V::sub(hi, r), lo);
  // r in the primary range: Q1 .. Q5 by Horner.
  const T hfx = V::mul(half, r), hxs = V::mul(r, hfx);
  T r1 = V::add(V::bcast(bits_f(0x36867e54)), V::mul(hxs, V::bcast(bits_f(0xb457edbb))));
  r1 = V::add(V::bcast(bits_f(0xb8a670cd)), V::mul(hxs, r1));
  r1 = V::add(V::bcast(bits_f(0x3ad00d01)), V::mul(hxs, r1));
  r1 = V::add(V::bcast(bits_f(0xbd088889)), V::mul(hxs, r1));
  r1 = V::add(one, V::mul(hxs, r1));
  const T t = V::sub(V::bcast(3.0f), V::mul(r1, hfx));
  T e = V::mul(hxs, V::div(V::sub(r1, t), V::sub(V::bcast(6.0f), V::mul(r, t))));
  const T y_k0 = V::sub(r, V::sub(V::mul(r, e), hxs));
  e = V::sub(V::sub(V::mul(r, V::sub(e, c)), c), hxs);
  const T y_km1 = V::sub(V::mul(half, V::sub(r, e)), half);
  // k = 3 .. 22: y = (1 - 2^-k) - (e - r) (1 - 2^-k is exact: glibc's bits 0x3f800000 -
  // (0x1000000 >> k)); 23 .. 56: y = (r - (e + 2^-k)) + 1; -2, -3, 57 .. 63: y = 1 - (e - r).
  // Then 2^k y by an add to its exponent, and for the last group - 1.
  const T p = V::add_exponent(one, V::sub(V::zero(), k));  // 2^-k: bits (0x7f - k) << 23
  const M far = V::or_mask(V::le(k, V::bcast(-2.0f)), V::lt(V::bcast(56.0f), k));
  T y = V::sub(V::sub(one, p), V::sub(e, r));
  y = V::select(V::le(V::bcast(23.0f), k), V::add(V::sub(r, V::add(e, p)), one), y);
  y = V::select(far, V::sub(one, V::sub(e, r)), y);
  y = V::add_exponent(y, k);
  y = V::select(far, V::sub(y, one), y);
  y = V::select(V::eq(k, V::bcast(-1.0f)), y_km1, y);
  y = V::select(V::eq(k, V::zero()), y_k0, y);
  return V::select(V::lt(ax, V::bcast(bits_f(0x33000000))), x, y);  // |x| < 2^-25: x
}

inline typename V::T tanhf_glibc(typename V::T x) {
  using T = typename V::T;
  using M = typename V::M;
  const T one = V::bcast(1.0f), two = V::bcast(2.0f), ax = V::abs(x);
  const T tiny = V::bcast(bits_f(0x24000000));  // 2^-55
  // 2^-55 <= |x| < 22 (false for a NaN): the branches through expm1f. The other lanes pass
  // it 1, an argument of its domain, and take their own result below.
  const M through_expm1 = V::and_mask(V::le(tiny, ax), V::lt(ax, V::bcast(22.0f)));
  const M below1 = V::lt(ax, one);
  const T a = V::select(through_expm1, ax, one);
  // |x| >= 1: t = expm1f(2 |x|), z = 1 - 2 / (t + 2); below: t = expm1f(-2 |x|), z = -t / (t + 2).
  const T t = expm1f_for_tanh(V::mul(V::select(below1, V::bcast(-2.0f), two), a));
  const T q = V::div(V::select(below1, V::xor_sign(t, V::bcast(-0.0f)), two), V::add(t, two));
  T z = V::select(below1, q, V::sub(one, q));
  z = V::select(through_expm1, z, one);  // |x| >= 22, +-inf too (1 / x + 1): 1 - 1e-30 is 1
  z = V::xor_sign(z, x);
  // |x| < 2^-55: x (1 + x), which is x; +-0 too (glibc returns x: the same bits).
  z = V::select(V::lt(ax, tiny), V::mul(x, V::add(one, x)), z);
  return V::select(V::eq(x, x), z, V::add(x, x));  // NaN: 1 / x +- 1 is x quieted, as x + x is
}

void tanh_n(int64_t n, const float* x, float* y) {
  int64_t i = 0;
  for (; i + V::W <= n; i += V::W) V::store(y + i, tanhf_glibc(V::load(x + i)));
  if (i < n) {  // the last n % W through one vector: the same operations on each
    float buf[V::W] = {};
    std::copy(x + i, x + n, buf);
    V::store(buf, tanhf_glibc(V::load(buf)));
    std::copy(buf, buf + (n - i), y + i);
  }
}

// e^x for x <= 88 (Cephes' expf: x = k ln2 + r, |r| <= ln2 / 2, a degree-7 polynomial in r,
// then 2^k by an add to the exponent); 0 below -87.3 (where e^x is a denormal).
inline typename V::T exp_v(typename V::T x) {
  using T = typename V::T;
  const T k = V::trunc(V::add(V::mul(V::bcast(1.44269504088896341f), x),
                              V::select(V::lt(x, V::zero()), V::bcast(-0.5f), V::bcast(0.5f))));
  const T r =
      V::sub(V::sub(x, V::mul(k, V::bcast(0.693359375f))), V::mul(k, V::bcast(-2.12194440e-4f)));
  T p = V::bcast(1.9875691500e-4f);
  p = V::add(V::mul(p, r), V::bcast(1.3981999507e-3f));
  p = V::add(V::mul(p, r), V::bcast(8.3334519073e-3f));
  p = V::add(V::mul(p, r), V::bcast(4.1665795894e-2f));
  p = V::add(V::mul(p, r), V::bcast(1.6666665459e-1f));
  p = V::add(V::mul(p, r), V::bcast(5.0000001201e-1f));
  const T y = V::add(V::add(V::mul(V::mul(p, r), r), r), V::bcast(1.0f));
  return V::select(V::lt(x, V::bcast(-87.3f)), V::zero(), V::add_exponent(y, k));
}

// log(1 + w) for w in [0, 1]: 2 atanh(s), s = w / (2 + w) in [0, 1/3], by its series to s^17
// (the next term is below 2^-30 of the sum).
inline typename V::T log1p_unit(typename V::T w) {
  using T = typename V::T;
  const T s = V::div(w, V::add(V::bcast(2.0f), w)), s2 = V::mul(s, s);
  T p = V::bcast(1.0f / 17);
  for (float d : {15.0f, 13.0f, 11.0f, 9.0f, 7.0f, 5.0f, 3.0f})
    p = V::add(V::mul(p, s2), V::bcast(1.0f / d));
  p = V::add(V::mul(p, s2), V::bcast(1.0f));
  return V::mul(V::mul(V::bcast(2.0f), s), p);
}

// SAC's squashed Gaussian on W rows (agents/sac_nets.h has the formulas).
inline void squash_v(const float* mu, const float* s, const float* eps, float* t, float* sigma,
                     float* a, float* log_prob) {
  using T = typename V::T;
  const T e = V::load(eps);
  const T th = tanhf_glibc(V::load(s));
  const T log_std = V::add(V::bcast(kSquashLogStdMin),
                           V::mul(V::bcast(kSquashHalfRange), V::add(th, V::bcast(1.0f))));
  const T sd = exp_v(log_std);
  const T z = V::add(V::load(mu), V::mul(sd, e));
  // softplus(-2 z) = max(-2 z, 0) + log(1 + e^-|2 z|)
  const T z2 = V::mul(V::bcast(-2.0f), z);
  const T sp = V::add(V::max0(z2), log1p_unit(exp_v(V::sub(V::zero(), V::abs(z2)))));
  const T lp =
      V::sub(V::sub(V::sub(V::mul(V::mul(V::bcast(-0.5f), e), e), log_std),
                    V::bcast(0.918938533204672742f)),  // log(2 pi) / 2
             V::mul(V::bcast(2.0f), V::sub(V::sub(V::bcast(0.693147180559945309f), z), sp)));
  V::store(t, th);
  V::store(sigma, sd);
  V::store(a, tanhf_glibc(z));
  V::store(log_prob, lp);
}

void squash_n(int n, const float* mu, const float* s, const float* eps, float* t, float* sigma,
              float* a, float* log_prob) {
  int i = 0;
  for (; i + V::W <= n; i += V::W)
    squash_v(mu + i, s + i, eps + i, t + i, sigma + i, a + i, log_prob + i);
  if (i < n) {  // the last n % W through one vector: the same operations on each
    float in[3][V::W] = {}, out[4][V::W];
    std::copy(mu + i, mu + n, in[0]);
    std::copy(s + i, s + n, in[1]);
    std::copy(eps + i, eps + n, in[2]);
    squash_v(in[0], in[1], in[2], out[0], out[1], out[2], out[3]);
    const int left = n - i;
    std::copy(out[0], out[0] + left, t + i);
    std::copy(out[1], out[1] + left, sigma + i);
    std::copy(out[2], out[2] + left, a + i);
    std::copy(out[3], out[3] + left, log_prob + i);
  }
}

// ---- Batch renormalisation's per-feature passes (agents/fast/batch_renorm_kernel.h): plain
// loops over the rows, each feature's sum in row order, features side by side, which the
// compiler vectorises with this compilation's vectors. Element by element the same IEEE
// operations in every compilation (no contraction, no reassociation), so the same bits.

// The widths the networks have (64: a hidden layer; 4 and 5: the valve's observation and the
// critic's [x, u]) get their own loops, whose sums the compiler keeps in registers for the
// whole batch (with a run-time width they go through memory every row, a store and a load in
// each sum's chain). The same operations in the same order: the same bits.
#define VALVERL_BRN_WIDTHS(CALL, f, ...) \
  switch (f) {                           \
    case 64:                             \
      return CALL<64>(__VA_ARGS__);      \
    case 5:                              \
      return CALL<5>(__VA_ARGS__);       \
    case 4:                              \
      return CALL<4>(__VA_ARGS__);       \
    default:                             \
      break;                             \
  }

template <int F>
inline void col_sums_f(int n, const float* __restrict x, double* __restrict sum) {
  double s[F];
  for (int j = 0; j < F; ++j) s[j] = 0.0;
  for (int i = 0; i < n; ++i, x += F)
    for (int j = 0; j < F; ++j) s[j] += x[j];
  for (int j = 0; j < F; ++j) sum[j] = s[j];
}

// sum[j] = sum_i x[i, j] (double, from 0, i in order), j < f.
void col_sums(int n, int f, const float* __restrict x, double* __restrict sum) {
  VALVERL_BRN_WIDTHS(col_sums_f, f, n, x, sum)
  for (int j = 0; j < f; ++j) sum[j] = 0.0;
  for (int i = 0; i < n; ++i, x += f)
    for (int j = 0; j < f; ++j) sum[j] += x[j];
}

template <int F>
inline void col_sq_dev_f(int n, const float* __restrict x, const double* __restrict mean,
                         double* __restrict sq) {
  double s[F], m[F];
  for (int j = 0; j < F; ++j) s[j] = 0.0, m[j] = mean[j];
  for (int i = 0; i < n; ++i, x += F)
    for (int j = 0; j < F; ++j) {
      const double e = x[j] - m[j];
      s[j] += e * e;
    }
  for (int j = 0; j < F; ++j) sq[j] = s[j];
}

// sq[j] = sum_i (x[i, j] - mean[j])^2 (double, from 0, i in order).
void col_sq_dev(int n, int f, const float* __restrict x, const double* __restrict mean,
                double* __restrict sq) {
  VALVERL_BRN_WIDTHS(col_sq_dev_f, f, n, x, mean, sq)
  for (int j = 0; j < f; ++j) sq[j] = 0.0;
  for (int i = 0; i < n; ++i, x += f)
    for (int j = 0; j < f; ++j) {
      const double e = x[j] - mean[j];
      sq[j] += e * e;
    }
}

// y[i, j] = a[j] x[i, j] + c[j] (float: a multiply, then an add).
template <int F>
inline void affine_rows_f(int n, const float* __restrict x, const float* __restrict a,
                          const float* __restrict c, float* __restrict y) {
  float ra[F], rc[F];
  for (int j = 0; j < F; ++j) ra[j] = a[j], rc[j] = c[j];
  for (int i = 0; i < n; ++i, x += F, y += F)
    for (int j = 0; j < F; ++j) y[j] = ra[j] * x[j] + rc[j];
}

void affine_rows(int n, int f, const float* __restrict x, const float* __restrict a,
                 const float* __restrict c, float* __restrict y) {
  VALVERL_BRN_WIDTHS(affine_rows_f, f, n, x, a, c, y)
  for (int i = 0; i < n; ++i, x += f, y += f)
    for (int j = 0; j < f; ++j) y[j] = a[j] * x[j] + c[j];
}

// For j in [from, f): sg[j] = sum_i g[i, j] and sgx[j] = sum_i g[i, j] x[i, j] (double, from 0,
// i in order).
template <int F>
inline void col_sums_gx_f(int n, const float* __restrict g, const float* __restrict x,
                          double* __restrict sg, double* __restrict sgx) {
  double a[F], b[F];
  for (int j = 0; j < F; ++j) a[j] = b[j] = 0.0;
  for (int i = 0; i < n; ++i, g += F, x += F)
    for (int j = 0; j < F; ++j) {
      a[j] += g[j];
      b[j] += double{g[j]} * x[j];
    }
  for (int j = 0; j < F; ++j) sg[j] = a[j], sgx[j] = b[j];
}

void col_sums_gx(int n, int f, int from, const float* __restrict g, const float* __restrict x,
                 double* __restrict sg, double* __restrict sgx) {
  if (from == 0) {
    VALVERL_BRN_WIDTHS(col_sums_gx_f, f, n, g, x, sg, sgx)
  }
  for (int j = from; j < f; ++j) sg[j] = sgx[j] = 0.0;
  for (int i = 0; i < n; ++i, g += f, x += f)
    for (int j = from; j < f; ++j) {
      sg[j] += g[j];
      sgx[j] += double{g[j]} * x[j];
    }
}

// affine_back_t at a width known here, its coefficients and bias sums in registers.
template <int F, bool kBatch, bool kMask, bool kDb>
inline void affine_back_f(int n, const float* __restrict g, const float* __restrict x,
                          const float* __restrict ca, const float* __restrict cb,
                          const float* __restrict cc, const float* __restrict mask,
                          float* __restrict dx, float* __restrict db) {
  float a[F], b[F], c[F], s[F];
  for (int j = 0; j < F; ++j) {
    a[j] = ca[j];
    b[j] = kBatch ? cb[j] : 0.0f;
    c[j] = kBatch ? cc[j] : 0.0f;
    s[j] = 0.0f;
  }
  for (int i = 0; i < n; ++i, g += F, x += F, mask += kMask ? F : 0, dx += F)
    for (int j = 0; j < F; ++j) {
      float v = a[j] * g[j];
      if constexpr (kBatch) v = v + (b[j] * x[j] + c[j]);
      if constexpr (kMask) {
        const uint32_t keep = 0u - static_cast<uint32_t>(mask[j] > 0.0f);
        v = __builtin_bit_cast(float, __builtin_bit_cast(uint32_t, v) & keep);
      }
      if constexpr (kDb) s[j] = s[j] + v;
      dx[j] = v;
    }
  if constexpr (kDb)
    for (int j = 0; j < F; ++j) db[j] = s[j];
}

template <bool kBatch, bool kMask, bool kDb>
inline void affine_back_t(int n, int f, int from, const float* __restrict g,
                          const float* __restrict x, const float* __restrict ca,
                          const float* __restrict cb, const float* __restrict cc,
                          const float* __restrict mask, float* __restrict dx,
                          float* __restrict db) {
  if (from == 0 && f == 64)
    return affine_back_f<64, kBatch, kMask, kDb>(n, g, x, ca, cb, cc, mask, dx, db);
  if constexpr (kDb)
    for (int j = from; j < f; ++j) db[j] = 0.0f;
  for (int i = 0; i < n; ++i) {
    const int64_t o = static_cast<int64_t>(i) * f;
    for (int j = from; j < f; ++j) {
      float v = ca[j] * g[o + j];
      if constexpr (kBatch) v = v + (cb[j] * x[o + j] + cc[j]);
      if constexpr (kMask) {  // mask > 0 ? v : +0, without a branch (it would mispredict)
        const uint32_t keep = 0u - static_cast<uint32_t>(mask[o + j] > 0.0f);
        v = __builtin_bit_cast(float, __builtin_bit_cast(uint32_t, v) & keep);
      }
      if constexpr (kDb) db[j] = db[j] + v;
      dx[o + j] = v;
    }
  }
}

// dx[i, j] = ca[j] g[i, j] (+ (cb[j] x[i, j] + cc[j]) if cb), j in [from, f); then, with a
// mask (the ReLU output below, same shape), dx = mask > 0 ? dx : 0 and, with db, db[j] = sum_i
// dx[i, j] (float, from 0, i in order): the ReLU's backward and the bias gradient of the layer
// below in the same pass.
void affine_back(int n, int f, int from, const float* g, const float* x, const float* ca,
                 const float* cb, const float* cc, const float* mask, float* dx, float* db) {
  if (cb) {
    if (mask && db)
      return affine_back_t<true, true, true>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
    if (mask) return affine_back_t<true, true, false>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
    return affine_back_t<true, false, false>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
  }
  if (mask && db)
    return affine_back_t<false, true, true>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
  if (mask) return affine_back_t<false, true, false>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
  affine_back_t<false, false, false>(n, f, from, g, x, ca, cb, cc, mask, dx, db);
}

// 12 independent chains of vector fused multiply-adds, `iters` steps each: enough chains in
// flight to fill two FMA units of latency up to 6 cycles, so the loop runs at the core's FMA
// peak for this ISA (the floor of `valverl bench train`, study/throughput.h). Without
// -ffast-math the compiler must round every step, so it cannot fold a chain.
float fma_loop(int64_t iters) {
  using T = typename V::T;
  T acc[12];
  for (int c = 0; c < 12; ++c) acc[c] = V::bcast(1.0f + 1e-3f * c);
  const T mul = V::bcast(0.999999f), add = V::bcast(1e-7f);
  for (int64_t i = 0; i < iters; ++i) {
#pragma GCC unroll 12
    for (int c = 0; c < 12; ++c) acc[c] = V::fma(acc[c], mul, add);
  }
  float out[V::W];
  T sum = acc[0];
  for (int c = 1; c < 12; ++c) sum = V::add(sum, acc[c]);
  V::store(out, sum);
  return out[0];
}

const Kernels table{&gemm,        &gemm_relu_back, &gemm_dot,    &dot_rows, &lane_tree, &adam,
                    &polyak,      &transpose,      &tanh_n,      &squash_n, &col_sums,  &col_sq_dev,
                    &affine_rows, &col_sums_gx,    &affine_back, &fma_loop, V::W};
