// The optimised serial vector kernels (numerics/serial_vector_ops.hpp) give
// the library's results bit for bit: each operation on random vectors, with
// the scalars and aliasings that select the library's special cases.
#include <gtest/gtest.h>
#include <sundials/sundials_context.h>

#include <cstring>
#include <random>
#include <string>
#include <algorithm>
#include <vector>

#include "numerics/serial_vector_ops.hpp"

namespace tethersim {
namespace {

/// Longer than any unrolled or vectorised block, odd so a remainder loop runs.
constexpr sunindextype kLength = 1001;

class SerialVectorOps : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_EQ(SUNContext_Create(nullptr, &ctx_), 0);
    std::mt19937_64 rng(42);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    for (int k = 0; k < 3; ++k) {
      lib_[k] = N_VNew_Serial(kLength, ctx_);
      ours_[k] = N_VNew_Serial(kLength, ctx_);
      install_serial_vector_ops(ours_[k]);
      for (sunindextype i = 0; i < kLength; ++i) NV_Ith_S(lib_[k], i) = NV_Ith_S(ours_[k], i) = u(rng);
    }
    // Positive weights for the norms and divisors.
    for (sunindextype i = 0; i < kLength; ++i) NV_Ith_S(lib_[2], i) = NV_Ith_S(ours_[2], i) = 0.5 + std::abs(NV_Ith_S(lib_[2], i));
  }
  void TearDown() override {
    for (int k = 0; k < 3; ++k) {
      N_VDestroy(lib_[k]);
      N_VDestroy(ours_[k]);
    }
    SUNContext_Free(&ctx_);
  }
  static bool same(N_Vector a, N_Vector b) {
    return std::memcmp(NV_DATA_S(a), NV_DATA_S(b), sizeof(realtype) * static_cast<size_t>(kLength)) == 0;
  }
  void expect_same(const char* what) {
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(same(lib_[k], ours_[k])) << what << ", vector " << k;
  }
  SUNContext ctx_ = nullptr;
  N_Vector lib_[3] = {}, ours_[3] = {};
};

TEST_F(SerialVectorOps, LinearSumMatchesEveryCaseOfTheLibrary) {
  const double scalars[] = {1.0, -1.0, 0.0, 0.3, -0.3, 2.5, 1e-300};
  for (double a : scalars)
    for (double b : scalars) {
      // z distinct, z == x and z == y (the library's axpy cases).
      N_VLinearSum_Serial(a, lib_[0], b, lib_[1], lib_[2]);
      N_VLinearSum(a, ours_[0], b, ours_[1], ours_[2]);
      expect_same("z = a x + b y");
      N_VLinearSum_Serial(a, lib_[0], b, lib_[1], lib_[1]);
      N_VLinearSum(a, ours_[0], b, ours_[1], ours_[1]);
      expect_same("y = a x + b y");
      N_VLinearSum_Serial(a, lib_[0], b, lib_[1], lib_[0]);
      N_VLinearSum(a, ours_[0], b, ours_[1], ours_[0]);
      expect_same("x = a x + b y");
      // Keep the magnitudes bounded for the next pair.
      for (int k = 0; k < 2; ++k) {
        N_VScale_Serial(1.0 / (1.0 + N_VMaxNorm_Serial(lib_[k])), lib_[k], lib_[k]);
        N_VScale(1.0 / (1.0 + N_VMaxNorm_Serial(ours_[k])), ours_[k], ours_[k]);
      }
      expect_same("rescaled");
    }
}

