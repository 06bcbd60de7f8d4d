// The second control law, controller.type = "payout_brake" (U = c_b dl/dt):
// its linear form against the quasi-static closed form, the nonlinear run
// against its linear form, sampled against continuous, and its refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "support/test_cases.hpp"
#include "tethersim/analysis/linearize.hpp"
#include "tethersim/control/law.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kBrakeGain = 10.0;  // V/(m/s)

/// The paper's Table 1 with the drum free and the brake law on it.
Case brake_case(std::vector<std::string> extra = {}, double t_end = 12.0) {
  std::vector<std::string> set{"drum.brake=false", "controller.enabled=true", "controller.type=payout_brake",
                               "controller.brake_gain=" + std::to_string(kBrakeGain)};
  set.insert(set.end(), extra.begin(), extra.end());
  return testing::table1_case(set, t_end);
}

/// The quasi-static brake: with the armature's current at its steady value
/// I = (U - K_e i omega)/r_a and U = c_b l', the drum's torque over R is a
/// tension c_eq l' with c_eq = eta i K_e (c_b R + K_e i)/(r_a R^2); the
/// relative motion then decays at c_eq (m1 + m2)/(m1 m2).
double quasi_static_rate(const Model& m) {
  const MotorParams& mo = m.motor;
  const double R = m.drum.radius, iKe = mo.reduction * mo.torque_constant;
  const double c_eq = mo.efficiency * iKe * (m.controller.brake_gain * R + iKe) / (mo.resistance * R * R);
  return c_eq * (m.platform.mass + m.target.mass) / (m.platform.mass * m.target.mass);
}

/// The slowest pole of the brake's loop closed around eq. 11 [1/s].
std::complex<double> slowest_pole(const Model& m) {
  const std::vector<LoopReport> loops = control_law("payout_brake").linear_loops(m, linear_plant(linear_model(m)));
  EXPECT_EQ(loops.size(), 1u);
  return loop_poles(loops.at(0).pole_sets.at(0).loop).front();
}

TEST(PayoutBrake, LinearFormsSlowPoleIsTheQuasiStaticDecay) {
  const Case c = brake_case();
  const std::complex<double> p = slowest_pole(c.model);
  const double lambda = quasi_static_rate(c.model);
  // The quasi-static reduction drops the tether's compliance, the drum's
  // inertia and the armature's lag: an error of the order of the ratio of
  // the slow pole to the next one, 0.14/22.7 = 0.6 %.
  constexpr double kQuasiStaticTol = 0.01;
  std::printf("slowest pole %.6g%+.3gj 1/s, quasi-static -%.6g 1/s\n", p.real(), p.imag(), lambda);
  EXPECT_EQ(p.imag(), 0.0);
  EXPECT_NEAR(-p.real(), lambda, kQuasiStaticTol * lambda);
}

/// Decay rate of |delta v| between t0 and t1 in a run [1/s].
double decay_rate(const RunResult& r, double t0, double t1) {
  auto at = [&](double t) {
    const auto it = std::lower_bound(r.series.time.begin(), r.series.time.end(), t - 1e-9);
    return std::abs(r.series.delta_v[static_cast<size_t>(it - r.series.time.begin())]);
  };
  return std::log(at(t0) / at(t1)) / (t1 - t0);
}

TEST(PayoutBrake, NonlinearRunDecaysAtItsLinearFormsRate) {
  // Without Coulomb friction the taut single spring is linear but for k =
  // EA/l, which the pay-out changes by < 10 % (150 to 164 m).
  const Case c = brake_case({"drum.coulomb_torque=0", "drum.roller_friction=0"});
  const RunResult r = simulate(c);
  ASSERT_EQ(r.end_reason, EndReason::TEnd);
  EXPECT_FALSE(r.metrics.first_slack_s.has_value()) << "the brake keeps the tether taut";
  const double measured = decay_rate(r, 2.0, 10.0);
  const double linear = -slowest_pole(c.model).real();
  // The slow pole moves with k only through the 0.6 % coupling above: 10 %
  // of k changes it by < 0.1 %.
  constexpr double kStiffnessDriftTol = 1e-3;
  std::printf("delta v decays at %.6g 1/s, linear form %.6g 1/s\n", measured, linear);
  EXPECT_NEAR(measured, linear, kStiffnessDriftTol * linear);
}

