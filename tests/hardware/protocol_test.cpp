// The serial protocol on the host: round trips, resynchronisation, CRC rejection, field
// ranges, error accounting. The same header is compiled into the firmware.
#include <gtest/gtest.h>

#include <vector>

#include "core/random.h"
#include "firmware/logic/firmware_core.h"
#include "firmware/protocol/protocol.h"

namespace valverl {
namespace {

using namespace proto;

std::vector<uint8_t> bytes(const uint8_t* b, uint8_t n) { return {b, b + n}; }

std::vector<Frame> decode_all(Decoder& d, const std::vector<uint8_t>& in) {
  std::vector<Frame> out;
  Frame f;
  for (uint8_t b : in) {
    d.push(b);
    while (d.next(f)) out.push_back(f);
  }
  return out;
}

std::vector<uint8_t> sample_frame(uint8_t seq, const SamplePayload& s) {
  uint8_t buf[kMaxFrame];
  return bytes(buf, encode_sample(seq, s, buf));
}

TEST(Protocol, Crc16IsCcittFalse) {
  const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc16(check, 9), 0x29B1);  // the catalogued check value of CRC-16/CCITT-FALSE
}

TEST(Protocol, SampleRoundTrip) {
  SamplePayload s;
  s.tick = 0xDEADBEEF;
  s.raw = kRawMax;
  s.angle = kAngleScale;
  s.pwm = kPwmScale;
  s.current_raw = 1234;
  s.flags = kFlagLinkTimeout | kFlagClamped;
  s.ack_seq = 200;
  s.rx_errors = 65535;
  Decoder d;
  const auto frames = decode_all(d, sample_frame(77, s));
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].seq, 77);
  SamplePayload r;
  ASSERT_EQ(parse_sample(frames[0], r), kOk);
  EXPECT_EQ(r.tick, s.tick);
  EXPECT_EQ(r.raw, s.raw);
  EXPECT_EQ(r.angle, s.angle);
  EXPECT_EQ(r.pwm, s.pwm);
  EXPECT_EQ(r.current_raw, s.current_raw);
  EXPECT_EQ(r.flags, s.flags);
  EXPECT_EQ(r.ack_seq, s.ack_seq);
  EXPECT_EQ(r.rx_errors, s.rx_errors);
  EXPECT_EQ(d.frame_errors(), 0u);
}

TEST(Protocol, CommandAndInfoRoundTrips) {
  uint8_t buf[kMaxFrame];
  std::vector<uint8_t> stream;
  auto add = [&](uint8_t n) { stream.insert(stream.end(), buf, buf + n); };
  add(encode_pwm(1, 4321, buf));
  add(encode_range(2, RangePayload{100, 8000}, buf));
  add(encode_calibration(3, CalibrationPayload{14720, 1632}, buf));
  add(encode_ping(4, buf));
  InfoPayload info;
  info.flags = kFlagDefaults;
  info.pwm_min = 0;
  info.pwm_max = 8000;
  info.raw_rest = 100;
  info.raw_stop = 16000;
  add(encode_info(5, info, buf));
  Decoder d;
  const auto f = decode_all(d, stream);
  ASSERT_EQ(f.size(), 5u);
  uint16_t pwm = 0;
  EXPECT_EQ(parse_pwm(f[0], pwm), kOk);
  EXPECT_EQ(pwm, 4321);
  RangePayload r;
  EXPECT_EQ(parse_range(f[1], r), kOk);
  EXPECT_EQ(r.pwm_min, 100);
  EXPECT_EQ(r.pwm_max, 8000);
  CalibrationPayload c;
  EXPECT_EQ(parse_calibration(f[2], c), kOk);
  EXPECT_EQ(c.raw_rest, 14720);
  EXPECT_EQ(c.raw_stop, 1632);
  EXPECT_EQ(f[3].type, kCmdPing);
  EXPECT_EQ(f[3].len, 0);
  InfoPayload i;
  EXPECT_EQ(parse_info(f[4], i), kOk);
  EXPECT_EQ(i.version, kVersion);
  EXPECT_EQ(i.flags, kFlagDefaults);
  EXPECT_EQ(i.pwm_max, 8000);
  EXPECT_EQ(i.raw_stop, 16000);
  EXPECT_EQ(i.period_ms, 50);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(f[k].seq, k + 1);
}

TEST(Protocol, ParsersRejectTheWrongTypeAndSize) {
  uint8_t buf[kMaxFrame];
  Decoder d;
  auto f = decode_all(d, bytes(buf, encode_ping(1, buf)));
  ASSERT_EQ(f.size(), 1u);
  uint16_t pwm;
  SamplePayload s;
  EXPECT_EQ(parse_pwm(f[0], pwm), kErrUnknownType);
  EXPECT_EQ(parse_sample(f[0], s), kErrUnknownType);
  const uint8_t three[3] = {1, 2, 3};
  f = decode_all(d, bytes(buf, encode(kCmdPwm, 2, three, 3, buf)));
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(parse_pwm(f[0], pwm), kErrBadSize);
  EXPECT_EQ(encode(kCmdPwm, 0, three, kMaxPayload + 1, buf), 0);  // too long to encode
}

