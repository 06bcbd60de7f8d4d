// The held voltage's response u(t) (hold_response.hpp): it solves the drum
// and motor rows of the DAE linearised at its epoch's start, with the
// linearisation taken here by central differences of the residual (not the
// plant's analytic Jacobian, which the implementation uses); u' is its time
// derivative; u is continuous at a sample instant and only the armature's
// derivative jumps, by dU / L.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <complex>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/hold_response.hpp"

namespace tethersim {
namespace {

/// Central-difference step relative to a component's scale (1 + |y|):
/// truncation (h^2 |F'''|) and round-off (1e-16 |F| / h) balance near 1e-6.
constexpr double kFdStep = 1e-6;
/// What the differences resolve of u' and of the ODE's right-hand side,
/// relative to the largest term of the row: about 1e-7 at kFdStep.
constexpr double kFdRelTol = 1e-6;
/// Time step of the central differences of u [s]. The armature mode
/// (lambda = -7700 1/s) gives a truncation error of dt^2 lambda^3 |u_fast| / 6,
/// 8e-5 rad/s^2 at 1e-7 s; at 1e-9 s it and the round-off of the modal sum
/// (1e-16 x 0.1 rad/s / dt) are both near 1e-8 of the 64 rad/s^2 rate.
constexpr double kFdTimeStep = 1e-9;
/// Round-off of u' recomputed from the modal coordinates carried over a
/// sample instant, relative.
constexpr double kCarryRelTol = 1e-12;

struct Fixture {
  Case c;
  std::unique_ptr<Plant> plant;
  std::vector<double> y, yp;
  DiscreteState ds;
};

Fixture fig4_at_200hz() {
  Fixture s;
  s.c = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"controller.sample_rate_hz=200"});
  s.plant = std::make_unique<Plant>(s.c.model);
  s.plant->initial_state(s.y, s.yp, s.ds);
  // A drum already paying out at 3 rad/s (off the Coulomb friction's smoothing
  // band) and a held voltage of 2 V.
  s.y[static_cast<size_t>(s.plant->layout().drum_rate())] = 3.0;
  s.ds.held_voltage = 2.0;
  s.plant->consistent_derivatives(0.0, s.y.data(), s.ds, s.yp.data());
  return s;
}

/// A = -M^-1 dF/dy and M^-1 dF/dU on the state indices `idx`, by central
/// differences of the residual (the rest of the state held).
Eigen::MatrixXd general_block(const Fixture& s, const std::vector<int>& idx, Eigen::VectorXd& minv_b) {
  const int n = static_cast<int>(idx.size());
  const size_t size = static_cast<size_t>(s.plant->size());
  auto F = [&](const std::vector<double>& y, const std::vector<double>& yp, const DiscreteState& ds) {
    std::vector<double> r(size);
    s.plant->residual(0.0, y.data(), yp.data(), ds, r.data());
    return r;
  };
  Eigen::MatrixXd G(n, n), M(n, n);
  for (int j = 0; j < n; ++j) {
    const size_t c = static_cast<size_t>(idx[static_cast<size_t>(j)]);
    for (int which = 0; which < 2; ++which) {
      std::vector<double> yp_ = s.y, ym = s.y, ypp = s.yp, ypm = s.yp;
      const double h = kFdStep * (1.0 + std::abs(which == 0 ? s.y[c] : s.yp[c]));
      std::vector<double> rp, rm;
      if (which == 0) {
        yp_[c] += h;
        ym[c] -= h;
        rp = F(yp_, s.yp, s.ds);
        rm = F(ym, s.yp, s.ds);
      } else {
        ypp[c] += h;
        ypm[c] -= h;
        rp = F(s.y, ypp, s.ds);
        rm = F(s.y, ypm, s.ds);
      }
      for (int i = 0; i < n; ++i) {
        const size_t r = static_cast<size_t>(idx[static_cast<size_t>(i)]);
        (which == 0 ? G : M)(i, j) = (rp[r] - rm[r]) / (2.0 * h);
      }
    }
  }
  DiscreteState up = s.ds, um = s.ds;
  up.held_voltage += 1e-3;
  um.held_voltage -= 1e-3;
  const auto rp = F(s.y, s.yp, up), rm = F(s.y, s.yp, um);
  Eigen::VectorXd dF_dU(n);
  for (int i = 0; i < n; ++i) {
    const size_t r = static_cast<size_t>(idx[static_cast<size_t>(i)]);
    dF_dU(i) = (rp[r] - rm[r]) / 2e-3;
  }
  minv_b = -M.lu().solve(dF_dU);
  return -M.lu().solve(G);
}

/// The block {phi, omega, I}: A = -M^-1 dF/dy by central differences of the
/// residual, and M = dF/dy' the same way.
Eigen::Matrix3d block_matrix(const Fixture& s, Eigen::Vector3d& minv_b) {
  const StateLayout& L = s.plant->layout();
  Eigen::VectorXd b;
  const Eigen::MatrixXd A = general_block(s, {L.drum_angle(), L.drum_rate(), L.current()}, b);
  minv_b = b;
  return A;
}

