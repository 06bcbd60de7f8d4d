// The lumped tether (N Kelvin segments with beads) against continuum-rod
// results and the invariants of mechanics.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// Energy with rtol 1e-10 over ~1e3 steps and the mode switches' 2 uN hysteresis.
constexpr double kEnergyRelTol = 1e-6;
/// Momentum of an internal-force system at rtol 1e-10: rounding of sums of
/// ~1e3 kg m/s terms plus integration error [kg m/s].
constexpr double kMomentumTolUndamped = 1e-9;
/// Momentum with pay-out at the cases' rtol 1e-8 (about 200 kg m/s in all) [kg m/s].
constexpr double kMomentumTolPayOut = 1e-6;
/// Mass: rounding of sums of ~2000 kg terms [kg].
constexpr double kMassTol = 1e-9;
/// Sum of rest lengths against L0 - phi R: rounding, relative.
constexpr double kLengthSumRelTol = 1e-9;
/// The rod frequency at N = 64: O(1/N^2) puts it near 5e-4; 0.1 % bound.
constexpr double kRodN64RelTol = 1e-3;

/// First root beta of tan(beta L) = (p1 + p2)/(p1 p2 - 1), p_j = M_j beta / mu:
/// the rod with end masses M1, M2 (free-free otherwise). Bisection on
/// (p1 p2 - 1) sin(beta L) - (p1 + p2) cos(beta L), which changes sign once in (0, pi/L].
double rod_first_beta(double M1, double M2, double mu, double L) {
  auto f = [&](double b) {
    const double p1 = M1 * b / mu, p2 = M2 * b / mu;
    return (p1 * p2 - 1.0) * std::sin(b * L) - (p1 + p2) * std::cos(b * L);
  };
  double lo = 1e-9 / L, hi = kPi / L;
  const double flo = f(lo);
  EXPECT_LT(flo * f(hi), 0.0);
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (f(mid) * flo > 0.0) lo = mid; else hi = mid;
  }
  return 0.5 * (lo + hi);
}

/// First elastic angular frequency of the lumped model: eigenvalues of
/// M^-1 K along the line, K = dF/dr from the analytic Jacobian at a taut,
/// straight, resting state (no damping), M the node masses.
double lumped_first_omega(const Case& c) {
  const Plant p(c.model);
  const StateLayout& L = p.layout();
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  for (auto& m : ds.segment) m = SegmentMode::Taut;
  std::vector<double> J(static_cast<size_t>(p.pattern().nnz()));
  EXPECT_EQ(p.jacobian(0.0, 0.0, y.data(), yp.data(), ds, J.data()), 0);
  const int n = L.nodes();
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd M(n);
  for (int a = 0; a < n; ++a) {
    M[a] = p.node_mass(y.data(), a);
    for (int b = 0; b < n; ++b)
      if (p.pattern().contains(L.vel(a), L.pos(b))) K(a, b) = J[static_cast<size_t>(p.pattern().slot(L.vel(a), L.pos(b)))];
  }
  // Symmetric form M^-1/2 K M^-1/2.
  const Eigen::VectorXd s = M.cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd S = s.asDiagonal() * K * s.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (S + S.transpose()));
  // Eigenvalue 0 is the rigid-body mode; the next is the first elastic one.
  return std::sqrt(es.eigenvalues()[1]);
}

TEST(LumpedTether, FirstFrequencyConvergesToTheRodAsOneOverNSquared) {
  // A 50 g target on 150 m of Table 1 Kevlar (0.17 kg): the tether is the heavier.
  const std::vector<std::string> set = {"tether.damping=0", "target.mass=0.05", "platform.position=[150.001,0,0]"};
  const Case base = testing::table1_case(set);
  const double mu = base.model.tether.linear_density(), L = base.model.tether.deployed_length;
  const double EA = base.model.tether.EA();
  // The wound tether rides with the platform; the rod's end masses are the bodies.
  const double M1 = base.model.platform.mass + mu * (base.model.tether.length_total - L);
  const double omega_rod = rod_first_beta(M1, base.model.target.mass, mu, L) * std::sqrt(EA / mu);
  std::vector<double> err;
  for (int N : {8, 16, 32, 64}) {
    auto s = set;
    s.push_back("tether.segments=" + std::to_string(N));
    const double w = lumped_first_omega(testing::table1_case(s));
    err.push_back(std::abs(w - omega_rod) / omega_rod);
  }
  // O(1/N^2): each halving of the segment length divides the error by ~4.
  for (size_t i = 1; i < err.size(); ++i) {
    EXPECT_GT(err[i - 1] / err[i], 3.5) << i;
    EXPECT_LT(err[i - 1] / err[i], 4.5) << i;
  }
  EXPECT_LT(err.back(), kRodN64RelTol);
}

