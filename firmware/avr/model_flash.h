// The model region in the ATmega2560's flash, read by the policy's inference (policy.h), and
// the AVR's kernels for policy::layer's integers.
//
// 0x8000-0xFFFF: below 64 kB, so plain LPM reads it (no RAMPZ) and simavr's SPM (whose
// address is 16 bits) writes it; the firmware's code must end below 0x8000 (checked at build).
//
// Where a tick's cycles go is the multiply-accumulates and, per output unit, the
// requantisation: both are assembly here. A unit (`unit`) is its bias, the 16 x 16 multiplies
// of mul_hi16, policy.h's rounding shift and the clamp in one block (~85 cycles plus 7 per bit
// of shift) instead of calls through 32-bit C. The largest narrow layer's weights are copied
// into RAM when the model is checked, four rows interleaved (`cache_narrow`), so that each
// input byte is loaded once for four rows: 7.5 cycles per multiply-accumulate (ld 2, mul 2,
// three adds) against 9 row by row. The first layer's four u16 inputs take MUL/MULSU (~28
// cycles a term). A unit the exporter wrote with multiplier 0 is not computed (live_rows).
#pragma once

#include <avr/io.h>
#include <avr/pgmspace.h>
#include <stdint.h>

#include "../logic/policy.h"

namespace valverl {
namespace fw {

constexpr uint16_t kModelFlashBase = 0x8000;

// The largest narrow layer's weights, copied to RAM when the model is checked (board.cpp,
// cache_narrow): ld takes 2 cycles where lpm takes 3, and the interleaved rows share loads.
constexpr uint16_t kNarrowCacheSize = 4096;
extern uint8_t narrow_cache[kNarrowCacheSize];
extern uint16_t narrow_cache_offset;  // the layer's weights in the model; 0: no cache
// The cached layer's live units. A unit whose multiplier M is 0 outputs 0 whatever its inputs
// (policy.h: mul_hi16(acc, 0) = 0 rounds to 0); the exporter writes one for a unit never
// active on its observation box. Such a row of the cached layer is not computed, and the
// cached layer's weights on such an input are not read: the same integers, fewer MACs.
extern uint8_t live_rows[policy::kMaxWidth], live_cols[policy::kMaxWidth];
extern uint8_t n_live_rows, n_live_cols;
extern uint8_t live_inputs[policy::kMaxWidth];  // the live inputs' values, gathered per inference

inline bool unit_is_dead(uint16_t row_params) {
  return pgm_read_word(kModelFlashBase + row_params + 4) == 0;
}

// Layer l (narrow, l > 0) into the cache: its live rows in blocks of four, each block
// input-major over the live inputs (w[r0][c0], w[r1][c0], w[r2][c0], w[r3][c0], w[r0][c1], ...),
// then the last n_live_rows % 4 live rows row by row over the live inputs.
inline void cache_narrow(const policy::Model& m, uint8_t l) {
  const uint16_t n_in = m.sizes[l], n_out = m.sizes[l + 1];
  const uint16_t rows = static_cast<uint16_t>(m.offset[l] + 2);
  const uint16_t prev_rows = static_cast<uint16_t>(m.offset[l - 1] + 2);
  const uint16_t weights = static_cast<uint16_t>(rows + n_out * policy::kRowSize);
  n_live_rows = n_live_cols = 0;
  for (uint16_t j = 0; j < n_in; ++j)
    if (!unit_is_dead(static_cast<uint16_t>(prev_rows + j * policy::kRowSize)))
      live_cols[n_live_cols++] = static_cast<uint8_t>(j);
  for (uint16_t i = 0; i < n_out; ++i)
    if (!unit_is_dead(static_cast<uint16_t>(rows + i * policy::kRowSize)))
      live_rows[n_live_rows++] = static_cast<uint8_t>(i);
  auto weight = [&](uint8_t r, uint8_t c) {
    return pgm_read_byte(kModelFlashBase + weights + live_rows[r] * n_in + live_cols[c]);
  };
  const uint8_t blocked = static_cast<uint8_t>(n_live_rows & ~3u);
  uint16_t at = 0;
  for (uint8_t b = 0; b < blocked; b = static_cast<uint8_t>(b + 4))
    for (uint8_t c = 0; c < n_live_cols; ++c)
      for (uint8_t r = 0; r < 4; ++r) narrow_cache[at++] = weight(static_cast<uint8_t>(b + r), c);
  for (uint8_t r = blocked; r < n_live_rows; ++r)
    for (uint8_t c = 0; c < n_live_cols; ++c) narrow_cache[at++] = weight(r, c);
  narrow_cache_offset = weights;
}

// One output unit of policy::layer for acc = bias + v (v: the dot product, less a narrow
// layer's offset): 0 if acc < 0, else round(mul_hi16(acc, M) / 2^S) as policy.h rounds it,
// ((t >> (S - 1)) + 1) >> 1, clamped to 255 (qhi 0: an 8-bit output) or 65535 (qhi 0xFF).
// Reads the row's s32 bias, u16 M and u8 S at flash z and leaves z past them.
inline uint16_t unit(uint16_t& z, int32_t v, uint8_t qhi) {
  uint32_t t;
  uint8_t m0, m1, s, p1, zero;
  asm volatile(
      "lpm %[p1], Z+\n\t"  // acc = v + bias
      "add %A[v], %[p1]\n\t"
      "lpm %[p1], Z+\n\t"
      "adc %B[v], %[p1]\n\t"
      "lpm %[p1], Z+\n\t"
      "adc %C[v], %[p1]\n\t"
      "lpm %[p1], Z+\n\t"
      "adc %D[v], %[p1]\n\t"
      "brpl 1f\n\t"
      "adiw r30, 3\n\t"  // ReLU: no multiply for an inactive unit
      "clr %A[t]\n\t"
      "clr %B[t]\n\t"
      "movw %C[t], %A[t]\n\t"
      "rjmp 9f\n"
      "1:\n\t"
      "lpm %[m0], Z+\n\t"
      "lpm %[m1], Z+\n\t"
      "lpm %[s], Z+\n\t"
      "clr %[zero]\n\t"
      // t = (acc M) >> 16: the 48-bit product's bytes 2-5, byte 1 kept for its carries
      "mul %A[v], %[m0]\n\t"  // bytes 0-1
      "mov %[p1], r1\n\t"
      "mul %B[v], %[m1]\n\t"  // bytes 2-3
      "movw %A[t], r0\n\t"
      "mul %D[v], %[m1]\n\t"  // bytes 4-5
      "movw %C[t], r0\n\t"
      "mul %A[v], %[m1]\n\t"  // bytes 1-2
      "add %[p1], r0\n\t"
      "adc %A[t], r1\n\t"
      "adc %B[t], %[zero]\n\t"
      "adc %C[t], %[zero]\n\t"
      "adc %D[t], %[zero]\n\t"
      "mul %B[v], %[m0]\n\t"  // bytes 1-2
      "add %[p1], r0\n\t"
      "adc %A[t], r1\n\t"
      "adc %B[t], %[zero]\n\t"
      "adc %C[t], %[zero]\n\t"
      "adc %D[t], %[zero]\n\t"
      "mul %C[v], %[m0]\n\t"  // bytes 2-3
      "add %A[t], r0\n\t"
      "adc %B[t], r1\n\t"
      "adc %C[t], %[zero]\n\t"
      "adc %D[t], %[zero]\n\t"
      "mul %C[v], %[m1]\n\t"  // bytes 3-4
      "add %B[t], r0\n\t"
      "adc %C[t], r1\n\t"
      "adc %D[t], %[zero]\n\t"
      "mul %D[v], %[m0]\n\t"  // bytes 3-4
      "add %B[t], r0\n\t"
      "adc %C[t], r1\n\t"
      "adc %D[t], %[zero]\n\t"
      "clr __zero_reg__\n\t"
      // round(t / 2^S) = ((t >> (S - 1)) + 1) >> 1; S = 0: t
      "subi %[s], 1\n\t"
      "brcs 9f\n\t"
      "cpi %[s], 16\n\t"
      "brlo 2f\n\t"
      "movw %A[t], %C[t]\n\t"
      "clr %C[t]\n\t"
      "clr %D[t]\n\t"
      "subi %[s], 16\n"
      "2:\n\t"
      "cpi %[s], 8\n\t"
      "brlo 3f\n\t"
      "mov %A[t], %B[t]\n\t"
      "mov %B[t], %C[t]\n\t"
      "mov %C[t], %D[t]\n\t"
      "clr %D[t]\n\t"
      "subi %[s], 8\n"
      "3:\n\t"
      "tst %[s]\n\t"
      "breq 4f\n"
      "5:\n\t"
      "lsr %D[t]\n\t"
      "ror %C[t]\n\t"
      "ror %B[t]\n\t"
      "ror %A[t]\n\t"
      "dec %[s]\n\t"
      "brne 5b\n"
      "4:\n\t"
      "subi %A[t], 0xFF\n\t"  // + 1
      "sbci %B[t], 0xFF\n\t"
      "sbci %C[t], 0xFF\n\t"
      "sbci %D[t], 0xFF\n\t"
      "lsr %D[t]\n\t"
      "ror %C[t]\n\t"
      "ror %B[t]\n\t"
      "ror %A[t]\n"
      "9:\n\t"  // the clamp: t >= 2^16, or t >= 2^8 for an 8-bit output
      "or %D[t], %C[t]\n\t"
      "brne 6f\n\t"
      "cp %[qhi], %B[t]\n\t"
      "brsh 7f\n"
      "6:\n\t"
      "ldi %A[t], 0xFF\n\t"
      "mov %B[t], %[qhi]\n"
      "7:\n\t"
      : [t] "=&d"(t), [v] "+r"(v), [m0] "=&r"(m0), [m1] "=&r"(m1), [s] "=&d"(s), [p1] "=&r"(p1),
        [zero] "=&r"(zero), "+z"(z)
      : [qhi] "r"(qhi)
      : "r0");
  return static_cast<uint16_t>(t);
}

// Four rows' dot products from the interleaved cache, each less the layer's offset:
// d_r = sum_j w[r][j] h[j] - offset (u8 x u8). In 24 bits: n <= kMaxWidth = 128, so
// |d_r| <= 128 x 128 x 255 < 2^23, and the sums start from -offset modulo 2^24.
// w advances past the block.
struct Dot4 {
  __int24 d0, d1, d2, d3;
};
inline Dot4 dot4(const uint8_t*& w, const uint8_t* h, uint8_t n, __int24 neg_offset) {
  Dot4 d;
  uint8_t wv, x, zero;
  uint8_t groups = static_cast<uint8_t>(n >> 2), rest = static_cast<uint8_t>(n & 3);
#define VALVERL_MAC4(acc) \
  "ld %[w], Z+\n\t"       \
  "mul %[w], %[x]\n\t"    \
  "add %A[" acc           \
  "], r0\n\t"             \
  "adc %B[" acc           \
  "], r1\n\t"             \
  "adc %C[" acc "], %[zero]\n\t"
#define VALVERL_STEP4 \
  "ld %[x], X+\n\t" VALVERL_MAC4("d0") VALVERL_MAC4("d1") VALVERL_MAC4("d2") VALVERL_MAC4("d3")
  asm volatile(
      "clr %[zero]\n\t"
      "mov %A[d0], %A[init]\n\t"
      "mov %B[d0], %B[init]\n\t"
      "mov %C[d0], %C[init]\n\t"
      "mov %A[d1], %A[init]\n\t"
      "mov %B[d1], %B[init]\n\t"
      "mov %C[d1], %C[init]\n\t"
      "mov %A[d2], %A[init]\n\t"
      "mov %B[d2], %B[init]\n\t"
      "mov %C[d2], %C[init]\n\t"
      "mov %A[d3], %A[init]\n\t"
      "mov %B[d3], %B[init]\n\t"
      "mov %C[d3], %C[init]\n\t"
      "tst %[groups]\n\t"
      "brne 1f\n\t"
      "rjmp 2f\n"  // breq cannot reach past the unrolled block
      "1:\n\t" VALVERL_STEP4 VALVERL_STEP4 VALVERL_STEP4 VALVERL_STEP4
      "dec %[groups]\n\t"
      "breq 2f\n\t"
      "rjmp 1b\n"
      "2:\n\t"
      "tst %[rest]\n\t"
      "breq 4f\n"
      "3:\n\t" VALVERL_STEP4
      "dec %[rest]\n\t"
      "brne 3b\n"
      "4:\n\t"
      "clr __zero_reg__\n\t"
      : [d0] "=&r"(d.d0), [d1] "=&r"(d.d1), [d2] "=&r"(d.d2), [d3] "=&r"(d.d3), [w] "=&r"(wv),
        [x] "=&r"(x), [zero] "=&r"(zero), [groups] "+r"(groups), [rest] "+r"(rest), "+z"(w), "+x"(h)
      : [init] "r"(neg_offset)
      : "r0", "memory");
#undef VALVERL_STEP4
#undef VALVERL_MAC4
  return d;
}

// The first layer's dot product for one row: sum_j s16 flash[z + 2 j] * u16 h[j], j < 4 (the
// format's observation), unrolled; z advances past the row's weights.
inline int32_t dot_first(uint16_t& z, const uint16_t* h) {
  int32_t acc;
  uint8_t wl, wh, hl, hh, zero;
#define VALVERL_TERM                                                       \
  "lpm %[wl], Z+\n\t"                                                      \
  "lpm %[wh], Z+\n\t"                                                      \
  "ld %[hl], X+\n\t"                                                       \
  "ld %[hh], X+\n\t"                                                       \
  "mul %[wl], %[hl]\n\t" /* bits 0-15, unsigned */                         \
  "add %A[acc], r0\n\t"                                                    \
  "adc %B[acc], r1\n\t"                                                    \
  "adc %C[acc], %[zero]\n\t"                                               \
  "adc %D[acc], %[zero]\n\t"                                               \
  "mul %[wl], %[hh]\n\t" /* bits 8-23, unsigned */                         \
  "add %B[acc], r0\n\t"                                                    \
  "adc %C[acc], r1\n\t"                                                    \
  "adc %D[acc], %[zero]\n\t"                                               \
  "mulsu %[wh], %[hl]\n\t" /* bits 8-23, signed: the sign (carry) first */ \
  "sbc %D[acc], %[zero]\n\t"                                               \
  "add %B[acc], r0\n\t"                                                    \
  "adc %C[acc], r1\n\t"                                                    \
  "adc %D[acc], %[zero]\n\t"                                               \
  "mulsu %[wh], %[hh]\n\t" /* bits 16-31, signed (the top: modulo 2^32) */ \
  "add %C[acc], r0\n\t"                                                    \
  "adc %D[acc], r1\n\t"
  asm volatile(
      "clr %[zero]\n\t"
      "clr %A[acc]\n\t"
      "clr %B[acc]\n\t"
      "movw %C[acc], %A[acc]\n\t" VALVERL_TERM VALVERL_TERM VALVERL_TERM VALVERL_TERM
      "clr __zero_reg__\n\t"
      : [acc] "=&r"(acc), [wl] "=&r"(wl), [wh] "=&a"(wh), [hl] "=&a"(hl), [hh] "=&a"(hh),
        [zero] "=&r"(zero), "+z"(z), "+x"(h)
      :
      : "r0", "memory");
#undef VALVERL_TERM
  return acc;
}

struct ModelMem {
  uint8_t u8(uint16_t o) const { return pgm_read_byte(kModelFlashBase + o); }
  uint16_t u16(uint16_t o) const { return pgm_read_word(kModelFlashBase + o); }
  uint32_t u32(uint16_t o) const { return pgm_read_dword(kModelFlashBase + o); }
  // GPIOR0 = 2 + layer at each layer's start (1 during the whole inference): the emulator's
  // trace times each layer.
  void mark(uint8_t v) const { GPIOR0 = v; }
  // A few bytes (1..255): a row's bias, multiplier and shift.
  void read(uint16_t o, void* dst, uint16_t n) const;

