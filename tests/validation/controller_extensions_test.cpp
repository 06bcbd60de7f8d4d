// The controller options beyond the paper's eq. 15-17 (docs/results.md, "Beyond the
// paper's controller"): each off by default, each checked against the
// algebra or the linear model that motivates it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>

#include "support/test_cases.hpp"
#include "tethersim/analysis/linearize.hpp"
#include "tethersim/analysis/statistics.hpp"
#include "tethersim/control/controller.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

Case fig4(const std::vector<std::string>& set = {}) {
  return read_case(testing::source_path("cases/paper_closed_loop.toml"), set);
}

/// The extended controller's inner loop at its design length (150 m), from
/// cases/paper_closed_loop_robust.toml.
const std::vector<std::string> kRetuned = {"controller.kp=0.1", "controller.ki=20"};

// Every option at 0 is the paper's controller, bit for bit: the shaper and
// the schedule are identities then.
TEST(ControllerExtensions, EveryOptionOffReproducesTheSampledFig4Exactly) {
  const std::vector<std::string> sampled = {"controller.sample_rate_hz=200", "simulation.t_end=10"};
  auto off = sampled;
  off.insert(off.end(), {"controller.tension_floor=0", "controller.reference_filter=0",
                         "controller.reference_rate_limit=0", "controller.schedule_length=0",
                         "controller.slack_threshold=0", "controller.hold_tension=0", "controller.hold_gain=1"});
  const RunResult a = simulate(fig4(sampled)), b = simulate(fig4(off));
  EXPECT_EQ(a.metrics.peak_tension_N, b.metrics.peak_tension_N);
  EXPECT_EQ(a.metrics.deployed_length_final_m, b.metrics.deployed_length_final_m);
  EXPECT_EQ(a.metrics.final_delta_v_mps, b.metrics.final_delta_v_mps);
  EXPECT_EQ(a.series.tension_ref, b.series.tension_ref);
  // And the reference is eq. 16 on the measured delta v at every sample
  // (TensionFloor... checks that negative values pass unclipped).
  const Case c = fig4(sampled);
  for (size_t i = 0; i < b.series.samples(); ++i)
    EXPECT_EQ(b.series.tension_ref[i], tension_reference(c.model, b.series.measured_delta_v[i])) << i;
}

TEST(ReferenceShaper, FilterIsTheBackwardEulerFirstOrderLagFromTheMeasuredTension) {
  ControllerParams c;
  c.reference_filter = 0.2;  // s
  const double Ts = 0.005, a = c.reference_filter / (c.reference_filter + Ts);
  ReferenceShaper s(c, Ts);
  // Starts from the measured 1 N, then a constant 40 N input: r_k = 40 - 39 a^k.
  double r = 0.0;
  for (int k = 1; k <= 200; ++k) {
    r = s.update(40.0, 1.0);
    EXPECT_NEAR(r, 40.0 - 39.0 * std::pow(a, k), 1e-12) << "sample " << k;  // rounding only
  }
}

TEST(ReferenceShaper, RateLimitBoundsEveryStepAndFloorHoldsTheMinimum) {
  ControllerParams c;
  c.reference_rate_limit = 100.0;  // N/s
  const double Ts = 0.005;
  ReferenceShaper s(c, Ts);
  // From the measured 0 N, a ramp at the limit (0.5 N per sample) to the 40 N asked.
  for (int k = 1; k <= 100; ++k) EXPECT_NEAR(s.update(40.0, 0.0), std::min(40.0, 100.0 * Ts * k), 1e-9) << k;
  EXPECT_NEAR(s.update(0.0, 0.0), 40.0 - 100.0 * Ts, 1e-9);  // and down at the same rate
  ControllerParams f;
  f.tension_floor = 2.0;
  ReferenceShaper floor(f, Ts);
  EXPECT_EQ(floor.update(-8.0, 0.0), 2.0);
  EXPECT_EQ(floor.update(5.0, 0.0), 5.0);
}

