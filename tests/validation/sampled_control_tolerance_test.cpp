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

TEST(SampledControl, HeldBeadsKeepTheAnswerInFewerSteps) {
  // The realistic sample at N = 10 for its first 12 s (no slack before 23.9
  // s): IDA integrates y - u with u over the drum, the motor and, with
  // simulation.hold_beads = 2, the two beads next to the drum. Any u leaves
  // the DAE as it is, so the answer stays within the integration's error
  // (kAnswerRelTol, the bound for runs without slack); what the beads in u
  // buy is fewer steps (30 s: 42.8 against 28.7 per hold, docs/benchmarks.md).
  const std::string path = testing::source_path("cases/paper_closed_loop.toml");
  RunOptions opt;
  opt.store_series = false;
  auto run = [&](const char* beads) {
    return simulate(read_case(path, {"tether.segments=10", "controller.sample_rate_hz=200", "motor.voltage_limit=12",
                                     "sensors.tension_noise_std=0.2", "sensors.delta_v_noise_std=0.01",
                                     "simulation.t_end=12", "drum.coulomb_model=\"stick_slip\"", beads}),
                    opt);
  };
  const RunResult drum_only = run("simulation.hold_beads=0"), beads = run("simulation.hold_beads=2");
  ASSERT_FALSE(drum_only.metrics.first_slack_s);
  EXPECT_NEAR(beads.metrics.peak_tension_N, drum_only.metrics.peak_tension_N,
              kAnswerRelTol * drum_only.metrics.peak_tension_N);
  EXPECT_NEAR(beads.metrics.deployed_length_final_m, drum_only.metrics.deployed_length_final_m,
              kAnswerRelTol * drum_only.metrics.deployed_length_final_m);
  EXPECT_NEAR(beads.metrics.final_delta_v_mps, drum_only.metrics.final_delta_v_mps,
              kAnswerRelTol * std::abs(drum_only.metrics.final_delta_v_mps));
  EXPECT_LT(beads.counters.steps, drum_only.counters.steps);
}

}  // namespace
}  // namespace tethersim
