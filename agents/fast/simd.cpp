// Three compilations of simd_impl.inc and the run-time choice between them. This file is
// built with -ffp-contract=off (agents/CMakeLists.txt): the compiler must not fuse a
// multiply and an add on its own, or the ISAs would round differently.
#include "agents/fast/simd.h"

// The vector compilations are x86's; elsewhere the plain C++ one is all there is.
#if defined(__x86_64__) || defined(__i386__)
#define VALVERL_SIMD_X86 1
#include <immintrin.h>
#else
#define VALVERL_SIMD_X86 0
#endif

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

// The generic vectors' functions are this file's own: the calling convention GCC warns
// about, for 32-byte vectors without AVX, does not matter.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace valverl::simd {

// The portable path: generic vectors, lowered by the compiler to what the target has.
namespace plain {
#include "agents/fast/simd_generic.inc"
#include "agents/fast/simd_impl.inc"
}  // namespace plain

#if VALVERL_SIMD_X86
// The same source where x86's FMA instruction may be used: baseline x86-64 has none, and its
// lanes' fmaf would be calls into libm. Every x86 CPU with FMA (2012 on) runs it.
#pragma GCC push_options
#pragma GCC target("fma")
namespace plain_fma {
#include "agents/fast/simd_generic.inc"
#include "agents/fast/simd_impl.inc"
}  // namespace plain_fma
#pragma GCC pop_options
#endif

