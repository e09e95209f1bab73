#include <gtest/gtest.h>

#include "agents/guides/pi_guide.h"
#include "envs/valve_env.h"

namespace valverl {
namespace {

GuideContext context(const std::string& yaml, const std::string& valve = "valve1") {
  return {parse_yaml(yaml, "exp.yaml"), "exp.yaml", "guide", valve_spec(load_valve(valve))};
}

TEST(PiGuide, IsTheVelocityFormOfEquation1) {
  const PiGuide pi({-2.28, 1.83}, {0.0, 0.8});
  const Observation x{0.5, 0.62, 0.6, 0.3};
  EXPECT_NEAR(pi.control(x), 0.3 + 2.28 * 0.6 - 1.83 * 0.62 + (-2.28 + 1.83) * 0.5, 1e-12);
}

TEST(PiGuide, ClampsToTheControlRange) {
  const PiGuide pi({-2.28, 1.83}, {0.0, 0.6});
  EXPECT_DOUBLE_EQ(pi.control({0.0, 1.0, 1.0, 0.59}), 0.6);  // far above the reference: push
  EXPECT_DOUBLE_EQ(pi.control({1.0, 0.0, 0.0, 0.01}), 0.0);
}

// Anti-windup: the velocity form integrates from the applied (clamped) u_{t-1}, so after a
// long saturation the control leaves the bound on the first step the error changes sign.
TEST(PiGuide, DoesNotWindUpInSaturation) {
  EnvConfig c;
  c.valve = "valve1";
  c.episode_steps = 200;
  auto env = make_env(c, "test");
  const PiGuide pi({-2.28, 1.83}, env->control_range());
  Observation x = env->reset(0);
  // An unreachable reference below the stop keeps the PI saturated at the top of U.
  int saturated = 0;
  for (int t = 0; t < 60; ++t) {
    const double u = pi.control(
        {-0.2, x[valve_obs::kPreviousAngle], x[valve_obs::kAngle], x[valve_obs::kPreviousControl]});
    saturated += u == 0.8;
    x = env->step(u).observation;
  }
  EXPECT_GT(saturated, 10);
  // Now ask for the middle: the PI moves off the bound immediately.
  const double u = pi.control(
      {0.6, x[valve_obs::kPreviousAngle], x[valve_obs::kAngle], x[valve_obs::kPreviousControl]});
  EXPECT_LT(u, 0.8);
}

TEST(PiGuide, BatchEqualsScalar) {
  const PiGuide pi({-1.31, 1.01}, {0.0, 0.8});
  const float xs[12] = {0.5f, 0.4f, 0.45f, 0.2f, 0.1f, 0.9f, 0.8f, 0.7f, 0.9f, 0.1f, 0.2f, 0.0f};
  float out[3];
  pi.control_batch(xs, 3, 4, out);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(out[i], pi.control(Observation(xs + 4 * i, xs + 4 * i + 4)), 1e-6);
}

// supply_compensation: the increment over the observed supply (env.observe_supply), the same
// in batches; without the supply in the observation it is a ConfigError saying what to set.
TEST(PiGuide, SupplyCompensationDividesTheIncrementByTheSupply) {
  EnvConfig env;
  env.valve = "valve1_vehicle";
  env.observe_supply = true;
  const EnvSpec spec = valve_spec(load_valve("valve1_vehicle"), env);
  const auto plain = make_guide({parse_yaml("{type: pi}", "e.yaml"), "e.yaml", "guide", spec});
  const auto comp = make_guide(
      {parse_yaml("{type: pi, supply_compensation: true}", "e.yaml"), "e.yaml", "guide", spec});
  const Observation x{0.5, 0.62, 0.6, 0.3, 1.25};
  const double du = plain->control(x) - 0.3;
  EXPECT_NEAR(comp->control(x), 0.3 + du / 1.25, 1e-12);
  EXPECT_EQ(plain->control(x), plain->control({0.5, 0.62, 0.6, 0.3, 0.7}));  // supply unread
  const float xs[5] = {0.5f, 0.62f, 0.6f, 0.3f, 1.25f};
  float out = 0.0f;
  comp->control_batch(xs, 1, 5, &out);
  EXPECT_NEAR(out, comp->control(x), 1e-6);
  try {
    make_guide(context("{type: pi, supply_compensation: true}", "valve1_vehicle"));
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("observe_supply"), std::string::npos) << e.what();
  }
}

TEST(PiGuide, GainsFromPresetDesignOrManual) {
  auto preset = make_guide(context("{type: pi}", "valve2"));
  EXPECT_EQ(dynamic_cast<PiGuide&>(*preset).gains().r0, -1.31);
  auto manual = make_guide(context("{type: pi, gains: manual, r0: -1, r1: 0.5}"));
  EXPECT_EQ(dynamic_cast<PiGuide&>(*manual).gains().r1, 0.5);
  auto designed = make_guide(context("{type: pi, gains: design, rise_time_s: 0.8}"));
  const PiGains d = design_pi({0.78, -0.18, -0.23}, 1.0, 0.8, 0.05).gains;
  EXPECT_DOUBLE_EQ(dynamic_cast<PiGuide&>(*designed).gains().r0, d.r0);
}

// `gains: design` places the poles for the env's own sample time (eq. 1 is discrete).
TEST(PiGuide, DesignedGainsFollowTheEnvPeriod) {
  GuideContext ctx = context("{type: pi, gains: design, rise_time_s: 0.8}");
  ASSERT_EQ(ctx.spec.period_s, 0.05);
  const PiGains at_50ms = dynamic_cast<PiGuide&>(*make_guide(ctx)).gains();
  ctx.spec.period_s = 0.1;
  const PiGains at_100ms = dynamic_cast<PiGuide&>(*make_guide(ctx)).gains();
  const ArxModel m{0.78, -0.18, -0.23};  // valve 1's published model
  EXPECT_EQ(at_50ms.r0, design_pi(m, 1.0, 0.8, 0.05).gains.r0);
  EXPECT_EQ(at_100ms.r0, design_pi(m, 1.0, 0.8, 0.1).gains.r0);
  EXPECT_EQ(at_100ms.r1, design_pi(m, 1.0, 0.8, 0.1).gains.r1);
  EXPECT_NE(at_100ms.r0, at_50ms.r0);
}

TEST(GuideRegistry, UnknownNamesAndKeysAreClearErrors) {
  try {
    make_guide(context("{type: lqr}"));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(
        std::string(e.what()).find("exp.yaml: key 'guide.type': unknown guide 'lqr' (registered: "),
        std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("pi"), std::string::npos);
  }
  EXPECT_THROW(make_guide(context("{type: pi, gains: tuned}")), ConfigError);
  EXPECT_THROW(make_guide(context("{type: pi, r2: 1}")), ConfigError);
}

}  // namespace
}  // namespace valverl
