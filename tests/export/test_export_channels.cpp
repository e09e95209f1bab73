// The board drives one PWM output: `valverl export` and `valverl board` (both read the run
// through read_trained_actor) refuse a run whose env has several input channels, saying so,
// before they read its policy.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "export/policy_export.h"
#include "tests/common/error_message.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

TEST(ExportChannels, ARunOfTwoInputChannelsIsRefusedSayingTheBoardDrivesOne) {
  const fs::path dir = fs::temp_directory_path() / "valverl_export_two_inputs";
  fs::remove_all(dir);
  fs::create_directories(dir);
  // The shipped two-input experiment as its run records it, and a policy file: the refusal
  // comes from the env's spec, before the policy is read.
  fs::copy_file(fs::path(VALVERL_SOURCE_DIR) / "experiments/td3_arx_two_inputs.yaml",
                dir / "config.yaml");
  std::ofstream(dir / "policy.pt") << "not read";
  const std::string m = testing::error_message([&] { read_trained_actor(dir.string()); });
  EXPECT_NE(m.find("config.yaml: key 'env': the run's env 'arx(na=1, nb=2)' has 2 input "
                   "channels; the board drives one (the valve's PWM), so a policy of 2 outputs "
                   "cannot go on it"),
            std::string::npos)
      << m;
}

}  // namespace
}  // namespace valverl
