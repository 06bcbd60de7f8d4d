/// @file performance.cpp
/// A finished run under a campaign's loss criterion: its outcome (classify)
/// and its performance, the criterion's continuous margin (performance).
#include <algorithm>
#include <cmath>
#include <limits>

#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// The least target-end tension min_tension_below looks at: up to `before`,
/// or from `after` (the end of the capture window when neither is given) on.
double low_tension_floor(const LossCriterion::Condition& c, const RunResult& r) {
  if (!std::isnan(c.before)) return r.tension_floor.until(c.before);
  return r.tension_floor.from(std::isnan(c.after) ? r.metrics.capture_window_s : c.after);
}

bool tether_ended(const RunResult& r) {
  return std::any_of(r.events.begin(), r.events.end(), [](const Event& e) { return e.kind == EventKind::TetherEnd; });
}

/// The least target-end tension after the capture's first peak over that
/// peak: 0 at a slack, 1 never reached. 0 without a peak (nothing held).
double slack_margin(const RunMetrics& m) {
  if (!m.min_tension_after_first_peak_N || !(m.peak_tension_N > 0.0)) return 0.0;
  return *m.min_tension_after_first_peak_N / m.peak_tension_N;
}

/// The tether left on the drum at the end over what it held at the start.
double tether_end_margin(const RunMetrics& m, const Case& k) {
  const double stored0 = k.model.tether.length_total - k.model.tether.deployed_length;
  return stored0 > 0.0 ? 1.0 - m.deployed_length_final_m / stored0 : 0.0;
}

/// Condition c's margin, dimensionless: > 0 where it does not hold, 0 at
/// its boundary (a margin's definition is in campaign.hpp, performance()).
double margin(const LossCriterion::Condition& c, const RunResult& r, const Case& k, double settle_fraction) {
  const RunMetrics& m = r.metrics;
  switch (c.outcome) {
    case Outcome::Rupture: return m.safety_factor ? *m.safety_factor - 1.0 : kInf;
    case Outcome::Collision: {
      const double contact = k.model.platform.contact_distance;
      const double d0 = (k.model.target.position - k.model.platform.position).norm() - contact;
      return d0 > 0.0 ? (m.min_separation_m - contact) / d0 : 0.0;
    }
    case Outcome::AttachmentLost: {
      const double limit = k.model.target.attachment_angle_limit;
      return std::isfinite(limit) ? 1.0 - m.max_attachment_angle_rad.value_or(0.0) / limit : kInf;
    }
    case Outcome::SlackAfterCapture: return std::min(slack_margin(m), tether_end_margin(m, k));
    case Outcome::TetherEnd: return tether_end_margin(m, k);
    case Outcome::NotSettled: {
      const double band = settle_fraction * std::abs(m.initial_delta_v_mps);
      return band > 0.0 ? 1.0 - std::abs(m.final_delta_v_mps) / band : 0.0;
    }
    case Outcome::LongSlack:
      return m.first_slack_s ? 1.0 - m.longest_slack_s / c.value : 1.0 + slack_margin(m);
    case Outcome::LowTension:
      return low_tension_floor(c, r) / c.value - 1.0;
    default: return kInf;
  }
}


bool holds(const LossCriterion::Condition& c, const RunResult& r, double settle_fraction) {
  const RunMetrics& m = r.metrics;
  switch (c.outcome) {
    case Outcome::Rupture: return m.rupture;
    case Outcome::Collision: return m.collision;
    case Outcome::AttachmentLost: return r.end_reason == EndReason::AttachmentLimit;
    case Outcome::SlackAfterCapture: return m.first_slack_s || tether_ended(r);
    case Outcome::TetherEnd: return tether_ended(r);
    case Outcome::NotSettled:
      return std::abs(m.final_delta_v_mps) > settle_fraction * std::abs(m.initial_delta_v_mps);
    case Outcome::LongSlack: return m.longest_slack_s > c.value;
    case Outcome::LowTension:
      return low_tension_floor(c, r) < c.value;
    default: return false;
  }
}

}  // namespace

Outcome classify(const RunResult& r, const LossCriterion& loss, double settle_fraction) {
  for (const LossCriterion::Condition& c : loss.conditions)
    if (holds(c, r, settle_fraction)) return c.outcome;
  // The run's physical ends are named even when they are not losses.
  for (Outcome o : {Outcome::Rupture, Outcome::Collision, Outcome::AttachmentLost})
    if (holds({o}, r, settle_fraction)) return o;
  return holds({Outcome::NotSettled}, r, settle_fraction) ? Outcome::NotSettled : Outcome::Captured;
}


double performance(const RunResult& r, const Case& k, const LossCriterion& loss, double settle_fraction) {
  double g = kInf;
  for (const LossCriterion::Condition& c : loss.conditions) g = std::min(g, margin(c, r, k, settle_fraction));
  if (std::isnan(g)) g = kInf;
  return loss.lost(classify(r, loss, settle_fraction)) ? std::min(g, 0.0) : g;
}

}  // namespace tethersim
