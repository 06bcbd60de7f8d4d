// Paper §5, Fig. 4 (double closed-loop control) and §6 (ground experiment),
// through the shipped case files.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

/// Fig. 4: "the maximum tension is reduced to 60 N".
constexpr double kPaperMaxTensionN = 60.0;
/// Fig. 4: about 9 m paid out; accepted band 7.5-10.5 m.
constexpr double kPaidOutMinM = 7.5, kPaidOutMaxM = 10.5;
/// "delta v decays to 0": |delta v| below this at the end of the run [m/s].
constexpr double kFinalDeltaVMps = 0.05;
/// Eq. 17's decay rate, measured by a least-squares fit of ln(delta v): 15 %.
constexpr double kDecayRateRelTol = 0.15;

Case paper_case(const std::string& file, const std::vector<std::string>& set = {}) {
  return read_case(testing::source_path("cases/" + file), set);
}

/// Least-squares slope of ln(delta v) over the samples where delta v is
/// between 2 % and 80 % of its initial value (past the tension rise).
double fitted_decay_rate(const TimeSeries& s) {
  const double dv0 = s.delta_v.front();
  double n = 0, st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = 0; i < s.samples(); ++i) {
    const double f = s.delta_v[i] / dv0;
    if (f > 0.8 || f < 0.02) continue;
    const double y = std::log(f);
    n += 1, st += s.time[i], sy += y, stt += s.time[i] * s.time[i], sty += s.time[i] * y;
  }
  EXPECT_GT(n, 100);
  return -(n * sty - st * sy) / (n * stt - st * st);
}

TEST(PaperClosedLoop, ReproducesFigure4) {
  const Case c = paper_case("paper_closed_loop.toml");
  const RunResult r = simulate(c);
  const RunMetrics& m = r.metrics;
  EXPECT_LE(m.peak_tension_N, kPaperMaxTensionN);
  ASSERT_TRUE(m.min_tension_after_first_peak_N.has_value());
  EXPECT_GT(*m.min_tension_after_first_peak_N, 0.0);  // taut after the first peak
  EXPECT_FALSE(m.first_slack_s.has_value());
  EXPECT_FALSE(m.collision);
  EXPECT_LT(std::abs(m.final_delta_v_mps), kFinalDeltaVMps);
  EXPECT_GE(m.deployed_length_final_m, kPaidOutMinM);
  EXPECT_LE(m.deployed_length_final_m, kPaidOutMaxM);
  const Model& p = c.model;
  const double eq17 =
      p.controller.outer_gain * (p.platform.mass + p.target.mass) / (p.platform.mass * p.target.mass);
  EXPECT_NEAR(fitted_decay_rate(r.series), eq17, kDecayRateRelTol * eq17);
}

TEST(PaperClosedLoop, FilteredDerivativeActionStillCaptures) {
  // kd > 0 adds the derivative filter's state to the DAE.
  const Case c = paper_case("paper_closed_loop.toml", {"controller.kd=0.001", "controller.derivative_filter=0.002"});
  const RunResult r = simulate(c);
  EXPECT_LE(r.metrics.peak_tension_N, kPaperMaxTensionN);
  EXPECT_FALSE(r.metrics.first_slack_s.has_value());
  EXPECT_LT(std::abs(r.metrics.final_delta_v_mps), kFinalDeltaVMps);
}

TEST(PaperClosedLoop, ThrustIsCompensatedByKm) {
  // With F = 10 N the towing tension settles at K_m F and delta v at 0.
  const Case c = paper_case("paper_closed_loop.toml", {"platform.thrust=10", "simulation.t_end=60"});
  const RunResult r = simulate(c);
  const double KmF = c.model.K_m() * 10.0;
  // At t = 60 s delta v has decayed by exp(-0.21 * 60) ~ 3e-6: the tension
  // reference K_Tp dv + K_m F is within 1e-3 N of K_m F, and the PI tracks it.
  EXPECT_NEAR(r.series.tension_drum.back(), KmF, 1e-3);
  EXPECT_LT(std::abs(r.metrics.final_delta_v_mps), 1e-4);
  EXPECT_FALSE(r.metrics.first_slack_s.has_value());
}

TEST(PaperClosedLoop, SampledAt200HzStillCaptures) {
  const Case c = paper_case("paper_closed_loop.toml", {"controller.sample_rate_hz=200"});
  const RunResult r = simulate(c);
  EXPECT_LT(std::abs(r.metrics.final_delta_v_mps), kFinalDeltaVMps);
  EXPECT_LE(r.metrics.peak_tension_N, kPaperMaxTensionN);
  EXPECT_FALSE(r.metrics.collision);
  // The held voltage changes only at the 5 ms sample instants.
  const TimeSeries& s = r.series;
  for (size_t i = 1; i + 1 < s.samples(); ++i) {
    const double k0 = std::floor(s.time[i - 1] * 200 + 1e-9), k1 = std::floor(s.time[i] * 200 + 1e-9);
    if (k0 == k1) EXPECT_EQ(s.motor_voltage[i], s.motor_voltage[i - 1]) << s.time[i];
  }
}

TEST(PaperClosedLoop, VoltageLimitIsNeverExceeded) {
  for (const char* rate : {"0", "200"}) {
    const Case c = paper_case("paper_closed_loop.toml",
                              {"motor.voltage_limit=12", std::string("controller.sample_rate_hz=") + rate});
    const RunResult r = simulate(c);
    EXPECT_LE(r.metrics.max_motor_voltage_V, 12.0 * (1.0 + 1e-12)) << rate;
    for (double U : r.series.motor_voltage) EXPECT_LE(std::abs(U), 12.0 * (1.0 + 1e-12));
    EXPECT_NEAR(r.metrics.max_motor_voltage_V, 12.0, 1e-9);  // the limit is reached
  }
}

