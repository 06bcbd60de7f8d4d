// drum.coulomb_model = "stick_slip": eq. 7's sgn(omega) exact, the drum held
// by its Coulomb friction while the other torques on it are within the
// friction's reach, and released by an event when they exceed it.
// - A stuck drum is released at the instant the analytical tension of a
//   damped spring-mass reaches tau_f / R, and does not turn before it.
// - In the realistic sample (noise, 12 V, sampled at 200 Hz), every record
//   of a stuck drum has omega = 0 and a drive torque within the friction.
// - A slide that starts at rest is not stopped by the integration error.
// - With the slack guard the lumped sample converges at rtol 1e-5.
// - The realistic sample's cost (README, "The realistic sample") and the
//   quantities that converge, against a run at rtol 1e-10.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr const char* kStickSlip = "drum.coulomb_model=\"stick_slip\"";

/// First time of an event of kind k, or NaN.
double first_event(const RunResult& r, EventKind k) {
  for (const Event& e : r.events)
    if (e.kind == k) return e.time;
  return std::nan("");
}

TEST(StickSlip, AStuckDrumSlidesWhenTheTensionReachesTheFrictionAndNotBefore) {
  // Fixed platform, controller off (terminals shorted: I stays 0 while the
  // drum is stuck), the paper's single spring: the target leaves at 0.1 m/s
  // and m x'' = -k x - c x' on the stretch x, with T = k x + c x' (eq. 9).
  // T(0) = c v0 = 0.12 N is below tau_f / R = 0.377 N: the drum starts stuck.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {kStickSlip, "controller.enabled=false", "platform.fixed=true",
                            "target.velocity=[-0.1, 0, 0]", "simulation.t_end=0.05", "simulation.output_dt=1e-4",
                            "simulation.rtol=1e-10", "simulation.atol=1e-12"});
  const RunResult r = simulate(c, RunOptions{});
  const Model& m = c.model;
  const double k = m.tether.youngs_modulus * M_PI * m.tether.radius * m.tether.radius / m.tether.deployed_length;
  const double cd = m.tether.damping, M = m.target.mass, v0 = 0.1;
  const double tf = m.drum.coulomb_torque + m.drum.radius * m.drum.roller_friction;
  const double a = cd / (2.0 * M), wd = std::sqrt(k / M - a * a);
  auto tension = [&](double t) {
    const double x = v0 / wd * std::exp(-a * t) * std::sin(wd * t);
    const double xd = v0 * std::exp(-a * t) * (std::cos(wd * t) - a / wd * std::sin(wd * t));
    return k * x + cd * xd;
  };
  ASSERT_LT(tension(0.0) * m.drum.radius, tf);
  double lo = 0.0, hi = 0.5 * M_PI / wd;  // T rises monotonically over the first quarter period
  for (int i = 0; i < 200; ++i) (tension(0.5 * (lo + hi)) * m.drum.radius < tf ? lo : hi) = 0.5 * (lo + hi);
  const double t_slide = first_event(r, EventKind::DrumSliding);
  // IDA places the root to ~1e-13 s; rtol 1e-10 on T (dT/dt = k v0 = 32 N/s
  // there) moves it by ~1e-12 s. 1e-9 s leaves a thousandfold margin.
  constexpr double kEventTimeTol = 1e-9;  // [s]
  EXPECT_NEAR(t_slide, lo, kEventTimeTol);
  EXPECT_TRUE(std::isnan(first_event(r, EventKind::DrumStuck)));  // it does not stop again within 50 ms
  const TimeSeries& s = r.series;
  ASSERT_GT(s.time.size(), 10u);
  for (size_t i = 0; i < s.time.size() && s.time[i] < t_slide; ++i) {
    EXPECT_EQ(s.drum_rate[i], 0.0) << "t = " << s.time[i];
    EXPECT_EQ(s.drum_angle[i], s.drum_angle[0]) << "t = " << s.time[i];
  }
  EXPECT_LT(s.drum_rate.back(), 0.0);  // paying out
}

