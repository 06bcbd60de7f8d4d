/// @file sobol.cpp
/// The Saltelli design and Jansen's estimators of Sobol indices (sobol.hpp).
#include "tethersim/analysis/sobol.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace tethersim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// splitmix64: a seed's well-mixed 64 bits.
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// The R_D sequence's generator: phi_D, the positive root of x^(D+1) = x + 1.
double generalized_golden_ratio(int D) {
  double x = 2.0;
  for (int it = 0; it < 100; ++it) x = std::pow(1.0 + x, 1.0 / (D + 1));
  return x;
}

/// Jansen's estimates over the design rows `rows` (repeats allowed: a
/// bootstrap resample) into s1 and st; returns the variance of f over
/// their base points.
double estimate(const std::vector<double>& f, int d, const std::vector<size_t>& rows, std::vector<double>& s1,
                std::vector<double>& st) {
  const size_t w = static_cast<size_t>(d) + 2, n = rows.size();
  double mean = 0.0;
  for (size_t r : rows) mean += f[r * w] + f[r * w + 1];
  mean /= static_cast<double>(2 * n);
  double var = 0.0;
  for (size_t r : rows)
    for (size_t m = 0; m < 2; ++m) var += (f[r * w + m] - mean) * (f[r * w + m] - mean);
  var /= static_cast<double>(2 * n - 1);
  s1.assign(static_cast<size_t>(d), kNaN);
  st.assign(static_cast<size_t>(d), kNaN);
  if (!(var > 0.0)) return var;
  for (int i = 0; i < d; ++i) {
    double sb = 0.0, sa = 0.0;
    for (size_t row : rows) {
      const size_t base = row * w;
      const double fab = f[base + 2 + static_cast<size_t>(i)];
      sb += (f[base + 1] - fab) * (f[base + 1] - fab);
      sa += (f[base] - fab) * (f[base] - fab);
    }
    s1[static_cast<size_t>(i)] = 1.0 - sb / (2.0 * static_cast<double>(n) * var);
    st[static_cast<size_t>(i)] = sa / (2.0 * static_cast<double>(n) * var);
  }
  return var;
}

}  // namespace

std::vector<double> saltelli_point(long long k, int d, uint64_t seed) {
  const long long row = k / (d + 2);
  const int m = static_cast<int>(k % (d + 2));
  const int D = 2 * d;
  const double g = 1.0 / generalized_golden_ratio(D);
  std::vector<double> base(static_cast<size_t>(D));
  double a = 1.0;
  for (int j = 0; j < D; ++j) {
    a *= g;  // alpha_j = g^(j+1)
    const double shift = static_cast<double>(mix(seed * 0x100000001b3ULL + static_cast<uint64_t>(j)) >> 11) * 0x1p-53;
    const double x = std::fmod(shift + static_cast<double>(row + 1) * a, 1.0);
    base[static_cast<size_t>(j)] = x > 0.0 ? x : 0.5;  // never 0: the inverse CDFs need (0, 1)
  }
  std::vector<double> p(base.begin(), base.begin() + d);
  if (m == 1) p.assign(base.begin() + d, base.end());
  if (m >= 2) p[static_cast<size_t>(m - 2)] = base[static_cast<size_t>(d + m - 2)];
  return p;
}

SobolIndices sobol_indices(const std::vector<double>& f, int d, int bootstrap, uint64_t seed) {
  SobolIndices out;
  const size_t w = static_cast<size_t>(d) + 2, rows = f.size() / w;
  std::vector<size_t> ok;
  for (size_t r = 0; r < rows; ++r)
    if (std::all_of(f.begin() + static_cast<long>(r * w), f.begin() + static_cast<long>((r + 1) * w),
                    [](double x) { return std::isfinite(x); }))
      ok.push_back(r);
  out.rows = ok.size();
  out.first.assign(static_cast<size_t>(d), {kNaN, kNaN, kNaN});
  out.total = out.first;
  if (ok.size() < 2) return out;
  std::vector<double> s1, st;
  out.variance = estimate(f, d, ok, s1, st);
  // Bootstrap: the rows resampled with replacement.
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, ok.size() - 1);
  std::vector<std::vector<double>> b1(static_cast<size_t>(d)), bt(static_cast<size_t>(d));
  std::vector<size_t> idx(ok.size());
  for (int b = 0; b < bootstrap; ++b) {
    for (size_t& x : idx) x = ok[pick(rng)];
    std::vector<double> r1, rt;
    estimate(f, d, idx, r1, rt);
    for (int i = 0; i < d; ++i) {
      b1[static_cast<size_t>(i)].push_back(r1[static_cast<size_t>(i)]);
      bt[static_cast<size_t>(i)].push_back(rt[static_cast<size_t>(i)]);
    }
  }
  auto interval = [&](double v, std::vector<double>& x) {
    SobolIndex s{v, kNaN, kNaN};
    x.erase(std::remove_if(x.begin(), x.end(), [](double y) { return !std::isfinite(y); }), x.end());
    if (x.empty()) return s;
    std::sort(x.begin(), x.end());
    s.lo = x[static_cast<size_t>(0.025 * static_cast<double>(x.size() - 1))];
    s.hi = x[static_cast<size_t>(std::ceil(0.975 * static_cast<double>(x.size() - 1)))];
    return s;
  };
  for (int i = 0; i < d; ++i) {
    out.first[static_cast<size_t>(i)] = interval(s1[static_cast<size_t>(i)], b1[static_cast<size_t>(i)]);
    out.total[static_cast<size_t>(i)] = interval(st[static_cast<size_t>(i)], bt[static_cast<size_t>(i)]);
  }
  return out;
}

}  // namespace tethersim
