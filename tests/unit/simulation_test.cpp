// Runs are pure functions of their case: repeatable, independent of threads,
// and seeded noise repeats with its seed.
#include "tethersim/numerics/simulation.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"

namespace tethersim {
namespace {

Case closed_loop(const std::vector<std::string>& set) {
  return read_case(testing::source_path("cases/paper_closed_loop.toml"), set);
}

TEST(Simulation, SeededSensorNoiseRepeatsWithItsSeedOnly) {
  const std::vector<std::string> noisy = {"controller.sample_rate_hz=200", "sensors.tension_noise_std=0.5",
                                          "sensors.delta_v_noise_std=0.01", "sensors.delta_v_latency=0.02",
                                          "sensors.tension_bias=0.2", "simulation.t_end=5"};
  auto with_seed = [&](int seed) {
    auto s = noisy;
    s.push_back("sensors.seed=" + std::to_string(seed));
    return simulate(closed_loop(s));
  };
  const RunResult a = with_seed(7), b = with_seed(7), c = with_seed(8);
  EXPECT_EQ(a.series.motor_voltage, b.series.motor_voltage);
  EXPECT_EQ(a.series.measured_tension, b.series.measured_tension);
  EXPECT_NE(a.series.motor_voltage, c.series.motor_voltage);
  // The noise is there: measured and true tension differ, by about the
  // normal-force noise std / (2 sin(alpha/2)) = 0.25 N plus the 0.1 N bias.
  double sum2 = 0.0;
  int n = 0;
  for (size_t i = 10; i < a.series.samples(); ++i) {
    const double d = a.series.measured_tension[i] - a.series.tension_drum[i];
    sum2 += d * d;
    ++n;
  }
  EXPECT_GT(std::sqrt(sum2 / n), 0.1);
  // Still braking: eq. 17 alone would leave 2 exp(-0.21 * 5) = 0.70 m/s.
  EXPECT_LT(std::abs(a.metrics.final_delta_v_mps), 1.0);
}

TEST(Simulation, ConcurrentRunsMatchSerialRuns) {
  // One read-only case per run, each run its own plant, integrator and
  // SUNContext: threads change nothing.
  const std::vector<std::vector<std::string>> sets = {
      {"simulation.t_end=5"}, {"simulation.t_end=5", "tether.segments=8"},
      {"simulation.t_end=5", "platform.thrust=10"}, {"simulation.t_end=5", "motor.voltage_limit=12"}};
  std::vector<Case> cases;
  for (const auto& s : sets) cases.push_back(closed_loop(s));
  std::vector<RunResult> serial(cases.size()), parallel(cases.size());
  for (size_t i = 0; i < cases.size(); ++i) serial[i] = simulate(cases[i]);
#pragma omp parallel for num_threads(2) schedule(dynamic)
  for (int i = 0; i < static_cast<int>(cases.size()); ++i) parallel[static_cast<size_t>(i)] = simulate(cases[static_cast<size_t>(i)]);
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_EQ(serial[i].series.tension_drum, parallel[i].series.tension_drum) << i;
    EXPECT_EQ(serial[i].metrics.peak_tension_N, parallel[i].metrics.peak_tension_N) << i;
    EXPECT_EQ(serial[i].counters.steps, parallel[i].counters.steps) << i;
  }
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

/// The slack stretches of a single spring from its events: from each
/// segment-0 "slack" event to the next "taut" (or the run's end) [s].
std::pair<double, double> slack_from_events(const RunResult& r) {
  double total = 0.0, longest = 0.0;
  std::optional<double> since;
  for (const Event& e : r.events) {
    if (e.kind == EventKind::Slack && !since) since = e.time;
    if (e.kind == EventKind::Taut && since) {
      total += e.time - *since;
      longest = std::max(longest, e.time - *since);
      since.reset();
    }
  }
  if (since) {
    total += r.metrics.t_final_s - *since;
    longest = std::max(longest, r.metrics.t_final_s - *since);
  }
  return {total, longest};
}

TEST(RunMetrics, SlackDurationsAreTheEventsStretchesAndSafetyFactorsThePeaks) {
  // Sampled control with sensor noise: the tether snaps slack and taut
  // dozens of times after 24 s. Every mode switch is an event and an
  // observation, so the stretches are the events' to the last bit of a sum.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"controller.sample_rate_hz=200", "motor.voltage_limit=12", "sensors.tension_noise_std=0.5",
                            "sensors.delta_v_noise_std=0.01", "simulation.t_end=30"});
  const RunResult r = simulate(c);
  const auto [total, longest] = slack_from_events(r);
  ASSERT_GT(std::count_if(r.events.begin(), r.events.end(), [](const Event& e) { return e.kind == EventKind::Slack; }), 5);
  // The sum of stretch lengths in another order: a few ulps of the 30 s run.
  constexpr double kSumRoundingTol = 1e-12;
  EXPECT_NEAR(r.metrics.slack_total_s, total, kSumRoundingTol);
  EXPECT_NEAR(r.metrics.longest_slack_s, longest, kSumRoundingTol);
  EXPECT_GT(r.metrics.slack_total_s, r.metrics.longest_slack_s);
  const double fracture = c.model.tether.fracture_tension;
  EXPECT_EQ(*r.metrics.safety_factor, fracture / r.metrics.peak_tension_N);
  EXPECT_EQ(*r.metrics.safety_factor_drum, fracture / r.metrics.peak_tension_drum_N);
  EXPECT_EQ(*r.metrics.safety_factor_target, fracture / r.metrics.peak_tension_target_N);
}

