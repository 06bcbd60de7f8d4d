#include "tethersim/control/controller.hpp"

#include <algorithm>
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
  return update(e, measured_tension, PidGains{c_.kp, c_.ki, c_.kd});
}

double DiscretePid::update(double e, double measured_tension, const PidGains& g) {
  if (first_) {
    e_prev_ = e;  // no derivative kick at the first sample
    first_ = false;
  }
  const double tau = c_.derivative_filter;
  d_ = (tau * d_ + (e - e_prev_)) / (tau + Ts_);
  e_prev_ = e;
  u_cmd_ = g.kp * e + g.ki * z_ + g.kd * d_;
  const double u = saturate(u_cmd_, limit_);
  double dz = e;
  // The tracking time is the case's (kp/ki at the design length).
  if (c_.anti_windup && g.ki > 0.0) dz += (u - u_cmd_) / (g.ki * c_.tracking_time());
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

PidGains scheduled_gains(const Model& m, double l) {
  const ControllerParams& c = m.controller;
  if (c.schedule_length <= 0.0) return {c.kp, c.ki, c.kd};
  return PidGains{c.kp, c.ki, c.kd}.scaled(l / c.schedule_length);
}

double HoldPhase::update(double reference) {
  began_ = false;
  if (threshold_ <= 0.0) return 1.0;
  if (!armed_ && reference > threshold_) armed_ = true;
  if (armed_ && !holding_ && reference < threshold_) holding_ = began_ = true;
  return holding_ ? gain_ : 1.0;
}

double ReferenceShaper::update(double raw, double measured_tension) {
  double r = raw;
  if (c_.tension_floor > 0.0) r = std::max(r, c_.tension_floor);  // floor <= K_m F: checked with the case
  if (first_) {
    filtered_ = out_ = (c_.reference_filter > 0.0 || c_.reference_rate_limit > 0.0) ? measured_tension : r;
    first_ = false;
  }
  // Backward Euler, as the derivative filter: stable for every tau and Ts.
  if (c_.reference_filter > 0.0) r = filtered_ = (c_.reference_filter * filtered_ + Ts_ * r) / (c_.reference_filter + Ts_);
  if (c_.reference_rate_limit > 0.0) {
    const double step = c_.reference_rate_limit * Ts_;
    r = out_ + std::clamp(r - out_, -step, step);
  }
  return out_ = r;
}

}  // namespace tethersim

namespace tethersim {

DiscreteController discrete_double_loop(const ControllerParams& c, const LoopGains& k, double T) {
  const bool filter = c.reference_filter > 0.0, derivative = k.kd > 0.0;
  const int iz = 0, ir = 1, id = filter ? 2 : 1, ie = id + 1;
  const int nw = 1 + (filter ? 1 : 0) + (derivative ? 2 : 0);
  // Each signal of step k as a row over w_k and a row over m_k = [delta v, F_T, l].
  struct Signal {
    Eigen::RowVectorXd w, m;
  };
  auto zero = [nw]() { return Signal{Eigen::RowVectorXd::Zero(nw), Eigen::RowVectorXd::Zero(3)}; };
  Signal r = zero();
  if (filter) {
    const double a = c.reference_filter / (c.reference_filter + T);
    r.w(ir) = a;
    r.m(0) = (1.0 - a) * k.outer_gain;
  } else {
    r.m(0) = k.outer_gain;
  }
  Signal e = r;
  e.m(1) -= 1.0;
  Signal d = zero();
  if (derivative) {
    const double beta = k.derivative_filter / (k.derivative_filter + T), gamma = 1.0 / (k.derivative_filter + T);
    d.w = gamma * e.w;
    d.m = gamma * e.m;
    d.w(id) += beta;
    d.w(ie) -= gamma;
  }
  DiscreteController out{Eigen::MatrixXd::Zero(nw, nw), Eigen::MatrixXd::Zero(nw, 3), k.kp * e.w + k.kd * d.w,
                         k.kp * e.m + k.kd * d.m};
  out.C(iz) += k.ki;
  auto next = [&](int row, const Signal& s) {
    out.A.row(row) = s.w;
    out.B.row(row) = s.m;
  };
  next(iz, Signal{T * e.w, T * e.m});
  out.A(iz, iz) += 1.0;
  if (filter) next(ir, r);
  if (derivative) {
    next(id, d);
    next(ie, e);
  }
  return out;
}

}  // namespace tethersim