  // sum_j s16[o + 2 j] * u16 h[j] (the output layer): four MULs per term, the
  // signed partial products sign-extended by hand, ~34 cycles.
  __attribute__((noinline)) int32_t dot_wide(uint16_t o, const uint16_t* h, uint16_t n) const {
    int32_t acc;
    uint8_t wl, wh, hl, hh;
    const uint8_t zero = 0;
    uint16_t z = static_cast<uint16_t>(kModelFlashBase + o);
    uint8_t count = static_cast<uint8_t>(n);  // n <= kMaxWidth
    asm volatile(
        "clr %A[acc]\n\t"
        "clr %B[acc]\n\t"
        "clr %C[acc]\n\t"
        "clr %D[acc]\n\t"
        "1:\n\t"
        "tst %[n]\n\t"
        "breq 2f\n\t"
        "lpm %[wl], Z+\n\t"
        "lpm %[wh], Z+\n\t"
        "ld %[hl], X+\n\t"
        "ld %[hh], X+\n\t"
        "mul %[wl], %[hl]\n\t"  // bits 0-15, unsigned
        "add %A[acc], r0\n\t"
        "adc %B[acc], r1\n\t"
        "adc %C[acc], %[zero]\n\t"
        "adc %D[acc], %[zero]\n\t"
        "mul %[wl], %[hh]\n\t"  // bits 8-23, unsigned
        "add %B[acc], r0\n\t"
        "adc %C[acc], r1\n\t"
        "adc %D[acc], %[zero]\n\t"
        "mulsu %[wh], %[hl]\n\t"  // bits 8-23, signed: add, then extend the sign
        "add %B[acc], r0\n\t"
        "adc %C[acc], r1\n\t"
        "adc %D[acc], %[zero]\n\t"
        "sbrc r1, 7\n\t"
        "dec %D[acc]\n\t"
        "mulsu %[wh], %[hh]\n\t"  // bits 16-31, signed (the top: modulo 2^32)
        "add %C[acc], r0\n\t"
        "adc %D[acc], r1\n\t"
        "dec %[n]\n\t"
        "rjmp 1b\n"
        "2:\n\t"
        "clr __zero_reg__\n\t"
        : [acc] "=&r"(acc), [wl] "=&r"(wl), [wh] "=&a"(wh), [hl] "=&a"(hl), [hh] "=&a"(hh),
          [n] "+r"(count), "+z"(z), "+x"(h)
        : [zero] "r"(zero)
        : "r0");
    return acc;
  }

