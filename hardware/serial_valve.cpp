#include "hardware/serial_valve.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/env_test_config.h"
#include "envs/valve_env.h"

namespace valverl {

namespace {

using Ms = std::chrono::milliseconds;

std::string flag_names(uint8_t flags) {
  std::string s;
  auto add = [&](uint8_t bit, const char* name) {
    if (flags & bit) s += (s.empty() ? "" : ", ") + std::string(name);
  };
  add(proto::kFlagLinkTimeout, "link watchdog tripped (no command for 3 ticks, PWM forced to 0)");
  add(proto::kFlagWatchdogReset, "firmware was reset by the AVR watchdog");
  add(proto::kFlagClamped, "command clamped");
  add(proto::kFlagRxError, "firmware rejected a frame");
  add(proto::kFlagDefaults, "no settings in EEPROM");
  add(proto::kFlagTxOverflow, "firmware transmit overflow");
  add(proto::kFlagModeRejected, "a command the firmware's mode does not take was refused");
  return s;
}

}  // namespace

// ---- SerialLink -------------------------------------------------------------------------

SerialLink::SerialLink(const HardwareConfig& config) try
    : config_(config), port_(config.port, config.baud) {
} catch (const SerialPortError& e) {
  throw BackendError(std::string("bench: ") + e.what());
}

IoResult SerialLink::write_frame(const uint8_t* buf, uint8_t n) { return port_.write(buf, n); }

IoResult SerialLink::send_pwm(uint16_t pwm, uint8_t& seq) {
  uint8_t buf[proto::kMaxFrame];
  seq = next_seq();
  return write_frame(buf, proto::encode_pwm(seq, pwm, buf));
}
IoResult SerialLink::send_range(const proto::RangePayload& r) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_range(next_request(), r, buf));
}
IoResult SerialLink::send_calibration(const proto::CalibrationPayload& c) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_calibration(next_request(), c, buf));
}
IoResult SerialLink::send_pi(const proto::PiPayload& g) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_pi(next_request(), g, buf));
}
IoResult SerialLink::send_ping() {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_ping(next_request(), buf));
}
IoResult SerialLink::send_eval(const proto::EvalPayload& e) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_eval(next_request(), e, buf));
}
IoResult SerialLink::send_stop(uint8_t& seq) {
  uint8_t buf[proto::kMaxFrame];
  seq = next_seq();
  return write_frame(buf, proto::encode_stop(seq, buf));
}
IoResult SerialLink::send_start(const proto::StartPayload& st, const proto::ReferencePayload& next,
                                uint8_t& seq) {
  uint8_t buf[2 * proto::kMaxFrame];
  const uint8_t n = proto::encode_start(next_seq(), st, buf);
  seq = next_seq();
  const uint8_t m = proto::encode_reference(seq, next, buf + n);
  return port_.write(buf, static_cast<size_t>(n + m));
}
IoResult SerialLink::send_reference(const proto::ReferencePayload& r, uint8_t& seq) {
  uint8_t buf[proto::kMaxFrame];
  seq = next_seq();
  return write_frame(buf, proto::encode_reference(seq, r, buf));
}
IoResult SerialLink::send_model_begin(uint16_t size, uint16_t crc) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_model_begin(next_request(), size, crc, buf));
}
IoResult SerialLink::send_model_chunk(uint16_t offset, const uint8_t* data, uint8_t n) {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_model_chunk(next_request(), offset, data, n, buf));
}
IoResult SerialLink::send_model_commit() {
  uint8_t buf[proto::kMaxFrame];
  return write_frame(buf, proto::encode_model_commit(next_request(), buf));
}

AckWait SerialLink::wait_ack(uint8_t seq, Clock::time_point deadline, const SampleCheck& check) {
  AckWait w;
  proto::Frame f;
  for (;;) {
    const LinkStatus s = next_frame(f, deadline, &w.io);
    if (s == LinkStatus::kTimeout) {
      w.status = AckStatus::kTimeout;
      return w;
    }
    if (s != LinkStatus::kOk) {
      w.status = s == LinkStatus::kDisconnected ? AckStatus::kDisconnected : AckStatus::kError;
      return w;
    }
    if (f.type != proto::kSample) continue;  // a late answer to a ping, say
    proto::SamplePayload sample;
    const proto::Error e = proto::parse_sample(f, sample);
    if (e != proto::kOk) {
      decoder_.reject(e);
      continue;
    }
    w.sample = sample;
    if (check && !check(sample)) {
      w.status = AckStatus::kAborted;
      return w;
    }
    if (sample.ack_seq == seq) {
      w.status = AckStatus::kAcked;
      return w;
    }
    ++w.stale;  // taken before the command arrived: the host was late for this tick
  }
}

