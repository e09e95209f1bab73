// The real bench behind the ValveBackend interface: the firmware of firmware/ on an Arduino
// Mega 2560 (or in the simavr emulator, firmware/sim) over a serial link.
//
// Timing: the firmware's 50 ms tick is the bench's clock. apply(u) sends the PWM command and
// waits for the first sample taken after the firmware applied it (the sample echoes the
// command's sequence number). A sample taken before the command arrived is stale: the host
// was late for that tick, and the tick gap is reported as missed samples.
//
// Safety: the firmware clamps to the range in its EEPROM and drives PWM 0 after 3 ticks
// without a command. The host clamps to the valve's range, refuses a board whose range
// differs, and on any fault (timeout, disconnect, corrupted frames above a threshold,
// firmware fault flags, a firmware restart) commands PWM 0 and throws BackendError; the
// next begin_episode() handshakes again (reopening the port if it was lost).
#pragma once

#include <chrono>
#include <cstdint>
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
  }
  void validate(const YamlReader& r) const {
    if (!supported_baud(baud)) r.fail("baud", std::to_string(baud) + " is not a termios rate");
  }
};

// Framing over a serial port: the part shared by the valve backend and `valverl bench`.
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
  IoResult send_ping();
  IoResult write_raw(const uint8_t* data, size_t n) { return port_.write(data, n); }

  // The next valid frame before `deadline`.
  LinkStatus next_frame(proto::Frame& f, Clock::time_point deadline, IoResult* io = nullptr);
  // Waits for an info frame (the answer to ping and settings commands).
  LinkStatus next_info(proto::InfoPayload& info, Clock::time_point deadline);

  proto::Decoder& decoder() { return decoder_; }
  const HardwareConfig& config() const { return config_; }
  std::string error_summary() const;  // "bad CRC 2, bad length 1, ..."

 private:
  IoResult send(uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* seq_out = nullptr);

  HardwareConfig config_;
  SerialPort port_;
  proto::Decoder decoder_;
  uint8_t seq_ = 0;
  uint8_t rx_[256];  // bytes read but not yet given to the decoder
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
};

class SerialValve : public ValveBackend {
 public:
  // Connects, checks the firmware's version, range and calibration. Throws BackendError.
  SerialValve(const HardwareConfig& config, const ValveParams& valve);
  ~SerialValve() override;

  void begin_episode(Rng& rng) override;
  ValveSample apply(double pwm, Rng& rng) override;
  void rest() override;
  double period_s() const override { return period_s_; }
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
  proto::SamplePayload wait_sample(uint8_t seq, const char* what);
  // Commands PWM 0 and throws BackendError; closes the port if it is lost.
  [[noreturn]] void fail(const std::string& why, bool disconnected = false);

  HardwareConfig config_;
  ValveParams valve_;
  std::unique_ptr<SerialLink> link_;
  proto::InfoPayload info_;
  proto::SamplePayload last_;
  bool have_last_ = false;
  bool failed_ = false;  // a fault ended the episode: the next one handshakes again
  SerialLink::Clock::time_point last_time_{};
  uint16_t commanded_ = 0;  // last PWM sent, 1/10000
  uint32_t errors_at_episode_start_ = 0;
  double period_s_ = 0.05;
  LinkStats stats_;
};

}  // namespace valverl
