#include "tethersim/control/sensors.hpp"

#include <Random123/boxmuller.hpp>
#include <Random123/philox.h>
#include <cmath>

namespace tethersim {

double standard_normal(uint64_t seed, uint64_t sample, NoiseChannel channel) {
  r123::Philox4x32 gen;
  r123::Philox4x32::key_type key = {{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
  r123::Philox4x32::ctr_type ctr = {
      {static_cast<uint32_t>(sample), static_cast<uint32_t>(sample >> 32), static_cast<uint32_t>(channel), 0u}};
  const auto r = gen(ctr, key);
  const uint64_t u0 = (static_cast<uint64_t>(r[0]) << 32) | r[1];
  const uint64_t u1 = (static_cast<uint64_t>(r[2]) << 32) | r[3];
  return r123::boxmuller(u0, u1).x;
}

double measured_tension(const SensorParams& s, double T, double noise_draw) {
  const double gain = 2.0 * std::sin(0.5 * s.tension_wrap_angle);  // eq. 18
  const double FN = gain * T + s.tension_bias + s.tension_noise_std * noise_draw;
  return FN / gain;
}

double measured_length(const SensorParams& s, double paid_out) {
  if (s.encoder_roller_radius <= 0.0 || s.encoder_counts <= 0) return paid_out;
  const double count_angle = 2.0 * 3.14159265358979323846 / static_cast<double>(s.encoder_counts);
  const double n = std::trunc(paid_out / s.encoder_roller_radius / count_angle) * count_angle;  // [rad]
  return n * s.encoder_roller_radius;  // eq. 19
}

VisionSensor::VisionSensor(const SensorParams& s, double sample_period)
    : noise_std_(s.delta_v_noise_std),
      delay_(sample_period > 0.0 ? static_cast<int>(std::lround(s.delta_v_latency / sample_period)) : 0) {}

double VisionSensor::sample(double delta_v, double noise_draw) {
  line_.push_back(delta_v);
  while (static_cast<int>(line_.size()) > delay_ + 1) line_.pop_front();
  // Until the line fills, the oldest value stands in (the sensor's first frame).
  return line_.front() + noise_std_ * noise_draw;
}

}  // namespace tethersim
