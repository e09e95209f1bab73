// The native kernels (agents/fast/simd.h): every instruction set this CPU runs computes the
// same bits as the plain C++ one, on shapes with and without vector tails, and the products
// equal a double-precision reference to float rounding.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "agents/fast/simd.h"
#include "core/random.h"

namespace valverl {
namespace {

using simd::Isa;

std::vector<float> normals(Rng& rng, int n) {
  std::vector<float> v(n);
  for (auto& x : v) x = static_cast<float>(rng.normal());
  return v;
}

// The instruction sets this CPU runs besides plain (each one a separate compilation).
std::vector<Isa> vector_isas() {
  std::vector<Isa> out;
  for (Isa isa : {Isa::avx2, Isa::avx512}) try {
      simd::kernels(isa);
      out.push_back(isa);
    } catch (const std::runtime_error&) {
      std::printf("this CPU lacks %s: not compared\n", simd::isa_name(isa));
    }
  return out;
}

struct Shape {
  int m, n, k;
};
// The MLP's products (256 x 64 x 64, the weight gradients, one row) and tails of every
// kind: rows not a multiple of the tiles' 4 or 6, columns not a multiple of 8 or 16, k long
// enough to be split in slices (> 128) with a short last slice, and k = 0.
const Shape kShapes[] = {{256, 64, 64}, {5, 64, 256},  {1, 64, 256},  {256, 5, 64},
                         {7, 100, 13},  {3, 3, 3},     {256, 1, 64},  {33, 40, 1},
                         {64, 64, 256}, {37, 48, 300}, {16, 32, 129}, {4, 20, 0}};

// The ReLU's backward as one scalar pass: dz = y > 0 ? dz : 0 over n x m, db[j] = sum_i
// dz[i, j] from zero, i in order.
void relu_back_reference(int n, int m, float* dz, const float* y, float* db) {
  for (int j = 0; j < m; ++j) db[j] = 0.0f;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      float& d = dz[static_cast<int64_t>(i) * m + j];
      d = y[static_cast<int64_t>(i) * m + j] > 0.0f ? d : 0.0f;
      db[j] = db[j] + d;
    }
}

// The compilations compared with plain: the vector ISAs this CPU runs and plain's baseline
// x86-64 one (its fused multiply-adds through libm).
std::vector<std::pair<std::string, const simd::Kernels*>> other_compilations() {
  std::vector<std::pair<std::string, const simd::Kernels*>> out;
  for (Isa isa : vector_isas()) out.emplace_back(simd::isa_name(isa), &simd::kernels(isa));
  if (&simd::plain_baseline_kernels() != &simd::kernels(Isa::plain))
    out.emplace_back("plain (baseline x86-64)", &simd::plain_baseline_kernels());
  return out;
}

TEST(Simd, EveryIsaComputesTheSameBits) {
  Rng rng(11);
  const simd::Kernels& plain = simd::kernels(Isa::plain);
  for (const auto& [isa_name, vec_kernels] : other_compilations()) {
    const simd::Kernels& vec = *vec_kernels;
    const char* isa = isa_name.c_str();
    for (const Shape s : kShapes)
      for (bool relu : {false, true}) {
        const auto a = normals(rng, s.m * s.k), b = normals(rng, s.k * s.n),
                   bias = normals(rng, s.n);
        std::vector<float> c0(s.m * s.n), c1(s.m * s.n);
        // A read transposed too (a_rs = 1), as the weight gradient reads the activations.
        for (bool trans : {false, true}) {
          const int rs = trans ? 1 : s.k, cs = trans ? s.m : 1;
          plain.gemm(s.m, s.n, s.k, a.data(), rs, cs, b.data(), s.n, c0.data(), s.n,
                     relu ? bias.data() : nullptr, relu, false);
          vec.gemm(s.m, s.n, s.k, a.data(), rs, cs, b.data(), s.n, c1.data(), s.n,
                   relu ? bias.data() : nullptr, relu, false);
          EXPECT_EQ(c0, c1) << isa << " gemm " << s.m << "x" << s.n << "x" << s.k;
        }
        std::vector<float> y0(s.m), y1(s.m);
        plain.dot_rows(s.m, s.k, a.data(), b.data(), 0.25f, y0.data());
        vec.dot_rows(s.m, s.k, a.data(), b.data(), 0.25f, y1.data());
        EXPECT_EQ(y0, y1) << isa << " dot_rows k=" << s.k;
        const auto y = normals(rng, s.m * s.n);
        std::vector<float> db0(s.n);
        // The fused form: the product, then the ReLU's backward on it, in one pass; every
        // ISA's equals plain's unfused product and the scalar backward to the bit.
        std::vector<float> f1(s.m * s.n), fdb1(s.n, 7.0f);
        plain.gemm(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c0.data(), s.n, nullptr, false,
                   false);
        relu_back_reference(s.m, s.n, c0.data(), y.data(), db0.data());
        for (const simd::Kernels* k : {&plain, &vec}) {
          k->gemm_relu_back(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, f1.data(), s.n,
                            y.data(), fdb1.data(), false);
          EXPECT_EQ(c0, f1) << isa << " gemm_relu_back " << s.m << "x" << s.n;
          EXPECT_EQ(db0, fdb1);
        }
        // A last hidden layer and the one-output layer after it begun in its pass: equal to
        // plain's product, then dot_rows on it.
        const auto w2 = normals(rng, s.n);
        std::vector<float> q0(s.m), q1(s.m), lanes(s.m * 16);
        plain.gemm(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c0.data(), s.n, bias.data(),
                   true, false);
        plain.dot_rows(s.m, s.n, c0.data(), w2.data(), -0.5f, q0.data());
        for (const simd::Kernels* k : {&plain, &vec}) {
          k->gemm_dot(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, f1.data(), s.n, bias.data(),
                      w2.data(), lanes.data(), false);
          k->lane_tree(s.m, lanes.data(), -0.5f, q1.data());
          EXPECT_EQ(c0, f1) << isa << " gemm_dot " << s.m << "x" << s.n;
          EXPECT_EQ(q0, q1) << isa << " lane_tree " << s.m << "x" << s.n;
        }
        // Transposes: exact copies, whatever the blocking.
        std::vector<float> t0(s.m * s.n), t1(s.m * s.n);
        vec.transpose(s.m, s.n, y.data(), t1.data());
        for (int i = 0; i < s.m; ++i)
          for (int j = 0; j < s.n; ++j) t0[j * s.m + i] = y[i * s.n + j];
        EXPECT_EQ(t0, t1) << isa << " transpose " << s.m << "x" << s.n;
      }
    for (int n : {1, 17, 9285}) {
      auto p0 = normals(rng, n), p1 = p0, m0 = normals(rng, n), m1 = m0;
      auto v0 = normals(rng, n);
      for (auto& x : v0) x = x * x;
      auto v1 = v0;
      const auto g = normals(rng, n);
      plain.adam(n, p0.data(), g.data(), m0.data(), v0.data(), 0.9f, 0.999f, 1e-3f, 1.2f, 1e-8f);
      vec.adam(n, p1.data(), g.data(), m1.data(), v1.data(), 0.9f, 0.999f, 1e-3f, 1.2f, 1e-8f);
      EXPECT_EQ(p0, p1);
      EXPECT_EQ(m0, m1);
      EXPECT_EQ(v0, v1);
      plain.polyak(n, p0.data(), g.data(), 0.995f, 0.005f);
      vec.polyak(n, p1.data(), g.data(), 0.995f, 0.005f);
      EXPECT_EQ(p0, p1);
    }
  }
}

TEST(Simd, ProductsEqualADoubleReference) {
  Rng rng(12);
  const simd::Kernels& k = simd::kernels();
  std::printf("native kernels on this CPU: %s\n", simd::isa_name(simd::best_isa()));
  for (const Shape s : kShapes) {
    const auto a = normals(rng, s.m * s.k), b = normals(rng, s.k * s.n), bias = normals(rng, s.n);
    std::vector<float> c(s.m * s.n), y(s.m);
    k.gemm(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c.data(), s.n, bias.data(), true, false);
    k.dot_rows(s.m, s.k, a.data(), b.data(), 0.5f, y.data());
    for (int i = 0; i < s.m; ++i) {
      double d = 0.5;
      for (int kk = 0; kk < s.k; ++kk) d += double{a[i * s.k + kk]} * b[kk];
      // Sums of k products of unit normals: error ~ k eps times their magnitudes.
      EXPECT_NEAR(y[i], d, 1e-5 * s.k + 1e-6);
      for (int j = 0; j < s.n; ++j) {
        double r = bias[j];
        for (int kk = 0; kk < s.k; ++kk) r += double{a[i * s.k + kk]} * b[kk * s.n + j];
        EXPECT_NEAR(c[i * s.n + j], std::max(r, 0.0), 1e-5 * s.k + 1e-6);
      }
    }
  }
}

// Bit for bit, NaN included.
bool same_bits(const std::vector<float>& x, const std::vector<float>& y) {
  return x.size() == y.size() && std::memcmp(x.data(), y.data(), sizeof(float) * x.size()) == 0;
}

// A ReLU layer's output as sparse_a meets it: dead units (a column zero in every row), some
// zeros scattered in the live ones, and -0 among them.
std::vector<float> relu_like(Rng& rng, int rows, int cols) {
  auto v = normals(rng, rows * cols);
  std::vector<bool> dead(cols);
  for (int j = 0; j < cols; ++j) dead[j] = rng.uniform() < 0.5;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      float& x = v[static_cast<std::size_t>(i) * cols + j];
      if (dead[j] || rng.uniform() < 0.3) x = rng.uniform() < 0.5 ? 0.0f : -0.0f;
    }
  return v;
}

