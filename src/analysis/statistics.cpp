#include "tethersim/analysis/statistics.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace tethersim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Ranks 1..n with ties averaged.
std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<size_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    const double avg = 0.5 * static_cast<double>(i + j) + 1.0;
    for (size_t k = i; k <= j; ++k) r[order[k]] = avg;
    i = j + 1;
  }
  return r;
}

}  // namespace

double percentile_sorted(const std::vector<double>& s, double q) {
  if (s.empty()) return kNaN;
  const double h = q * static_cast<double>(s.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, s.size() - 1);
  return s[lo] + (h - static_cast<double>(lo)) * (s[hi] - s[lo]);
}

namespace {

/// P(B <= k) for B ~ Binomial(n, q), k = -1 .. n: the pmf in logs by its
/// recurrence, ln p(k+1) = ln p(k) + ln((n - k)/(k + 1)) + ln(q/(1 - q)).
std::vector<double> binomial_cdf(size_t n, double q) {
  std::vector<double> cdf(n + 2, 0.0);  // cdf[k + 1] = P(B <= k)
  const double odds = std::log(q) - std::log1p(-q), N = static_cast<double>(n);
  double lp = N * std::log1p(-q), acc = 0.0;
  for (size_t k = 0; k <= n; ++k) {
    acc += std::exp(lp);
    cdf[k + 1] = std::min(acc, 1.0);
    const double K = static_cast<double>(k);
    lp += std::log((N - K) / (K + 1.0)) + odds;
  }
  return cdf;
}

/// The smallest n at which both tails of quantile q can be cut at `tail`:
/// P(B = 0) = (1 - q)^n <= tail and P(B = n) = q^n <= tail.
size_t min_count_for(double q, double tail) {
  const double n = std::max(std::log(tail) / std::log1p(-q), std::log(tail) / std::log(q));
  return static_cast<size_t>(std::ceil(n - 1e-9));
}

}  // namespace

QuantileInterval quantile_interval(const std::vector<double>& sorted, double q, double level) {
  QuantileInterval r;
  const double tail = 0.5 * (1.0 - level);
  r.min_count = min_count_for(q, tail);
  r.lo = r.hi = kNaN;
  const size_t n = sorted.size();
  if (n == 0 || n < r.min_count) return r;
  const std::vector<double> cdf = binomial_cdf(n, q);  // cdf[k + 1] = P(B <= k)
  // l: the largest with P(B <= l - 1) <= tail; u: the smallest with P(B >= u) <= tail.
  size_t l = 0;
  while (l + 1 <= n && cdf[l + 1] <= tail) ++l;
  size_t u = n + 1;
  while (u - 1 >= 1 && 1.0 - cdf[u - 1] <= tail) --u;
  if (l < 1 || u > n) return r;
  r.available = true;
  r.l = l;
  r.u = u;
  r.lo = sorted[l - 1];
  r.hi = sorted[u - 1];
  r.coverage = cdf[u] - cdf[l];  // P(l <= B <= u - 1)
  return r;
}

Summary summarize(const std::vector<double>& x) {
  std::vector<double> v;
  v.reserve(x.size());
  for (double a : x)
    if (std::isfinite(a)) v.push_back(a);
  Summary s;
  s.count = v.size();
  if (v.empty()) {
    s.mean = s.std = s.min = s.max = kNaN;
  } else {
    double sum = 0.0;
    for (double a : v) sum += a;
    s.mean = sum / static_cast<double>(v.size());
    double ss = 0.0;
    for (double a : v) ss += (a - s.mean) * (a - s.mean);
    s.std = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
    std::sort(v.begin(), v.end());
    s.min = v.front();
    s.max = v.back();
  }
  // NaN, and no interval, without values.
  s.p01 = percentile_sorted(v, 0.01);
  s.p50 = percentile_sorted(v, 0.50);
  s.p99 = percentile_sorted(v, 0.99);
  s.p01_ci95 = quantile_interval(v, 0.01);
  s.p50_ci95 = quantile_interval(v, 0.50);
  s.p99_ci95 = quantile_interval(v, 0.99);
  return s;
}

