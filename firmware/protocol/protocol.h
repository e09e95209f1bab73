// The serial protocol between the bench firmware (ATmega2560) and the host. One header,
// compiled by avr-g++ 5.4 (C++14, no standard library) and by the host compiler, so both
// ends share every constant and the decoder is unit-tested and fuzzed on the host.
//
// Frame:  0xA5 | len | type | seq | payload[len] | crc_lo | crc_hi
//   len  payload bytes (0..kMaxPayload); a larger len is rejected at once, so garbage that
//        happens to contain 0xA5 rarely swallows the bytes after it
//   seq  the sender's frame counter (mod 256); an answer (info, policy out, model ack)
//        carries the seq of the request it answers, so a late answer to an earlier request
//        (a repeated ping's) is never taken for the answer to the next; a sample frame
//        echoes the seq of the last command the firmware applied in its payload (ack_seq),
//        which is how the host knows which sample followed its command
//   crc  CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over len, type, seq and payload
// Multi-byte fields are little-endian (the AVR's and x86's order).
//
// Units: PWM duty in 1/10000 (kPwmScale), calibrated angle in 1/65535 (kAngleScale), raw
// angle = sum of kOversample 10-bit ADC conversions (0..kRawMax).
#pragma once

#include <math.h>
#include <stdint.h>
#include <string.h>

