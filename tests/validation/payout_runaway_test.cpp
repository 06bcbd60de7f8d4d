// Fast pay-out of a lumped tether: a light target with the paper's gains runs
// the drum away (README "Lumped tether at the drum"). The run must reach its
// physical end with mass and momentum exact and a bounded number of restarts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

/// Momentum, relative to its initial magnitude (1.08 kg m/s): the issue's
/// bound; integration error at the case's rtol 1e-8 leaves 6.6e-10.
constexpr double kMomentumRelTol = 1e-9;
/// Mass: rounding of sums of ~2000 kg terms [kg].
constexpr double kMassTol = 1e-9;
/// Sum of rest lengths against L0 - phi R: rounding, relative.
constexpr double kLengthSumRelTol = 1e-9;
/// Restarts (topology changes and mode switches) per simulated second: at
/// most 1 / kMinReleaseInterval = 100 releases, plus the slack-taut
/// switches of the slack end game (about 100 per second here); 140 measured.
constexpr double kMaxRestartsPerSecond = 200.0;

TEST(PayOutRunaway, LightTargetRunsToTheTetherEndWithMassAndMomentumExact) {
  // 1 kg target, 150 m deployed of 2 km: the paper's K_Tp = 20 N/(m/s)
  // against m2 = 1 kg winds the drum to over 3000 rad/s (1 km/s pay-out).
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=50", "target.mass=1", "target.velocity=[-1,0,0]",
                            "tether.length_total=2000", "simulation.t_end=3.5", "simulation.output_dt=0.01"});
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  double t_end_event = -1.0;
  int coarsened = 0, multi = 0;
  for (const Event& e : r.events) {
    if (e.kind == EventKind::TetherEnd) t_end_event = e.time;
    coarsened += e.kind == EventKind::TetherCoarsened;
    multi += e.kind == EventKind::BeadReleased && e.detail.find("beads") != std::string::npos;
  }
  ASSERT_GT(t_end_event, 0.0) << "the drum must pay out all 1850 m";
  EXPECT_EQ(r.metrics.t_final_s, 3.5);
  EXPECT_GE(coarsened, 1);
  EXPECT_GE(multi, 1);
  const double p0 = std::hypot(s.momentum[0], s.momentum[1], s.momentum[2]);
  size_t seg0 = 0;
  for (size_t i = 0; i < s.samples(); ++i) {
    EXPECT_NEAR(s.total_mass[i], s.total_mass[0], kMassTol);
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s.momentum[3 * i + static_cast<size_t>(a)], s.momentum[static_cast<size_t>(a)], kMomentumRelTol * p0)
          << "t = " << s.time[i];
    EXPECT_LE(s.segment_count[i], kCoarsenFactor * 50);
    double sum = 0.0;
    for (int k = 0; k < s.segment_count[i]; ++k) sum += s.segment_rest_length[seg0 + static_cast<size_t>(k)];
    seg0 += static_cast<size_t>(s.segment_count[i]);
    EXPECT_NEAR(sum, s.deployed_length[i], kLengthSumRelTol * s.deployed_length[i]);
  }
  EXPECT_NEAR(s.deployed_length.back(), 2000.0, kLengthSumRelTol * 2000.0);
  EXPECT_LT(static_cast<double>(r.counters.reinits) / t_end_event, kMaxRestartsPerSecond);
}

/// The tension's own change per 0.5 ms sample near Fig. 4's first release
/// is 3 mN; splitting with the linear velocity alone dropped it by 9.5 N.
constexpr double kSmoothTensionStep = 0.05;  // [N]

TEST(PayOutRunaway, ReleasingABeadKeepsTheDrumTensionContinuous) {
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=50", "simulation.t_end=2", "simulation.output_dt=0.0005"});
  const RunResult r = simulate(c);
  double t_rel = -1.0;
  for (const Event& e : r.events)
    if (e.kind == EventKind::BeadReleased) {
      t_rel = e.time;
      break;
    }
  ASSERT_GT(t_rel, 0.0);
  const TimeSeries& s = r.series;
  int around = 0;
  for (size_t i = 1; i < s.samples(); ++i) {
    if (std::abs(s.time[i] - t_rel) > 0.005) continue;
    ++around;
    EXPECT_NEAR(s.tension_drum[i], s.tension_drum[i - 1], kSmoothTensionStep) << "t = " << s.time[i];
  }
  EXPECT_GE(around, 10);
}

TEST(PayOutRunaway, FineTetherAtRestLengthStartsTautDespiteRounding) {
  // N = 20000 on 150 m: bead coordinates interpolated between 150 m and 0
  // carry 1e-14 m of rounding, 1e-12 of a 7.5 mm segment. All start taut,
  // as the tether is at rest length and stretching (Fig. 4's 2 m/s).
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"tether.segments=20000", "simulation.output_dt=1"});
  const Plant p(c.model);
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  EXPECT_EQ(std::count(ds.segment.begin(), ds.segment.end(), SegmentMode::Taut), 20000);
}

TEST(PayOutRunaway, ZeroLengthSlackSegmentPredictsNoSwitch) {
  // Beads of a slack pile at the drum lie on top of each other: the switch
  // prediction of restart_after_switch must stay finite and predict nothing.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"tether.segments=3"});
  const Plant p(c.model);
  const StateLayout& L = p.layout();
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  for (int a = 0; a < 3; ++a) {
    y[static_cast<size_t>(L.pos(2, a))] = y[static_cast<size_t>(L.pos(1, a))];
    y[static_cast<size_t>(L.vel(2, a))] = y[static_cast<size_t>(L.vel(1, a))] + 1.0;  // separating
  }
  ds.segment[1] = SegmentMode::Slack;
  p.consistent_derivatives(0.0, y.data(), ds, yp.data());
  const auto [g, gdot] = p.segment_switch_function(y.data(), yp.data(), ds, 1);
  EXPECT_TRUE(std::isfinite(g));
  EXPECT_GT(g, 0.0);
  EXPECT_EQ(gdot, 0.0);
}

}  // namespace
}  // namespace tethersim
