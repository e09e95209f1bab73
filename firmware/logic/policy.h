// A trained actor on the board: the fixed-point model format and its inference, shared by the
// firmware (avr-g++, model in flash) and the host (exporter, tests), so both compute the same
// integers bit for bit.
//
// The actor (agents/td3.h) maps the observation x = [alpha_ref, alpha_{t-1}, alpha_t, u_{t-1}]
// through ReLU hidden layers to a = tanh(z) in [-1, 1], then to a control:
//   span   (TD3):   u = u_min + (a + 1) |U| / 2
//   guided (PI-RL): u = clamp_U(PI(x) + eta |U| / 2 a), PI(x) = clamp_U(eq. 1)
//
// Fixed point. The inputs are the board's own units (angles in 1/65535, PWM in 1/10000): the
// observation scaling is folded into the first layer's weights. Each layer computes integer
// accumulators acc_i = sum_j W_ij q_j + B_i in units of its row's weight scale times its input
// scale, then requantises: q_out_i = clamp(round(acc_i * M_i 2^-(16 + S_i)), 0, qmax) (ReLU in
// the clamp), or, for the output layer, z_i in Q12 (signed). Two layer kinds:
//   wide   s16 weights, u16 inputs, int32 accumulators (the first layer, the output layer);
//          the exporter bounds every row so that no accumulator can overflow
//   narrow s8 weights stored offset by +128 (u8), u8 inputs: sum (w + 128) h fits 24 bits for
//          up to 256 inputs and needs only unsigned 8x8 multiplies (firmware/avr/model_flash.h:
//          7.5 cycles per multiply-accumulate); the offset is removed with 128 sum_j h_j
// tanh is a 257-entry table over [0, 8] (tanh_table.h) with linear interpolation (error
// < 1e-4). The exporter (export/policy_export.cpp) writes the format.
//
// Format (little-endian), kHeaderSize bytes of header, then the layers, then a CRC-16:
//   0  u32 magic "VRPM"           4  u8 version            5  u8 kind (kSpan, kGuided)
//   6  u8 layers L (with output)  7  u8 0                  8  u16 total size, CRC included
//   10 u16 pwm_min, 12 u16 pwm_max: the valve range U the actor was trained on (1/10000)
//   14 s16 r0q, 16 s16 r1q, 18 u8 pi_shift: the guide, delta u = (r0q (ref - a_t) + r1q (ref -
//      a_prev)) >> pi_shift in 1/10000 per angle in 1/65535 (guided only)
//   19 u8 xi_shift, 20 u16 xi_scale: xi = (a_q15 xi_scale) >> xi_shift (guided only)
//   22 u16 sizes[kMaxLayers + 1]: inputs (4), hidden widths, outputs (1), zero-padded
//   36 u16 model id (the exporter's choice: CRC of the source weights), 38 u16 0
//   per layer: u8 kind, u8 output bits (8, 16; 0: the output layer, Q12)
//              n_out rows of {s32 B, u16 M, u8 S}, then the n_out x n_in weights, row-major
//   version 2 only, if header byte 7 has bit 0 (kHasMonitor): the runtime-assurance module's
//      block (board_monitor.h), kMonitorSize bytes after the layers:
//        0 s16 a, 2 s16 b1, 4 s16 b2, 6 s32 c, 10 s16 g0, 12 s16 g1, 14 u16 k_abs,
//        16 u16 k_sq, 18 s32 s_abs, 22 s32 s_sq, 26 u16 excess, 28 u8 horizon, 29 u8 latch
//      and, if byte 7 also has bit 1 (kHasRegions), kappa per operating region, kRegionsSize
//      bytes after it: 0 s16 step edge, 2 s16 reference edge (Q14 angles), 4 u16 k_abs[4],
//      12 u16 k_sq[4] ((1 + alpha) kappa_r, Q14)
//   last 2 bytes: CRC-16/CCITT-FALSE of everything before them
// Version 1 files (no byte 7, no block) still load.
#pragma once

#include <stdint.h>
#include <string.h>

#include "../protocol/protocol.h"
#include "tanh_table.h"