// sparse_a skips A's zero terms: on every ISA it gives the bits of plain's dense product, for
// the forward (A's rows contiguous), the weight gradient (A read transposed), the ReLU's
// backward and the hidden layer with its one output begun; and where B has an infinity or a
// NaN (a zero times it is NaN, not nothing) the same NaNs.
TEST(Simd, SkippingZerosKeepsTheBits) {
  Rng rng(13);
  const simd::Kernels& plain = simd::kernels(Isa::plain);
  std::vector<const simd::Kernels*> all = {&plain};
  for (Isa isa : vector_isas()) all.push_back(&simd::kernels(isa));
  for (const Shape s : kShapes)
    for (int bad = 0; bad < 3; ++bad) {  // B finite, with an infinity, with a NaN
      const auto bias = normals(rng, s.n), y = normals(rng, s.m * s.n), w2 = normals(rng, s.n);
      auto b = normals(rng, s.k * s.n);
      if (bad && !b.empty()) b[b.size() / 2] = bad == 1 ? INFINITY : NAN;
      const auto a = relu_like(rng, s.m, s.k);   // m x k: rows contiguous
      const auto at = relu_like(rng, s.k, s.m);  // k x m: A read transposed
      for (bool relu : {false, true}) {
        std::vector<float> c0(s.m * s.n), c1(s.m * s.n);
        plain.gemm(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c0.data(), s.n,
                   relu ? bias.data() : nullptr, relu, false);
        for (const simd::Kernels* k : all) {
          k->gemm(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c1.data(), s.n,
                  relu ? bias.data() : nullptr, relu, true);
          EXPECT_TRUE(same_bits(c0, c1)) << "gemm " << s.m << "x" << s.n << "x" << s.k;
        }
        plain.gemm(s.m, s.n, s.k, at.data(), 1, s.m, b.data(), s.n, c0.data(), s.n,
                   relu ? bias.data() : nullptr, relu, false);
        for (const simd::Kernels* k : all) {
          k->gemm(s.m, s.n, s.k, at.data(), 1, s.m, b.data(), s.n, c1.data(), s.n,
                  relu ? bias.data() : nullptr, relu, true);
          EXPECT_TRUE(same_bits(c0, c1)) << "gemm^T " << s.m << "x" << s.n << "x" << s.k;
        }
      }
      std::vector<float> c0(s.m * s.n), c1(s.m * s.n), db0(s.n), db1(s.n);
      plain.gemm_relu_back(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c0.data(), s.n, y.data(),
                           db0.data(), false);
      for (const simd::Kernels* k : all) {
        k->gemm_relu_back(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c1.data(), s.n, y.data(),
                          db1.data(), true);
        EXPECT_TRUE(same_bits(c0, c1)) << "gemm_relu_back " << s.m << "x" << s.n << "x" << s.k;
        EXPECT_TRUE(same_bits(db0, db1));
      }
      std::vector<float> l0(s.m * 16), l1(s.m * 16);
      plain.gemm_dot(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c0.data(), s.n, bias.data(),
                     w2.data(), l0.data(), false);
      for (const simd::Kernels* k : all) {
        k->gemm_dot(s.m, s.n, s.k, a.data(), s.k, 1, b.data(), s.n, c1.data(), s.n, bias.data(),
                    w2.data(), l1.data(), true);
        EXPECT_TRUE(same_bits(c0, c1)) << "gemm_dot " << s.m << "x" << s.n << "x" << s.k;
        EXPECT_TRUE(same_bits(l0, l1));
      }
    }
}