LinkStatus SerialLink::next_of_type(uint8_t type, proto::Frame& f, Clock::time_point deadline) {
  for (;;) {
    const LinkStatus s = next_frame(f, deadline);
    if (s != LinkStatus::kOk) return s;
    // An answer counts only with the seq of the last request (a late one answers another).
    if (f.type == type && (!proto::is_answer(type) || f.seq == request_seq_)) return s;
  }
}

LinkStatus SerialLink::next_frame(proto::Frame& f, Clock::time_point deadline, IoResult* io) {
  for (;;) {
    if (decoder_.next(f)) return LinkStatus::kOk;
    // Bytes go to the decoder one at a time with the frames drained in between: its buffer
    // holds one frame, not a whole read.
    while (rx_pos_ < rx_len_) {
      decoder_.push(rx_[rx_pos_++]);
      if (decoder_.next(f)) return LinkStatus::kOk;
    }
    const IoResult r = port_.read(rx_, sizeof(rx_), deadline);
    if (io) *io = r;
    if (r.status != LinkStatus::kOk) return r.status;
    rx_pos_ = 0;
    rx_len_ = r.bytes;
  }
}

bool SerialLink::take_info(const proto::Frame& f, proto::InfoPayload& info) {
  if (f.type != proto::kInfo) return false;
  if (f.len >= 1 && f.payload[0] != proto::kVersion) {
    info.version = f.payload[0];
    return true;  // the caller reports the mismatch (an older firmware's seq means nothing)
  }
  if (f.seq != request_seq_) return false;  // the answer to an earlier request
  const proto::Error e = proto::parse_info(f, info);
  if (e == proto::kOk) return true;
  decoder_.reject(e);
  return false;
}

LinkStatus SerialLink::next_info(proto::InfoPayload& info, Clock::time_point deadline) {
  proto::Frame f;
  for (;;) {
    const LinkStatus s = next_frame(f, deadline);
    if (s != LinkStatus::kOk) return s;
    if (take_info(f, info)) return LinkStatus::kOk;  // samples keep coming every tick
  }
}

proto::InfoPayload SerialLink::handshake() {
  const auto deadline = Clock::now() + Ms(config_.boot_timeout_ms);
  // The Mega resets when the port opens and its bootloader runs ~1-2 s, deaf to pings: while
  // the board says nothing, ping every 250 ms. Once it sends samples its firmware runs and
  // hears a ping, so one is repeated only after kRepingTicks of the board's own ticks pass
  // unanswered (line noise ate it). Counted in ticks, not on the host's clock: a host (or an
  // emulated board) slowed by load does not ping twice, so the board sees the same bytes at
  // the same ticks whatever the machine's load.
  constexpr uint32_t kRepingTicks = 5;
  proto::InfoPayload info;
  // The firmware reports a watchdog reset once, in its first answer to a ping: after a
  // repeated ping that is an earlier ping's answer, so the flag is kept from any of them.
  uint8_t reset_seen = 0;
  auto no_answer = [&] {
    throw BackendError("bench " + config_.port + ": no answer from the firmware within " +
                       std::to_string(config_.boot_timeout_ms) +
                       " ms (wrong port or baud rate, firmware not flashed?)");
  };
  for (;;) {
    const IoResult w = send_ping();
    if (w.status == LinkStatus::kDisconnected || w.status == LinkStatus::kError)
      throw BackendError("bench " + config_.port + ": cannot write: " + w.describe());
    const auto silent_retry = std::min(deadline, Clock::now() + Ms(250));
    bool heard = false, answered = false;
    uint32_t first_tick = 0;
    for (;;) {
      proto::Frame f;
      const LinkStatus s = next_frame(f, heard ? deadline : silent_retry);
      if (s == LinkStatus::kTimeout && !heard && Clock::now() < deadline) break;  // ping again
      if (s == LinkStatus::kTimeout) no_answer();
      if (s != LinkStatus::kOk)
        throw BackendError("bench " + config_.port + ": link lost during handshake (" +
                           link_status_name(s) + ")");
      proto::InfoPayload any;
      if (f.type == proto::kInfo && proto::parse_info(f, any) == proto::kOk)
        reset_seen |= any.flags & proto::kFlagWatchdogReset;
      if ((answered = take_info(f, info))) break;
      proto::SamplePayload sample;
      if (f.type != proto::kSample || proto::parse_sample(f, sample) != proto::kOk) continue;
      if (!heard) first_tick = sample.tick;
      heard = true;
      if (Clock::now() >= deadline) no_answer();            // it ticks, but never answers
      if (sample.tick - first_tick >= kRepingTicks) break;  // ping again
    }
    if (answered) break;
  }
  if (info.version != proto::kVersion)
    throw BackendError("bench " + config_.port + ": firmware speaks protocol version " +
                       std::to_string(info.version) + ", this host version " +
                       std::to_string(proto::kVersion) + ": flash firmware/ of this build");
  info.flags |= reset_seen;
  return info;
}