namespace valverl {
namespace proto {

constexpr uint8_t kStart = 0xA5;
// Bumped on any incompatible change (2: on-board control; 3: answers carry their request's seq).
constexpr uint8_t kVersion = 3;
constexpr uint8_t kMaxPayload = 24;
constexpr uint8_t kHeaderSize = 4;  // start, len, type, seq
constexpr uint8_t kMaxFrame = kHeaderSize + kMaxPayload + 2;
constexpr uint16_t kPwmScale = 10000;    // duty 1.0
constexpr uint16_t kAngleScale = 65535;  // normalised angle 1.0
constexpr uint8_t kOversample = 16;      // ADC conversions summed per raw angle
constexpr uint16_t kRawMax = 1023u * kOversample;

// Frame types. Host -> firmware below 0x80, firmware -> host from 0x80.
enum Type : uint8_t {
  kCmdPwm = 0x01,             // u16 pwm
  kCmdSetRange = 0x02,        // u16 pwm_min, u16 pwm_max (stored in EEPROM)
  kCmdSetCalibration = 0x03,  // u16 raw_rest (angle 1), u16 raw_stop (angle 0) (EEPROM)
  kCmdPing = 0x04,            // empty; answered by kInfo
  kCmdSetPi = 0x05,           // PiPayload: the fallback PI of on-board mode (EEPROM); kInfo
  kCmdOnboardStart = 0x06,    // StartPayload: the board runs the policy from now on
  kCmdReference = 0x07,       // ReferencePayload: the reference from a given tick on
  kCmdOnboardStop = 0x08,     // empty: back to host mode, PWM 0
  kCmdEvalPolicy = 0x09,      // EvalPayload: one inference on it at the next tick; kPolicyOut
  kCmdModelBegin = 0x0A,      // u16 size, u16 crc: starts an upload (host mode); kModelAck
  kCmdModelChunk = 0x0B,      // u16 offset, up to kChunkSize bytes; kModelAck
  kCmdModelCommit = 0x0C,     // empty: checks the upload's CRC and format; kInfo
  kSample = 0x81,             // SamplePayload, once per 50 ms tick
  kInfo = 0x82,               // InfoPayload, answers ping and settings commands
  kPolicyOut = 0x83,          // PolicyOutPayload, answers kCmdEvalPolicy
  kModelAck = 0x84,           // ModelAckPayload, answers kCmdModelBegin and kCmdModelChunk
};

// Host frames the firmware answers with a frame of its own (the emulator's virtual clock
// does not stop for the host while such an answer is due).
inline bool expects_answer(uint8_t type) {
  return type == kCmdSetRange || type == kCmdSetCalibration || type == kCmdPing ||
         type == kCmdSetPi || type == kCmdEvalPolicy || type == kCmdModelBegin ||
         type == kCmdModelChunk || type == kCmdModelCommit;
}
inline bool is_answer(uint8_t type) {
  return type == kInfo || type == kPolicyOut || type == kModelAck;
}

// The controller that drives the valve (SamplePayload::mode, InfoPayload::mode).
enum Mode : uint8_t {
  kModeHost = 0,     // the host sends a PWM command every tick (link watchdog: 3 ticks)
  kModeOnboard = 1,  // the board runs the policy every tick from the reference it holds
};
// On-board state bits of SamplePayload::mode, above the mode in bits 0-1.
enum OnboardFlag : uint8_t {
  kOnboardStale = 1u << 2,         // the reference is older than the timeout: PWM 0 (rest)
  kOnboardFallback = 1u << 3,      // no valid model: the fallback PI drives the valve
  kOnboardNoController = 1u << 4,  // no valid model and no fallback PI: PWM 0
  kOnboardPiActs = 1u << 5,        // the model's decision module rejected the learned control:
                                   // the model's PI drives the valve this tick
  kOnboardSwitched = 1u << 6,      // ... and for the episode's rest (a latching module)
};

// Fault and status flags of a sample frame.
enum Flag : uint8_t {
  kFlagLinkTimeout = 1u << 0,    // no valid PWM command for kWatchdogTicks ticks: PWM forced 0
  kFlagClamped = 1u << 1,        // the last PWM command was outside the EEPROM range
  kFlagRxError = 1u << 2,        // a frame was rejected since the previous sample
  kFlagWatchdogReset = 1u << 3,  // the AVR watchdog reset a hung firmware (sticky)
  kFlagDefaults = 1u << 4,       // EEPROM settings invalid: safe defaults in use (range [0, 0])
  kFlagTxOverflow = 1u << 5,     // the transmit buffer was full and a frame was dropped
  kFlagModeRejected = 1u << 6,   // a command not allowed in the current mode was refused
};
// Flags that mean the bench is not doing what the host asked: the host ends the episode.
constexpr uint8_t kFatalFlags = kFlagLinkTimeout | kFlagWatchdogReset;

constexpr uint8_t kWatchdogTicks = 3;  // ticks without a valid PWM command before PWM 0

struct SamplePayload {
  uint32_t tick = 0;          // 50 ms ticks since reset
  uint16_t raw = 0;           // oversampled angle sensor reading (0..kRawMax)
  uint16_t angle = 0;         // calibrated normalised angle (0..kAngleScale)
  uint16_t pwm = 0;           // duty applied during this tick (0..kPwmScale)
  uint16_t current_raw = 0;   // oversampled motor current sense (A0), 0..kRawMax
  uint8_t flags = 0;          // Flag bits
  uint8_t ack_seq = 0;        // seq of the last PWM command applied
  uint16_t rx_errors = 0;     // frames rejected by the firmware since reset (wraps)
  uint16_t control = 0;       // the control computed for this tick (1/10000, before the timer)
  uint16_t reference = 0;     // the reference in force (on-board mode), 1/65535
  uint8_t mode = 0;           // Mode in bits 0-1, OnboardFlag bits
  uint16_t last_control = 0;  // the control held over the period that ended at this tick
};
constexpr uint8_t kSampleSize = 23;

struct InfoPayload {
  uint8_t version = kVersion;  // protocol version
  uint8_t flags = 0;           // Flag bits, as in samples
  uint16_t pwm_min = 0;        // control range in EEPROM
  uint16_t pwm_max = 0;
  uint16_t raw_rest = 0;  // calibration in EEPROM
  uint16_t raw_stop = 0;
  uint16_t period_ms = 50;    // the tick period
  uint8_t mode = 0;           // Mode
  uint8_t model_status = 1;   // policy::Status of the stored model (1: missing)
  uint16_t model_crc = 0;     // CRC of the stored model (0 unless its status is ok)
  uint16_t model_id = 0;      // the exporter's id of the model (CRC of its policy.pt)
  uint8_t model_kind = 0;     // policy::Kind (0 unless ok)
  uint8_t pi_configured = 0;  // 1: a fallback PI is stored in EEPROM
  uint32_t last_cycles = 0;   // CPU cycles of the last inference (the board's own timer)
};
constexpr uint8_t kInfoSize = 24;

struct PiPayload {
  int16_t r0q = 0;  // eq. 1 in the board's units: delta u [1/10000] =
  int16_t r1q = 0;  //   (r0q (ref - a_t) + r1q (ref - a_prev)) >> shift, angles in 1/65535
  uint8_t shift = 0;
};
constexpr uint8_t kPiSize = 5;

struct StartPayload {
  uint16_t reference = 0;         // 1/65535
  uint16_t previous_control = 0;  // u_{t-1} for the first step (1/10000)
  uint16_t timeout_ticks = 20;    // a reference older than this sends the valve to rest
};
constexpr uint8_t kStartSize = 6;

struct ReferencePayload {
  uint16_t reference = 0;  // 1/65535
  uint32_t tick = 0;       // in force from this tick on (a past tick: from the next one)
};
constexpr uint8_t kReferenceSize = 6;
constexpr uint8_t kReferenceQueue = 4;  // references the board holds ahead

struct EvalPayload {
  uint16_t reference = 0, previous_angle = 0, angle = 0;  // 1/65535
  uint16_t previous_control = 0;                          // 1/10000
};
constexpr uint8_t kEvalSize = 8;

struct PolicyOutPayload {
  uint16_t control = 0;  // 1/10000
  int16_t action = 0;    // a in Q15
  uint16_t guide = 0;    // the PI's control (guided models, fallback), 1/10000
  uint32_t cycles = 0;   // CPU cycles of this inference (the board's own timer)
  uint8_t status = 0;    // policy::Status of the model used (ok, or why the fallback ran)
};
constexpr uint8_t kPolicyOutSize = 11;

constexpr uint8_t kChunkSize = 16;
struct ModelAckPayload {
  uint8_t status = 0;  // 0: accepted; else a policy::Status or kErr* of why not
  uint16_t next = 0;   // the offset the firmware expects next
};
constexpr uint8_t kModelAckSize = 3;

struct RangePayload {
  uint16_t pwm_min = 0;
  uint16_t pwm_max = 0;
};
struct CalibrationPayload {
  uint16_t raw_rest = kRawMax;  // reading with the plate at rest (normalised angle 1)
  uint16_t raw_stop = 0;        // reading with the plate at the driven stop (angle 0)
};

// Why a frame or a message was rejected. Every kind has its own counter.
enum Error : uint8_t {
  kOk = 0,
  kErrGarbage,      // a byte outside any frame (counted per byte)
  kErrBadLength,    // len > kMaxPayload
  kErrBadCrc,       // CRC mismatch
  kErrUnknownType,  // a valid frame of a type the receiver does not handle
  kErrBadSize,      // a valid frame whose len does not match its type
  kErrFieldRange,   // a field outside its range (pwm > kPwmScale, min > max, ...)
  kErrMode,         // a valid command the current mode does not take (PWM in on-board mode)
  kErrorKinds
};

inline const char* error_name(uint8_t e) {
  switch (e) {
    case kOk:
      return "ok";
    case kErrGarbage:
      return "garbage byte";
    case kErrBadLength:
      return "bad length";
    case kErrBadCrc:
      return "bad CRC";
    case kErrUnknownType:
      return "unknown type";
    case kErrBadSize:
      return "bad payload size";
    case kErrFieldRange:
      return "field out of range";
    case kErrMode:
      return "not in this mode";
    default:
      return "?";
  }
}

inline uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  crc ^= static_cast<uint16_t>(byte) << 8;
  for (uint8_t i = 0; i < 8; ++i)
    crc = (crc & 0x8000u) ? static_cast<uint16_t>((crc << 1) ^ 0x1021u)
                          : static_cast<uint16_t>(crc << 1);
  return crc;
}
inline uint16_t crc16(const uint8_t* data, uint8_t n, uint16_t crc = 0xFFFFu) {
  for (uint8_t i = 0; i < n; ++i) crc = crc16_update(crc, data[i]);
  return crc;
}

// ---- little-endian field access --------------------------------------------------------

inline void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}
inline void put_u32(uint8_t* p, uint32_t v) {
  put_u16(p, static_cast<uint16_t>(v));
  put_u16(p + 2, static_cast<uint16_t>(v >> 16));
}
inline uint16_t get_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
inline uint32_t get_u32(const uint8_t* p) {
  return get_u16(p) | (static_cast<uint32_t>(get_u16(p + 2)) << 16);
}

