// Paper §3: the linearised model (eq. 10-14) for paper_closed_loop.toml.
#include "tethersim/analysis/linearize.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <complex>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/io/summary.hpp"

namespace tethersim {
namespace {

/// Eq. 11 by hand from Table 1 (E = 62 GPa, A = pi (0.5 mm)^2, l = 150 m,
/// c = 1.2 N/(m/s), m1 = 2000 kg, m2 = 100 kg, R = 0.3 m, J = 1.32e-3 kg m^2,
/// b = 8.9e-5, K_e = 1.4e-2, i = 12, eta = 0.81, L_a = 4.64e-5 H,
/// r_a = 0.36 ohm), evaluated separately in double precision.
const double kAHand[4][4] = {{-81.83078181818179, -0.020227272727272726, -22137.356869229956, 30.927272727272726},
                             {-272.7272727272727, -0.06742424242424241, -73779.82747066938, 103.0909090909091},
                             {1, 0, 0, 0},
                             {0, -3620.689655172414, 0, -7758.620689655171}};
constexpr double kHandK = 324.6312408709453;  // EA/l [N/m]
/// The acceptance: agreement with the hand evaluation to 1e-9 relative.
constexpr double kHandRelTol = 1e-9;
/// W(j omega) from the coefficients vs C (j omega I - A)^-1 B: 1e-6 relative.
constexpr double kTransferRelTol = 1e-6;

Case closed_loop() { return read_case(testing::source_path("cases/paper_closed_loop.toml")); }

TEST(Linearize, MatricesMatchEquation11ByHand) {
  const LinearModel lm = linear_model(closed_loop().model);
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(lm.A(i, j), kAHand[i][j], kHandRelTol * std::abs(kAHand[i][j])) << i << j;
  Eigen::Matrix<double, 4, 2> B;
  B << 1.0 / 2000.0, 0, 0, 0, 0, 0, 0, 1.0 / 4.64e-5;
  Eigen::Matrix<double, 2, 4> C;
  C << 1, -0.3, 0, 0, 1.2, 0, kHandK, 0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(lm.B(i, j), B(i, j), kHandRelTol * std::abs(B(i, j)));
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_NEAR(lm.C(i, j), C(i, j), kHandRelTol * std::abs(C(i, j)));
}

TEST(Linearize, ControllableAndObservable) {
  const LinearModel lm = linear_model(closed_loop().model);
  EXPECT_EQ(numerical_rank(controllability_matrix(lm)).rank, 4);
  EXPECT_EQ(numerical_rank(observability_matrix(lm)).rank, 4);
  // The test can fail: with the motor decoupled from the drum (K_e = 0 in the
  // coupling terms) the current no longer shows in delta v or F_T.
  LinearModel decoupled = lm;
  decoupled.A(0, 3) = decoupled.A(1, 3) = decoupled.A(3, 1) = 0.0;
  EXPECT_EQ(numerical_rank(observability_matrix(decoupled)).rank, 3);
  // A rank-deficient matrix with entries scaled like the real ones.
  Eigen::MatrixXd D(3, 3);
  D << 1e8, 2e8, 0, 1e-4, 2e-4, 0, 0, 0, 5e3;
  EXPECT_EQ(numerical_rank(D).rank, 2);
}

TEST(Linearize, PolesAreEigenvaluesOfA) {
  const LinearModel lm = linear_model(closed_loop().model);
  const auto W = transfer_function(lm);
  Eigen::EigenSolver<Eigen::Matrix4d> es(lm.A);
  std::complex<double> sum = 0.0, prod = 1.0;
  for (int i = 0; i < 4; ++i) {
    const std::complex<double> p = es.eigenvalues()[i];
    sum += p;
    prod *= p;
    // An eigenpair: A v = p v to rounding (backward error ~ eps ||A||).
    const Eigen::Vector4cd v = es.eigenvectors().col(i);
    EXPECT_LT((lm.A.cast<std::complex<double>>() * v - p * v).norm(), 1e-12 * lm.A.norm() * v.norm());
    // And a root of the shared denominator det(sI - A): an eigenvalue carries an
    // absolute error of about 1e-12 ||A||, so |den(p)| <= |den'(p)| 1e-12 ||A||.
    std::vector<double> dden;
    const auto& den = W[0][0].den;
    for (size_t k = 0; k + 1 < den.size(); ++k) dden.push_back(den[k] * static_cast<double>(den.size() - 1 - k));
    EXPECT_LT(std::abs(poly_eval(den, p)), std::abs(poly_eval(dden, p)) * 1e-12 * lm.A.norm()) << p;
  }
  EXPECT_NEAR(sum.real(), lm.A.trace(), 1e-10 * std::abs(lm.A.trace()));
  EXPECT_NEAR(prod.real(), lm.A.determinant(), 1e-8 * std::abs(lm.A.determinant()));
}

TEST(Linearize, TransferFunctionCoefficientsMatchTheResolvent) {
  const LinearModel lm = linear_model(closed_loop().model);
  const auto W = transfer_function(lm);
  for (double w : {1e-3, 0.1, 1.0, 30.0, 134.0, 1e3, 1e4}) {
    const std::complex<double> s(0.0, w);
    const Eigen::Matrix4cd R = (s * Eigen::Matrix4cd::Identity() - lm.A.cast<std::complex<double>>()).inverse();
    const Eigen::Matrix2cd ref = lm.C.cast<std::complex<double>>() * R * lm.B.cast<std::complex<double>>();
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        EXPECT_LT(std::abs(W[i][j](s) - ref(i, j)), kTransferRelTol * std::abs(ref(i, j))) << w << " " << i << j;
  }
  // DC gain of the towing tension per unit thrust is K_m (eq. 15-16).
  EXPECT_NEAR(W[1][0].dc_gain(), 100.0 / 2100.0, 1e-9);
}

TEST(Linearize, DecouplerMakesTheProductDiagonal) {
  const LinearModel lm = linear_model(closed_loop().model);
  const auto W = transfer_function(lm);
  const Decoupler d = decoupler(W);
  for (double w : {0.01, 1.0, 100.0, 1e4}) {
    const std::complex<double> s(0.0, w);
    std::complex<double> P[2][2];
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) P[i][j] = W[i][0](s) * d.K[0][j](s) + W[i][1](s) * d.K[1][j](s);
    const double scale = std::abs(W[0][0](s) * d.K[0][0](s)) + std::abs(W[0][1](s) * d.K[1][0](s));
    // Off-diagonal terms cancel to rounding of the products they are made of.
    EXPECT_LT(std::abs(P[0][1]), 1e-12 * scale) << w;
    EXPECT_LT(std::abs(P[1][0]), 1e-12 * scale) << w;
    EXPECT_LT(std::abs(P[0][0] - d.diagonal(s)), 1e-9 * std::abs(d.diagonal(s))) << w;
    EXPECT_LT(std::abs(P[1][1] - d.diagonal(s)), 1e-9 * std::abs(d.diagonal(s))) << w;
  }
}

TEST(Linearize, AEqualsTheNonlinearJacobian) {
  for (const char* file : {"cases/paper_closed_loop.toml", "cases/ground_experiment_closed_loop.toml"}) {
    const Model m = read_case(testing::source_path(file)).model;
    const Eigen::Matrix4d A = linear_model(m).A, An = numerical_state_matrix(m);
    const double scale = A.cwiseAbs().maxCoeff();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        EXPECT_NEAR(An(i, j), A(i, j), kLinearizationCheckTol * std::max(std::abs(A(i, j)), 1e-9 * scale))
            << file << " " << i << j;
  }
}

TEST(Linearize, FrictionOffsetSignBalancesTheDrum) {
  // Eq. 10 with eq. 7's signs: at i_a = 0 the motor torque cancels the
  // friction exactly, so an unstretched tether and a drum paying out at the
  // operating rate see no drum acceleration (b = 0 to isolate the offset).
  Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                     {"drum.viscous_friction=0", "controller.enabled=false"});
  const LinearModel lm = linear_model(c.model);
  const double R = c.model.drum.radius;
  const double paper = lm.friction_sign * (c.model.drum.coulomb_torque - R * c.model.drum.roller_friction) /
                       (c.model.motor.efficiency * c.model.motor.reduction * c.model.motor.torque_constant);
  const Plant p(c.model);
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  const StateLayout& L = p.layout();
  ds.segment[0] = SegmentMode::Slack;  // no tension torque
  y[static_cast<size_t>(L.drum_rate())] = lm.drum_rate;
  auto drum_accel = [&](double I) {
    y[static_cast<size_t>(L.current())] = I;
    std::vector<double> F(y.size()), zero(y.size(), 0.0);
    p.residual(0.0, y.data(), zero.data(), ds, F.data());
    return -F[static_cast<size_t>(L.drum_rate())] / c.model.drum.inertia;
  };
  EXPECT_NEAR(drum_accel(lm.current_offset), 0.0, 1e-9);
  EXPECT_GT(std::abs(drum_accel(paper)), 1.0);  // the paper's (tau_c - R f_c) leaves a torque
}

