// The combination in a circular orbit's Hill (Clohessy-Wiltshire) frame:
// x radial, y along-track, z orbit normal, every node under
//   x'' - 2n y' - 3n^2 x = f_x/m,  y'' + 2n x' = f_y/m,  z'' + n^2 z = f_z/m,
// against the closed-form CW solution, the libration of a dumbbell, the
// gravity-gradient tension of a hanging massive tether and the Jacobi integral.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// CW over one orbit at rtol = atol = 1e-12: IDA's global error over ~1e4
/// steps stays below 1e-8 of the motion's size (the requirement).
constexpr double kCwRelTol = 1e-8;
/// A dumbbell at its equilibrium stretch stays there: only IDA's error (rtol
/// 1e-10) moves the tension, relative.
constexpr double kStaticTensionRelTol = 1e-7;
/// Libration periods at 0.01 rad amplitude: the finite-amplitude shift
/// O(theta0^2) ~ 1e-4 and the elastic one O(3 n^2 m_r / k) ~ 1e-4, with margin.
constexpr double kLibrationRelTol = 1e-3;
/// Hanging tether against the continuum: stretch (T/EA ~ 1e-4), the lumped
/// end cells (~1e-5) and what remains of the settling transient.
constexpr double kProfileRelTol = 1e-3;
/// Jacobi integral over one orbit at rtol 1e-10 with mode switches (2 uN
/// hysteresis), relative to the size of its terms.
constexpr double kJacobiRelTol = 1e-6;

std::string vec(double x, double y, double z) {
  char b[160];
  std::snprintf(b, sizeof b, "[%.17g, %.17g, %.17g]", x, y, z);
  return b;
}
std::string num(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

Eigen::Vector3d at(const std::vector<double>& v, size_t i) { return Eigen::Map<const Eigen::Vector3d>(&v[3 * i]); }

/// Closed-form CW solution from (r0, v0) after time t.
void cw(double n, const Eigen::Vector3d& r0, const Eigen::Vector3d& v0, double t, Eigen::Vector3d& r,
        Eigen::Vector3d& v) {
  const double s = std::sin(n * t), c = std::cos(n * t);
  r[0] = (4 - 3 * c) * r0[0] + s / n * v0[0] + 2 / n * (1 - c) * v0[1];
  r[1] = 6 * (s - n * t) * r0[0] + r0[1] - 2 / n * (1 - c) * v0[0] + (4 * s - 3 * n * t) / n * v0[1];
  r[2] = r0[2] * c + v0[2] / n * s;
  v[0] = 3 * n * s * r0[0] + c * v0[0] + 2 * s * v0[1];
  v[1] = -6 * n * (1 - c) * r0[0] - 2 * s * v0[0] + (4 * c - 3) * v0[1];
  v[2] = -r0[2] * n * s + v0[2] * c;
}

TEST(Orbit, DisabledIsFreeSpaceBitForBit) {
  const Case a = read_case(testing::source_path("cases/paper_closed_loop.toml"), {"simulation.t_end=5"});
  const Case b = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"simulation.t_end=5", "orbit.enabled=false", "orbit.altitude=500e3"});
  const RunResult ra = simulate(a), rb = simulate(b);
  EXPECT_EQ(ra.series.tension_drum, rb.series.tension_drum);
  EXPECT_EQ(ra.series.target_position, rb.series.target_position);
  EXPECT_EQ(ra.metrics.peak_tension_N, rb.metrics.peak_tension_N);
}

TEST(Orbit, AltitudeGivesTheKeplerMeanMotion) {
  const Case c = testing::table1_case({"orbit.enabled=true", "orbit.altitude=500000"});
  // n = sqrt(mu / a^3), a = 6378137 + 500000 m: 1.10678e-3 rad/s, a period of 94.6 min.
  EXPECT_NEAR(c.model.orbit.n(), std::sqrt(3.986004418e14 / std::pow(6878137.0, 3)), 1e-18);
  EXPECT_NEAR(2 * kPi / c.model.orbit.n() / 60.0, 94.62, 0.01);
}