struct Frame {
  uint8_t type = 0;
  uint8_t seq = 0;
  uint8_t len = 0;
  uint8_t payload[kMaxPayload] = {};
};

// Writes a frame into `out` (at least kMaxFrame bytes); returns its size, 0 if len is too big.
inline uint8_t encode(uint8_t type, uint8_t seq, const uint8_t* payload, uint8_t len,
                      uint8_t* out) {
  if (len > kMaxPayload) return 0;
  out[0] = kStart;
  out[1] = len;
  out[2] = type;
  out[3] = seq;
  if (len) memcpy(out + kHeaderSize, payload, len);
  const uint16_t crc = crc16(out + 1, static_cast<uint8_t>(3 + len));
  put_u16(out + kHeaderSize + len, crc);
  return static_cast<uint8_t>(kHeaderSize + len + 2);
}

// ---- messages ---------------------------------------------------------------------------

inline uint8_t encode_pwm(uint8_t seq, uint16_t pwm, uint8_t* out) {
  uint8_t p[2];
  put_u16(p, pwm);
  return encode(kCmdPwm, seq, p, 2, out);
}
inline uint8_t encode_range(uint8_t seq, const RangePayload& r, uint8_t* out) {
  uint8_t p[4];
  put_u16(p, r.pwm_min);
  put_u16(p + 2, r.pwm_max);
  return encode(kCmdSetRange, seq, p, 4, out);
}
inline uint8_t encode_calibration(uint8_t seq, const CalibrationPayload& c, uint8_t* out) {
  uint8_t p[4];
  put_u16(p, c.raw_rest);
  put_u16(p + 2, c.raw_stop);
  return encode(kCmdSetCalibration, seq, p, 4, out);
}
inline uint8_t encode_ping(uint8_t seq, uint8_t* out) {
  return encode(kCmdPing, seq, nullptr, 0, out);
}

