// The message of a throwing call, for tests that check what an error says.
#pragma once

#include <string>
#include <utility>

#include "core/config.h"

namespace valverl::testing {

// What the E that f() throws says, or `none` when f() returns. Any other exception escapes,
// so a wrong kind of error fails the test.
template <class E = ConfigError, class F>
std::string error_message(F&& f, const std::string& none = "(no error)") {
  try {
    std::forward<F>(f)();
  } catch (const E& e) {
    return e.what();
  }
  return none;
}

}  // namespace valverl::testing