namespace valverl {
namespace policy {

constexpr uint32_t kMagic = 0x4D505256u;  // bytes 'V' 'R' 'P' 'M'
constexpr uint8_t kVersion = 1;           // the actor alone
constexpr uint8_t kVersionAssured = 2;    // the actor and its decision module
constexpr uint8_t kHasMonitor = 1;        // header byte 7 (version 2)
constexpr uint16_t kMonitorSize = 30;
constexpr uint8_t kHasRegions = 2;  // header byte 7: the module's kappa per operating region
constexpr uint16_t kRegionsSize = 20;
constexpr uint8_t kMonitorMaxHorizon = 32;  // the board's window (board_monitor.h)
constexpr uint8_t kAssuredKind = 0x80;      // InfoPayload::model_kind: the model has the module
constexpr uint8_t kMaxLayers = 6;           // hidden layers + output
constexpr uint16_t kMaxWidth = 128;         // widest layer the firmware's buffers hold
constexpr uint8_t kInputs = 4;
constexpr uint16_t kHeaderSize = 40;
constexpr uint16_t kRowSize = 7;  // s32 bias, u16 multiplier, u8 shift
constexpr uint16_t kNarrowMaxInputs = 256;

enum Kind : uint8_t { kSpan = 1, kGuided = 2 };
enum LayerKind : uint8_t { kWide = 1, kNarrow = 2 };

// What the firmware found where the model should be (reported in `board info`).
enum Status : uint8_t {
  kModelOk = 0,
  kModelMissing,        // no magic: nothing uploaded (or erased)
  kModelBadCrc,         // the stored bytes do not match their CRC
  kModelBadFormat,      // another version, impossible sizes, an unknown kind
  kModelRangeMismatch,  // trained for another control range than the board's EEPROM range
  kModelUploading,      // an upload is in progress (not usable until committed)
};

inline const char* status_name(uint8_t s) {
  switch (s) {
    case kModelOk:
      return "ok";
    case kModelMissing:
      return "missing";
    case kModelBadCrc:
      return "bad CRC";
    case kModelBadFormat:
      return "bad format";
    case kModelRangeMismatch:
      return "range differs from the EEPROM range";
    case kModelUploading:
      return "upload in progress";
    default:
      return "?";
  }
}

// The observation in the board's units.
struct Input {
  uint16_t reference = 0;         // alpha_ref, 1/65535
  uint16_t previous_angle = 0;    // alpha_{t-1}, 1/65535
  uint16_t angle = 0;             // alpha_t, 1/65535
  uint16_t previous_control = 0;  // u_{t-1}, 1/10000
};

struct Output {
  uint16_t control = 0;  // u, 1/10000, in the model's range
  int16_t action = 0;    // a = tanh(z), Q15 (32767 ~ 1)
  uint16_t guide = 0;    // the PI's control (guided), 1/10000
};

// The discrete PI of eq. 1 in the board's units, clamped to the range: the guided model's
// guide and the firmware's fallback controller.
struct PiGains {
  int16_t r0q = 0;
  int16_t r1q = 0;
  uint8_t shift = 0;
};

// The PI's gains (PWM per unit of normalised angle) in those units, with the largest shift
// that keeps every product within int32 (host side: the exporter, `board setup`, the emulator).
inline PiGains quantise_pi(double r0, double r1) {
  const double k0 = r0 * 10000.0 / 65535.0, k1 = r1 * 10000.0 / 65535.0;
  const double a0 = k0 < 0 ? -k0 : k0, a1 = k1 < 0 ? -k1 : k1;
  uint8_t shift = 0;
  while (shift < 30 && (a0 + a1) * ldexp(1.0, shift + 1) * 65535.0 < 1073741824.0 &&
         (a0 > a1 ? a0 : a1) * ldexp(1.0, shift + 1) < 32767.0)
    ++shift;
  PiGains g;
  g.r0q = static_cast<int16_t>(lround(ldexp(k0, shift)));
  g.r1q = static_cast<int16_t>(lround(ldexp(k1, shift)));
  g.shift = shift;
  return g;
}

inline uint16_t clamp_control(int32_t u, uint16_t lo, uint16_t hi) {
  return u < lo ? lo : (u > hi ? hi : static_cast<uint16_t>(u));
}

inline int32_t round_shift(int32_t v, uint8_t s);

inline uint16_t pi_control(const Input& x, const PiGains& g, uint16_t lo, uint16_t hi) {
  const int32_t e0 = static_cast<int32_t>(x.reference) - x.angle;
  const int32_t e1 = static_cast<int32_t>(x.reference) - x.previous_angle;
  const int32_t du =
      round_shift(static_cast<int32_t>(g.r0q) * e0 + static_cast<int32_t>(g.r1q) * e1, g.shift);
  return clamp_control(static_cast<int32_t>(x.previous_control) + du, lo, hi);
}

// v >> s by bytes, then bits: the AVR has no barrel shifter, and a 32-bit shift by a variable
// count is a loop of one bit per turn (~8 cycles): this costs at most 7 turns.
inline uint32_t shr32(uint32_t v, uint8_t s) {
  if (s >= 16) {
    v >>= 16;
    s = static_cast<uint8_t>(s - 16);
  }
  if (s >= 8) {
    v >>= 8;
    s = static_cast<uint8_t>(s - 8);
  }
  while (s--) v >>= 1;
  return v;
}

// round(v / 2^s), halves away from zero.
inline int32_t round_shift(int32_t v, uint8_t s) {
  if (s == 0) return v;
  const bool neg = v < 0;
  const uint32_t m = neg ? static_cast<uint32_t>(-(v + 1)) + 1u : static_cast<uint32_t>(v);
  const int32_t r = static_cast<int32_t>((shr32(m, static_cast<uint8_t>(s - 1)) + 1) >> 1);
  return neg ? -r : r;
}

// a * b, 16 x 16 -> 32 unsigned. avr-gcc 5.4 calls its 32 x 32 routine for this; four MULs do.
inline uint32_t mul_u16(uint16_t a, uint16_t b) {
#ifdef __AVR__
  uint32_t r;
  asm("mul %A1, %A2\n\t"
      "movw %A0, r0\n\t"
      "mul %B1, %B2\n\t"
      "movw %C0, r0\n\t"
      "mul %B1, %A2\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "clr r1\n\t"
      "adc %D0, r1\n\t"
      "mul %A1, %B2\n\t"
      "add %B0, r0\n\t"
      "adc %C0, r1\n\t"
      "clr r1\n\t"
      "adc %D0, r1\n\t"
      : "=&r"(r)
      : "r"(a), "r"(b)
      : "r0");
  return r;
#else
  return static_cast<uint32_t>(a) * b;
#endif
}

// (v * m) >> 16 for 0 <= v < 2^31, m < 2^16, with 16x16 multiplies only (cheap on the AVR).
inline uint32_t mul_hi16(uint32_t v, uint16_t m) {
  const uint16_t hi = static_cast<uint16_t>(v >> 16), lo = static_cast<uint16_t>(v);
  return mul_u16(hi, m) + (mul_u16(lo, m) >> 16);
}

// Requantisation of one accumulator: round(|acc| M 2^-(16+S)) with acc's sign.
inline int32_t requantise(int32_t acc, uint16_t m, uint8_t s) {
  const bool neg = acc < 0;
  const uint32_t mag = neg ? static_cast<uint32_t>(-(acc + 1)) + 1u : static_cast<uint32_t>(acc);
  const uint32_t t = mul_hi16(mag > 0x7FFFFFFFu ? 0x7FFFFFFFu : mag, m);
  // round(t / 2^s) = ((t >> (s - 1)) + 1) >> 1, without the variable shift of 1 << (s - 1)
  const uint32_t r = s == 0 ? t : (shr32(t, static_cast<uint8_t>(s - 1)) + 1) >> 1;
  const int32_t v = r > 0x7FFFFFFFu ? 0x7FFFFFFF : static_cast<int32_t>(r);
  return neg ? -v : v;
}

// tanh of z in Q12 (z = zq / 4096), in Q15.
inline int16_t tanh_q15(int32_t zq) {
  const bool neg = zq < 0;
  uint32_t m = neg ? static_cast<uint32_t>(-zq) : static_cast<uint32_t>(zq);
  int32_t a;
  if (m >= (static_cast<uint32_t>(kTanhEntries - 1) << kTanhStepShift)) {
    a = 32767;
  } else {
    const uint16_t i = static_cast<uint16_t>(m >> kTanhStepShift);
    const int32_t f = static_cast<int32_t>(m & ((1u << kTanhStepShift) - 1));
    const int32_t y0 = tanh_entry(i), y1 = tanh_entry(static_cast<uint16_t>(i + 1));
    a = y0 + (((y1 - y0) * f + (1 << (kTanhStepShift - 1))) >> kTanhStepShift);
    if (a > 32767) a = 32767;
  }
  return static_cast<int16_t>(neg ? -a : a);
}

// ---- reading the format from any memory --------------------------------------------------

// Mem: uint8_t u8(uint16_t offset) const; void read(uint16_t offset, void*, uint16_t n) const;
//      void mark(uint8_t) const (a profiling marker);
//      void layer(uint8_t kind, uint16_t rows, const uint16_t* in, const uint8_t* narrow,
//                 uint16_t n_in, uint16_t n_out, uint8_t bits, uint16_t* out, int32_t& zq) const
//      = one layer as policy::layer below computes it (RamMem calls it; the AVR's ModelMem,
//      firmware/avr/model_flash.h, has its own kernels for the same integers)
template <class Mem>
uint16_t get_u16(const Mem& m, uint16_t o) {
  return static_cast<uint16_t>(m.u8(o) | (m.u8(static_cast<uint16_t>(o + 1)) << 8));
}
template <class Mem>
uint32_t get_u32(const Mem& m, uint16_t o) {
  return get_u16(m, o) | (static_cast<uint32_t>(get_u16(m, static_cast<uint16_t>(o + 2))) << 16);
}

// The parsed header: what inference needs, kept in RAM.
struct Model {
  uint8_t kind = 0;
  uint8_t layers = 0;
  uint16_t total = 0;
  uint16_t pwm_min = 0, pwm_max = 0;
  PiGains pi;
  uint8_t xi_shift = 0;
  uint16_t xi_scale = 0;
  uint16_t id = 0;
  uint16_t crc = 0;
  uint16_t sizes[kMaxLayers + 1] = {};
  uint16_t offset[kMaxLayers] = {};  // each layer's kind byte
  uint16_t monitor = 0;              // the module's block; 0: none
  uint16_t regions = 0;              // its operating regions' block; 0: none (one kappa)
};

inline uint16_t layer_bytes(uint8_t kind, uint16_t n_in, uint16_t n_out) {
  return static_cast<uint16_t>(2 + n_out * kRowSize + n_out * n_in * (kind == kWide ? 2 : 1));
}

template <class Mem>
uint16_t crc_of(const Mem& m, uint16_t n) {
  uint16_t crc = 0xFFFFu;
  for (uint16_t i = 0; i < n; ++i) crc = proto::crc16_update(crc, m.u8(i));
  return crc;
}

// Checks a stored model (at most `capacity` bytes) against its CRC and the board's range.
template <class Mem>
Status parse(const Mem& m, uint16_t capacity, const proto::RangePayload& range, Model& out) {
  if (get_u32(m, 0) != kMagic) return kModelMissing;
  Model md;
  md.total = get_u16(m, 8);
  const uint8_t version = m.u8(4);
  if ((version != kVersion && version != kVersionAssured) || md.total < kHeaderSize + 2 ||
      md.total > capacity)
    return kModelBadFormat;
  md.crc = get_u16(m, static_cast<uint16_t>(md.total - 2));
  if (crc_of(m, static_cast<uint16_t>(md.total - 2)) != md.crc) return kModelBadCrc;
  md.kind = m.u8(5);
  md.layers = m.u8(6);
  if ((md.kind != kSpan && md.kind != kGuided) || md.layers < 1 || md.layers > kMaxLayers)
    return kModelBadFormat;
  md.pwm_min = get_u16(m, 10);
  md.pwm_max = get_u16(m, 12);
  md.pi.r0q = static_cast<int16_t>(get_u16(m, 14));
  md.pi.r1q = static_cast<int16_t>(get_u16(m, 16));
  md.pi.shift = m.u8(18);
  md.xi_shift = m.u8(19);
  md.xi_scale = get_u16(m, 20);
  md.id = get_u16(m, 36);
  for (uint8_t l = 0; l <= md.layers; ++l) {
    md.sizes[l] = get_u16(m, static_cast<uint16_t>(22 + 2 * l));
    if (md.sizes[l] == 0 || md.sizes[l] > kMaxWidth) return kModelBadFormat;
  }
  if (md.sizes[0] != kInputs || md.sizes[md.layers] != 1 || md.pi.shift > 30 || md.xi_shift > 30)
    return kModelBadFormat;
  uint32_t at = kHeaderSize;
  for (uint8_t l = 0; l < md.layers; ++l) {
    if (at + 2 > md.total) return kModelBadFormat;
    md.offset[l] = static_cast<uint16_t>(at);
    const uint8_t kind = m.u8(static_cast<uint16_t>(at)),
                  bits = m.u8(static_cast<uint16_t>(at + 1));
    const bool last = l + 1 == md.layers;
    if (kind != kWide && kind != kNarrow) return kModelBadFormat;
    if (kind == kNarrow &&
        (md.sizes[l] > kNarrowMaxInputs || (l > 0 && m.u8(md.offset[l - 1] + 1) != 8)))
      return kModelBadFormat;
    if (kind == kWide && l > 0 && m.u8(md.offset[l - 1] + 1) != 16) return kModelBadFormat;
    if (last ? bits != 0 : (bits != 8 && bits != 16)) return kModelBadFormat;
    at += layer_bytes(kind, md.sizes[l], md.sizes[l + 1]);
  }
  if (m.u8(md.offset[0]) != kWide) return kModelBadFormat;  // the inputs are u16
  if (version == kVersionAssured && (m.u8(7) & kHasMonitor)) {
    const bool regions = (m.u8(7) & kHasRegions) != 0;
    const uint16_t size = static_cast<uint16_t>(kMonitorSize + (regions ? kRegionsSize : 0));
    if (md.kind != kGuided || at + size + 2 != md.total) return kModelBadFormat;
    const uint8_t horizon = m.u8(static_cast<uint16_t>(at + 28)),
                  latch = m.u8(static_cast<uint16_t>(at + 29));
    if (horizon < 1 || horizon > kMonitorMaxHorizon || latch > 1) return kModelBadFormat;
    md.monitor = static_cast<uint16_t>(at);
    if (regions) md.regions = static_cast<uint16_t>(at + kMonitorSize);
    at += size;
  }
  if (at + 2 != md.total) return kModelBadFormat;
  if (md.pwm_min != range.pwm_min || md.pwm_max != range.pwm_max) return kModelRangeMismatch;
  out = md;
  return kModelOk;
}

// One output unit's requantisation parameters, as stored (7 bytes, little-endian).
struct __attribute__((packed)) Row {
  int32_t bias;
  uint16_t mult;
  uint8_t shift;
};
static_assert(sizeof(Row) == kRowSize, "Row is the format's 7 bytes");

// Activations between layers: u8 or u16 per layer, in two ping-pong buffers.
struct Scratch {
  uint16_t a[kMaxWidth];
  uint16_t b[kMaxWidth];
  uint8_t narrow[kMaxWidth];  // u8 copy of the input of a narrow layer
};

// One layer: accumulators, requantisation, ReLU. The definition of the format's arithmetic
// (the host runs it; the AVR's kernels must give the same integers). Mem here: u8, u16, u32,
// dot_wide, cached, dot_ram, dot_narrow as RamMem has them.
template <class Mem, uint8_t kKind>
void layer(const Mem& m, uint16_t rows, const uint16_t* in, const uint8_t* narrow, uint16_t n_in,
           uint16_t n_out, uint8_t bits, uint16_t* out, int32_t& zq) {
  uint16_t w = static_cast<uint16_t>(rows + n_out * kRowSize);
  int32_t offset = 0;  // narrow: the weights' +128 offset, 128 sum_j h_j
  if (kKind == kNarrow) {
    uint32_t sum_h = 0;
    for (uint16_t j = 0; j < n_in; ++j) sum_h += narrow[j];
    offset = static_cast<int32_t>(sum_h << 7);
  }
  // A narrow layer's weights in RAM (the AVR layer's cache, or the host's memory): one check
  // per layer, then the RAM kernel for every row.
  const uint8_t* ram =
      kKind == kNarrow ? m.cached(w, static_cast<uint16_t>(n_out * n_in)) : nullptr;
  const uint32_t qmax = bits == 8 ? 255u : 65535u;
  Row row;
  uint16_t r = rows;
  for (uint16_t i = 0; i < n_out; ++i, r = static_cast<uint16_t>(r + kRowSize)) {
    row.bias = static_cast<int32_t>(m.u32(r));
    row.mult = m.u16(static_cast<uint16_t>(r + 4));
    row.shift = m.u8(static_cast<uint16_t>(r + 6));
    int32_t acc = row.bias;
    if (kKind == kWide) {
      acc += m.dot_wide(w, in, n_in);
      w = static_cast<uint16_t>(w + 2 * n_in);
    } else {
      const uint32_t dot = ram ? Mem::dot_ram(ram, narrow, n_in) : m.dot_narrow(w, narrow, n_in);
      acc += static_cast<int32_t>(dot) - offset;
      w = static_cast<uint16_t>(w + n_in);
      if (ram) ram += n_in;
    }
    if (bits == 0) {
      zq = requantise(acc, row.mult, row.shift);  // the output layer (one unit)
    } else if (acc <= 0) {
      out[i] = 0;  // ReLU: no multiply for an inactive unit
    } else {       // acc > 0: the unsigned path
      const uint32_t t = mul_hi16(static_cast<uint32_t>(acc), row.mult);
      const uint32_t q =
          row.shift == 0 ? t : (shr32(t, static_cast<uint8_t>(row.shift - 1)) + 1) >> 1;
      out[i] = static_cast<uint16_t>(q > qmax ? qmax : q);
    }
  }
}

// One forward pass and the control mapping. `m` must have passed parse().
template <class Mem>
Output run(const Mem& m, const Model& md, const Input& x, Scratch& s) {
  uint16_t* in = s.a;
  uint16_t* out = s.b;
  in[0] = x.reference;
  in[1] = x.previous_angle;
  in[2] = x.angle;
  in[3] = x.previous_control;
  int32_t zq = 0;
  for (uint8_t l = 0; l < md.layers; ++l) {
    m.mark(static_cast<uint8_t>(2 + l));  // the emulator times each layer
    const uint16_t n_in = md.sizes[l], n_out = md.sizes[l + 1];
    const uint16_t base = md.offset[l];
    const uint8_t kind = m.u8(base), bits = m.u8(static_cast<uint16_t>(base + 1));
    const uint16_t rows = static_cast<uint16_t>(base + 2);
    if (kind == kNarrow)
      for (uint16_t j = 0; j < n_in; ++j) s.narrow[j] = static_cast<uint8_t>(in[j]);
    m.layer(kind, rows, in, s.narrow, n_in, n_out, bits, out, zq);
    uint16_t* t = in;
    in = out;
    out = t;
  }
  m.mark(static_cast<uint8_t>(2 + md.layers));
  Output o;
  o.action = tanh_q15(zq);
  const int32_t a = o.action;
  if (md.kind == kSpan) {
    const uint32_t width = static_cast<uint32_t>(md.pwm_max - md.pwm_min);
    const uint32_t v = (static_cast<uint32_t>(a + 32768) * width + 32768u) >> 16;
    o.control = clamp_control(static_cast<int32_t>(md.pwm_min + v), md.pwm_min, md.pwm_max);
  } else {
    o.guide = pi_control(x, md.pi, md.pwm_min, md.pwm_max);
    const int32_t xi = round_shift(a * static_cast<int32_t>(md.xi_scale), md.xi_shift);
    o.control = clamp_control(static_cast<int32_t>(o.guide) + xi, md.pwm_min, md.pwm_max);
  }
  return o;
}

// A model in ordinary memory (the host; the firmware's upload page buffer).
struct RamMem {
  const uint8_t* p = nullptr;
  void mark(uint8_t) const {}
  void read(uint16_t o, void* dst, uint16_t n) const { memcpy(dst, p + o, n); }
  uint16_t u16(uint16_t o) const { return static_cast<uint16_t>(p[o] | (p[o + 1] << 8)); }
  uint32_t u32(uint16_t o) const {
    return u16(o) | (static_cast<uint32_t>(u16(static_cast<uint16_t>(o + 2))) << 16);
  }
  int32_t dot_wide(uint16_t o, const uint16_t* h, uint16_t n) const {
    int32_t acc = 0;
    for (uint16_t j = 0; j < n; ++j)
      acc += static_cast<int32_t>(static_cast<int16_t>(p[o + 2 * j] | (p[o + 2 * j + 1] << 8))) *
             static_cast<int32_t>(h[j]);
    return acc;
  }
  uint8_t u8(uint16_t o) const { return p[o]; }
  void layer(uint8_t kind, uint16_t rows, const uint16_t* in, const uint8_t* narrow, uint16_t n_in,
             uint16_t n_out, uint8_t bits, uint16_t* out, int32_t& zq) const {
    if (kind == kNarrow)
      policy::layer<RamMem, kNarrow>(*this, rows, in, narrow, n_in, n_out, bits, out, zq);
    else
      policy::layer<RamMem, kWide>(*this, rows, in, narrow, n_in, n_out, bits, out, zq);
  }
  uint32_t dot_narrow(uint16_t o, const uint8_t* h, uint16_t n) const {
    return dot_ram(p + o, h, n);
  }
  const uint8_t* cached(uint16_t o, uint16_t) const { return p + o; }
  static uint32_t dot_ram(const uint8_t* w, const uint8_t* h, uint16_t n) {
    uint32_t acc = 0;
    for (uint16_t j = 0; j < n; ++j) acc += static_cast<uint32_t>(w[j]) * h[j];
    return acc;
  }
};

}  // namespace policy
}  // namespace valverl
