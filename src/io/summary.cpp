#include "tethersim/io/summary.hpp"

#include <cmath>
#include <set>
#include <sstream>

namespace tethersim {
namespace {

template <typename T>
nlohmann::json opt(const std::optional<T>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

}  // namespace

nlohmann::json run_summary_json(const Case& c, const RunResult& r) {
  const RunMetrics& m = r.metrics;
  nlohmann::json j;
  j["case"] = c.name;
  for (const RunMetricField& f : run_metric_fields()) j[f.name] = opt(f.get(r));
  j["collision"] = m.collision;
  j["rupture"] = m.rupture;
  j["end_reason"] = end_reason_name(r.end_reason);
  j["segments"] = r.segments;
  // One physical event (every segment going slack within nanoseconds) can be
  // hundreds of mode switches: count the instants and the switches apart.
  std::set<double> instants;
  size_t switches = 0;
  for (const Event& e : r.events) {
    instants.insert(e.time);
    switches += e.kind == EventKind::Slack || e.kind == EventKind::Taut;
  }
  j["events"] = instants.size();
  j["mode_switches"] = switches;
  j["event_records"] = r.events.size();
  j["wall_time_s"] = r.wall_time_s;
  const SolverCounters& k = r.counters;
  nlohmann::json& solver = j["solver"] = nlohmann::json::object();
  for (const SolverCounterField& f : kSolverCounterFields)
    if (f.summarised) solver[f.name] = k.*f.member;
  return j;
}

std::string run_summary_text(const Case& c, const RunResult& r) {
  const RunMetrics& m = r.metrics;
  std::ostringstream o;
  o.precision(6);
  o << "case " << c.name << ": " << r.segments << " segment(s), ended at t = " << m.t_final_s << " s ("
    << end_reason_name(r.end_reason) << ")\n";
  o << "  peak tension        " << m.peak_tension_N << " N at " << m.t_peak_tension_s << " s\n";
  if (m.first_slack_s) o << "  first slack         " << *m.first_slack_s << " s\n";
  if (m.min_tension_after_first_peak_N)
    o << "  min tension after first peak " << *m.min_tension_after_first_peak_N << " N\n";
  if (m.collision) o << "  COLLISION at        " << *m.collision_time_s << " s\n";
  if (m.rupture) o << "  RUPTURE at          " << *m.rupture_time_s << " s\n";
  o << "  final delta v       " << m.final_delta_v_mps << " m/s; target velocity x " << m.final_target_velocity_mps
    << " m/s\n";
  o << "  paid out            " << m.deployed_length_final_m << " m\n";
  o << "  max motor |U|, |I|  " << m.max_motor_voltage_V << " V, " << m.max_motor_current_A << " A\n";
  if (m.max_target_angular_rate_radps)
    o << "  target max |omega|  " << *m.max_target_angular_rate_radps << " rad/s; max attachment angle "
      << m.max_attachment_angle_rad.value_or(std::nan("")) << " rad\n";
  if (m.max_platform_angular_rate_radps)
    o << "  platform max |omega| " << *m.max_platform_angular_rate_radps << " rad/s; max exit angle "
      << m.max_platform_attachment_angle_rad.value_or(std::nan("")) << " rad\n";
  const SolverCounters& k = r.counters;
  o << "  solver              " << k.steps << " steps, " << k.residual_evals << " residuals, " << k.jacobian_evals
    << " Jacobians, " << k.error_test_fails << " error-test fails, " << k.reinits << " re-initialisations; "
    << r.wall_time_s << " s wall\n";
  return o.str();
}

}  // namespace tethersim
