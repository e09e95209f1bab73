// The register layer of the bench firmware: ATmega2560 @ 16 MHz (Arduino Mega 2560) with an
// Arduino Motor Shield R3, channel A, and the magnetic angle sensor on A2.
//
//   D3  = PE5 = OC3C  motor PWM (Timer3, phase-correct, TOP = ICR3 = 800: 10 kHz)
//   D12 = PB6         direction A, held high: the motor only ever opens against the spring
//   D9  = PH6         brake A, held low: a braked (shorted) motor would resist the spring
//                     that must return the plate to rest when PWM is 0
//   A0  = ADC0        motor current sense (1.65 V/A on the shield)
//   A2  = ADC2        angle sensor
//   Timer1            50 ms tick (CTC, /64, OCR1A = 12499)
//   UART0             host link, 115200 8N1 (U2X, UBRR 16: 117647 baud, +2.1 %, as the
//                     Arduino core does)
//   Timer4            free-running CPU cycle counter (inference timing, reported to the host)
//   GPIOR0            1 during each inference: the emulator counts its cycles exactly
//   AVR watchdog      250 ms, reset only on the tick path: a hung main loop resets the board
//   flash 0x8000-     the model (model_flash.h), written through the bootloader's SPM service
//
// Everything else (protocol, settings, watchdog, clamping, the policy) is in firmware/logic.
// valverl_firmware_main() is the whole firmware: main.cpp (CMake) and the Arduino sketch
// (firmware/arduino) both just call it.
#include "board.h"

#include <avr/boot.h>
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

#include "../logic/firmware_core.h"