/// Wave travel. The discrete chain disperses the step: its front spreads over
/// about 15 % of L/c around the bar-speed arrival, which light damping
/// (sigma = 3e-5 s) keeps free of slack chatter without moving it. The
/// front's midpoint arrives within 1 % of L/c and the plateau tension is
/// within 1 % of mu c dv (measured: 0.2 % and 0.1 % at N = 200).
constexpr double kWaveArrivalRelTol = 0.01;
constexpr double kWaveJumpRelTol = 0.01;

TEST(LumpedTether, VelocityStepTravelsAtTheBarSpeedWithTensionJumpMuCDeltaV) {
  const double dv = 1.0;
  const Case c = read_case(testing::source_path("cases/bench_lumped_release.toml"),
                           {"tether.segments=200", "platform.position=[150,0,0]", "target.velocity=[-1,0,0]",
                            "tether.beads_start_at_rest=true", "tether.damping=0.01", "simulation.t_end=0.04",
                            "simulation.output_dt=0.00005", "simulation.rtol=1e-8"});
  const RunResult r = simulate(c);
  const TetherParams& tp = c.model.tether;
  const double wave_speed = std::sqrt(tp.youngs_modulus / tp.density);
  const double T_L = tp.deployed_length / wave_speed;
  const double jump = tp.linear_density() * wave_speed * dv;
  const TimeSeries& s = r.series;
  // Arrival at the fixed platform: the reflected tension doubles to 2 mu c dv;
  // the front's midpoint, mu c dv, marks the arrival.
  double arrival = -1.0;
  for (size_t i = 0; i < s.samples(); ++i)
    if (s.tension_drum[i] > jump) {
      arrival = s.time[i];
      break;
    }
  EXPECT_NEAR(arrival, T_L, kWaveArrivalRelTol * T_L);
  // Ahead of the front the drum end is still slack: exactly zero tension.
  for (size_t i = 0; i < s.samples() && s.time[i] < 0.8 * T_L; ++i) EXPECT_EQ(s.tension_drum[i], 0.0);
  double sum = 0.0, sum_after = 0.0;
  int n = 0, n_after = 0;
  for (size_t i = 0; i < s.samples(); ++i) {
    if (s.time[i] > 0.2 * T_L && s.time[i] < 0.8 * T_L) sum += s.tension_target[i], ++n;
    if (s.time[i] > 1.2 * T_L && s.time[i] < 1.6 * T_L) sum_after += s.tension_drum[i], ++n_after;
  }
  EXPECT_NEAR(sum / n, jump, kWaveJumpRelTol * jump);
  EXPECT_NEAR(sum_after / n_after, 2.0 * jump, 2.0 * kWaveJumpRelTol * jump);
}

/// Elastic energy of the stored state of sample i.
double elastic_energy(const TimeSeries& s, size_t i, double EA) {
  const int ns = s.segment_count[i];
  size_t seg0 = 0, node0 = 0;
  for (size_t k = 0; k < i; ++k) seg0 += static_cast<size_t>(s.segment_count[k]), node0 += static_cast<size_t>(s.segment_count[k] - 1);
  auto node = [&](int n) -> Eigen::Vector3d {
    if (n == 0) return Eigen::Map<const Eigen::Vector3d>(&s.platform_position[3 * i]);
    if (n == ns) return Eigen::Map<const Eigen::Vector3d>(&s.target_position[3 * i]);
    return Eigen::Map<const Eigen::Vector3d>(&s.node_position[3 * (node0 + static_cast<size_t>(n - 1))]);
  };
  double E = 0.0;
  for (int k = 0; k < ns; ++k) {
    const double l = s.segment_rest_length[seg0 + static_cast<size_t>(k)];
    const double d = (node(k + 1) - node(k)).norm() - l;
    if (s.segment_tension[seg0 + static_cast<size_t>(k)] > 0.0) E += 0.5 * EA / l * d * d;
  }
  return E;
}

