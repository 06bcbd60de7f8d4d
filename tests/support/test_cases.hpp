#pragma once
// Shared helpers for the test suite: the paper's Table 1 case, built in code
// so a unit test does not depend on a file's contents.
#include <cstdio>
#include <string>
#include <vector>

#include "tethersim/io/case_reader.hpp"

namespace tethersim::testing {

/// Table 1 with the drum braked, v1 = 0, v2 = -2 m/s (paper §5, Fig. 3).
inline std::string table1_toml(double t_end = 5.0) {
  return R"(
[simulation]
t_end = )" + std::to_string(t_end) + R"(
output_dt = 0.01
[platform]
mass = 2000.0
position = [150.0, 0.0, 0.0]
velocity = [0.0, 0.0, 0.0]
[target]
mass = 100.0
position = [0.0, 0.0, 0.0]
velocity = [-2.0, 0.0, 0.0]
[tether]
length_total = 300.0
deployed_length = 150.0
radius = 0.0005
youngs_modulus = 62.0e9
damping = 1.2
fracture_tension = 2041.0
[drum]
radius = 0.3
inertia = 1.32e-3
viscous_friction = 8.9e-5
coulomb_torque = 8.31e-2
roller_friction = 0.1
brake = true
[motor]
torque_constant = 1.4e-2
inductance = 4.64e-5
resistance = 0.36
reduction = 12.0
efficiency = 0.81
)";
}

inline Case table1_case(const std::vector<std::string>& overrides = {}, double t_end = 5.0) {
  return parse_case(table1_toml(t_end), "table1.toml", overrides);
}

/// A TOML array of the values, each to 17 significant digits (exact).
inline std::string toml_vector(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) {
    char b[40];
    std::snprintf(b, sizeof b, "%.17g", v[i]);
    s += (i ? ", " : "") + std::string(b);
  }
  return s + "]";
}

/// table1_case at rtol = 1e-12, atol = 1e-13 (before the overrides given):
/// the tolerances of the tests on first integrals.
inline Case tight_table1_case(std::vector<std::string> set, double t_end) {
  set.insert(set.begin(), {"simulation.rtol=1e-12", "simulation.atol=1e-13"});
  return table1_case(set, t_end);
}

inline std::string source_path(const std::string& rel) { return std::string(TETHERSIM_SOURCE_DIR) + "/" + rel; }

}  // namespace tethersim::testing