  // sum_j flash[o + j] * h[j], unsigned (the weights are stored offset by 128); n <= 256.
  __attribute__((noinline)) uint32_t dot_narrow(uint16_t o, const uint8_t* h, uint16_t n) const {
    uint32_t acc;
    uint8_t w, x;
    uint8_t groups = static_cast<uint8_t>(n >> 4), rest = static_cast<uint8_t>(n & 15);
    const uint8_t zero = 0;
    uint16_t z = static_cast<uint16_t>(kModelFlashBase + o);
#define VALVERL_MAC     \
  "lpm %[w], Z+\n\t"    \
  "ld %[x], X+\n\t"     \
  "mul %[w], %[x]\n\t"  \
  "add %A[acc], r0\n\t" \
  "adc %B[acc], r1\n\t" \
  "adc %C[acc], %[zero]\n\t"
    asm volatile(
        "clr %A[acc]\n\t"
        "clr %B[acc]\n\t"
        "clr %C[acc]\n\t"
        "clr %D[acc]\n\t"
        "tst %[groups]\n\t"
        "brne 1f\n\t"
        "rjmp 2f\n"
        "1:\n\t" VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC
            VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC VALVERL_MAC
                VALVERL_MAC VALVERL_MAC
        "dec %[groups]\n\t"
        "breq 2f\n\t"
        "rjmp 1b\n"
        "2:\n\t"
        "tst %[rest]\n\t"
        "breq 4f\n"
        "3:\n\t" VALVERL_MAC
        "dec %[rest]\n\t"
        "brne 3b\n"
        "4:\n\t"
        "clr __zero_reg__\n\t"
        : [acc] "=&r"(acc), [w] "=&r"(w), [x] "=&r"(x), [groups] "+r"(groups), [rest] "+r"(rest),
          "+z"(z), "+x"(h)
        : [zero] "r"(zero)
        : "r0");
#undef VALVERL_MAC
    return acc;
  }