// m1 m2/(m1 + m2) d(delta v)/dt = K_m F - F_T: a floor above K_m F would
// close the bodies, so the case refuses it; at or below K_m F it holds the
// reference up while delta v still recovers.
TEST(ControllerExtensions, TensionFloorIsBoundedByKmFAndHoldsTheReference) {
  EXPECT_THROW(fig4({"controller.sample_rate_hz=200", "controller.tension_floor=0.1"}), InputError);  // F = 0
  // F = 42 N: K_m F = 100/2100 x 42 = 2 N. The target closes at 0.5 m/s, so
  // eq. 16 asks for 20 x (-0.5) + 2 = -8 N at the start.
  const std::vector<std::string> towing = {"controller.sample_rate_hz=200", "platform.thrust=42",
                                           "target.velocity=[0.5, 0, 0]", "simulation.t_end=5"};
  auto over = towing;
  over.push_back("controller.tension_floor=2.1");
  EXPECT_THROW(fig4(over), InputError);
  auto floored = towing;
  floored.push_back("controller.tension_floor=1.5");
  const RunResult paper = simulate(fig4(towing)), f = simulate(fig4(floored));
  const double paper_min = *std::min_element(paper.series.tension_ref.begin(), paper.series.tension_ref.end());
  const double floor_min = *std::min_element(f.series.tension_ref.begin(), f.series.tension_ref.end());
  EXPECT_LT(paper_min, 0.0);
  EXPECT_GE(floor_min, 1.5);
  // The closing speed still falls: K_m F - F_T >= 0.5 N opens the bodies.
  EXPECT_LT(std::abs(f.metrics.final_delta_v_mps), 0.5);
}

/// Closed tension-loop poles of the linear model (eq. 11) at deployed length
/// l with the gains the sampled controller uses there.
std::vector<std::complex<double>> poles_at(double l, bool scheduled) {
  std::vector<std::string> set = kRetuned;
  set.insert(set.end(), {"controller.sample_rate_hz=200", "tether.length_total=6000",
                         "tether.deployed_length=" + std::to_string(l),
                         "platform.position=[" + std::to_string(l) + ", 0, 0]"});
  if (scheduled) set.push_back("controller.schedule_length=150");
  const Case c = fig4(set);
  const PidGains g = scheduled_gains(c.model, l);
  return tension_loop_poles(linear_model(c.model), LoopGains{g.kp, g.ki, g.kd, c.model.controller.derivative_filter});
}

// The band, from the design point (150 m: -23, -59 +- 145j, -7700 1/s):
// every pole but two has real part <= -20 1/s and damping >= 0.35. The two
// left out: the free relative motion (0: the outer loop is open) and the
// tether's own Kelvin relaxation -k/c (-8.1 1/s at 5 km), which is a pole of
// the strain whatever the drum does. With fixed gains the slowest pair
// falls to -10.9 +- 4.2j at 5 km.
bool in_band(const std::vector<std::complex<double>>& p, double l, std::string* why) {
  const double k = 62.0e9 * 3.14159265358979323846 * 0.0005 * 0.0005 / l, c = 1.2;  // EA/l, the case's damping
  constexpr double kMaxReal = -20.0;      // [1/s]
  constexpr double kMinDamping = 0.35;    // [-]
  constexpr double kKelvinRelTol = 0.05;  // the pole within 5 % of -k/c
  for (const auto& z : p) {
    if (std::abs(z) < 1e-6) continue;  // the open outer loop's integrator
    if (std::abs(z.imag()) < 1e-9 && std::abs(z.real() + k / c) < kKelvinRelTol * k / c) continue;
    const double zeta = -z.real() / std::abs(z);
    if (z.real() > kMaxReal || zeta < kMinDamping) {
      *why = "pole " + std::to_string(z.real()) + (z.imag() >= 0 ? "+" : "") + std::to_string(z.imag()) + "j at " +
             std::to_string(l) + " m";
      return false;
    }
  }
  return true;
}

TEST(GainSchedule, KeepsTheTensionLoopPolesInTheirBandFrom150mTo5km) {
  for (double l : {150.0, 300.0, 500.0, 1000.0, 1500.0, 3000.0, 5000.0}) {
    std::string why;
    EXPECT_TRUE(in_band(poles_at(l, true), l, &why)) << "scheduled: " << why;
  }
  std::string why;
  EXPECT_FALSE(in_band(poles_at(5000.0, false), 5000.0, &why)) << "fixed gains should leave the band at 5 km";
  // The schedule is the case's gains times l / schedule_length.
  const Case c = fig4({"controller.sample_rate_hz=200", "controller.schedule_length=150"});
  const PidGains g = scheduled_gains(c.model, 450.0);
  EXPECT_DOUBLE_EQ(g.kp, 3.0 * c.model.controller.kp);
  EXPECT_DOUBLE_EQ(g.ki, 3.0 * c.model.controller.ki);
}

// The wave a massive tether carries (N = 50, paper Fig. 4 at 200 Hz): with the
// paper's step of the reference the target end peaks at 1.7 times the drum
// end; the reference low-passed at tau = 0.2 s rises at most 200 N/s, four
// wave round trips (2 L / c = 46 ms) per rise time, and the two ends agree.
TEST(ReferenceFilter, BoundsTheTargetEndPeakOfTheN50Fig4Case) {
  constexpr double kStatedFactor = 1.1;  // target-end peak / drum-end peak, the README's bound
  const std::vector<std::string> n50 = {"controller.sample_rate_hz=200", "tether.segments=50", "simulation.t_end=3"};
  auto shaped = n50;
  shaped.push_back("controller.reference_filter=0.2");
  const RunResult paper = simulate(fig4(n50)), f = simulate(fig4(shaped));
  EXPECT_GT(paper.metrics.peak_tension_target_N, 1.5 * paper.metrics.peak_tension_drum_N) << "the limitation";
  EXPECT_LE(f.metrics.peak_tension_target_N, kStatedFactor * f.metrics.peak_tension_drum_N);
  EXPECT_LT(f.metrics.peak_tension_target_N, paper.metrics.peak_tension_target_N);
}