std::string SerialLink::error_summary() const {
  std::string s;
  for (uint8_t e = proto::kErrGarbage; e < proto::kErrorKinds; ++e) {
    const uint32_t n = decoder_.errors(static_cast<proto::Error>(e));
    if (n)
      s += (s.empty() ? "" : ", ") + std::string(proto::error_name(e)) + " " + std::to_string(n);
  }
  return s.empty() ? "no errors" : s;
}

// ---- SerialValve ------------------------------------------------------------------------

SerialValve::SerialValve(const HardwareConfig& config, const ValveParams& valve)
    : config_(config), valve_(valve) {
  connect();
}

SerialValve::~SerialValve() {
  if (link_) {
    uint8_t seq;
    link_->send_pwm(0, seq);  // best effort; the firmware's watchdog covers the rest
  }
}

double SerialValve::period_s() const {
  if (!std::isfinite(period_s_))
    throw BackendError(describe() +
                       ": the control period is the board's tick, unknown before its handshake");
  return period_s_;
}

std::string SerialValve::describe() const { return "bench " + valve_.name + " on " + config_.port; }

void SerialValve::connect() {
  if (!link_) {
    link_ = std::make_unique<SerialLink>(config_);
    wakeups_seen_ = 0;
  }
  try {
    info_ = link_->handshake();
  } catch (...) {
    link_.reset();
    throw;
  }
  if (info_.flags & proto::kFlagWatchdogReset)
    std::fprintf(stderr,
                 "%s: warning: the firmware was reset by its watchdog since it was last asked\n",
                 describe().c_str());
  const uint16_t lo = proto::pwm_units(valve_.control_min),
                 hi = proto::pwm_units(valve_.control_max);
  auto fmt = [](uint16_t x) { return std::to_string(proto::pwm_duty(x)).substr(0, 6); };
  if (info_.flags & proto::kFlagDefaults) {
    link_.reset();
    throw BackendError(describe() +
                       ": the board has no settings in EEPROM (freshly flashed): "
                       "run `valverl board setup --valve " +
                       valve_.name + " --port " + config_.port +
                       "` to store the control range and calibrate the sensor");
  }
  if (info_.pwm_min != lo || info_.pwm_max != hi) {
    link_.reset();
    throw BackendError(describe() + ": the firmware's control range [" + fmt(info_.pwm_min) + ", " +
                       fmt(info_.pwm_max) + "] differs from " + valve_.name + "'s [" + fmt(lo) +
                       ", " + fmt(hi) +
                       "]: wrong valve on this port, or run `valverl board setup`");
  }
  if (info_.period_ms == 0) {
    link_.reset();
    throw BackendError(describe() +
                       ": the firmware reports a tick of 0 ms (its info frame's "
                       "period_ms); it cannot be the control period");
  }
  period_s_ = info_.period_ms / 1000.0;
  have_last_ = false;
  failed_ = false;
}

