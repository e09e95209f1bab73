// valve_fil: the bench without a bench. Runs the real firmware ELF in simavr as an
// ATmega2560 at 16 MHz, bridges UART0 to a pseudo-terminal, reads the motor PWM from the
// firmware's OCR3C writes, and feeds the angle sensor (ADC2) and the current sense (ADC0)
// from the project's ValvePlant, integrated in simulated time in 1 ms steps. The host
// connects to the printed pty exactly as to /dev/ttyACM0.
//
//   valve_fil --elf build/firmware/valve_firmware.elf --valve valve1 --speed 10
//   -> prints "valve_fil: pty /dev/pts/N" and runs until killed (or --duration)
//
// The plant runs with latency_s = 0: here the delay between a sample and the PWM it causes
// is real (serial frames, the host's computation, the firmware's loop), not modelled.
// Traps worked around (see shared/notes/simavr-firmware-in-the-loop.md): D3 is INT5 (strict
// level triggering off), sleep is paced to the wall clock (replaced: we pace ourselves),
// the pty transmit buffer has no back-pressure (pace to a speed the host keeps up with).
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <algorithm>
#include <thread>
#include <vector>

extern "C" {
#include <avr_adc.h>
#include <avr_eeprom.h>
#include <avr_extint.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_io.h>
#include <sim_irq.h>
#include <sim_time.h>
// uart_pty.h has no extern "C" guard of its own.
#include <uart_pty.h>
}

#include "core/random.h"
#include "envs/valve_params.h"
#include "envs/valve_plant.h"
#include "firmware/logic/firmware_core.h"

namespace {

using Clock = std::chrono::steady_clock;
constexpr uint32_t kCpuHz = 16000000;
constexpr uint32_t kMillivolts = 5000;  // Vcc = AVcc = Aref (AVcc reference, as on the board)
constexpr uint16_t kOcr3cl = 0x9C, kOcr3ch = 0x9D, kIcr3l = 0x96, kIcr3h = 0x97;  // iom2560.h
constexpr double kShuntVoltsPerAmp = 1.65;  // Motor Shield R3 current sense

struct Options {
  std::string elf;
  std::string valve = "valve1";
  double speed = 10.0;        // simulated seconds per wall second; 0: as fast as possible
  double duration_s = 0.0;    // stop after this much simulated time; 0: until killed
  uint64_t seed = 1;
  bool blank_eeprom = false;  // start as a freshly flashed board: no range, no calibration
  double rest_mv = 4500.0;    // sensor output with the plate at rest (angle 1)
  double stop_mv = 500.0;     // sensor output with the plate at the driven stop (angle 0)
  std::string trace;          // file of "t_s event value" lines: pwm writes, received bytes
  std::vector<std::pair<double, int>> garbage;  // (sim time, bytes) injected towards the host
};

struct Sim {
  Options opt;
  avr_t* avr = nullptr;
  uart_pty_t pty{};
  valverl::ValvePlant* plant = nullptr;
  valverl::PlantState state;
  valverl::Rng rng{1};
  valverl::Rng garbage_rng{2};
  double duty = 0.0;
  avr_irq_t* adc_angle = nullptr;
  avr_irq_t* adc_current = nullptr;
  FILE* trace = nullptr;
  Clock::time_point wall_start;
  size_t next_garbage = 0;
  uint64_t pwm_writes = 0, rx_bytes = 0, injected = 0;
};

Sim g;
std::atomic<bool> g_stop{false};

double sim_time(const avr_t* avr) { return static_cast<double>(avr->cycle) / kCpuHz; }

uint32_t angle_millivolts() {
  const auto& p = g.plant->params();
  const double a = g.plant->normalised_angle(g.state) + p.sensor_noise * g.rng.normal();
  const double mv = g.opt.stop_mv + (g.opt.rest_mv - g.opt.stop_mv) * a;
  return static_cast<uint32_t>(std::lround(std::clamp(mv, 0.0, double(kMillivolts))));
}
uint32_t current_millivolts() {
  const double mv = 1000.0 * kShuntVoltsPerAmp * std::abs(g.state.current);
  return static_cast<uint32_t>(std::lround(std::clamp(mv, 0.0, 3300.0)));
}
void feed_adc() {
  avr_raise_irq(g.adc_angle, angle_millivolts());
  avr_raise_irq(g.adc_current, current_millivolts());
}

// OCR3C low byte written (avr-gcc writes the high byte first): the new duty is complete.
void on_ocr3c(avr_t* avr, avr_io_addr_t, uint8_t v, void*) {
  const uint16_t ocr = static_cast<uint16_t>(v | (avr->data[kOcr3ch] << 8));
  const uint16_t top = static_cast<uint16_t>(avr->data[kIcr3l] | (avr->data[kIcr3h] << 8));
  g.duty = top == 0 ? 0.0 : std::min(1.0, static_cast<double>(ocr) / top);
  ++g.pwm_writes;
  if (g.trace) std::fprintf(g.trace, "%.6f pwm %.5f\n", sim_time(avr), g.duty);
}

void on_uart_input(avr_irq_t*, uint32_t value, void*) {
  ++g.rx_bytes;
  if (g.trace) std::fprintf(g.trace, "%.6f rx %u\n", sim_time(g.avr), value & 0xFF);
}

// The ADC samples when the firmware starts a conversion: refresh the inputs then.
void on_adc_trigger(avr_irq_t*, uint32_t, void*) { feed_adc(); }

avr_cycle_count_t plant_tick(avr_t* avr, avr_cycle_count_t when, void*) {
  g.state = g.plant->step(g.state, g.duty, 1e-3, g.rng);
  feed_adc();
  const double t = sim_time(avr);
  while (g.next_garbage < g.opt.garbage.size() && g.opt.garbage[g.next_garbage].first <= t) {
    // Into the pty's AVR-to-host stream, as line noise on the board's TX would.
    for (int i = 0; i < g.opt.garbage[g.next_garbage].second; ++i) {
      const uint8_t b = (i % 7 == 0) ? valverl::proto::kStart : static_cast<uint8_t>(g.garbage_rng.below(256));
      avr_raise_irq(g.pty.irq + IRQ_UART_PTY_BYTE_IN, b);
      ++g.injected;
    }
    if (g.trace) std::fprintf(g.trace, "%.6f garbage %d\n", t, g.opt.garbage[g.next_garbage].second);
    ++g.next_garbage;
  }
  if (g.opt.speed > 0.0) {
    const auto target = g.wall_start + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(t / g.opt.speed));
    const auto now = Clock::now();
    if (target - now > std::chrono::microseconds(200)) std::this_thread::sleep_until(target);
  }
  if (g.opt.duration_s > 0.0 && t >= g.opt.duration_s) g_stop = true;
  return when + avr_usec_to_cycles(avr, 1000);
}