// The weight gradient's product (A read transposed) learns that B is finite from its live
// rows of C; with no live row (every unit dead) it must still see B's infinity or NaN.
TEST(Simd, SkippingZerosWithNoLiveRowStillSeesANonFiniteB) {
  Rng rng(17);
  const simd::Kernels& plain = simd::kernels(Isa::plain);
  for (Isa isa : vector_isas())
    for (float bad : {INFINITY, NAN, 1.0f}) {
      const int m = 64, n = 64, k = 256;
      const std::vector<float> at(static_cast<std::size_t>(k) * m, 0.0f);  // k x m, all dead
      auto b = normals(rng, k * n);
      b[b.size() / 3] = bad;
      std::vector<float> c0(m * n), c1(m * n, 1.0f);
      plain.gemm(m, n, k, at.data(), 1, m, b.data(), n, c0.data(), n, nullptr, false, false);
      simd::kernels(isa).gemm(m, n, k, at.data(), 1, m, b.data(), n, c1.data(), n, nullptr, false,
                              true);
      EXPECT_TRUE(same_bits(c0, c1)) << simd::isa_name(isa) << " b has " << bad;
      EXPECT_EQ(std::isnan(c0[(b.size() / 3) % n]), std::isnan(bad) || std::isinf(bad));
    }
}