/// The realistic sample of the README at N = 1: 200 Hz, 12 V, 0.2 N and
/// 0.01 m/s noise, 30 s, under stick-slip.
std::vector<std::string> realistic(std::vector<std::string> more) {
  std::vector<std::string> set{kStickSlip,
                               "controller.sample_rate_hz=200",
                               "motor.voltage_limit=12",
                               "sensors.tension_noise_std=0.2",
                               "sensors.delta_v_noise_std=0.01",
                               "simulation.t_end=30"};
  set.insert(set.end(), more.begin(), more.end());
  return set;
}

TEST(StickSlip, AStuckDrumDoesNotTurnAndItsTorqueStaysWithinTheFriction) {
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"), realistic({}));
  const RunResult r = simulate(c, RunOptions{});
  const Model& m = c.model;
  const double tf = m.drum.coulomb_torque + m.drum.radius * m.drum.roller_friction;
  const double eiK = m.motor.efficiency * m.motor.reduction * m.motor.torque_constant;
  // Intervals [stuck, next sliding) from the events.
  std::vector<std::pair<double, double>> stuck;
  for (const Event& e : r.events) {
    if (e.kind == EventKind::DrumStuck) stuck.push_back({e.time, c.solver.t_end});
    if (e.kind == EventKind::DrumSliding && !stuck.empty() && stuck.back().second == c.solver.t_end)
      stuck.back().second = e.time;
  }
  // The end game sticks and slides hundreds of times (about 320 times here).
  ASSERT_GT(stuck.size(), 100u);
  const TimeSeries& s = r.series;
  size_t checked = 0, j = 0;
  // The records are IDA's interpolant; the root that releases the drum is
  // found on it to IDA's root tolerance, so a record just before a release
  // may exceed tau_f by what IDA's rtol (1e-8) allows on the torque.
  constexpr double kTorqueTol = 1e-6;  // relative to tau_f
  for (size_t i = 0; i < s.time.size(); ++i) {
    while (j < stuck.size() && stuck[j].second <= s.time[i]) ++j;
    if (j == stuck.size()) break;
    if (!(s.time[i] > stuck[j].first && s.time[i] < stuck[j].second)) continue;
    EXPECT_EQ(s.drum_rate[i], 0.0) << "t = " << s.time[i];
    const double drive = eiK * s.motor_current[i] - m.drum.radius * s.tension_drum[i];
    EXPECT_LE(std::abs(drive), tf * (1.0 + kTorqueTol)) << "t = " << s.time[i];
    ++checked;
  }
  EXPECT_GT(checked, 100u);
}

TEST(StickSlip, TheRealisticSampleTakesAboutTenStepsPerHoldWithItsConvergedAnswers) {
  const std::string path = testing::source_path("cases/paper_closed_loop.toml");
  RunOptions opt;
  opt.store_series = false;
  const Case c = read_case(path, realistic({}));
  const RunResult fast = simulate(c, opt);
  const RunResult ref = simulate(read_case(path, realistic({"simulation.rtol=1e-10"})), opt);
  // The peak tension and the first slack converge; the paid-out length and
  // the final delta v after the slack end game do not (README, "What a
  // sample can report after its first slack"). 1e-4 relative is the issue's
  // bound for runs without slack; measured 6e-6 and 7e-7.
  constexpr double kConvergedRelTol = 1e-4;
  EXPECT_NEAR(fast.metrics.peak_tension_N, ref.metrics.peak_tension_N, kConvergedRelTol * ref.metrics.peak_tension_N);
  ASSERT_TRUE(fast.metrics.first_slack_s && ref.metrics.first_slack_s);
  EXPECT_NEAR(*fast.metrics.first_slack_s, *ref.metrics.first_slack_s, kConvergedRelTol * *ref.metrics.first_slack_s);
  // The smooth model takes 42 steps per hold on this sample, stick-slip 10.9
  // (the goal is 10): 12 guards the gain.
  constexpr double kMaxStepsPerHold = 12.0;
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  EXPECT_LE(static_cast<double>(fast.counters.steps) / holds, kMaxStepsPerHold);
}

