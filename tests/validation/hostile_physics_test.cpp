// Answers that must not be wrong under unusual input: a rupture that starts
// above the fracture tension, collisions in 3-D, the output grid when t_end
// is off it, beads of a slack stretch passing through each other, the
// output limit, and cases that cannot start.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

/// IDA locates roots to about 1e-12 s here; 1e-6 s leaves room for the
/// interpolation over a step of free flight (tens of seconds).
constexpr double kRootTimeTol = 1e-6;

Case from(const char* file, const std::vector<std::string>& set) {
  return read_case(testing::source_path(std::string("cases/") + file), set);
}

bool has_event(const RunResult& r, EventKind kind, double t, double tol) {
  for (const Event& e : r.events)
    if (e.kind == kind && std::abs(e.time - t) <= tol) return true;
  return false;
}

TEST(Rupture, SegmentAboveTheFractureTensionAtTheStartBreaksAtTheStart) {
  // The release case starts at 351.8 N; with a 100 N tether it breaks at t = 0.
  const RunResult r = simulate(from("bench_lumped_release.toml", {"tether.segments=1", "tether.fracture_tension=100"}));
  EXPECT_TRUE(r.metrics.rupture);
  ASSERT_TRUE(r.metrics.rupture_time_s.has_value());
  EXPECT_EQ(*r.metrics.rupture_time_s, 0.0);
  EXPECT_TRUE(has_event(r, EventKind::Rupture, 0.0, 0.0));
  // Nothing holds the target afterwards: the tension record is zero after t = 0.
  for (size_t i = 1; i < r.series.samples(); ++i) ASSERT_EQ(r.series.tension_drum[i], 0.0) << i;
  EXPECT_GE(r.metrics.peak_tension_N, 100.0);
}

TEST(Rupture, SegmentThatBecomesTautAboveTheFractureTensionBreaksThen) {
  // Slack start (100 m apart, 150 m deployed), target receding at 30 m/s:
  // taut at t = 50/30 s, when the damper alone carries c * 30 m/s = 3000 N
  // against a 2041 N fracture tension.
  const RunResult r = simulate(from("paper_open_loop.toml", {"platform.position=[100,0,0]", "tether.damping=100",
                                                             "target.velocity=[-30,0,0]"}));
  EXPECT_TRUE(r.metrics.rupture);
  ASSERT_TRUE(r.metrics.rupture_time_s.has_value());
  EXPECT_NEAR(*r.metrics.rupture_time_s, 50.0 / 30.0, kRootTimeTol);
  EXPECT_NEAR(r.metrics.peak_tension_N, 100.0 * 30.0, 1e-3 * 3000.0);  // 0.1 %: k delta is still ~0 there
  EXPECT_FALSE(r.metrics.collision);
}

TEST(Rupture, ReelInOntoASlackTetherBreaksItWhenItTightens) {
  // 300 m deployed for 150 m of separation: the unlimited controller reels in
  // at over 1000 m/s, and the tether breaks the instant it tightens.
  const RunResult r = simulate(from("paper_closed_loop.toml", {"tether.deployed_length=300"}));
  EXPECT_TRUE(r.metrics.rupture);
  EXPECT_GE(r.metrics.peak_tension_N, 2041.0);
}

TEST(Collision, ThreeDimensionalPassAtADistanceIsNoCollision) {
  // Target moving sideways at 2 m/s, 150 m off: the relative angular momentum
  // 150 m x 2 m/s is conserved (central force) and the relative speed never
  // exceeds 2 m/s (energy only decreases), so the distance never falls below 150 m.
  const RunResult r = simulate(from("paper_open_loop.toml", {"target.velocity=[0,2,0]", "simulation.t_end=300"}));
  EXPECT_FALSE(r.metrics.collision);
  EXPECT_EQ(r.end_reason, EndReason::TEnd);
  double dmin = 1e300;
  for (size_t i = 0; i < r.series.samples(); ++i) {
    double d2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double d = r.series.platform_position[3 * i + k] - r.series.target_position[3 * i + k];
      d2 += d * d;
    }
    dmin = std::min(dmin, std::sqrt(d2));
  }
  EXPECT_GT(dmin, 149.0);
}

TEST(Collision, OffAxisPassInsideTheContactDistanceCollidesOnTheThreeDimensionalDistance) {
  // Slack tether, platform at (100, 0.5, 0) fixed, target along x at 2 m/s:
  // |d| = 1 m when 100 - 2t = sqrt(1 - 0.25).
  const RunResult r =
      simulate(from("paper_open_loop.toml", {"platform.position=[100,0.5,0]", "target.velocity=[2,0,0]",
                                             "platform.contact_distance=1", "platform.fixed=true"}));
  ASSERT_TRUE(r.metrics.collision);
  EXPECT_NEAR(*r.metrics.collision_time_s, (100.0 - std::sqrt(0.75)) / 2.0, kRootTimeTol);
}