inline uint8_t encode_sample(uint8_t seq, const SamplePayload& s, uint8_t* out) {
  uint8_t p[kSampleSize];
  put_u32(p, s.tick);
  put_u16(p + 4, s.raw);
  put_u16(p + 6, s.angle);
  put_u16(p + 8, s.pwm);
  put_u16(p + 10, s.current_raw);
  p[12] = s.flags;
  p[13] = s.ack_seq;
  put_u16(p + 14, s.rx_errors);
  put_u16(p + 16, s.control);
  put_u16(p + 18, s.reference);
  p[20] = s.mode;
  put_u16(p + 21, s.last_control);
  return encode(kSample, seq, p, kSampleSize, out);
}
inline uint8_t encode_info(uint8_t seq, const InfoPayload& i, uint8_t* out) {
  uint8_t p[kInfoSize];
  p[0] = i.version;
  p[1] = i.flags;
  put_u16(p + 2, i.pwm_min);
  put_u16(p + 4, i.pwm_max);
  put_u16(p + 6, i.raw_rest);
  put_u16(p + 8, i.raw_stop);
  put_u16(p + 10, i.period_ms);
  p[12] = i.mode;
  p[13] = i.model_status;
  put_u16(p + 14, i.model_crc);
  put_u16(p + 16, i.model_id);
  p[18] = i.model_kind;
  p[19] = i.pi_configured;
  put_u32(p + 20, i.last_cycles);
  return encode(kInfo, seq, p, kInfoSize, out);
}
inline uint8_t encode_policy_out(uint8_t seq, const PolicyOutPayload& o, uint8_t* out) {
  uint8_t p[kPolicyOutSize];
  put_u16(p, o.control);
  put_u16(p + 2, static_cast<uint16_t>(o.action));
  put_u16(p + 4, o.guide);
  put_u32(p + 6, o.cycles);
  p[10] = o.status;
  return encode(kPolicyOut, seq, p, kPolicyOutSize, out);
}
inline uint8_t encode_model_ack(uint8_t seq, const ModelAckPayload& a, uint8_t* out) {
  uint8_t p[kModelAckSize];
  p[0] = a.status;
  put_u16(p + 1, a.next);
  return encode(kModelAck, seq, p, kModelAckSize, out);
}

