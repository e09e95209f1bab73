#include "hardware/serial_port.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>

namespace valverl {

namespace {

speed_t to_speed(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 2000000:
      return B2000000;
    default:
      return B0;
  }
}

IoResult from_errno(int e) {
  IoResult r;
  r.error = e;
  // EIO: the pty's master closed (emulator exited) or the USB device went away.
  r.status = (e == EIO || e == ENXIO || e == ENODEV || e == EPIPE) ? LinkStatus::kDisconnected
                                                                   : LinkStatus::kError;
  return r;
}

int remaining_ms(SerialPort::Clock::time_point deadline) {
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(deadline - SerialPort::Clock::now());
  return left.count() < 0 ? 0 : static_cast<int>(left.count()) + 1;
}

}  // namespace

const char* link_status_name(LinkStatus s) {
  switch (s) {
    case LinkStatus::kOk:
      return "ok";
    case LinkStatus::kTimeout:
      return "timeout";
    case LinkStatus::kDisconnected:
      return "disconnected";
    case LinkStatus::kError:
      return "I/O error";
  }
  return "?";
}

std::string IoResult::describe() const {
  std::string s = link_status_name(status);
  if (error) s += std::string(" (") + std::strerror(error) + ")";
  return s;
}

bool supported_baud(int baud) { return to_speed(baud) != B0; }

SerialPort::SerialPort(const std::string& device, int baud) : device_(device) {
  if (!supported_baud(baud))
    throw SerialPortError(device + ": unsupported baud rate " + std::to_string(baud));
  fd_ = ::open(device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw SerialPortError("cannot open " + device + ": " + std::strerror(errno));
  termios t{};
  if (tcgetattr(fd_, &t) != 0) {
    const int e = errno;
    ::close(fd_);
    throw SerialPortError(device + " is not a serial port: " + std::strerror(e));
  }
  cfmakeraw(&t);
  t.c_cflag &= ~(CSTOPB | PARENB | CRTSCTS | CSIZE);
  t.c_cflag |= CS8 | CLOCAL | CREAD;
  t.c_iflag &= ~(IXON | IXOFF | IXANY);
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  cfsetispeed(&t, to_speed(baud));
  cfsetospeed(&t, to_speed(baud));
  // TCSANOW, not TCSAFLUSH: flushing would discard what the board already sent.
  if (tcsetattr(fd_, TCSANOW, &t) != 0) {
    const int e = errno;
    ::close(fd_);
    throw SerialPortError("cannot configure " + device + ": " + std::strerror(e));
  }
}

SerialPort::~SerialPort() {
  if (fd_ >= 0) ::close(fd_);
}

IoResult SerialPort::write(const uint8_t* data, size_t n, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  size_t done = 0;
  while (done < n) {
    const ssize_t k = ::write(fd_, data + done, n - done);
    if (k > 0) {
      done += static_cast<size_t>(k);
      continue;
    }
    if (k < 0 && errno == EINTR) continue;
    if (k < 0 && errno != EAGAIN) {
      IoResult r = from_errno(errno);
      r.bytes = done;
      return r;
    }
    pollfd p{fd_, POLLOUT, 0};
    const int rc = ::poll(&p, 1, remaining_ms(deadline));
    if (rc == 0 || Clock::now() >= deadline) return {LinkStatus::kTimeout, done, 0};
    if (rc > 0 && (p.revents & (POLLHUP | POLLERR))) return {LinkStatus::kDisconnected, done, EIO};
  }
  return {LinkStatus::kOk, done, 0};
}

IoResult SerialPort::read(uint8_t* buf, size_t capacity, Clock::time_point deadline) {
  // poll() waits in slices, with a read() after each: a wakeup the tty layer might lose then
  // costs one slice, not the rest of the deadline. A lost wakeup was one suspect when, under
  // heavy load, an emulated bench's host got its sample 10 s late; late_wakeups() counts the
  // reads a slice recovered (none in the loaded runs since: the bytes had not arrived).
  constexpr int kPollSliceMs = 20;
  bool polled_readable = false, slice_expired = false;
  for (;;) {
    const ssize_t k = ::read(fd_, buf, capacity);
    if (k > 0) {
      if (slice_expired) ++late_wakeups_;
      return {LinkStatus::kOk, static_cast<size_t>(k), 0};
    }
    if (k < 0 && errno == EINTR) continue;
    if (k < 0 && errno != EAGAIN) return from_errno(errno);
    // A raw tty with VMIN = 0 returns 0 when it has no data, so 0 is only end-of-file
    // right after poll() said the device was readable.
    if (k == 0 && polled_readable) return {LinkStatus::kDisconnected, 0, 0};
    pollfd p{fd_, POLLIN, 0};
    const int ms = remaining_ms(deadline);
    if (ms == 0) return {LinkStatus::kTimeout, 0, 0};
    const int rc = ::poll(&p, 1, std::min(ms, kPollSliceMs));
    if (rc < 0 && errno != EINTR) return from_errno(errno);
    slice_expired = rc == 0;
    // POLLHUP without POLLIN: nothing left to read, the other end closed.
    if (rc > 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) && !(p.revents & POLLIN))
      return {LinkStatus::kDisconnected, 0, EIO};
    polled_readable = rc > 0;
  }
}

}  // namespace valverl
