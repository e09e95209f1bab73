// The portable vector type of the native kernels: GCC/Clang generic vectors
// (__attribute__((vector_size))), which the compiler lowers to the target's own (NEON on
// AArch64, SSE/AVX on x86). The AVX2 path's shape (8 lanes, 4 x 16 tiles) and its operations
// lane by lane, so simd_impl.inc computes every element in the AVX2 path's order and these
// kernels give its bits (simd.h). simd.cpp includes this file inside a namespace, then
// simd_impl.inc.
struct V {
  using T = float __attribute__((vector_size(32)));
  using I = int32_t __attribute__((vector_size(32)));
  using M = I;  // all bits set where true
  static constexpr int W = 8, R = 4, NV = 2;
  static T zero() { return T{}; }
  static T load(const float* p) {
    T v;
    __builtin_memcpy(&v, p, sizeof v);
    return v;
  }
  static void store(float* p, T v) { __builtin_memcpy(p, &v, sizeof v); }
  static T bcast(float x) { return T{x, x, x, x, x, x, x, x}; }
  static T add(T a, T b) { return a + b; }
  static T sub(T a, T b) { return a - b; }
  static T mul(T a, T b) { return a * b; }
  static T div(T a, T b) { return a / b; }
  static T sqrt(T a) {
    for (int l = 0; l < W; ++l) a[l] = __builtin_sqrtf(a[l]);
    return a;
  }
  // One rounding per lane, as _mm256_fmadd_ps (the compiler's vector FMA where the target has
  // one: fmla on AArch64, vfmadd with FMA on x86).
  static T fma(T a, T b, T c) {
    T r;
    for (int l = 0; l < W; ++l) r[l] = __builtin_fmaf(a[l], b[l], c[l]);
    return r;
  }
  static I bits(T a) { return (I)a; }  // a vector cast: the same bits
  static T floats(I a) { return (T)a; }
  // max(a, 0) as _mm256_max_ps(a, 0): 0 where a is not above it (NaN and -0 included).
  static T max0(T a) { return floats(bits(a) & (a > zero())); }
  static T mask_gt0(T d, T y) { return floats(bits(d) & (y > zero())); }
  // s with all bits set where x is non-zero (NaN included: != is unordered).
  static T nonzero_or(T s, T x) { return floats(bits(s) | (x != zero())); }
  static M lt(T a, T b) { return a < b; }  // ordered: false for a NaN
  static M le(T a, T b) { return a <= b; }
  static M eq(T a, T b) { return a == b; }
  static M and_mask(M a, M b) { return a & b; }
  static M or_mask(M a, M b) { return a | b; }
  static T select(M m, T a, T b) { return floats((bits(a) & m) | (bits(b) & ~m)); }
  static T abs(T a) { return floats(bits(a) & 0x7fffffff); }
  static T xor_sign(T a, T s) { return floats(bits(a) ^ (bits(s) & INT32_MIN)); }
  // To an integer toward zero as _mm256_cvttps_epi32: INT32_MIN for a NaN or out of range
  // (C++ leaves that undefined, and AArch64's conversion saturates instead).
  static I to_int(T a) {
    I r;
    for (int l = 0; l < W; ++l)
      r[l] = a[l] > -2147483648.0f && a[l] < 2147483648.0f ? static_cast<int32_t>(a[l]) : INT32_MIN;
    return r;
  }
  static T trunc(T a) { return __builtin_convertvector(to_int(a), T); }
  // The integer k (a float) added to y's exponent field: y's bits + k << 23, no checks.
  static T add_exponent(T y, T k) {
    using U = uint32_t __attribute__((vector_size(32)));
    return floats(bits(y) + (I)((U)to_int(k) << 23));
  }
  static constexpr bool kRowTree = false, kTranspose16 = false, kCompress = false;
};