TEST_F(SerialVectorOps, ElementWiseOperationsAndNormsMatch) {
  for (double c : {1.0, -1.0, 0.7}) {
    N_VScale_Serial(c, lib_[0], lib_[1]);
    N_VScale(c, ours_[0], ours_[1]);
    expect_same("scale");
    N_VScale_Serial(c, lib_[1], lib_[1]);
    N_VScale(c, ours_[1], ours_[1]);
    expect_same("scale in place");
  }
  N_VProd_Serial(lib_[0], lib_[2], lib_[1]);
  N_VProd(ours_[0], ours_[2], ours_[1]);
  expect_same("product");
  N_VDiv_Serial(lib_[0], lib_[2], lib_[1]);
  N_VDiv(ours_[0], ours_[2], ours_[1]);
  expect_same("quotient");
  N_VAbs_Serial(lib_[0], lib_[1]);
  N_VAbs(ours_[0], ours_[1]);
  expect_same("abs");
  N_VInv_Serial(lib_[2], lib_[1]);
  N_VInv(ours_[2], ours_[1]);
  expect_same("inverse");
  N_VAddConst_Serial(lib_[0], 0.125, lib_[1]);
  N_VAddConst(ours_[0], 0.125, ours_[1]);
  expect_same("add constant");
  N_VConst_Serial(3.5, lib_[1]);
  N_VConst(3.5, ours_[1]);
  expect_same("constant");
  // Norms: the same bits.
  EXPECT_EQ(N_VWrmsNorm_Serial(lib_[0], lib_[2]), N_VWrmsNorm(ours_[0], ours_[2]));
  EXPECT_EQ(N_VWSqrSumLocal_Serial(lib_[0], lib_[2]), N_VWSqrSumLocal(ours_[0], ours_[2]));
  EXPECT_EQ(N_VMaxNorm_Serial(lib_[0]), N_VMaxNorm(ours_[0]));
  EXPECT_EQ(N_VMin_Serial(lib_[0]), N_VMin(ours_[0]));
  // The fused fall-backs IDA uses go through the installed operations.
  realtype c[3] = {0.5, -1.0, 1.0 / 3.0};
  N_Vector X[3] = {lib_[0], lib_[2], lib_[0]}, Y[3] = {ours_[0], ours_[2], ours_[0]};
  N_VLinearCombination(3, c, X, lib_[1]);
  N_VLinearCombination(3, c, Y, ours_[1]);
  expect_same("linear combination");
}

// IDA's predictor and interpolation call N_VLinearCombination with 1 to 6
// vectors; ours computes it in one pass, the library (no fused operations)
// as N_VScale then N_VLinearSum per vector. Same bits for every count, with
// unit and general coefficients, z distinct, z == X_0 (one pass reads X_0
// before writing z) and z among the later X_k (the pass would read what the
// fall-back had overwritten, so the fall-back's order is kept).
TEST_F(SerialVectorOps, LinearCombinationMatchesTheFallBackForEveryCountAndAliasing) {
  const realtype coefficients[6] = {1.0, -0.7, 1.0 / 3.0, -1.0, 2.5, 1e-3};
  for (int nvec = 1; nvec <= 7; ++nvec) {
    for (int z_at = -1; z_at < std::min(nvec, 3); ++z_at) {  // -1: z distinct
      realtype c[7];
      N_Vector X[7], Y[7];
      for (int k = 0; k < nvec; ++k) {
        c[k] = coefficients[k % 6];
        X[k] = lib_[k % 2 == 0 ? 0 : 2];
        Y[k] = ours_[k % 2 == 0 ? 0 : 2];
      }
      N_Vector zl = lib_[1], zo = ours_[1];
      if (z_at >= 0) {
        X[z_at] = zl;
        Y[z_at] = zo;
      }
      N_VLinearCombination(nvec, c, X, zl);
      N_VLinearCombination(nvec, c, Y, zo);
      expect_same(("linear combination of " + std::to_string(nvec) + ", z at " + std::to_string(z_at)).c_str());
      // Bounded magnitudes for the next case.
      N_VScale_Serial(1.0 / (1.0 + N_VMaxNorm_Serial(zl)), zl, zl);
      N_VScale(1.0 / (1.0 + N_VMaxNorm_Serial(zo)), zo, zo);
    }
  }
}

}  // namespace
}  // namespace tethersim
