/// @file worst.cpp
/// The worst case of a campaign: the corners of its inputs' bounds, then a
/// bounded local search from the worst of them (worst.hpp).
#include "tethersim/campaign/worst.hpp"

#include <algorithm>
#include <cmath>
#include <nlopt.hpp>

#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

/// Most inputs whose corners are enumerated: 2^20 runs is beyond any budget.
constexpr int kMaxCornerInputs = 20;
/// The local search's first steps, as a fraction of each input's range.
constexpr double kInitialStep = 0.25;

/// The bounds of one dispersion.
WorstInput dispersion_bounds(const Dispersion& d, double sigmas) {
  WorstInput w;
  w.name = d.key;
  const std::string k = number_text(sigmas);
  switch (d.distribution) {
    case Distribution::Normal:
      w = {d.key, d.mean - sigmas * d.std, d.mean + sigmas * d.std, "normal: mean -+ " + k + " std"};
      break;
    case Distribution::TruncatedNormal: w = {d.key, d.min, d.max, "truncated normal: its bounds"}; break;
    case Distribution::Uniform: w = {d.key, d.min, d.max, "uniform: its bounds"}; break;
    case Distribution::Lognormal:
      w = {d.key, std::exp(d.mu - sigmas * d.sigma), std::exp(d.mu + sigmas * d.sigma),
           "lognormal: exp(mu -+ " + k + " sigma)"};
      break;
    case Distribution::Choice: {
      const auto [lo, hi] = std::minmax_element(d.values.begin(), d.values.end());
      w = {d.key, *lo, *hi, "choice: its least and largest values", false};
      break;
    }
  }
  if (d.integer) w.searched = false;
  return w;
}

std::vector<WorstInput> search_bounds(const Campaign& c, double sigmas) {
  std::vector<WorstInput> out;
  for (const Dispersion& d : c.dispersions) out.push_back(dispersion_bounds(d, sigmas));
  for (const GridAxis& g : c.grid) {
    const auto [lo, hi] = std::minmax_element(g.values.begin(), g.values.end());
    out.push_back({g.key, *lo, *hi, "grid: its least and largest values", !g.integer});
  }
  return out;
}

class Search {
 public:
  Search(const Campaign& c, const WorstOptions& o, WorstResult& r) : c_(c), o_(o), r_(r) {
    const auto& f = metric_fields();
    auto it = std::find_if(f.begin(), f.end(), [&](const MetricField& m) { return o.metric == m.name; });
    if (it == f.end()) {
      std::string names;
      for (const MetricField& m : f) names += std::string(names.empty() ? "" : ", ") + m.name;
      throw InputError("--metric: unknown metric '" + printable(o.metric) + "'; the metrics are " + names);
    }
    field_ = static_cast<size_t>(it - f.begin());
    r.field = field_;
    r.metric = it->name;
    r.unit = it->unit;
    auto a = std::find_if(c.arms.begin(), c.arms.end(), [&](const Arm& x) { return o.arm.empty() || x.name == o.arm; });
    if (a == c.arms.end()) {
      std::string names;
      for (const Arm& x : c.arms) names += std::string(names.empty() ? "" : ", ") + x.name;
      throw InputError("--arm: the campaign has no arm '" + printable(o.arm) + "'; its arms are " + names);
    }
    arm_ = &*a;
    r.arm = a->name;
    r.minimize = o.minimize;
  }

  /// A run at inputs x; recorded, and the worst so far kept.
  double evaluate(const std::vector<double>& x, bool corner) {
    WorstEvaluation e = run(x);
    e.corner = corner;
    return record(std::move(e));
  }

  WorstEvaluation run(const std::vector<double>& x) const {
    WorstEvaluation e;
    e.inputs = x;
    Case k;
    try {
      k = draw_case(c_, draw_at(c_, 0, x), *arm_, false);
    } catch (const std::exception& ex) {
      e.status = RunStatus::InvalidInput;
      e.message = ex.what();
      return e;
    }
    RunOptions opt;
    opt.cancel = o_.cancel;
    opt.store_series = false;
    RunAttempt a = try_simulate(k, opt);
    e.status = a.status;
    e.message = a.message;
    if (a.status == RunStatus::Ok) e.value = metric_fields()[field_].get(a.result);
    return e;
  }

  double record(WorstEvaluation e) {
    if (e.status == RunStatus::Interrupted || (o_.cancel && o_.cancel->load()))
      throw InterruptedError("interrupted during the worst-case search (" + std::to_string(r_.history.size()) +
                             " runs recorded); nothing written");
    const double v = e.value;
    if (!std::isfinite(v)) ++r_.failures;
    if (std::isfinite(v) && (!std::isfinite(r_.value) || worse(v, r_.value))) {
      r_.value = v;
      r_.worst = r_.history.size();
    }
    r_.history.push_back(std::move(e));
    if (o_.progress) o_.progress(static_cast<int>(r_.history.size()), o_.max_evaluations, r_.value);
    return v;
  }

  bool worse(double a, double b) const { return o_.minimize ? a < b : a > b; }
  const Arm& arm() const { return *arm_; }

 private:
  const Campaign& c_;
  const WorstOptions& o_;
  WorstResult& r_;
  size_t field_ = 0;
  const Arm* arm_ = nullptr;
};

/// Every corner of the box, in parallel; recorded in corner order.
void corners(Search& s, const std::vector<WorstInput>& in, const std::vector<int>& spread, int threads) {
  const long long n = 1LL << spread.size();
  std::vector<WorstEvaluation> runs(static_cast<size_t>(n));
  std::vector<double> base;
  for (const WorstInput& w : in) base.push_back(w.lo);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (long long k = 0; k < n; ++k) {
    std::vector<double> x = base;
    for (size_t j = 0; j < spread.size(); ++j)
      if (k >> j & 1) x[static_cast<size_t>(spread[j])] = in[static_cast<size_t>(spread[j])].hi;
    runs[static_cast<size_t>(k)] = s.run(x);
  }
  for (WorstEvaluation& e : runs) s.record(std::move(e));
}

