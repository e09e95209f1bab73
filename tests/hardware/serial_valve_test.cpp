// SerialValve's failure paths that the real firmware cannot be made to take: a board with
// another protocol version, another range, a stream of corrupted frames, a restart. A
// failing double plays the board on the master side of a real pseudo-terminal.
#include "hardware/serial_valve.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <stdlib.h>
#include <unistd.h>

#include <atomic>
#include <functional>
#include <thread>

#include "envs/valve_params.h"
#include "firmware/protocol/protocol.h"
#include "tests/common/error_message.h"

namespace valverl {
namespace {

using namespace proto;

// A board double: answers pings with `info` and each PWM command with one sample; `corrupt`
// extra frames with a wrong CRC are sent before each sample; `tick_of(n)` numbers the n-th;
// `late_answer` sends, before each ping's answer, a stale one (another request's seq, the
// range of another valve), as a board answering an earlier, repeated ping would.
class FakeBoard {
 public:
  InfoPayload info;
  int corrupt = 0;
  bool late_answer = false;
  std::function<uint32_t(uint32_t)> tick_of = [](uint32_t n) { return n; };

  FakeBoard() {
    master_ = posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || grantpt(master_) != 0 || unlockpt(master_) != 0)
      throw std::runtime_error("no pty");
    slave_ = ptsname(master_);
    info.pwm_min = 0;
    info.pwm_max = 8000;  // valve1's range
    info.raw_rest = 14720;
    info.raw_stop = 1632;
  }
  ~FakeBoard() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    close(master_);
  }
  const std::string& slave() const { return slave_; }
  void start() {
    thread_ = std::thread([this] { run(); });
  }

 private:
  void send(const uint8_t* b, uint8_t n) {
    if (write(master_, b, n) != n) ADD_FAILURE() << "fake board: short write";
  }
  void run() {
    Decoder d;
    uint32_t n = 0;
    uint8_t seq = 0;
    while (!stop_) {
      pollfd p{master_, POLLIN, 0};
      if (poll(&p, 1, 10) <= 0) continue;
      uint8_t buf[64];
      const ssize_t k = read(master_, buf, sizeof(buf));
      if (k <= 0) continue;
      for (ssize_t i = 0; i < k; ++i) {
        d.push(buf[i]);
        Frame f;
        while (d.next(f)) {
          uint8_t out[kMaxFrame];
          if (f.type == kCmdPing) {
            if (late_answer) {
              InfoPayload stale = info;
              stale.pwm_max = 5000;
              stale.flags |= kFlagWatchdogReset;  // told once, in the first answer
              send(out, encode_info(static_cast<uint8_t>(f.seq - 1), stale, out));
            }
            send(out, encode_info(f.seq, info, out));  // an answer carries its request's seq
          } else if (f.type == kCmdPwm) {
            SamplePayload s;
            s.tick = tick_of(n++);
            s.pwm = get_u16(f.payload);
            s.angle = kAngleScale;
            s.ack_seq = f.seq;
            for (int c = 0; c < corrupt; ++c) {
              const uint8_t m = encode_sample(++seq, s, out);
              out[m - 1] ^= 0x5A;
              send(out, m);
            }
            send(out, encode_sample(++seq, s, out));
          }
        }
      }
    }
  }

  int master_ = -1;
  std::string slave_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
};

HardwareConfig config_for(const FakeBoard& b) {
  HardwareConfig h;
  h.port = b.slave();
  h.boot_timeout_ms = 500;
  return h;
}

std::string error_of(const std::function<void()>& f) {
  return testing::error_message<BackendError>(f, "");
}

TEST(SerialValveFaults, AnotherProtocolVersionIsRefused) {
  FakeBoard board;
  board.info.version = kVersion + 1;
  board.start();
  const std::string e = error_of([&] { SerialValve v(config_for(board), load_valve("valve1")); });
  EXPECT_NE(e.find("firmware speaks protocol version " + std::to_string(kVersion + 1)),
            std::string::npos)
      << e;
}

// The answer to an earlier request (a repeated ping's) is not the answer to the last one:
// without the seq check the stale info's range (another valve's) would refuse the board. Its
// watchdog-reset flag still counts.
TEST(SerialValveFaults, ALateAnswerIsNotTakenForTheAnswerToTheLastRequest) {
  FakeBoard board;
  board.late_answer = true;
  board.start();
  SerialValve v(config_for(board), load_valve("valve1"));
  EXPECT_EQ(v.firmware_info().pwm_max, 8000);
  // A watchdog reset the board reported only in the earlier answer is not lost.
  EXPECT_TRUE(v.firmware_info().flags & kFlagWatchdogReset);
}

