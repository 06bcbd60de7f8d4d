#include "run_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <iterator>

namespace tethersim {
namespace {

/// A tension this far below its running maximum (relative) marks the first peak.
constexpr double kPeakDropFraction = 1e-3;

}  // namespace

void TensionFloor::observe(double t, double tension) {
  if (falls_.empty() || tension < falls_.back().second) falls_.emplace_back(t, tension);
  // Entries not below this one can no longer be the least from any time on.
  while (!to_end_.empty() && to_end_.back().second >= tension) to_end_.pop_back();
  to_end_.emplace_back(t, tension);
}

double TensionFloor::until(double t) const {
  // The last fall at or before t.
  auto it = std::upper_bound(falls_.begin(), falls_.end(), t, [](double x, const auto& e) { return x < e.first; });
  return it == falls_.begin() ? std::numeric_limits<double>::infinity() : std::prev(it)->second;
}

double TensionFloor::from(double t) const {
  // The first entry at or after t holds the least tension of every observation since.
  auto it = std::lower_bound(to_end_.begin(), to_end_.end(), t, [](const auto& e, double x) { return e.first < x; });
  return it == to_end_.end() ? std::numeric_limits<double>::infinity() : it->second;
}

void MetricsTracker::observe_slack(double t, const DiscreteState& ds) {
  // From the observation (every event is one) where some segment is slack
  // to the one where none is.
  const bool slack = std::any_of(ds.segment.begin(), ds.segment.end(), [](SegmentMode s) { return s == SegmentMode::Slack; });
  if (slack && !slack_since_) slack_since_ = t;
  const double open = slack_since_ ? t - *slack_since_ : 0.0;
  m.slack_total_s = slack_closed_s_ + open;
  m.longest_slack_s = std::max(m.longest_slack_s, open);
  if (!slack && slack_since_) {
    slack_closed_s_ += open;
    slack_since_.reset();
  }
}

void MetricsTracker::observe_bodies(const Plant& p, const double* y) {
  if (p.layout().rigid(1)) {
    const double w = p.relative_rate(y, 1).norm(), angle = p.attachment_angle(y, 1);
    m.max_target_angular_rate_radps = std::max(m.max_target_angular_rate_radps.value_or(0.0), w);
    m.final_target_angular_rate_radps = w;
    if (std::isfinite(angle)) m.max_attachment_angle_rad = std::max(m.max_attachment_angle_rad.value_or(0.0), angle);
  }
  if (p.layout().rigid(0)) {
    m.max_platform_angular_rate_radps =
        std::max(m.max_platform_angular_rate_radps.value_or(0.0), p.relative_rate(y, 0).norm());
    const double angle = p.attachment_angle(y, 0);
    if (std::isfinite(angle))
      m.max_platform_attachment_angle_rad = std::max(m.max_platform_attachment_angle_rad.value_or(0.0), angle);
  }
}

void MetricsTracker::observe_peaks(double t, double T, double T_drum, double T_target) {
  if (T > m.peak_tension_N) {
    m.peak_tension_N = T;
    m.t_peak_tension_s = t;
  }
  m.peak_tension_drum_N = std::max(m.peak_tension_drum_N, T_drum);
  m.peak_tension_target_N = std::max(m.peak_tension_target_N, T_target);
  if (!m.first_slack_s) m.peak_tension_before_slack_N = std::max(m.peak_tension_before_slack_N, T);
}

void MetricsTracker::observe(const Plant& p, double t, const double* y, const DiscreteState& ds) {
  const int N = p.layout().segments();
  observe_bodies(p, y);
  double T = 0.0, Tmin = std::numeric_limits<double>::infinity(), T_drum = 0.0, T_target = 0.0;
  for (int s = 0; s < N; ++s) {
    const double Ts = p.tension(y, ds, s);
    T = std::max(T, Ts);
    Tmin = std::min(Tmin, Ts);
    if (s == 0) T_drum = Ts;
    if (s == N - 1) T_target = Ts;
  }
  observe_peaks(t, T, T_drum, T_target);
  // First peak: the first running maximum the tension falls measurably below.
  if (!first_peak_found_) {
    if (T > running_max_) {
      running_max_ = T;
      min_since_max_ = std::numeric_limits<double>::infinity();
    } else {
      min_since_max_ = std::min(min_since_max_, Tmin);
      if (running_max_ > 0.0 && T < (1.0 - kPeakDropFraction) * running_max_) {
        first_peak_found_ = true;
        m.min_tension_after_first_peak_N = min_since_max_;
      }
    }
  } else {
    m.min_tension_after_first_peak_N = std::min(*m.min_tension_after_first_peak_N, Tmin);
  }
  floor.observe(t, T_target);
  // Settling: the first observation after the last one outside the band.
  const double dv_signed = p.delta_v(y), dv = std::abs(dv_signed);
  if (!dv0_) {
    dv0_ = dv;
    m.initial_delta_v_mps = dv_signed;
  }
  if (dv > kSettlingFraction * *dv0_) {
    m.settling_time_s.reset();
  } else if (!m.settling_time_s) {
    m.settling_time_s = t;
  }
  observe_slack(t, ds);
  m.min_separation_m = std::min(m.min_separation_m, (p.node_pos(y, 0) - p.node_pos(y, p.layout().target_node())).norm());
  m.max_motor_voltage_V = std::max(m.max_motor_voltage_V, std::abs(p.motor_voltage(t, y, ds)));
  m.max_motor_current_A = std::max(m.max_motor_current_A, std::abs(y[p.layout().current()]));
}

}  // namespace tethersim
