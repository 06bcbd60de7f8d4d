// Sobol indices from a Saltelli design (analysis/sobol.hpp): the Ishigami
// function's closed-form indices, a function of one input alone, and the
// design's determinism.
#include "tethersim/analysis/sobol.hpp"
#include "tethersim/analysis/statistics.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(Sobol, IshigamiIndicesAreTheClosedForms) {
  // f = sin x1 + a sin^2 x2 + b x3^4 sin x1 on U(-pi, pi)^3, a = 7, b = 0.1:
  // V1 = (1 + b pi^4/5)^2 / 2, V2 = a^2/8, V13 = b^2 pi^8 (1/18 - 1/50),
  // V = V1 + V2 + V13 (Ishigami & Homma 1990; Saltelli et al. 2010).
  const double a = 7.0, b = 0.1;
  const double V1 = 0.5 * std::pow(1.0 + b * std::pow(kPi, 4) / 5.0, 2), V2 = a * a / 8.0;
  const double V13 = b * b * std::pow(kPi, 8) * (1.0 / 18.0 - 1.0 / 50.0), V = V1 + V2 + V13;
  const double S[3] = {V1 / V, V2 / V, 0.0}, ST[3] = {(V1 + V13) / V, V2 / V, V13 / V};
  // The three-digit values follow from them.
  EXPECT_NEAR(S[0], 0.314, 5e-4);
  EXPECT_NEAR(ST[2], 0.244, 5e-4);
  constexpr int d = 3;
  constexpr long long rows = 1 << 14;  // N = 16384: 81920 evaluations
  std::vector<double> f;
  for (long long k = 0; k < rows * (d + 2); ++k) {
    const std::vector<double> u = saltelli_point(k, d, 7);
    const double x1 = -kPi + 2 * kPi * u[0], x2 = -kPi + 2 * kPi * u[1], x3 = -kPi + 2 * kPi * u[2];
    f.push_back(std::sin(x1) + a * std::pow(std::sin(x2), 2) + b * std::pow(x3, 4) * std::sin(x1));
  }
  const SobolIndices s = sobol_indices(f, d, 500, 3);
  ASSERT_EQ(s.rows, static_cast<size_t>(rows));
  EXPECT_NEAR(s.variance, V, 0.02 * V);
  constexpr double kIndexTol = 0.02;  // the bound at this N
  for (int i = 0; i < d; ++i) {
    std::printf("x%d: S1 %.4f [%.4f, %.4f] (exact %.4f), ST %.4f [%.4f, %.4f] (exact %.4f)\n", i + 1,
                s.first[i].value, s.first[i].lo, s.first[i].hi, S[i], s.total[i].value, s.total[i].lo,
                s.total[i].hi, ST[i]);
    EXPECT_NEAR(s.first[i].value, S[i], kIndexTol) << i;
    EXPECT_NEAR(s.total[i].value, ST[i], kIndexTol) << i;
    EXPECT_LE(s.first[i].lo, s.first[i].value);
    EXPECT_GE(s.first[i].hi, s.first[i].value);
  }
}

TEST(Sobol, AnInputTheFunctionIgnoresHasZeroIndicesExactly) {
  // f = u0^2 + 0 u1: ab_1 changes only u1, so f(ab_1) = f(a) and ST_1 = 0
  // to the last bit; S_0 = ST_0 = 1, inside their bootstrap intervals.
  constexpr int d = 2;
  std::vector<double> f;
  for (long long k = 0; k < 4096 * (d + 2); ++k) {
    const std::vector<double> u = saltelli_point(k, d, 1);
    f.push_back(u[0] * u[0]);
  }
  const SobolIndices s = sobol_indices(f, d, 200, 1);
  EXPECT_EQ(s.total[1].value, 0.0);
  for (const SobolIndex& x : {s.first[0], s.total[0]}) {
    EXPECT_LE(x.lo, 1.0);
    EXPECT_GE(x.hi, 1.0);
    EXPECT_LT(x.hi - x.lo, 0.1);  // and the interval is informative
  }
}

TEST(Sobol, TheDesignIsAFunctionOfPointDimensionAndSeedAlone) {
  const std::vector<double> p = saltelli_point(12345, 4, 9);
  EXPECT_EQ(p, saltelli_point(12345, 4, 9));
  EXPECT_NE(p, saltelli_point(12345, 4, 10));
  // The mixed point ab_i is a with its input i from b.
  const long long row = 77, w = 6;
  const auto pa = saltelli_point(row * w, 4, 9), pb = saltelli_point(row * w + 1, 4, 9);
  const auto ab2 = saltelli_point(row * w + 2 + 2, 4, 9);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(ab2[j], j == 2 ? pb[j] : pa[j]);
  for (double x : p) {
    EXPECT_GT(x, 0.0);
    EXPECT_LT(x, 1.0);
  }
  // Too few rows or no variance: NaN, not a number that looks like an answer.
  EXPECT_TRUE(std::isnan(sobol_indices(std::vector<double>(8, 1.0), 2).first[0].value));
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

// The inverse normal CDF on both tails: finite, symmetric, and inverting the
// CDF to a few ulps (the upper tail once ran off to infinity near 1 - 2^-53).
TEST(NormalQuantile, IsFiniteAndInvertsTheCdfOnBothTails) {
  for (double u : {0x1p-53, 1e-12, 1e-6, 0.01, 0.3, 0.5, 0.7, 0.99, 1.0 - 1e-6, 1.0 - 1e-12, 1.0 - 0x1p-53}) {
    const double x = normal_quantile(u);
    ASSERT_TRUE(std::isfinite(x)) << u;
    if (u > 0.5) EXPECT_EQ(x, -normal_quantile(1.0 - u)) << u;  // 1 - u exact there (Sterbenz)
    const double back = u <= 0.5 ? normal_cdf(x) : 1.0 - normal_cdf(-x);
    EXPECT_NEAR(back, u, 1e-13 * std::min(u, 1.0 - u) + 1e-16) << u;
  }
  EXPECT_NEAR(normal_quantile(0.975), 1.959963984540054, 1e-14);
}

}  // namespace
}  // namespace tethersim