TEST(LumpedTether, UndampedEnergyAndMomentumAreConserved) {
  // 3-D: the target starts with a sideways velocity; the drum is braked.
  const Case c = testing::table1_case({"tether.segments=20", "tether.damping=0", "simulation.rtol=1e-10",
                                       "simulation.atol=1e-11", "target.velocity=[-2.0, 0.5, -0.3]",
                                       "platform.velocity=[0.0, 0.1, 0.0]"},
                                      3.0);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  const Plant p(c.model);
  auto kinetic = [&](size_t i) {
    double E = 0.0;
    auto add = [&](double m, const double* v) { E += 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
    add(s.platform_mass[i], &s.platform_velocity[3 * i]);
    add(c.model.target.mass + 0.5 * c.model.tether.linear_density() * c.model.tether.deployed_length / 20,
        &s.target_velocity[3 * i]);
    size_t node0 = 0;
    for (size_t k = 0; k < i; ++k) node0 += static_cast<size_t>(s.segment_count[k] - 1);
    for (int n = 0; n < s.segment_count[i] - 1; ++n)
      add(s.node_mass[node0 + static_cast<size_t>(n)], &s.node_velocity[3 * (node0 + static_cast<size_t>(n))]);
    return E;
  };
  const double E0 = kinetic(0) + elastic_energy(s, 0, c.model.tether.EA());
  bool any_slack = false;
  for (const Event& e : r.events) any_slack = any_slack || e.kind == EventKind::Slack;
  EXPECT_TRUE(any_slack);  // the test crosses mode switches
  for (size_t i = 0; i < s.samples(); ++i) {
    const double E = kinetic(i) + elastic_energy(s, i, c.model.tether.EA());
    EXPECT_NEAR(E, E0, kEnergyRelTol * E0) << "t = " << s.time[i];
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s.momentum[3 * i + static_cast<size_t>(a)], s.momentum[static_cast<size_t>(a)], kMomentumTolUndamped);
  }
}

TEST(LumpedTether, PayOutConservesMassAndMomentumAndReleasesBeads) {
  // Closed loop with F = 0: 9.5 m paid out through the drum, beads released.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=20", "simulation.t_end=25"});
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  EXPECT_GT(r.segments_final, 20);
  int released = 0;
  for (const Event& e : r.events) released += e.kind == EventKind::BeadReleased;
  EXPECT_EQ(released, r.segments_final - 20);
  size_t seg0 = 0;
  for (size_t i = 0; i < s.samples(); ++i) {
    EXPECT_NEAR(s.total_mass[i], s.total_mass[0], kMassTol);
    // The flux term makes momentum exact: integration error only.
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s.momentum[3 * i + static_cast<size_t>(a)], s.momentum[static_cast<size_t>(a)], kMomentumTolPayOut);
    // Rest lengths add up to the deployed length L0 - phi R.
    double sum = 0.0;
    for (int k = 0; k < s.segment_count[i]; ++k) sum += s.segment_rest_length[seg0 + static_cast<size_t>(k)];
    seg0 += static_cast<size_t>(s.segment_count[i]);
    EXPECT_NEAR(sum, s.deployed_length[i], kLengthSumRelTol * s.deployed_length[i]);
  }
  EXPECT_GT(s.deployed_length.back() - s.deployed_length.front(), 9.0);
}

TEST(LumpedTether, ReelInAbsorbsBeadsConservingMassAndMomentum) {
  // The target drifts toward the platform; a biased tension sensor (T_meas =
  // T - 1 N) makes the controller hold about 1 N by reeling in: beads are absorbed.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=20", "target.velocity=[0.3,0,0]", "controller.outer_gain=1",
                            "sensors.tension_bias=-2", "simulation.t_end=30"});
  const RunResult r = simulate(c);
  EXPECT_LT(r.segments_final, 20);
  int absorbed = 0;
  for (const Event& e : r.events) absorbed += e.kind == EventKind::BeadAbsorbed;
  EXPECT_EQ(absorbed, 20 - r.segments_final);
  const TimeSeries& s = r.series;
  for (size_t i = 0; i < s.samples(); ++i) {
    EXPECT_NEAR(s.total_mass[i], s.total_mass[0], kMassTol);
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s.momentum[3 * i + static_cast<size_t>(a)], s.momentum[static_cast<size_t>(a)], kMomentumTolPayOut);
  }
  EXPECT_LT(s.deployed_length.back(), s.deployed_length.front() - 10.0);
}

