#include "tethersim/control/controller.hpp"

#include <cmath>

namespace tethersim {

DiscretePid::DiscretePid(const ControllerParams& c, double voltage_limit, double sample_period)
    : c_(c), limit_(voltage_limit), Ts_(sample_period) {}

void DiscretePid::reset() {
  z_ = d_ = e_prev_ = u_cmd_ = 0.0;
  first_ = true;
  slack_ = false;
}

double DiscretePid::update(double e, double measured_tension) {
  if (first_) {
    e_prev_ = e;  // no derivative kick at the first sample
    first_ = false;
  }
  const double tau = c_.derivative_filter;
  d_ = (tau * d_ + (e - e_prev_)) / (tau + Ts_);
  e_prev_ = e;
  u_cmd_ = c_.kp * e + c_.ki * z_ + c_.kd * d_;
  const double u = saturate(u_cmd_, limit_);
  double dz = e;
  if (c_.anti_windup && c_.ki > 0.0) dz += (u - u_cmd_) / (c_.ki * c_.tracking_time());
  // Slack guard: a slack tether transmits no force, so the tension loop is
  // open and its plant gain zero; integrating e then only winds z up (the
  // drum pays out under a voltage the tension cannot answer). Conditional
  // integration holds z below the threshold, with hysteresis against noise.
  if (c_.slack_threshold > 0.0) {
    if (slack_ && measured_tension > c_.slack_threshold + c_.slack_hysteresis) slack_ = false;
    if (!slack_ && measured_tension < c_.slack_threshold) slack_ = true;
  }
  if (!slack_) z_ += Ts_ * dz;
  return u;
}

}  // namespace tethersim