namespace {

constexpr uint16_t kPwmTop = 800;         // ICR3: 16 MHz / (2 * 800) = 10 kHz
constexpr uint16_t kTickCompare = 12499;  // 16 MHz / 64 / 12500 = 20 Hz

// Byte rings between the UART interrupts and the main loop (power-of-two sizes).
template <uint8_t kSize>
struct Ring {
  volatile uint8_t head = 0, tail = 0;
  uint8_t data[kSize];
  bool empty() const { return head == tail; }
  uint8_t free_space() const {
    return static_cast<uint8_t>(kSize - 1 - ((head - tail) & (kSize - 1)));
  }
  void put(uint8_t b) {
    data[head & (kSize - 1)] = b;
    head = static_cast<uint8_t>(head + 1);
  }
  uint8_t get() {
    const uint8_t b = data[tail & (kSize - 1)];
    tail = static_cast<uint8_t>(tail + 1);
    return b;
  }
};

Ring<128> rx_ring;
Ring<128> tx_ring;
volatile bool tick_pending = false;
volatile uint16_t cycles_high = 0;  // Timer4 overflows

// The bootloader's SPM service (Optiboot >= 8): "rjmp do_spm" at byte 0x3FC02, the major
// version at the last byte of flash. boot_spm.S is the emulator's copy of that interface.
constexpr uint32_t kBootServiceByte = 0x3FC02;
constexpr uint16_t kBootServiceWord = 0xFE01;  // (0x3FC02 >> 1) & 0xFFFF, EIND = 1
bool boot_service_present() {
  const uint8_t major = pgm_read_byte_far(0x3FFFFUL);
  const uint8_t jump_high = pgm_read_byte_far(kBootServiceByte + 1);
  RAMPZ = 0;
  return major >= 8 && major < 0xFF && (jump_high & 0xF0) == 0xC0;  // an rjmp
}
void boot_spm(uint16_t address, uint8_t command, uint16_t data) {
  asm volatile(
      "movw r24, %[addr]\n\t"
      "mov r22, %[cmd]\n\t"
      "movw r20, %[data]\n\t"
      "ldi r30, lo8(%[entry])\n\t"
      "ldi r31, hi8(%[entry])\n\t"
      "ldi r18, 1\n\t"
      "out %[eind], r18\n\t"
      "eicall\n\t"
      "clr r18\n\t"
      "out %[eind], r18\n\t"
      :
      : [addr] "r"(address), [cmd] "r"(command), [data] "r"(data), [entry] "i"(kBootServiceWord),
        [eind] "I"(_SFR_IO_ADDR(EIND))
      : "r0", "r18", "r19", "r20", "r21", "r22", "r23", "r24", "r25", "r26", "r27", "r30", "r31",
        "memory");
}

class AvrHal : public valverl::fw::Hal {
 public:
  uint16_t set_pwm(uint16_t pwm) override {
    const uint32_t counts = (static_cast<uint32_t>(pwm) * kPwmTop + valverl::proto::kPwmScale / 2) /
                            valverl::proto::kPwmScale;
    OCR3C = static_cast<uint16_t>(counts);  // 16-bit write: high byte first (avr-gcc does it)
    return static_cast<uint16_t>(counts * valverl::proto::kPwmScale / kPwmTop);
  }
  bool send(const uint8_t* data, uint8_t n) override {
    if (tx_ring.free_space() < n) return false;
    for (uint8_t i = 0; i < n; ++i) tx_ring.put(data[i]);
    UCSR0B |= _BV(UDRIE0);
    return true;
  }
  void save(const uint8_t* ee, uint8_t n) override {
    // Blocks ~3.4 ms per changed byte: settings are written while setting up, not in an episode.
    eeprom_update_block(ee, reinterpret_cast<void*>(0), n);
  }
  valverl::fw::ModelMem model() override { return {}; }
  bool write_model_page(uint16_t offset, const uint8_t* page) override {
    if (!boot_service_present()) return false;
    const uint16_t base = static_cast<uint16_t>(valverl::fw::kModelFlashBase + offset);
    // ~9 ms with interrupts off (the RWW section, vectors included, is busy): an upload runs
    // with the valve at rest, and the host waits for each chunk's answer, so no byte is lost.
    const uint8_t sreg = SREG;
    cli();
    RAMPZ = 0;
    wdt_reset();
    boot_spm(base, __BOOT_PAGE_ERASE, 0);
    for (uint16_t i = 0; i < valverl::fw::kModelPage; i += 2)
      boot_spm(static_cast<uint16_t>(base + i), __BOOT_PAGE_FILL,
               static_cast<uint16_t>(page[i] | (page[i + 1] << 8)));
    boot_spm(base, __BOOT_PAGE_WRITE, 0);
    wdt_reset();
    SREG = sreg;
    return true;
  }
  uint32_t cycles() override {
    const uint8_t sreg = SREG;
    cli();
    const uint16_t lo = TCNT4;
    uint16_t hi = cycles_high;
    if ((TIFR4 & _BV(TOV4)) && lo < 0x8000) ++hi;  // an overflow not yet counted
    SREG = sreg;
    return (static_cast<uint32_t>(hi) << 16) | lo;
  }
  void mark(uint8_t v) override { GPIOR0 = v; }
  void model_ready(const valverl::policy::Model* m) override {
    using namespace valverl;
    fw::narrow_cache_offset = 0;
    if (!m) return;
    uint16_t best = 0;
    uint8_t best_layer = 0;
    for (uint8_t l = 0; l < m->layers; ++l) {
      if (fw::ModelMem{}.u8(m->offset[l]) != policy::kNarrow) continue;
      const uint16_t n = static_cast<uint16_t>(m->sizes[l] * m->sizes[l + 1]);
      if (n > best && n <= fw::kNarrowCacheSize) {
        best = n;
        best_layer = l;
      }
    }
    if (best != 0) fw::cache_narrow(*m, best_layer);
  }
  void kick() override { wdt_reset(); }
};

void init_io() {
  // Motor shield channel A.
  DDRE |= _BV(PE5);
  DDRB |= _BV(PB6);
  PORTB |= _BV(PB6);
  DDRH |= _BV(PH6);
  PORTH &= static_cast<uint8_t>(~_BV(PH6));
  // Timer3: phase-correct PWM with TOP = ICR3 (mode 10), OC3C non-inverting, no prescaler.
  OCR3C = 0;
  ICR3 = kPwmTop;
  TCCR3A = _BV(COM3C1) | _BV(WGM31);
  TCCR3B = _BV(WGM33) | _BV(CS30);
  // Timer1: 50 ms tick.
  TCCR1A = 0;
  OCR1A = kTickCompare;
  TCCR1B = _BV(WGM12) | _BV(CS11) | _BV(CS10);
  TIMSK1 = _BV(OCIE1A);
  // Timer4: free-running at the CPU clock, the overflow counts the high word.
  TCCR4A = 0;
  TCCR4B = _BV(CS40);
  TIMSK4 = _BV(TOIE4);
  // UART0: U2X before UBRR (simavr fixes the bit timing when UBRR0L is written).
  UCSR0A = _BV(U2X0);
  UBRR0H = 0;
  UBRR0L = 16;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
  // ADC: AVcc reference, 125 kHz clock (/128), channels 0-7 only.
  ADCSRB = 0;
  ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);
}