#if VALVERL_SIMD_X86
#pragma GCC push_options
#pragma GCC target("avx2,fma")
namespace avx2 {
// 4 x 16 tiles: 8 accumulators, 2 B vectors and a broadcast in the 16 ymm registers.
struct V {
  using T = __m256;
  static constexpr int W = 8, R = 4, NV = 2;
  static T zero() { return _mm256_setzero_ps(); }
  static T load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, T v) { _mm256_storeu_ps(p, v); }
  static T bcast(float x) { return _mm256_set1_ps(x); }
  static T add(T a, T b) { return _mm256_add_ps(a, b); }
  static T sub(T a, T b) { return _mm256_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm256_mul_ps(a, b); }
  static T div(T a, T b) { return _mm256_div_ps(a, b); }
  static T sqrt(T a) { return _mm256_sqrt_ps(a); }
  static T fma(T a, T b, T c) { return _mm256_fmadd_ps(a, b, c); }
  static T max0(T a) { return _mm256_max_ps(a, _mm256_setzero_ps()); }
  static T mask_gt0(T d, T y) {
    return _mm256_and_ps(d, _mm256_cmp_ps(y, _mm256_setzero_ps(), _CMP_GT_OQ));
  }
  // s where x is zero, else all bits set (NaN: non-zero).
  static T nonzero_or(T s, T x) {
    return _mm256_or_ps(s, _mm256_cmp_ps(x, _mm256_setzero_ps(), _CMP_NEQ_UQ));
  }
  using M = __m256;  // all bits set where true
  static M lt(T a, T b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
  static M le(T a, T b) { return _mm256_cmp_ps(a, b, _CMP_LE_OQ); }
  static M eq(T a, T b) { return _mm256_cmp_ps(a, b, _CMP_EQ_OQ); }
  static M and_mask(M a, M b) { return _mm256_and_ps(a, b); }
  static M or_mask(M a, M b) { return _mm256_or_ps(a, b); }
  static T select(M m, T a, T b) { return _mm256_blendv_ps(b, a, m); }
  static T abs(T a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
  static T xor_sign(T a, T s) { return _mm256_xor_ps(a, _mm256_and_ps(s, _mm256_set1_ps(-0.0f))); }
  static T trunc(T a) { return _mm256_cvtepi32_ps(_mm256_cvttps_epi32(a)); }
  static T add_exponent(T y, T k) {
    return _mm256_castsi256_ps(
        _mm256_add_epi32(_mm256_castps_si256(y), _mm256_slli_epi32(_mm256_cvttps_epi32(k), 23)));
  }
  static constexpr bool kRowTree = false, kTranspose16 = false, kCompress = false;
};
#include "agents/fast/simd_impl.inc"
}  // namespace avx2
#pragma GCC pop_options

#pragma GCC push_options
#pragma GCC target("avx512f,avx2,fma")
// GCC 12's avx512fintrin.h self-initialises its undefined vectors (`__m512 __Y = __Y`),
// which -W(maybe-)uninitialized reports at every use of max, sqrt and the shuffles.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
namespace avx512 {
// 4 x 64 tiles: a whole 64-wide row block in 16 accumulators (of 32 zmm registers).
struct V {
  using T = __m512;
  static constexpr int W = 16, R = 6, NV = 4;
  static T zero() { return _mm512_setzero_ps(); }
  static T load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, T v) { _mm512_storeu_ps(p, v); }
  static T bcast(float x) { return _mm512_set1_ps(x); }
  static T add(T a, T b) { return _mm512_add_ps(a, b); }
  static T sub(T a, T b) { return _mm512_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm512_mul_ps(a, b); }
  static T div(T a, T b) { return _mm512_div_ps(a, b); }
  static T sqrt(T a) { return _mm512_sqrt_ps(a); }
  static T fma(T a, T b, T c) { return _mm512_fmadd_ps(a, b, c); }
  static T max0(T a) { return _mm512_max_ps(a, _mm512_setzero_ps()); }
  static T mask_gt0(T d, T y) {
    return _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(y, _mm512_setzero_ps(), _CMP_GT_OQ), d);
  }
  // s where x is zero, else 1 (NaN: non-zero).
  static T nonzero_or(T s, T x) {
    return _mm512_mask_mov_ps(s, _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_NEQ_UQ),
                              _mm512_set1_ps(1.0f));
  }
  using M = __mmask16;
  static M lt(T a, T b) { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
  static M le(T a, T b) { return _mm512_cmp_ps_mask(a, b, _CMP_LE_OQ); }
  static M eq(T a, T b) { return _mm512_cmp_ps_mask(a, b, _CMP_EQ_OQ); }
  static M and_mask(M a, M b) { return _kand_mask16(a, b); }
  static M or_mask(M a, M b) { return _kor_mask16(a, b); }
  static T select(M m, T a, T b) { return _mm512_mask_blend_ps(m, b, a); }
  static T abs(T a) { return _mm512_abs_ps(a); }
  static T xor_sign(T a, T s) {
    const __m512i sign = _mm512_and_si512(_mm512_castps_si512(s), _mm512_set1_epi32(INT32_MIN));
    return _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a), sign));
  }
  static T trunc(T a) { return _mm512_cvtepi32_ps(_mm512_cvttps_epi32(a)); }
  static T add_exponent(T y, T k) {
    return _mm512_castsi512_ps(
        _mm512_add_epi32(_mm512_castps_si512(y), _mm512_slli_epi32(_mm512_cvttps_epi32(k), 23)));
  }
  // dot_rows' tree (s[l] += s[l + h], h = 8, 4, 2, 1; then + bias) for 16 rows of 16 lanes
  // (row r at s + 16 r), each level one add for all rows: the shuffles pair s[l] with
  // s[l + h] of the same row, so every sum has the operands of the scalar tree.
  static constexpr bool kRowTree = true, kTranspose16 = true, kCompress = true;
  // nonzero_columns' whole vectors: the k at which any of the rows is non-zero (NaN
  // included), packed by one vcompress and stored whole (idx has 16 ints of room past k).
  // Returns the k it got to.
  static int compress_nonzero(int rows, int k, const float* a, int a_rs, int* idx, int* nk) {
    const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    int kk = 0, count = 0;
    for (; kk + 16 <= k; kk += 16) {
      __mmask16 nz = 0;
      for (int r = 0; r < rows; ++r)
        nz |= _mm512_cmp_ps_mask(_mm512_loadu_ps(a + static_cast<int64_t>(r) * a_rs + kk),
                                 _mm512_setzero_ps(), _CMP_NEQ_UQ);
      _mm512_storeu_si512(idx + count, _mm512_maskz_compress_epi32(
                                           nz, _mm512_add_epi32(iota, _mm512_set1_epi32(kk))));
      count += __builtin_popcount(nz);
    }
    *nk = count;
    return kk;
  }
  static void row_tree16(const float* s, float bias, float* y) {
    __m512 h8[8], h4[4], h2[2];
    for (int p = 0; p < 8; ++p) {  // rows 2p, 2p + 1: 8 sums each, one per 256-bit half
      const __m512 a = _mm512_loadu_ps(s + 32 * p), b = _mm512_loadu_ps(s + 32 * p + 16);
      h8[p] = _mm512_add_ps(_mm512_shuffle_f32x4(a, b, _MM_SHUFFLE(1, 0, 1, 0)),
                            _mm512_shuffle_f32x4(a, b, _MM_SHUFFLE(3, 2, 3, 2)));
    }
    for (int q = 0; q < 4; ++q)  // 128-bit lane i: row 4q + i's 4 sums
      h4[q] =
          _mm512_add_ps(_mm512_shuffle_f32x4(h8[2 * q], h8[2 * q + 1], _MM_SHUFFLE(2, 0, 2, 0)),
                        _mm512_shuffle_f32x4(h8[2 * q], h8[2 * q + 1], _MM_SHUFFLE(3, 1, 3, 1)));
    for (int t = 0; t < 2; ++t)  // lane i: rows 8t + i, 8t + 4 + i, two sums each
      h2[t] = _mm512_add_ps(_mm512_shuffle_ps(h4[2 * t], h4[2 * t + 1], _MM_SHUFFLE(1, 0, 1, 0)),
                            _mm512_shuffle_ps(h4[2 * t], h4[2 * t + 1], _MM_SHUFFLE(3, 2, 3, 2)));
    // Lane i: rows i, 4 + i, 8 + i, 12 + i; element 4 i + j is row 4 j + i.
    const __m512 h1 = _mm512_add_ps(_mm512_shuffle_ps(h2[0], h2[1], _MM_SHUFFLE(2, 0, 2, 0)),
                                    _mm512_shuffle_ps(h2[0], h2[1], _MM_SHUFFLE(3, 1, 3, 1)));
    const __m512i rows = _mm512_setr_epi32(0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15);
    _mm512_storeu_ps(y, _mm512_add_ps(_mm512_permutexvar_ps(rows, h1), _mm512_set1_ps(bias)));
  }
  // dst (16 x 16, row stride ldd) = src (16 x 16, row stride lds)^T in registers: 64
  // shuffles for 256 floats, where element by element each one waits for a strided store.
  static void transpose16(const float* src, int lds, float* dst, int ldd) {
    __m512 r[16], t[16], u[16];
    for (int i = 0; i < 16; ++i) r[i] = _mm512_loadu_ps(src + i * lds);
    for (int i = 0; i < 8; ++i) {
      t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
      t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
    }
    // u[4 i + j], 128-bit lane l: column 4 l + j of rows 4 i .. 4 i + 3.
    for (int i = 0; i < 4; ++i) {
      u[4 * i] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(1, 0, 1, 0));
      u[4 * i + 1] = _mm512_shuffle_ps(t[4 * i], t[4 * i + 2], _MM_SHUFFLE(3, 2, 3, 2));
      u[4 * i + 2] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(1, 0, 1, 0));
      u[4 * i + 3] = _mm512_shuffle_ps(t[4 * i + 1], t[4 * i + 3], _MM_SHUFFLE(3, 2, 3, 2));
    }
    for (int j = 0; j < 4; ++j) {
      __m512 a[2], b[2];  // a: columns j, 8 + j; b: 4 + j, 12 + j (rows 8 i .. 8 i + 7)
      for (int i = 0; i < 2; ++i) {
        a[i] = _mm512_shuffle_f32x4(u[8 * i + j], u[8 * i + 4 + j], _MM_SHUFFLE(2, 0, 2, 0));
        b[i] = _mm512_shuffle_f32x4(u[8 * i + j], u[8 * i + 4 + j], _MM_SHUFFLE(3, 1, 3, 1));
      }
      _mm512_storeu_ps(dst + j * ldd, _mm512_shuffle_f32x4(a[0], a[1], _MM_SHUFFLE(2, 0, 2, 0)));
      _mm512_storeu_ps(dst + (8 + j) * ldd,
                       _mm512_shuffle_f32x4(a[0], a[1], _MM_SHUFFLE(3, 1, 3, 1)));
      _mm512_storeu_ps(dst + (4 + j) * ldd,
                       _mm512_shuffle_f32x4(b[0], b[1], _MM_SHUFFLE(2, 0, 2, 0)));
      _mm512_storeu_ps(dst + (12 + j) * ldd,
                       _mm512_shuffle_f32x4(b[0], b[1], _MM_SHUFFLE(3, 1, 3, 1)));
    }
  }
};
#include "agents/fast/simd_impl.inc"
}  // namespace avx512
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif  // VALVERL_SIMD_X86

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::avx512:
      return "avx512";
    case Isa::avx2:
      return "avx2";
    default:
      return "plain";
  }
}

