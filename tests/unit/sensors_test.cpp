// Sensor models of paper §6: roller tension (eq. 18), encoder length
// (eq. 19), vision delta v; and the counter-based noise.
#include "tethersim/control/sensors.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRounding = 1e-12;

TEST(TensionSensor, IdealAndBiasedThroughTheNormalForce) {
  SensorParams s;
  EXPECT_NEAR(measured_tension(s, 35.0, 0.0), 35.0, kRounding);
  s.tension_wrap_angle = kPi / 3;  // F_N = 2 T sin(30 deg) = T
  s.tension_bias = 0.5;            // [N] on F_N
  EXPECT_NEAR(measured_tension(s, 35.0, 0.0), 35.5, kRounding);
  s.tension_wrap_angle = kPi / 2;  // F_N = sqrt(2) T: the bias shrinks by sqrt(2) in T
  EXPECT_NEAR(measured_tension(s, 35.0, 0.0), 35.0 + 0.5 / std::sqrt(2.0), kRounding);
  s.tension_bias = 0.0;
  s.tension_noise_std = 0.2;
  EXPECT_NEAR(measured_tension(s, 35.0, 1.0), 35.0 + 0.2 / std::sqrt(2.0), kRounding);
}

TEST(Noise, DeterministicPerCounterAndStandardNormal) {
  EXPECT_EQ(standard_normal(7, 123, NoiseChannel::Tension), standard_normal(7, 123, NoiseChannel::Tension));
  EXPECT_NE(standard_normal(7, 123, NoiseChannel::Tension), standard_normal(7, 123, NoiseChannel::DeltaV));
  EXPECT_NE(standard_normal(7, 123, NoiseChannel::Tension), standard_normal(8, 123, NoiseChannel::Tension));
  const int n = 200000;
  double sum = 0.0, sum2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const double x = standard_normal(20261214, static_cast<uint64_t>(k), NoiseChannel::Tension);
    sum += x;
    sum2 += x * x;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  // Sampling error of the mean is 1/sqrt(n) = 2.2e-3 and of the variance
  // sqrt(2/n) = 3.2e-3: 5 standard errors each.
  EXPECT_NEAR(mean, 0.0, 5.0 / std::sqrt(n));
  EXPECT_NEAR(var, 1.0, 5.0 * std::sqrt(2.0 / n));
}

TEST(Encoder, QuantisesToWholeCounts) {
  SensorParams s;
  EXPECT_EQ(measured_length(s, 1.234567), 1.234567);  // ideal
  s.encoder_roller_radius = 0.01;
  s.encoder_counts = 1000;
  const double q = 2 * kPi * 0.01 / 1000;  // length per count [m]
  for (double l : {0.0, 0.5 * q, 1.5 * q, 1.234567, -0.75 * q, -2.5 * q}) {
    const double m = measured_length(s, l);
    EXPECT_LE(std::abs(m - l), q + kRounding) << l;
    EXPECT_NEAR(std::remainder(m / q, 1.0), 0.0, 1e-9) << l;  // a whole number of counts
  }
  EXPECT_NEAR(measured_length(s, 1.5 * q), q, kRounding);
}

TEST(Vision, LatencyOfWholeSamplesAndNoise) {
  SensorParams s;
  s.delta_v_latency = 0.012;  // rounds to 2 samples at 5 ms... 2.4 -> 2
  VisionSensor v(s, 0.005);
  EXPECT_EQ(v.delay_samples(), 2);
  EXPECT_EQ(v.sample(1.0, 0.0), 1.0);  // until the line fills, the first frame
  EXPECT_EQ(v.sample(2.0, 0.0), 1.0);
  EXPECT_EQ(v.sample(3.0, 0.0), 1.0);
  EXPECT_EQ(v.sample(4.0, 0.0), 2.0);
  SensorParams n;
  n.delta_v_noise_std = 0.01;
  VisionSensor w(n, 0.005);
  EXPECT_NEAR(w.sample(1.0, -2.0), 0.98, kRounding);
}

}  // namespace
}  // namespace tethersim
