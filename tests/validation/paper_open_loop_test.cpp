// Paper §5, Fig. 3: Table 1, drum braked, v1 = 0, v2 = -2 m/s, F = 0, through
// the shipped case file.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

/// Fig. 3 and the text: "increases to about 350 N"; the acceptance band is 2 %.
constexpr double kPaperPeakN = 350.0;
constexpr double kPeakRelTol = 0.02;
/// Read off Fig. 3: the peak at about 0.85 s (a quarter period of 1.70 s).
constexpr double kPaperPeakTimeS = 0.85;
constexpr double kPeakTimeTolS = 0.03;
/// The text: "slack at the instant t = 1.7 s"; band +-0.03 s.
constexpr double kPaperSlackS = 1.70;
constexpr double kSlackTolS = 0.03;
/// The target coasts back at ~1.79 m/s (the text rounds it to 1.7); band +-0.02 m/s.
constexpr double kReboundMps = 1.79;
constexpr double kReboundTolMps = 0.02;
/// Collision: 150 m closed at the relative speed ~1.98 m/s after slack: ~77.5 s.
constexpr double kCollisionS = 77.5;
constexpr double kCollisionTolS = 0.5;

TEST(PaperOpenLoop, ReproducesFigure3) {
  const Case c = read_case(testing::source_path("cases/paper_open_loop.toml"), {"simulation.t_end=90"});
  const RunResult r = simulate(c);
  const RunMetrics& m = r.metrics;
  EXPECT_NEAR(m.peak_tension_N, kPaperPeakN, kPeakRelTol * kPaperPeakN);
  EXPECT_NEAR(m.t_peak_tension_s, kPaperPeakTimeS, kPeakTimeTolS);
  ASSERT_TRUE(m.first_slack_s.has_value());
  EXPECT_NEAR(*m.first_slack_s, kPaperSlackS, kSlackTolS);
  EXPECT_NEAR(m.final_target_velocity_mps, kReboundMps, kReboundTolMps);
  EXPECT_TRUE(m.collision);
  ASSERT_TRUE(m.collision_time_s.has_value());
  EXPECT_NEAR(*m.collision_time_s, kCollisionS, kCollisionTolS);
  EXPECT_EQ(r.end_reason, EndReason::Collision);
  EXPECT_DOUBLE_EQ(m.t_final_s, *m.collision_time_s);
  EXPECT_FALSE(m.rupture);

  // While slack: the tension is exactly zero and the target's velocity does not change.
  const TimeSeries& s = r.series;
  size_t slack_samples = 0;
  double v_slack = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    if (s.time[i] <= *m.first_slack_s) continue;
    if (slack_samples == 0) v_slack = s.target_velocity[3 * i];
    ++slack_samples;
    EXPECT_EQ(s.tension_drum[i], 0.0) << "t = " << s.time[i];
    EXPECT_EQ(s.tension_target[i], 0.0);
    EXPECT_EQ(s.target_velocity[3 * i], v_slack) << "t = " << s.time[i];
  }
  EXPECT_GT(slack_samples, 7000u);
  // The paper's figure 3 never shows a negative tension.
  for (double T : s.tension_drum) EXPECT_GE(T, 0.0);
}

TEST(PaperOpenLoop, RuptureAtTheFractureTension) {
  // With a 200 N fracture tension the Fig. 3 pull (350 N) breaks the tether.
  const Case c = read_case(testing::source_path("cases/paper_open_loop.toml"), {"tether.fracture_tension=200"});
  const RunResult r = simulate(c);
  EXPECT_TRUE(r.metrics.rupture);
  ASSERT_TRUE(r.metrics.rupture_time_s.has_value());
  // Undamped estimate: T = v0 sqrt(k mu) sin(omega t) reaches 200 N at asin(200/351.8)/omega = 0.33 s.
  EXPECT_NEAR(*r.metrics.rupture_time_s, std::asin(200.0 / 351.8) / 1.8458, 0.01);
  EXPECT_NEAR(r.metrics.peak_tension_N, 200.0, 1e-3);  // located by root finding
  EXPECT_FALSE(r.metrics.collision);  // the bodies drift apart
  const TimeSeries& s = r.series;
  for (size_t i = 0; i < s.samples(); ++i)
    if (s.time[i] > *r.metrics.rupture_time_s) EXPECT_EQ(s.tension_drum[i], 0.0);
  EXPECT_LT(s.target_position[3 * (s.samples() - 1)], -100.0);  // x: still moving away at t_end
}

}  // namespace
}  // namespace tethersim