/// "N = 50 within 1 %": Kevlar at 150 m weighs 0.17 kg against a 100 kg target.
constexpr double kLumpedVsSpringRelTol = 0.01;

TEST(LumpedTether, FiftySegmentsReproduceFigure3) {
  const Case one = read_case(testing::source_path("cases/paper_open_loop.toml"));
  const Case fifty = read_case(testing::source_path("cases/paper_open_loop.toml"), {"tether.segments=50"});
  const RunMetrics a = simulate(one).metrics, b = simulate(fifty).metrics;
  EXPECT_NEAR(b.peak_tension_N, a.peak_tension_N, kLumpedVsSpringRelTol * a.peak_tension_N);
  EXPECT_NEAR(*b.first_slack_s, *a.first_slack_s, kLumpedVsSpringRelTol * *a.first_slack_s);
  EXPECT_NEAR(b.final_target_velocity_mps, a.final_target_velocity_mps,
              kLumpedVsSpringRelTol * std::abs(a.final_target_velocity_mps));
  ASSERT_TRUE(b.collision);
  EXPECT_NEAR(*b.collision_time_s, *a.collision_time_s, kLumpedVsSpringRelTol * *a.collision_time_s);
}

TEST(LumpedTether, FiftySegmentsInTheClosedLoopShowTheTensionWave) {
  // The controller sees the drum end; the far end of a 150 m tether feels the
  // pay-out only after L/c = 23 ms, comparable to the tension loop's 11 ms:
  // the single spring cannot show the overshoot at the target.
  const Case one = read_case(testing::source_path("cases/paper_closed_loop.toml"));
  const Case fifty = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"tether.segments=50"});
  const RunResult a = simulate(one), b = simulate(fifty);
  EXPECT_NEAR(b.metrics.deployed_length_final_m, a.metrics.deployed_length_final_m,
              kLumpedVsSpringRelTol * a.metrics.deployed_length_final_m);
  EXPECT_LT(std::abs(b.metrics.final_delta_v_mps), 0.05);  // the Fig. 4 criterion
  double drum_peak = 0.0;
  for (double T : b.series.tension_drum) drum_peak = std::max(drum_peak, T);
  // The regulated end agrees with the spring (measured 0.2 %; 2 % band), the
  // far end overshoots by far more than that (measured +67 %; asserted +30 %).
  EXPECT_NEAR(drum_peak, a.metrics.peak_tension_N, 0.02 * a.metrics.peak_tension_N);
  EXPECT_GT(b.metrics.peak_tension_N, 1.3 * a.metrics.peak_tension_N);
}

/// bench/mc_realistic_guarded.toml's lumped arm: N = 50 (3 m segments of
/// k = 1.6e4 N/m), 3-D, stick-slip, rtol 1e-5 / atol 1e-6.
Case guarded_lumped_sample(long long i, double t_end) {
  const Campaign camp = read_campaign(testing::source_path("bench/mc_realistic_guarded.toml"));
  const auto arm = std::find_if(camp.arms.begin(), camp.arms.end(),
                                [](const Arm& a) { return a.model == TetherModel::Lumped; });
  EXPECT_NE(arm, camp.arms.end());
  Case c = sample_case(camp, i, *arm, false);
  EXPECT_EQ(c.model.tether.segments, 50);
  c.solver.t_end = t_end;
  return c;
}

TEST(LumpedTether, TheIntegrationErrorDoesNotToggleASegmentsMode) {
  // Sample 223: from 26.3 s segment 1 lies near zero tension. With a
  // re-tension threshold of 1e-9 Tf (2 uN) against the 0.016 N that atol
  // resolves there, the integration error re-tensioned it every ~10 us and
  // the run failed past 100 000 events at 26.97 s. A slack segment now
  // re-tensions past k atol: 66 mode switches by 27 s.
  RunOptions opt;
  opt.store_series = false;
  RunResult r;
  ASSERT_NO_THROW(r = simulate(guarded_lumped_sample(223, 27.0), opt));
  EXPECT_EQ(r.end_reason, EndReason::TEnd);
  long switches = 0;
  for (const Event& e : r.events) switches += e.kind == EventKind::Slack || e.kind == EventKind::Taut;
  // Slack waves of the end game: tens of switches, against the chatter's
  // thousands a millisecond.
  constexpr long kMaxModeSwitches = 500;
  EXPECT_GT(switches, 0);  // the run crosses the end game's slack
  EXPECT_LE(switches, kMaxModeSwitches);
}