float from_bits(uint32_t b) {
  float x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}
uint32_t to_bits(float x) {
  uint32_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

// The branch glibc 2.36's tanhf (s_tanhf.c, s_expm1f.c) takes for x; for |x| in [2^-55, 22),
// by the k of expm1f's reduction of u = +-2 |x| (x = k ln2 + r), which picks its formula.
enum TanhBranch {
  kNan,
  kInf,
  kAbove22,
  kZero,
  kDenormal,
  kTiny,
  kExpm1Tiny,
  kK0,
  kKm1,
  kKm2m3,
  kK3to22,
  kK23to56,
  kK57to63,
  kBranches
};
TanhBranch tanh_branch(float x) {
  const float a = std::fabs(x);
  if (std::isnan(x)) return kNan;
  if (std::isinf(x)) return kInf;
  if (a >= 22.0f) return kAbove22;
  if (a == 0.0f) return kZero;
  if (a < FLT_MIN) return kDenormal;
  if (a < from_bits(0x24000000)) return kTiny;  // 2^-55
  const float u = a < 1.0f ? -2.0f * a : 2.0f * a, au = std::fabs(u);
  if (au < from_bits(0x33000000)) return kExpm1Tiny;  // 2^-25
  if (au <= from_bits(0x3eb17218)) return kK0;        // ln2 / 2
  if (au < from_bits(0x3f851592)) return kKm1;        // 3 ln2 / 2
  const int k = static_cast<int>(1.4426950216f * u + (u < 0.0f ? -0.5f : 0.5f));
  return k == -1 ? kKm1 : k < 0 ? kKm2m3 : k < 23 ? kK3to22 : k <= 56 ? kK23to56 : kK57to63;
}

// The tanh kernel gives std::tanh's bits (glibc's tanhf) on every ISA, in every branch of
// its algorithm: every 1024th float bit pattern, a dense window of ulps around each of the
// branches' edges, uniform values of the whole range of |x| < 22 and the special values.
// (benchmarks/check_tanh compares all 2^32.) On a libc whose tanhf is another algorithm this
// fails: the kernel keeps glibc 2.36's bits, std::tanh (the blas path's) would not have them.
TEST(Simd, TanhHasTheBitsOfGlibc) {
  std::vector<float> x;
  for (uint64_t b = 37; b < (uint64_t{1} << 32); b += 1024) x.push_back(from_bits(uint32_t(b)));
  // The edges as |x|: 2^-55; 2^-26 (|u| = 2^-25); |u| = ln2 / 2, 3 ln2 / 2; k = -2 | -3 (|u|
  // = 2.5 ln2); 1; k = 22 | 23, 56 | 57; 22.
  const double ln2 = std::log(2.0);
  for (double edge : {std::ldexp(1.0, -55), std::ldexp(1.0, -26), ln2 / 4, 0.75 * ln2, 1.25 * ln2,
                      1.0, 11.25 * ln2, 28.25 * ln2, 22.0})
    for (float sign : {1.0f, -1.0f}) {
      const uint32_t mid = to_bits(static_cast<float>(edge));
      for (uint32_t b = mid - 20000; b <= mid + 20000; ++b) x.push_back(sign * from_bits(b));
    }
  Rng rng(14);
  for (int i = 0; i < 1'000'000; ++i) x.push_back(static_cast<float>(rng.uniform(-22.5, 22.5)));
  for (uint32_t b : {0x00000000u, 0x80000000u, 0x00000001u, 0x807fffffu, 0x00400000u, 0x7f7fffffu,
                     0x7f800000u, 0xff800000u, 0x7fc00000u, 0xffc00001u, 0x7f800001u, 0xff812345u})
    x.push_back(from_bits(b));
  x.push_back(0.5f);  // an odd count: the kernels' vector tails too
  ASSERT_NE(x.size() % 16, 0u);
  int count[kBranches] = {};
  for (float v : x) ++count[tanh_branch(v)];
  for (int c = 0; c < kBranches; ++c) EXPECT_GE(count[c], c <= kZero ? 2 : 1000) << "branch " << c;
  std::vector<float> ref(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) ref[i] = std::tanh(x[i]);
  std::vector<Isa> isas = vector_isas();
  isas.push_back(Isa::plain);
  for (Isa isa : isas) {
    std::vector<float> y = x;  // in place, as the forward calls it
    simd::kernels(isa).tanh(static_cast<int64_t>(y.size()), y.data(), y.data());
    int64_t differ = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
      if (to_bits(y[i]) != to_bits(ref[i]) && !(std::isnan(y[i]) && std::isnan(ref[i])) &&
          differ++ < 5)
        ADD_FAILURE() << simd::isa_name(isa) << ": tanh(" << std::hexfloat << x[i] << ") = " << y[i]
                      << ", std::tanh " << ref[i] << " (branch " << tanh_branch(x[i]) << ")";
    EXPECT_EQ(differ, 0) << simd::isa_name(isa) << " of " << x.size();
    for (int n : {1, 5, 17}) {  // short calls (acting: 1 row), in another buffer
      std::vector<float> out(n);
      simd::kernels(isa).tanh(n, x.data() + 1000, out.data());
      EXPECT_TRUE(same_bits(out, std::vector<float>(ref.begin() + 1000, ref.begin() + 1000 + n)));
    }
  }
}

// SAC's squashed Gaussian (simd::Kernels::squash): every ISA the same bits (its exp and log1p
// are the kernels' own), and each output within a few float ulps of the formulas in double,
// over the range training sees (mu, s in [-8, 8], eps in [-5, 5]) and past tanh's saturation.
TEST(Simd, SquashIsTheSameOnEveryIsaAndMatchesDouble) {
  Rng rng(21);
  const int n = 10'001;  // odd: the vector tails too
  std::vector<float> mu(n), s(n), eps(n);
  for (int i = 0; i < n; ++i) {
    const double span = i < 100 ? 40.0 : 8.0;  // the first rows far into saturation
    mu[i] = static_cast<float>(rng.uniform(-span, span));
    s[i] = static_cast<float>(rng.uniform(-span, span));
    eps[i] = static_cast<float>(rng.normal());
  }
  auto all = other_compilations();
  all.emplace_back("plain", &simd::kernels(Isa::plain));
  std::vector<std::vector<float>> first;
  for (const auto& [isa, kernels] : all) {
    std::vector<std::vector<float>> out(4, std::vector<float>(n));
    kernels->squash(n, mu.data(), s.data(), eps.data(), out[0].data(), out[1].data(), out[2].data(),
                    out[3].data());
    if (first.empty()) {
      first = out;
    } else {
      for (int k = 0; k < 4; ++k) EXPECT_TRUE(same_bits(out[k], first[k])) << isa;
    }
  }
  // Each stage against double on the float the stage before gave (the float rounding of the
  // inputs is the formula's, not the kernel's).
  double worst_t = 0, worst_sigma = 0, worst_a = 0, worst_lp = 0;
  for (int i = 0; i < n; ++i) {
    worst_t = std::max(worst_t, std::abs(first[0][i] - std::tanh(double{s[i]})));
    const float log_std = -5.0f + 3.5f * (first[0][i] + 1.0f);
    const double sigma = std::exp(double{log_std});
    const float z = mu[i] + first[1][i] * eps[i];
    const double lp = -0.5 * eps[i] * eps[i] - log_std - 0.5 * std::log(2 * M_PI) -
                      2.0 * (std::log(2.0) - z - std::log1p(std::exp(-2.0 * z)));
    worst_sigma = std::max(worst_sigma, std::abs(first[1][i] - sigma) / sigma);
    worst_a = std::max(worst_a, std::abs(first[2][i] - std::tanh(double{z})));
    worst_lp = std::max(worst_lp, std::abs(first[3][i] - lp) / std::max(1.0, std::abs(lp)));
  }
  std::printf("squash against double: tanh s %.3g, sigma %.3g (relative), a %.3g, log pi %.3g\n",
              worst_t, worst_sigma, worst_a, worst_lp);
  EXPECT_LT(worst_t, 1e-6);
  EXPECT_LT(worst_sigma, 1e-6);
  EXPECT_LT(worst_a, 1e-6);
  EXPECT_LT(worst_lp, 1e-6);
}

// Batch renormalisation's passes (agents/fast/batch_renorm_kernel.h): every compilation gives
// the bits of the scalar loops they replaced (each feature's sum in row order), with feature
// counts that leave vector tails (5: the critic's input; 64; 67) and a mask with zeros.
TEST(Simd, BatchRenormPassesAreTheScalarLoopsOnEveryIsa) {
  Rng rng(33);
  auto all = other_compilations();
  all.emplace_back("plain", &simd::kernels(Isa::plain));
  // The networks' widths (4, 5, 64: loops of their own), another (67), and the first
  // layer's input gradient from column 4 on.
  for (const auto [f, from] : {std::pair{5, 4}, {5, 0}, {4, 0}, {64, 0}, {67, 0}}) {
    const int n = 515;
    const std::vector<float> x = normals(rng, n * f), g = normals(rng, n * f),
                             mask = normals(rng, n * f), a = normals(rng, f), c = normals(rng, f),
                             cc = normals(rng, f);
    // The reference: the loops as written before they were kernels.
    std::vector<double> sum(f, 0.0), mean(f), sq(f, 0.0), sg(f, 0.0), sgx(f, 0.0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < f; ++j) sum[j] += x[i * f + j];
    for (int j = 0; j < f; ++j) mean[j] = sum[j] / n;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < f; ++j) {
        const double e = x[i * f + j] - mean[j];
        sq[j] += e * e;
      }
    std::vector<float> y(n * f), dx(n * f), db(f, 0.0f);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < f; ++j) y[i * f + j] = a[j] * x[i * f + j] + c[j];
    for (int i = 0; i < n; ++i)
      for (int j = from; j < f; ++j) {
        sg[j] += g[i * f + j];
        sgx[j] += double{g[i * f + j]} * x[i * f + j];
        float v = a[j] * g[i * f + j] + (c[j] * x[i * f + j] + cc[j]);
        v = mask[i * f + j] > 0.0f ? v : 0.0f;
        db[j] += v;
        dx[i * f + j] = v;
      }
    for (const auto& [isa, k] : all) {
      std::vector<double> ksum(f), ksq(f), ksg(f), ksgx(f);
      std::vector<float> ky(n * f), kdx(n * f, 0.0f), kdb(f, 0.0f), kdx_eval(n * f, 0.0f);
      k->col_sums(n, f, x.data(), ksum.data());
      k->col_sq_dev(n, f, x.data(), mean.data(), ksq.data());
      k->affine_rows(n, f, x.data(), a.data(), c.data(), ky.data());
      k->col_sums_gx(n, f, from, g.data(), x.data(), ksg.data(), ksgx.data());
      k->affine_back(n, f, from, g.data(), x.data(), a.data(), c.data(), cc.data(), mask.data(),
                     kdx.data(), kdb.data());
      k->affine_back(n, f, from, g.data(), x.data(), a.data(), nullptr, nullptr, nullptr,
                     kdx_eval.data(), nullptr);
      EXPECT_EQ(std::memcmp(ksum.data(), sum.data(), sizeof(double) * f), 0) << isa << " f " << f;
      EXPECT_EQ(std::memcmp(ksq.data(), sq.data(), sizeof(double) * f), 0) << isa << " f " << f;
      EXPECT_TRUE(same_bits(ky, y)) << isa << " f " << f;
      for (int j = from; j < f; ++j) {
        EXPECT_EQ(std::memcmp(&ksg[j], &sg[j], sizeof(double)), 0) << isa << " f " << f;
        EXPECT_EQ(std::memcmp(&ksgx[j], &sgx[j], sizeof(double)), 0) << isa << " f " << f;
        EXPECT_EQ(std::memcmp(&kdb[j], &db[j], sizeof(float)), 0) << isa << " f " << f;
      }
      int differ = 0, differ_eval = 0;
      for (int i = 0; i < n; ++i)
        for (int j = from; j < f; ++j) {
          const float e = a[j] * g[i * f + j];
          differ += std::memcmp(&kdx[i * f + j], &dx[i * f + j], sizeof(float)) != 0;
          differ_eval += std::memcmp(&kdx_eval[i * f + j], &e, sizeof(float)) != 0;
        }
      EXPECT_EQ(differ, 0) << isa << " f " << f;
      EXPECT_EQ(differ_eval, 0) << isa << " f " << f;
    }
  }
}

}  // namespace
}  // namespace valverl