inline uint8_t encode_pi(uint8_t seq, const PiPayload& g, uint8_t* out) {
  uint8_t p[kPiSize];
  put_u16(p, static_cast<uint16_t>(g.r0q));
  put_u16(p + 2, static_cast<uint16_t>(g.r1q));
  p[4] = g.shift;
  return encode(kCmdSetPi, seq, p, kPiSize, out);
}
inline uint8_t encode_start(uint8_t seq, const StartPayload& s, uint8_t* out) {
  uint8_t p[kStartSize];
  put_u16(p, s.reference);
  put_u16(p + 2, s.previous_control);
  put_u16(p + 4, s.timeout_ticks);
  return encode(kCmdOnboardStart, seq, p, kStartSize, out);
}
inline uint8_t encode_reference(uint8_t seq, const ReferencePayload& r, uint8_t* out) {
  uint8_t p[kReferenceSize];
  put_u16(p, r.reference);
  put_u32(p + 2, r.tick);
  return encode(kCmdReference, seq, p, kReferenceSize, out);
}
inline uint8_t encode_stop(uint8_t seq, uint8_t* out) {
  return encode(kCmdOnboardStop, seq, nullptr, 0, out);
}
inline uint8_t encode_eval(uint8_t seq, const EvalPayload& e, uint8_t* out) {
  uint8_t p[kEvalSize];
  put_u16(p, e.reference);
  put_u16(p + 2, e.previous_angle);
  put_u16(p + 4, e.angle);
  put_u16(p + 6, e.previous_control);
  return encode(kCmdEvalPolicy, seq, p, kEvalSize, out);
}
inline uint8_t encode_model_begin(uint8_t seq, uint16_t size, uint16_t crc, uint8_t* out) {
  uint8_t p[4];
  put_u16(p, size);
  put_u16(p + 2, crc);
  return encode(kCmdModelBegin, seq, p, 4, out);
}
inline uint8_t encode_model_chunk(uint8_t seq, uint16_t offset, const uint8_t* data, uint8_t n,
                                  uint8_t* out) {
  uint8_t p[2 + kChunkSize];
  if (n > kChunkSize) return 0;
  put_u16(p, offset);
  memcpy(p + 2, data, n);
  return encode(kCmdModelChunk, seq, p, static_cast<uint8_t>(2 + n), out);
}
inline uint8_t encode_model_commit(uint8_t seq, uint8_t* out) {
  return encode(kCmdModelCommit, seq, nullptr, 0, out);
}

// Field checks shared by both ends.
inline bool valid_range(const RangePayload& r) {
  return r.pwm_min <= r.pwm_max && r.pwm_max <= kPwmScale;
}
inline bool valid_calibration(const CalibrationPayload& c) {
  // Both ends within the oversampled ADC range and far enough apart to be a real sensor
  // travel (64 raw = 4 LSB of the 10-bit ADC).
  const int32_t span = static_cast<int32_t>(c.raw_rest) - static_cast<int32_t>(c.raw_stop);
  return c.raw_rest <= kRawMax && c.raw_stop <= kRawMax && (span >= 64 || span <= -64);
}

