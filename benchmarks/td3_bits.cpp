// Prints agents/fast/td3_bits.h's report: the bits of a few TD3 updates on the native kernels
// alone. Built here beside the benchmarks, and cross-built for AArch64 by
// tests/agents/test_aarch64_fast.cpp (which compares it, run under qemu, with this machine's).
#include "agents/fast/td3_bits.h"

#include <cstdio>

int main() {
  std::printf("isa %s\n%s", valverl::simd::isa_name(valverl::simd::best_isa()),
              valverl::td3_bits::report().c_str());
  return 0;
}
