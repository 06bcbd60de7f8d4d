// Subset simulation (analysis/subset.hpp) on limit states with closed-form
// failure probabilities.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <stdexcept>

#include "tethersim/analysis/statistics.hpp"
#include "tethersim/analysis/subset.hpp"

namespace tethersim {
namespace {

using Limit = std::function<double(const std::vector<double>&)>;

/// An evaluator of g(u) = limit(u), lost where g <= 0.
SubsetEvaluator formula(const Limit& g) {
  return [g](const std::vector<long long>&, const std::vector<long long>&, const std::vector<std::vector<double>>& u,
             std::vector<SubsetValue>& out) {
    for (size_t k = 0; k < u.size(); ++k) {
      out[k].g = g(u[k]);
      out[k].failed = out[k].g <= 0.0;
    }
  };
}

/// g = beta - sum(u) / sqrt(n): P(g <= 0) = Phi(-beta) in any dimension.
Limit linear(double beta) {
  return [beta](const std::vector<double>& u) {
    double s = 0.0;
    for (double x : u) s += x;
    return beta - s / std::sqrt(static_cast<double>(u.size()));
  };
}

/// How many of `seeds` runs hold the true p inside their own 95 % interval.
int covered(int d, const Limit& g, double p, int seeds, long long n, double* mean_cov = nullptr) {
  int in = 0;
  double cov = 0.0;
  for (int s = 0; s < seeds; ++s) {
    SubsetOptions o;
    o.per_level = n;
    o.seed = 1000 + static_cast<uint64_t>(s);
    const SubsetResult r = subset_simulation(d, o, formula(g));
    EXPECT_TRUE(r.reached);
    in += r.lo <= p && p <= r.hi;
    cov += r.cov;
  }
  if (mean_cov) *mean_cov = cov / seeds;
  return in;
}

// The check: beta = 3.5 (P = Phi(-3.5) = 2.33e-4) in 2 and in 10
// standard normals, N = 1000 a level, p0 = 0.1: the true P inside the run's
// own 95 % interval in at least 45 of 50 seeds (90 %).
TEST(Subset, ALinearLimitStateInTwoAndTenInputsLiesInsideItsOwnIntervalInNinetyPercentOfSeeds) {
  const double p = normal_cdf(-3.5);
  for (int d : {2, 10}) {
    double cov = 0.0;
    const int in = covered(d, linear(3.5), p, 50, 1000, &cov);
    std::printf("linear beta 3.5, n = %d: %d of 50 intervals hold P = %.4g; mean c.o.v. %.3f\n", d, in, p, cov);
    EXPECT_GE(in, 45) << d;
    EXPECT_LT(cov, 0.5) << d;  // four levels of N = 1000: about 0.3 (Au & Beck 2001, Fig. 4)
  }
}

// Nonlinear: g = c - |u|^2 in 2 inputs, |u|^2 ~ chi^2_2, P = exp(-c/2);
// c = 2 ln 1000 gives P = 1e-3.
TEST(Subset, AQuadraticLimitStateMatchesTheChiSquareTail) {
  const double c = 2.0 * std::log(1000.0), p = std::exp(-0.5 * c);
  const Limit g = [c](const std::vector<double>& u) { return c - (u[0] * u[0] + u[1] * u[1]); };
  const int in = covered(2, g, p, 50, 1000);
  std::printf("quadratic, P = %.4g: %d of 50 intervals hold it\n", p, in);
  EXPECT_GE(in, 45);
}

TEST(Subset, AFrequentLossStopsAtTheFirstLevelAsPlainMonteCarlo) {
  // P = Phi(-1) = 0.159 > p0: level 0 alone, P the fraction lost among its N.
  SubsetOptions o;
  o.per_level = 2000;
  const SubsetResult r = subset_simulation(3, o, formula(linear(1.0)));
  ASSERT_EQ(r.levels.size(), 1u);
  EXPECT_EQ(r.evaluations, 2000);
  long long lost = 0;
  for (const SubsetPoint& p : r.points) lost += p.value.failed;
  EXPECT_EQ(r.probability, static_cast<double>(lost) / 2000.0);
  // Binomial c.o.v. at level 0 (gamma = 0).
  EXPECT_DOUBLE_EQ(r.cov, std::sqrt((1.0 - r.probability) / (2000.0 * r.probability)));
  EXPECT_NEAR(r.probability, normal_cdf(-1.0), 4.0 * r.cov * r.probability);
}

TEST(Subset, TheResultIsAFunctionOfTheSeedAndTheValuesAlone) {
  SubsetOptions o;
  o.per_level = 500;
  o.seed = 7;
  const SubsetResult a = subset_simulation(4, o, formula(linear(3.0)));
  // The same values evaluated one point at a time, in reverse order.
  const SubsetEvaluator one_by_one = [](const std::vector<long long>& ids, const std::vector<long long>& src,
                                        const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out) {
    for (size_t k = u.size(); k-- > 0;) {
      std::vector<SubsetValue> v(1);
      formula(linear(3.0))({ids[k]}, {src[k]}, {u[k]}, v);
      out[k] = v[0];
    }
  };
  const SubsetResult b = subset_simulation(4, o, one_by_one);
  EXPECT_EQ(a.probability, b.probability);
  EXPECT_EQ(a.evaluations, b.evaluations);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t k = 0; k < a.points.size(); ++k) EXPECT_EQ(a.points[k].u, b.points[k].u);
  o.stream = 1;  // another arm: other chains
  EXPECT_NE(subset_simulation(4, o, formula(linear(3.0))).probability, a.probability);
}

TEST(Subset, TheChainsStayInTheirDomainAndEveryEvaluationIdIsNew) {
  SubsetOptions o;
  o.per_level = 1000;
  std::vector<long long> seen;
  const SubsetEvaluator record = [&](const std::vector<long long>& ids, const std::vector<long long>& src,
                                     const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out) {
    seen.insert(seen.end(), ids.begin(), ids.end());
    formula(linear(3.5))(ids, src, u, out);
  };
  const SubsetResult r = subset_simulation(2, o, record);
  std::vector<long long> sorted = seen;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end());
  EXPECT_EQ(static_cast<long long>(seen.size()), r.evaluations);
  ASSERT_GE(r.levels.size(), 3u);
  for (const SubsetPoint& p : r.points)
    if (p.level > 0) EXPECT_LE(p.value.g, r.levels[static_cast<size_t>(p.level - 1)].threshold) << p.id;
  for (size_t j = 1; j < r.levels.size(); ++j) {
    EXPECT_LT(r.levels[j].threshold, r.levels[j - 1].threshold);
    EXPECT_GT(r.levels[j].acceptance, 0.2);  // rho = 0.8 in 2-D: about 0.5 (measured)
  }
}

