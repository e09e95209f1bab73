// The real bench behind the ValveBackend interface: the firmware of firmware/ on an Arduino
// Mega 2560 (or in the simavr emulator, firmware/sim) over a serial link.
//
// Timing: the firmware's tick (its handshake reports period_ms) is the bench's clock. apply(u)
// sends the PWM command and waits for the first sample taken after the firmware applied it (the
// sample echoes the command's sequence number). A sample taken before the command arrived is stale:
// the host was late for that tick, and the tick gap is reported as missed samples.
//
// Safety: the firmware clamps to the range in its EEPROM and drives PWM 0 after 3 ticks
// without a command. The host clamps to the valve's range, refuses a board whose range
// differs, and on any fault (timeout, disconnect, corrupted frames above a threshold,
// firmware fault flags, a firmware restart) commands PWM 0 and returns ReturnType::kError
// from its real-time path write_read() (ros2_control's return_type::ERROR), with the cause
// in error(); ValveEnv acts on it (the episode ends in the error state), apply() turns it
// into BackendError. The next begin_episode() handshakes again (reopening a lost port).
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>

#include "core/config.h"
#include "envs/valve_backend.h"
#include "envs/valve_params.h"
#include "firmware/protocol/protocol.h"
#include "hardware/serial_port.h"

namespace valverl {

// env.hardware in an experiment's YAML.
struct HardwareConfig {
  std::string port = "/dev/ttyACM0";  // serial device (the emulator prints its pty)
  int baud = 115200;                  // the firmware's rate (8N1)
  int boot_timeout_ms = 3000;         // wait for the firmware after opening (the Mega resets)
  int sample_timeout_ms = 200;        // wait for the sample after a command (4 periods)
  int max_link_errors = 25;           // corrupted or rejected frames per episode
  int max_missed_samples = 20;        // ticks per episode the host was too late for
  int reference_timeout_ms = 1000;    // on-board mode: an older reference sends the valve to rest

  template <class V>
  void visit(V& v) {
    v("port", port, "serial device of the board (or the emulator's pty)");
    v("baud", baud, "serial rate, 8N1", Range{9600, 2000000});
    v("boot_timeout_ms", boot_timeout_ms, "wait for the firmware after opening [ms]",
      Range{100, 60000});
    v("sample_timeout_ms", sample_timeout_ms, "wait for the sample after a command [ms]",
      Range{10, 60000});
    v("max_link_errors", max_link_errors, "corrupted frames per episode before failing",
      Range{0, 1e9});
    v("max_missed_samples", max_missed_samples, "missed ticks per episode before failing",
      Range{0, 1e9});
    v("reference_timeout_ms", reference_timeout_ms,
      "on-board mode: a reference older than this sends the valve to rest [ms]", Range{50, 3.2e6});
  }
  void validate(const YamlReader& r) const {
    if (!supported_baud(baud)) r.fail("baud", std::to_string(baud) + " is not a termios rate");
  }
};

// What waiting for an acknowledged sample ended with.
enum class AckStatus { kAcked, kAborted, kTimeout, kDisconnected, kError };
struct AckWait {
  AckStatus status = AckStatus::kTimeout;
  proto::SamplePayload sample;  // the acknowledging sample (kAcked) or the one that aborted
  IoResult io;                  // the failed read (kDisconnected, kError)
  uint32_t stale = 0;           // samples taken before the command was applied
};
// Sees every valid sample while waiting (stale ones included); false stops the wait.
using SampleCheck = std::function<bool(const proto::SamplePayload&)>;

// Framing over a serial port: the part shared by the valve backend and `valverl board`. Every
// frame is encoded by the shared protocol code (firmware/protocol/protocol.h).
class SerialLink {
 public:
  using Clock = SerialPort::Clock;

  explicit SerialLink(const HardwareConfig& config);  // opens the port; throws BackendError

  // Pings until the firmware answers (or boot_timeout_ms) and checks its protocol version.
  // Throws BackendError.
  proto::InfoPayload handshake();

  IoResult send_pwm(uint16_t pwm, uint8_t& seq);
  IoResult send_range(const proto::RangePayload& r);
  IoResult send_calibration(const proto::CalibrationPayload& c);
  IoResult send_pi(const proto::PiPayload& g);
  IoResult send_ping();
  IoResult send_eval(const proto::EvalPayload& e);
  IoResult send_stop(uint8_t& seq);
  // The start of on-board mode and the first reference change, in one write (the emulator's
  // virtual clock then sees them together).
  IoResult send_start(const proto::StartPayload& s, const proto::ReferencePayload& next,
                      uint8_t& seq);
  IoResult send_reference(const proto::ReferencePayload& r, uint8_t& seq);
  IoResult send_model_begin(uint16_t size, uint16_t crc);
  IoResult send_model_chunk(uint16_t offset, const uint8_t* data, uint8_t n);
  IoResult send_model_commit();
  IoResult write_raw(const uint8_t* data, size_t n) { return port_.write(data, n); }

