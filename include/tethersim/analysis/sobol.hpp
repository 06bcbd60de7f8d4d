#pragma once
/// @file sobol.hpp
/// Variance-based global sensitivity: Sobol indices from a Saltelli design
/// (Saltelli 2002, 2010) with Jansen's estimators (Jansen 1999).
///
/// The design has N rows. Each row holds two base points a and b of the unit
/// cube (0,1)^d and d mixed points ab_i (a with its input i taken from b).
/// Run order: point k = row (d + 2) + m, with m = 0 for a, 1 for b and
/// 2 + i for ab_i. The base points are the 2d coordinates of one point of
/// the additive-recurrence (Kronecker, R_2d) low-discrepancy sequence, with
/// a seeded Cranley-Patterson shift. Each point is a function of
/// (k, d, seed) alone, so any thread count or resume gives the same design.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tethersim {

/// The unit-cube point k of a Saltelli design of d inputs.
std::vector<double> saltelli_point(long long k, int d, uint64_t seed);

struct SobolIndex {
  double value = 0.0;      ///< the estimate [-]
  double lo = 0.0, hi = 0.0;  ///< bootstrap 95 % percentile interval [-]
};

struct SobolIndices {
  std::vector<SobolIndex> first, total;  ///< per input
  double variance = 0.0;                 ///< of f over the base points
  size_t rows = 0;                       ///< rows used (those with every value finite)
};

/// Jansen's estimators from the design's values f (design order, rows x
/// (d + 2)), with V the variance of f over the a and b points:
/// S_i = 1 - sum_r (f(b_r) - f(ab_i,r))^2 / (2 N V),
/// ST_i = sum_r (f(a_r) - f(ab_i,r))^2 / (2 N V).
/// A row with a non-finite value is left out. The intervals come from
/// `bootstrap` resamples of the rows (seeded). The result is NaN without
/// two rows or without variance.
SobolIndices sobol_indices(const std::vector<double>& f, int d, int bootstrap = 1000, uint64_t seed = 1);

}  // namespace tethersim