TEST(Orbit, FreeBodiesFollowTheClohessyWiltshireSolutionOverAnOrbit) {
  // A slack tether (300 m against at most ~150 m of separation): the bodies
  // move freely. The platform sits at an along-track offset (an equilibrium),
  // the target on a drifting 3-D relative orbit.
  const double n = OrbitParams{true, std::numeric_limits<double>::quiet_NaN(), 500e3}.n();
  const double T = 2 * kPi / n;
  const Eigen::Vector3d rp0(0, 80, 0), rt0(20, 0, 5), vt0(0.01, -2 * n * 20 + 1e-3, 0.02);
  const Case c = testing::table1_case(
      {"orbit.enabled=true", "orbit.altitude=500000", "tether.deployed_length=300", "tether.damping=0",
       "platform.position=" + vec(rp0[0], rp0[1], rp0[2]), "target.position=" + vec(rt0[0], rt0[1], rt0[2]),
       "target.velocity=" + vec(vt0[0], vt0[1], vt0[2]), "simulation.t_end=" + num(T),
       "simulation.output_dt=" + num(T / 200), "simulation.rtol=1e-12", "simulation.atol=1e-12"});
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  ASSERT_NEAR(s.time.back(), T, 1e-9 * T);
  double scale = 0.0, worst = 0.0, worst_platform = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    Eigen::Vector3d re, ve;
    cw(n, rt0, vt0, s.time[i], re, ve);
    scale = std::max(scale, re.norm());
    worst = std::max(worst, (at(s.target_position, i) - re).norm());
    worst_platform = std::max(worst_platform, (at(s.platform_position, i) - rp0).norm());
  }
  EXPECT_LT(worst, kCwRelTol * scale) << "largest deviation " << worst << " m over a motion of " << scale << " m";
  EXPECT_LT(worst_platform, kCwRelTol * rp0.norm());
  EXPECT_FALSE(r.metrics.collision);
}

/// A dumbbell (platform, target, one segment) through the centre of mass at
/// the origin, along the radial, at its equilibrium stretch, turned by
/// `pitch` in the orbit plane or `roll` out of it.
Case dumbbell(double n, double t_end, double pitch, double roll, double* tension) {
  const Case base = testing::table1_case({"orbit.enabled=true", "orbit.mean_motion=" + num(n)});
  const double mp = base.model.platform.mass, mt = base.model.target.mass, mr = mp * mt / (mp + mt);
  const double l = base.model.tether.deployed_length, k = base.model.tether.EA() / l;
  // T = k (L - l) = 3 n^2 L m_r: the tension that holds each body against the gradient.
  const double L = l / (1.0 - 3 * n * n * mr / k);
  *tension = 3 * n * n * L * mr;
  const Eigen::Vector3d e(std::cos(pitch) * std::cos(roll), std::sin(pitch) * std::cos(roll), std::sin(roll));
  const Eigen::Vector3d rp = -L * mt / (mp + mt) * e, rt = L * mp / (mp + mt) * e;
  return testing::table1_case({"orbit.enabled=true", "orbit.mean_motion=" + num(n),
                               "platform.position=" + vec(rp[0], rp[1], rp[2]),
                               "target.position=" + vec(rt[0], rt[1], rt[2]), "target.velocity=[0, 0, 0]",
                               "simulation.t_end=" + num(t_end), "simulation.output_dt=0.5",
                               "simulation.rtol=1e-10", "simulation.atol=1e-10"});
}

TEST(Orbit, RadialDumbbellHoldsTheGravityGradientTension) {
  double T = 0.0;
  const Case c = dumbbell(1e-2, 200.0, 0.0, 0.0, &T);
  const RunResult r = simulate(c);
  ASSERT_GT(T, 1.0);  // 3 n^2 L m_r = 4.3 N at n = 0.01 rad/s
  for (size_t i = 0; i < r.series.samples(); ++i)
    ASSERT_NEAR(r.series.tension_drum[i], T, kStaticTensionRelTol * T) << "t = " << r.series.time[i];
}

/// Mean period of a signal's rising zero crossings (linear interpolation).
double period(const std::vector<double>& t, const std::vector<double>& x) {
  std::vector<double> up;
  for (size_t i = 1; i < x.size(); ++i)
    if (x[i - 1] < 0.0 && x[i] >= 0.0) up.push_back(t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]));
  EXPECT_GE(up.size(), 3u);
  return up.size() < 2 ? 0.0 : (up.back() - up.front()) / static_cast<double>(up.size() - 1);
}

TEST(Orbit, DumbbellLibratesAtRootThreeNInPlaneAndTwoNOutOfPlane) {
  const double n = 1e-2, theta0 = 0.01;
  double T = 0.0;
  for (const bool in_plane : {true, false}) {
    const double expected = 2 * kPi / ((in_plane ? std::sqrt(3.0) : 2.0) * n);
    const Case c = dumbbell(n, 3.5 * expected, in_plane ? theta0 : 0.0, in_plane ? 0.0 : theta0, &T);
    const RunResult r = simulate(c);
    const TimeSeries& s = r.series;
    std::vector<double> angle(s.samples());
    for (size_t i = 0; i < s.samples(); ++i) {
      const Eigen::Vector3d d = at(s.target_position, i) - at(s.platform_position, i);
      angle[i] = in_plane ? std::atan2(d[1], d[0]) : std::asin(d[2] / d.norm());
    }
    EXPECT_NEAR(period(s.time, angle), expected, kLibrationRelTol * expected) << (in_plane ? "in plane" : "out of plane");
    EXPECT_FALSE(r.metrics.first_slack_s.has_value());
  }
}

