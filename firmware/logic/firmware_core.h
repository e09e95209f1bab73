// The bench firmware's logic, free of registers: settings (control range, sensor calibration
// and the fallback PI, kept in EEPROM), command handling, the link watchdog, PWM clamping, the
// sample frame of each 50 ms tick, and on-board control: the trained policy (policy.h, stored
// in flash, uploaded over the link, checked by CRC at boot) run every tick from the
// reference the board holds. Compiled by avr-g++ for the board (firmware/avr/main.cpp
// is the thin register layer) and by the host compiler for the unit tests.
//
// Timing (section II-A): the firmware's tick is the bench's clock. At tick k it samples the
// angle and sends sample k; the host computes u_k from it and sends it; the firmware applies
// u_k as soon as the command frame is valid, not at the next tick. So over the period
// [k, k+1] the motor sees u_{k-1} for the serial + host computation latency d and u_k for
// the rest: alpha_{k+1} depends on u_k (b1) and u_{k-1} (b2). The plate answers the PWM
// through the motor current and its inertia, so little of u_k shows by k+1 while u_{k-1} has
// had a period longer to act; the larger d, the more weight moves from b1 to b2. The paper's
// |b2| > |b1| needs d ~ 20 ms on valve1 (measured in the emulator: docs/bench.md).
// Two modes (proto::Mode):
//   host     the host sends a PWM command every tick; a tick that finds no valid command in
//            the last 3 ticks drives PWM 0 (link watchdog)
//   on-board at each tick the board computes u_t = policy(alpha_ref, alpha_{t-1}, alpha_t,
//            u_{t-1}) and applies it, clamped to the EEPROM range; a bad or missing model runs
//            the fallback PI (EEPROM) or, without one, PWM 0. A model with the runtime-assurance
//            module (policy.h, version 2) runs it between the inference and the PWM: a learned
//            control it rejects is replaced by the model's own PI for that tick (or, latched,
//            for the episode's rest), each episode on its own budget (board_monitor.h); the
//            sample's mode byte says when (kOnboardPiActs, kOnboardSwitched).
//            The host sends references (each
//            with the tick it starts at) and logs samples; losing the host does not stop the
//            valve mid-episode, but a reference older than the start's timeout drives PWM 0
//            (the spring returns the plate to rest) until a fresh reference arrives.
#pragma once

#include <stdint.h>
#include <string.h>

#include "../protocol/protocol.h"
#include "board_monitor.h"
#include "policy.h"

#ifdef __AVR__
#include "../avr/model_flash.h"  // ModelMem: the model in flash, read with lpm
#else
namespace valverl {
namespace fw {
// On the host the "flash" is the test's buffer.
struct ModelMem : policy::RamMem {};
}  // namespace fw
}  // namespace valverl
#endif