Eigen::Vector3d block_of(const Fixture& s, const std::vector<double>& v) {
  const StateLayout& L = s.plant->layout();
  return {v[static_cast<size_t>(L.drum_angle())], v[static_cast<size_t>(L.drum_rate())],
          v[static_cast<size_t>(L.current())]};
}

void response(const Fixture& s, const HoldResponse& u, double t, Eigen::Vector3d& value, Eigen::Vector3d& rate) {
  std::vector<double> z(static_cast<size_t>(s.plant->size()), 0.0), zd(z.size(), 0.0);
  u.add(t, z.data(), zd.data());
  value = block_of(s, z);
  rate = block_of(s, zd);
}

TEST(HoldResponse, SolvesTheLinearisedDrumAndMotorRows) {
  const Fixture s = fig4_at_200hz();
  HoldResponse u;
  u.start(*s.plant, 0.0, s.y.data(), s.yp.data(), s.ds);
  ASSERT_EQ(u.size(), 3);
  Eigen::Vector3d b;
  const Eigen::Matrix3d A = block_matrix(s, b);
  const double U0 = s.ds.held_voltage;
  // Two holds: 2 V -> 5 V at 0, 5 V -> -1 V at 5 ms.
  u.hold(0.0, 5.0);
  const double dt = kFdTimeStep;
  for (double t : {1e-5, 1.3e-4, 1e-3, 4.9e-3}) {
    Eigen::Vector3d x, xd, xp, xdp, xm, xdm;
    response(s, u, t, x, xd);
    response(s, u, t + dt, xp, xdp);
    response(s, u, t - dt, xm, xdm);
    const Eigen::Vector3d fd = (xp - xm) / (2.0 * dt);
    const Eigen::Vector3d rhs = A * x + b * (5.0 - U0);
    for (int i = 0; i < 3; ++i) {
      const double scale = std::max({std::abs(xd(i)), std::abs(rhs(i)), 1e-12});
      EXPECT_NEAR(fd(i), xd(i), kFdRelTol * scale) << "u' against differences of u, component " << i << " at " << t;
      EXPECT_NEAR(rhs(i), xd(i), kFdRelTol * scale) << "u' = A u + b dU, component " << i << " at " << t;
    }
  }
  Eigen::Vector3d before, rate_before, after, rate_after;
  response(s, u, 5e-3, before, rate_before);
  u.hold(5e-3, -1.0);
  response(s, u, 5e-3, after, rate_after);
  const double L_a = s.c.model.motor.inductance;
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(after(i), before(i)) << "u is continuous at a sample instant";
  EXPECT_NEAR(rate_after(0), rate_before(0), kCarryRelTol * std::abs(rate_before(0)));
  EXPECT_NEAR(rate_after(1), rate_before(1), kCarryRelTol * rate_before.norm());
  EXPECT_NEAR(rate_after(2) - rate_before(2), -6.0 / L_a, kCarryRelTol * 6.0 / L_a) << "dI/dt jumps by dU / L";
  // Long after the last jump u settles where A u + b dU = 0.
  Eigen::Vector3d settled, settled_rate;
  response(s, u, 5.0, settled, settled_rate);
  const Eigen::Vector3d eq = -A.inverse() * b * (-1.0 - U0);

  for (int i = 0; i < 3; ++i) EXPECT_NEAR(settled(i), eq(i), kFdRelTol * eq.norm());
}

TEST(HoldResponse, LockedDrumKeepsTheArmatureOnly) {
  Fixture s = fig4_at_200hz();
  s.ds.drum_locked = true;
  s.plant->consistent_derivatives(0.0, s.y.data(), s.ds, s.yp.data());
  HoldResponse u;
  u.start(*s.plant, 0.0, s.y.data(), s.yp.data(), s.ds);
  ASSERT_EQ(u.size(), 1);
  u.hold(0.0, 5.0);
  // L dI/dt = dU - r I with omega held: I = (dU / r)(1 - e^{-t r / L}).
  const double r = s.c.model.motor.resistance, L_a = s.c.model.motor.inductance, t = 1e-4;
  Eigen::Vector3d x, xd;
  response(s, u, t, x, xd);
  const double I = 3.0 / r * (1.0 - std::exp(-t * r / L_a));
  EXPECT_NEAR(x(2), I, kCarryRelTol * std::abs(I));
  EXPECT_EQ(x(0), 0.0);
  EXPECT_EQ(x(1), 0.0);
}