TEST(PaperClosedLoop12V, AntiWindupSavesTheCapture) {
  const RunResult with = simulate(paper_case("paper_closed_loop_12V.toml"));
  EXPECT_FALSE(with.metrics.first_slack_s.has_value());
  EXPECT_LT(std::abs(with.metrics.final_delta_v_mps), kFinalDeltaVMps);
  // Held at 12 V the tension cannot reach K_Tp dv0 = 40 N.
  EXPECT_LT(with.metrics.peak_tension_N, 25.0);
  EXPECT_GT(with.metrics.deployed_length_final_m, 9.6);  // more tether than unlimited
  const RunResult without = simulate(paper_case("paper_closed_loop_12V.toml", {"controller.anti_windup=false"}));
  // The wound-up integral holds the brake past delta v = 0: the target turns
  // back toward the platform, the tether goes slack, the unwinding integral
  // then drives the drum out until all 150 m are off it, and the capture is lost.
  EXPECT_TRUE(without.metrics.first_slack_s.has_value());
  EXPECT_LT(without.metrics.final_delta_v_mps, -5 * kFinalDeltaVMps);
  bool tether_end = false;
  for (const Event& e : without.events) tether_end = tether_end || e.kind == EventKind::TetherEnd;
  EXPECT_TRUE(tether_end);
}

/// §6: "increases to about 6.8 N in 0.5 s"; "reduced to 2.8 N". Bands 3 %
/// on the tensions and 0.03 s on the time (the figures' reading precision).
constexpr double kGroundOpenN = 6.8, kGroundClosedN = 2.8, kGroundRelTol = 0.03;
constexpr double kGroundPeakS = 0.5, kGroundTimeTolS = 0.03;

TEST(GroundExperiment, OpenLoopPeak) {
  const RunResult r = simulate(paper_case("ground_experiment_open_loop.toml"));
  EXPECT_NEAR(r.metrics.peak_tension_N, kGroundOpenN, kGroundRelTol * kGroundOpenN);
  EXPECT_NEAR(r.metrics.t_peak_tension_s, kGroundPeakS, kGroundTimeTolS);
  EXPECT_TRUE(r.metrics.first_slack_s.has_value());
  EXPECT_TRUE(r.metrics.collision);  // "the target is knocked on the platform at last"
}

TEST(GroundExperiment, ClosedLoopPeakAndTautDuringCapture) {
  const RunResult r = simulate(paper_case("ground_experiment_closed_loop.toml"));
  EXPECT_NEAR(r.metrics.peak_tension_N, kGroundClosedN, kGroundRelTol * kGroundClosedN);
  EXPECT_FALSE(r.metrics.collision);
  // Taut through the capture: no slack before delta v has decayed to 0.1 %
  // of its initial 0.3 m/s (see the case file for the mN-level hunting after).
  const TimeSeries& s = r.series;
  for (size_t i = 1; i < s.samples(); ++i) {
    if (std::abs(s.delta_v[i]) < 1e-3 * 0.3) break;
    EXPECT_GT(s.tension_drum[i], 0.0) << "t = " << s.time[i];
  }
  EXPECT_LT(std::abs(r.metrics.final_delta_v_mps), 1e-3);
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

// The README's limitation: sampled at 200 Hz with noise and a tension-sensor
// bias, the paper's PID winds its integral while the tether is slack near
// zero tension and the drum pays out far more than Fig. 4's 9.5 m. How far
// is not a property of the model: the slack periods near zero tension
// amplify the integration error, and the same draws pay out 18.8 m (the
// default path at rtol 1e-8), 48.4 m (rtol 1e-10), or all 150 m (rtol 1e-9,
// and without the held voltage's response at 1e-8 and 1e-9). Every one of
// them is past kGuardedPayOut, which the guard holds. With the slack guard
// (integral held below 0.75 N, about 3 sigma of the 0.25 N tension noise
// above its 0.1 N bias, resuming above 1 N) the same draws keep the pay-out
// near the 9.5 m of Fig. 4.
TEST(SlackGuard, ASlackPeriodNoLongerWindsTheIntegral) {
  /// Fig. 4's 9.5 m plus half again for the noise and the bias [m].
  constexpr double kGuardedPayOut = 15.0;
  const std::vector<std::string> faults = {"controller.sample_rate_hz=200", "sensors.tension_noise_std=0.5",
                                           "sensors.delta_v_noise_std=0.01", "sensors.tension_bias=0.2"};
  const std::string fig4 = testing::source_path("cases/paper_closed_loop.toml");
  auto paid_out_all = [](const RunResult& r) {
    for (const Event& e : r.events)
      if (e.kind == EventKind::TetherEnd) return true;
    return false;
  };
  const RunResult paper = simulate(read_case(fig4, faults));
  EXPECT_GT(paper.metrics.deployed_length_final_m, kGuardedPayOut) << "the limitation the guard addresses";
  auto guarded_set = faults;
  guarded_set.insert(guarded_set.end(), {"controller.slack_threshold=0.75", "controller.slack_hysteresis=0.25"});
  const RunResult guarded = simulate(read_case(fig4, guarded_set));
  EXPECT_FALSE(paid_out_all(guarded));
  EXPECT_LT(guarded.metrics.deployed_length_final_m, kGuardedPayOut);
  EXPECT_EQ(guarded.metrics.peak_tension_N, paper.metrics.peak_tension_N);  // the capture's peak is untouched
}

TEST(SlackGuard, NeedsSampledControl) {
  EXPECT_THROW(read_case(testing::source_path("cases/paper_closed_loop.toml"), {"controller.slack_threshold=0.5"}),
               InputError);
}

}  // namespace
}  // namespace tethersim
