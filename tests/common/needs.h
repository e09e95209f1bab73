// Tests that need a tool the machine may lack (h5py, matplotlib, optuna, mpirun): without it
// they skip loudly, and under CI (CI=true, set by .ci/run, which installs every tool through
// setup.sh) the skip is a failure, so CI cannot pass without running them.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <string>

namespace valverl::testing {

inline bool in_ci() {
  const char* ci = std::getenv("CI");
  return ci && (!std::strcmp(ci, "true") || !std::strcmp(ci, "1"));
}

// Whether `command` (a shell command) exits 0.
inline bool shell_succeeds(const std::string& command) {
  return std::system((command + " > /dev/null 2>&1").c_str()) == 0;
}

}  // namespace valverl::testing

// Skips the test (fails it under CI) unless the shell command `probe` succeeds; `what` names
// what is missing and how to get it.
#define VALVERL_NEEDS(probe, what)                                                        \
  do {                                                                                    \
    if (!::valverl::testing::shell_succeeds(probe)) {                                     \
      if (::valverl::testing::in_ci()) FAIL() << "CI=true but " << what << " is missing"; \
      GTEST_SKIP() << what << " is missing";                                              \
    }                                                                                     \
  } while (0)
