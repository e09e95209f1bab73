// The firmware's logic on the host with a recording HAL, for tests of on-board mode: booted
// with the tests' board settings, fed protocol frames, and given a model as the host's
// uploader sends it (begin, chunks, commit).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "firmware/logic/firmware_core.h"
#include "firmware/logic/policy.h"
#include "firmware/protocol/protocol.h"
#include "tests/common/recording_hal.h"

namespace valverl::testing {

struct FirmwareBench {
  RecordingHal hal;
  fw::FirmwareCore core{hal};
  uint8_t seq = 0;

  // PWM range [0, 8000], the sensor's calibration 1632 .. 14720 and the paper's valve-1 PI (or
  // no PI, for the fallbacks' tests).
  void boot(bool with_pi = true) {
    fw::Settings s;
    s.range = {0, 8000};
    s.calibration = {14720, 1632};
    if (with_pi) {
      const policy::PiGains g = policy::quantise_pi(-2.28, 1.83);
      s.pi = {g.r0q, g.r1q, g.shift};
    }
    uint8_t ee[fw::kEepromSize];
    fw::encode_settings(s, ee);
    core.begin(ee, false);
  }
  // One frame, `encode(seq, buf)` -> its length, byte by byte into the firmware.
  template <class F>
  void feed(F encode) {
    uint8_t buf[2 * proto::kMaxFrame];
    const uint8_t n = encode(++seq, buf);
    for (uint8_t i = 0; i < n; ++i) core.on_byte(buf[i]);
  }
  void upload(const std::vector<uint8_t>& m) {
    feed([&](uint8_t q, uint8_t* b) {
      return proto::encode_model_begin(q, static_cast<uint16_t>(m.size()),
                                       proto::get_u16(m.data() + m.size() - 2), b);
    });
    for (uint16_t at = 0; at < m.size(); at = static_cast<uint16_t>(at + proto::kChunkSize)) {
      const uint8_t n = static_cast<uint8_t>(std::min<size_t>(proto::kChunkSize, m.size() - at));
      feed([&](uint8_t q, uint8_t* b) {
        return proto::encode_model_chunk(q, at, m.data() + at, n, b);
      });
    }
    feed([&](uint8_t q, uint8_t* b) { return proto::encode_model_commit(q, b); });
  }
  // The raw reading the calibration maps to `angle`.
  static uint16_t raw(double angle) {
    return static_cast<uint16_t>(std::lround(1632 + angle * (14720 - 1632)));
  }
};

}  // namespace valverl::testing
