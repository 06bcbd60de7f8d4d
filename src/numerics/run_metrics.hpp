#pragma once
/// @file run_metrics.hpp
/// The metrics of a run (RunMetrics), kept up to date from every internal
/// step, output and event of the integration.
#include <limits>
#include <optional>

#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {

/// Running metrics, observed at every internal step, output and event.
class MetricsTracker {
 public:
  void observe(const Plant& p, double t, const double* y, const DiscreteState& ds);
  /// The peaks from a tension T in some segment at t, T_drum in segment 0
  /// and T_target in the last (0 where the segment is not one of those) [N].
  void observe_peaks(double t, double T, double T_drum, double T_target);

  RunMetrics m;
  TensionFloor floor;  ///< the target end's tension

 private:
  /// The slack stretches (slack_total_s, longest_slack_s).
  void observe_slack(double t, const DiscreteState& ds);
  /// The rigid bodies' rates and attachment angles (nothing for point masses).
  void observe_bodies(const Plant& p, const double* y);
  bool first_peak_found_ = false;
  std::optional<double> dv0_;  ///< |delta v| at t = 0 [m/s]
  double running_max_ = 0.0;
  double min_since_max_ = std::numeric_limits<double>::infinity();
  std::optional<double> slack_since_;  ///< when the current slack stretch began [s]
  double slack_closed_s_ = 0.0;        ///< the stretches that ended [s]
};

}  // namespace tethersim
