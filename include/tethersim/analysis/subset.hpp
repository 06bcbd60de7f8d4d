#pragma once
/// @file subset.hpp
/// Rare-event probabilities by subset simulation (Au & Beck 2001): P(F) as
/// a product of conditional probabilities of nested domains
/// F_1 ⊃ F_2 ⊃ ... ⊃ F, F_j = {g(u) <= b_j}, in the standard-normal space
/// of the inputs u.
///
/// Level 0 draws N points u ~ N(0, I). Each next level keeps the N p0 points
/// of least g (the seeds: b_j lies midway between the N p0-th and the next
/// g), and grows a Markov chain of 1/p0 states from each by modified
/// Metropolis in its conditional-sampling form (Papaioannou, Betz, Zwirglmaier
/// & Straub 2015): the candidate is xi = rho u + sqrt(1 - rho^2) z, z ~ N(0, I),
/// which leaves N(0, I) invariant, so every component is taken; the
/// candidate is taken when g(xi) <= b_j, otherwise the chain repeats its
/// state. rho = 0.8. The levels stop when at least N p0 points are in F:
/// P = p0^(m-1) N_F / N.
///
/// Every random number is Philox on (seed, stream, evaluation id, input),
/// and the evaluations of one chain step are one batch, so the result is a
/// function of (seed, stream, N, p0, g) alone, whatever evaluates the batch.
#include <cstdint>
#include <functional>
#include <vector>

namespace tethersim {

struct SubsetOptions {
  long long per_level = 1000;      ///< N, points per level
  double level_probability = 0.1;  ///< p0; N p0 and 1/p0 integers
  int max_levels = 10;             ///< levels at most, level 0 included
  uint64_t seed = 1;
  uint64_t stream = 0;  ///< another chain of random numbers under the same seed (one per campaign arm)
  /// The probability that a candidate keeps its state's source (the id
  /// whose unlisted random inputs, a run's sensor noise, it runs with);
  /// otherwise its source is its own id, a fresh draw of them. 0: always
  /// fresh. Either way a valid Metropolis step on (u, source): the source's
  /// proposal is symmetric under its uniform prior.
  double hold_source = 0.0;
};

/// What an evaluation gives: the performance g (<= 0 in F; NaN: a failed
/// evaluation, never in any domain) and whether the point is in F. The
/// caller guarantees `failed` implies g <= 0.
struct SubsetValue {
  double g = 0.0;
  bool failed = false;
};

/// Evaluates a batch: point k has evaluation id ids[k] (0, 1, ... in the
/// order the algorithm asks for them), source sources[k] (its own id, or
/// the id whose unlisted inputs it holds: SubsetOptions::hold_source) and coordinates u[k]. Fills out[k]. May run
/// the batch in parallel.
using SubsetEvaluator =
    std::function<void(const std::vector<long long>& ids, const std::vector<long long>& sources,
                       const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out)>;

struct SubsetPoint {
  long long id = 0;      ///< the evaluation that gave it
  long long source = 0;  ///< the id whose unlisted inputs it ran with (id itself, or held from its chain)
  int level = 0;
  std::vector<double> u;
  SubsetValue value;
};

struct SubsetLevel {
  double threshold = 0.0;               ///< b_j: the next domain is g <= b_j (0 at the last level: F)
  double conditional_probability = 0.0; ///< p_j: the fraction of this level's points in the next domain
  double cov = 0.0;                     ///< of p_j, with the chains' correlation (gamma)
  double gamma = 0.0;                   ///< Au & Beck's chain-correlation factor (0 at level 0)
  double acceptance = 0.0;              ///< of the chains' candidates (NaN at level 0)
  long long evaluations = 0;            ///< run at this level
};

struct SubsetResult {
  double probability = 0.0;  ///< P(F)
  double cov = 0.0;          ///< sqrt(sum_j cov_j^2): the levels taken as uncorrelated
  double lo = 0.0, hi = 0.0; ///< 95 % interval, lognormal: P exp(-+1.96 sqrt(ln(1 + cov^2)))
  bool reached = false;      ///< the last level reached F; otherwise P(F) <= `bound`
  double bound = 0.0;        ///< P(F_m), the last intermediate domain's probability (F ⊂ F_m)
  double bound_hi = 0.0;     ///< its 95 % upper limit: the upper bound of P(F) when not reached
  long long evaluations = 0;
  long long failed_evaluations = 0;  ///< NaN values
  std::vector<SubsetLevel> levels;
  std::vector<SubsetPoint> points;  ///< every level's points (seeds repeated in the level they seed)
};

/// Subset simulation over d standard-normal inputs. Throws std::invalid_argument
/// for options it cannot honour (N p0 or 1/p0 not an integer, d < 1).
SubsetResult subset_simulation(int d, const SubsetOptions& opt, const SubsetEvaluator& evaluate);

}  // namespace tethersim
