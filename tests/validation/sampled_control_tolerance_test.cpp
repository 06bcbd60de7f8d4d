// Sampled control (200 Hz, zero-order hold) in few steps per hold, and the
// answer against a run at rtol 1e-10 that integrates y itself
// (simulation.hold_response = false): with the held voltage's response taken
// out of IDA's state (the default; 65 steps per hold without it, README,
// Benchmarks), and with per-component absolute tolerances on the armature
// current and the drum rate.
#include <gtest/gtest.h>

#include <cmath>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

/// The bound for what a user reads off the run: peak tension, paid-out
/// length and (with the held voltage's response) final delta v within 1e-4
/// relative of the reference.
constexpr double kAnswerRelTol = 1e-4;
/// The final delta v (4.5e-4 m/s after 40 s of eq. 17's decay from 2 m/s) is
/// held to 1e-6 m/s, 5e-7 of the initial 2 m/s: measured 2.2e-7 m/s. (1e-4
/// relative to the residual itself, 4.5e-8 m/s, is below what the 1e-3 A
/// current tolerance resolves: the README says so.)
constexpr double kFinalDeltaVTol = 1e-6;  // [m/s]
/// Steps per 5 ms hold interval the looser tolerances must stay under.
constexpr double kMaxStepsPerHold = 10.0;

/// The Fig. 4 case at 200 Hz and rtol 1e-10, integrating y itself.
const RunResult& reference() {
  static const RunResult ref = [] {
    RunOptions opt;
    opt.store_series = false;
    return simulate(read_case(testing::source_path("cases/paper_closed_loop.toml"),
                              {"controller.sample_rate_hz=200", "simulation.rtol=1e-10", "simulation.atol=1e-11",
                               "simulation.hold_response=false"}),
                    opt);
  }();
  return ref;
}

TEST(SampledControl, HoldResponseKeepsTheAnswerWithTenStepsPerHold) {
  const RunResult& ref = reference();
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"controller.sample_rate_hz=200"});
  ASSERT_TRUE(c.solver.hold_response);
  RunOptions opt;
  opt.store_series = false;
  const RunResult fast = simulate(c, opt);
  EXPECT_NEAR(fast.metrics.peak_tension_N, ref.metrics.peak_tension_N, kAnswerRelTol * ref.metrics.peak_tension_N);
  EXPECT_NEAR(fast.metrics.deployed_length_final_m, ref.metrics.deployed_length_final_m,
              kAnswerRelTol * ref.metrics.deployed_length_final_m);
  EXPECT_NEAR(fast.metrics.final_delta_v_mps, ref.metrics.final_delta_v_mps,
              kAnswerRelTol * std::abs(ref.metrics.final_delta_v_mps));
  ASSERT_TRUE(fast.metrics.settling_time_s && ref.metrics.settling_time_s);
  EXPECT_NEAR(*fast.metrics.settling_time_s, *ref.metrics.settling_time_s, kAnswerRelTol * *ref.metrics.settling_time_s);
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  EXPECT_LE(static_cast<double>(fast.counters.steps) / holds, kMaxStepsPerHold);
}

TEST(SampledControl, ComponentTolerancesKeepTheAnswerWithTenStepsPerHold) {
  const std::string path = testing::source_path("cases/paper_closed_loop.toml");
  RunOptions opt;
  opt.store_series = false;
  const RunResult& ref = reference();
  const Case c = read_case(path, {"controller.sample_rate_hz=200", "simulation.atol_current=1e-3",
                                  "simulation.atol_drum=1e-4", "simulation.hold_response=false"});
  const RunResult fast = simulate(c, opt);
  EXPECT_NEAR(fast.metrics.peak_tension_N, ref.metrics.peak_tension_N, kAnswerRelTol * ref.metrics.peak_tension_N);
  EXPECT_NEAR(fast.metrics.deployed_length_final_m, ref.metrics.deployed_length_final_m,
              kAnswerRelTol * ref.metrics.deployed_length_final_m);
  EXPECT_NEAR(fast.metrics.final_delta_v_mps, ref.metrics.final_delta_v_mps, kFinalDeltaVTol);
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  EXPECT_LE(static_cast<double>(fast.counters.steps) / holds, kMaxStepsPerHold);
}

}  // namespace
}  // namespace tethersim
