#pragma once
/// @file summary.hpp
/// The run summary as JSON (the README's keys, SI units in the names) and as
/// human-readable text.
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "tethersim/model.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {

/// One scalar of a run's metrics: its name (the `run --json` key), unit and
/// value, unset where the run has none (no slack, a point-mass target).
struct RunMetricField {
  const char* name;
  const char* unit;
  std::function<std::optional<double>(const RunResult&)> get;
};
/// The run's scalar metrics, one line each: `run --json`, the run file's
/// /metrics, Python and (with the event count and the solver counters) the
/// campaigns' metric_fields() take them from here.
const std::vector<RunMetricField>& run_metric_fields();

nlohmann::json run_summary_json(const Case& c, const RunResult& r);
std::string run_summary_text(const Case& c, const RunResult& r);

}  // namespace tethersim

namespace tethersim {

/// Everything `tethersim linearize` reports (the README's keys A, B, C, poles,
/// controllability_rank, observability_rank, transfer_function, decoupler, and more).
nlohmann::json linearize_json(const Case& c);
std::string linearize_text(const nlohmann::json& j);

/// Relative tolerance of the cross-check between A (eq. 11) and the central
/// differences of the nonlinear residual: the differences carry O(h^2) and
/// O(eps/h) errors of about 1e-9 relative; the drum's regularised Coulomb
/// slope, sech^2(omega/omega_s)/omega_s, vanishes at the operating point.
inline constexpr double kLinearizationCheckTol = 1e-6;

}  // namespace tethersim
