#pragma once
/// @file statistics.hpp
/// The statistics of a campaign, as pure functions of the samples (in sample
/// order, so every thread count gives the same bits). Non-finite values are
/// left out of every statistic.
#include <cstddef>
#include <vector>

namespace tethersim {

/// A distribution-free confidence interval of a quantile: the order
/// statistics [x_(l), x_(u)] (1-based) whose coverage
/// P(l <= B < u), B ~ Binomial(n, q), is at least the level, the two tails
/// left out at most (1 - level)/2 each. It exists only from n = min_count on.
struct QuantileInterval {
  bool available = false;
  double lo = 0.0, hi = 0.0;  ///< x_(l), x_(u); NaN when not available
  size_t l = 0, u = 0;        ///< the order statistics' ranks (1-based)
  double coverage = 0.0;      ///< P(l <= B < u), exact
  size_t min_count = 0;       ///< the smallest n with an interval at this q and level
};

/// The interval of quantile q in (0, 1) of sorted values at `level` (0.95).
QuantileInterval quantile_interval(const std::vector<double>& sorted, double q, double level = 0.95);

struct Summary {
  size_t count = 0;        ///< finite values used
  double mean = 0.0, std = 0.0, min = 0.0, max = 0.0;  ///< std: sample standard deviation (n - 1)
  double p01 = 0.0, p50 = 0.0, p99 = 0.0;               ///< percentiles, linear between order statistics
  QuantileInterval p01_ci95, p50_ci95, p99_ci95;        ///< their 95 % intervals (quantile_interval)
};

/// Summary of the finite values in x (all NaN when there are none).
Summary summarize(const std::vector<double>& x);

/// Percentile q in [0, 1] of sorted values, linear between order statistics
/// (position q (n - 1), as numpy's default).
double percentile_sorted(const std::vector<double>& sorted, double q);

/// Wilson score interval for k successes in n trials at z (1.96 for 95 %).
struct Interval {
  double p, lo, hi;
};
Interval wilson(size_t k, size_t n, double z = 1.959963984540054);

/// Two binary outcomes on the same n samples (a: arm A, b: arm B), e.g. the
/// loss of the capture under two controllers on the same draws.
struct PairedProportions {
  size_t n = 0;
  size_t both = 0, only_a = 0, only_b = 0;  ///< concordant positives and the two discordant counts
  double pa = 0.0, pb = 0.0;                ///< marginal proportions
  double difference = 0.0;                  ///< pb - pa
  double lo = 0.0, hi = 0.0;                ///< interval of pb - pa (Newcombe 1998, method 10: Wilson score of each
                                            ///< marginal, combined with the pairs' phi correlation)
  double mcnemar_p = 1.0;                   ///< exact two-sided McNemar test (binomial on the discordant pairs)
};
PairedProportions paired_proportions(const std::vector<unsigned char>& a, const std::vector<unsigned char>& b,
                                     double z = 1.959963984540054);

/// Spearman rank correlation of the pairs where both are finite (ties get
/// their average rank); NaN with fewer than 3 pairs or a constant side.
/// The standard normal's CDF and its inverse (Newton on erfc from a
/// logistic start; to a few ulps of the CDF). normal_quantile(p) for p in (0, 1).
double normal_cdf(double x);
double normal_quantile(double p);

double spearman(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace tethersim
