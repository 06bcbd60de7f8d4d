// Analytic check: with the drum braked and no damping, the N = 1 tether is a
// linear spring k = EA/l between two point masses. From a separation speed
// v0 at rest length, the tension is T(t) = v0 sqrt(k mu) sin(omega t) with
// mu = m1 m2/(m1 + m2), omega = sqrt(k/mu), until the tether goes slack at
// t = pi/omega; afterwards the bodies coast with exchanged relative velocity.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_cases.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// Integrated with rtol = 1e-10: the peak and the slack time agree with the
/// closed form to far better than this. The peak is sampled at the solver's
/// steps and 1 ms outputs, which near the maximum costs at most
/// (omega * 0.5 ms)^2 / 2 ~ 1e-6 relative.
constexpr double kAnalyticRelTol = 1e-5;
/// Root location error of IDA at rtol 1e-10 [s].
constexpr double kEventTimeTol = 1e-6;
/// The peak time is read off the 1 ms output grid and the solver's steps [s].
constexpr double kPeakTimeGridTol = 1e-3;
/// Energy: rtol 1e-10 over ~100 steps, relative.
constexpr double kEnergyRelTol = 1e-6;
/// Momentum: an internal force, exact to rounding of ~200 kg m/s sums [kg m/s].
constexpr double kMomentumTol = 1e-9;

struct SpringCase {
  bool fixed_platform;
};

class SpringMass : public ::testing::TestWithParam<SpringCase> {};

TEST_P(SpringMass, PeakAndSlackTimeMatchClosedForm) {
  const bool fixed = GetParam().fixed_platform;
  const Case c = testing::table1_case({"tether.damping=0", "simulation.rtol=1e-10", "simulation.atol=1e-11",
                                       "simulation.output_dt=0.001",
                                       std::string("platform.fixed=") + (fixed ? "true" : "false")},
                                      3.0);
  const double m1 = c.model.platform.mass, m2 = c.model.target.mass;
  const double k = c.model.tether.EA() / c.model.tether.deployed_length;
  const double mu = fixed ? m2 : m1 * m2 / (m1 + m2);
  const double omega = std::sqrt(k / mu);
  const double v0 = 2.0;

  const RunResult r = simulate(c);
  const RunMetrics& m = r.metrics;
  EXPECT_NEAR(m.peak_tension_N, v0 * std::sqrt(k * mu), kAnalyticRelTol * v0 * std::sqrt(k * mu));
  EXPECT_NEAR(m.t_peak_tension_s, 0.5 * kPi / omega, kPeakTimeGridTol);
  ASSERT_TRUE(m.first_slack_s.has_value());
  EXPECT_NEAR(*m.first_slack_s, kPi / omega, kEventTimeTol);
  // After slack: elastic exchange of the relative velocity; the target moves
  // back at v_cm + (v_cm - v2) with v_cm the centre-of-mass velocity.
  const double v2 = -2.0;
  const double v_cm = fixed ? 0.0 : (m2 * v2) / (m1 + m2);
  EXPECT_NEAR(m.final_target_velocity_mps, 2 * v_cm - v2, kAnalyticRelTol * 2.0);
  EXPECT_FALSE(m.collision);
}

INSTANTIATE_TEST_SUITE_P(Platforms, SpringMass, ::testing::Values(SpringCase{false}, SpringCase{true}));

TEST(SpringMass, UndampedBounceConservesEnergyAndMomentum) {
  const Case c = testing::table1_case({"tether.damping=0", "simulation.rtol=1e-10", "simulation.atol=1e-11"}, 3.0);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  const double m1 = c.model.platform.mass, m2 = c.model.target.mass;
  const double k = c.model.tether.EA() / c.model.tether.deployed_length;
  const double E0 = 0.5 * m2 * 4.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    const double p = m1 * s.platform_velocity[3 * i] + m2 * s.target_velocity[3 * i];
    EXPECT_NEAR(p, m2 * -2.0, kMomentumTol);
    const double sep = s.platform_position[3 * i] - s.target_position[3 * i];
    const double d = std::max(0.0, sep - c.model.tether.deployed_length);
    const double E = 0.5 * m1 * std::pow(s.platform_velocity[3 * i], 2) +
                     0.5 * m2 * std::pow(s.target_velocity[3 * i], 2) + 0.5 * k * d * d;
    EXPECT_NEAR(E, E0, kEnergyRelTol * E0) << "t = " << s.time[i];
  }
}

}  // namespace
}  // namespace tethersim