// The firmware sleeps between interrupts; simavr would usleep for the slept time. We pace
// in plant_tick instead, so sleeping costs nothing here.
void no_sleep(avr_t*, avr_cycle_count_t) {}

void on_signal(int) { g_stop = true; }

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "valve_fil: %s\n"
               "usage: valve_fil --elf FILE [--valve NAME] [--speed X] [--duration S] [--seed N]\n"
               "                 [--blank-eeprom] [--rest-mv MV] [--stop-mv MV] [--trace FILE]\n"
               "                 [--garbage T:N]...\n",
               why);
  std::exit(2);
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value after " + a).c_str());
      return argv[++i];
    };
    if (a == "--elf") o.elf = value();
    else if (a == "--valve") o.valve = value();
    else if (a == "--speed") o.speed = std::stod(value());
    else if (a == "--duration") o.duration_s = std::stod(value());
    else if (a == "--seed") o.seed = std::stoull(value());
    else if (a == "--blank-eeprom") o.blank_eeprom = true;
    else if (a == "--rest-mv") o.rest_mv = std::stod(value());
    else if (a == "--stop-mv") o.stop_mv = std::stod(value());
    else if (a == "--trace") o.trace = value();
    else if (a == "--garbage") {
      const std::string v = value();
      const auto colon = v.find(':');
      if (colon == std::string::npos) usage("--garbage takes T:N (simulated seconds : bytes)");
      o.garbage.emplace_back(std::stod(v.substr(0, colon)), std::stoi(v.substr(colon + 1)));
    } else usage(("unknown option " + a).c_str());
  }
  if (o.elf.empty()) usage("--elf is required");
  if (o.speed < 0.0) usage("--speed must be >= 0");
  return o;
}

// The settings block a configured board holds: the valve's control range and the sensor
// calibration matching --rest-mv/--stop-mv (what `valverl bench calibrate` would measure).
std::vector<uint8_t> configured_eeprom(const valverl::ValveParams& valve, const Options& o) {
  using namespace valverl;
  fw::Settings s;
  s.range.pwm_min = static_cast<uint16_t>(std::lround(valve.control_min * proto::kPwmScale));
  s.range.pwm_max = static_cast<uint16_t>(std::lround(valve.control_max * proto::kPwmScale));
  auto raw = [](double mv) {
    return static_cast<uint16_t>(proto::kOversample * std::floor(mv * 1023.0 / kMillivolts));
  };
  s.calibration.raw_rest = raw(o.rest_mv);
  s.calibration.raw_stop = raw(o.stop_mv);
  std::vector<uint8_t> ee(fw::kEepromSize);
  fw::encode_settings(s, ee.data());
  return ee;
}

}  // namespace