TEST(Protocol, FieldRanges) {
  uint8_t buf[kMaxFrame];
  Decoder d;
  uint16_t pwm;
  auto one = [&](uint8_t n) {
    auto f = decode_all(d, bytes(buf, n));
    EXPECT_EQ(f.size(), 1u);
    return f.at(0);
  };
  EXPECT_EQ(parse_pwm(one(encode_pwm(1, kPwmScale, buf)), pwm), kOk);
  EXPECT_EQ(parse_pwm(one(encode_pwm(1, kPwmScale + 1, buf)), pwm), kErrFieldRange);
  EXPECT_EQ(parse_pwm(one(encode_pwm(1, 0xFFFF, buf)), pwm), kErrFieldRange);
  RangePayload r;
  EXPECT_EQ(parse_range(one(encode_range(1, {0, kPwmScale}, buf)), r), kOk);
  EXPECT_EQ(parse_range(one(encode_range(1, {5000, 5000}, buf)), r), kOk);
  EXPECT_EQ(parse_range(one(encode_range(1, {5001, 5000}, buf)), r), kErrFieldRange);
  EXPECT_EQ(parse_range(one(encode_range(1, {0, kPwmScale + 1}, buf)), r), kErrFieldRange);
  CalibrationPayload c;
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {kRawMax, 0}, buf)), c), kOk);
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {0, kRawMax}, buf)), c), kOk);  // inverted sensor
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {kRawMax + 1, 0}, buf)), c), kErrFieldRange);
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {1000, 0x8000}, buf)), c), kErrFieldRange);
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {1000, 1000 - 63}, buf)), c), kErrFieldRange);
  EXPECT_EQ(parse_calibration(one(encode_calibration(1, {1000, 1000 - 64}, buf)), c), kOk);
  SamplePayload s;
  s.raw = kRawMax + 1;
  EXPECT_EQ(parse_sample(one(encode_sample(1, s, buf)), s), kErrFieldRange);
  s = SamplePayload{};
  s.pwm = kPwmScale + 1;
  EXPECT_EQ(parse_sample(one(encode_sample(1, s, buf)), s), kErrFieldRange);
  InfoPayload i;
  i.pwm_min = 9000;
  i.pwm_max = 8000;
  EXPECT_EQ(parse_info(one(encode_info(1, i, buf)), i), kErrFieldRange);
}

TEST(Protocol, EveryCorruptedBitIsRejected) {
  SamplePayload s;
  s.tick = 42;
  s.angle = 30000;
  const auto good = sample_frame(9, s);
  // Flip each bit after the start byte: the frame must never come out (a flipped length
  // may leave the decoder waiting for more bytes, which is also not a frame).
  for (size_t i = 1; i < good.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      auto bad = good;
      bad[i] ^= static_cast<uint8_t>(1u << bit);
      Decoder d;
      const auto f = decode_all(d, bad);
      EXPECT_TRUE(f.empty()) << "byte " << i << " bit " << bit;
    }
  }
  // With the length intact, the rejection is a counted CRC error.
  auto bad = good;
  bad[6] ^= 0x10;
  Decoder d;
  EXPECT_TRUE(decode_all(d, bad).empty());
  EXPECT_EQ(d.errors(kErrBadCrc), 1u);
  // And the next good frame still comes through.
  EXPECT_EQ(decode_all(d, good).size(), 1u);
}

TEST(Protocol, BadLengthIsRejectedAtOnce) {
  Decoder d;
  const std::vector<uint8_t> in = {kStart, kMaxPayload + 1};
  EXPECT_TRUE(decode_all(d, in).empty());
  EXPECT_EQ(d.errors(kErrBadLength), 1u);
  EXPECT_EQ(d.buffered(), 0);  // the length byte is not the start byte: dropped as garbage
  EXPECT_EQ(d.errors(kErrGarbage), 1u);
}

