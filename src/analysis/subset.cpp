/// @file subset.cpp
/// Subset simulation with modified Metropolis chains (subset.hpp).
#include "tethersim/analysis/subset.hpp"

#include <Random123/boxmuller.hpp>
#include <Random123/philox.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace tethersim {
namespace {

constexpr double kZ95 = 1.959963984540054;  ///< the standard normal's 97.5 % quantile

/// The conditional-sampling proposal's correlation rho and spread
/// sqrt(1 - rho^2): rho = 0.8 (Papaioannou et al. 2015, who find 0.8-0.9
/// best; here, on the linear limit state at beta = 3.5, 0.8 gave the least
/// c.o.v. in 2 and 10 inputs of 0.6, 0.8 and 0.9).
constexpr double kRho = 0.8;
const double kSpread = std::sqrt(1.0 - kRho * kRho);

/// The random numbers of evaluation `id`, input k: a standard normal z (a
/// level-0 coordinate, or a proposal's step) and a uniform w in (0, 1)
/// (input 0's: whether a candidate holds its state's source).
struct Draws {
  double z, w;
};
Draws draws(const SubsetOptions& o, long long id, int k) {
  r123::Philox4x32 gen;
  const r123::Philox4x32::key_type key = {{static_cast<uint32_t>(o.seed), static_cast<uint32_t>(o.seed >> 32)}};
  const uint64_t i = static_cast<uint64_t>(id);
  const r123::Philox4x32::ctr_type ctr = {
      {static_cast<uint32_t>(i), static_cast<uint32_t>(i >> 32), static_cast<uint32_t>(k), static_cast<uint32_t>(o.stream)}};
  const r123::Philox4x32::ctr_type r = gen(ctr, key);
  const uint64_t bits = (static_cast<uint64_t>(r[2]) << 32) | r[3];
  return {r123::boxmuller(r[0], r[1]).x, (static_cast<double>(bits >> 11) + 0.5) * 0x1.0p-53};
}

/// g for ordering: a failed evaluation (NaN) after every value.
double order_key(const SubsetValue& v) { return std::isnan(v.g) ? std::numeric_limits<double>::infinity() : v.g; }

/// One level's points, chain by chain: chains x states, chain-major.
struct Level {
  std::vector<SubsetPoint> points;
  long long chains = 0, states = 0;
};

/// Au & Beck's gamma of the indicators `in` over a level's chains (eq. 29 of
/// the 2001 paper): 2 sum_k (1 - k Nc / N) rho(k), rho from the chains'
/// lag-k correlation.
double chain_gamma(const std::vector<unsigned char>& in, long long chains, long long states, double p) {
  const double r0 = p * (1.0 - p);
  if (states < 2 || !(r0 > 0.0)) return 0.0;
  const double n = static_cast<double>(chains * states);
  double gamma = 0.0;
  for (long long k = 1; k < states; ++k) {
    double s = 0.0;
    for (long long c = 0; c < chains; ++c)
      for (long long t = 0; t + k < states; ++t)
        s += static_cast<double>(in[static_cast<size_t>(c * states + t)] & in[static_cast<size_t>(c * states + t + k)]);
    const double rk = s / (n - static_cast<double>(k * chains)) - p * p;
    gamma += 2.0 * (1.0 - static_cast<double>(k * chains) / n) * rk / r0;
  }
  return std::max(0.0, gamma);
}

/// The conditional probability of the indicators `in` over the level, its
/// c.o.v. and gamma into `l`.
void level_statistics(const Level& lv, const std::vector<unsigned char>& in, bool iid, SubsetLevel& l) {
  const double n = static_cast<double>(lv.points.size());
  const double p = static_cast<double>(std::accumulate(in.begin(), in.end(), 0LL)) / n;
  l.conditional_probability = p;
  l.gamma = iid ? 0.0 : chain_gamma(in, lv.chains, lv.states, p);
  l.cov = p > 0.0 ? std::sqrt((1.0 - p) / (n * p) * (1.0 + l.gamma)) : std::numeric_limits<double>::infinity();
}

/// Grows level j + 1 from the seeds of level j: chains of `states` states
/// within g <= b, each candidate rho u + sqrt(1 - rho^2) z. `next_id` is the first free evaluation id.
Level grow_chains(int d, const SubsetOptions& o, const SubsetEvaluator& evaluate, std::vector<SubsetPoint> seeds, double b,
                  long long states, long long& next_id, SubsetLevel& stats) {
  const long long chains = static_cast<long long>(seeds.size());
  Level lv;
  lv.chains = chains;
  lv.states = states;
  lv.points.resize(static_cast<size_t>(chains * states));
  for (long long c = 0; c < chains; ++c) lv.points[static_cast<size_t>(c * states)] = seeds[static_cast<size_t>(c)];
  long long accepted = 0, evaluated = 0;
  for (long long s = 1; s < states; ++s) {
    std::vector<long long> ids, which, sources;
    std::vector<std::vector<double>> cand;
    for (long long c = 0; c < chains; ++c) {
      const SubsetPoint& cur = lv.points[static_cast<size_t>(c * states + s - 1)];
      const long long id = next_id + (s - 1) * chains + c;
      std::vector<double> xi(static_cast<size_t>(d));
      for (int k = 0; k < d; ++k)
        xi[static_cast<size_t>(k)] = kRho * cur.u[static_cast<size_t>(k)] + kSpread * draws(o, id, k).z;
      lv.points[static_cast<size_t>(c * states + s)] = cur;  // repeated unless the candidate is taken
      ids.push_back(id);
      sources.push_back(draws(o, id, 0).w < o.hold_source ? cur.source : id);
      which.push_back(c);
      cand.push_back(std::move(xi));
    }
    std::vector<SubsetValue> val(ids.size());
    if (!ids.empty()) evaluate(ids, sources, cand, val);
    evaluated += static_cast<long long>(ids.size());
    for (size_t k = 0; k < ids.size(); ++k) {
      if (!(val[k].g <= b)) continue;  // NaN: never in a domain
      SubsetPoint& p = lv.points[static_cast<size_t>(which[k] * states + s)];
      p = {ids[k], sources[k], 0, std::move(cand[k]), val[k]};
      ++accepted;
    }
  }
  next_id += (states - 1) * chains;
  stats.evaluations = evaluated;
  stats.acceptance = static_cast<double>(accepted) / static_cast<double>(chains * (states - 1));
  return lv;
}

/// Level 0: N plain draws u ~ N(0, I), ids 0 .. N - 1, one batch.
Level first_level(int d, const SubsetOptions& o, const SubsetEvaluator& evaluate) {
  const long long n = o.per_level;
  std::vector<long long> ids(static_cast<size_t>(n));
  std::vector<std::vector<double>> u(static_cast<size_t>(n), std::vector<double>(static_cast<size_t>(d)));
  for (long long i = 0; i < n; ++i) {
    ids[static_cast<size_t>(i)] = i;
    for (int k = 0; k < d; ++k) u[static_cast<size_t>(i)][static_cast<size_t>(k)] = draws(o, i, k).z;
  }
  std::vector<SubsetValue> val(static_cast<size_t>(n));
  evaluate(ids, ids, u, val);
  Level lv;
  lv.chains = n;
  lv.states = 1;
  for (long long i = 0; i < n; ++i)
    lv.points.push_back({i, i, 0, std::move(u[static_cast<size_t>(i)]), val[static_cast<size_t>(i)]});
  return lv;
}

void check_options(int d, const SubsetOptions& o) {
  const double nc = static_cast<double>(o.per_level) * o.level_probability, ns = 1.0 / o.level_probability;
  if (d < 1) throw std::invalid_argument("subset simulation needs at least one input");
  if (!(o.level_probability > 0.0 && o.level_probability < 1.0))
    throw std::invalid_argument("the level probability must lie in (0, 1)");
  if (std::abs(ns - std::round(ns)) > 1e-9 || std::abs(nc - std::round(nc)) > 1e-6 || std::round(nc) < 1.0)
    throw std::invalid_argument("1 / level probability and samples per level x level probability must be whole numbers "
                                "(got " + std::to_string(ns) + " and " + std::to_string(nc) + ")");
  if (o.max_levels < 1) throw std::invalid_argument("at least one level");
  if (!(o.hold_source >= 0.0 && o.hold_source <= 1.0)) throw std::invalid_argument("hold_source must lie in [0, 1]");
}

/// The lognormal 95 % limits of p with c.o.v. cov.
std::pair<double, double> lognormal_interval(double p, double cov) {
  if (!(p > 0.0)) return {0.0, 0.0};
  const double s = std::sqrt(std::log1p(cov * cov));
  return {p * std::exp(-kZ95 * s), p * std::exp(kZ95 * s)};
}

/// The last level's answer: P = (product of the levels before) x the
/// fraction of its points lost, and the bound P(F_m) (p_last: the
/// fraction in the next domain, F itself when reached).
void conclude(const Level& lv, double product, double p_last, double cov, bool reached, SubsetResult& res) {
  const double lost = static_cast<double>(
      std::count_if(lv.points.begin(), lv.points.end(), [](const SubsetPoint& p) { return p.value.failed; }));
  res.reached = reached;
  res.probability = product * lost / static_cast<double>(lv.points.size());
  res.bound = product * p_last;
  res.cov = cov;
  std::tie(res.lo, res.hi) = lognormal_interval(res.probability, res.cov);
  res.bound_hi = lognormal_interval(res.bound, res.cov).second;
}

}  // namespace