Interval wilson(size_t k, size_t n, double z) {
  if (n == 0) return {kNaN, kNaN, kNaN};
  const double N = static_cast<double>(n), p = static_cast<double>(k) / N, z2 = z * z;
  const double centre = (p + z2 / (2.0 * N)) / (1.0 + z2 / N);
  const double half = z * std::sqrt(p * (1.0 - p) / N + z2 / (4.0 * N * N)) / (1.0 + z2 / N);
  // The bounds are exactly 0 and 1 at k = 0 and k = n (rounding would leave 1e-17).
  return {p, k == 0 ? 0.0 : std::max(0.0, centre - half), k == n ? 1.0 : std::min(1.0, centre + half)};
}

PairedProportions paired_proportions(const std::vector<unsigned char>& a, const std::vector<unsigned char>& b,
                                     double z) {
  PairedProportions r;
  r.n = std::min(a.size(), b.size());
  size_t neither = 0;
  for (size_t i = 0; i < r.n; ++i) {
    if (a[i] && b[i]) ++r.both;
    else if (a[i]) ++r.only_a;
    else if (b[i]) ++r.only_b;
    else ++neither;
  }
  if (r.n == 0) {
    r.pa = r.pb = r.difference = r.lo = r.hi = r.mcnemar_p = kNaN;
    return r;
  }
  const Interval A = wilson(r.both + r.only_a, r.n, z), B = wilson(r.both + r.only_b, r.n, z);
  r.pa = A.p;
  r.pb = B.p;
  r.difference = B.p - A.p;
  // Phi of the 2x2 table [[both, only_b], [only_a, neither]]; 0 when a margin is empty.
  const double n11 = static_cast<double>(r.both), n10 = static_cast<double>(r.only_b),
               n01 = static_cast<double>(r.only_a), n00 = static_cast<double>(neither);
  const double den = (n11 + n10) * (n01 + n00) * (n11 + n01) * (n10 + n00);
  const double phi = den > 0.0 ? (n11 * n00 - n10 * n01) / std::sqrt(den) : 0.0;
  const double dl = std::sqrt(std::max(0.0, (B.p - B.lo) * (B.p - B.lo) - 2.0 * phi * (B.p - B.lo) * (A.hi - A.p) +
                                                (A.hi - A.p) * (A.hi - A.p)));
  const double du = std::sqrt(std::max(0.0, (B.hi - B.p) * (B.hi - B.p) - 2.0 * phi * (B.hi - B.p) * (A.p - A.lo) +
                                                (A.p - A.lo) * (A.p - A.lo)));
  r.lo = std::max(-1.0, r.difference - dl);
  r.hi = std::min(1.0, r.difference + du);
  // Exact McNemar: under H0 the discordant pairs split Binomial(m, 1/2).
  const size_t m = r.only_a + r.only_b, k = std::min(r.only_a, r.only_b);
  double tail = 0.0;
  for (size_t j = 0; j <= k && m > 0; ++j)
    tail += std::exp(std::lgamma(static_cast<double>(m) + 1.0) - std::lgamma(static_cast<double>(j) + 1.0) -
                     std::lgamma(static_cast<double>(m - j) + 1.0) - static_cast<double>(m) * std::log(2.0));
  r.mcnemar_p = m == 0 ? 1.0 : std::min(1.0, 2.0 * tail);
  return r;
}

double spearman(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> a, b;
  for (size_t i = 0; i < std::min(x.size(), y.size()); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i])) {
      a.push_back(x[i]);
      b.push_back(y[i]);
    }
  if (a.size() < 3) return kNaN;
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  const double n = static_cast<double>(ra.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n, mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0.0, saa = 0.0, sbb = 0.0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  if (saa == 0.0 || sbb == 0.0) return kNaN;
  return sab / std::sqrt(saa * sbb);
}

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }
double normal_quantile(double u) {
  // The upper half by symmetry: 1 - u is exact there, and Newton on the
  // lower tail, where erfc keeps its relative accuracy, converges (on the
  // upper tail the CDF rounds to 1 and the step runs off to infinity).
  if (u > 0.5) return -normal_quantile(1.0 - u);
  // Start: the logistic approximation of the probit, or in the tail the
  // asymptote -sqrt(-2 ln u); steps of at most 1.
  double x = u < 0.02 ? -std::sqrt(-2.0 * std::log(u)) : std::log(u / (1.0 - u)) / 1.702;
  for (int it = 0; it < 100; ++it) {
    const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * 3.14159265358979323846);
    const double step = std::clamp((normal_cdf(x) - u) / pdf, -1.0, 1.0);
    x -= step;
    if (std::abs(step) <= 1e-15 * std::max(1.0, std::abs(x))) break;
  }
  return x;
}

}  // namespace tethersim
