// The analytic Jacobian dF/dy + cj dF/dy' against central finite differences
// of the residual at random states, taut and slack, and the check that the
// sparsity pattern covers every non-zero the differences find.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/test_cases.hpp"
#include "tethersim/model/plant.hpp"

namespace tethersim {
namespace {

/// Central differences with step h = kFdStep * max(1, |y_j|). Rounding error is
/// eps |F| / h: the residual rows reach |F| ~ 1e4 (m1 dv/dt with m1 = 2000 kg),
/// so h = 1e-4 keeps it near 2e-8. Truncation is h^2 F''' / 6, with F''' set by
/// the segment geometry (lengths >= 20 m): below 1e-9. The tolerance sits well
/// above both and well below any real sign or factor error.
constexpr double kFdStep = 1e-4;
/// The step in a quaternion component. R(q) = Q(q)/|q|^2 has third
/// derivatives in q of the order of the pull times the lever arm (up to
/// 1e3 N m here), so h = 1e-4 leaves a truncation of 1e-6 relative (what
/// failed the orbit scenarios by 1.1e-6); h = 2e-5 cuts it 25-fold while the
/// rounding, eps |F| / h = 1e-7, stays below the tolerance.
constexpr double kFdStepAttitude = 2e-5;
constexpr double kFdRelTol = 1e-6;
/// An FD entry above this (absolute, in residual units per state unit) must be in the pattern.
constexpr double kStructuralZero = 1e-8;

struct Scenario {
  int segments;
  bool drum_locked;
  bool fixed_platform;
  double thrust;
  unsigned seed;
  bool controller = false;  ///< continuous PID with derivative filter and a voltage limit
  double orbit_n = 0.0;     ///< Hill frame of this mean motion [rad/s]; 0: free space
  bool rigid = false;       ///< the target a rigid body holding the tether off its centre of mass
  bool brake = false;       ///< with `controller`: the payout_brake law instead of the double loop
  bool rigid_platform = false;  ///< the platform a rigid body (a gyrostat: the drum's axis off its principal ones)
};

class JacobianTest : public ::testing::TestWithParam<Scenario> {};

std::vector<double> residual(const Plant& p, const std::vector<double>& y, const std::vector<double>& yp,
                             const DiscreteState& ds) {
  std::vector<double> F(y.size());
  EXPECT_EQ(p.residual(0.0, y.data(), yp.data(), ds, F.data()), 0);
  return F;
}

TEST_P(JacobianTest, MatchesCentralDifferencesAndPatternCoversThem) {
  const Scenario sc = GetParam();
  std::vector<std::string> set = {"tether.segments=" + std::to_string(sc.segments),
                                  "drum.brake=" + std::string(sc.drum_locked ? "true" : "false"),
                                  "platform.fixed=" + std::string(sc.fixed_platform ? "true" : "false"),
                                  "platform.thrust=" + std::to_string(sc.thrust),
                                  "drum.coulomb_smoothing=0.5"};
  if (sc.controller && sc.brake)
    set.insert(set.end(), {"controller.enabled=true", "controller.type=payout_brake", "controller.brake_gain=10",
                           "motor.voltage_limit=12"});
  else if (sc.controller)
    set.insert(set.end(), {"controller.enabled=true", "controller.outer_gain=20", "controller.kp=0.5",
                           "controller.ki=100", "controller.kd=0.002", "controller.derivative_filter=0.01",
                           "motor.voltage_limit=12", "sensors.tension_bias=0.3"});
  if (sc.orbit_n > 0.0) set.insert(set.end(), {"orbit.enabled=true", "orbit.mean_motion=" + std::to_string(sc.orbit_n)});
  if (sc.rigid)
    set.insert(set.end(), {"target.inertia=[40, 55, 70]", "target.attachment=[1.0, 0.3, -0.2]",
                           "target.attitude=[0.8, 0.36, 0.0, 0.48]", "target.angular_velocity=[0.1, -0.2, 0.3]"});
  if (sc.rigid_platform)
    set.insert(set.end(), {"platform.inertia=[900, 1100, 1300]", "platform.attachment=[-0.8, 0.5, 0.3]",
                           "platform.attitude=[0.6, 0.0, 0.48, 0.64]", "platform.angular_velocity=[-0.2, 0.1, 0.25]",
                           "drum.axis=[0.6, 0.0, 0.8]"});
  const Case c = testing::table1_case(set);
  const Plant plant(c.model);
  const StateLayout& L = plant.layout();
  std::mt19937 rng(sc.seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);

  for (int trial = 0; trial < 4; ++trial) {
    std::vector<double> y, yp;
    DiscreteState ds;
    plant.initial_state(y, yp, ds);
    // Perturb positions off the line (3-D), stretch some segments, compress others.
    for (int n = 0; n < L.nodes(); ++n)
      for (int i = 0; i < 3; ++i) {
        y[static_cast<size_t>(L.pos(n, i))] += (i == 0 ? 0.5 : 2.0) * u(rng);
        y[static_cast<size_t>(L.vel(n, i))] = 2.0 * u(rng);
      }
    y[static_cast<size_t>(L.drum_rate())] = 0.8 * u(rng);
    y[static_cast<size_t>(L.current())] = 20.0 * u(rng);
    for (double& v : yp) v = u(rng);
    // Alternate taut and slack segments, first one taut on even trials.
    for (int s = 0; s < L.segments(); ++s)
      ds.segment[static_cast<size_t>(s)] = ((s + trial) % 2 == 0) ? SegmentMode::Taut : SegmentMode::Slack;
    for (int k = 0; k < L.controller_states(); ++k) y[static_cast<size_t>(L.controller(k))] = 0.5 * u(rng);
    // A rigid body: a quaternion off the unit sphere (the residual holds
    // for any norm) and a random rate.
    for (int b = 0; b < 2; ++b) {
      if (!L.rigid(b)) continue;
      for (int k = 0; k < 4; ++k) y[static_cast<size_t>(L.attitude(b, k))] += 0.3 * u(rng);
      for (int k = 0; k < 3; ++k) y[static_cast<size_t>(L.body_rate(b, k))] = 0.5 * u(rng);
    }
    ds.voltage_mode = (trial % 3) - 1;  // saturated low, linear, saturated high
    const double cj = 10.0 + 100.0 * std::abs(u(rng));

    std::vector<double> Jv(static_cast<size_t>(plant.pattern().nnz()));
    ASSERT_EQ(plant.jacobian(0.0, cj, y.data(), yp.data(), ds, Jv.data()), 0);
    const auto& cp = plant.pattern().col_ptr();
    const auto& ri = plant.pattern().row_index();

    const int n = L.size();
    int compared = 0;
    for (int j = 0; j < n; ++j) {
      bool attitude = false;
      for (int b = 0; b < 2; ++b)
        attitude |= L.rigid(b) && j >= L.attitude(b, 0) && j <= L.attitude(b, 3);
      const double h = (attitude ? kFdStepAttitude : kFdStep) * std::max(1.0, std::abs(y[static_cast<size_t>(j)]));
      auto yph = y, ymh = y, ypph = yp, ypmh = yp;
      yph[static_cast<size_t>(j)] += h;
      ymh[static_cast<size_t>(j)] -= h;
      ypph[static_cast<size_t>(j)] += h;
      ypmh[static_cast<size_t>(j)] -= h;
      const auto Fp = residual(plant, yph, yp, ds), Fm = residual(plant, ymh, yp, ds);
      const auto Gp = residual(plant, y, ypph, ds), Gm = residual(plant, y, ypmh, ds);
      std::vector<double> col(static_cast<size_t>(n), 0.0);
      for (int k = static_cast<int>(cp[static_cast<size_t>(j)]); k < cp[static_cast<size_t>(j) + 1]; ++k)
        col[static_cast<size_t>(ri[static_cast<size_t>(k)])] = Jv[static_cast<size_t>(k)];
      for (int i = 0; i < n; ++i) {
        const double fd = (Fp[static_cast<size_t>(i)] - Fm[static_cast<size_t>(i)]) / (2 * h) +
                          cj * (Gp[static_cast<size_t>(i)] - Gm[static_cast<size_t>(i)]) / (2 * h);
        const double an = col[static_cast<size_t>(i)];
        if (std::abs(fd) > kStructuralZero)
          EXPECT_TRUE(plant.pattern().contains(i, j)) << "FD non-zero " << fd << " at (" << i << ", " << j
                                                      << ") missing from the pattern";
        EXPECT_NEAR(an, fd, kFdRelTol * std::max(1.0, std::abs(fd)))
            << "entry (" << i << ", " << j << "), N = " << sc.segments << ", trial " << trial;
        ++compared;
      }
    }
    EXPECT_EQ(compared, n * n);
  }
}

INSTANTIATE_TEST_SUITE_P(Scenarios, JacobianTest,
                         ::testing::Values(Scenario{1, false, false, 0.0, 1}, Scenario{1, true, false, 0.0, 2},
                                           Scenario{1, false, true, 0.0, 3}, Scenario{1, false, false, 25.0, 4},
                                           Scenario{2, false, false, 10.0, 5}, Scenario{5, false, false, 0.0, 6},
                                           Scenario{7, false, true, 5.0, 7}, Scenario{1, false, false, 10.0, 8, true},
                                           Scenario{3, false, false, 0.0, 9, true},
                                           // The largest mean motion the schema takes, so the Hill terms
                                           // weigh against the tether's (3 n^2 m = 0.6 N/m on the platform).
                                           Scenario{1, false, false, 10.0, 10, false, 1e-2},
                                           Scenario{5, false, false, 0.0, 11, false, 1e-2},
                                           Scenario{4, false, true, 5.0, 12, true, 1e-2},
                                           // A rigid target: the first segment held (with the drum's pull
                                           // and the PID on its tension), and the last of a chain.
                                           Scenario{1, false, false, 0.0, 13, false, 0.0, true},
                                           Scenario{1, true, false, 10.0, 14, false, 0.0, true},
                                           Scenario{1, false, false, 10.0, 15, true, 0.0, true},
                                           Scenario{4, false, false, 5.0, 16, true, 0.0, true},
                                           // ... in orbit: the frame's turn and the gravity gradient.
                                           Scenario{1, false, false, 10.0, 17, true, 1e-2, true},
                                           Scenario{3, false, false, 0.0, 18, false, 1e-2, true},
                                           // The second control law: no states, the pay-out rate's column.
                                           Scenario{1, false, false, 0.0, 19, true, 0.0, false, true},
                                           Scenario{4, false, false, 5.0, 20, true, 0.0, true, true},
                                           // A rigid platform carrying the drum (a gyrostat): alone, with
                                           // the drum locked, with a rigid target, in orbit, on a chain.
                                           Scenario{1, false, false, 10.0, 21, false, 0.0, false, false, true},
                                           Scenario{1, true, false, 0.0, 22, false, 0.0, false, false, true},
                                           Scenario{1, false, false, 10.0, 23, true, 0.0, true, false, true},
                                           Scenario{1, false, false, 0.0, 24, true, 1e-2, true, false, true},
                                           Scenario{4, false, false, 5.0, 25, true, 0.0, true, false, true}),
                         [](const ::testing::TestParamInfo<Scenario>& i) {
                           const Scenario& s = i.param;
                           return "N" + std::to_string(s.segments) + (s.drum_locked ? "_locked" : "") +
                                  (s.fixed_platform ? "_fixed" : "") + (s.thrust != 0.0 ? "_thrust" : "") +
                                  (s.controller ? (s.brake ? "_brake" : "_pid") : "") + (s.orbit_n > 0.0 ? "_orbit" : "") +
                                  (s.rigid ? "_rigid" : "") + (s.rigid_platform ? "_gyrostat" : "");
                         });

TEST(JacobianPattern, HasOrderNNonZeros) {
  // The pattern grows linearly with N: every segment touches two nodes.
  auto nnz = [](int N) {
    const Case c = testing::table1_case({"tether.segments=" + std::to_string(N)});
    return Plant(c.model).pattern().nnz();
  };
  const int a = nnz(10), b = nnz(20), d = nnz(40);
  EXPECT_EQ(d - b, 2 * (b - a));
}

}  // namespace
}  // namespace tethersim