// The README's noisy, biased 200 Hz case, which pays out all 150 m with the
// paper's gains: the retuned inner loop keeps the pay-out near Fig. 4's
// 9.5 m without the slack guard (the noise reaches the tether through a
// slower loop, so the slack periods that wind the integral do not occur).
TEST(ControllerExtensions, RetunedLoopKeepsTheTetherInTheNoisyBiasedCase) {
  std::vector<std::string> set = {"controller.sample_rate_hz=200", "sensors.tension_noise_std=0.5",
                                  "sensors.delta_v_noise_std=0.01", "sensors.tension_bias=0.2"};
  set.insert(set.end(), kRetuned.begin(), kRetuned.end());
  const RunResult r = simulate(fig4(set));
  for (const Event& e : r.events) EXPECT_NE(e.kind, EventKind::TetherEnd);
  // The bound of SlackGuard.ASlackPeriodNoLongerWindsTheIntegral (Fig. 4's
  // 9.5 m plus half again for the noise and the bias); 11.3 m measured.
  EXPECT_LT(r.metrics.deployed_length_final_m, 15.0);
}

TEST(ControllerExtensions, OptionsNeedSampledControl) {
  for (const char* key : {"controller.tension_floor=1", "controller.reference_filter=0.2",
                          "controller.reference_rate_limit=100", "controller.schedule_length=150",
                          "controller.hold_tension=10"}) {
    try {
      fig4({"platform.thrust=100", key});
      ADD_FAILURE() << key << " accepted with continuous control";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("sampled control"), std::string::npos) << e.what();
    }
  }
}

TEST(HoldPhase, BeginsOnceTheReferenceHasRisenAboveItsTensionAndFallenBackBelow) {
  ControllerParams c;
  c.hold_tension = 10.0;  // N
  c.hold_gain = 0.2;
  HoldPhase h(c);
  EXPECT_EQ(h.update(0.0), 1.0);  // the capture's rise from 0 N is no hold
  EXPECT_EQ(h.update(5.0), 1.0);
  EXPECT_EQ(h.update(40.0), 1.0);
  EXPECT_FALSE(h.began());
  EXPECT_EQ(h.update(9.0), 0.2);
  EXPECT_TRUE(h.began());
  EXPECT_EQ(h.update(30.0), 0.2);  // and lasts, whatever the reference does
  EXPECT_FALSE(h.began());
  ControllerParams off;
  HoldPhase none(off);
  for (double r : {0.0, 40.0, 1.0}) EXPECT_EQ(none.update(r), 1.0);
  EXPECT_THROW(fig4({"controller.sample_rate_hz=200", "controller.hold_gain=0.2"}), InputError);
  EXPECT_THROW(fig4({"controller.sample_rate_hz=200", "controller.hold_tension=10", "controller.hold_gain=0"}),
               InputError);
}

/// The drum-end tension of `noisy` less that of the same run without
/// sensor noise, over [t0, t1): the noise's own response, with the
/// capture's decay taken out exactly.
double noise_response_std(const RunResult& noisy, const RunResult& clean, double t0, double t1) {
  std::vector<double> d;
  for (size_t i = 0; i < noisy.series.samples(); ++i)
    if (noisy.series.time[i] >= t0 && noisy.series.time[i] < t1)
      d.push_back(noisy.series.tension_drum[i] - clean.series.tension_drum[i]);
  return summarize(d).std;
}

