#pragma once
/// @file summary.hpp
/// The run summary as JSON (keys of SPEC.md, SI units in the names) and as
/// human-readable text.
#include <nlohmann/json.hpp>
#include <string>

#include "tethersim/model.hpp"
#include "tethersim/simulation.hpp"

namespace tethersim {

nlohmann::json run_summary_json(const Case& c, const RunResult& r);
std::string run_summary_text(const Case& c, const RunResult& r);

}  // namespace tethersim