TEST(Collision, ContactDistanceIsFoundAfterALongStepOfFreeFlight) {
  // Fig. 3 with 5 m of contact distance: after the slack at 1.7 s the bodies
  // fly free and IDA's steps grow to tens of seconds; the collision comes
  // 5 m / closing speed before the point-contact one.
  const RunResult point = simulate(from("paper_open_loop.toml", {}));
  const RunResult r = simulate(from("paper_open_loop.toml", {"platform.contact_distance=5"}));
  ASSERT_TRUE(point.metrics.collision);
  ASSERT_TRUE(r.metrics.collision);
  const double closing = std::abs(point.metrics.final_delta_v_mps);
  EXPECT_NEAR(*r.metrics.collision_time_s, *point.metrics.collision_time_s - 5.0 / closing, 1e-6);
}

TEST(OutputGrid, TEndOffTheGridKeepsEveryGridSampleAndStoresTEndOnce) {
  const RunResult r = simulate(from("paper_closed_loop.toml", {"simulation.t_end=1", "simulation.output_dt=0.3"}));
  const std::vector<double> expect = {0.0, 0.3, 0.6, 0.9, 1.0};
  ASSERT_EQ(r.series.time.size(), expect.size());
  for (size_t i = 0; i < expect.size(); ++i) EXPECT_NEAR(r.series.time[i], expect[i], 1e-12) << i;
  const RunResult on = simulate(from("paper_closed_loop.toml", {"simulation.t_end=0.9", "simulation.output_dt=0.3"}));
  ASSERT_EQ(on.series.time.size(), 4u);
  EXPECT_EQ(on.series.time.back(), 0.9);
}

TEST(LumpedTether, BeadsOfASlackStretchPassThroughEachOther) {
  // Slack tether of 3 segments with its beads at rest; the target runs
  // through bead 2 at x = 100/3 m, and t_end puts IDA exactly there: the
  // slack segment between them has zero length and must not stop the run.
  const double t_cross = 100.0 / 3.0;
  char t_end[64];
  std::snprintf(t_end, sizeof t_end, "simulation.t_end=%.17g", t_cross);
  const RunResult r = simulate(from("paper_open_loop.toml",
                                    {"platform.fixed=true", "tether.segments=3", "tether.beads_start_at_rest=true",
                                     "target.velocity=[1,0,0]", "platform.position=[100,0,0]",
                                     "simulation.max_steps=20000", t_end}));
  EXPECT_DOUBLE_EQ(r.metrics.t_final_s, t_cross);
  EXPECT_FALSE(r.metrics.collision);
}

TEST(OutputLimit, StoredValuesAreCheckedAsTheyGrow) {
  // A lumped tether paying out releases beads: each sample grows. The limit
  // holds on what is stored, not on the segment count the run started with.
  RunOptions opt;
  opt.max_output_values = 2.0e4;
  const Case c = from("paper_closed_loop.toml", {"tether.segments=2", "simulation.output_dt=0.001"});
  try {
    simulate(c, opt);
    FAIL() << "expected the output limit to stop the run";
  } catch (const RunError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("would exceed"), std::string::npos) << m;
    EXPECT_NE(m.find("simulation.output_dt"), std::string::npos) << m;
    EXPECT_NE(m.find("at t = "), std::string::npos) << m;
  }
  opt.store_series = false;  // without a stored series there is nothing to limit
  EXPECT_NO_THROW(simulate(c, opt));
}

TEST(CheckStart, ACaseThatCannotStartFailsBeforeTheFirstStepSayingWhere) {
  const Case c = from("paper_open_loop.toml", {"platform.mass=1e-9", "target.mass=1e-9"});
  try {
    check_start(c);
    FAIL() << "expected IDACalcIC to fail";
  } catch (const RunError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("IDACalcIC"), std::string::npos) << m;
    EXPECT_NE(m.find("at t = 0 s"), std::string::npos) << m;
    EXPECT_NE(m.find("residual evaluations"), std::string::npos) << m;
  }
  EXPECT_NO_THROW(check_start(from("paper_closed_loop.toml", {})));
}

TEST(CaseReader, IntegersAreRangeCheckedAsIntegers) {
  // 9000000000000000511 rounds to 9e18 as a double; as an integer it is over the limit.
  EXPECT_THROW(testing::table1_case({"sensors.seed=9000000000000000511"}), InputError);
  EXPECT_NO_THROW(testing::table1_case({"sensors.seed=9000000000000000000"}));
}

TEST(CaseReader, OverrideErrorsNameTheOverrideNotTheFile) {
  try {
    testing::table1_case({"simulation.t_end=-1"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("--set 'simulation.t_end=-1'", 0), 0u) << e.what();
  }
  try {
    testing::table1_case({"platform.contact_distance=1000"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("--set 'platform.contact_distance=1000'", 0), 0u) << e.what();
  }
}

TEST(CaseReader, ControlCharactersAndNulInKeysAreEscapedAndLongNamesCut) {
  const std::string nul_key = std::string("[simulation]\nt_end = 1\n\"a\\u0000b\\u001b[31m\" = 3\n");
  try {
    parse_case(nul_key, "nul.toml");
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("a\\x00b\\x1B[31m"), std::string::npos) << m;
    EXPECT_EQ(m.find('\x1b'), std::string::npos);
  }
  try {
    testing::table1_case({"simulation." + std::string(1 << 20, 'k') + "=1"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_LT(std::string(e.what()).size(), 2000u);
    EXPECT_NE(std::string(e.what()).find("bytes)"), std::string::npos);
  }
}

}  // namespace
}  // namespace tethersim
