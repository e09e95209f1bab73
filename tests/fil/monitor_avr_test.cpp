// The runtime-assurance decision module (firmware/logic/safety_monitor.h) compiled for the
// ATmega2560 by avr-g++, run in simavr on a trace recorded on the host (the valve simulator, a
// bad learner, the module's parameters as a run identifies and calibrates them): it takes the
// host's decision at every tick; its cycles per tick, counted by the chip's Timer1, are
// reported against the 50 ms tick (800,000 cycles at 16 MHz).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "agents/assurance.h"
#include "agents/guides/pi_guide.h"
#include "core/random.h"
#include "envs/valve_env.h"
#include "envs/valve_params.h"
#include "export/policy_export.h"
#include "firmware/logic/board_monitor.h"
#include "firmware/logic/safety_monitor.h"

namespace valverl {
namespace {

namespace fs = std::filesystem;

// The tools: avr-g++ and simavr (setup.sh installs both); missing, the test skips, and fails
// under VALVERL_REQUIRE_FIL=1 (CI).
bool have(const char* tool) {
  return std::system((std::string("command -v ") + tool + " > /dev/null 2>&1").c_str()) == 0;
}
#define REQUIRE_AVR_TOOLS()                                                    \
  do {                                                                         \
    if (!have("avr-g++") || !have("simavr")) {                                 \
      const char* ci = std::getenv("VALVERL_REQUIRE_FIL");                     \
      if (ci && std::string(ci) == "1") FAIL() << "avr-g++ or simavr missing"; \
      GTEST_SKIP() << "avr-g++ or simavr missing (gcc-avr, avr-libc, simavr)"; \
    }                                                                          \
  } while (0)

struct Tick {
  float ref, prev_angle, angle, prev_control, proposed, applied;
  bool accepted;
};

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

std::string f(float v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9ef", static_cast<double>(v));
  return b;
}

// The AVR program: the parameters and the trace in flash, the module at every tick, its
// decisions and cycles on UART0 (simavr prints them).
std::string avr_program(const fw::MonitorParams& p, const std::vector<Tick>& trace) {
  std::ostringstream s;
  s << "#include <avr/interrupt.h>\n#include <avr/io.h>\n#include <avr/pgmspace.h>\n"
       "#include <avr/sleep.h>\n#include \"firmware/logic/safety_monitor.h\"\n"
       "static void put(char c) { while (!(UCSR0A & (1 << UDRE0))) {} UDR0 = c; }\n"
       "static void put_u32(uint32_t v) { char b[11]; int n = 0; do { b[n++] = '0' + v % 10; "
       "v /= 10; } while (v); while (n) put(b[--n]); }\n";
  s << "static const float kTrace[][6] PROGMEM = {\n";
  for (const Tick& t : trace)
    s << "{" << f(t.ref) << "," << f(t.prev_angle) << "," << f(t.angle) << "," << f(t.prev_control)
      << "," << f(t.proposed) << "," << f(t.applied) << "},\n";
  s << "};\nint main() {\n  UCSR0B = (1 << TXEN0);\n  valverl::fw::MonitorParams p;\n";
  fw::MonitorParams::visit(p, [&](const char* key, const auto& v) {
    using Field = std::decay_t<decltype(v)>;
    if constexpr (std::is_integral_v<Field>)
      s << "  p." << key << " = " << int(v) << ";\n";
    else
      s << "  p." << key << " = " << f(v) << ";\n";
  });
  if (p.regions()) {  // kappa per operating region: its own fields
    s << "  p.region_step = " << f(p.region_step)
      << "; p.region_reference = " << f(p.region_reference) << ";\n";
    for (int r = 0; r < fw::kMonitorRegions; ++r)
      s << "  p.kappa_abs_region[" << r << "] = " << f(p.kappa_abs_region[r])
        << "; p.kappa_sq_region[" << r << "] = " << f(p.kappa_sq_region[r]) << ";\n";
  }
  s << "  static valverl::fw::SafetyMonitor m;\n  m.configure(p);\n"
       "  TCCR1A = 0; TCCR1B = (1 << CS11);  // clk / 8\n"
       "  uint32_t max_cycles = 0, sum_cycles = 0;\n  put('D');\n"
       "  for (uint16_t k = 0; k < sizeof kTrace / sizeof kTrace[0]; ++k) {\n"
       "    float x[6];\n    for (uint8_t j = 0; j < 6; ++j) x[j] = "
       "pgm_read_float(&kTrace[k][j]);\n"
       "    TCNT1 = 0; TIFR1 = (1 << TOV1);\n"
       "    m.observe(x[0], x[1], x[2], x[3]);\n"
       "    const bool ok = !m.switched() && m.accept(x[4]);\n"
       "    m.applied(x[5]);\n"
       "    const uint16_t t = TCNT1;\n"
       "    if (TIFR1 & (1 << TOV1)) { put('O'); break; }\n"
       "    const uint32_t cycles = 8ul * t;\n"
       "    if (cycles > max_cycles) max_cycles = cycles;\n    sum_cycles += cycles;\n"
       "    put(ok ? '1' : '0');\n  }\n"
       "  put(';'); put('M'); put_u32(max_cycles); put(';'); put('S'); put_u32(sum_cycles);\n"
       "  put(';'); put('\\n');\n  cli();\n  sleep_cpu();\n}\n";
  return s.str();
}

// The board's integer module (board_monitor.h) on the same trace in the board's units: its
// decisions and cycles on UART0.
struct BoardTick {
  uint16_t ref, prev_angle, angle, prev_control, proposed, applied;
};
std::string board_program(const fw::BoardMonitorParams& p, const std::vector<BoardTick>& trace) {
  std::ostringstream s;
  s << "#include <avr/interrupt.h>\n#include <avr/io.h>\n#include <avr/pgmspace.h>\n"
       "#include <avr/sleep.h>\n#include \"firmware/logic/board_monitor.h\"\n"
       "static void put(char c) { while (!(UCSR0A & (1 << UDRE0))) {} UDR0 = c; }\n"
       "static void put_u32(uint32_t v) { char b[11]; int n = 0; do { b[n++] = '0' + v % 10; "
       "v /= 10; } while (v); while (n) put(b[--n]); }\n";
  s << "static const uint16_t kTrace[][6] PROGMEM = {\n";
  for (const BoardTick& t : trace)
    s << "{" << t.ref << "," << t.prev_angle << "," << t.angle << "," << t.prev_control << ","
      << t.proposed << "," << t.applied << "},\n";
  s << "};\nint main() {\n  UCSR0B = (1 << TXEN0);\n  valverl::fw::BoardMonitorParams p;\n";
  s << "  p.a = " << p.a << "; p.b1 = " << p.b1 << "; p.b2 = " << p.b2 << "; p.c = " << p.c
    << "l; p.g0 = " << p.g0 << "; p.g1 = " << p.g1 << "; p.u_min = " << p.u_min
    << "; p.u_max = " << p.u_max << "; p.k_abs = " << p.k_abs << "u; p.k_sq = " << p.k_sq
    << "u; p.s_abs = " << p.s_abs << "l; p.s_sq = " << p.s_sq << "l; p.excess = " << p.excess
    << "u; p.horizon = " << int(p.horizon) << "; p.latch = " << int(p.latch) << ";\n";
  if (p.regions) {
    s << "  p.regions = 1; p.region_step = " << p.region_step
      << "; p.region_reference = " << p.region_reference << ";\n";
    for (int r = 0; r < 4; ++r)
      s << "  p.k_abs_r[" << r << "] = " << p.k_abs_r[r] << "u; p.k_sq_r[" << r
        << "] = " << p.k_sq_r[r] << "u;\n";
  }
  s << "  static valverl::fw::BoardMonitor m;\n  m.configure(p);\n"
       "  TCCR1A = 0; TCCR1B = (1 << CS11);  // clk / 8\n"
       "  uint32_t max_cycles = 0, sum_cycles = 0;\n  put('D');\n"
       "  for (uint16_t k = 0; k < sizeof kTrace / sizeof kTrace[0]; ++k) {\n"
       "    uint16_t x[6];\n    for (uint8_t j = 0; j < 6; ++j) x[j] = "
       "pgm_read_word(&kTrace[k][j]);\n"
       "    TCNT1 = 0; TIFR1 = (1 << TOV1);\n"
       "    m.observe(x[0], x[1], x[2], x[3]);\n"
       "    const bool ok = !m.switched() && m.accept(x[4]);\n"
       "    m.applied(x[5]);\n"
       "    const uint16_t t = TCNT1;\n"
       "    if (TIFR1 & (1 << TOV1)) { put('O'); break; }\n"
       "    const uint32_t cycles = 8ul * t;\n"
       "    if (cycles > max_cycles) max_cycles = cycles;\n    sum_cycles += cycles;\n"
       "    put(ok ? '1' : '0');\n  }\n"
       "  put(';'); put('M'); put_u32(max_cycles); put(';'); put('S'); put_u32(sum_cycles);\n"
       "  put(';'); put('G'); put_u32(m.guide_abs()); put(';'); put('Q'); put_u32(m.guide_sq());\n"
       "  put(';'); put('C'); put_u32(m.cost_sq()); put(';'); put('\\n');\n  cli();\n"
       "  sleep_cpu();\n}\n";
  return s.str();
}

struct ChipResult {
  std::string decisions, text;
  double max_cycles = 0, mean_cycles = 0;
};
// Builds `program` with avr-g++ as the firmware is built and runs it in simavr.
ChipResult run_on_chip(const std::string& name, const std::string& program, size_t ticks) {
  const fs::path dir =
      fs::temp_directory_path() / ("valverl_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "main.cpp") << program;
  const std::string elf = (dir / "monitor.elf").string();
  const std::string build =
      run("avr-g++ -mmcu=atmega2560 -DF_CPU=16000000UL -O2 -std=gnu++14 "
          "-fno-exceptions -fno-rtti -Wall -Wextra -Werror -I" +
          std::string(VALVERL_SOURCE_DIR) + " " + (dir / "main.cpp").string() + " -o " + elf);
  ChipResult r;
  EXPECT_TRUE(fs::exists(elf)) << build;
  if (!fs::exists(elf)) return r;
  const std::string out = run("timeout 120 simavr -m atmega2560 -f 16000000 " + elf);
  std::string text;  // simavr prints the UART's bytes with colour codes around them
  for (size_t i = 0; i < out.size(); ++i) {
    const char ch = out[i];
    if (ch == '\x1b') {  // ESC [ ... m
      while (i < out.size() && out[i] != 'm') ++i;
      continue;
    }
    if ((ch >= '0' && ch <= '9') || std::string("DMSGQCO;").find(ch) != std::string::npos)
      text += ch;
  }
  const size_t d = text.find('D'), m = text.find(";M"), sm = text.find(";S");
  r.text = text;
  EXPECT_TRUE(d != std::string::npos && m != std::string::npos && sm != std::string::npos) << out;
  if (d == std::string::npos || m == std::string::npos || sm == std::string::npos) return r;
  r.decisions = text.substr(d + 1, m - d - 1);
  r.max_cycles = std::stod(text.substr(m + 2, sm - m - 2));
  r.mean_cycles = std::stod(text.substr(sm + 2, text.find(';', sm + 2) - sm - 2)) / ticks;
  fs::remove_all(dir);
  return r;
}

// The float module on the chip against the host's, then the board's integer module against
// both, on `valve` with `cfg`'s module, the trace's episodes on `schedule`; with `horizons`,
// what shorter horizons would cost.
void chip_takes_the_hosts_decisions(const std::string& valve_name, AssuranceConfig cfg,
                                    const std::string& schedule, bool horizons);

TEST(FilSafetyMonitor, TheChipTakesTheHostsDecisionsWithinTheTick) {
  REQUIRE_AVR_TOOLS();
  AssuranceConfig cfg;
  cfg.enabled = true;
  chip_takes_the_hosts_decisions("valve1", cfg, "random", true);
}

// Kappa per operating region on the chip, the trace's episodes with a reference change every
// 2.5 s so that a step starts inside an episode: the same decisions as the host's, within the
// tick. (Valve 3's identified ARX leaves the board's state range: its runs do not export.)
TEST(FilSafetyMonitor, TheChipTakesTheHostsDecisionsWithKappaPerRegion) {
  REQUIRE_AVR_TOOLS();
  AssuranceConfig cfg;
  cfg.enabled = true;
  cfg.region_step = 0.1;
  cfg.region_reference = 0.7;
  chip_takes_the_hosts_decisions("valve1", cfg, "2.5s", false);
}

void chip_takes_the_hosts_decisions(const std::string& valve_name, AssuranceConfig cfg,
                                    const std::string& schedule, bool horizons) {
  // The module's parameters as a run gets them: 10 episodes to identify, 20 to calibrate.
  const ValveParams valve = load_valve(valve_name);
  const PiGuide guide(PiGains{valve.preset_r0(), valve.preset_r1()}, valve.control_range());
  const double h = 0.5 * 0.5 * valve.control_range().width();
  RuntimeAssurance ra(cfg, AssuredGuide{guide.gains(), valve.control_range(), {}}, h, 7);
  EnvConfig env_cfg;
  env_cfg.valve = valve_name;
  Rng rng(5);
  auto episode = [&](uint64_t seed, const std::function<double(const Observation&)>& control,
                     bool observe) {
    auto env = make_env(env_cfg, "test");
    Observation x = env->reset(seed);
    for (;;) {
      const StepResult r = env->step(control(x));
      if (observe) ra.observe({x, r.info.control, r.cost, r.observation, false, r.truncated});
      if (r.truncated) break;
      x = r.observation;
    }
  };
  const auto bad = [&](const Observation& x) {
    return valve.control_range().clamp(guide.control(x) + (rng.uniform() < 0.5 ? -h : h));
  };
  for (int k = 0; k < 30; ++k)
    episode(
        100 + k,
        [&](const Observation& x) {
          return ra.act_training(
              x, [&] { return bad(x); }, [&] { return guide.control(x); });
        },
        true);
  ASSERT_TRUE(ra.assured());
  ASSERT_EQ(ra.params().regions(), cfg.regions());
  if (cfg.regions()) {  // the regions' kappas are not all the one kappa: they take part
    const fw::MonitorParams& p = ra.params();
    bool own = false;
    for (int r = 0; r < fw::kMonitorRegions; ++r)
      own = own || p.kappa_abs_region[r] != p.kappa_abs || p.kappa_sq_region[r] != p.kappa_sq;
    EXPECT_TRUE(own);
  }
  env_cfg.schedule = schedule;
  // The trace: three episodes of the bad learner under the host's module.
  fw::SafetyMonitor host;
  host.configure(ra.params());
  std::vector<Tick> trace;
  for (int k = 0; k < 3; ++k)
    episode(
        900 + k,
        [&](const Observation& x) {
          Tick t{static_cast<float>(x[0]),
                 static_cast<float>(x[1]),
                 static_cast<float>(x[2]),
                 static_cast<float>(x[3]),
                 static_cast<float>(bad(x)),
                 0.0f,
                 false};
          host.observe(t.ref, t.prev_angle, t.angle, t.prev_control);
          t.accepted = !host.switched() && host.accept(t.proposed);
          const double u = t.accepted ? t.proposed : guide.control(x);
          t.applied = static_cast<float>(u);
          host.applied(t.applied);
          trace.push_back(t);
          return u;
        },
        false);
  const int accepted = static_cast<int>(
      std::count_if(trace.begin(), trace.end(), [](const Tick& t) { return t.accepted; }));
  ASSERT_GT(accepted, 0);
  ASSERT_LT(accepted, static_cast<int>(trace.size()));  // both decisions occur

  const fs::path dir = fs::temp_directory_path() / "valverl_monitor_avr";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "main.cpp") << avr_program(ra.params(), trace);
  const std::string elf = (dir / "monitor.elf").string();
  const std::string build =
      run("avr-g++ -mmcu=atmega2560 -DF_CPU=16000000UL -O2 -std=gnu++14 "
          "-fno-exceptions -fno-rtti -Wall -Wextra -Werror -I" +
          std::string(VALVERL_SOURCE_DIR) + " " + (dir / "main.cpp").string() + " -o " + elf);
  ASSERT_TRUE(fs::exists(elf)) << build;
  std::string out = run("timeout 120 simavr -m atmega2560 -f 16000000 " + elf);
  // simavr prints the UART's bytes with colour codes around them: keep the record's bytes.
  std::string text;
  for (size_t i = 0; i < out.size(); ++i) {
    const char ch = out[i];
    if (ch == '\x1b') {  // ESC [ ... m
      while (i < out.size() && out[i] != 'm') ++i;
      continue;
    }
    if ((ch >= '0' && ch <= '9') || ch == 'D' || ch == 'M' || ch == 'S' || ch == ';' || ch == 'O')
      text += ch;
  }
  const size_t d = text.find('D'), m = text.find(";M"), sm = text.find(";S");
  ASSERT_TRUE(d != std::string::npos && m != std::string::npos && sm != std::string::npos) << out;
  const std::string decisions = text.substr(d + 1, m - d - 1);
  ASSERT_EQ(decisions.size(), trace.size()) << out;
  int differ = 0;
  for (size_t k = 0; k < trace.size(); ++k) differ += (decisions[k] == '1') != trace[k].accepted;
  EXPECT_EQ(differ, 0);
  const double max_cycles = std::stod(text.substr(m + 2, sm - m - 2));
  const double mean_cycles =
      std::stod(text.substr(sm + 2, text.find(';', sm + 2) - sm - 2)) / trace.size();
  std::printf(
      "the module on the ATmega2560: %zu ticks, %d accepted, decisions as the host's: %zu of "
      "%zu; cycles per tick max %.0f, mean %.0f (%.1f %% and %.1f %% of the 50 ms tick)\n",
      trace.size(), accepted, trace.size() - differ, trace.size(), max_cycles, mean_cycles,
      100 * max_cycles / 800000, 100 * mean_cycles / 800000);
  // Float arithmetic on the AVR: the two 21-tick rollouts of every tick cost more than the
  // policy's fixed-point inference (docs/bench.md: 77,006 cycles, 9.6 %), so module and policy
  // together exceed the 10 % the on-board budget allows (docs/safety.md, "On the board"); what
  // this asserts is that the module alone stays within a fifth of the tick.
  EXPECT_LT(max_cycles, 0.2 * 800000);
  fs::remove_all(dir);

  // The board's integer module on the same trace, in the board's units: its decisions against
  // the host's float module's, and its cycles.
  const fw::BoardMonitorParams bp = quantise_monitor(ra.params(), "the test's parameters");
  std::vector<BoardTick> btrace;
  for (const Tick& t : trace)
    btrace.push_back({proto::angle_units(t.ref), proto::angle_units(t.prev_angle),
                      proto::angle_units(t.angle), proto::pwm_units(t.prev_control),
                      proto::pwm_units(t.proposed), proto::pwm_units(t.applied)});
  fw::BoardMonitor host_int;  // the host's copy of the board's integers
  host_int.configure(bp);
  std::string host_int_decisions;
  int board_differ = 0;
  for (size_t k = 0; k < btrace.size(); ++k) {
    const BoardTick& t = btrace[k];
    host_int.observe(t.ref, t.prev_angle, t.angle, t.prev_control);
    const bool ok = !host_int.switched() && host_int.accept(t.proposed);
    host_int.applied(t.applied);
    host_int_decisions += ok ? '1' : '0';
    board_differ += ok != trace[k].accepted;
  }
  const ChipResult chip = run_on_chip("board_monitor", board_program(bp, btrace), btrace.size());
  EXPECT_EQ(chip.decisions, host_int_decisions);  // the chip computes the host's integers
  const std::string sums = ";G" + std::to_string(host_int.guide_abs()) + ";Q" +
                           std::to_string(host_int.guide_sq()) + ";C" +
                           std::to_string(host_int.cost_sq()) + ";";
  EXPECT_NE(chip.text.find(sums), std::string::npos) << chip.text << " vs " << sums;
  std::printf(
      "the board's integer module on the ATmega2560: %zu ticks, decisions as the host's float "
      "module's: %zu of %zu; cycles per tick max %.0f, mean %.0f (%.2f %% and %.2f %% of the "
      "50 ms tick)\n",
      btrace.size(), btrace.size() - board_differ, btrace.size(), chip.max_cycles, chip.mean_cycles,
      100 * chip.max_cycles / 800000, 100 * chip.mean_cycles / 800000);
  EXPECT_LE(board_differ, static_cast<int>(btrace.size()) / 100);  // at most 1 % of the ticks

  EXPECT_LT(chip.max_cycles, 0.1 * 800000);
  if (!horizons) return;
  // What a shorter horizon would cost on the chip (the shipped runs use 20: another horizon
  // takes other decisions, which would need their own selection): the module alone, same trace.
  double last_max = chip.max_cycles;
  for (uint8_t horizon : {uint8_t{12}, uint8_t{8}, uint8_t{4}}) {
    fw::BoardMonitorParams hp = bp;
    hp.horizon = horizon;
    const ChipResult c = run_on_chip("board_monitor_h", board_program(hp, btrace), btrace.size());
    std::printf("the board's module with a %d-tick horizon: cycles per tick max %.0f, mean %.0f\n",
                int(horizon), c.max_cycles, c.mean_cycles);
    EXPECT_LT(c.max_cycles, last_max);
    last_max = c.max_cycles;
  }
}

}  // namespace
}  // namespace valverl