SubsetResult subset_simulation(int d, const SubsetOptions& o, const SubsetEvaluator& evaluate_points) {
  check_options(d, o);
  long long nan_values = 0;
  const SubsetEvaluator evaluate = [&](const std::vector<long long>& ids, const std::vector<long long>& sources,
                                       const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out) {
    evaluate_points(ids, sources, u, out);
    for (const SubsetValue& v : out) nan_values += std::isnan(v.g);
  };
  const long long n = o.per_level, nc = std::llround(static_cast<double>(n) * o.level_probability),
                  ns = std::llround(1.0 / o.level_probability);
  SubsetResult res;
  Level lv = first_level(d, o, evaluate);
  long long next_id = n;
  double product = 1.0, cov2 = 0.0;
  SubsetLevel stats;
  stats.evaluations = n;
  stats.acceptance = std::numeric_limits<double>::quiet_NaN();
  for (int j = 0;; ++j) {
    for (SubsetPoint& p : lv.points) p.level = j;
    std::vector<const SubsetPoint*> order;
    for (const SubsetPoint& p : lv.points) order.push_back(&p);
    std::stable_sort(order.begin(), order.end(), [](const SubsetPoint* a, const SubsetPoint* b) {
      const double ka = order_key(a->value), kb = order_key(b->value);
      return ka < kb || (ka == kb && a->id < b->id);
    });
    const long long in_zero = std::count_if(lv.points.begin(), lv.points.end(), [](const SubsetPoint& p) { return p.value.g <= 0.0; });
    const bool last = in_zero >= nc || j + 1 >= o.max_levels;
    const bool reached = in_zero >= nc;
    // The next domain: F at the last level, else g <= b midway between the
    // Nc-th and the next point (the Nc-th alone when the next failed).
    const double gc = order_key(order[static_cast<size_t>(nc - 1)]->value),
                 gn = order_key(order[static_cast<size_t>(std::min(nc, n - 1))]->value);
    const double b = reached ? 0.0 : (std::isfinite(gn) && nc < n ? 0.5 * (gc + gn) : gc);
    std::vector<unsigned char> in;
    for (const SubsetPoint& p : lv.points)
      in.push_back(static_cast<unsigned char>(reached ? p.value.failed : p.value.g <= b));
    stats.threshold = b;
    level_statistics(lv, in, j == 0, stats);
    res.levels.push_back(stats);
    res.points.insert(res.points.end(), lv.points.begin(), lv.points.end());
    res.evaluations += stats.evaluations;
    cov2 += stats.cov * stats.cov;
    if (last) {
      conclude(lv, product, stats.conditional_probability, std::sqrt(cov2), reached, res);
      break;
    }
    product *= stats.conditional_probability;
    if (!(gc < std::numeric_limits<double>::infinity()))
      throw std::runtime_error("subset simulation: fewer than N p0 evaluations of level " + std::to_string(j) +
                               " gave a value; no next level can be seeded");
    std::vector<SubsetPoint> seeds;
    for (long long c = 0; c < nc; ++c) seeds.push_back(*order[static_cast<size_t>(c)]);
    stats = SubsetLevel{};
    lv = grow_chains(d, o, evaluate, std::move(seeds), b, ns, next_id, stats);
  }
  res.failed_evaluations = nan_values;
  return res;
}

}  // namespace tethersim
