// The firmware's logic on the host: link watchdog, clamping, settings, flags. The register
// layer is replaced by a recorder (tests/common/recording_hal.h; the real one runs in the
// firmware-in-the-loop tests).
#include "firmware/logic/firmware_core.h"

#include <gtest/gtest.h>

#include <vector>

#include "tests/common/recording_hal.h"

namespace valverl {
namespace {

using namespace proto;

using testing::RecordingHal;

class FirmwareCoreTest : public ::testing::Test {
 protected:
  void boot(const fw::Settings* settings, bool watchdog_reset = false) {
    std::vector<uint8_t> ee(fw::kEepromSize, 0xFF);
    if (settings) fw::encode_settings(*settings, ee.data());
    core.begin(ee.data(), watchdog_reset);
  }
  void feed(uint8_t n) {
    for (uint8_t i = 0; i < n; ++i) core.on_byte(buf[i]);
  }
  void command(uint16_t pwm) { feed(encode_pwm(++seq, pwm, buf)); }
  const SamplePayload& tick() {
    core.on_tick(8000, 100);
    return hal.samples.back();
  }
  static fw::Settings valve_settings() {
    fw::Settings s;
    s.range = {0, 8000};
    s.calibration = {14720, 1632};
    return s;
  }

  RecordingHal hal;
  fw::FirmwareCore core{hal};
  uint8_t buf[kMaxFrame];
  uint8_t seq = 0;
};

TEST_F(FirmwareCoreTest, BootsWithPwmZeroAndTheWatchdogTripped) {
  const fw::Settings s = valve_settings();
  boot(&s);
  ASSERT_FALSE(hal.pwm_writes.empty());
  EXPECT_EQ(hal.pwm_writes.back(), 0);
  const SamplePayload& t = tick();
  EXPECT_EQ(t.tick, 0u);
  EXPECT_EQ(t.pwm, 0);
  EXPECT_TRUE(t.flags & kFlagLinkTimeout);
  EXPECT_FALSE(t.flags & kFlagDefaults);
}

TEST_F(FirmwareCoreTest, AppliesACommandAsSoonAsItsFrameIsValid) {
  const fw::Settings s = valve_settings();
  boot(&s);
  const uint8_t n = encode_pwm(++seq, 5000, buf);
  for (uint8_t i = 0; i + 1 < n; ++i) core.on_byte(buf[i]);
  EXPECT_EQ(core.pwm(), 0);  // not before the last CRC byte
  core.on_byte(buf[n - 1]);
  EXPECT_EQ(core.pwm(), 5000);  // at once, not at the next tick
  const SamplePayload& t = tick();
  EXPECT_EQ(t.pwm, 5000);
  EXPECT_EQ(t.ack_seq, seq);
  EXPECT_FALSE(t.flags & kFlagLinkTimeout);
}

TEST_F(FirmwareCoreTest, LinkSilenceDrivesPwmToZeroOnTheThirdTick) {
  const fw::Settings s = valve_settings();
  boot(&s);
  for (int k = 0; k < 10; ++k) {
    command(6000);
    EXPECT_EQ(tick().pwm, 6000);
  }
  // Silence. The last command was followed by one tick already (in the loop); the second
  // tick holds the PWM, the third drops it and flags it: 100-150 ms after the command.
  EXPECT_EQ(tick().pwm, 6000);
  const SamplePayload& third = tick();
  EXPECT_EQ(third.pwm, 0);
  EXPECT_TRUE(third.flags & kFlagLinkTimeout);
  EXPECT_EQ(hal.pwm_writes.back(), 0);
  EXPECT_TRUE(tick().flags & kFlagLinkTimeout);  // reported in the following frames too
  // A ping is not a command: it does not hold the motor.
  feed(encode_ping(++seq, buf));
  EXPECT_TRUE(tick().flags & kFlagLinkTimeout);
  // A valid command resumes the link.
  command(3000);
  const SamplePayload& resumed = tick();
  EXPECT_EQ(resumed.pwm, 3000);
  EXPECT_FALSE(resumed.flags & kFlagLinkTimeout);
}

TEST_F(FirmwareCoreTest, CorruptedCommandsDoNotFeedTheWatchdog) {
  const fw::Settings s = valve_settings();
  boot(&s);
  command(6000);
  tick();
  for (int k = 0; k < 3; ++k) {
    const uint8_t n = encode_pwm(++seq, 6000, buf);
    buf[5] ^= 0x01;  // CRC no longer matches
    feed(n);
  }
  EXPECT_EQ(tick().pwm, 6000);
  const SamplePayload& t = tick();
  EXPECT_EQ(t.pwm, 0);
  EXPECT_TRUE(t.flags & kFlagLinkTimeout);
  EXPECT_EQ(core.decoder().errors(kErrBadCrc), 3u);
  EXPECT_EQ(t.rx_errors, 3);
}

TEST_F(FirmwareCoreTest, ClampsToTheEepromRange) {
  fw::Settings s = valve_settings();
  s.range = {1000, 7000};
  boot(&s);
  command(9000);
  EXPECT_EQ(core.pwm(), 7000);
  EXPECT_TRUE(tick().flags & kFlagClamped);
  command(500);
  EXPECT_EQ(core.pwm(), 1000);
  command(4000);
  EXPECT_EQ(core.pwm(), 4000);
  EXPECT_FALSE(tick().flags & kFlagClamped);
  for (uint16_t w : hal.pwm_writes) EXPECT_TRUE(w == 0 || (w >= 1000 && w <= 7000)) << w;
}

TEST_F(FirmwareCoreTest, WithoutSettingsNothingDrives) {
  boot(nullptr);
  command(5000);
  EXPECT_EQ(core.pwm(), 0);
  const SamplePayload& t = tick();
  EXPECT_TRUE(t.flags & kFlagDefaults);
  EXPECT_TRUE(t.flags & kFlagClamped);
}

TEST_F(FirmwareCoreTest, SetRangeIsStoredAnsweredAndAppliesAtOnce) {
  const fw::Settings s = valve_settings();
  boot(&s);
  command(7000);
  feed(encode_range(++seq, RangePayload{0, 5000}, buf));
  EXPECT_EQ(core.pwm(), 5000);  // the running PWM is re-clamped
  ASSERT_EQ(hal.infos.size(), 1u);
  EXPECT_EQ(hal.infos[0].pwm_max, 5000);
  fw::Settings stored;
  ASSERT_TRUE(fw::decode_settings(hal.eeprom.data(), stored));
  EXPECT_EQ(stored.range.pwm_max, 5000);
  EXPECT_EQ(stored.calibration.raw_rest, 14720);
  // An invalid range is refused and counted; nothing changes.
  feed(encode_range(++seq, RangePayload{6000, 5000}, buf));
  EXPECT_EQ(core.settings().range.pwm_max, 5000);
  EXPECT_EQ(core.decoder().errors(kErrFieldRange), 1u);
  EXPECT_EQ(hal.infos.size(), 1u);
}

TEST_F(FirmwareCoreTest, CalibrationIsStoredAndUsed) {
  boot(nullptr);
  feed(encode_calibration(++seq, CalibrationPayload{16000, 0}, buf));
  ASSERT_EQ(hal.infos.size(), 1u);
  EXPECT_EQ(hal.infos[0].raw_rest, 16000);
  core.on_tick(8000, 0);
  EXPECT_NEAR(hal.samples.back().angle, 0.5 * kAngleScale, 2.0);
  EXPECT_EQ(hal.samples.back().raw, 8000);
  fw::Settings stored;
  EXPECT_TRUE(fw::decode_settings(hal.eeprom.data(), stored));
}

TEST_F(FirmwareCoreTest, WatchdogResetIsReportedUntilAPing) {
  const fw::Settings s = valve_settings();
  boot(&s, /*watchdog_reset=*/true);
  EXPECT_TRUE(tick().flags & kFlagWatchdogReset);
  feed(encode_ping(++seq, buf));
  ASSERT_EQ(hal.infos.size(), 1u);
  EXPECT_TRUE(hal.infos[0].flags & kFlagWatchdogReset);  // told once, in the answer
  EXPECT_FALSE(tick().flags & kFlagWatchdogReset);
}

// The host tells the answer to its last request from a late one by the seq (protocol v3).
TEST_F(FirmwareCoreTest, AnAnswerCarriesTheSeqOfItsRequest) {
  const fw::Settings s = valve_settings();
  boot(&s);
  feed(encode_ping(41, buf));
  feed(encode_ping(42, buf));
  command(100);  // a command between requests does not change what answers carry
  tick();
  feed(encode_range(200, RangePayload{0, 8000}, buf));
  feed(encode_eval(7, EvalPayload{1000, 2000, 2000, 0}, buf));
  tick();  // the evaluation is answered at the tick
  EXPECT_EQ(hal.answer_seqs, (std::vector<uint8_t>{41, 42, 200, 7}));
}

TEST_F(FirmwareCoreTest, RejectedFramesRaiseTheRxFlagOnce) {
  const fw::Settings s = valve_settings();
  boot(&s);
  const uint8_t garbage[] = {0x00, 0x13, kStart, 0xFF};
  for (uint8_t b : garbage) core.on_byte(b);
  feed(encode(0x7E, ++seq, nullptr, 0, buf));  // unknown type
  command(100);
  const SamplePayload& t = tick();
  EXPECT_TRUE(t.flags & kFlagRxError);
  EXPECT_EQ(core.decoder().errors(kErrUnknownType), 1u);
  EXPECT_EQ(core.decoder().errors(kErrBadLength), 1u);
  command(100);
  EXPECT_FALSE(tick().flags & kFlagRxError);
}

TEST_F(FirmwareCoreTest, FullTransmitBufferIsFlagged) {
  const fw::Settings s = valve_settings();
  boot(&s);
  hal.tx_full = true;
  core.on_tick(0, 0);
  hal.tx_full = false;
  EXPECT_TRUE(tick().flags & kFlagTxOverflow);
  EXPECT_EQ(hal.samples.back().tick, 1u);  // tick 0 was dropped, the counter went on
}

}  // namespace
}  // namespace valverl