TEST(Linearize, JsonCarriesTheSpecKeys) {
  const nlohmann::json j = linearize_json(closed_loop());
  for (const char* k : {"A", "B", "C", "poles", "controllability_rank", "observability_rank", "transfer_function",
                        "decoupler"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["A"].size(), 4u);
  EXPECT_EQ(j["poles"][0].size(), 2u);
  EXPECT_EQ(j["transfer_function"][1][0]["num"].size(), 4u);
  EXPECT_TRUE(j["jacobian_check"]["agrees"].get<bool>());
}

// With the outer loop closed, the slowest pole is eq. 17's -lambda,
// lambda = K_Tp (m1 + m2)/(m1 m2), moved by the inner loop's lag: for an
// inner loop with slow pole -w, s^2 + w s + w lambda = 0 has the root
// -lambda (1 + lambda/w + ...). The tolerance is the expansion's next term,
// 2 (lambda/w)^2 = 0.36 % at the hold phase's w = 4.97 1/s, rounded up.
TEST(Linearize, DoubleLoopSlowPoleIsEq17sLambdaWithTheInnerLoopsLag) {
  constexpr double kRelTol = 5e-3;
  for (double h : {1.0, 0.2, 0.04}) {  // the paper's gains, x 0.2 (the retuned), x 0.04 (the retuned gains in the hold phase)
    const Case c = closed_loop();
    const Model& m = c.model;
    const LinearModel lm = linear_model(m);
    LoopGains k{h * m.controller.kp, h * m.controller.ki, h * m.controller.kd, m.controller.derivative_filter, 0.0};
    const auto open = tension_loop_poles(lm, k);
    k.outer_gain = m.controller.outer_gain;
    const auto closed = tension_loop_poles(lm, k);
    const double lambda = m.controller.outer_gain * (m.platform.mass + m.target.mass) / (m.platform.mass * m.target.mass);
    EXPECT_NEAR(std::abs(open[0]), 0.0, 1e-9) << "the open outer loop leaves the free relative motion";
    const double w = -open[1].real();  // the inner loop's slow pole
    ASSERT_NEAR(open[1].imag(), 0.0, 1e-12);
    const double expected = lambda * (1.0 + lambda / w);
    EXPECT_NEAR(-closed[0].real(), expected, kRelTol * expected) << "gains x " << h << ", w = " << w;
    EXPECT_NEAR(closed[0].imag(), 0.0, 1e-12);
  }
  const nlohmann::json j = linearize_json(closed_loop());
  EXPECT_TRUE(j["tension_loop"]["noise_gain"].is_null()) << "continuous control has no sample period";
  EXPECT_FALSE(j.contains("hold_phase"));
  // K_Tp = 0 leaves the free relative motion's pole at 0: no stationary
  // variance, so no noise gain, and the report is still finite.
  const nlohmann::json open_outer = linearize_json(
      read_case(testing::source_path("cases/paper_closed_loop.toml"),
                {"controller.sample_rate_hz=200", "controller.outer_gain=0"}));
  EXPECT_TRUE(open_outer["tension_loop"]["noise_gain"].is_null());
  EXPECT_TRUE(open_outer["finite"].get<bool>());
  const nlohmann::json sampled =
      linearize_json(read_case(testing::source_path("cases/paper_closed_loop.toml"), {"controller.sample_rate_hz=200"}));
  EXPECT_GT(sampled["tension_loop"]["noise_gain"].get<double>(), 0.0);
}

}  // namespace
}  // namespace tethersim