namespace {
bool cpu_runs(Isa isa) {
#if VALVERL_SIMD_X86
  __builtin_cpu_init();
  switch (isa) {
    case Isa::avx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("fma");
    case Isa::avx2:
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    default:
      return true;
  }
#else
  return isa == Isa::plain;
#endif
}
}  // namespace

Isa best_isa() {
  static const Isa chosen = [] {
    if (const char* e = std::getenv("VALVERL_ISA")) {
      for (Isa isa : {Isa::plain, Isa::avx2, Isa::avx512})
        if (std::strcmp(e, isa_name(isa)) == 0) {
          if (!cpu_runs(isa))
            throw std::runtime_error(std::string("VALVERL_ISA=") + e + ": this CPU lacks it");
          return isa;
        }
      throw std::runtime_error(std::string("VALVERL_ISA=") + e +
                               ": not one of plain, avx2, avx512");
    }
    return cpu_runs(Isa::avx512) ? Isa::avx512 : cpu_runs(Isa::avx2) ? Isa::avx2 : Isa::plain;
  }();
  return chosen;
}

const Kernels& kernels(Isa isa) {
  if (!cpu_runs(isa))
    throw std::runtime_error(std::string("simd::kernels: this CPU lacks ") + isa_name(isa));
#if VALVERL_SIMD_X86
  switch (isa) {
    case Isa::avx512:
      return avx512::table;
    case Isa::avx2:
      return avx2::table;
    default:
      return __builtin_cpu_supports("fma") ? plain_fma::table : plain::table;
  }
#else
  return plain::table;
#endif
}

const Kernels& plain_baseline_kernels() { return plain::table; }

const Kernels& kernels() {
  static const Kernels& k = kernels(best_isa());
  return k;
}

}  // namespace valverl::simd
