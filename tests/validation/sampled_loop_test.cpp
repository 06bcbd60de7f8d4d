// Sampled control's linear form (linearize, "_sampled"): the law at its
// control steps around eq. 11 under a zero-order hold. Its least-damped pole
// against the ringing of the nonlinear run, its gain margin against the
// gain that puts a pole on the unit circle, its poles against the
// continuous loop's as the sample rate grows, and the pay-out brake's
// stability limit against nonlinear runs on either side of it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>

#include "support/test_cases.hpp"
#include "tethersim/analysis/linearize.hpp"
#include "tethersim/control/controller.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Case closed_loop(const std::vector<std::string>& set) {
  return read_case(testing::source_path("cases/paper_closed_loop.toml"), set);
}

/// The double loop of a case at its control steps (outer loop closed).
SampledLoop double_loop_sampled(const Case& c) {
  const ControllerParams& cp = c.model.controller;
  const LoopGains k{cp.kp, cp.ki, cp.kd, cp.derivative_filter, cp.outer_gain};
  const double T = 1.0 / cp.sample_rate_hz;
  return close_sampled_loop(linear_plant(linear_model(c.model)), discrete_double_loop(cp, k, T), T, 0);
}

/// The least-damped oscillatory pole's equivalent.
PoleEquivalent least_damped(const SampledLoop& L) {
  PoleEquivalent best;
  best.damping = 2.0;
  for (const auto& z : sampled_poles(L)) {
    const PoleEquivalent e = pole_equivalent(z, L.period);
    if (e.frequency_hz > 0.0 && e.damping < best.damping) best = e;
  }
  return best;
}

TEST(SampledLoop, The200HzLoopsLeastDampedPoleIsTheRingingOfTheNonlinearRun) {
  // The 200 Hz PI rings after the capture's first peak. Its local maxima
  // of F_T sit on the 5 ms hold grid's phase, so single periods scatter by
  // +-4 %; seven periods average that out.
  const Case c = closed_loop({"controller.sample_rate_hz=200", "simulation.t_end=0.3", "simulation.output_dt=1e-4"});
  const RunResult r = simulate(c);
  const auto& t = r.series.time;
  const auto& T = r.series.tension_drum;
  std::vector<double> peak_t, peak, trough;
  for (size_t k = 1; k + 1 < T.size(); ++k) {
    if (T[k] > T[k - 1] && T[k] >= T[k + 1]) {
      peak_t.push_back(t[k]);
      peak.push_back(T[k]);
    }
    if (T[k] < T[k - 1] && T[k] <= T[k + 1]) trough.push_back(T[k]);
  }
  ASSERT_GE(peak_t.size(), 8u);
  const double ringing_hz = 7.0 / (peak_t[7] - peak_t[0]);
  // The log decrement of the peak-to-trough swings, each a period apart.
  double decrement = 0.0;
  for (int k = 0; k < 5; ++k) decrement += std::log((peak[k] - trough[k]) / (peak[k + 1] - trough[k + 1])) / 5.0;
  const double ringing_damping = decrement / std::hypot(2.0 * kPi, decrement);
  const PoleEquivalent p = least_damped(double_loop_sampled(c));
  std::printf("ringing %.4g Hz, damping %.4g; least-damped pole %.4g Hz, damping %.4g\n", ringing_hz,
              ringing_damping, p.frequency_hz, p.damping);
  constexpr double kFrequencyTol = 0.05;  // the bound on the prediction
  EXPECT_NEAR(p.frequency_hz, ringing_hz, kFrequencyTol * ringing_hz);
  // The decrement too, to the scatter the hold grid's phase gives the peaks.
  constexpr double kDampingTol = 0.10;
  EXPECT_NEAR(p.damping, ringing_damping, kDampingTol * ringing_damping);
  // The continuous loop does not predict it: its oscillatory pair is more
  // than twice as damped (the hold's half-period lag is what takes the phase).
  const ControllerParams& cp = c.model.controller;
  double continuous_damping = 1.0;
  for (const auto& s :
       tension_loop_poles(linear_model(c.model), LoopGains{cp.kp, cp.ki, cp.kd, cp.derivative_filter, cp.outer_gain}))
    if (s.imag() != 0.0) continuous_damping = std::min(continuous_damping, -s.real() / std::abs(s));
  EXPECT_GT(continuous_damping, 2.0 * p.damping);
}

