#include "hardware/bench_setup.h"

#include <cmath>
#include <vector>

#include "firmware/logic/firmware_core.h"

namespace valverl {

namespace {

using Ms = std::chrono::milliseconds;

[[noreturn]] void lost(SerialLink& link, const std::string& what) {
  uint8_t seq;
  link.send_pwm(0, seq);
  throw BackendError("bench " + link.config().port + ": " + what + "; PWM 0 commanded");
}

proto::InfoPayload wait_info(SerialLink& link, const char* what) {
  proto::InfoPayload info;
  const auto s =
      link.next_info(info, SerialLink::Clock::now() + Ms(link.config().sample_timeout_ms + 200));
  if (s != LinkStatus::kOk)
    lost(link, std::string("no answer to ") + what + " (" + link_status_name(s) + ")");
  return info;
}

}  // namespace

proto::SamplePayload hold_one_tick(SerialLink& link, uint16_t pwm) {
  uint8_t seq;
  const IoResult w = link.send_pwm(pwm, seq);
  if (w.status != LinkStatus::kOk) lost(link, "cannot send: " + w.describe());
  const AckWait a =
      link.wait_ack(seq, SerialLink::Clock::now() + Ms(link.config().sample_timeout_ms));
  if (a.status == AckStatus::kTimeout) lost(link, "no sample after a command");
  if (a.status != AckStatus::kAcked) lost(link, "serial link lost: " + a.io.describe());
  return a.sample;
}

proto::InfoPayload write_range(SerialLink& link, const ValveParams& valve) {
  proto::RangePayload r;
  r.pwm_min = proto::pwm_units(valve.control_min);
  r.pwm_max = proto::pwm_units(valve.control_max);
  const IoResult w = link.send_range(r);
  if (w.status != LinkStatus::kOk) lost(link, "cannot send the range: " + w.describe());
  const proto::InfoPayload info = wait_info(link, "set-range");
  if (info.pwm_min != r.pwm_min || info.pwm_max != r.pwm_max)
    lost(link, "the firmware did not take the range");
  return info;
}

proto::InfoPayload write_calibration(SerialLink& link, const proto::CalibrationPayload& c) {
  if (!proto::valid_calibration(c))
    throw BackendError(
        "bench: calibration rest " + std::to_string(c.raw_rest) + ", stop " +
        std::to_string(c.raw_stop) +
        " is not a sensor travel (both <= 16368, at least 64 apart): check the wiring");
  const IoResult w = link.send_calibration(c);
  if (w.status != LinkStatus::kOk) lost(link, "cannot send the calibration: " + w.describe());
  const proto::InfoPayload info = wait_info(link, "set-calibration");
  if (info.raw_rest != c.raw_rest || info.raw_stop != c.raw_stop)
    lost(link, "the firmware did not take the calibration");
  return info;
}

proto::InfoPayload write_pi(SerialLink& link, const proto::PiPayload& g) {
  const IoResult w = link.send_pi(g);
  if (w.status != LinkStatus::kOk) lost(link, "cannot send the fallback PI: " + w.describe());
  const proto::InfoPayload info = wait_info(link, "set-pi");
  if (info.pi_configured != (fw::pi_configured(g) ? 1 : 0))
    lost(link, "the firmware did not take the fallback PI");
  return info;
}

CalibrationReport measure_calibration(SerialLink& link, const ValveParams& valve, double hold_s) {
  // Each hold is counted in the board's own ticks (the period its info frame reports).
  const IoResult w = link.send_ping();
  if (w.status != LinkStatus::kOk) lost(link, "cannot ask for the board's tick: " + w.describe());
  const proto::InfoPayload info = wait_info(link, "ping");
  if (info.period_ms == 0) lost(link, "the firmware reports a tick of 0 ms");
  const int ticks = std::max(4, static_cast<int>(std::lround(hold_s * 1000.0 / info.period_ms)));
  auto hold = [&](uint16_t pwm, double& std_out) {
    std::vector<double> raw;
    for (int k = 0; k < ticks; ++k) {
      const proto::SamplePayload s = hold_one_tick(link, pwm);
      if (k >= ticks / 2) raw.push_back(s.raw);
    }
    double mean = 0.0, var = 0.0;
    for (double x : raw) mean += x;
    mean /= raw.size();
    for (double x : raw) var += (x - mean) * (x - mean);
    std_out = std::sqrt(var / raw.size());
    return static_cast<uint16_t>(std::lround(mean));
  };
  CalibrationReport r;
  const uint16_t top = proto::pwm_units(valve.control_max);
  r.calibration.raw_rest = hold(0, r.rest_std);
  r.calibration.raw_stop = hold(top, r.stop_std);
  hold_one_tick(link, 0);
  return r;
}

}  // namespace valverl