TEST(HoldResponse, WithBeadsSolvesTheLinearisedBlockOfTheDrumAndTheFirstBeads) {
  // A lumped tether of 4 segments, paying out, with two beads in the block
  // (simulation.hold_beads = 2): 3 + 2 x 6 states, with the drum's pull on
  // the first bead and the beads' on each other (dropping the drum rows'
  // coupling to the beads makes this fail).
  Fixture s;
  s.c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                  {"controller.sample_rate_hz=200", "tether.segments=4"});
  s.plant = std::make_unique<Plant>(s.c.model);
  s.plant->initial_state(s.y, s.yp, s.ds);
  const StateLayout& L = s.plant->layout();
  s.y[static_cast<size_t>(L.drum_rate())] = -3.0;
  s.ds.held_voltage = 2.0;
  s.plant->consistent_derivatives(0.0, s.y.data(), s.ds, s.yp.data());
  HoldResponse u;
  u.start(*s.plant, 0.0, s.y.data(), s.yp.data(), s.ds, 2);
  ASSERT_EQ(u.size(), 15);
  std::vector<int> idx{L.drum_angle(), L.drum_rate(), L.current()};
  for (int k = 1; k <= 2; ++k) {
    for (int a = 0; a < 3; ++a) idx.push_back(L.pos(k, a));
    for (int a = 0; a < 3; ++a) idx.push_back(L.vel(k, a));
  }
  Eigen::VectorXd b;
  const Eigen::MatrixXd A = general_block(s, idx, b);
  const double U0 = s.ds.held_voltage;
  u.hold(0.0, 5.0);
  auto at = [&](double t, Eigen::VectorXd& x, Eigen::VectorXd& xd) {
    std::vector<double> z(static_cast<size_t>(s.plant->size()), 0.0), zd(z.size(), 0.0);
    u.add(t, z.data(), zd.data());
    x.resize(static_cast<int>(idx.size()));
    xd.resize(x.size());
    for (size_t i = 0; i < idx.size(); ++i) {
      x(static_cast<int>(i)) = z[static_cast<size_t>(idx[i])];
      xd(static_cast<int>(i)) = zd[static_cast<size_t>(idx[i])];
    }
  };
  for (double t : {1e-5, 1.3e-4, 1e-3, 4.9e-3}) {
    Eigen::VectorXd x, xd, xp, xdp, xm, xdm;
    at(t, x, xd);
    at(t + kFdTimeStep, xp, xdp);
    at(t - kFdTimeStep, xm, xdm);
    const Eigen::VectorXd fd = (xp - xm) / (2.0 * kFdTimeStep);
    const Eigen::VectorXd rhs = A * x + b * (5.0 - U0);
    // Relative to the largest rate of the block: the beads' rows mix terms of
    // very different size (k x against m v').
    const double scale = std::max({xd.cwiseAbs().maxCoeff(), rhs.cwiseAbs().maxCoeff(), 1e-12});
    for (int i = 0; i < x.size(); ++i) {
      EXPECT_NEAR(fd(i), xd(i), kFdRelTol * scale) << "u' against differences of u, component " << i << " at " << t;
      EXPECT_NEAR(rhs(i), xd(i), kFdRelTol * scale) << "u' = A u + b dU, component " << i << " at " << t;
    }
  }
}

TEST(HoldResponse, TakingTheFastModesLeavesNoneInWhatIdaIntegrates) {
  // At a restart under stick-slip u takes the block's fast modes (the
  // armature's, -7.7e3 1/s) from y': then y_r' = y' - u' has no component
  // along them, and u decays with them.
  const Fixture s = fig4_at_200hz();
  HoldResponse u;
  u.start(*s.plant, 0.0, s.y.data(), s.yp.data(), s.ds);
  ASSERT_EQ(u.size(), 3);
  u.take_fast_modes(s.yp.data());
  Eigen::Vector3d b;
  const Eigen::Matrix3d A = block_matrix(s, b);
  Eigen::EigenSolver<Eigen::Matrix3d> es(A);
  const Eigen::Matrix3cd V = es.eigenvectors();
  Eigen::Vector3d x0, xd0, x1, xd1;
  response(s, u, 0.0, x0, xd0);
  const Eigen::Vector3cd w = V.partialPivLu().solve((block_of(s, s.yp) - xd0).cast<std::complex<double>>());
  const Eigen::Vector3cd w_all = V.partialPivLu().solve(block_of(s, s.yp).cast<std::complex<double>>());
  int fast = 0;
  for (int i = 0; i < 3; ++i) {
    if (es.eigenvalues()(i).real() > -1e3) continue;
    ++fast;
    // What the differences resolve of A (kFdRelTol) bounds what is left.
    EXPECT_LE(std::abs(w(i)), kFdRelTol * std::abs(w_all(i)) + 1e-12) << "fast mode " << es.eigenvalues()(i);
  }
  EXPECT_EQ(fast, 1);
  EXPECT_GT(x0.norm(), 0.0);
  // Ten armature time constants later the fast part has decayed: u is 4.5e-5 of itself.
  response(s, u, 10.0 * s.c.model.motor.inductance / s.c.model.motor.resistance, x1, xd1);
  EXPECT_LT(x1.norm(), 1e-4 * x0.norm());
}

}  // namespace
}  // namespace tethersim
