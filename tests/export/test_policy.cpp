// The policy on the board, on the host: the fixed-point format (CRC, shapes, range), the
// exporter's fidelity to the float policy, and on-board mode in the firmware's logic
// (upload, inference, references, the stale-reference rest, the fallbacks). The real firmware
// runs the same code in the emulator (tests/fil/onboard_test.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "export/policy_export.h"
#include "firmware/logic/firmware_core.h"
#include "firmware/logic/policy.h"
#include "tests/common/firmware_bench.h"

namespace valverl {
namespace {

using namespace proto;

// A 4x64x64x1 actor with random weights of a trained actor's size (no training needed here;
// the emulator tests use a trained run).
TrainedActor random_actor(policy::Kind kind, uint64_t seed) {  // no agent: float_control
  TrainedActor a;
  a.run_dir = "synthetic";
  a.kind = kind;
  a.agent_type = kind == policy::kSpan ? "td3" : "pirl";
  a.range = {0.0, 0.8};
  a.r0 = -2.28;
  a.r1 = 1.83;
  a.eta = 0.5;
  a.sizes = {4, 64, 64, 1};
  std::mt19937_64 gen(seed);
  for (size_t l = 0; l + 1 < a.sizes.size(); ++l) {
    std::normal_distribution<double> w(0.0, 1.0 / std::sqrt(a.sizes[l]));
    a.weight.emplace_back(a.sizes[l] * a.sizes[l + 1]);
    a.bias.emplace_back(a.sizes[l + 1]);
    for (double& v : a.weight.back()) v = w(gen);
    for (double& v : a.bias.back()) v = 0.1 * w(gen);
  }
  return a;
}

TEST(PolicyFormat, TanhTableIsTanh) {
  for (uint16_t i = 0; i < policy::kTanhEntries; ++i)
    EXPECT_EQ(policy::tanh_entry(i), std::lround(std::tanh(i / 32.0) * 32768)) << i;
  double worst = 0.0;
  for (int zq = -40000; zq <= 40000; zq += 7)
    worst = std::max(worst, std::abs(policy::tanh_q15(zq) / 32768.0 - std::tanh(zq / 4096.0)));
  std::printf("[ measured ] tanh table: max error %.2e\n", worst);
  EXPECT_LT(worst, 1.5e-4);
}

// Records of 16 bytes from the base address, each with its two's-complement checksum, then
// the end record (what avrdude reads for the model region at 0x8000).
TEST(PolicyFormat, IntelHexRecordsCarryAddressAndChecksum) {
  EXPECT_EQ(intel_hex({0x01, 0x02}, 0x8000), ":0280000001027B\n:00000001FF\n");
  std::vector<uint8_t> bytes(17, 0xFF);
  const std::string hex = intel_hex(bytes, 0x8000);
  EXPECT_EQ(hex.substr(0, 9), ":10800000");
  EXPECT_NE(hex.find("\n:01801000FF70\n"), std::string::npos) << hex;
  EXPECT_EQ(hex.substr(hex.size() - 12), ":00000001FF\n");
}

TEST(PolicyFormat, ExportIsCheckedByCrcShapeAndRange) {
  const ExportReport e = export_avr(random_actor(policy::kGuided, 1));
  policy::RamMem mem{e.model.data()};
  policy::Model md;
  const RangePayload range{0, 8000};
  ASSERT_EQ(policy::parse(mem, static_cast<uint16_t>(e.model.size()), range, md), policy::kModelOk);
  EXPECT_EQ(md.layers, 3);
  EXPECT_EQ(md.sizes[1], 64);
  EXPECT_EQ(md.total, e.model.size());
  EXPECT_EQ(e.parameters, 4545);
  EXPECT_EQ(policy::parse(mem, static_cast<uint16_t>(e.model.size()), RangePayload{0, 7000}, md),
            policy::kModelRangeMismatch);
  // Any flipped bit of the body is caught by the CRC.
  for (size_t at : {size_t{50}, size_t{1000}, e.model.size() / 2, e.model.size() - 3}) {
    std::vector<uint8_t> bad = e.model;
    bad[at] ^= 0x10;
    policy::RamMem b{bad.data()};
    EXPECT_EQ(policy::parse(b, static_cast<uint16_t>(bad.size()), range, md), policy::kModelBadCrc)
        << at;
  }
  std::vector<uint8_t> blank(e.model.size(), 0xFF);
  policy::RamMem b{blank.data()};
  EXPECT_EQ(policy::parse(b, static_cast<uint16_t>(blank.size()), range, md),
            policy::kModelMissing);
}

TEST(PolicyFormat, FixedPointFollowsTheFloatPolicy) {
  for (policy::Kind kind : {policy::kSpan, policy::kGuided}) {
    const TrainedActor a = random_actor(kind, 7);
    const ExportReport e = export_avr(a);
    std::printf("[ measured ] %s, random 64x64 weights: max |du| %.5f PWM over %d observations\n",
                a.describe().c_str(), e.max_control_error, e.calibration_points);
    EXPECT_LT(e.max_control_error, 0.01);
  }
}

// ---- on-board mode in the firmware's logic -----------------------------------------------

class OnboardCore : public ::testing::Test, protected testing::FirmwareBench {};

TEST_F(OnboardCore, UploadedModelRunsBitForBitAsOnTheHost) {
  boot();
  const ExportReport e = export_avr(random_actor(policy::kGuided, 3));
  upload(e.model);
  ASSERT_FALSE(hal.infos.empty());
  EXPECT_EQ(hal.infos.back().model_status, policy::kModelOk);
  EXPECT_EQ(hal.infos.back().model_crc, e.crc);
  EXPECT_EQ(hal.acks.size(), 1 + (e.model.size() + kChunkSize - 1) / kChunkSize);
  // One inference on a given observation: the board's answer is the host's integer one.
  const policy::Input x{30000, 52000, 50000, 2500};
  feed([&](uint8_t q, uint8_t* b) {
    return encode_eval(q, {x.reference, x.previous_angle, x.angle, x.previous_control}, b);
  });
  EXPECT_TRUE(hal.outs.empty());  // answered at the next tick, where on-board mode infers
  core.on_tick(8000, 0);
  ASSERT_EQ(hal.outs.size(), 1u);
  policy::RamMem mem{e.model.data()};
  policy::Model md;
  ASSERT_EQ(policy::parse(mem, static_cast<uint16_t>(e.model.size()), {0, 8000}, md),
            policy::kModelOk);
  policy::Scratch s;
  const policy::Output y = policy::run(mem, md, x, s);
  EXPECT_EQ(hal.outs[0].control, y.control);
  EXPECT_EQ(hal.outs[0].action, y.action);
  EXPECT_EQ(hal.outs[0].status, policy::kModelOk);
  // A board that boots with this flash checks it and keeps it.
  fw::FirmwareCore again(hal);
  fw::Settings st;
  st.range = {0, 8000};
  st.calibration = {14720, 1632};
  uint8_t ee[fw::kEepromSize];
  fw::encode_settings(st, ee);
  again.begin(ee, false);
  EXPECT_EQ(again.model_status(), policy::kModelOk);
  hal.flash[1234] ^= 1;
  again.begin(ee, false);
  EXPECT_EQ(again.model_status(), policy::kModelBadCrc);  // checked by CRC at boot
}

TEST_F(OnboardCore, RunsThePolicyEveryTickAndRestsOnAStaleReference) {
  boot();
  const ExportReport e = export_avr(random_actor(policy::kSpan, 4));
  upload(e.model);
  core.on_tick(raw(0.9), 0);
  feed([&](uint8_t q, uint8_t* b) { return encode_pwm(q, 3000, b); });
  core.on_tick(raw(0.8), 0);
  // Start: the control is computed at once from the last sample; the next reference is due
  // at the next tick.
  const uint32_t t0 = hal.samples.back().tick;
  feed([&](uint8_t q, uint8_t* b) {
    const uint8_t n = encode_start(q, {angle_units(0.5), 3000, 5}, b);
    return static_cast<uint8_t>(n + encode_reference(++seq, {angle_units(0.4), t0 + 1}, b + n));
  });
  EXPECT_EQ(core.mode(), kModeOnboard);
  EXPECT_EQ(core.reference(), angle_units(0.5));
  // PWM commands are refused in on-board mode: the policy drives the valve.
  const uint16_t before = core.pwm();
  feed([&](uint8_t q, uint8_t* b) { return encode_pwm(q, 7777, b); });
  EXPECT_EQ(core.pwm(), before);
  EXPECT_GE(core.decoder().errors(kErrMode), 1u);
  core.on_tick(raw(0.7), 0);
  const SamplePayload s = hal.samples.back();
  EXPECT_EQ(s.reference, angle_units(0.4));  // switched at its tick
  EXPECT_EQ(s.mode & 3, kModeOnboard);
  EXPECT_FALSE(s.mode & (kOnboardFallback | kOnboardStale));
  policy::RamMem mem{e.model.data()};
  policy::Model md;
  ASSERT_EQ(policy::parse(mem, static_cast<uint16_t>(e.model.size()), {0, 8000}, md),
            policy::kModelOk);
  policy::Scratch sc;
  const uint16_t a_prev = hal.samples[hal.samples.size() - 2].angle;
  const policy::Input x{angle_units(0.4), a_prev, s.angle, s.last_control};
  EXPECT_EQ(s.control, policy::run(mem, md, x, sc).control);
  EXPECT_EQ(core.pwm(), s.control);
  // No reference for 5 ticks: the valve keeps being controlled; after it, PWM 0 and the flag.
  for (int k = 0; k < 4; ++k) core.on_tick(raw(0.6), 0);
  EXPECT_FALSE(hal.samples.back().mode & kOnboardStale);
  core.on_tick(raw(0.6), 0);
  EXPECT_TRUE(hal.samples.back().mode & kOnboardStale);
  EXPECT_EQ(core.pwm(), 0);
  EXPECT_EQ(hal.pwm_writes.back(), 0);
  // A fresh reference resumes control from rest.
  feed([&](uint8_t q, uint8_t* b) { return encode_reference(q, {angle_units(0.3), 0}, b); });
  core.on_tick(raw(0.95), 0);
  EXPECT_FALSE(hal.samples.back().mode & kOnboardStale);
  EXPECT_EQ(hal.samples.back().reference, angle_units(0.3));
  // Stop: host mode, PWM 0.
  feed([&](uint8_t q, uint8_t* b) { return encode_stop(q, b); });
  EXPECT_EQ(core.mode(), kModeHost);
  EXPECT_EQ(core.pwm(), 0);
}

TEST_F(OnboardCore, WithoutAModelThePiRunsAndWithoutAPiPwmZero) {
  boot(/*with_pi=*/true);
  EXPECT_EQ(core.model_status(), policy::kModelMissing);
  core.on_tick(raw(0.9), 0);
  feed([&](uint8_t q, uint8_t* b) { return encode_start(q, {angle_units(0.5), 0, 20}, b); });
  core.on_tick(raw(0.9), 0);
  const SamplePayload s = hal.samples.back();
  EXPECT_TRUE(s.mode & kOnboardFallback);
  const policy::Input x{angle_units(0.5), hal.samples[hal.samples.size() - 2].angle, s.angle,
                        s.last_control};
  EXPECT_EQ(s.control, policy::pi_control(x, policy::quantise_pi(-2.28, 1.83), 0, 8000));
  EXPECT_GT(s.control, 0);
  feed([&](uint8_t q, uint8_t* b) { return encode_ping(q, b); });
  EXPECT_EQ(hal.infos.back().model_status, policy::kModelMissing);
  EXPECT_EQ(hal.infos.back().pi_configured, 1);

  testing::RecordingHal bare;
  fw::FirmwareCore none(bare);
  fw::Settings st;
  st.range = {0, 8000};
  st.calibration = {14720, 1632};
  uint8_t ee[fw::kEepromSize];
  fw::encode_settings(st, ee);
  none.begin(ee, false);
  uint8_t buf[kMaxFrame];
  const uint8_t n = encode_start(1, {angle_units(0.5), 0, 20}, buf);
  for (uint8_t i = 0; i < n; ++i) none.on_byte(buf[i]);
  none.on_tick(raw(0.9), 0);
  EXPECT_TRUE(bare.samples.back().mode & kOnboardNoController);
  EXPECT_EQ(bare.samples.back().control, 0);
  EXPECT_EQ(none.pwm(), 0);
}

}  // namespace
}  // namespace valverl