TEST(Subset, ACandidateHoldsItsStatesSourceAtTheStatedRateAndLevelZeroRunsItsOwn) {
  // hold_source = 0.8: about 80 % of the chains' candidates run with their
  // state's source (an earlier id), the rest with their own; none at 0.
  for (double hold : {0.0, 0.8}) {
    SubsetOptions o;
    o.per_level = 1000;
    o.hold_source = hold;
    long long held = 0, candidates = 0;
    const SubsetEvaluator count = [&](const std::vector<long long>& ids, const std::vector<long long>& src,
                                      const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out) {
      for (size_t k = 0; k < ids.size(); ++k) {
        EXPECT_LE(src[k], ids[k]);
        if (ids[k] < 1000) EXPECT_EQ(src[k], ids[k]);  // level 0
        if (ids[k] >= 1000) ++candidates, held += src[k] != ids[k];
      }
      formula(linear(3.5))(ids, src, u, out);
    };
    const SubsetResult r = subset_simulation(2, o, count);
    const double rate = static_cast<double>(held) / static_cast<double>(candidates);
    // Binomial: 4 standard deviations of the rate over the candidates.
    EXPECT_NEAR(rate, hold, 4.0 * std::sqrt(0.8 * 0.2 / static_cast<double>(candidates)) + 1e-12) << hold;
    for (const SubsetPoint& p : r.points) EXPECT_LE(p.source, p.id);
  }
  SubsetOptions bad;
  bad.hold_source = 1.5;
  EXPECT_THROW(subset_simulation(2, bad, formula(linear(3.0))), std::invalid_argument);
}

TEST(Subset, AnUnreachedLossGivesAnUpperBoundThatHoldsIt) {
  // beta = 6 (P = 9.9e-10) with 3 levels of p0 = 0.1: P(F) <= P(F_3) ~ 1e-3.
  SubsetOptions o;
  o.per_level = 1000;
  o.max_levels = 3;
  const SubsetResult r = subset_simulation(2, o, formula(linear(6.0)));
  EXPECT_FALSE(r.reached);
  EXPECT_EQ(r.levels.size(), 3u);
  EXPECT_GT(r.bound, normal_cdf(-6.0));
  EXPECT_GT(r.bound_hi, r.bound);
  EXPECT_NEAR(std::log10(r.bound), -3.0, 0.3);
}

TEST(Subset, FailedEvaluationsAreInNoDomainAndAreCounted) {
  // A region that fails to evaluate (NaN), away from the failure domain.
  const Limit g = [](const std::vector<double>& u) {
    return u[1] > 1.0 ? std::numeric_limits<double>::quiet_NaN() : 3.0 - u[0];
  };
  SubsetOptions o;
  o.per_level = 1000;
  const SubsetResult r = subset_simulation(2, o, formula(g));
  EXPECT_GT(r.failed_evaluations, 0);
  for (const SubsetPoint& p : r.points) EXPECT_FALSE(std::isnan(p.value.g) && p.level > 0);
  // P(u0 >= 3, u1 <= 1) = Phi(-3) Phi(1).
  const double p = normal_cdf(-3.0) * normal_cdf(1.0);
  EXPECT_NEAR(r.probability, p, 3.0 * r.cov * p);
}

TEST(Subset, OptionsItCannotHonourAreRefused) {
  SubsetOptions o;
  o.per_level = 105;  // 10.5 seeds
  EXPECT_THROW(subset_simulation(2, o, formula(linear(3.0))), std::invalid_argument);
  o.per_level = 100;
  o.level_probability = 0.3;  // 1/p0 not whole
  EXPECT_THROW(subset_simulation(2, o, formula(linear(3.0))), std::invalid_argument);
  o.level_probability = 0.1;
  EXPECT_THROW(subset_simulation(0, o, formula(linear(3.0))), std::invalid_argument);
}

}  // namespace
}  // namespace tethersim
