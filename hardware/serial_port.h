// A POSIX serial port (termios): raw 8N1, no flow control, a configurable rate. Works on a
// board's /dev/ttyACM0 and on the emulator's pseudo-terminal alike.
//
// The link is a real-time path: calls return a status, never throw (but the constructor,
// which runs at set-up). The caller decides the safe state.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace valverl {

enum class LinkStatus {
  kOk,
  kTimeout,       // nothing arrived before the deadline
  kDisconnected,  // EIO / hang-up: the board was unplugged or the emulator exited
  kError,         // any other I/O error (errno in the result)
};

const char* link_status_name(LinkStatus s);

struct IoResult {
  LinkStatus status = LinkStatus::kOk;
  size_t bytes = 0;
  int error = 0;  // errno for kDisconnected / kError
  std::string describe() const;
};

class SerialPortError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The rates termios can set; anything else is a configuration error.
bool supported_baud(int baud);

class SerialPort {
 public:
  using Clock = std::chrono::steady_clock;

  // Opens and configures the device. Throws SerialPortError naming the device and errno.
  SerialPort(const std::string& device, int baud);
  ~SerialPort();
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;

  // Writes every byte (waiting for room up to `timeout`).
  IoResult write(const uint8_t* data, size_t n,
                 std::chrono::milliseconds timeout = std::chrono::milliseconds(100));
  // Reads what is available, waiting until `deadline` for the first byte.
  IoResult read(uint8_t* buf, size_t capacity, Clock::time_point deadline);

  const std::string& device() const { return device_; }
  // Reads that found data right after a poll() slice had expired without waking: a wakeup
  // the tty layer dropped, recovered by the slice (read()).
  uint64_t late_wakeups() const { return late_wakeups_; }

 private:
  std::string device_;
  int fd_ = -1;
  uint64_t late_wakeups_ = 0;
};

}  // namespace valverl
