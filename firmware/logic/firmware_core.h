// The bench firmware's logic, free of registers: settings (control range and sensor
// calibration, kept in EEPROM), command handling, the link watchdog, PWM clamping and the
// sample frame of each 50 ms tick. Compiled by avr-g++ for the board (firmware/avr/main.cpp
// is the thin register layer) and by the host compiler for the unit tests.
//
// Timing (section II-A): the firmware's tick is the bench's clock. At tick k it samples the
// angle and sends sample k; the host computes u_k from it and sends it; the firmware applies
// u_k as soon as the command frame is valid, not at the next tick. So over the period
// [k, k+1] the motor sees u_{k-1} for the serial + host computation latency d and u_k for
// the rest: alpha_{k+1} depends on u_k and u_{k-1}. Because the plate responds to the
// PWM through the motor current and its own inertia, the older command, applied for
// longer, weighs more than the fresh one: |b2| > |b1| in the paper's ARX models.
#pragma once

#include <stdint.h>
#include <string.h>

#include "firmware/protocol/protocol.h"

namespace valverl {
namespace fw {

// What the firmware keeps in EEPROM.
struct Settings {
  proto::RangePayload range{0, 0};  // safe default: no drive until a range is set
  proto::CalibrationPayload calibration{proto::kRawMax, 0};
};

// EEPROM layout at address 0: magic (2) | layout version (1) | range (4) | calibration (4)
// | CRC-16 of the previous bytes (2). Erased EEPROM (0xFF) fails the magic.
constexpr uint16_t kEepromMagic = 0x5256;  // "VR"
constexpr uint8_t kEepromLayout = 1;
constexpr uint8_t kEepromSize = 13;

inline void encode_settings(const Settings& s, uint8_t* ee) {
  proto::put_u16(ee, kEepromMagic);
  ee[2] = kEepromLayout;
  proto::put_u16(ee + 3, s.range.pwm_min);
  proto::put_u16(ee + 5, s.range.pwm_max);
  proto::put_u16(ee + 7, s.calibration.raw_rest);
  proto::put_u16(ee + 9, s.calibration.raw_stop);
  proto::put_u16(ee + 11, proto::crc16(ee, 11));
}
// False (and `s` untouched) unless the bytes are a valid settings block.
inline bool decode_settings(const uint8_t* ee, Settings& s) {
  if (proto::get_u16(ee) != kEepromMagic || ee[2] != kEepromLayout) return false;
  if (proto::get_u16(ee + 11) != proto::crc16(ee, 11)) return false;
  Settings t;
  t.range.pwm_min = proto::get_u16(ee + 3);
  t.range.pwm_max = proto::get_u16(ee + 5);
  t.calibration.raw_rest = proto::get_u16(ee + 7);
  t.calibration.raw_stop = proto::get_u16(ee + 9);
  if (!proto::valid_range(t.range) || !proto::valid_calibration(t.calibration)) return false;
  s = t;
  return true;
}

// Raw oversampled reading -> normalised angle (kAngleScale = 1: at rest), clamped to [0, 1].
// Works for sensors whose reading rises or falls towards the stop.
inline uint16_t calibrate(uint16_t raw, const proto::CalibrationPayload& c) {
  int32_t num = static_cast<int32_t>(raw) - c.raw_stop;
  int32_t den = static_cast<int32_t>(c.raw_rest) - c.raw_stop;
  if (den < 0) {
    num = -num;
    den = -den;
  }
  if (den == 0 || num <= 0) return 0;
  if (num >= den) return proto::kAngleScale;
  return static_cast<uint16_t>((static_cast<uint32_t>(num) * proto::kAngleScale + den / 2) / den);
}

inline uint16_t clamp_pwm(uint16_t pwm, const proto::RangePayload& r) {
  return pwm < r.pwm_min ? r.pwm_min : (pwm > r.pwm_max ? r.pwm_max : pwm);
}

// The registers behind the logic. The AVR layer drives Timer3/UART0/EEPROM; tests record.
class Hal {
 public:
  // Sets the motor duty (0..kPwmScale, already clamped); returns the duty the timer really
  // produces after its own quantisation.
  virtual uint16_t set_pwm(uint16_t pwm) = 0;
  // Queues bytes for transmission; false if they did not fit (the frame is dropped whole).
  virtual bool send(const uint8_t* data, uint8_t n) = 0;
  // Writes the settings block to EEPROM.
  virtual void save(const uint8_t* ee, uint8_t n) = 0;
};

class FirmwareCore {
 public:
  explicit FirmwareCore(Hal& hal) : hal_(hal) {}

  // At boot: `ee` the EEPROM settings block, `watchdog_reset` whether the AVR watchdog
  // caused this reset. PWM starts at 0 and the link watchdog starts tripped: nothing drives
  // the valve before the host sends a command.
  void begin(const uint8_t* ee, bool watchdog_reset) {
    defaults_ = !decode_settings(ee, settings_);
    if (defaults_) settings_ = Settings{};
    watchdog_reset_ = watchdog_reset;
    tripped_ = true;
    ticks_since_command_ = proto::kWatchdogTicks;
    pwm_ = hal_.set_pwm(0);
  }

