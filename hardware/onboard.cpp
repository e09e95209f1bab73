#include "hardware/onboard.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <limits>

namespace valverl {

namespace {

using Ms = std::chrono::milliseconds;

std::string port_of(SerialLink& link) { return "bench " + link.config().port; }

// Waits for the answer `type` to a request, at most `ms` (wall) from now.
proto::Frame answer(SerialLink& link, uint8_t type, int ms, const std::string& what) {
  proto::Frame f;
  const LinkStatus s = link.next_of_type(type, f, SerialLink::Clock::now() + Ms(ms));
  if (s != LinkStatus::kOk)
    throw BackendError(port_of(link) + ": no answer to " + what + " (" + link_status_name(s) + ")");
  return f;
}

// The task's own episodes on a backend that only records: the settle PWM and the references
// of each episode, exactly as evaluate() would meet them (references and start PWMs come from
// the task's reference stream, whatever the backend answers).
class DryValve : public ValveBackend {
 public:
  void begin_episode(Rng&) override {}
  ValveSample apply(double pwm, Rng&) override {
    last_pwm = pwm;
    ++applied;
    ValveSample s;
    s.angle = 1.0;
    return s;
  }
  void rest() override {}
  std::string describe() const override { return "dry"; }
  double last_pwm = 0.0;
  int applied = 0;
};

}  // namespace

UploadReport upload_model(SerialLink& link, const std::vector<uint8_t>& model) {
  const auto t0 = SerialLink::Clock::now();
  if (model.size() < policy::kHeaderSize + 2 || model.size() > 65535)
    throw BackendError(port_of(link) + ": not a model (" + std::to_string(model.size()) +
                       " bytes)");
  const uint16_t size = static_cast<uint16_t>(model.size());
  const uint16_t crc = proto::get_u16(model.data() + size - 2);
  // A page write blocks the board ~9 ms with interrupts off: answers take a little longer.
  const int wait_ms = link.config().sample_timeout_ms + 500;
  uint8_t seq;
  link.send_stop(seq);  // host mode: an upload is refused while the policy runs
  link.send_model_begin(size, crc);
  UploadReport r;
  auto check_ack = [&](uint16_t expect, const char* what) {
    proto::ModelAckPayload a;
    const proto::Frame f = answer(link, proto::kModelAck, wait_ms, what);
    if (proto::parse_model_ack(f, a) != proto::kOk || a.status != 0 || a.next != expect)
      throw BackendError(port_of(link) + ": the firmware refused the " + what + " (status " +
                         std::to_string(a.status) +
                         (a.status == 0xF0 ? ": this board's bootloader cannot write flash; "
                                             "write the model with avrdude (docs/bench.md)"
                                           : "") +
                         ", at byte " + std::to_string(a.next) + ")");
  };
  check_ack(0, "model upload");
  for (uint16_t at = 0; at < size;) {
    const uint8_t n = static_cast<uint8_t>(std::min<int>(proto::kChunkSize, size - at));
    const IoResult w = link.send_model_chunk(at, model.data() + at, n);
    if (w.status != LinkStatus::kOk)
      throw BackendError(port_of(link) + ": cannot send the model: " + w.describe());
    at = static_cast<uint16_t>(at + n);
    check_ack(at, "model chunk");
    ++r.chunks;
  }
  link.send_model_commit();
  proto::InfoPayload info;
  if (link.next_info(info, SerialLink::Clock::now() + Ms(wait_ms + 1000)) != LinkStatus::kOk)
    throw BackendError(port_of(link) + ": no answer to the model commit");
  r.info = info;
  r.seconds = std::chrono::duration<double>(SerialLink::Clock::now() - t0).count();
  if (info.model_status != policy::kModelOk || info.model_crc != crc)
    throw BackendError(port_of(link) +
                       ": the stored model does not check: " + describe_model(info));
  return r;
}

proto::PolicyOutPayload eval_on_board(SerialLink& link, const policy::Input& x) {
  proto::EvalPayload e{x.reference, x.previous_angle, x.angle, x.previous_control};
  const IoResult w = link.send_eval(e);
  if (w.status != LinkStatus::kOk)
    throw BackendError(port_of(link) + ": cannot send: " + w.describe());
  const proto::Frame f =
      answer(link, proto::kPolicyOut, link.config().sample_timeout_ms, "a policy evaluation");
  proto::PolicyOutPayload o;
  if (proto::parse_policy_out(f, o) != proto::kOk)
    throw BackendError(port_of(link) + ": a malformed policy answer");
  return o;
}

std::string describe_model(const proto::InfoPayload& i) {
  std::string fallback =
      i.pi_configured ? "the fallback PI runs on board" : "PWM 0 on board (no fallback PI)";
  if (i.model_status != policy::kModelOk)
    return fmt::format("model {}: {}", policy::status_name(i.model_status), fallback);
  const uint8_t kind = i.model_kind & ~policy::kAssuredKind;
  const bool assured = (i.model_kind & policy::kAssuredKind) != 0;
  return fmt::format("model ok ({}{}, CRC 0x{:04x}, id 0x{:04x}), last inference {} cycles",
                     kind == policy::kGuided ? "guided: PI-RL" : "span: TD3",
                     assured ? " with its decision module" : "", i.model_crc, i.model_id,
                     i.last_cycles);
}

// ---- on-board episodes -------------------------------------------------------------------

OnboardBench::OnboardBench(const HardwareConfig& config, const ValveParams& valve)
    : config_(config), valve_(valve), link_(std::make_unique<SerialLink>(config)) {
  info_ = link_->handshake();
  const uint16_t lo = proto::pwm_units(valve.control_min), hi = proto::pwm_units(valve.control_max);
  if ((info_.flags & proto::kFlagDefaults) || info_.pwm_min != lo || info_.pwm_max != hi)
    throw BackendError("bench " + config.port + ": the board's range [" +
                       std::to_string(proto::pwm_duty(info_.pwm_min)) + ", " +
                       std::to_string(proto::pwm_duty(info_.pwm_max)) + "] is not " + valve.name +
                       "'s: run `valverl board setup`");
  if (info_.period_ms == 0)
    throw BackendError("bench " + config.port +
                       ": the firmware reports a tick of 0 ms (its info frame's period_ms); it "
                       "cannot be the control period");
}

OnboardBench::~OnboardBench() {
  uint8_t seq;
  if (link_) link_->send_stop(seq);  // host mode, PWM 0
}

ReturnType OnboardBench::fail(const std::string& why) {
  uint8_t seq;
  const IoResult w = link_->send_stop(seq);
  error_ = "bench " + config_.port + ": " + why +
           (w.status == LinkStatus::kOk ? "; host mode, PWM 0 commanded"
                                        : "; the board rests after the reference timeout");
  return ReturnType::kError;
}

ReturnType OnboardBench::run_episode(double settle_pwm, int settle_steps,
                                     const std::vector<double>& refs, OnboardEpisode& out) {
  out = OnboardEpisode{};
  if (refs.empty()) return ReturnType::kOk;
  const auto timeout = [&] { return SerialLink::Clock::now() + Ms(config_.sample_timeout_ms); };
  uint8_t seq;
  AckWait w;
  // Each command waits for the sample acknowledging it before the next goes out, as the
  // host-run bench does: what the board does then follows its ticks, not the host's speed
  // (a stop and a settle PWM sent back to back reach the board wherever the host's
  // scheduling puts the second).
  auto stop = [&] {
    if (link_->send_stop(seq).status != LinkStatus::kOk) return false;
    w = link_->wait_ack(seq, timeout());
    return w.status == AckStatus::kAcked;
  };
  if (!stop())  // host mode (the last episode may have left the policy running)
    return fail("no sample acknowledging the stop before the episode");
  const uint16_t u_settle = proto::pwm_units(valve_.control_range().clamp(settle_pwm));
  for (int k = 0; k < std::max(1, settle_steps); ++k) {
    if (link_->send_pwm(u_settle, seq).status != LinkStatus::kOk) return fail("cannot send");
    w = link_->wait_ack(seq, timeout());
    if (w.status != AckStatus::kAcked) return fail("no sample while settling");
  }
  const uint32_t t0 = w.sample.tick;
  const int n = static_cast<int>(refs.size());
  auto ref_at = [&](int k) { return proto::angle_units(refs[std::min(k, n - 1)]); };
  const double period_ms = info_.period_ms;  // the board's tick, checked at the handshake
  const int ticks =
      std::max(1, static_cast<int>(std::lround(config_.reference_timeout_ms / period_ms)));
  proto::StartPayload st{ref_at(0), u_settle, static_cast<uint16_t>(std::min(ticks, 65535))};
  if (link_->send_start(st, {ref_at(1), t0 + 1}, seq).status != LinkStatus::kOk)
    return fail("cannot send the start");
  uint32_t expected = t0 + 1;
  for (int k = 0; k < n;) {
    w = link_->wait_ack(seq, timeout());
    if (w.status == AckStatus::kTimeout) return fail("no sample within the sample timeout");
    if (w.status != AckStatus::kAcked) return fail("serial link lost: " + w.io.describe());
    const proto::SamplePayload& s = w.sample;
    if ((s.mode & 3) != proto::kModeOnboard) return fail("the board left on-board mode");
    if (s.tick < expected) continue;
    if (s.tick > expected) {  // samples lost on the line: those steps are not logged
      out.missed += s.tick - expected;
      k += static_cast<int>(s.tick - expected);
      if (out.missed > static_cast<uint64_t>(config_.max_missed_samples))
        return fail(std::to_string(out.missed) + " samples missed this episode");
      if (k >= n) break;
    }
    out.onboard_flags |= s.mode & ~3;
    if (s.mode & proto::kOnboardPiActs) ++out.pi_ticks;
    StepRecord r;
    r.t = k + 1;
    r.time_s = (k + 1) * period_ms / 1000.0;
    r.reference = refs[k];
    r.angle = proto::angle_value(s.angle);
    r.control = proto::pwm_duty(s.last_control);
    r.applied_control = r.control;
    r.cost = std::abs(r.angle - r.reference);
    r.plate_angle = std::numeric_limits<double>::quiet_NaN();
    r.observed_angle = r.angle;
    out.steps.push_back(r);
    ++k;
    expected = s.tick + 1;
    if (k == n) break;  // the stop follows (a reference sent now would race it to the board)
    if (link_->send_reference({ref_at(k + 1), s.tick + 1}, seq).status != LinkStatus::kOk)
      return fail("cannot send a reference");
  }
  if (!stop()) return fail("no sample acknowledging the stop after the episode");
  return ReturnType::kOk;
}

EvalResult evaluate_onboard(OnboardBench& bench, const EnvConfig& env, const ValveParams& valve,
                            int episodes, uint64_t seed, RunLog* log, uint8_t* onboard_flags,
                            uint64_t* pi_ticks) {
  auto dry_backend = std::make_unique<DryValve>();
  DryValve& dry = *dry_backend;
  ValveEnv task(env, valve, std::move(dry_backend));
  EvalTally tally;
  for (int ep = 0; ep < episodes; ++ep) {
    dry.applied = 0;
    task.reset(ep == 0 ? std::optional<uint64_t>(seed) : std::nullopt);
    const double settle = dry.last_pwm;
    const int settle_steps = dry.applied;
    std::vector<double> refs;
    for (int k = 0; k < env.episode_steps; ++k) {
      refs.push_back(task.reference());
      task.step(0.0);
    }
    OnboardEpisode e;
    if (bench.run_episode(settle, settle_steps, refs, e) != ReturnType::kOk)
      throw BackendError(bench.error());
    if (onboard_flags) *onboard_flags |= e.onboard_flags;
    if (pi_ticks) *pi_ticks += e.pi_ticks;
    double ep_sq = 0.0, ep_cost = 0.0;
    for (const StepRecord& r : e.steps) {
      ep_sq += (r.angle - r.reference) * (r.angle - r.reference);
      ep_cost += r.cost;
      if (log) log->record_step(ep, r);
    }
    const int steps = static_cast<int>(e.steps.size());
    tally.add_episode(ep_sq, ep_cost, steps);
    if (log)
      log->end_episode({{"episode", double(ep)},
                        {"steps", double(steps)},
                        {"cost_sum", ep_cost},
                        {"mse", steps ? ep_sq / steps : 0.0},
                        {"l2", std::sqrt(ep_sq)},
                        {"missed", double(e.missed)}});
  }
  return tally.result();
}

}  // namespace valverl
