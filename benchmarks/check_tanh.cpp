// The native tanh kernel (simd::Kernels::tanh) against std::tanh(float), glibc's tanhf, on all
// 2^32 float bit patterns, for every instruction set this CPU runs: the kernel replaced
// std::tanh on the actor's output, so it must give the same bits everywhere. NaNs count as
// equal when both are NaN (their payloads are compared too, and reported). Exits 1 on any
// difference.
//   build/benchmarks/check_tanh [ISA ...]  (plain, avx2, avx512; default all: ~2 min, one core)
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "agents/fast/simd.h"

namespace simd = valverl::simd;

namespace {

uint32_t bits(float x) {
  uint32_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

struct Result {
  simd::Isa isa;
  const simd::Kernels* k;
  uint64_t differ = 0, nan_payload = 0;
  double seconds = 0.0;
};

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<Result> results;
  for (simd::Isa isa : {simd::Isa::avx512, simd::Isa::avx2, simd::Isa::plain}) try {
      bool asked = argc == 1;
      for (int a = 1; a < argc; ++a)
        asked = asked || std::strcmp(argv[a], simd::isa_name(isa)) == 0;
      if (asked) results.push_back({isa, &simd::kernels(isa)});
    } catch (const std::runtime_error&) {
      std::printf("this CPU lacks %s: not checked\n", simd::isa_name(isa));
    }
  constexpr int64_t kChunk = 1 << 16;
  std::vector<float> x(kChunk), ref(kChunk), got(kChunk);
  double glibc_seconds = 0.0;
  const auto start = std::chrono::steady_clock::now();
  for (uint64_t base = 0; base < (uint64_t{1} << 32); base += kChunk) {
    for (int64_t i = 0; i < kChunk; ++i) {
      const uint32_t b = static_cast<uint32_t>(base + i);
      std::memcpy(&x[i], &b, sizeof b);
    }
    auto t0 = std::chrono::steady_clock::now();
    for (int64_t i = 0; i < kChunk; ++i) ref[i] = std::tanh(x[i]);
    glibc_seconds += since(t0);
    for (Result& r : results) {
      t0 = std::chrono::steady_clock::now();
      r.k->tanh(kChunk, x.data(), got.data());
      r.seconds += since(t0);
      for (int64_t i = 0; i < kChunk; ++i) {
        if (bits(got[i]) == bits(ref[i])) continue;
        if (std::isnan(got[i]) && std::isnan(ref[i])) {
          ++r.nan_payload;
          continue;
        }
        if (r.differ++ < 10)
          std::printf("%s: x = %a (0x%08x): std::tanh %a (0x%08x), kernel %a (0x%08x)\n",
                      simd::isa_name(r.isa), x[i], bits(x[i]), ref[i], bits(ref[i]), got[i],
                      bits(got[i]));
      }
    }
  }
  std::printf("all 2^32 floats in %.1f s; std::tanh (glibc tanhf) %.1f s\n", since(start),
              glibc_seconds);
  bool ok = true;
  for (const Result& r : results) {
    std::printf("%-6s %10llu differ, %10llu NaNs with other payload bits; kernel %.1f s\n",
                simd::isa_name(r.isa), static_cast<unsigned long long>(r.differ),
                static_cast<unsigned long long>(r.nan_payload), r.seconds);
    ok = ok && r.differ == 0;
  }
  std::printf(ok ? "identical\n" : "DIFFERENT\n");
  return ok ? 0 : 1;
}