TEST(SampledLoop, TheGainMarginIsTheFactorThatPutsAPoleOnTheUnitCircleAtThePhaseCrossover) {
  // Brute force: scale the law's output by g and watch the largest |z| of the
  // closed loop cross 1, at the angle 2 pi f T of the phase crossover.
  for (const double rate : {200.0, 500.0}) {
    const SampledLoop L = double_loop_sampled(closed_loop({"controller.sample_rate_hz=" + std::to_string(rate)}));
    const LoopMargins m = loop_margins(L);
    ASSERT_TRUE(std::isfinite(m.gain_margin)) << rate;
    auto radius = [&](double g) {
      SampledLoop s = L;
      s.c *= g;
      return std::abs(sampled_poles(s).front());
    };
    double lo = 1.0, hi = 10.0 * m.gain_margin;  // stable at 1, unstable well above
    ASSERT_LT(radius(lo), 1.0);
    ASSERT_GT(radius(hi), 1.0);
    for (int it = 0; it < 60; ++it) (radius(0.5 * (lo + hi)) < 1.0 ? lo : hi) = 0.5 * (lo + hi);
    constexpr double kCrossingTol = 1e-6;  // the margin search refines its crossings to ~1e-16 of a grid step
    EXPECT_NEAR(lo, m.gain_margin, kCrossingTol * m.gain_margin) << rate;
    SampledLoop at = L;
    at.c *= m.gain_margin;
    const std::complex<double> z = sampled_poles(at).front();
    EXPECT_NEAR(std::abs(std::arg(z)) / (2.0 * kPi * L.period), m.phase_crossover_hz,
                kCrossingTol * 1e3 * m.phase_crossover_hz)
        << rate;
    // |L| = 1 at the gain crossover, and the phase margin its distance to -1.
    const std::complex<double> Lc = loop_gain(L, m.gain_crossover_hz);
    EXPECT_NEAR(std::abs(Lc), 1.0, kCrossingTol);
    EXPECT_NEAR(m.phase_margin_deg, 180.0 - std::abs(std::arg(Lc)) * 180.0 / kPi, 1e-9);
  }
}

TEST(SampledLoop, FastSamplingApproachesTheContinuousLoop) {
  // At 50 kHz the hold's lag (T/2 = 10 us) is far inside every loop time
  // constant but the armature's (130 us): the sampled loop's slow and
  // oscillatory poles, as s = ln z / T, are the continuous loop's to O(T).
  const Case c = closed_loop({"controller.sample_rate_hz=50000"});
  const ControllerParams& cp = c.model.controller;
  const auto cont =
      tension_loop_poles(linear_model(c.model), LoopGains{cp.kp, cp.ki, cp.kd, cp.derivative_filter, cp.outer_gain});
  const SampledLoop L = double_loop_sampled(c);
  std::vector<std::complex<double>> eq;
  for (const auto& z : sampled_poles(L)) eq.push_back(pole_equivalent(z, L.period).s);
  for (const auto& s : cont) {
    if (std::abs(s) > 1000.0) continue;  // the armature's pole, 7660 1/s: T |s| = 0.15
    double best = INFINITY;
    for (const auto& e : eq) best = std::min(best, std::abs(e - s));
    // O(T |s|) relative: 200 1/s x 20 us = 4e-3.
    constexpr double kDiscretisationTol = 1e-2;
    EXPECT_LT(best, kDiscretisationTol * std::abs(s)) << s;
  }
}

