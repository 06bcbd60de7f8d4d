// The sampled-data PID: proportional, integral, filtered derivative,
// saturation and back-calculation anti-windup; and the outer loop of eq. 16.
#include "tethersim/control/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/test_cases.hpp"

namespace tethersim {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Arithmetic of a few operations: exact to rounding.
constexpr double kRounding = 1e-12;

ControllerParams gains(double kp, double ki, double kd, double tau = 0.01) {
  ControllerParams c;
  c.enabled = true;
  c.kp = kp;
  c.ki = ki;
  c.kd = kd;
  c.derivative_filter = tau;
  return c;
}

TEST(DiscretePid, ProportionalAndIntegralForwardEuler) {
  DiscretePid pid(gains(0.5, 100.0, 0.0), kInf, 0.005);
  // u_k = kp e + ki z_k, z_{k+1} = z_k + Ts e
  EXPECT_NEAR(pid.update(2.0), 1.0, kRounding);             // z_0 = 0
  EXPECT_NEAR(pid.update(2.0), 1.0 + 100.0 * 0.01, kRounding);  // z_1 = 0.01
  EXPECT_NEAR(pid.integral(), 0.02, kRounding);
}

TEST(DiscretePid, FilteredDerivativeHasNoKickAndDecays) {
  const double Ts = 0.001, tau = 0.01, kd = 2.0;
  DiscretePid pid(gains(0.0, 0.0, kd, tau), kInf, Ts);
  EXPECT_NEAR(pid.update(1.0), 0.0, kRounding);  // first sample: no derivative kick
  // A unit step in e: backward-Euler filter d = (tau d + de)/(tau + Ts).
  const double d1 = 1.0 / (tau + Ts);
  EXPECT_NEAR(pid.update(2.0), kd * d1, kRounding);
  const double d2 = tau * d1 / (tau + Ts);
  EXPECT_NEAR(pid.update(2.0), kd * d2, kRounding);
}

TEST(DiscretePid, SaturatesAndAntiWindupLimitsTheIntegral) {
  ControllerParams c = gains(0.5, 100.0, 0.0);
  DiscretePid with(c, 12.0, 0.005);
  c.anti_windup = false;
  DiscretePid without(c, 12.0, 0.005);
  for (int k = 0; k < 2000; ++k) {
    EXPECT_LE(std::abs(with.update(40.0)), 12.0);
    EXPECT_LE(std::abs(without.update(40.0)), 12.0);
  }
  // Without anti-windup the integral grows as Ts e k; with it, it settles
  // where U_cmd - U_max = ki T_t e (back-calculation equilibrium).
  EXPECT_NEAR(without.integral(), 2000 * 0.005 * 40.0, 1e-9);
  const double Tt = c.tracking_time();
  const double z_eq = (12.0 + 100.0 * Tt * 40.0 - 0.5 * 40.0) / 100.0;
  EXPECT_NEAR(with.integral(), z_eq, 1e-6);
  // After the error reverses, the wound-up loop stays saturated far longer.
  int with_steps = 0, without_steps = 0;
  while (with.update(-1.0) >= 12.0) ++with_steps;
  while (without.update(-1.0) >= 12.0) ++without_steps;
  EXPECT_LT(with_steps, 10);
  EXPECT_GT(without_steps, 1000);
}

TEST(DiscretePid, SlackGuardHoldsTheIntegralWithHysteresis) {
  ControllerParams c = gains(0.5, 100.0, 0.0);
  c.slack_threshold = 1.0;
  c.slack_hysteresis = 0.5;
  DiscretePid pid(c, kInf, 0.005);
  pid.update(2.0, 3.0);  // taut: z = 0.01
  EXPECT_NEAR(pid.integral(), 0.01, kRounding);
  pid.update(2.0, 0.9);  // below the threshold: held
  pid.update(2.0, 1.2);  // inside the hysteresis band: still held
  EXPECT_TRUE(pid.slack_held());
  EXPECT_NEAR(pid.integral(), 0.01, kRounding);
  EXPECT_NEAR(pid.update(2.0, 1.2), 1.0 + 100.0 * 0.01, kRounding);  // the proportional path still acts
  pid.update(2.0, 1.6);  // above threshold + hysteresis: integrates again
  EXPECT_FALSE(pid.slack_held());
  EXPECT_NEAR(pid.integral(), 0.02, kRounding);
  // Off (threshold 0): the paper's PID, whatever the measured tension.
  DiscretePid paper(gains(0.5, 100.0, 0.0), kInf, 0.005);
  paper.update(2.0, -5.0);
  EXPECT_NEAR(paper.integral(), 0.01, kRounding);
}

TEST(OuterLoop, TensionReferenceOfEquation16) {
  Case c = testing::table1_case({"controller.enabled=true", "controller.outer_gain=20", "controller.kp=1",
                                 "platform.thrust=10", "drum.brake=false"});
  // K_m = m2/(m1 + m2) = 100/2100
  EXPECT_NEAR(tension_reference(c.model, 2.0), 40.0 + 10.0 * 100.0 / 2100.0, kRounding);
  c.model.platform.fixed = true;  // infinite m1: K_m = 0
  EXPECT_NEAR(tension_reference(c.model, 2.0), 40.0, kRounding);
}

}  // namespace
}  // namespace tethersim
