// The native kernels on AArch64 (the portable path: simd_generic.inc, lowered to NEON) give
// this machine's bits: agents/fast/td3_bits.h's few TD3 updates (on one and two control
// channels) and SAC's squash, cross-built with Debian's g++-aarch64-linux-gnu (the kernels
// alone: LibTorch has no AArch64 build here) and run under qemu-user, against the same report
// computed in this process. Without those tools the test skips, and fails under CI=true
// (setup.sh installs them).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "agents/fast/td3_bits.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

bool have(const std::string& tool) {
  return std::system(("command -v " + tool + " > /dev/null 2>&1").c_str()) == 0;
}

TEST(Aarch64Fast, KernelsGiveThisMachinesBitsUnderQemu) {
  const std::string cxx = "aarch64-linux-gnu-g++", qemu = "qemu-aarch64";
  if (!have(cxx) || !have(qemu)) {
    const char* ci = std::getenv("CI");
    if (ci && std::string(ci) == "true")
      FAIL() << cxx << " or " << qemu << " missing (setup.sh installs g++-aarch64-linux-gnu and "
             << "qemu-user)";
    GTEST_SKIP() << cxx << " or " << qemu << " missing: apt-get install g++-aarch64-linux-gnu "
                 << "qemu-user";
  }
  const fs::path dir = fs::temp_directory_path() / "valverl_test_aarch64";
  fs::create_directories(dir);
  const std::string src = VALVERL_SOURCE_DIR, bin = (dir / "td3_bits").string();
  // The flags of the kernels' own build (agents/CMakeLists.txt): no contraction, which GCC
  // does by default where FMA is baseline (AArch64), and would round differently.
  const std::string build = cxx + " -std=c++17 -O2 -ffp-contract=off -DVALVERL_NO_BLAS -I" + src +
                            " " + src + "/benchmarks/td3_bits.cpp " + src +
                            "/agents/fast/simd.cpp " + src + "/agents/fast/mlp_kernel.cpp -o " +
                            bin + " > " + (dir / "build.log").string() + " 2>&1";
  ASSERT_EQ(std::system(build.c_str()), 0) << build << "\nsee " << (dir / "build.log");
  const std::string out = (dir / "report.txt").string();
  const std::string run =
      qemu + " -L /usr/aarch64-linux-gnu " + bin + " > " + out + " 2> " + out + ".err";
  ASSERT_EQ(std::system(run.c_str()), 0) << run;
  std::ifstream f(out);
  std::string isa_line;
  std::getline(f, isa_line);
  EXPECT_EQ(isa_line, "isa plain");  // no x86 vectors there: the portable path ran
  std::stringstream rest;
  rest << f.rdbuf();
  const std::string here = td3_bits::report();
  std::printf("%s (%s) and AArch64 under qemu:\n%s", simd::isa_name(simd::best_isa()),
              "this process", here.c_str());
  EXPECT_EQ(rest.str(), here);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace valverl