TEST(SampledLoop, ThePayoutBrakesGainMarginIsItsStabilityLimitInTheNonlinearRun) {
  // At 200 Hz the brake's loop has a gain margin g at c_b = 5 V/(m/s): the
  // limit is c_b = 5 g. The nonlinear runs 10 % either side of it agree.
  auto brake = [](double cb, std::vector<std::string> extra = {}) {
    std::vector<std::string> set{"drum.brake=false", "controller.enabled=true", "controller.type=payout_brake",
                                 "controller.sample_rate_hz=200", "controller.brake_gain=" + std::to_string(cb)};
    set.insert(set.end(), extra.begin(), extra.end());
    return testing::table1_case(set, 3.0);
  };
  const nlohmann::json j = linearize_json(brake(5.0));
  const nlohmann::json& s = j["brake_loop"]["poles_sampled"];
  ASSERT_TRUE(s["gain_margin"].is_number()) << s.dump();
  const double limit = 5.0 * s["gain_margin"].get<double>();
  std::printf("200 Hz brake: gain margin %.5g at c_b = 5, limit c_b = %.5g V/(m/s)\n", s["gain_margin"].get<double>(),
              limit);
  EXPECT_EQ(linearize_json(brake(0.9 * limit))["brake_loop"]["poles_sampled"]["stability"], "marginal");
  EXPECT_EQ(linearize_json(brake(1.1 * limit))["brake_loop"]["poles_sampled"]["stability"], "unstable");
  // Nonlinear: below the limit the 200 Hz run's peak is the continuous one's;
  // above it the 70 Hz mode grows until the tension's swings dwarf it.
  const RunResult below = simulate(brake(0.9 * limit)), above = simulate(brake(1.1 * limit));
  const RunResult below_c = simulate(testing::table1_case(
      {"drum.brake=false", "controller.enabled=true", "controller.type=payout_brake",
       "controller.brake_gain=" + std::to_string(0.9 * limit)},
      3.0));
  std::printf("peak drum tension: %.5g N (continuous %.5g N) below, %.5g N above\n", below.metrics.peak_tension_drum_N,
              below_c.metrics.peak_tension_drum_N, above.metrics.peak_tension_drum_N);
  EXPECT_LT(below.metrics.peak_tension_drum_N, 1.5 * below_c.metrics.peak_tension_drum_N);
  EXPECT_GT(above.metrics.peak_tension_drum_N, 3.0 * below_c.metrics.peak_tension_drum_N);
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

TEST(SampledLoop, TheVisionsLatencyIsDelayStepsOnDeltaVOnly) {
  // With the outer loop open the law does not read delta v: d delay steps
  // add d poles at z = 0 and move none. Closed, they slow the outer loop
  // only by its phase lag, d T against 1/0.21 s: the slow pole stays put to
  // O(d T lambda).
  const Case c = closed_loop({"controller.sample_rate_hz=200"});
  const ControllerParams& cp = c.model.controller;
  const LinearPlant p = linear_plant(linear_model(c.model));
  const double T = 1.0 / cp.sample_rate_hz;
  constexpr int kDelay = 4;  // 20 ms of vision latency
  for (const double outer : {0.0, cp.outer_gain}) {
    const DiscreteController k = discrete_double_loop(cp, LoopGains{cp.kp, cp.ki, cp.kd, cp.derivative_filter, outer}, T);
    const auto base = sampled_poles(close_sampled_loop(p, k, T, 0));
    const auto late = sampled_poles(close_sampled_loop(p, k, T, kDelay));
    ASSERT_EQ(late.size(), base.size() + kDelay);
    // The poles off the origin (both lists by decreasing modulus) ...
    for (size_t i = 0; i < base.size() && std::abs(base[i]) > 1e-2; ++i) {
      const double tol = outer == 0.0 ? 1e-9 : 10.0 * kDelay * T * 0.21 * (1.0 - std::abs(base[i]));
      EXPECT_NEAR(std::abs(late[i] - base[i]), 0.0, std::max(tol, 1e-9)) << "outer " << outer << ", pole " << i;
    }
    // ... and at it: the armature's deadbeat pole and, with the outer loop
    // open, the delay line's, a Jordan block whose computed eigenvalues
    // scatter by eps^(1/(d+1)) = 7e-4.
    auto at_origin = [](const std::vector<std::complex<double>>& z) {
      return std::count_if(z.begin(), z.end(), [](auto x) { return std::abs(x) < 1e-3; });
    };
    if (outer == 0.0) EXPECT_EQ(at_origin(late), at_origin(base) + kDelay);
  }
}

}  // namespace
}  // namespace tethersim