ReturnType SerialValve::fail(const std::string& why, bool disconnected) {
  std::string status = "PWM 0 commanded";
  if (link_) {
    uint8_t seq;
    const IoResult w = link_->send_pwm(0, seq);
    if (w.status != LinkStatus::kOk)
      status = "PWM 0 could not be sent (" + w.describe() +
               "): the firmware's watchdog stops the motor within 3 ticks";
    // A port that still works stays open: closing it could discard the PWM 0 just written
    // (a pty flushes on hang-up) and reopening resets a Mega. The next episode handshakes
    // again; a lost port is reopened.
    if (disconnected || w.status == LinkStatus::kDisconnected) link_.reset();
  }
  failed_ = true;
  commanded_ = 0;
  have_last_ = false;
  error_ = describe() + ": " + why + "; " + status;
  return ReturnType::kError;
}

ReturnType SerialValve::wait_sample(uint8_t seq, const char* what, proto::SamplePayload& out) {
  const auto waited_from = SerialLink::Clock::now();
  const auto deadline = waited_from + Ms(config_.sample_timeout_ms);
  std::string why;
  auto too_many_errors = [&] {
    const uint32_t errors = link_->decoder().frame_errors() - errors_at_episode_start_;
    stats_.episode_errors = errors;
    if (errors <= static_cast<uint32_t>(config_.max_link_errors)) return false;
    why = std::to_string(errors) + " corrupted or rejected frames this episode (" +
          link_->error_summary() +
          "), more than max_link_errors = " + std::to_string(config_.max_link_errors);
    return true;
  };
  const AckWait w = link_->wait_ack(seq, deadline, [&](const proto::SamplePayload& sample) {
    if (too_many_errors()) return false;
    if (have_last_ && sample.tick <= last_.tick) {
      why = "the firmware restarted (tick went from " + std::to_string(last_.tick) + " to " +
            std::to_string(sample.tick) + ")";
      return false;
    }
    // Taken before our command arrived: the host was late for this tick. If it was so late
    // that the firmware's watchdog dropped the PWM, the episode is not what was commanded.
    if (sample.ack_seq != seq && have_last_ && (sample.flags & proto::kFatalFlags)) {
      const double ms =
          std::chrono::duration<double, std::milli>(SerialLink::Clock::now() - last_time_).count();
      why = "firmware fault while the host was late: " + flag_names(sample.flags) + " (tick " +
            std::to_string(sample.tick) + ", last answered tick " + std::to_string(last_.tick) +
            ", " + std::to_string(static_cast<int>(ms)) + " ms since)";
      return false;
    }
    return true;
  });
  stats_.stale += w.stale;
  stats_.max_wait_ms = std::max(
      stats_.max_wait_ms,
      std::chrono::duration<double, std::milli>(SerialLink::Clock::now() - waited_from).count());
  stats_.late_wakeups += link_->late_wakeups() - wakeups_seen_;
  wakeups_seen_ = link_->late_wakeups();
  if (w.status == AckStatus::kAborted) return fail(why);
  if (too_many_errors()) return fail(why);
  if (w.status == AckStatus::kTimeout)
    return fail(std::string("no sample within ") + std::to_string(config_.sample_timeout_ms) +
                " ms after the " + what + " (last firmware tick " +
                (have_last_ ? std::to_string(last_.tick) : std::string("none")) +
                "): firmware or link stalled");
  if (w.status != AckStatus::kAcked) return fail("serial link lost: " + w.io.describe(), true);
  out = w.sample;
  return ReturnType::kOk;
}

void SerialValve::begin_episode(Rng&) {
  if (!link_ || failed_) connect();
  if (stats_.episode_missed > 0)
    std::fprintf(stderr, "%s: the last episode missed %llu samples (host late)\n",
                 describe().c_str(), static_cast<unsigned long long>(stats_.episode_missed));
  stats_.episode_missed = 0;
  errors_at_episode_start_ = link_->decoder().frame_errors();
  stats_.episode_errors = 0;
  // Resume the link: between episodes the host may have been silent long enough for the
  // firmware's watchdog to drop the PWM to 0; then the plate is at rest and so is the hold.
  const bool recent = have_last_ && SerialLink::Clock::now() - last_time_ <
                                        std::chrono::duration<double>(2 * period_s_);
  const uint16_t hold = recent ? commanded_ : 0;
  uint8_t seq;
  const IoResult w = link_->send_pwm(hold, seq);
  if (w.status != LinkStatus::kOk) {
    fail("cannot write the first command: " + w.describe());
    throw BackendError(error_);
  }
  commanded_ = hold;
  have_last_ = false;  // a long pause is not a missed sample
  if (wait_sample(seq, "episode's first command", last_) != ReturnType::kOk)
    throw BackendError(error_);
  have_last_ = true;
  last_time_ = SerialLink::Clock::now();
  if (last_.flags & proto::kFatalFlags) {
    fail("firmware fault at episode start: " + flag_names(last_.flags));
    throw BackendError(error_);
  }
}