  // policy::layer's integers (policy.h): the kernels above, one unit() per row.
  // Not inlined: the row loop has the registers to itself.
  inline void layer(uint8_t kind, uint16_t rows, const uint16_t* in, const uint8_t* narrow,
                    uint16_t n_in, uint16_t n_out, uint8_t bits, uint16_t* out, int32_t& zq) const
      __attribute__((noinline));

  // The same from RAM (the cache's last n_live_rows % 4 rows): ld Z+ for the weight, 9 cycles
  // per multiply-accumulate.
  static __attribute__((noinline)) uint32_t dot_narrow_ram(const uint8_t* w, const uint8_t* h,
                                                           uint16_t n) {
    uint32_t acc;
    uint8_t wv, x;
    uint8_t groups = static_cast<uint8_t>(n >> 4), rest = static_cast<uint8_t>(n & 15);
    const uint8_t zero = 0;
#define VALVERL_MAC_RAM \
  "ld %[w], Z+\n\t"     \
  "ld %[x], X+\n\t"     \
  "mul %[w], %[x]\n\t"  \
  "add %A[acc], r0\n\t" \
  "adc %B[acc], r1\n\t" \
  "adc %C[acc], %[zero]\n\t"
    asm volatile(
        "clr %A[acc]\n\t"
        "clr %B[acc]\n\t"
        "clr %C[acc]\n\t"
        "clr %D[acc]\n\t"
        "tst %[groups]\n\t"
        "brne 1f\n\t"
        "rjmp 2f\n"
        "1:\n\t" VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM
            VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM
                VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM VALVERL_MAC_RAM
                    VALVERL_MAC_RAM
        "dec %[groups]\n\t"
        "breq 2f\n\t"
        "rjmp 1b\n"
        "2:\n\t"
        "tst %[rest]\n\t"
        "breq 4f\n"
        "3:\n\t" VALVERL_MAC_RAM
        "dec %[rest]\n\t"
        "brne 3b\n"
        "4:\n\t"
        "clr __zero_reg__\n\t"
        : [acc] "=&r"(acc), [w] "=&r"(wv), [x] "=&r"(x), [groups] "+r"(groups), [rest] "+r"(rest),
          "+z"(w), "+x"(h)
        : [zero] "r"(zero)
        : "r0");
#undef VALVERL_MAC_RAM
    return acc;
  }
};

inline void ModelMem::layer(uint8_t kind, uint16_t rows, const uint16_t* in, const uint8_t* narrow,
                            uint16_t n_in, uint16_t n_out, uint8_t bits, uint16_t* out,
                            int32_t& zq) const {
  uint16_t z = static_cast<uint16_t>(kModelFlashBase + rows);           // each row's bias, M, S
  uint16_t w = static_cast<uint16_t>(rows + n_out * policy::kRowSize);  // the weights
  const uint8_t qhi = bits == 8 ? 0x00 : 0xFF;
  if (kind == policy::kWide && n_in == policy::kInputs && bits != 0) {  // the first layer
    uint16_t wz = static_cast<uint16_t>(kModelFlashBase + w);
    for (uint16_t i = 0; i < n_out; ++i) {
      if (unit_is_dead(static_cast<uint16_t>(z - kModelFlashBase))) {  // always 0
        out[i] = 0;
        z = static_cast<uint16_t>(z + policy::kRowSize);
        wz = static_cast<uint16_t>(wz + 2 * policy::kInputs);
      } else {
        out[i] = unit(z, dot_first(wz, in), qhi);
      }
    }
    return;
  }
  int32_t offset = 0;  // narrow: the weights' +128 offset, 128 sum_j h_j
  if (kind == policy::kNarrow) {
    uint16_t sum_h = 0;  // n_in <= kMaxWidth: at most 128 x 255
    for (uint16_t j = 0; j < n_in; ++j) sum_h = static_cast<uint16_t>(sum_h + narrow[j]);
    offset = static_cast<int32_t>(static_cast<uint32_t>(sum_h) << 7);
    if (bits != 0 && w == narrow_cache_offset) {  // the cache (cache_narrow): live units only
      const uint8_t cols = n_live_cols;
      for (uint8_t c = 0; c < cols; ++c) live_inputs[c] = narrow[live_cols[c]];
      for (uint16_t i = 0; i < n_out; ++i) out[i] = 0;  // a dead unit's output
      const uint8_t* ram = narrow_cache;
      const __int24 neg = static_cast<__int24>(-offset);
      auto row = [&](uint8_t r) {
        const uint8_t i = live_rows[r];
        return static_cast<uint16_t>(z + (static_cast<uint16_t>(i) << 3) - i);  // z + 7 i
      };
      const uint8_t blocked = static_cast<uint8_t>(n_live_rows & ~3u);
      uint8_t r = 0;
      for (; r < blocked; r = static_cast<uint8_t>(r + 4)) {
        const Dot4 d = dot4(ram, live_inputs, cols, neg);
        uint16_t zr = row(r);
        out[live_rows[r]] = unit(zr, d.d0, qhi);
        zr = row(static_cast<uint8_t>(r + 1));
        out[live_rows[r + 1]] = unit(zr, d.d1, qhi);
        zr = row(static_cast<uint8_t>(r + 2));
        out[live_rows[r + 2]] = unit(zr, d.d2, qhi);
        zr = row(static_cast<uint8_t>(r + 3));
        out[live_rows[r + 3]] = unit(zr, d.d3, qhi);
      }
      for (; r < n_live_rows; ++r, ram += cols) {
        uint16_t zr = row(r);
        out[live_rows[r]] =
            unit(zr, static_cast<int32_t>(dot_narrow_ram(ram, live_inputs, cols)) - offset, qhi);
      }
      return;
    }
  }
  // Any other layer (the output layer; a narrow layer the cache does not hold), row by row.
  for (uint16_t i = 0; i < n_out; ++i) {
    int32_t v;
    if (kind == policy::kWide) {
      v = dot_wide(w, in, n_in);
      w = static_cast<uint16_t>(w + 2 * n_in);
    } else {
      v = static_cast<int32_t>(dot_narrow(w, narrow, n_in)) - offset;
      w = static_cast<uint16_t>(w + n_in);
    }
    if (bits == 0) {  // the output layer (one unit), signed: policy::requantise
      const uint16_t o = static_cast<uint16_t>(z - kModelFlashBase);
      const int32_t acc = static_cast<int32_t>(u32(o)) + v;
      zq = policy::requantise(acc, u16(static_cast<uint16_t>(o + 4)),
                              u8(static_cast<uint16_t>(o + 6)));
      z = static_cast<uint16_t>(z + policy::kRowSize);
    } else {
      out[i] = unit(z, v, qhi);
    }
  }
}

inline void ModelMem::read(uint16_t o, void* dst, uint16_t n) const {
  uint16_t z = static_cast<uint16_t>(kModelFlashBase + o);
  uint8_t* d = static_cast<uint8_t*>(dst);
  uint8_t count = static_cast<uint8_t>(n), b;
  asm volatile(
      "1:\n\t"
      "lpm %[b], Z+\n\t"
      "st X+, %[b]\n\t"
      "dec %[n]\n\t"
      "brne 1b\n\t"
      : [b] "=&r"(b), [n] "+r"(count), "+z"(z), "+x"(d)
      :
      : "memory");
}

}  // namespace fw
}  // namespace valverl