uint16_t convert() {
  ADCSRA |= _BV(ADSC);
  while (ADCSRA & _BV(ADSC)) {
  }
  return ADC;  // ADCL first, then ADCH (the compiler's 16-bit read order)
}

// kOversample conversions summed, after one discarded conversion following the mux switch.
uint16_t read_oversampled(uint8_t channel) {
  ADMUX = _BV(REFS0) | (channel & 0x07);
  convert();
  uint16_t sum = 0;
  for (uint8_t i = 0; i < valverl::proto::kOversample; ++i) sum += convert();
  return sum;
}

}  // namespace

namespace valverl {
namespace fw {
uint8_t narrow_cache[kNarrowCacheSize];
uint16_t narrow_cache_offset = 0;
uint8_t live_rows[policy::kMaxWidth], live_cols[policy::kMaxWidth], live_inputs[policy::kMaxWidth];
uint8_t n_live_rows = 0, n_live_cols = 0;
}  // namespace fw
}  // namespace valverl

ISR(USART0_RX_vect) {
  const uint8_t b = UDR0;
  if (rx_ring.free_space() > 0) rx_ring.put(b);  // a full ring drops: the decoder resyncs
}

ISR(USART0_UDRE_vect) {
  if (tx_ring.empty()) {
    UCSR0B &= static_cast<uint8_t>(~_BV(UDRIE0));
  } else {
    UDR0 = tx_ring.get();
  }
}

ISR(TIMER1_COMPA_vect) { tick_pending = true; }
ISR(TIMER4_OVF_vect) { cycles_high = static_cast<uint16_t>(cycles_high + 1); }

// The reset cause, read before anything else runs. After a watchdog reset the watchdog
// stays enabled at its shortest timeout, so it is switched off here, before .data init.
uint8_t reset_cause __attribute__((section(".noinit")));
extern "C" void read_reset_cause() __attribute__((naked, used, section(".init3")));
extern "C" void read_reset_cause() {
  reset_cause = MCUSR;
  MCUSR = 0;
  wdt_disable();
}

void valverl_firmware_main() {
  static AvrHal hal;
  static valverl::fw::FirmwareCore core(hal);
  init_io();
  uint8_t ee[valverl::fw::kEepromSize];
  eeprom_read_block(ee, reinterpret_cast<const void*>(0), sizeof(ee));
  core.begin(ee, (reset_cause & _BV(WDRF)) != 0);
  wdt_enable(WDTO_250MS);
  set_sleep_mode(SLEEP_MODE_IDLE);
  sei();
  for (;;) {
    while (!rx_ring.empty()) core.on_byte(rx_ring.get());
    if (tick_pending) {
      tick_pending = false;
      // The angle, then the control (on-board mode computes it here), then the current: the
      // PWM changes as early in the tick as the policy allows.
      core.on_angle(read_oversampled(2));
      core.send_sample(read_oversampled(0));
      wdt_reset();
    }
    // Sleep until the next interrupt, unless one came in since the checks above.
    cli();
    if (rx_ring.empty() && !tick_pending) {
      sleep_enable();
      sei();
      sleep_cpu();
      sleep_disable();
    } else {
      sei();
    }
  }
}
