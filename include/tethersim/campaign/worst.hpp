#pragma once
/// @file worst.hpp
/// The worst case of a campaign (`tethersim worst`): the inputs, inside the
/// bounds of its dispersions and grid axes, where one arm's metric is
/// largest (or least). Every corner of the bounds' box first, then a
/// bounded derivative-free local search (NLopt's BOBYQA; COBYLA for one
/// input) from the worst corner; each evaluation is a full run.
#include <atomic>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

struct WorstOptions {
  std::string metric;          ///< a metric_fields() name
  bool minimize = false;       ///< the least value is the worst (a safety factor, a separation)
  std::string arm;             ///< the arm whose runs count; empty: the campaign's first
  double sigmas = 3.0;         ///< normal and lognormal dispersions are bounded at mean -+ sigmas std
  int max_evaluations = 200;   ///< runs in all, corners included
  double xtol = 1e-3;          ///< the local search stops when a step is below this fraction of each range
  int threads = 1;             ///< the corners' runs in parallel (the local search is sequential)
  const std::atomic<bool>* cancel = nullptr;
  /// After each evaluation: (evaluations, budget, the worst value so far); may be empty.
  std::function<void(int, int, double)> progress;
};

/// One input of the search: a dispersed or gridded key (Campaign::input_names()).
struct WorstInput {
  std::string name;
  double lo = 0.0, hi = 0.0;  ///< its bounds
  std::string bound;          ///< where they come from ("uniform", "mean -+ 3 std", "grid", ...)
  bool searched = true;       ///< false: a choice or integer input, held at its worst corner's value
  double value = 0.0;         ///< at the worst case
};

/// One run of the search.
struct WorstEvaluation {
  std::vector<double> inputs;  ///< input_names() order
  double value = std::numeric_limits<double>::quiet_NaN();  ///< the metric; NaN when the run failed
  RunStatus status = RunStatus::Ok;
  std::string message;
  bool corner = true;          ///< a corner; false: the local search's
};

struct WorstResult {
  std::string metric, unit, arm;
  size_t field = 0;                 ///< the metric's index in metric_fields()
  bool minimize = false;
  std::vector<WorstInput> inputs;
  double value = std::numeric_limits<double>::quiet_NaN();  ///< the metric at the worst case
  size_t worst = 0;                 ///< its index in history
  int corners = 0, failures = 0;
  std::string local;                ///< what the local search did and why it stopped
  std::vector<WorstEvaluation> history;
  Case worst_case;                  ///< the case of the worst draw, with its TOML
};

/// InputError for an unknown metric or arm, a campaign with no input, or
/// more corners than the budget. Runs that fail are recorded and skipped.
WorstResult find_worst(const Campaign& c, const WorstOptions& o);

}  // namespace tethersim