/// The local search's objective on the unit box of the searched inputs.
struct LocalObjective {
  Search& s;
  WorstResult& r;
  std::vector<double> start;  ///< the worst corner: the inputs the search does not move
  std::vector<int> dims;
  std::exception_ptr error;

  std::vector<double> inputs(const std::vector<double>& u) const {
    std::vector<double> x = start;
    for (size_t j = 0; j < dims.size(); ++j) {
      const WorstInput& w = r.inputs[static_cast<size_t>(dims[j])];
      x[static_cast<size_t>(dims[j])] = w.lo + std::clamp(u[j], 0.0, 1.0) * (w.hi - w.lo);
    }
    return x;
  }

  /// A failed run counts as the least worst value seen so far: never a
  /// worst case, and no infinity in the quadratic model. Any exception
  /// (an interrupt) stops NLopt and is rethrown after it.
  static double call(const std::vector<double>& u, std::vector<double>&, void* data) {
    LocalObjective& c = *static_cast<LocalObjective*>(data);
    try {
      const double v = c.s.evaluate(c.inputs(u), false);
      if (std::isfinite(v)) return v;
      double fill = c.r.value;
      for (const WorstEvaluation& e : c.r.history)
        if (std::isfinite(e.value) && c.s.worse(fill, e.value)) fill = e.value;
      return fill;
    } catch (...) {
      c.error = std::current_exception();
      throw nlopt::forced_stop();
    }
  }
};

/// The local search over the searched inputs from the worst corner.
std::string local_search(Search& s, WorstResult& r, const WorstOptions& o, const std::vector<int>& dims) {
  const int budget = o.max_evaluations - static_cast<int>(r.history.size());
  if (dims.empty()) return "none: no continuous input to search (choice and integer inputs stay at their corners)";
  if (!std::isfinite(r.value)) return "none: every corner's run failed";
  if (budget < 2) return "none: the corners took the whole budget of --max-evaluations";
  LocalObjective f{s, r, r.history[r.worst].inputs, dims, nullptr};
  const auto n = static_cast<unsigned>(dims.size());
  nlopt::opt opt(n == 1 ? nlopt::LN_COBYLA : nlopt::LN_BOBYQA, n);
  opt.set_lower_bounds(std::vector<double>(n, 0.0));
  opt.set_upper_bounds(std::vector<double>(n, 1.0));
  opt.set_initial_step(std::vector<double>(n, kInitialStep));
  opt.set_xtol_abs(o.xtol);
  opt.set_maxeval(budget);
  o.minimize ? opt.set_min_objective(LocalObjective::call, &f) : opt.set_max_objective(LocalObjective::call, &f);
  std::vector<double> u(n);
  for (unsigned j = 0; j < n; ++j) {
    const WorstInput& w = r.inputs[static_cast<size_t>(dims[j])];
    u[j] = (f.start[static_cast<size_t>(dims[j])] - w.lo) / (w.hi - w.lo);
  }
  double best = 0.0;
  nlopt::result res = nlopt::FAILURE;
  try {
    res = opt.optimize(u, best);
  } catch (const nlopt::forced_stop&) {
    if (f.error) std::rethrow_exception(f.error);
  } catch (const nlopt::roundoff_limited&) {
    return std::string(opt.get_algorithm_name()) + ": stopped at round-off";
  }
  if (f.error) std::rethrow_exception(f.error);
  const char* why = res == nlopt::MAXEVAL_REACHED ? "the budget of --max-evaluations ran out"
                    : res == nlopt::XTOL_REACHED  ? "steps below --xtol of each range"
                                                  : "converged";
  return std::string(opt.get_algorithm_name()) + ", from the worst corner: " + why;
}

}  // namespace

WorstResult find_worst(const Campaign& c, const WorstOptions& o) {
  WorstResult r;
  Search s(c, o, r);
  r.inputs = search_bounds(c, o.sigmas);
  if (r.inputs.empty()) throw InputError("a worst case needs inputs: the campaign has no [[dispersion]] and no [[grid]]");
  std::vector<int> spread, dims;  // inputs with a range; those the local search moves
  for (size_t j = 0; j < r.inputs.size(); ++j) {
    const WorstInput& w = r.inputs[j];
    if (!(w.hi > w.lo)) continue;
    spread.push_back(static_cast<int>(j));
    if (w.searched) dims.push_back(static_cast<int>(j));
  }
  if (static_cast<int>(spread.size()) > kMaxCornerInputs ||
      (1LL << spread.size()) > static_cast<long long>(o.max_evaluations))
    throw InputError(std::to_string(spread.size()) + " inputs with a range have 2^" + std::to_string(spread.size()) +
                     " corners, more than --max-evaluations " + std::to_string(o.max_evaluations) +
                     ": raise it (each corner is a run) or disperse fewer keys");
  corners(s, r.inputs, spread, std::max(1, o.threads));
  r.corners = static_cast<int>(r.history.size());
  r.local = local_search(s, r, o, dims);
  if (!std::isfinite(r.value)) throw RunError("every run of the worst-case search failed: " + r.history[0].message);
  const std::vector<double>& x = r.history[r.worst].inputs;
  for (size_t j = 0; j < r.inputs.size(); ++j) r.inputs[j].value = x[j];
  r.worst_case = draw_case(c, draw_at(c, 0, x), s.arm(), true);
  return r;
}

}  // namespace tethersim
