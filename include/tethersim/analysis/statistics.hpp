#pragma once
/// @file statistics.hpp
/// The statistics of a campaign, as pure functions of the samples (in sample
/// order, so every thread count gives the same bits). Non-finite values are
/// left out of every statistic.
#include <cstddef>
#include <vector>

namespace tethersim {

struct Summary {
  size_t count = 0;        ///< finite values used
  double mean = 0.0, std = 0.0, min = 0.0, max = 0.0;  ///< std: sample standard deviation (n - 1)
  double p01 = 0.0, p50 = 0.0, p99 = 0.0;               ///< percentiles, linear between order statistics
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

/// Spearman rank correlation of the pairs where both are finite (ties get
/// their average rank); NaN with fewer than 3 pairs or a constant side.
double spearman(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace tethersim