TEST(Orbit, HangingMassiveTetherHasTheGravityGradientTensionProfile) {
  // A heavy tether (11.8 kg deployed, 11.8 kg wound on the drum) and a 10 kg
  // target, radial, the centre of mass at the origin; damped to rest
  // (damping 20 N s/m: the target's axial mode, 1.1 s, decays in about 1 s).
  const double n = 1e-2;
  const int N = 50;
  std::vector<std::string> set = {"orbit.enabled=true", "orbit.mean_motion=" + num(n), "tether.segments=" + std::to_string(N),
                                  "tether.density=1e5", "tether.damping=20", "target.mass=10", "target.velocity=[0, 0, 0]",
                                  "simulation.rtol=1e-10", "simulation.atol=1e-10", "simulation.output_dt=1"};
  const Case probe = testing::table1_case(set);
  const Plant p(probe.model);
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  double M = 0.0, first = 0.0;
  for (int k = 0; k <= N; ++k) {
    M += p.node_mass(y.data(), k);
    first += p.node_mass(y.data(), k) * k / N;
  }
  const double L = probe.model.tether.deployed_length, g = first / M;  // centre of mass at r_p + g (r_t - r_p)
  set.push_back("platform.position=" + vec(-g * L, 0, 0));
  set.push_back("target.position=" + vec((1 - g) * L, 0, 0));
  const Case c = testing::table1_case(set, 60.0);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  const size_t last = s.samples() - 1;
  ASSERT_EQ(s.segment_count[last], N);
  const double mu = c.model.tether.linear_density(), mt = c.model.target.mass;
  const double xt = s.target_position[3 * last], xp = s.platform_position[3 * last];
  const double mp = c.model.platform.mass + mu * (c.model.tether.length_total - L);  // dry + wound tether
  // Continuum: every element beyond x pulls 3 n^2 x dm outward.
  auto continuum = [&](double x) {
    return x >= 0 ? 3 * n * n * (mt * xt + 0.5 * mu * (xt * xt - x * x))
                  : 3 * n * n * (mp * -xp + 0.5 * mu * (xp * xp - x * x));
  };
  const size_t seg0 = static_cast<size_t>(N) * last, node0 = static_cast<size_t>(N - 1) * last;
  auto node_x = [&](int k) { return k == 0 ? xp : (k == N ? xt : s.node_position[3 * (node0 + static_cast<size_t>(k - 1))]); };
  double lo = 1e300, hi = 0.0;
  for (int k = 0; k < N; ++k) {
    const double T = s.segment_tension[seg0 + static_cast<size_t>(k)], x = 0.5 * (node_x(k) + node_x(k + 1));
    const double expected = continuum(x);
    EXPECT_NEAR(T, expected, kProfileRelTol * expected) << "segment " << k << " at x = " << x << " m";
    lo = std::min(lo, T);
    hi = std::max(hi, T);
  }
  EXPECT_GT(hi / lo, 1.3);  // the profile is not flat: the tether's own mass matters
}

