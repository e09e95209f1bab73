// valve_fil: the bench without a bench. Runs the real firmware ELF in simavr as an
// ATmega2560 at 16 MHz, bridges UART0 to a pseudo-terminal, reads the motor PWM from the
// firmware's OCR3C writes, and feeds the angle sensor (ADC2) and the current sense (ADC0)
// from the project's ValvePlant, integrated in simulated time in 1 ms steps. The host
// connects to the printed pty exactly as to /dev/ttyACM0.
//
//   valve_fil --elf build/firmware/valve_firmware.elf --valve valve1 --speed 10
//   -> prints "valve_fil: pty /dev/pts/N" and runs until killed (or --duration)
//
// Two clocks. --speed X paces simulated time to X times the wall clock (a human at a real
// host). --virtual makes time virtual throughout: the emulator runs as fast as it can, and
// whenever the host gets a frame it reacts to (a sample, or an answer it asked for) simulated
// time stands still until the host speaks; the host's bytes then reach the board
// kHostAnswerUs + --link-delay-ms after that frame, whatever the host's real speed or the
// machine's load. The emulator knows what the host gets because it runs the host's decoder
// itself over the exact byte stream the pty carries (the firmware's bytes and injected line
// noise): a sample the noise hides from the host is not waited for, one it merely delays is
// waited for when the host can decode it. Simulated time runs on without waiting only while
// the host is waiting for the board (a request not yet answered, a command no sample has yet
// acknowledged). "run MS" on standard input lets MS of simulated time pass without waiting
// for the host (a host that is late or silent on purpose); the emulator answers
// "valve_fil: ran to T" when it has. Only a host that has read everything and says nothing
// for --lockstep-ms of wall time is given up (it went away: the end of a test).
//
// The plant runs with latency_s = 0: here the delay between a sample and the PWM it causes
// is real (serial frames, the host's computation, the firmware's loop), not modelled.
// Traps worked around (see shared/notes/simavr-firmware-in-the-loop.md): D3 is INT5 (strict
// level triggering off), sleep is paced to the wall clock (replaced: we pace ourselves),
// the pty transmit buffer has no back-pressure (pace to a speed the host keeps up with).
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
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

#include <cxxopts.hpp>

#include "core/random.h"
#include "envs/valve_params.h"
#include "envs/valve_plant.h"
#include "firmware/logic/firmware_core.h"
#include "firmware/logic/policy.h"

