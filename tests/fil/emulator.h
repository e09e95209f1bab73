// Test helper: runs build/tools/fil/valve_fil (the real firmware ELF in simavr) as a child
// process and gives its pseudo-terminal, as a bench would give /dev/ttyACM0. By default in
// virtual time (valve_fil --virtual): the host's speed and the machine's load cost no
// simulated time (the host reacts to each frame 1 ms after it, in simulated time); run_for()
// lets simulated time pass while the host is silent on purpose.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "hardware/bench_build.h"

namespace valverl {
namespace testing_bench {

inline bool emulator_built() { return std::string(VALVERL_FIL_EXE).size() > 0; }
// VALVERL_REQUIRE_FIL=1 (CI): a missing emulator is a failure, not a skip.
inline bool emulator_required() {
  const char* v = std::getenv("VALVERL_REQUIRE_FIL");
  return v && std::string(v) == "1";
}

// At the top of every test that runs the emulator: skips loudly without it, fails under
// VALVERL_REQUIRE_FIL=1 (set by .ci/run), so CI cannot pass without running them.
#define REQUIRE_EMULATOR()                                                                       \
  do {                                                                                           \
    if (!::valverl::testing_bench::emulator_built()) {                                           \
      if (::valverl::testing_bench::emulator_required())                                         \
        FAIL() << "VALVERL_REQUIRE_FIL=1 but valve_fil is not built (install libsimavr-dev, "    \
                  "libelf-dev, gcc-avr, avr-libc)";                                              \
      GTEST_SKIP() << "valve_fil not built (VALVERL_BUILD_SIMAVR off or libsimavr-dev missing)"; \
    }                                                                                            \
  } while (0)

struct TraceEvent {
  double t = 0.0;
  std::string kind;  // pwm, rx, garbage
  double value = 0.0;
};

class Emulator {
 public:
  struct Options {
    std::string valve;
    double speed;  // simulated seconds per wall second (paced mode)
    bool blank_eeprom;
    std::string trace;  // file for the emulator's event trace
    std::vector<std::string> extra;
    // Hold simulated time until the host answers each sample (--lockstep-ms 500, less than
    // the tests' 2000 ms sample timeout: a sample lost on the line costs one wait, not the
    // link): the tests then do not depend on how fast a loaded CI machine schedules the host.
    // (Speed-paced mode only: in virtual time the emulator always waits for the host.)
    bool lockstep;
    bool virtual_time;  // --virtual: the default; false: paced to `speed`
    std::string model;  // a model file in the flash's model region (as avrdude writes)
    bool boot;          // the bootloader's SPM service (uploads work)
    bool no_pi;         // the EEPROM holds no fallback PI
    std::string elf;    // another firmware ELF (the Arduino sketch's); empty: the CMake one

    // The fields in order, the later ones optional: a constructor rather than aggregate
    // initialisation, so that leaving the tail out is not a missing-initialiser warning.
    Options(std::string valve_ = "valve1", double speed_ = 10.0, bool blank_eeprom_ = false,
            std::string trace_ = "", std::vector<std::string> extra_ = {}, bool lockstep_ = true,
            bool virtual_time_ = true, std::string model_ = "", bool boot_ = true,
            bool no_pi_ = false, std::string elf_ = "")
        : valve(std::move(valve_)),
          speed(speed_),
          blank_eeprom(blank_eeprom_),
          trace(std::move(trace_)),
          extra(std::move(extra_)),
          lockstep(lockstep_),
          virtual_time(virtual_time_),
          model(std::move(model_)),
          boot(boot_),
          no_pi(no_pi_),
          elf(std::move(elf_)) {}
  };