TEST(Orbit, JacobiIntegralIsConservedOverAnOrbit) {
  // No damping, the drum braked (no friction, no motor), 3-D motion with mode
  // switches. A soft tether (E / 100) keeps the undamped axial modes slow
  // enough to follow for a whole orbit in a few seconds.
  const double n = 1e-2;
  const Case c = testing::table1_case({"orbit.enabled=true", "orbit.mean_motion=" + num(n), "tether.segments=3",
                                       "tether.damping=0", "tether.density=1e4", "tether.youngs_modulus=6.2e8", "target.velocity=[-0.05, 0.03, -0.02]",
                                       "platform.velocity=[0.0, 0.01, 0.0]", "simulation.rtol=1e-10",
                                       "simulation.atol=1e-11", "simulation.output_dt=1"},
                                      2 * kPi / n);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  const Plant p(c.model);
  const StateLayout& L = p.layout();
  std::vector<double> y, yp;
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  const int N = c.model.tether.segments;
  double C0 = 0.0, scale = 0.0, worst = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    ASSERT_EQ(s.segment_count[i], N);
    for (int k = 0; k <= N; ++k) {
      const double* r0 = k == 0 ? &s.platform_position[3 * i]
                                : (k == N ? &s.target_position[3 * i] : &s.node_position[3 * (static_cast<size_t>(N - 1) * i + static_cast<size_t>(k - 1))]);
      const double* v0 = k == 0 ? &s.platform_velocity[3 * i]
                                : (k == N ? &s.target_velocity[3 * i] : &s.node_velocity[3 * (static_cast<size_t>(N - 1) * i + static_cast<size_t>(k - 1))]);
      for (int a = 0; a < 3; ++a) {
        y[static_cast<size_t>(L.pos(k, a))] = r0[a];
        y[static_cast<size_t>(L.vel(k, a))] = v0[a];
      }
    }
    y[static_cast<size_t>(L.drum_angle())] = s.drum_angle[i];
    y[static_cast<size_t>(L.drum_rate())] = s.drum_rate[i];
    for (int k = 0; k < N; ++k)
      ds.segment[static_cast<size_t>(k)] =
          s.segment_tension[static_cast<size_t>(N) * i + static_cast<size_t>(k)] > 0.0 ? SegmentMode::Taut : SegmentMode::Slack;
    const double C = p.jacobi_integral(y.data(), ds);
    if (i == 0) {
      C0 = C;
      // The size of the integral's terms: kinetic energy and |effective potential|.
      for (int k = 0; k <= N; ++k) {
        const Eigen::Vector3d rk(y[L.pos(k, 0)], y[L.pos(k, 1)], y[L.pos(k, 2)]), vk(y[L.vel(k, 0)], y[L.vel(k, 1)], y[L.vel(k, 2)]);
        scale += p.node_mass(y.data(), k) * (0.5 * vk.squaredNorm() + 0.5 * n * n * (3 * rk[0] * rk[0] + rk[2] * rk[2]));
      }
    }
    worst = std::max(worst, std::abs(C - C0));
  }
  bool switched = false;
  for (const Event& e : r.events) switched = switched || e.kind == EventKind::Slack || e.kind == EventKind::Taut;
  EXPECT_TRUE(switched) << "the test should cross mode switches";
  EXPECT_LT(worst, kJacobiRelTol * scale) << "C(0) = " << C0 << " J, scale " << scale << " J";
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

std::string input_error(const std::vector<std::string>& set) {
  try {
    testing::table1_case(set);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Orbit, BadOrbitSettingsNameTheKey) {
  EXPECT_NE(input_error({"orbit.enabled=true"}).find("orbit.mean_motion [rad/s] or orbit.altitude"), std::string::npos);
  EXPECT_NE(input_error({"orbit.enabled=true", "orbit.mean_motion=1e-3", "orbit.altitude=5e5"}).find("not both"),
            std::string::npos);
  EXPECT_EQ(input_error({"orbit.mean_motion=1e-3"}), "") << "kept, unused, while the orbit is off";
  EXPECT_NE(input_error({"orbit.enabled=true", "orbit.altitude=-1"}).find("orbit.altitude"), std::string::npos);
  EXPECT_NE(input_error({"orbit.enabled=true", "orbit.mean_motion=0"}).find("orbit.mean_motion"), std::string::npos);
}

}  // namespace
}  // namespace tethersim

namespace tethersim {
namespace {

// The README's towing result: after the capture the tether stays taut for the
// 20 minutes of towing, and the controller sees the ends close (delta v < 0)
// where free space settles at delta v = 0.
TEST(Orbit, TowingCaseStaysTautAndTheControllerReelsIn) {
  const Case c = read_case(testing::source_path("cases/orbit_towing.toml"));
  ASSERT_TRUE(c.model.orbit.enabled);
  const RunResult r = simulate(c);
  EXPECT_FALSE(r.metrics.first_slack_s.has_value());
  EXPECT_FALSE(r.metrics.collision);
  ASSERT_TRUE(r.metrics.min_tension_after_first_peak_N.has_value());
  const double KmF = c.model.K_m() * c.model.platform.thrust;
  EXPECT_GT(*r.metrics.min_tension_after_first_peak_N, 0.9 * KmF);  // within 10 % of the towing tension
  EXPECT_LT(r.metrics.final_delta_v_mps, -1e-4);                       // closing: the controller reels in
  const Case f = read_case(testing::source_path("cases/orbit_towing.toml"), {"orbit.enabled=false"});
  const RunResult rf = simulate(f);
  EXPECT_NEAR(rf.metrics.final_delta_v_mps, 0.0, 1e-6);
  EXPECT_LT(r.metrics.deployed_length_final_m, rf.metrics.deployed_length_final_m);
}

}  // namespace
}  // namespace tethersim