// The hold phase's linear-model argument (docs/results.md, "Beyond the paper's
// controller"): the noise on the measured tension reaches the tether as
// tension_noise_gain of it, 0.269 with the retuned gains and 0.114 with
// them x 0.2, so the hold phase cuts the tether's jitter by 0.42, and eq. 17's
// decay stays within 4 % of lambda (-0.212 against -0.219 1/s). The
// simulated sampled loop (single spring, Fig. 4 capture at 200 Hz, roller
// noise only) agrees. The tolerance: the standard deviation is estimated
// from about 60 correlation times of the slow pole (1/4.97 s over 12 s), a
// sampling error of 1/sqrt(2 x 60) = 9 %, and the continuous loop stands for
// the sampled one; 2.5 sampling errors.
TEST(HoldPhase, CutsTheNoiseReachingTheTetherAsTheLinearModelPredicts) {
  constexpr double kRelTol = 0.25;
  constexpr double kRollerNoise = 0.5;  // N on F_N; the wrap angle pi halves it on F_T (eq. 18)
  std::vector<std::string> clean = kRetuned;
  clean.insert(clean.end(), {"controller.sample_rate_hz=200", "controller.hold_tension=10", "controller.hold_gain=0.2",
                             "simulation.t_end=20", "simulation.output_dt=0.005"});
  auto noisy = clean;
  noisy.push_back("sensors.tension_noise_std=" + std::to_string(kRollerNoise));
  auto fixed = noisy, fixed_clean = clean;
  fixed.push_back("controller.hold_tension=0");
  fixed.push_back("controller.hold_gain=1");
  fixed_clean.push_back("controller.hold_tension=0");
  fixed_clean.push_back("controller.hold_gain=1");
  const Case c = fig4(noisy);
  const RunResult hn = simulate(c), hc = simulate(fig4(clean)), fn = simulate(fig4(fixed)),
                  fc = simulate(fig4(fixed_clean));
  const double sigma = kRollerNoise / (2.0 * std::sin(0.5 * c.model.sensors.tension_wrap_angle));

  const LinearModel lm = linear_model(c.model);
  const ControllerParams& cp = c.model.controller;
  const LoopGains design{cp.kp, cp.ki, cp.kd, cp.derivative_filter, cp.outer_gain};
  const PidGains h = PidGains{cp.kp, cp.ki, cp.kd}.scaled(cp.hold_gain);
  const LoopGains hold{h.kp, h.ki, h.kd, cp.derivative_filter, cp.outer_gain};
  const double g_design = tension_noise_gain(lm, design, 1.0 / cp.sample_rate_hz);
  const double g_hold = tension_noise_gain(lm, hold, 1.0 / cp.sample_rate_hz);
  EXPECT_LT(g_hold, 0.5 * g_design);

  // The phase began when the reference fell back below 10 N (at about 6.6 s).
  double t_hold = 0.0;
  for (size_t i = 1; i < hc.series.samples() && t_hold == 0.0; ++i)
    if (hc.series.tension_ref[i] < 10.0 && hc.series.tension_ref[i - 1] >= 10.0) t_hold = hc.series.time[i];
  ASSERT_GT(t_hold, 3.0);
  ASSERT_LT(t_hold, 10.0);
  const double t0 = t_hold + 1.0, t1 = 20.0;
  EXPECT_NEAR(noise_response_std(hn, hc, t0, t1) / sigma, g_hold, kRelTol * g_hold);
  EXPECT_NEAR(noise_response_std(fn, fc, t0, t1) / sigma, g_design, kRelTol * g_design);

  // Bumpless: at the switch the held voltage keeps its integral share; the
  // proportional share steps by (0.2 - 1) kp e, zero without noise. A step
  // of the held voltage there is no larger than the samples' around it.
  double step_at = 0.0, step_near = 0.0;
  for (size_t i = 1; i < hc.series.samples(); ++i) {
    const double dt = hc.series.time[i] - t_hold, du = std::abs(hc.series.motor_voltage[i] - hc.series.motor_voltage[i - 1]);
    if (std::abs(dt) < 0.011) step_at = std::max(step_at, du);
    else if (std::abs(dt) < 0.5) step_near = std::max(step_near, du);
  }
  EXPECT_LE(step_at, 2.0 * step_near) << "the hold phase's switch is not bumpless";
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

// cases/paper_closed_loop_robust.toml on the nominal Fig. 4 capture (ideal
// sensors) against the paper's controller under the same 12 V and 200 Hz:
// not worse on peak tension, paid-out length and settling time, each within
// the 10 % the README's campaign section states, and no slack.
TEST(RobustCase, NotWorseThanThePapersControllerOnTheNominalCapture) {
  constexpr double kNotWorse = 1.10;
  const RunResult paper = simulate(read_case(testing::source_path("cases/paper_closed_loop.toml"),
                                             {"controller.sample_rate_hz=200", "motor.voltage_limit=12"}));
  const RunResult robust = simulate(read_case(testing::source_path("cases/paper_closed_loop_robust.toml")));
  EXPECT_LE(robust.metrics.peak_tension_N, kNotWorse * paper.metrics.peak_tension_N);
  EXPECT_LE(robust.metrics.deployed_length_final_m, kNotWorse * paper.metrics.deployed_length_final_m);
  ASSERT_TRUE(robust.metrics.settling_time_s && paper.metrics.settling_time_s);
  EXPECT_LE(*robust.metrics.settling_time_s, kNotWorse * *paper.metrics.settling_time_s);
  EXPECT_FALSE(robust.metrics.first_slack_s);
}

}  // namespace
}  // namespace tethersim