TEST(StickSlip, WithTheSlackGuardTheLumpedSampleConvergesAtALooseToleranceInTenStepsPerHold) {
  // Without the guard the end game after the first slack is not a function
  // of the case that any tolerance converges (docs/results.md, "The whole
  // run's peak is an end-game quantity too"). With it (the integral held
  // while the measured tension is below 0.75 N, 3 sigma of the 0.2 N noise
  // plus a margin) the N = 10 sample's answers at rtol 1e-5 stay within the
  // issue's 1e-3 of rtol 1e-10 (measured 7.7e-5 at most, final delta v), in
  // 9.2 IDA steps per hold (29.8 at the case's rtol 1e-8).
  RunOptions opt;
  opt.store_series = false;
  const std::string path = testing::source_path("cases/paper_closed_loop.toml");
  const std::vector<std::string> guarded{"tether.segments=10", "simulation.hold_beads=2",
                                         "controller.slack_threshold=0.75", "controller.slack_hysteresis=0.25"};
  auto with = [&](std::vector<std::string> more) {
    more.insert(more.begin(), guarded.begin(), guarded.end());
    return read_case(path, realistic(more));
  };
  const Case c = with({"simulation.rtol=1e-5", "simulation.atol=1e-6"});
  const RunResult fast = simulate(c, opt);
  const RunResult ref = simulate(with({"simulation.rtol=1e-10", "simulation.atol=1e-11"}), opt);
  constexpr double kAnswerRelTol = 1e-3;  // the bound for runs with slack
  auto near = [&](double a, double b, const char* what) {
    EXPECT_NEAR(a, b, kAnswerRelTol * std::abs(b)) << what;
  };
  near(fast.metrics.peak_tension_N, ref.metrics.peak_tension_N, "peak tension");
  near(fast.metrics.peak_tension_target_N, ref.metrics.peak_tension_target_N, "target-end peak");
  near(fast.metrics.deployed_length_final_m, ref.metrics.deployed_length_final_m, "paid out");
  near(fast.metrics.final_delta_v_mps, ref.metrics.final_delta_v_mps, "final delta v");
  ASSERT_EQ(fast.metrics.first_slack_s.has_value(), ref.metrics.first_slack_s.has_value());
  if (ref.metrics.first_slack_s) near(*fast.metrics.first_slack_s, *ref.metrics.first_slack_s, "first slack");
  constexpr double kMaxStepsPerHold = 10.0;  // the goal
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  EXPECT_LE(static_cast<double>(fast.counters.steps) / holds, kMaxStepsPerHold);
}

TEST(StickSlip, ASlideThatStartsAtRestIsNotStoppedByTheIntegrationError) {
  // N = 50 at rtol 1e-6 / atol 1e-7: at 22.656 s the drum starts to slide
  // with a drive torque just past the friction's, so omega grows from 0 at
  // ~1e-7 rad/s^2, below what IDA resolves at atol 1e-7. With a rest band
  // of 1e-12 rad/s the integration error took omega back through 0 again and
  // again: each time the drum was stopped, slid on the same way, and IDA was
  // restarted, 511 000 times by 22.7 s (54 events). A restart is now an event
  // or a re-basing of the held voltage's response (every 100 control steps,
  // simulation.cpp's kHoldsPerEpoch).
  RunOptions opt;
  opt.store_series = false;
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           realistic({"tether.segments=50", "simulation.hold_beads=2", "simulation.t_end=22.7",
                                      "simulation.rtol=1e-6", "simulation.atol=1e-7",
                                      // the chattering run passes it within 50 ms of its start
                                      "simulation.max_steps=300000"}));
  const RunResult r = simulate(c, opt);
  constexpr double kHoldsPerEpoch = 100.0;
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  EXPECT_GT(r.events.size(), 20u);  // the slide at 22.656 s is among them
  EXPECT_LE(static_cast<double>(r.counters.reinits),
            static_cast<double>(r.events.size()) + std::ceil(holds / kHoldsPerEpoch) + 1.0);
}

TEST(StickSlip, AStickSlipDrumOnARigidPlatformIsRefusedByName) {
  try {
    testing::table1_case({kStickSlip, "platform.inertia=[900, 1100, 1300]", "drum.brake=false"});
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("drum.coulomb_model"), std::string::npos) << e.what();
    return;
  }
  ADD_FAILURE() << "accepted";
}

}  // namespace
}  // namespace tethersim