TEST(Protocol, ResynchronisesAfterGarbage) {
  Rng rng(5);
  std::vector<uint8_t> stream;
  std::vector<uint32_t> ticks;
  for (uint32_t k = 0; k < 200; ++k) {
    // Garbage rich in start bytes, some with plausible lengths, between the frames.
    const int n = static_cast<int>(rng.below(40));
    for (int i = 0; i < n; ++i) {
      const uint64_t r = rng.below(4);
      stream.push_back(r == 0 ? kStart : r == 1 ? static_cast<uint8_t>(rng.below(kMaxPayload + 1))
                                                 : static_cast<uint8_t>(rng.below(256)));
    }
    SamplePayload s;
    s.tick = k;
    const auto f = sample_frame(static_cast<uint8_t>(k), s);
    stream.insert(stream.end(), f.begin(), f.end());
    ticks.push_back(k);
  }
  // A trailing false start waits for more bytes: close the stream with bytes that end it.
  for (int i = 0; i < kMaxFrame; ++i) stream.push_back(0);
  Decoder d;
  const auto frames = decode_all(d, stream);
  std::vector<uint32_t> got;
  for (const auto& f : frames) {
    SamplePayload s;
    if (parse_sample(f, s) == kOk) got.push_back(s.tick);
  }
  // Every real frame is recovered, in order. A garbage frame with a valid CRC is possible
  // in principle (1 in 65536 per false start) but not with this seed.
  EXPECT_EQ(got, ticks);
  EXPECT_GT(d.errors(kErrGarbage), 1000u);
  EXPECT_GT(d.errors(kErrBadCrc) + d.errors(kErrBadLength), 100u);
  // Byte accounting: every input byte is a frame byte, garbage, or a failed start byte.
  const uint64_t dropped = d.errors(kErrGarbage) + d.errors(kErrBadLength) + d.errors(kErrBadCrc);
  EXPECT_EQ(dropped + frames.size() * (kHeaderSize + kSampleSize + 2) + d.buffered(), stream.size());
}

TEST(Protocol, FrameHiddenBehindFalseStartIsFound) {
  // A false start whose length covers the real frame: the CRC fails, the bytes after the
  // false start are scanned again, and the real frame is there.
  SamplePayload s;
  s.tick = 7;
  const auto good = sample_frame(1, s);
  std::vector<uint8_t> in = {kStart, 10, 0x81, 0};
  in.insert(in.end(), good.begin(), good.end());
  Decoder d;
  const auto f = decode_all(d, in);
  ASSERT_EQ(f.size(), 1u);
  SamplePayload r;
  ASSERT_EQ(parse_sample(f[0], r), kOk);
  EXPECT_EQ(r.tick, 7u);
  EXPECT_EQ(d.errors(kErrBadCrc), 1u);
}

TEST(Protocol, RejectCountsMessageErrors) {
  Decoder d;
  d.reject(kErrUnknownType);
  d.reject(kErrBadSize);
  d.reject(kErrFieldRange);
  EXPECT_EQ(d.frame_errors(), 3u);
  EXPECT_EQ(d.errors(kErrUnknownType), 1u);
  EXPECT_STREQ(error_name(kErrBadCrc), "bad CRC");
}

TEST(Settings, EepromRoundTripAndCorruption) {
  fw::Settings s;
  s.range = {500, 8000};
  s.calibration = {14720, 1632};
  uint8_t ee[fw::kEepromSize];
  fw::encode_settings(s, ee);
  fw::Settings r;
  ASSERT_TRUE(fw::decode_settings(ee, r));
  EXPECT_EQ(r.range.pwm_max, 8000);
  EXPECT_EQ(r.calibration.raw_stop, 1632);
  for (uint8_t i = 0; i < fw::kEepromSize; ++i) {
    uint8_t bad[fw::kEepromSize];
    memcpy(bad, ee, sizeof(bad));
    bad[i] ^= 0x04;
    fw::Settings t;
    EXPECT_FALSE(fw::decode_settings(bad, t)) << "byte " << int(i);
    EXPECT_EQ(t.range.pwm_max, 0);  // untouched: the safe default
  }
  uint8_t erased[fw::kEepromSize];
  memset(erased, 0xFF, sizeof(erased));
  EXPECT_FALSE(fw::decode_settings(erased, r));
}

TEST(Settings, CalibrationMapsRawToNormalisedAngle) {
  const CalibrationPayload c{14720, 1632};  // rest 4.5 V, stop 0.5 V
  EXPECT_EQ(fw::calibrate(14720, c), kAngleScale);
  EXPECT_EQ(fw::calibrate(1632, c), 0);
  EXPECT_EQ(fw::calibrate(16000, c), kAngleScale);  // beyond rest: clamped
  EXPECT_EQ(fw::calibrate(0, c), 0);                // beyond the stop: clamped
  EXPECT_NEAR(fw::calibrate((14720 + 1632) / 2, c), kAngleScale / 2.0, 1.0);
  const CalibrationPayload inverted{1632, 14720};  // a sensor whose output falls at rest
  EXPECT_EQ(fw::calibrate(1632, inverted), kAngleScale);
  EXPECT_EQ(fw::calibrate(14720, inverted), 0);
  EXPECT_NEAR(fw::calibrate(4904, inverted), 0.75 * kAngleScale, 2.0);
}

}  // namespace
}  // namespace valverl