TEST(RunMetrics, OpenLoopCaptureIsSlackFromItsReboundToTheCollision) {
  // Fig. 3: the braked drum throws the target back; the tether is slack
  // from then to the collision, where the bodies meet.
  const RunResult r = simulate(read_case(testing::source_path("cases/paper_open_loop.toml")));
  ASSERT_TRUE(r.metrics.collision && r.metrics.first_slack_s);
  EXPECT_NEAR(r.metrics.longest_slack_s, *r.metrics.collision_time_s - *r.metrics.first_slack_s, 1e-12);
  EXPECT_EQ(r.metrics.slack_total_s, r.metrics.longest_slack_s);
  // The collision root stops at contact_distance = 0 within IDA's root tolerance.
  EXPECT_LT(r.metrics.min_separation_m, 1e-6);
}


TEST(TensionFloor, LeastTensionUntilAndFromAnyTimeIsTheBruteForceMinimum) {
  // Random walks with repeated times (an event and a step at one instant),
  // asked at every observed time and between them: the record keeps only
  // what can still be asked for, and must give the brute-force minimum.
  std::mt19937_64 rng(20261218);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    TensionFloor floor;
    std::vector<std::pair<double, double>> seen;
    double t = 0.0, T = 10.0;
    const int n = 1 + trial % 60;
    for (int k = 0; k < n; ++k) {
      if (k % 7 != 3) t += 0.5 + 0.5 * u(rng);  // every 7th observation repeats a time
      T = std::max(0.0, T + u(rng));
      floor.observe(t, T);
      seen.emplace_back(t, T);
    }
    for (double q = -0.5; q <= t + 0.5; q += 0.125) {
      double until = INFINITY, from = INFINITY;
      for (const auto& [tk, Tk] : seen) {
        if (tk <= q) until = std::min(until, Tk);
        if (tk >= q) from = std::min(from, Tk);
      }
      ASSERT_EQ(floor.until(q), until) << "trial " << trial << " at " << q;
      ASSERT_EQ(floor.from(q), from) << "trial " << trial << " at " << q;
    }
    for (const auto& [tk, Tk] : seen) {
      (void)Tk;
      double until = INFINITY, from = INFINITY;
      for (const auto& [tj, Tj] : seen) {
        if (tj <= tk) until = std::min(until, Tj);
        if (tj >= tk) from = std::min(from, Tj);
      }
      ASSERT_EQ(floor.until(tk), until);
      ASSERT_EQ(floor.from(tk), from);
    }
  }
}