TEST(SerialValveFaults, AnotherRangeIsRefused) {
  FakeBoard board;
  board.info.pwm_max = 5000;
  board.start();
  const std::string e = error_of([&] { SerialValve v(config_for(board), load_valve("valve1")); });
  EXPECT_NE(e.find("control range [0.0000, 0.5000] differs from valve1's [0.0000, 0.8000]"),
            std::string::npos)
      << e;
}

// The control period is the board's tick as its handshake reports it, not an assumed 50 ms;
// a board that reports no tick is refused rather than run at a made-up period.
TEST(SerialValveFaults, ThePeriodIsTheTickTheBoardReports) {
  FakeBoard board;
  board.info.period_ms = 20;
  board.start();
  SerialValve v(config_for(board), load_valve("valve1"));
  EXPECT_EQ(v.period_s(), 0.02);
  FakeBoard broken;
  broken.info.period_ms = 0;
  broken.start();
  const std::string e = error_of([&] { SerialValve w(config_for(broken), load_valve("valve1")); });
  EXPECT_NE(e.find("reports a tick of 0 ms"), std::string::npos) << e;
}

TEST(SerialValveFaults, SilentBoardIsAClearError) {
  FakeBoard board;  // never started: nobody answers
  const std::string e = error_of([&] { SerialValve v(config_for(board), load_valve("valve1")); });
  EXPECT_NE(e.find("no answer from the firmware within 500 ms"), std::string::npos) << e;
}

TEST(SerialValveFaults, CorruptedFramesAboveTheThresholdEndTheEpisode) {
  FakeBoard board;
  board.corrupt = 3;
  board.start();
  HardwareConfig h = config_for(board);
  h.max_link_errors = 10;
  SerialValve v(h, load_valve("valve1"));
  Rng rng(1);
  v.begin_episode(rng);  // 3 errors
  int steps = 0;
  const std::string e = error_of([&] {
    for (; steps < 10; ++steps) v.apply(0.4, rng);
  });
  EXPECT_EQ(steps, 2);  // 6, 9 errors pass; 12 > 10 fails
  EXPECT_NE(e.find("12 corrupted or rejected frames this episode (garbage byte 336, bad CRC 12)"),
            std::string::npos)
      << e;
  EXPECT_NE(e.find("PWM 0 commanded"), std::string::npos) << e;
  EXPECT_EQ(v.last_commanded_pwm(), 0.0);
  // The next episode starts with a fresh count.
  board.corrupt = 0;
  v.begin_episode(rng);
  EXPECT_NEAR(v.apply(0.4, rng).applied_pwm, 0.4, 1e-9);
}

TEST(SerialValveFaults, FirmwareRestartEndsTheEpisode) {
  FakeBoard board;
  board.tick_of = [](uint32_t n) { return n < 5 ? 100 + n : n - 5; };
  board.start();
  SerialValve v(config_for(board), load_valve("valve1"));
  Rng rng(1);
  v.begin_episode(rng);
  const std::string e = error_of([&] {
    for (int k = 0; k < 10; ++k) v.apply(0.2, rng);
  });
  EXPECT_NE(e.find("the firmware restarted (tick went from 104 to 0)"), std::string::npos) << e;
}

TEST(SerialValveFaults, MissedTicksAreCountedAndFlagged) {
  FakeBoard board;
  board.tick_of = [](uint32_t n) { return n < 3 ? n : n + 2; };  // two ticks lost after the third
  board.start();
  SerialValve v(config_for(board), load_valve("valve1"));
  Rng rng(1);
  v.begin_episode(rng);
  EXPECT_EQ(v.apply(0.2, rng).faults & kHostLateSample, 0u);
  EXPECT_EQ(v.apply(0.2, rng).faults & kHostLateSample, 0u);
  EXPECT_NE(v.apply(0.2, rng).faults & kHostLateSample, 0u);
  EXPECT_EQ(v.stats().missed, 2u);
  EXPECT_EQ(v.stats().samples, 3u);
}

}  // namespace
}  // namespace valverl