int main(int argc, char** argv) {
  g.opt = parse(argc, argv);
  // uart_pty's thread is stopped with SIGINT: without a handler it would end the process.
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);

  valverl::ValveParams valve;
  try {
    valve = valverl::load_valve(g.opt.valve);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "valve_fil: %s\n", e.what());
    return 2;
  }
  valverl::PlantParams pp = valve.plant;
  pp.latency_s = 0.0;
  valverl::ValvePlant plant(pp);
  g.plant = &plant;
  g.rng = valverl::Rng(g.opt.seed);
  g.garbage_rng = valverl::Rng(g.opt.seed).split(7);
  g.state = plant.rest_state();
  plant.begin_episode(g.state, g.rng);

  elf_firmware_t fw;
  std::memset(&fw, 0, sizeof(fw));
  if (elf_read_firmware(g.opt.elf.c_str(), &fw) != 0) {
    std::fprintf(stderr, "valve_fil: cannot read firmware %s\n", g.opt.elf.c_str());
    return 2;
  }
  g.avr = avr_make_mcu_by_name("atmega2560");
  if (!g.avr) {
    std::fprintf(stderr, "valve_fil: simavr has no atmega2560\n");
    return 2;
  }
  avr_init(g.avr);
  avr_load_firmware(g.avr, &fw);
  // The ELF carries no .mmcu section: clock and voltages by hand.
  g.avr->frequency = kCpuHz;
  g.avr->vcc = g.avr->avcc = g.avr->aref = kMillivolts;
  g.avr->sleep = no_sleep;
  // D3 (PE5) is also INT5: in low-level mode simavr polls it every cycle while low.
  for (uint8_t i = 0; i < 8; ++i) avr_extint_set_strict_lvl_trig(g.avr, i, 0);

  if (!g.opt.blank_eeprom) {
    std::vector<uint8_t> ee = configured_eeprom(valve, g.opt);
    avr_eeprom_desc_t d;
    d.ee = ee.data();
    d.offset = 0;
    d.size = static_cast<uint32_t>(ee.size());
    avr_ioctl(g.avr, AVR_IOCTL_EEPROM_SET, &d);
  }

  avr_register_io_write(g.avr, kOcr3cl, on_ocr3c, nullptr);
  g.adc_angle = avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC2);
  g.adc_current = avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
  avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                          on_adc_trigger, nullptr);
  avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                          on_uart_input, nullptr);
  feed_adc();

  if (!g.opt.trace.empty()) {
    g.trace = std::fopen(g.opt.trace.c_str(), "w");
    if (!g.trace) {
      std::fprintf(stderr, "valve_fil: cannot write %s\n", g.opt.trace.c_str());
      return 2;
    }
  }

  uart_pty_init(g.avr, &g.pty);
  uart_pty_connect(&g.pty, '0');
  std::printf("valve_fil: pty %s\n", g.pty.pty.slavename);
  std::printf("valve_fil: firmware %s, valve %s, speed %gx%s\n", g.opt.elf.c_str(),
              valve.name.c_str(), g.opt.speed, g.opt.blank_eeprom ? ", blank EEPROM" : "");
  std::fflush(stdout);

  avr_cycle_timer_register_usec(g.avr, 1000, plant_tick, nullptr);
  g.wall_start = Clock::now();
  int state = cpu_Running;
  while (!g_stop) {
    state = avr_run(g.avr);
    if (state == cpu_Done || state == cpu_Crashed) break;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - g.wall_start).count();
  const double t = sim_time(g.avr);
  std::printf("valve_fil: stopped (%s) after %.3f s simulated in %.3f s: %.2fx real time; "
              "%llu PWM writes, %llu bytes received, %llu garbage bytes injected\n",
              state == cpu_Crashed ? "firmware crashed" : state == cpu_Done ? "firmware done" : "signal",
              t, wall, wall > 0 ? t / wall : 0.0, static_cast<unsigned long long>(g.pwm_writes),
              static_cast<unsigned long long>(g.rx_bytes), static_cast<unsigned long long>(g.injected));
  std::fflush(stdout);
  if (g.trace) std::fclose(g.trace);
  // No uart_pty_stop: it signals its thread with SIGINT; exiting closes the pty master and
  // the client sees EIO, as when a board is unplugged.
  std::_Exit(state == cpu_Crashed ? 3 : 0);
}
