#pragma once
/// @file sensors.hpp
/// Sensors of paper §6, each ideal unless its parameters say otherwise.
///
/// - Tension from the roller's normal force, F_N = 2 T sin(alpha/2) (eq. 18):
///   the sensor reads F_N with bias and white noise and reports
///   T_meas = F_N,meas / (2 sin(alpha/2)).
/// - Deployed length from a quadrature encoder on a roller of radius r,
///   l = n r (eq. 19) with n the roller angle in radians, counted in whole
///   quadrature counts (2 pi / counts per revolution): a quantisation of
///   2 pi r / counts. (The paper calls n "rounds"; l = n r is dimensionally
///   a length only with n in radians.)
/// - Delta v from vision with white noise and a latency of whole samples.
///
/// Noise is counter-based (Philox 4x32: key = seed, counter = sample index and
/// channel), so a draw depends only on (seed, sample, channel): never on threads.
#include <cstdint>
#include <deque>

#include "tethersim/model.hpp"

namespace tethersim {

enum class NoiseChannel : uint32_t { Tension = 1, DeltaV = 2 };

/// Standard normal draw for (seed, sample, channel).
double standard_normal(uint64_t seed, uint64_t sample, NoiseChannel channel);

/// Tension reported by the roller sensor for the true tension T [N].
double measured_tension(const SensorParams& s, double T, double noise_draw);

/// Paid-out length reported by the encoder for the true paid-out length [m].
double measured_length(const SensorParams& s, double paid_out);

/// Vision delta v: white noise and a delay line of whole samples.
class VisionSensor {
 public:
  VisionSensor(const SensorParams& s, double sample_period);
  /// Pushes the true delta v of this sample, returns the measurement [m/s].
  double sample(double delta_v, double noise_draw);
  int delay_samples() const { return delay_; }

 private:
  double noise_std_;
  int delay_;
  std::deque<double> line_;
};

}  // namespace tethersim
