// The IDA + KLU wrapper on systems with known answers, and its failures.
#include "tethersim/numerics/ida_integrator.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tethersim/errors.hpp"

namespace tethersim {
namespace {

/// y1' = -y1, y2' = -2 y2 (y1 = e^-t, y2 = e^-2t); root at y1 = 1/2.
class Decay final : public DaeSystem {
 public:
  int size() const override { return 2; }
  const std::vector<int64_t>& jacobian_col_ptr() const override { return cp_; }
  const std::vector<int64_t>& jacobian_row_index() const override { return ri_; }
  int residual(double, const double* y, const double* yp, double* F) override {
    ++residuals;
    if (fail_residual) return 1;  // recoverable, every time
    F[0] = yp[0] + y[0];
    F[1] = yp[1] + 2.0 * y[1];
    return 0;
  }
  int jacobian(double, double cj, const double*, const double*, double* v) override {
    v[0] = cj + 1.0;
    v[1] = cj + 2.0;
    return 0;
  }
  int num_roots() const override { return 1; }
  int roots(double, const double* y, const double*, double* g) override {
    g[0] = y[0] - 0.5;
    return 0;
  }
  bool fail_residual = false;
  long residuals = 0;

 private:
  std::vector<int64_t> cp_{0, 1, 2}, ri_{0, 1};
};

SolverOptions options() {
  SolverOptions o;
  o.rtol = 1e-8;
  o.atol = 1e-10;
  return o;
}

TEST(IdaIntegrator, StaysWithinTheSummedLocalTolerancesOfTheAnalyticSolution) {
  Decay sys;
  const SolverOptions o = options();
  IdaIntegrator ida(sys, o, 0.0, {1.0, 1.0}, {0.0, 0.0}, {1.0, 1.0});
  ida.calc_ic(1e-3);
  EXPECT_NEAR(ida.yp()[0], -1.0, 1e-9);  // IDACalcIC found y' = -y
  ida.set_stop_time(2.0);
  bool root_seen = false;
  // For a decaying (contractive) linear system a step's local error is never
  // amplified later, so the global error is bounded by the sum of the local
  // error tolerances IDA enforced, rtol |y| + atol per step and component.
  double bound[2] = {0.0, 0.0};
  while (ida.t() < 2.0) {
    const StepStatus st = ida.step(2.0);
    const double t = ida.t();
    const double exact[2] = {std::exp(-t), std::exp(-2 * t)};
    for (int i = 0; i < 2; ++i) {
      bound[i] += o.rtol * std::abs(ida.y()[i]) + o.atol;
      EXPECT_LE(std::abs(ida.y()[i] - exact[i]), bound[i]) << "t = " << t << ", y" << i + 1;
    }
    if (st == StepStatus::Root) {
      root_seen = true;
      EXPECT_NEAR(t, std::log(2.0), 1e-8);
      EXPECT_EQ(ida.roots_found()[0], -1);
    }
  }
  EXPECT_TRUE(root_seen);
  EXPECT_NEAR(ida.t(), 2.0, 1e-12);
  const SolverCounters c = ida.counters();
  EXPECT_GT(c.steps, 10);
  EXPECT_GT(c.jacobian_evals, 0);
}

TEST(IdaIntegrator, RestartKeepsCountersAndContinues) {
  Decay sys;
  IdaIntegrator ida(sys, options(), 0.0, {1.0, 1.0}, {-1.0, -2.0}, {1.0, 1.0});
  ida.set_stop_time(1.0);
  while (ida.t() < 1.0) ida.step(1.0);
  const long steps = ida.counters().steps;
  const double y0 = ida.y()[0];
  const double y[2] = {y0, ida.y()[1]};
  const double yp[2] = {-y[0], -2 * y[1]};
  ida.restart(1.0, y, yp);
  ida.set_stop_time(2.0);
  while (ida.t() < 2.0) ida.step(2.0);
  EXPECT_NEAR(ida.y()[0], std::exp(-2.0), 1e-6);
  EXPECT_GT(ida.counters().steps, steps);
  EXPECT_EQ(ida.counters().reinits, 1);
}

TEST(IdaIntegrator, FailureReportsTimeStepAndCounters) {
  Decay sys;
  IdaIntegrator ida(sys, options(), 0.0, {1.0, 1.0}, {-1.0, -2.0}, {1.0, 1.0});
  ida.set_stop_time(1.0);
  ida.step(1.0);
  sys.fail_residual = true;
  try {
    for (int k = 0; k < 1000; ++k) ida.step(1.0);
  } catch (const RunError& e) {
    const std::string m = e.what();
    for (const char* what : {"IDASolve failed", "at t = ", "last step", "steps", "residual evaluations"})
      EXPECT_NE(m.find(what), std::string::npos) << what << " in: " << m;
    return;
  }
  FAIL() << "a residual that always fails did not stop IDA";
}

TEST(IdaIntegrator, RejectsMismatchedVectors) {
  Decay sys;
  EXPECT_THROW(IdaIntegrator(sys, options(), 0.0, {1.0}, {0.0, 0.0}, {1.0, 1.0}), RunError);
}

}  // namespace
}  // namespace tethersim