TEST(LumpedTether, ABriefSlackIsFoundAtALooseTolerance) {
  // Sample 24 goes slack for 91 us at 26.07 s (rtol 1e-8 and 1e-10 agree).
  // Its Kelvin force dips below zero by less than the 0.016 N that atol
  // resolves: a taut segment must still go slack where the force crosses
  // zero (a band of k atol on that side too hid this slack at rtol 1e-5 and
  // called the lost capture captured).
  RunOptions opt;
  opt.store_series = false;
  const Case loose = guarded_lumped_sample(24, 26.2);
  Case tight = loose;
  tight.solver.rtol = 1e-8;
  tight.solver.atol = 1e-9;
  const RunResult a = simulate(loose, opt), b = simulate(tight, opt);
  ASSERT_TRUE(b.metrics.first_slack_s.has_value());
  ASSERT_TRUE(a.metrics.first_slack_s.has_value());
  // A tenth of the slack's 91 us: the same slack, not a later one (measured 1.6e-7 s).
  constexpr double kSlackTimeTol = 1e-5;  // [s]
  EXPECT_NEAR(*a.metrics.first_slack_s, *b.metrics.first_slack_s, kSlackTimeTol);
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

/// A slack segment re-tensions at zero stretch: its force jumps to its
/// damping times the stretch rate. Each segment keeps sigma = c/k, so its
/// damping is N c, and a snap's peak grows with N (README, "Limitations").
/// cases/bench_snap_taut.toml: the beads at rest on a chord 1/150 short of
/// the rest length, the target leaving at 1 m/s, so the target's segment
/// re-tensions at delta_dot = 1 m/s exactly (free beads, no force before).
/// The threshold past which it re-tensions, k x atol, is 2.7e-6 of N c x 1 m/s
/// at every N (both scale with N; measured: the peaks exceed N c x 1 m/s by
/// exactly that); 1e-4 leaves room for the step that first sees the force.
constexpr double kSnapForceRelTol = 1e-4;

TEST(LumpedTether, ASegmentSnapsTautAtItsDampingTimesTheStretchRate) {
  RunOptions opt;
  opt.store_series = false;
  for (const int N : {200, 400}) {
    // The target's segment, (150 m / N) x (1/150) short, re-tensions at
    // (1 m / N) / (1 m/s): 5 ms at N = 200.
    const Case c = read_case(testing::source_path("cases/bench_snap_taut.toml"),
                             {"tether.segments=" + std::to_string(N), "simulation.t_end=0.01"});
    const RunResult r = simulate(c, opt);
    // The target's speed away from the fixed platform, its bead at rest [m/s].
    const double stretch_rate = -c.model.target.velocity.x();
    const double snap = N * c.model.tether.damping * stretch_rate;
    EXPECT_NEAR(r.metrics.peak_tension_target_N, snap, kSnapForceRelTol * snap) << "N = " << N;
    EXPECT_FALSE(r.metrics.rupture) << "N = " << N;
  }
}

TEST(LumpedTether, LargestAllowedSizeStartsAndRuns) {
  // tether.segments at its limit (kMaxSegments): 7.5 mm segments of 6.5e6 N/m
  // on 8.5 mg beads. IDACalcIC starts from the plant's exact y'.
  const Case c = read_case(testing::source_path("cases/bench_lumped_release.toml"),
                           {"tether.segments=" + std::to_string(kMaxSegments), "simulation.t_end=0.002",
                            "simulation.output_dt=0.001"});
  RunOptions opt;
  opt.store_series = false;
  const RunResult r = simulate(c, opt);
  EXPECT_EQ(r.metrics.t_final_s, 0.002);
  EXPECT_NEAR(r.metrics.peak_tension_N, 351.8, 0.5);  // k x at release
}

}  // namespace
}  // namespace tethersim
