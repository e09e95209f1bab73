// Test helper: runs build/firmware/valve_fil (the real firmware ELF in simavr) as a child
// process and gives its pseudo-terminal, as a bench would give /dev/ttyACM0.
#pragma once

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "hardware/bench_build.h"

namespace valverl {
namespace testing_bench {

inline bool emulator_built() { return std::string(VALVERL_FIL_EXE).size() > 0; }

struct TraceEvent {
  double t = 0.0;
  std::string kind;  // pwm, rx, garbage
  double value = 0.0;
};

class Emulator {
 public:
  struct Options {
    std::string valve = "valve1";
    double speed = 10.0;
    bool blank_eeprom = false;
    std::string trace;  // file for the emulator's event trace
    std::vector<std::string> extra;
  };

  explicit Emulator(const Options& o) {
    std::vector<std::string> args = {VALVERL_FIL_EXE, "--elf", VALVERL_FIRMWARE_ELF, "--valve", o.valve,
                                     "--speed", std::to_string(o.speed)};
    if (o.blank_eeprom) args.push_back("--blank-eeprom");
    if (!o.trace.empty()) {
      args.push_back("--trace");
      args.push_back(o.trace);
    }
    args.insert(args.end(), o.extra.begin(), o.extra.end());
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe failed");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], 1);
      close(fds[0]);
      close(fds[1]);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(fds[1]);
    out_ = fds[0];
    // Wait for "valve_fil: pty /dev/pts/N".
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (pty_.empty()) {
      if (std::chrono::steady_clock::now() > deadline || !read_some(200))
        throw std::runtime_error("valve_fil did not print its pty; output: " + output_);
      const auto at = output_.find("valve_fil: pty ");
      if (at != std::string::npos) {
        const auto end = output_.find('\n', at);
        if (end != std::string::npos) pty_ = output_.substr(at + 15, end - at - 15);
      }
    }
  }

  ~Emulator() { stop(); }

  const std::string& pty() const { return pty_; }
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

  pid_t pid_ = -1;
  int out_ = -1;
  std::string pty_;
  std::string output_;
};

}  // namespace testing_bench
}  // namespace valverl