namespace {

using Clock = std::chrono::steady_clock;
constexpr uint32_t kCpuHz = 16000000;
constexpr uint32_t kMillivolts = 5000;  // Vcc = AVcc = Aref (AVcc reference, as on the board)
constexpr uint16_t kOcr3cl = 0x9C, kOcr3ch = 0x9D, kIcr3l = 0x96, kIcr3h = 0x97;  // iom2560.h
constexpr uint16_t kTimsk1 = 0x6F;
constexpr uint16_t kGpior0 = 0x3E;
constexpr uint32_t kRamStart = 0x200, kRamEnd = 0x21FF;  // the ATmega2560's 8 kB SRAM
constexpr uint8_t kPaint = 0xA5;
constexpr uint32_t kByteUsec = 85;          // one 8N1 byte at 117647 baud
constexpr uint32_t kHostAnswerUs = 1000;    // virtual time: the host's answer to a sample
constexpr double kShuntVoltsPerAmp = 1.65;  // Motor Shield R3 current sense

struct Options {
  std::string elf;
  std::string valve = "valve1";
  double speed = 10.0;      // simulated seconds per wall second; 0: as fast as possible
  double duration_s = 0.0;  // stop after this much simulated time; 0: until killed
  uint64_t seed = 1;
  bool blank_eeprom = false;  // start as a freshly flashed board: no range, no calibration
  double rest_mv = 4500.0;    // sensor output with the plate at rest (angle 1)
  double stop_mv = 500.0;     // sensor output with the plate at the driven stop (angle 0)
  std::string trace;          // file of "t_s event value" lines: pwm writes, received bytes
  std::vector<std::pair<double, int>> garbage;  // (sim time, bytes) injected towards the host
  double hang_at_s = -1.0;     // from this simulated time the firmware's tick stops: a hang
  double link_delay_ms = 0.0;  // extra delay of host-to-board bytes (a slower host, USB)
  // After each sample frame, hold simulated time up to this long (wall) until the host sends
  // a frame: the host's scheduling on a loaded machine then costs no simulated time. 0: off.
  double lockstep_ms = 0.0;
  bool virtual_time = false;  // --virtual: see the header
  std::string boot;           // the bootloader's SPM service (firmware/avr/boot_spm.S)
  std::string model;          // a model file written to the model region (as avrdude would)
  bool no_pi = false;         // the configured EEPROM holds no fallback PI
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
  bool hung = false;
  avr_irq_t* uart_in = nullptr;
  avr_irq_t* uart_xon = nullptr;
  std::mutex delayed_mutex;
  std::deque<std::pair<avr_cycle_count_t, uint8_t>> delayed;  // (due cycle, byte) to the AVR
  valverl::proto::Decoder host_frames;  // what the host sends (under delayed_mutex)
  // What the host's decoder gets: the firmware's bytes and injected line noise (sim thread).
  valverl::proto::Decoder host_view;
  // The host got a frame it reacts to and has not spoken since: simulated time stands still.
  std::atomic<bool> awaiting_host{false};
  // Under delayed_mutex:
  bool answer_due = false;          // the host's last frame was a request not yet answered
  uint8_t request_seq = 0;          // that request's seq, which its answer carries
  bool command_pending = false;     // a host command no sample has acknowledged yet
  avr_cycle_count_t react_end = 0;  // the cycle the host got the frame it reacts to
  uint8_t command_seq = 0;          // that command's sequence number
  double free_until_s = -1.0;       // "run MS": no lockstep waits until then
  uint64_t inferences = 0, infer_min = 0, infer_max = 0, infer_sum = 0;
  avr_cycle_count_t infer_start = 0;
  uint64_t lockstep_waits = 0, lockstep_timeouts = 0;
  int slave_fd = -1;          // the pty's slave, held open by the emulator
  uint64_t pacing_slips = 0;  // times the emulator fell behind the wall clock and re-anchored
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

avr_cycle_count_t plant_tick(avr_t* avr, avr_cycle_count_t when, void*);
avr_cycle_count_t link_tick(avr_t* avr, avr_cycle_count_t when, void*);

void ensure_timers(avr_t* avr) {
  if (avr_cycle_timer_status(avr, plant_tick, nullptr) == 0)
    avr_cycle_timer_register_usec(avr, 1000, plant_tick, nullptr);
  if (avr_cycle_timer_status(avr, link_tick, nullptr) == 0)
    avr_cycle_timer_register_usec(avr, kByteUsec, link_tick, nullptr);
}

// Commands a sample acknowledges (its ack_seq): until one does, the host is still waiting.
bool acknowledged_by_samples(uint8_t type) {
  using namespace valverl::proto;
  return type == kCmdPwm || type == kCmdOnboardStart || type == kCmdReference ||
         type == kCmdOnboardStop;
}

// Bytes from the host reach the AVR's UART through this queue, from the AVR's own thread:
// simavr 1.6's uart_pty raises them from its pty thread, which races the simulation (the
// UART's receive pump is a cycle timer). The queue also holds them --link-delay-ms.
void on_host_byte(avr_irq_t*, uint32_t value, void*) {
  std::lock_guard<std::mutex> lock(g.delayed_mutex);
  // In virtual time the host reacts to the board's frame it last got kHostAnswerUs after that
  // frame reached it, however fast or slow it really was: simulated time stood still at that
  // frame (lockstep_wait) until now, and a host quicker than the emulator's next millisecond
  // step does not gain simulated time either.
  avr_cycle_count_t at = g.avr->cycle;
  if (g.opt.virtual_time) {
    const avr_cycle_count_t answer = g.react_end + avr_usec_to_cycles(g.avr, kHostAnswerUs);
    if (at < answer) at = answer;
  }
  const avr_cycle_count_t due =
      at + avr_usec_to_cycles(g.avr, static_cast<uint32_t>(1000.0 * g.opt.link_delay_ms));
  g.delayed.emplace_back(due, static_cast<uint8_t>(value));
  // The firmware's decoder will see exactly these bytes: this one sees the same frames.
  g.host_frames.push(static_cast<uint8_t>(value));
  valverl::proto::Frame f;
  while (g.host_frames.next(f)) {
    if (g.trace) std::fprintf(g.trace, "%.6f host %u\n", sim_time(g.avr), f.type * 1000u + f.seq);
    g.awaiting_host = false;
    // The host is synchronous: it waits for what its last frame asked for, the answer to a
    // request or the sample acknowledging a command. A later frame means it no longer waits
    // for the earlier one. It takes only the answer to its last request, which carries that
    // request's seq (a repeated ping has two answers on the way; the host waits for the
    // second).
    if (valverl::proto::expects_answer(f.type)) {
      g.answer_due = true;
      g.request_seq = f.seq;
      g.command_pending = false;
    } else if (acknowledged_by_samples(f.type)) {
      g.answer_due = false;
      g.command_seq = f.seq;
      g.command_pending = true;
    }
  }
}

// A board frame as the host's decoder gets it (host_view mirrors that decoder over the exact
// byte stream the pty carries: the firmware's bytes and any injected line noise). The host
// reacts to a sample or an answer, unless it is still waiting for the board: for an answer it
// asked for, or for the sample acknowledging its last command (this one was taken before the
// command arrived). Then simulated time stands still until the host speaks (lockstep_wait).
void host_got(const valverl::proto::Frame& f) {
  using namespace valverl::proto;
  const bool sample = f.type == kSample;
  if (!sample && !is_answer(f.type)) return;
  std::lock_guard<std::mutex> lock(g.delayed_mutex);
  if (sample && g.trace)
    std::fprintf(g.trace, "%.6f sample %u\n", sim_time(g.avr),
                 f.payload[0] | f.payload[1] << 8 | f.payload[2] << 16 |
                     static_cast<uint32_t>(f.payload[3]) << 24);
  if (!sample) {
    // An answer the host no longer waits for: it does not react to it.
    if (!g.answer_due || f.seq != g.request_seq) return;
    g.answer_due = false;
  }
  if (g.command_pending && sample && f.len >= 14 && f.payload[13] == g.command_seq)
    g.command_pending = false;  // payload[13]: ack_seq
  if (g.opt.lockstep_ms <= 0.0) return;
  if (!g.opt.virtual_time && !sample) return;  // paced mode: samples only
  if (g.opt.virtual_time && (g.answer_due || g.command_pending)) {
    if (g.trace) std::fprintf(g.trace, "%.6f skip %d\n", sim_time(g.avr), g.answer_due ? 1 : 3);
    return;
  }
  if (g.free_until_s >= 0.0) return;
  g.react_end = g.avr->cycle;
  g.awaiting_host = true;
  if (g.trace) std::fprintf(g.trace, "%.6f armed %u\n", sim_time(g.avr), f.type);
}

void to_host(uint8_t b) {
  g.host_view.push(b);
  valverl::proto::Frame f;
  while (g.host_view.next(f)) host_got(f);
}

// Every byte the firmware transmits, before uart_pty queues it for the host.
void on_board_byte(avr_irq_t*, uint32_t value, void*) {
  if (g.trace) std::fprintf(g.trace, "%.6f tx %u\n", sim_time(g.avr), value & 0xFF);
  to_host(static_cast<uint8_t>(value));
}

// GPIOR0 (data 0x3E) is 1 during each inference (firmware/avr/board.cpp): its cycles, exactly.
void on_gpior0(avr_t* avr, avr_io_addr_t addr, uint8_t v, void*) {
  avr->data[addr] = v;
  if (v == 1) {
    g.infer_start = avr->cycle;
    return;
  }
  if (v >= 2) {  // a layer starts (policy.h): its offset in the inference
    if (g.trace && g.infer_start)
      std::fprintf(g.trace, "%.6f layer%u %llu\n", sim_time(avr), v - 2,
                   static_cast<unsigned long long>(avr->cycle - g.infer_start));
    return;
  }
  if (g.infer_start == 0) return;
  const uint64_t c = avr->cycle - g.infer_start;
  g.infer_start = 0;
  g.infer_min = g.inferences == 0 ? c : std::min(g.infer_min, c);
  g.infer_max = std::max(g.infer_max, c);
  g.infer_sum += c;
  ++g.inferences;
  if (g.trace)
    std::fprintf(g.trace, "%.6f infer %llu\n", sim_time(avr), static_cast<unsigned long long>(c));
}

// Standard input: "run MS" lets MS of simulated time pass without lockstep waits.
void poll_control(double t) {
  static std::string line;
  pollfd p{0, POLLIN, 0};
  while (poll(&p, 1, 0) > 0 && (p.revents & POLLIN)) {
    char c;
    if (read(0, &c, 1) != 1) break;
    if (c != '\n') {
      line += c;
      continue;
    }
    double ms = 0.0;
    if (std::sscanf(line.c_str(), "run %lf", &ms) == 1 && ms >= 0.0) {
      g.free_until_s = t + ms / 1000.0;
      g.awaiting_host = false;
    }
    line.clear();
  }
}

// --lockstep-ms: simulated time stands still until the host answers the last sample (or the
// wait times out: a host that does not answer at all is not waited for again until the next
// sample). Simulated time then only sees the firmware's and the link's own delays.
bool host_has_unread();
bool link_backlog();

void lockstep_wait() {
  if (!g.awaiting_host) return;
  ++g.lockstep_waits;
  const auto start = Clock::now();
  const auto until = start + std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double, std::milli>(g.opt.lockstep_ms));
  // uart_pty hands the host's bytes over when the simulated UART raises XON, which it does
  // from this (now waiting) thread: raise it here so the bytes reach on_host_byte's decoder,
  // whose queue takes them all and feeds the UART at line rate later.
  // In virtual time a host that has not yet read what the board sent is slow, not silent (a
  // loaded machine): it is waited for as long as it takes (up to a minute, or the window if
  // longer); only a host that has had nothing to read for a whole window W and still says
  // nothing is given up. A "run MS" on standard input (a host silent on purpose) ends the
  // wait here, at the frame it last got. The window wants to be long (60 s by default):
  // under load, traced with host-side timestamps, a host read 12 of a sample's 29 bytes and
  // got the other 17 only 16 s later, while this emulator saw nothing unread (its FIFO
  // empty, nothing in the slave's read buffer); the hosts of two tests stalled at the same
  // moments and a real-time monitor saw no pause of the machine in later 2-7 s holds, so
  // the bytes were probably held in the kernel between the pty master and the slave's
  // buffer. Only time in which the emulator itself ran counts: each step of this loop adds
  // at most kStep.
  constexpr auto kStep = std::chrono::milliseconds(20);
  const auto window = until - start;
  Clock::duration idle{0}, ran{0};
  auto last = start;
  for (;;) {
    avr_raise_irq(g.uart_xon, 1);
    poll_control(sim_time(g.avr));
    if (!g.awaiting_host || g_stop) break;
    const auto now = Clock::now();
    const auto step = std::min<Clock::duration>(now - last, kStep);
    last = now;
    if (!g.opt.virtual_time) {
      if (now >= until) break;
    } else {
      // Bytes still on their way either way (the host has not read the frame, or uart_pty's
      // thread has not yet taken the host's answer from the pty) restart the window.
      idle = host_has_unread() || link_backlog() ? Clock::duration{0} : idle + step;
      ran += step;
      if (idle >= window || ran >= std::max<Clock::duration>(window, std::chrono::seconds(60)))
        break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
  if (g.awaiting_host && !g_stop) {
    ++g.lockstep_timeouts;
    if (g.trace)
      std::fprintf(g.trace, "%.6f lockstep_timeout %.0f\n", sim_time(g.avr),
                   std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  g.awaiting_host = false;
}
// One byte per byte time of the line (10 bits at 117647 baud): the UART's receive fifo is
// fed no faster than a real line could, so a burst cannot overflow it.
avr_cycle_count_t link_tick(avr_t* avr, avr_cycle_count_t when, void*) {
  bool have = false;
  uint8_t b = 0;
  {
    std::lock_guard<std::mutex> lock(g.delayed_mutex);
    if (!g.delayed.empty() && g.delayed.front().first <= avr->cycle) {
      b = g.delayed.front().second;
      g.delayed.pop_front();
      have = true;
    }
  }
  if (have) avr_raise_irq(g.uart_in, b);
  return when + avr_usec_to_cycles(avr, kByteUsec);
}

// OCR3C low byte written (avr-gcc writes the high byte first): the new duty is complete.
void on_ocr3c(avr_t* avr, avr_io_addr_t, uint8_t v, void*) {
  // A watchdog reset (avr_reset) clears simavr's cycle timers, the plant's included; the
  // firmware's first act after any reset is to write OCR3C, so the plant resumes here.
  ensure_timers(avr);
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

// Bytes the pty thread has not moved yet: written by the host but not read from the master,
// read but not queued for the AVR, or sent by the AVR but not written to the master.
// uart_pty's fifos are named from the pty's side: `in` holds what the AVR sent, `out` and
// `buffer` what the host sent. Its thread polls with a 500 us timeout.
bool link_backlog() {
  int unread = 0;
  if (ioctl(g.pty.pty.s, FIONREAD, &unread) == 0 && unread > 0) return true;  // host -> master
  if (g.pty.pty.buffer_done < g.pty.pty.buffer_len) return true;  // read, not yet queued
  return g.pty.pty.in.read != g.pty.pty.in.write;                 // AVR -> host, not yet written
}

// Bytes the board sent that the host has not read yet: in uart_pty's fifo, or in the pty (the
// emulator holds the slave open too: FIONREAD on it counts what the host's reads will get).
bool host_has_unread() {
  int unread = 0;
  if (g.slave_fd >= 0 && ioctl(g.slave_fd, FIONREAD, &unread) == 0 && unread > 0) return true;
  return g.pty.pty.in.read != g.pty.pty.in.write;
}

avr_cycle_count_t plant_tick(avr_t* avr, avr_cycle_count_t when, void*) {
  // The cable has no delay of its own: simulated time waits (a little) for uart_pty's thread,
  // so a descheduled emulator thread cannot make the firmware miss bytes the host sent in
  // time. What the host itself is late for stays late.
  const auto wait_until = Clock::now() + std::chrono::milliseconds(20);
  while (link_backlog() && Clock::now() < wait_until)
    std::this_thread::sleep_for(std::chrono::microseconds(50));
  if (g.opt.virtual_time) {  // and back-pressure: no output is lost to a slow reader
    const auto cap = Clock::now() + std::chrono::seconds(60);
    while (link_backlog() && Clock::now() < cap)
      std::this_thread::sleep_for(std::chrono::microseconds(50));
  }
  g.state = g.plant->step(g.state, g.duty, 1e-3, g.rng);
  feed_adc();
  const double t = sim_time(avr);
  while (g.next_garbage < g.opt.garbage.size() && g.opt.garbage[g.next_garbage].first <= t) {
    // Into the pty's AVR-to-host stream, as line noise on the board's TX would.
    for (int i = 0; i < g.opt.garbage[g.next_garbage].second; ++i) {
      const uint8_t b =
          (i % 7 == 0) ? valverl::proto::kStart : static_cast<uint8_t>(g.garbage_rng.below(256));
      to_host(b);
      avr_raise_irq(g.pty.irq + IRQ_UART_PTY_BYTE_IN, b);
      ++g.injected;
    }
    if (g.trace)
      std::fprintf(g.trace, "%.6f garbage %d\n", t, g.opt.garbage[g.next_garbage].second);
    ++g.next_garbage;
  }
  if (g.opt.hang_at_s >= 0.0 && !g.hung && t >= g.opt.hang_at_s) {
    // The tick interrupt is masked, as if the main loop were stuck: nothing resets the AVR
    // watchdog any more. simavr reads interrupt enables from the data space directly.
    g.hung = true;
    avr->data[kTimsk1] = 0;
    if (g.trace) std::fprintf(g.trace, "%.6f hang 1\n", t);
  }
  if (g.hung && (avr->data[kTimsk1] & 0x02)) {
    g.hung = false;  // the firmware re-initialised its timers: the watchdog reset it
    g.opt.hang_at_s = -1.0;
    if (g.trace) std::fprintf(g.trace, "%.6f reset 1\n", t);
    std::printf(
        "valve_fil: firmware restarted at %.3f s (hung at its tick from the --hang-at time)\n", t);
    std::fflush(stdout);
  }
  poll_control(t);
  if (g.free_until_s >= 0.0 && t >= g.free_until_s) {
    g.free_until_s = -1.0;
    std::printf("valve_fil: ran to %.3f s\n", t);
    std::fflush(stdout);
  }
  lockstep_wait();
  if (g.opt.speed > 0.0 && !g.opt.virtual_time) {
    const auto target = g.wall_start + std::chrono::duration_cast<Clock::duration>(
                                           std::chrono::duration<double>(t / g.opt.speed));
    const auto now = Clock::now();
    if (target - now > std::chrono::microseconds(200)) {
      std::this_thread::sleep_until(target);
    } else if (now - target > std::chrono::milliseconds(5)) {
      // Descheduled (a loaded machine): do not catch up. A burst at full speed would shrink
      // the host's reply time in simulated time and trip the firmware's link watchdog.
      g.wall_start += now - target;
      ++g.pacing_slips;
    }
  }
  if (g.opt.duration_s > 0.0 && t >= g.opt.duration_s) g_stop = true;
  return when + avr_usec_to_cycles(avr, 1000);
}

// The firmware sleeps between interrupts; simavr would usleep for the slept time. We pace
// in plant_tick instead, so sleeping costs nothing here.
void no_sleep(avr_t*, avr_cycle_count_t) {}

void on_signal(int) { g_stop = true; }

[[noreturn]] void usage(const std::string& why, const std::string& help) {
  std::fprintf(stderr, "valve_fil: %s\n%s", why.c_str(), help.c_str());
  std::exit(2);
}

// The options through cxxopts, as the valverl CLI parses its own: a malformed number is a
// clear error and exit 2, not an uncaught std::stod exception.
Options parse(int argc, char** argv) {
  Options o;
  cxxopts::Options cli("valve_fil", "The bench without a bench: the firmware in simavr");
  cli.add_options()("elf", "the firmware ELF (required)", cxxopts::value(o.elf))(
      "valve", "the simulated valve", cxxopts::value(o.valve))(
      "speed", "simulated seconds per wall second; 0: as fast as possible",
      cxxopts::value(o.speed))(
      "duration", "stop after this much simulated time [s]; 0: until killed",
      cxxopts::value(o.duration_s))("seed", "the plant's random seed", cxxopts::value(o.seed))(
      "blank-eeprom", "a freshly flashed board: no range, no calibration",
      cxxopts::value(o.blank_eeprom))("rest-mv", "sensor output at rest [mV]",
                                      cxxopts::value(o.rest_mv))(
      "stop-mv", "sensor output at the driven stop [mV]", cxxopts::value(o.stop_mv))(
      "trace", "file of \"t_s event value\" lines", cxxopts::value(o.trace))(
      "garbage", "T:N: N bytes of line noise towards the host at simulated time T (repeatable)",
      cxxopts::value<std::vector<std::string>>())(
      "hang-at", "the firmware's tick stops at this simulated time [s]",
      cxxopts::value(o.hang_at_s))("link-delay-ms", "extra delay of host-to-board bytes [ms]",
                                   cxxopts::value(o.link_delay_ms))(
      "lockstep-ms", "hold simulated time for the host up to this long [ms] (see lockstep_wait)",
      cxxopts::value(o.lockstep_ms))("virtual", "virtual time throughout",
                                     cxxopts::value(o.virtual_time))(
      "boot", "the bootloader's SPM service ELF", cxxopts::value(o.boot))(
      "model", "a model file for the model region", cxxopts::value(o.model))(
      "no-pi", "the EEPROM holds no fallback PI", cxxopts::value(o.no_pi));
  try {
    const auto r = cli.parse(argc, argv);
    if (!r.unmatched().empty()) usage("unexpected argument " + r.unmatched()[0], cli.help());
    if (r.count("garbage"))
      for (const std::string& v : r["garbage"].as<std::vector<std::string>>()) {
        const auto colon = v.find(':');
        if (colon == std::string::npos)
          usage("--garbage takes T:N (simulated seconds : bytes), not " + v, cli.help());
        o.garbage.emplace_back(std::stod(v.substr(0, colon)), std::stoi(v.substr(colon + 1)));
      }
  } catch (const std::exception& e) {  // cxxopts' parse errors and a malformed --garbage T:N
    usage(e.what(), cli.help());
  }
  if (o.elf.empty()) usage("--elf is required", cli.help());
  if (o.speed < 0.0) usage("--speed must be >= 0", cli.help());
  if (o.virtual_time && o.lockstep_ms <= 0.0) o.lockstep_ms = 60000.0;  // see lockstep_wait
  return o;
}

// The settings block a configured board holds: the valve's control range and the sensor
// calibration matching --rest-mv/--stop-mv (what `valverl bench calibrate` would measure).
std::vector<uint8_t> configured_eeprom(const valverl::ValveParams& valve, const Options& o) {
  using namespace valverl;
  fw::Settings s;
  s.range.pwm_min = proto::pwm_units(valve.control_min);
  s.range.pwm_max = proto::pwm_units(valve.control_max);
  auto raw = [](double mv) {
    return static_cast<uint16_t>(proto::kOversample * std::floor(mv * 1023.0 / kMillivolts));
  };
  s.calibration.raw_rest = raw(o.rest_mv);
  s.calibration.raw_stop = raw(o.stop_mv);
  if (!o.no_pi) {  // the paper's PI as the fallback of on-board mode (what setup stores)
    const policy::PiGains pi = policy::quantise_pi(valve.paper.r0, valve.paper.r1);
    s.pi = {pi.r0q, pi.r1q, pi.shift};
  }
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

  if (!g.opt.boot.empty()) {  // the bootloader's SPM service, where Optiboot would be
    elf_firmware_t boot;
    std::memset(&boot, 0, sizeof(boot));
    if (elf_read_firmware(g.opt.boot.c_str(), &boot) != 0 || boot.flashsize == 0) {
      std::fprintf(stderr, "valve_fil: cannot read the bootloader %s\n", g.opt.boot.c_str());
      return 2;
    }
    // simavr's ELF reader reports the section at 0: it goes where Optiboot lives, 0x3FC00.
    if (boot.flashsize > 1024) {
      std::fprintf(stderr, "valve_fil: %s is larger than the 1 kB boot section\n",
                   g.opt.boot.c_str());
      return 2;
    }
    avr_loadcode(g.avr, boot.flash, boot.flashsize, 0x3FC00);
  }
  if (!g.opt.model.empty()) {  // a model in the model region, as avrdude writes it
    std::FILE* f = std::fopen(g.opt.model.c_str(), "rb");
    if (!f) {
      std::fprintf(stderr, "valve_fil: cannot read %s\n", g.opt.model.c_str());
      return 2;
    }
    const size_t n = std::fread(g.avr->flash + 0x8000, 1, valverl::fw::kModelCapacity, f);
    std::fclose(f);
    std::printf("valve_fil: model %s (%zu bytes) at flash 0x8000\n", g.opt.model.c_str(), n);
  }
  avr_register_io_write(g.avr, kOcr3cl, on_ocr3c, nullptr);
  avr_register_io_write(g.avr, kGpior0, on_gpior0, nullptr);
  // Paint the SRAM: at exit, the lowest byte the stack changed is its high-water mark.
  for (uint32_t a = kRamStart; a <= kRamEnd; ++a) g.avr->data[a] = kPaint;
  g.adc_angle = avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC2);
  g.adc_current = avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
  avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                          on_adc_trigger, nullptr);
  avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                          on_uart_input, nullptr);
  feed_adc();

  if (g.opt.trace.empty() && std::getenv("VALVERL_FIL_TRACE_DIR"))
    g.opt.trace = std::string(std::getenv("VALVERL_FIL_TRACE_DIR")) + "/" +
                  std::to_string(getpid()) + ".trace";
  if (!g.opt.trace.empty()) {
    g.trace = std::fopen(g.opt.trace.c_str(), "w");
    if (!g.trace) {
      std::fprintf(stderr, "valve_fil: cannot write %s\n", g.opt.trace.c_str());
      return 2;
    }
  }

  // The board's bytes reach on_board_byte before uart_pty (hooks run in registration order):
  // a sample is known complete, and its lockstep wait armed, before the host can see it.
  avr_irq_register_notify(avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          on_board_byte, nullptr);
  uart_pty_init(g.avr, &g.pty);
  uart_pty_connect(&g.pty, '0');
  // Hold the slave open ourselves (never read). With no slave open the pty thread's read of
  // the master fails with EIO, and uart_pty's source stores that -1 in a size_t buffer
  // length; with a slave open, output simply waits in the pty until the host connects.
  const int keep_slave_open = open(g.pty.pty.slavename, O_RDWR | O_NOCTTY);
  g.slave_fd = keep_slave_open;
  if (keep_slave_open < 0) {
    std::fprintf(stderr, "valve_fil: cannot open %s: %s\n", g.pty.pty.slavename,
                 std::strerror(errno));
    return 2;
  }
  g.uart_in = avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  g.uart_xon = avr_io_getirq(g.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON);
  avr_unconnect_irq(g.pty.irq + IRQ_UART_PTY_BYTE_OUT, g.uart_in);
  avr_irq_register_notify(g.pty.irq + IRQ_UART_PTY_BYTE_OUT, on_host_byte, nullptr);
  std::printf("valve_fil: pty %s\n", g.pty.pty.slavename);
  std::printf(
      "valve_fil: firmware %s, valve %s, %s%s\n", g.opt.elf.c_str(), valve.name.c_str(),
      g.opt.virtual_time ? "virtual time" : ("speed " + std::to_string(g.opt.speed) + "x").c_str(),
      g.opt.blank_eeprom ? ", blank EEPROM" : "");
  std::fflush(stdout);

  ensure_timers(g.avr);
  g.wall_start = Clock::now();
  int state = cpu_Running;
  while (!g_stop) {
    state = avr_run(g.avr);
    if (state == cpu_Done || state == cpu_Crashed) break;
  }
  const double wall = std::chrono::duration<double>(Clock::now() - g.wall_start).count();
  const double t = sim_time(g.avr);
  std::printf(
      "valve_fil: stopped (%s) after %.3f s simulated in %.3f s: %.2fx real time; "
      "%llu PWM writes, %llu bytes received, %llu garbage bytes injected, %llu pacing slips, "
      "%llu lockstep waits (%llu timed out)\n",
      state == cpu_Crashed ? "firmware crashed"
      : state == cpu_Done  ? "firmware done"
                           : "signal",
      t, wall, wall > 0 ? t / wall : 0.0, static_cast<unsigned long long>(g.pwm_writes),
      static_cast<unsigned long long>(g.rx_bytes), static_cast<unsigned long long>(g.injected),
      static_cast<unsigned long long>(g.pacing_slips),
      static_cast<unsigned long long>(g.lockstep_waits),
      static_cast<unsigned long long>(g.lockstep_timeouts));
  {
    // The stack grows down from RAMEND; .data/.bss start at 0x200 (avr-size gives their end).
    uint32_t low = kRamEnd + 1;
    for (uint32_t a = kRamEnd; a >= kRamStart; --a)
      if (g.avr->data[a] != kPaint)
        low = a;
      else if (kRamEnd - a > 64 && g.avr->data[a - 1] == kPaint && g.avr->data[a - 2] == kPaint &&
               g.avr->data[a - 3] == kPaint)
        break;
    std::printf("valve_fil: stack high-water mark %u bytes below RAMEND\n", kRamEnd + 1 - low);
  }
  if (g.inferences)
    std::printf("valve_fil: %llu inferences, cycles min %llu mean %.0f max %llu\n",
                static_cast<unsigned long long>(g.inferences),
                static_cast<unsigned long long>(g.infer_min), double(g.infer_sum) / g.inferences,
                static_cast<unsigned long long>(g.infer_max));
  std::fflush(stdout);
  if (g.trace) std::fclose(g.trace);
  // No uart_pty_stop: it signals its thread with SIGINT; exiting closes the pty master and
  // the client sees EIO, as when a board is unplugged.
  std::_Exit(state == cpu_Crashed ? 3 : 0);
}