TEST(RunMetrics, CaptureWindowIsTheWaveRoundTripPlusTheSettlingAndItsMinimumTheTargetEnds) {
  // The paper's closed loop settles; its default window is 2 L/c + the settling time.
  const Case c = closed_loop({"simulation.output_dt=0.001"});
  const RunResult r = simulate(c);
  ASSERT_TRUE(r.metrics.settling_time_s);
  const TetherParams& tp = c.model.tether;
  const double round_trip = 2.0 * tp.deployed_length / std::sqrt(tp.youngs_modulus / tp.density);
  EXPECT_EQ(r.metrics.capture_window_s, round_trip + *r.metrics.settling_time_s);
  EXPECT_EQ(r.metrics.min_tension_capture_window_N, r.tension_floor.until(r.metrics.capture_window_s));
  // Every stored sample is an observation: the window's least stored target
  // tension bounds the metric from above, and they differ by no more than the
  // tension moves in one output interval (its largest change between samples).
  double stored = INFINITY, step = 0.0;
  const auto& T = r.series.tension_target;
  for (size_t k = 0; k < r.series.time.size(); ++k) {
    if (r.series.time[k] <= r.metrics.capture_window_s) stored = std::min(stored, T[k]);
    if (k) step = std::max(step, std::abs(T[k] - T[k - 1]));
  }
  EXPECT_LE(r.metrics.min_tension_capture_window_N, stored);
  EXPECT_GE(r.metrics.min_tension_capture_window_N, stored - step);
  // A given window: the first 2 s hold the capture wave's least tension.
  const RunResult w = simulate(closed_loop({"metrics.capture_window=2"}));
  EXPECT_EQ(w.metrics.capture_window_s, 2.0);
  EXPECT_EQ(w.metrics.min_tension_capture_window_N, w.tension_floor.until(2.0));
  EXPECT_GE(w.metrics.min_tension_capture_window_N, r.metrics.min_tension_capture_window_N);
  // A run that goes slack inside its window has a least tension of 0.
  const RunResult slack = simulate(read_case(testing::source_path("cases/paper_open_loop.toml")));
  ASSERT_TRUE(slack.metrics.first_slack_s);
  EXPECT_EQ(slack.metrics.capture_window_s, slack.metrics.t_final_s);  // it never settles
  EXPECT_EQ(slack.metrics.min_tension_capture_window_N, 0.0);
}

TEST(RunMetrics, ThePeakBeforeTheFirstSlackIsTheRecordsPeakUpToItAndTheWholeRunsWithoutSlack) {
  // The paper's closed loop never goes slack: the two peaks are one.
  const RunResult taut = simulate(closed_loop({}));
  ASSERT_FALSE(taut.metrics.first_slack_s);
  EXPECT_EQ(taut.metrics.peak_tension_before_slack_N, taut.metrics.peak_tension_N);
  // The open loop arrests the target (the peak, 0.85 s), rebounds slack at
  // 1.70 s and collides. The single spring's tension is the stored drum
  // tension; up to the first slack its stored peak bounds the metric from
  // below, within the tension's largest change between two records.
  const RunResult open =
      simulate(read_case(testing::source_path("cases/paper_open_loop.toml"), {"simulation.output_dt=0.001"}));
  ASSERT_TRUE(open.metrics.first_slack_s);
  double stored = 0.0, step = 0.0;
  const auto& T = open.series.tension_drum;
  for (size_t k = 0; k < open.series.time.size(); ++k) {
    if (open.series.time[k] < *open.metrics.first_slack_s) stored = std::max(stored, T[k]);
    if (k) step = std::max(step, std::abs(T[k] - T[k - 1]));
  }
  EXPECT_GT(stored, 0.0);
  EXPECT_GE(open.metrics.peak_tension_before_slack_N, stored);
  EXPECT_LE(open.metrics.peak_tension_before_slack_N, stored + step);
  EXPECT_LE(open.metrics.peak_tension_before_slack_N, open.metrics.peak_tension_N);
}

}  // namespace
}  // namespace tethersim