  // Every received byte. A PWM command is applied as soon as its frame is complete.
  void on_byte(uint8_t b) {
    decoder_.push(b);
    proto::Frame f;
    while (decoder_.next(f)) on_frame(f);
  }

  // Every 50 ms tick, with this tick's oversampled angle and current readings: runs the link
  // watchdog, then sends the sample frame.
  void on_tick(uint16_t raw, uint16_t current_raw) {
    if (ticks_since_command_ < 255) ++ticks_since_command_;
    if (ticks_since_command_ >= proto::kWatchdogTicks && !tripped_) {
      tripped_ = true;
      pwm_ = hal_.set_pwm(0);  // the spring returns the plate to rest
    }
    proto::SamplePayload s;
    s.tick = tick_++;
    s.raw = raw > proto::kRawMax ? proto::kRawMax : raw;
    s.angle = calibrate(s.raw, settings_.calibration);
    s.pwm = pwm_;
    s.current_raw = current_raw > proto::kRawMax ? proto::kRawMax : current_raw;
    s.flags = flags();
    s.ack_seq = ack_seq_;
    s.rx_errors = static_cast<uint16_t>(decoder_.frame_errors());
    uint8_t buf[proto::kMaxFrame];
    transmit(buf, proto::encode_sample(tx_seq_++, s, buf));
    rx_errors_seen_ = rx_error_total();
  }

  uint16_t pwm() const { return pwm_; }
  bool tripped() const { return tripped_; }
  const Settings& settings() const { return settings_; }
  const proto::Decoder& decoder() const { return decoder_; }
  uint32_t tick() const { return tick_; }

 private:
  uint8_t flags() const {
    uint8_t f = 0;
    if (tripped_) f |= proto::kFlagLinkTimeout;
    if (clamped_) f |= proto::kFlagClamped;
    if (rx_error_total() != rx_errors_seen_) f |= proto::kFlagRxError;
    if (watchdog_reset_) f |= proto::kFlagWatchdogReset;
    if (defaults_) f |= proto::kFlagDefaults;
    if (tx_overflow_) f |= proto::kFlagTxOverflow;
    return f;
  }
  uint32_t rx_error_total() const { return decoder_.frame_errors() + decoder_.errors(proto::kErrGarbage); }

  void on_frame(const proto::Frame& f) {
    proto::Error e = proto::kErrUnknownType;
    switch (f.type) {
      case proto::kCmdPwm: {
        uint16_t pwm = 0;
        e = proto::parse_pwm(f, pwm);
        if (e == proto::kOk) {
          const uint16_t clamped = clamp_pwm(pwm, settings_.range);
          clamped_ = clamped != pwm;
          pwm_ = hal_.set_pwm(clamped);
          ack_seq_ = f.seq;
          ticks_since_command_ = 0;
          tripped_ = false;
        }
        break;
      }
      case proto::kCmdSetRange: {
        proto::RangePayload r;
        e = proto::parse_range(f, r);
        if (e == proto::kOk) {
          settings_.range = r;
          store();
          pwm_ = hal_.set_pwm(clamp_pwm(pwm_, r));  // a narrower range applies at once
          send_info();
        }
        break;
      }
      case proto::kCmdSetCalibration: {
        proto::CalibrationPayload c;
        e = proto::parse_calibration(f, c);
        if (e == proto::kOk) {
          settings_.calibration = c;
          store();
          send_info();
        }
        break;
      }
      case proto::kCmdPing:
        e = f.len == 0 ? proto::kOk : proto::kErrBadSize;
        if (e == proto::kOk) {
          send_info();
          watchdog_reset_ = false;  // reported once in this answer: the host has been told
        }
        break;
      default:
        break;
    }
    if (e != proto::kOk) decoder_.reject(e);
  }

  void store() {
    uint8_t ee[kEepromSize];
    encode_settings(settings_, ee);
    hal_.save(ee, kEepromSize);
    defaults_ = false;
  }

  void send_info() {
    proto::InfoPayload i;
    i.flags = flags();
    i.pwm_min = settings_.range.pwm_min;
    i.pwm_max = settings_.range.pwm_max;
    i.raw_rest = settings_.calibration.raw_rest;
    i.raw_stop = settings_.calibration.raw_stop;
    uint8_t buf[proto::kMaxFrame];
    transmit(buf, proto::encode_info(tx_seq_++, i, buf));
  }

  void transmit(const uint8_t* buf, uint8_t n) {
    if (!hal_.send(buf, n)) tx_overflow_ = true;
  }

  Hal& hal_;
  proto::Decoder decoder_;
  Settings settings_;
  bool defaults_ = true;
  bool watchdog_reset_ = false;
  bool tripped_ = true;
  bool clamped_ = false;
  bool tx_overflow_ = false;
  uint16_t pwm_ = 0;  // duty applied now (after clamp and timer quantisation)
  uint8_t ticks_since_command_ = proto::kWatchdogTicks;
  uint8_t ack_seq_ = 0;
  uint8_t tx_seq_ = 0;
  uint32_t tick_ = 0;
  uint32_t rx_errors_seen_ = 0;
};

}  // namespace fw
}  // namespace valverl