inline Error parse_pwm(const Frame& f, uint16_t& pwm) {
  if (f.type != kCmdPwm) return kErrUnknownType;
  if (f.len != 2) return kErrBadSize;
  pwm = get_u16(f.payload);
  return pwm <= kPwmScale ? kOk : kErrFieldRange;
}
inline Error parse_range(const Frame& f, RangePayload& r) {
  if (f.type != kCmdSetRange) return kErrUnknownType;
  if (f.len != 4) return kErrBadSize;
  r.pwm_min = get_u16(f.payload);
  r.pwm_max = get_u16(f.payload + 2);
  return valid_range(r) ? kOk : kErrFieldRange;
}
inline Error parse_calibration(const Frame& f, CalibrationPayload& c) {
  if (f.type != kCmdSetCalibration) return kErrUnknownType;
  if (f.len != 4) return kErrBadSize;
  c.raw_rest = get_u16(f.payload);
  c.raw_stop = get_u16(f.payload + 2);
  return valid_calibration(c) ? kOk : kErrFieldRange;
}
inline Error parse_sample(const Frame& f, SamplePayload& s) {
  if (f.type != kSample) return kErrUnknownType;
  if (f.len != kSampleSize) return kErrBadSize;
  s.tick = get_u32(f.payload);
  s.raw = get_u16(f.payload + 4);
  s.angle = get_u16(f.payload + 6);
  s.pwm = get_u16(f.payload + 8);
  s.current_raw = get_u16(f.payload + 10);
  s.flags = f.payload[12];
  s.ack_seq = f.payload[13];
  s.rx_errors = get_u16(f.payload + 14);
  s.control = get_u16(f.payload + 16);
  s.reference = get_u16(f.payload + 18);
  s.mode = f.payload[20];
  s.last_control = get_u16(f.payload + 21);
  return s.raw <= kRawMax && s.pwm <= kPwmScale && s.current_raw <= kRawMax ? kOk : kErrFieldRange;
}
inline Error parse_info(const Frame& f, InfoPayload& i) {
  if (f.type != kInfo) return kErrUnknownType;
  if (f.len != kInfoSize) return kErrBadSize;
  i.version = f.payload[0];
  i.flags = f.payload[1];
  i.pwm_min = get_u16(f.payload + 2);
  i.pwm_max = get_u16(f.payload + 4);
  i.raw_rest = get_u16(f.payload + 6);
  i.raw_stop = get_u16(f.payload + 8);
  i.period_ms = get_u16(f.payload + 10);
  i.mode = f.payload[12];
  i.model_status = f.payload[13];
  i.model_crc = get_u16(f.payload + 14);
  i.model_id = get_u16(f.payload + 16);
  i.model_kind = f.payload[18];
  i.pi_configured = f.payload[19];
  i.last_cycles = get_u32(f.payload + 20);
  RangePayload r{i.pwm_min, i.pwm_max};
  return valid_range(r) && i.raw_rest <= kRawMax && i.raw_stop <= kRawMax ? kOk : kErrFieldRange;
}

inline Error parse_pi(const Frame& f, PiPayload& g) {
  if (f.type != kCmdSetPi) return kErrUnknownType;
  if (f.len != kPiSize) return kErrBadSize;
  g.r0q = static_cast<int16_t>(get_u16(f.payload));
  g.r1q = static_cast<int16_t>(get_u16(f.payload + 2));
  g.shift = f.payload[4];
  return g.shift <= 30 ? kOk : kErrFieldRange;
}
inline Error parse_start(const Frame& f, StartPayload& s) {
  if (f.type != kCmdOnboardStart) return kErrUnknownType;
  if (f.len != kStartSize) return kErrBadSize;
  s.reference = get_u16(f.payload);
  s.previous_control = get_u16(f.payload + 2);
  s.timeout_ticks = get_u16(f.payload + 4);
  return s.previous_control <= kPwmScale && s.timeout_ticks > 0 ? kOk : kErrFieldRange;
}
inline Error parse_reference(const Frame& f, ReferencePayload& r) {
  if (f.type != kCmdReference) return kErrUnknownType;
  if (f.len != kReferenceSize) return kErrBadSize;
  r.reference = get_u16(f.payload);
  r.tick = get_u32(f.payload + 2);
  return kOk;
}
inline Error parse_eval(const Frame& f, EvalPayload& e) {
  if (f.type != kCmdEvalPolicy) return kErrUnknownType;
  if (f.len != kEvalSize) return kErrBadSize;
  e.reference = get_u16(f.payload);
  e.previous_angle = get_u16(f.payload + 2);
  e.angle = get_u16(f.payload + 4);
  e.previous_control = get_u16(f.payload + 6);
  return e.previous_control <= kPwmScale ? kOk : kErrFieldRange;
}
inline Error parse_policy_out(const Frame& f, PolicyOutPayload& o) {
  if (f.type != kPolicyOut) return kErrUnknownType;
  if (f.len != kPolicyOutSize) return kErrBadSize;
  o.control = get_u16(f.payload);
  o.action = static_cast<int16_t>(get_u16(f.payload + 2));
  o.guide = get_u16(f.payload + 4);
  o.cycles = get_u32(f.payload + 6);
  o.status = f.payload[10];
  return o.control <= kPwmScale ? kOk : kErrFieldRange;
}
inline Error parse_model_ack(const Frame& f, ModelAckPayload& a) {
  if (f.type != kModelAck) return kErrUnknownType;
  if (f.len != kModelAckSize) return kErrBadSize;
  a.status = f.payload[0];
  a.next = get_u16(f.payload + 1);
  return kOk;
}