namespace valverl {
namespace fw {

// Where the model lives: a flash region of the ATmega2560 below 64 kB (plain lpm reads; the
// firmware's code must end below it, checked at build), written in SPM pages.
constexpr uint16_t kModelCapacity = 32768;  // flash 0x8000-0xFFFF
constexpr uint16_t kModelPage = 256;        // SPM_PAGESIZE of the ATmega2560

// What the firmware keeps in EEPROM.
struct Settings {
  proto::RangePayload range{0, 0};  // safe default: no drive until a range is set
  proto::CalibrationPayload calibration{proto::kRawMax, 0};
  proto::PiPayload pi{};  // the fallback PI of on-board mode; all zero: none
};

inline bool pi_configured(const proto::PiPayload& p) { return p.r0q != 0 || p.r1q != 0; }

// EEPROM layout at address 0: magic (2) | layout version (1) | range (4) | calibration (4)
// | fallback PI (5) | CRC-16 of the previous bytes (2). Erased EEPROM (0xFF) fails the magic;
// a layout-1 block (firmware before on-board mode) too: such a board is set up again.
constexpr uint16_t kEepromMagic = 0x5256;  // "VR"
constexpr uint8_t kEepromLayout = 2;
constexpr uint8_t kEepromSize = 18;

inline void encode_settings(const Settings& s, uint8_t* ee) {
  proto::put_u16(ee, kEepromMagic);
  ee[2] = kEepromLayout;
  proto::put_u16(ee + 3, s.range.pwm_min);
  proto::put_u16(ee + 5, s.range.pwm_max);
  proto::put_u16(ee + 7, s.calibration.raw_rest);
  proto::put_u16(ee + 9, s.calibration.raw_stop);
  proto::put_u16(ee + 11, static_cast<uint16_t>(s.pi.r0q));
  proto::put_u16(ee + 13, static_cast<uint16_t>(s.pi.r1q));
  ee[15] = s.pi.shift;
  proto::put_u16(ee + 16, proto::crc16(ee, 16));
}
// False (and `s` untouched) unless the bytes are a valid settings block.
inline bool decode_settings(const uint8_t* ee, Settings& s) {
  if (proto::get_u16(ee) != kEepromMagic || ee[2] != kEepromLayout) return false;
  if (proto::get_u16(ee + 16) != proto::crc16(ee, 16)) return false;
  Settings t;
  t.range.pwm_min = proto::get_u16(ee + 3);
  t.range.pwm_max = proto::get_u16(ee + 5);
  t.calibration.raw_rest = proto::get_u16(ee + 7);
  t.calibration.raw_stop = proto::get_u16(ee + 9);
  t.pi.r0q = static_cast<int16_t>(proto::get_u16(ee + 11));
  t.pi.r1q = static_cast<int16_t>(proto::get_u16(ee + 13));
  t.pi.shift = ee[15];
  if (!proto::valid_range(t.range) || !proto::valid_calibration(t.calibration) || t.pi.shift > 30)
    return false;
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

// The registers behind the logic. The AVR layer drives Timer3/UART0/EEPROM/SPM; tests record.
class Hal {
 public:
  // Sets the motor duty (0..kPwmScale, already clamped); returns the duty the timer really
  // produces after its own quantisation.
  virtual uint16_t set_pwm(uint16_t pwm) = 0;
  // Queues bytes for transmission; false if they did not fit (the frame is dropped whole).
  virtual bool send(const uint8_t* data, uint8_t n) = 0;
  // Writes the settings block to EEPROM.
  virtual void save(const uint8_t* ee, uint8_t n) = 0;
  // The model region, and one page of it rewritten (offset a multiple of kModelPage). False
  // if the board cannot write its flash (no bootloader service for SPM).
  virtual ModelMem model() = 0;
  virtual bool write_model_page(uint16_t offset, const uint8_t* page) = 0;
  // A free-running CPU cycle count (0 where there is none) and a marker the emulator watches
  // (1 around each inference: simavr counts its cycles exactly).
  virtual uint32_t cycles() { return 0; }
  virtual void mark(uint8_t) {}
  // Long operations (the model's CRC at boot, page writes) keep the AVR watchdog fed.
  virtual void kick() {}
  // A model passed its checks (or, with nullptr, none did): the AVR layer caches what it can.
  virtual void model_ready(const policy::Model*) {}
};

class FirmwareCore {
 public:
  explicit FirmwareCore(Hal& hal) : hal_(hal) {}

  // At boot: `ee` the EEPROM settings block, `watchdog_reset` whether the AVR watchdog
  // caused this reset. PWM starts at 0 and the link watchdog starts tripped: nothing drives
  // the valve before the host sends a command. The stored model is checked (CRC, format,
  // range) here.
  void begin(const uint8_t* ee, bool watchdog_reset) {
    defaults_ = !decode_settings(ee, settings_);
    if (defaults_) settings_ = Settings{};
    watchdog_reset_ = watchdog_reset;
    tripped_ = true;
    mode_ = proto::kModeHost;
    ticks_since_command_ = proto::kWatchdogTicks;
    pwm_ = hal_.set_pwm(0);
    check_model();
  }

  // Every received byte. A PWM command is applied as soon as its frame is complete.
  void on_byte(uint8_t b) {
    decoder_.push(b);
    proto::Frame f;
    while (decoder_.next(f)) on_frame(f);
  }

  // Every 50 ms tick, with this tick's oversampled angle reading: the link watchdog (host
  // mode) or the policy (on-board mode). Then send_sample() with the current reading.
  void on_angle(uint16_t raw) {
    last_control_ = control_;
    raw_ = raw > proto::kRawMax ? proto::kRawMax : raw;
    angle_ = calibrate(raw_, settings_.calibration);
    if (mode_ == proto::kModeOnboard) {
      onboard_tick();
      return;
    }
    if (eval_pending_) {  // at the tick, where on-board mode infers: the same cycles
      eval_pending_ = false;
      const proto::PolicyOutPayload o = infer(eval_input_, false);
      uint8_t buf[proto::kMaxFrame];
      transmit(buf, proto::encode_policy_out(answer_seq_, o, buf));
    }
    if (ticks_since_command_ < 255) ++ticks_since_command_;
    if (ticks_since_command_ >= proto::kWatchdogTicks && !tripped_) {
      tripped_ = true;
      pwm_ = hal_.set_pwm(0);  // the spring returns the plate to rest
    }
  }
  void send_sample(uint16_t current_raw) {
    proto::SamplePayload s;
    s.tick = tick_++;
    s.raw = raw_;
    s.angle = angle_;
    s.pwm = pwm_;
    s.current_raw = current_raw > proto::kRawMax ? proto::kRawMax : current_raw;
    s.flags = flags();
    s.ack_seq = ack_seq_;
    s.rx_errors = static_cast<uint16_t>(decoder_.frame_errors());
    s.control = control_;
    s.reference = mode_ == proto::kModeOnboard ? reference_ : 0;
    s.mode = mode_byte();
    s.last_control = last_control_;
    uint8_t buf[proto::kMaxFrame];
    transmit(buf, proto::encode_sample(tx_seq_++, s, buf));
    rx_errors_seen_ = rx_error_total();
    mode_rejected_ = false;
  }
  void on_tick(uint16_t raw, uint16_t current_raw) {
    on_angle(raw);
    send_sample(current_raw);
  }

  uint16_t pwm() const { return pwm_; }
  bool tripped() const { return tripped_; }
  const Settings& settings() const { return settings_; }
  const proto::Decoder& decoder() const { return decoder_; }
  uint32_t tick() const { return tick_; }
  uint8_t mode() const { return mode_; }
  uint8_t model_status() const { return model_status_; }
  uint16_t reference() const { return reference_; }

 private:
  uint8_t flags() const {
    uint8_t f = 0;
    if (tripped_ && mode_ == proto::kModeHost) f |= proto::kFlagLinkTimeout;
    if (clamped_) f |= proto::kFlagClamped;
    if (rx_error_total() != rx_errors_seen_) f |= proto::kFlagRxError;
    if (watchdog_reset_) f |= proto::kFlagWatchdogReset;
    if (defaults_) f |= proto::kFlagDefaults;
    if (tx_overflow_) f |= proto::kFlagTxOverflow;
    if (mode_rejected_) f |= proto::kFlagModeRejected;
    return f;
  }
  uint8_t mode_byte() const {
    uint8_t m = mode_;
    if (mode_ != proto::kModeOnboard) return m;
    if (stale_) m |= proto::kOnboardStale;
    if (model_status_ != policy::kModelOk)
      m |= pi_configured(settings_.pi) ? proto::kOnboardFallback : proto::kOnboardNoController;
    if (decision_ == kDecisionRejected) m |= proto::kOnboardPiActs;
    if (decision_ == kDecisionSwitched) m |= proto::kOnboardPiActs | proto::kOnboardSwitched;
    return m;
  }
  uint32_t rx_error_total() const {
    return decoder_.frame_errors() + decoder_.errors(proto::kErrGarbage);
  }

  void check_model() {
    if (uploading_) return;
    hal_.kick();
    hal_.model_ready(nullptr);
    model_status_ = policy::parse(hal_.model(), kModelCapacity, settings_.range, model_);
    assured_ = model_status_ == policy::kModelOk && model_.monitor != 0;
    if (assured_) monitor_.configure(read_monitor(hal_.model(), model_));
    if (model_status_ == policy::kModelOk) hal_.model_ready(&model_);
    hal_.kick();
  }

  // The controller of on-board mode on one observation; `tick`: a control tick of an episode,
  // where the decision module (if the model has one) checks the learned control (an evaluation
  // request is the actor alone, and leaves the module's episode as it was).
  proto::PolicyOutPayload infer(const policy::Input& x, bool tick) {
    proto::PolicyOutPayload o;
    o.status = model_status_;
    decision_ = kDecisionNone;
    if (model_status_ == policy::kModelOk) {
      const uint32_t c0 = hal_.cycles();
      hal_.mark(1);
      policy::Output y = policy::run(hal_.model(), model_, x, scratch_);
      if (tick && assured_) {
        monitor_.observe(x.reference, x.previous_angle, x.angle, x.previous_control);
        if (monitor_.switched() || !monitor_.accept(y.control)) y.control = y.guide;
        decision_ = monitor_.decision();
        monitor_.applied(y.control);
      }
      hal_.mark(0);
      last_cycles_ = hal_.cycles() - c0;
      o.cycles = last_cycles_;
      o.control = y.control;
      o.action = y.action;
      o.guide = y.guide;
    } else if (pi_configured(settings_.pi)) {
      const policy::PiGains g{settings_.pi.r0q, settings_.pi.r1q, settings_.pi.shift};
      o.guide = o.control =
          policy::pi_control(x, g, settings_.range.pwm_min, settings_.range.pwm_max);
    }  // else: no controller, PWM 0
    o.control = clamp_pwm(o.control, settings_.range);
    return o;
  }

  void apply_onboard() {
    policy::Input x;
    x.reference = reference_;
    x.previous_angle = previous_angle_;
    x.angle = angle_;
    x.previous_control = previous_control_;
    control_ = infer(x, true).control;
    pwm_ = hal_.set_pwm(control_);
    previous_control_ = control_;
    previous_angle_ = angle_;
  }

  void onboard_tick() {
    // References due at this tick (the sample about to be sent is number tick_).
    while (queued_ > 0 && queue_[0].tick <= tick_) {
      reference_ = queue_[0].reference;
      for (uint8_t i = 1; i < queued_; ++i) queue_[i - 1] = queue_[i];
      --queued_;
    }
    if (ticks_since_reference_ < 0xFFFF) ++ticks_since_reference_;
    if (ticks_since_reference_ > timeout_ticks_) {
      decision_ = kDecisionNone;
      if (!stale_) {
        stale_ = true;
        control_ = 0;
        previous_control_ = 0;
        pwm_ = hal_.set_pwm(0);  // the spring returns the plate to rest
      }
      previous_angle_ = angle_;
      return;
    }
    apply_onboard();
  }

  void on_frame(const proto::Frame& f) {
    proto::Error e = proto::kErrUnknownType;
    if (proto::expects_answer(f.type)) answer_seq_ = f.seq;  // what its answer carries
    const bool onboard = mode_ == proto::kModeOnboard;
    switch (f.type) {
      case proto::kCmdPwm: {
        uint16_t pwm = 0;
        e = proto::parse_pwm(f, pwm);
        if (e == proto::kOk && onboard) e = proto::kErrMode;  // the policy drives the valve
        if (e == proto::kOk) {
          const uint16_t clamped = clamp_pwm(pwm, settings_.range);
          clamped_ = clamped != pwm;
          control_ = clamped;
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
        if (e == proto::kOk && onboard) e = proto::kErrMode;
        if (e == proto::kOk) {
          settings_.range = r;
          store();
          pwm_ = hal_.set_pwm(clamp_pwm(pwm_, r));  // a narrower range applies at once
          check_model();  // a model trained for another range does not run
          send_info();
        }
        break;
      }
      case proto::kCmdSetCalibration: {
        proto::CalibrationPayload c;
        e = proto::parse_calibration(f, c);
        if (e == proto::kOk && onboard) e = proto::kErrMode;
        if (e == proto::kOk) {
          settings_.calibration = c;
          store();
          send_info();
        }
        break;
      }
      case proto::kCmdSetPi: {
        proto::PiPayload g;
        e = proto::parse_pi(f, g);
        if (e == proto::kOk && onboard) e = proto::kErrMode;
        if (e == proto::kOk) {
          settings_.pi = g;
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
      case proto::kCmdOnboardStart: {
        proto::StartPayload s;
        e = proto::parse_start(f, s);
        if (e == proto::kOk && uploading_) e = proto::kErrMode;
        if (e == proto::kOk) {
          mode_ = proto::kModeOnboard;
          reference_ = s.reference;
          queued_ = 0;
          timeout_ticks_ = s.timeout_ticks;
          ticks_since_reference_ = 0;
          stale_ = false;
          tripped_ = false;
          previous_angle_ = angle_;  // x_0 = [ref, alpha_0, alpha_0, u_{-1}], as the task's
          previous_control_ = clamp_pwm(s.previous_control, settings_.range);
          monitor_.begin();  // an episode: the module's budget starts afresh
          ack_seq_ = f.seq;
          apply_onboard();  // at once, from the last sample, as a host command would be
        }
        break;
      }
      case proto::kCmdReference: {
        proto::ReferencePayload r;
        e = proto::parse_reference(f, r);
        if (e == proto::kOk && !onboard) e = proto::kErrMode;
        if (e == proto::kOk && queued_ == proto::kReferenceQueue) e = proto::kErrFieldRange;
        if (e == proto::kOk) {
          queue_[queued_++] = r;
          ticks_since_reference_ = 0;
          ack_seq_ = f.seq;
          if (stale_) {  // resume from rest
            stale_ = false;
            previous_control_ = 0;
            previous_angle_ = angle_;
            monitor_.begin();
          }
        }
        break;
      }
      case proto::kCmdOnboardStop:
        e = f.len == 0 ? proto::kOk : proto::kErrBadSize;
        if (e == proto::kOk) {
          mode_ = proto::kModeHost;
          queued_ = 0;
          stale_ = false;
          control_ = 0;
          pwm_ = hal_.set_pwm(0);
          tripped_ = true;  // as at boot: nothing drives the valve until a command
          ticks_since_command_ = proto::kWatchdogTicks;
          ack_seq_ = f.seq;
        }
        break;
      case proto::kCmdEvalPolicy: {
        proto::EvalPayload q;
        e = proto::parse_eval(f, q);
        if (e == proto::kOk && onboard) e = proto::kErrMode;  // would delay the tick
        if (e == proto::kOk) {  // answered at the next tick (on_angle)
          eval_input_ = {q.reference, q.previous_angle, q.angle, q.previous_control};
          eval_pending_ = true;
        }
        break;
      }
      case proto::kCmdModelBegin:
      case proto::kCmdModelChunk:
      case proto::kCmdModelCommit:
        e = onboard ? proto::kErrMode : on_upload(f);
        break;
      default:
        break;
    }
    if (e != proto::kOk) {
      decoder_.reject(e);
      if (e == proto::kErrMode) mode_rejected_ = true;
      if (e != proto::kErrUnknownType &&
          (f.type == proto::kCmdModelBegin || f.type == proto::kCmdModelChunk))
        send_ack(static_cast<uint8_t>(e));
    }
  }

  // Upload: begin (size, CRC) erases the model's first page, chunks arrive in order and fill
  // one page buffer, each full page is written, commit checks the stored bytes.
  proto::Error on_upload(const proto::Frame& f) {
    if (f.type == proto::kCmdModelBegin) {
      if (f.len != 4) return proto::kErrBadSize;
      const uint16_t size = proto::get_u16(f.payload);
      if (size < policy::kHeaderSize + 2 || size > kModelCapacity) return proto::kErrFieldRange;
      upload_size_ = size;
      upload_crc_ = proto::get_u16(f.payload + 2);
      cursor_ = 0;
      uploading_ = true;
      model_status_ = policy::kModelUploading;
      hal_.model_ready(nullptr);
      memset(page_, 0xFF, sizeof(page_));
      if (!hal_.write_model_page(0, page_)) {  // the old model is gone before the new comes
        uploading_ = false;
        model_status_ = policy::kModelMissing;
        send_ack(kAckNoFlash);
        return proto::kOk;
      }
      send_ack(0);
      return proto::kOk;
    }
    if (f.type == proto::kCmdModelChunk) {
      if (f.len < 3 || f.len > 2 + proto::kChunkSize) return proto::kErrBadSize;
      const uint16_t offset = proto::get_u16(f.payload);
      const uint8_t n = static_cast<uint8_t>(f.len - 2);
      if (!uploading_ || offset != cursor_ || cursor_ + n > upload_size_)
        return proto::kErrFieldRange;
      for (uint8_t i = 0; i < n; ++i) page_[(cursor_ + i) % kModelPage] = f.payload[2 + i];
      const uint16_t page_start = static_cast<uint16_t>(cursor_ - cursor_ % kModelPage);
      cursor_ = static_cast<uint16_t>(cursor_ + n);
      if (cursor_ % kModelPage == 0 || cursor_ == upload_size_) {
        if (!hal_.write_model_page(page_start, page_)) {
          send_ack(kAckNoFlash);
          return proto::kOk;
        }
        memset(page_, 0xFF, sizeof(page_));
      }
      send_ack(0);
      return proto::kOk;
    }
    // commit
    if (f.len != 0) return proto::kErrBadSize;
    if (!uploading_ || cursor_ != upload_size_) return proto::kErrFieldRange;
    uploading_ = false;
    check_model();
    if (model_status_ == policy::kModelOk && model_.crc != upload_crc_)
      model_status_ = policy::kModelBadCrc;
    send_info();
    return proto::kOk;
  }

  static constexpr uint8_t kAckNoFlash = 0xF0;  // the flash cannot be written on this board

  void send_ack(uint8_t status) {
    proto::ModelAckPayload a;
    a.status = status;
    a.next = cursor_;
    uint8_t buf[proto::kMaxFrame];
    transmit(buf, proto::encode_model_ack(answer_seq_, a, buf));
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
    i.mode = mode_;
    i.model_status = model_status_;
    if (model_status_ == policy::kModelOk) {
      i.model_crc = model_.crc;
      i.model_id = model_.id;
      i.model_kind = static_cast<uint8_t>(model_.kind | (assured_ ? policy::kAssuredKind : 0));
    }
    i.pi_configured = pi_configured(settings_.pi) ? 1 : 0;
    i.last_cycles = last_cycles_;
    uint8_t buf[proto::kMaxFrame];
    transmit(buf, proto::encode_info(answer_seq_, i, buf));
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
  bool mode_rejected_ = false;
  uint16_t pwm_ = 0;           // duty applied now (after clamp and timer quantisation)
  uint16_t control_ = 0;       // the control asked of the timer this tick (1/10000)
  uint16_t last_control_ = 0;  // control_ over the period before this tick
  uint16_t raw_ = 0, angle_ = 0;
  uint8_t ticks_since_command_ = proto::kWatchdogTicks;
  uint8_t ack_seq_ = 0;
  uint8_t tx_seq_ = 0;      // samples' frame counter
  uint8_t answer_seq_ = 0;  // seq of the last request: the frame seq of its answer
  uint32_t tick_ = 0;
  uint32_t rx_errors_seen_ = 0;
  // On-board mode.
  uint8_t mode_ = proto::kModeHost;
  uint16_t reference_ = 0;
  proto::ReferencePayload queue_[proto::kReferenceQueue];
  uint8_t queued_ = 0;
  uint16_t timeout_ticks_ = 20;
  uint16_t ticks_since_reference_ = 0;
  bool stale_ = false;
  uint16_t previous_angle_ = 0, previous_control_ = 0;
  // The model.
  uint8_t model_status_ = policy::kModelMissing;
  policy::Model model_;
  policy::Scratch scratch_;
  uint32_t last_cycles_ = 0;
  // The runtime-assurance module of a version-2 model, and its last tick's decision.
  bool assured_ = false;
  BoardMonitor monitor_;
  uint8_t decision_ = kDecisionNone;
  bool eval_pending_ = false;  // an evaluation request, answered at the next tick
  policy::Input eval_input_;
  // Upload.
  bool uploading_ = false;
  uint16_t upload_size_ = 0, upload_crc_ = 0, cursor_ = 0;
  uint8_t page_[kModelPage];
};

}  // namespace fw
}  // namespace valverl