  explicit Emulator(const Options& o) {
    const std::string elf = o.elf.empty() ? std::string(VALVERL_FIRMWARE_ELF) : o.elf;
    std::vector<std::string> args = {
        VALVERL_FIL_EXE, "--elf", elf, "--valve", o.valve, "--speed", std::to_string(o.speed)};
    if (o.blank_eeprom) args.push_back("--blank-eeprom");
    if (!o.trace.empty()) {
      args.push_back("--trace");
      args.push_back(o.trace);
    }
    if (o.virtual_time) {
      args.push_back("--virtual");
      args.push_back("--lockstep-ms");
      args.push_back("10000");
    } else if (o.lockstep) {
      args.push_back("--lockstep-ms");
      args.push_back("500");
    }
    if (o.boot && std::string(VALVERL_BOOT_ELF).size()) {
      args.push_back("--boot");
      args.push_back(VALVERL_BOOT_ELF);
    }
    if (!o.model.empty()) {
      args.push_back("--model");
      args.push_back(o.model);
    }
    if (o.no_pi) args.push_back("--no-pi");
    args.insert(args.end(), o.extra.begin(), o.extra.end());
    int fds[2], in[2];
    if (pipe(fds) != 0 || pipe(in) != 0) throw std::runtime_error("pipe failed");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], 1);
      dup2(in[0], 0);
      close(fds[0]);
      close(fds[1]);
      close(in[0]);
      close(in[1]);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(fds[1]);
    close(in[0]);
    out_ = fds[0];
    control_ = in[1];
    // Wait for "valve_fil: pty /dev/pts/N".
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    // A loaded machine may take long to start it: only the deadline or its exit is a failure.
    while (pty_.empty()) {
      int status = 0;
      if (!read_some(200)) {
        const bool exited = waitpid(pid_, &status, WNOHANG) == pid_;
        if (exited || std::chrono::steady_clock::now() > deadline) {
          if (!exited) {  // no destructor runs after a throwing constructor
            ::kill(pid_, SIGKILL);
            waitpid(pid_, &status, 0);
          }
          throw std::runtime_error("valve_fil did not print its pty; output: " + output_);
        }
        continue;
      }
      const auto at = output_.find("valve_fil: pty ");
      if (at != std::string::npos) {
        const auto end = output_.find('\n', at);
        if (end != std::string::npos) pty_ = output_.substr(at + 15, end - at - 15);
      }
    }
  }

  ~Emulator() { stop(); }

  const std::string& pty() const { return pty_; }

  // Lets `ms` of simulated time pass without waiting for the host (a host late or silent on
  // purpose); with `wait`, returns once the emulator says it has.
  void run_for(double ms, bool wait = true) {
    const size_t before = count_ran();
    const std::string cmd = "run " + std::to_string(ms) + "\n";
    if (write(control_, cmd.data(), cmd.size()) != static_cast<ssize_t>(cmd.size()))
      throw std::runtime_error("valve_fil: cannot write its control channel");
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (wait && count_ran() == before) {
      if (std::chrono::steady_clock::now() > deadline)
        throw std::runtime_error("valve_fil did not run for " + std::to_string(ms) + " ms");
      read_some(100);
    }
  }

  // "valve_fil: N inferences, cycles min A mean B max C" (at exit): {N, min, mean, max}.
  static std::vector<double> inference_cycles(const std::string& output) {
    const auto at = output.find(" inferences, cycles min ");
    if (at == std::string::npos) return {};
    const auto start = output.rfind(' ', at - 1);
    double n = 0, lo = 0, mean = 0, hi = 0;
    std::sscanf(output.c_str() + start + 1, "%lf inferences, cycles min %lf mean %lf max %lf", &n,
                &lo, &mean, &hi);
    return {n, lo, mean, hi};
  }
  pid_t pid() const { return pid_; }
  void signal(int sig) { ::kill(pid_, sig); }

  // Ends the emulator (SIGTERM, or SIGKILL if `kill`), waits for it, returns its output.
  const std::string& stop(bool kill = false) {
    if (pid_ > 0) {
      ::kill(pid_, SIGCONT);
      ::kill(pid_, kill ? SIGKILL : SIGTERM);
      while (read_some(2000)) {
      }
      int status = 0;
      waitpid(pid_, &status, 0);
      pid_ = -1;
      close(out_);
      close(control_);
      if (std::getenv("VALVERL_FIL_VERBOSE")) std::fprintf(stderr, "%s", output_.c_str());
    }
    return output_;
  }

  // The achieved speed from the emulator's last line ("... : 9.98x real time").
  static double achieved_speed(const std::string& output) {
    const auto at = output.find("x real time");
    if (at == std::string::npos) return 0.0;
    const auto start = output.rfind(' ', at);
    return std::stod(output.substr(start + 1, at - start - 1));
  }

  static std::vector<TraceEvent> read_trace(const std::string& path) {
    std::vector<TraceEvent> ev;
    std::ifstream in(path);
    TraceEvent e;
    while (in >> e.t >> e.kind >> e.value) ev.push_back(e);
    return ev;
  }

 private:
  bool read_some(int timeout_ms) {
    pollfd p{out_, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return false;
    char buf[512];
    const ssize_t n = read(out_, buf, sizeof(buf));
    if (n <= 0) return false;
    output_.append(buf, static_cast<size_t>(n));
    return true;
  }

  size_t count_ran() const {
    size_t n = 0;
    for (size_t at = output_.find("valve_fil: ran to"); at != std::string::npos;
         at = output_.find("valve_fil: ran to", at + 1))
      ++n;
    return n;
  }

  pid_t pid_ = -1;
  int out_ = -1;
  int control_ = -1;
  std::string pty_;
  std::string output_;
};

}  // namespace testing_bench
}  // namespace valverl