// ---- units: the one conversion between the host's doubles and the wire's integers -------

inline uint16_t pwm_units(double duty) {  // duty in [0, 1] -> 1/10000 (NaN, <= 0: 0)
  if (!(duty > 0.0)) return 0;
  if (duty >= 1.0) return kPwmScale;
  return static_cast<uint16_t>(lround(duty * kPwmScale));
}
inline double pwm_duty(uint16_t units) { return units / static_cast<double>(kPwmScale); }
inline uint16_t angle_units(double angle) {  // normalised angle [0, 1] -> 1/65535
  if (!(angle > 0.0)) return 0;
  if (angle >= 1.0) return kAngleScale;
  return static_cast<uint16_t>(lround(angle * kAngleScale));
}
inline double angle_value(uint16_t units) { return units / static_cast<double>(kAngleScale); }

// ---- streaming decoder ------------------------------------------------------------------

// Feed bytes with push(), then take frames with next() until it returns false:
//
//   decoder.push(byte);
//   while (decoder.next(frame)) handle(frame);
//
// Bytes are kept until they are known to be a frame or not. A start byte whose frame fails
// (bad length, bad CRC) is dropped alone and the bytes after it are scanned again, so a
// real frame hidden behind a false start byte in garbage is still found.
class Decoder {
 public:
  void push(uint8_t byte) {
    if (n_ == sizeof(buf_)) drop(1);  // unreachable while next() is drained after each push
    buf_[n_++] = byte;
  }

  bool next(Frame& out) {
    while (n_ > 0) {
      if (buf_[0] != kStart) {
        uint8_t k = 0;
        while (k < n_ && buf_[k] != kStart) ++k;
        count(kErrGarbage, k);
        drop(k);
        continue;
      }
      if (n_ < 2) return false;
      const uint8_t len = buf_[1];
      if (len > kMaxPayload) {
        count(kErrBadLength, 1);
        drop(1);
        continue;
      }
      const uint8_t total = static_cast<uint8_t>(kHeaderSize + len + 2);
      if (n_ < total) return false;
      const uint16_t crc = crc16(buf_ + 1, static_cast<uint8_t>(3 + len));
      if (crc != get_u16(buf_ + kHeaderSize + len)) {
        count(kErrBadCrc, 1);
        drop(1);
        continue;
      }
      out.len = len;
      out.type = buf_[2];
      out.seq = buf_[3];
      if (len) memcpy(out.payload, buf_ + kHeaderSize, len);
      drop(total);
      ++frames_;
      return true;
    }
    return false;
  }

  // Counts a message-level rejection (unknown type, bad size, field range) found by the
  // receiver after next() returned the frame, so all error kinds are counted in one place.
  void reject(Error e) { count(e, 1); }

  uint32_t errors(Error e) const { return errors_[e]; }
  // Frames lost to corruption or rejection (garbage bytes are not frames: not included).
  uint32_t frame_errors() const {
    uint32_t sum = 0;
    for (uint8_t e = kErrBadLength; e < kErrorKinds; ++e) sum += errors_[e];
    return sum;
  }
  uint32_t frames() const { return frames_; }
  uint8_t buffered() const { return n_; }
  void reset() { n_ = 0; }

 private:
  void count(uint8_t e, uint8_t k) {
    const uint32_t v = errors_[e] + k;
    errors_[e] = v < errors_[e] ? 0xFFFFFFFFu : v;  // saturate
  }
  void drop(uint8_t k) {
    if (k >= n_) {
      n_ = 0;
      return;
    }
    memmove(buf_, buf_ + k, n_ - k);
    n_ = static_cast<uint8_t>(n_ - k);
  }

  uint8_t buf_[kMaxFrame] = {};
  uint8_t n_ = 0;
  uint32_t errors_[kErrorKinds] = {};
  uint32_t frames_ = 0;
};

}  // namespace proto
}  // namespace valverl