  // The one wait for the sample that acknowledges command `seq` (the firmware echoes the seq
  // of the last command it applied), before `deadline`.
  AckWait wait_ack(uint8_t seq, Clock::time_point deadline, const SampleCheck& check = nullptr);
  // The next frame of `type` (samples in between are skipped).
  LinkStatus next_of_type(uint8_t type, proto::Frame& f, Clock::time_point deadline);

  // The next valid frame before `deadline`.
  LinkStatus next_frame(proto::Frame& f, Clock::time_point deadline, IoResult* io = nullptr);
  // Waits for an info frame (the answer to ping and settings commands).
  LinkStatus next_info(proto::InfoPayload& info, Clock::time_point deadline);

  proto::Decoder& decoder() { return decoder_; }
  const HardwareConfig& config() const { return config_; }
  std::string error_summary() const;  // "bad CRC 2, bad length 1, ..."
  uint64_t late_wakeups() const { return port_.late_wakeups(); }

 private:
  IoResult write_frame(const uint8_t* buf, uint8_t n);
  // An info frame (a version mismatch included) into `info`; false for any other frame.
  bool take_info(const proto::Frame& f, proto::InfoPayload& info);
  uint8_t next_seq() { return ++seq_; }
  // A request's seq, which its answer carries back (protocol.h).
  uint8_t next_request() { return request_seq_ = next_seq(); }

  HardwareConfig config_;
  SerialPort port_;
  proto::Decoder decoder_;
  uint8_t seq_ = 0;
  uint8_t request_seq_ = 0;  // the last request's seq
  uint8_t rx_[256];          // bytes read but not yet given to the decoder
  size_t rx_len_ = 0, rx_pos_ = 0;
};

// Host-side flag added to ValveSample::faults above the firmware's 8 flag bits.
constexpr uint32_t kHostLateSample = 1u << 8;  // ticks were missed before this sample

struct LinkStats {
  uint64_t samples = 0;         // samples returned by apply()
  uint64_t stale = 0;           // samples taken before the host's command arrived
  uint64_t missed = 0;          // ticks skipped between returned samples
  uint64_t episode_missed = 0;  // this episode's missed ticks
  uint32_t episode_errors = 0;  // this episode's corrupted or rejected frames
  uint64_t late_wakeups = 0;    // reads that poll() did not wake for (SerialPort::late_wakeups)
  double max_wait_ms = 0.0;     // longest wall-clock wait for an acknowledged sample
  double max_host_ms = 0.0;     // longest from a sample to the host's next command (its own time)
};

class SerialValve : public ValveBackend {
 public:
  // Connects, checks the firmware's version, range and calibration. Throws BackendError.
  SerialValve(const HardwareConfig& config, const ValveParams& valve);
  ~SerialValve() override;

  void begin_episode(Rng& rng) override;
  // The real-time path: no exception. kError: the link or the firmware failed, PWM 0 was
  // commanded, error() says why; the episode is over.
  ReturnType write_read(double pwm, Rng& rng, ValveSample& out) override;
  const std::string& error() const override { return error_; }
  ValveSample apply(double pwm, Rng& rng) override;
  void rest() override;
  // The board's tick; BackendError before the first handshake has reported it.
  double period_s() const override;
  std::string describe() const override;

  const LinkStats& stats() const { return stats_; }
  const proto::SamplePayload& last_sample() const { return last_; }
  const proto::InfoPayload& firmware_info() const { return info_; }
  double last_commanded_pwm() const { return commanded_ / double(proto::kPwmScale); }
  bool connected() const { return link_ != nullptr && !failed_; }
  SerialLink* link() { return link_.get(); }  // tests: inject garbage towards the firmware

 private:
  void connect();
  // Waits for the sample acknowledging command `seq`.
  ReturnType wait_sample(uint8_t seq, const char* what, proto::SamplePayload& out);
  // Commands PWM 0, records why, returns kError; closes the port if it is lost.
  ReturnType fail(const std::string& why, bool disconnected = false);

  HardwareConfig config_;
  ValveParams valve_;
  std::unique_ptr<SerialLink> link_;
  proto::InfoPayload info_;
  proto::SamplePayload last_;
  bool have_last_ = false;
  bool failed_ = false;        // a fault ended the episode: the next one handshakes again
  uint64_t wakeups_seen_ = 0;  // link_->late_wakeups() already counted in stats_
  std::string error_;
  SerialLink::Clock::time_point last_time_{};
  uint16_t commanded_ = 0;  // last PWM sent, 1/10000
  uint32_t errors_at_episode_start_ = 0;
  // The board's tick [s], from its handshake's period_ms; NaN until a handshake reports it.
  double period_s_ = std::numeric_limits<double>::quiet_NaN();
  LinkStats stats_;
};

}  // namespace valverl
