/// @file metric_table.cpp
/// The run's scalar metrics, one line each (run_metric_fields, summary.hpp):
/// apart from the JSON and text summaries so that the campaign readers
/// (and their fuzz targets) link it alone.
#include "tethersim/io/summary.hpp"

namespace tethersim {

const std::vector<RunMetricField>& run_metric_fields() {
  using R = const RunResult&;
  using O = std::optional<double>;
  static const std::vector<RunMetricField> fields = {
      {"peak_tension_N", "N", [](R r) -> O { return r.metrics.peak_tension_N; }},
      {"t_peak_tension_s", "s", [](R r) -> O { return r.metrics.t_peak_tension_s; }},
      {"peak_tension_drum_N", "N", [](R r) -> O { return r.metrics.peak_tension_drum_N; }},
      {"peak_tension_target_N", "N", [](R r) -> O { return r.metrics.peak_tension_target_N; }},
      {"peak_tension_before_slack_N", "N", [](R r) -> O { return r.metrics.peak_tension_before_slack_N; }},
      {"settling_time_s", "s", [](R r) { return r.metrics.settling_time_s; }},
      {"first_slack_s", "s", [](R r) { return r.metrics.first_slack_s; }},
      {"min_tension_after_first_peak_N", "N", [](R r) { return r.metrics.min_tension_after_first_peak_N; }},
      {"collision_time_s", "s", [](R r) { return r.metrics.collision_time_s; }},
      {"rupture_time_s", "s", [](R r) { return r.metrics.rupture_time_s; }},
      {"initial_delta_v_mps", "m/s", [](R r) -> O { return r.metrics.initial_delta_v_mps; }},
      {"final_delta_v_mps", "m/s", [](R r) -> O { return r.metrics.final_delta_v_mps; }},
      {"final_target_velocity_mps", "m/s", [](R r) -> O { return r.metrics.final_target_velocity_mps; }},
      {"deployed_length_final_m", "m", [](R r) -> O { return r.metrics.deployed_length_final_m; }},
      {"max_motor_voltage_V", "V", [](R r) -> O { return r.metrics.max_motor_voltage_V; }},
      {"max_motor_current_A", "A", [](R r) -> O { return r.metrics.max_motor_current_A; }},
      {"t_final_s", "s", [](R r) -> O { return r.metrics.t_final_s; }},
      // A rigid target (unset for a point mass).
      {"max_target_angular_rate_radps", "rad/s", [](R r) { return r.metrics.max_target_angular_rate_radps; }},
      {"final_target_angular_rate_radps", "rad/s", [](R r) { return r.metrics.final_target_angular_rate_radps; }},
      {"max_attachment_angle_rad", "rad", [](R r) { return r.metrics.max_attachment_angle_rad; }},
      {"max_platform_angular_rate_radps", "rad/s", [](R r) { return r.metrics.max_platform_angular_rate_radps; }},
      {"max_platform_attachment_angle_rad", "rad", [](R r) { return r.metrics.max_platform_attachment_angle_rad; }},
      // How long and how safe (unset: the tension never rose).
      {"slack_total_s", "s", [](R r) -> O { return r.metrics.slack_total_s; }},
      {"longest_slack_s", "s", [](R r) -> O { return r.metrics.longest_slack_s; }},
      {"safety_factor", "-", [](R r) { return r.metrics.safety_factor; }},
      {"safety_factor_drum", "-", [](R r) { return r.metrics.safety_factor_drum; }},
      {"safety_factor_target", "-", [](R r) { return r.metrics.safety_factor_target; }},
      {"min_separation_m", "m", [](R r) -> O { return r.metrics.min_separation_m; }},
      {"capture_window_s", "s", [](R r) -> O { return r.metrics.capture_window_s; }},
      {"min_tension_capture_window_N", "N", [](R r) -> O { return r.metrics.min_tension_capture_window_N; }},
  };
  return fields;
}

}  // namespace tethersim