ValveSample SerialValve::apply(double pwm, Rng& rng) {
  ValveSample out;
  if (write_read(pwm, rng, out) != ReturnType::kOk) throw BackendError(error_);
  return out;
}

ReturnType SerialValve::write_read(double pwm, Rng&, ValveSample& out) {
  if (!link_ || failed_) {
    error_ = describe() + ": the link failed earlier in this episode: start a new one";
    return ReturnType::kError;
  }
  // The task already clamps to U; this clamp is the host's own guarantee.
  const uint16_t u = proto::pwm_units(valve_.control_range().clamp(std::isfinite(pwm) ? pwm : 0.0));
  if (have_last_)
    stats_.max_host_ms = std::max(
        stats_.max_host_ms,
        std::chrono::duration<double, std::milli>(SerialLink::Clock::now() - last_time_).count());
  uint8_t seq;
  const IoResult w = link_->send_pwm(u, seq);
  if (w.status == LinkStatus::kDisconnected || w.status == LinkStatus::kError)
    return fail("serial link lost while sending: " + w.describe(), true);
  if (w.status == LinkStatus::kTimeout) return fail("the serial port did not accept the command");
  commanded_ = u;
  proto::SamplePayload s;
  if (wait_sample(seq, "PWM command", s) != ReturnType::kOk) return ReturnType::kError;
  uint32_t host_flags = 0;
  if (have_last_ && s.tick > last_.tick + 1) {
    const uint64_t gap = s.tick - last_.tick - 1;
    stats_.missed += gap;
    stats_.episode_missed += gap;
    host_flags |= kHostLateSample;
  }
  last_ = s;
  have_last_ = true;
  last_time_ = SerialLink::Clock::now();
  ++stats_.samples;
  if (s.flags & proto::kFatalFlags) return fail("firmware fault: " + flag_names(s.flags));
  if (stats_.episode_missed > static_cast<uint64_t>(config_.max_missed_samples))
    return fail(std::to_string(stats_.episode_missed) +
                " samples missed this episode (the host is slower than the board's " +
                std::to_string(info_.period_ms) + " ms tick), more than max_missed_samples = " +
                std::to_string(config_.max_missed_samples));
  out = ValveSample{};
  out.angle = proto::angle_value(s.angle);
  out.applied_pwm = proto::pwm_duty(s.pwm);
  out.faults = s.flags | host_flags;
  return ReturnType::kOk;
}

void SerialValve::rest() {
  commanded_ = 0;
  if (!link_) return;
  uint8_t seq;
  const IoResult w = link_->send_pwm(0, seq);
  if (w.status != LinkStatus::kOk) link_.reset();
}

namespace {
// The valve task's keys, with the bench's options in place of the opaque `hardware` section.
PluginDoc hardware_doc() {
  EnvConfig env;
  env.type = "hardware";
  PluginDoc d;
  for (auto& row : document_config(env)) {
    if (row.key != "hardware") {
      d.keys.push_back(row);
      continue;
    }
    for (auto& h : document_config(HardwareConfig{}, "hardware")) d.keys.push_back(h);
  }
  return d;
}
}  // namespace

// `env: {type: hardware, valve: valve1, hardware: {port: /dev/ttyACM0}}`
VALVERL_REGISTER(
    EnvRegistry, "hardware",
    [](const EnvContext& ctx) -> std::unique_ptr<Env> {
      const auto c = read_config<EnvConfig>(ctx.config, ctx.file, ctx.key);
      HardwareConfig h = read_config<HardwareConfig>(c.hardware, ctx.file, ctx.key + ".hardware");
      if (!c.port.empty()) h.port = c.port;  // the flat form of the YAML
      const ValveParams valve = load_valve(c.valve);
      return std::make_unique<ValveEnv>(c, valve, std::make_unique<SerialValve>(h, valve));
    },
    hardware_doc);
// The bench needs a board: the firmware-in-the-loop tests run this env on the real firmware.
VALVERL_ENV_TESTED_ELSEWHERE("hardware", "tests/fil (the real firmware in simavr)");

}  // namespace valverl