TEST(PayoutBrakeSampled, PaysOutAsTheContinuousLawAt1kHz) {
  const RunResult cont = simulate(brake_case());
  const RunResult samp = simulate(brake_case({"controller.sample_rate_hz=1000"}));
  ASSERT_EQ(samp.end_reason, EndReason::TEnd);
  // The encoder's backward difference and the hold lag the law by about
  // one period, 1 ms: 0.014 % of the slow mode's 7 s, and the faster modes'
  // share of the pay-out is 0.6 %.
  constexpr double kSamplingTol = 5e-3;
  const double lc = cont.metrics.deployed_length_final_m, ls = samp.metrics.deployed_length_final_m;
  std::printf("paid out %.6g m continuous, %.6g m sampled at 1 kHz\n", lc, ls);
  EXPECT_NEAR(ls, lc, kSamplingTol * lc);
  EXPECT_NEAR(samp.metrics.peak_tension_drum_N, cont.metrics.peak_tension_drum_N,
              kSamplingTol * cont.metrics.peak_tension_drum_N);
  // No tension reference: the law has none.
  EXPECT_TRUE(std::isnan(samp.series.tension_ref.back()));
}

TEST(PayoutBrakeSampled, At200HzTheBrakeIsStableOnlyBelowItsGainLimit) {
  // The zero-order-hold discretisation of eq. 11 with U_k = c_b (l_k -
  // l_(k-1))/T_s at 200 Hz has its largest eigenvalue at modulus 1.000
  // for c_b = 5 and 1.068, 1.25 for c_b = 7, 10 V/(m/s) (the drum's 1122
  // 1/s mode is above the 628 rad/s Nyquist rate, and the loop gain
  // c_b R/(i K_e) on it is 18 at c_b = 10); at 1 kHz c_b = 10 is stable.
  // The nonlinear runs follow it.
  const RunResult stable = simulate(brake_case({"controller.sample_rate_hz=200", "controller.brake_gain=5"}));
  const RunResult stable_cont = simulate(brake_case({"controller.brake_gain=5"}));
  EXPECT_NEAR(stable.metrics.deployed_length_final_m, stable_cont.metrics.deployed_length_final_m,
              5e-3 * stable_cont.metrics.deployed_length_final_m);
  const RunResult unstable = simulate(brake_case({"controller.sample_rate_hz=200"}));
  std::printf("200 Hz peak tension %.6g N at c_b = 5, %.6g N at c_b = 10\n", stable.metrics.peak_tension_drum_N,
              unstable.metrics.peak_tension_drum_N);
  EXPECT_GT(unstable.metrics.peak_tension_drum_N, 10.0 * stable.metrics.peak_tension_drum_N);
}

TEST(PayoutBrake, LinearizeReportsItsLoopOnly) {
  const nlohmann::json j = linearize_json(brake_case());
  EXPECT_TRUE(j.contains("brake_loop"));
  EXPECT_FALSE(j.contains("tension_loop"));
  EXPECT_EQ(j["controller"]["type"], "payout_brake");
  EXPECT_NE(linearize_text(j).find("pay-out brake poles (brake gain 10 V/(m/s)"), std::string::npos);
}

/// The message of the InputError a case gives.
std::string refusal(const std::vector<std::string>& set) {
  try {
    testing::table1_case(set);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ControlLaws, RefuseAnUnknownTypeAKeyOfAnotherLawAndAMissingGain) {
  EXPECT_NE(refusal({"controller.type=pid2"}).find("expected one of \"double_loop\", \"payout_brake\""),
            std::string::npos);
  const std::string other = refusal({"controller.type=payout_brake", "controller.brake_gain=1", "controller.kp=0.5"});
  EXPECT_NE(other.find("controller.kp"), std::string::npos) << other;
  EXPECT_NE(other.find("not of this case's \"payout_brake\""), std::string::npos) << other;
  EXPECT_NE(refusal({"controller.brake_gain=1"}).find("a key of controller.type = \"payout_brake\""),
            std::string::npos);
  EXPECT_NE(refusal({"drum.brake=false", "controller.enabled=true", "controller.type=payout_brake"})
                .find("needs a brake_gain > 0"),
            std::string::npos);
  // A law changed by an override leaves the file's keys of the old one
  // unused, out of the case.
  const Case b = parse_case(testing::table1_toml() + "[controller]\nkp = 0.5\n", "t.toml",
                            {"drum.brake=false", "controller.enabled=true", "controller.type=payout_brake",
                             "controller.brake_gain=1"});
  EXPECT_EQ(b.toml.find("kp"), std::string::npos);
  EXPECT_EQ(refusal({"controller.type=payout_brake", "controller.brake_gain=1", "controller.kp=0.5"}).empty(), false);
  EXPECT_EQ(control_law_names().front(), "double_loop");
  EXPECT_THROW(control_law("nope"), std::invalid_argument);
}

}  // namespace
}  // namespace tethersim
