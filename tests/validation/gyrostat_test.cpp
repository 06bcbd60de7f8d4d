// A rigid platform carrying the drum (platform.inertia): a gyrostat. The
// body-frame precession of an axisymmetric platform with a spinning drum on
// its axis against the closed form, its energy and angular momentum, and the
// whole system's angular momentum through a capture with both bodies rigid.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// The gyrostat's body-frame precession rate against
/// ((I3 - I1) omega3 + J omega_d)/I1 over 100 s at rtol = 1e-12: the
/// attitude test's bound for the torque-free body (1e-6).
constexpr double kPrecessionRelTol = 1e-6;
/// Its energy and |H| are first integrals (no friction, no motor torque, the
/// tether slack): only IDA's global error moves them (the 1e-9).
constexpr double kInvariantRelTol = 1e-9;
/// The whole system's angular momentum through a capture at rtol = 1e-12,
/// relative to the target's spin (the 1e-9, as for a rigid target).
constexpr double kAngularMomentumRelTol = 1e-9;

using testing::toml_vector;

/// An axisymmetric platform (I1 = I2) spinning about its axis and tumbling
/// slightly, its drum (a 20 kg m^2 wheel, so that J omega_d dominates the
/// precession) spinning on the same axis. The tether pays out slack: no
/// force; no friction, and the motor's constant so small that its shorted
/// terminals brake nothing.
struct FreeGyrostat {
  Eigen::Vector3d I{900.0, 900.0, 1400.0};
  Eigen::Vector3d w0{0.02, 0.0, 0.1};
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();  ///< drum.axis
  double J = 20.0, wd0 = -30.0;
  Case make(double t_end) const {
    return testing::tight_table1_case(
        {"platform.inertia=" + toml_vector({I[0], I[1], I[2]}),
         "platform.angular_velocity=" + toml_vector({w0[0], w0[1], w0[2]}),
         "drum.axis=" + toml_vector({n[0], n[1], n[2]}), "platform.attachment=[-1, 0, 0]", "drum.brake=false",
         "drum.inertia=" + std::to_string(J), "drum.initial_rate=" + std::to_string(wd0), "drum.viscous_friction=0",
         "drum.coulomb_torque=0", "drum.roller_friction=0", "motor.torque_constant=1e-12", "target.velocity=[0, 0, 0]",
         "platform.position=[100, 0, 0]", "tether.length_total=5000", "simulation.output_dt=0.1"},
        t_end);
  }
};

TEST(Gyrostat, AxisymmetricPlatformPrecessesAtTheGyrostatRateKeepingItsInvariants) {
  const FreeGyrostat g;
  const double rate = ((g.I[2] - g.I[0]) * g.w0[2] + g.J * g.wd0) / g.I[0];  // body frame [rad/s]
  const RunResult r = simulate(g.make(100.0));
  const TimeSeries& s = r.series;
  ASSERT_GT(s.samples(), 900u);
  EXPECT_EQ(r.metrics.peak_tension_N, 0.0) << "the tether must stay slack";
  const std::vector<double>& w = s.body[0].angular_velocity;
  double phase = 0.0, prev = std::atan2(w[1], w[0]);
  for (size_t i = 1; i < s.samples(); ++i) {
    const double a = std::atan2(w[3 * i + 1], w[3 * i]);
    phase += std::remainder(a - prev, 2.0 * kPi);
    prev = a;
  }
  const double measured = phase / (s.time.back() - s.time.front());
  // Without the drum's J omega_d the rate would be (I3 - I1) omega3 / I1 = +0.056 rad/s.
  std::printf("gyrostat precession %.15g rad/s against %.15g rad/s\n", measured, rate);
  EXPECT_NEAR(measured / rate, 1.0, kPrecessionRelTol);
  // Energy 1/2 w.I w + J w_d n.w + 1/2 J w_d^2 and H = I w + J w_d n (n = z),
  // from the run file's series, and the inertial H the run stores.
  auto energy = [&](size_t i) {
    const Eigen::Vector3d wi(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
    const double wd = s.drum_rate[i];
    return 0.5 * wi.dot(g.I.cwiseProduct(wi)) + g.J * wd * wi[2] + 0.5 * g.J * wd * wd;
  };
  auto body_h = [&](size_t i) {
    const Eigen::Vector3d wi(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
    return (g.I.cwiseProduct(wi) + g.J * s.drum_rate[i] * Eigen::Vector3d::UnitZ()).norm();
  };
  const Eigen::Vector3d H0 = Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[0]);
  double dE = 0.0, dh = 0.0, dH = 0.0, dwd = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    dE = std::max(dE, std::abs(energy(i) / energy(0) - 1.0));
    dh = std::max(dh, std::abs(body_h(i) / body_h(0) - 1.0));
    dH = std::max(dH, (Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[3 * i]) - H0).norm() / body_h(0));
    dwd = std::max(dwd, std::abs(s.drum_rate[i] / g.wd0 - 1.0));
  }
  std::printf("over 100 s: energy %.3g, |H| body frame %.3g, inertial H %.3g, drum rate %.3g relative\n", dE, dh, dH,
              dwd);
  EXPECT_LT(dE, kInvariantRelTol);
  EXPECT_LT(dh, kInvariantRelTol);
  EXPECT_LT(dH, kInvariantRelTol);
  // The drum's absolute axial rate is constant, and with omega3 constant so is its relative rate.
  EXPECT_LT(dwd, kInvariantRelTol);
}

TEST(Gyrostat, FreeDrumOffThePrincipalAxesKeepsItsAbsoluteSpinAndTheEnergy) {
  // An asymmetric platform tumbling, its drum's axis off its principal axes:
  // omega . n changes, and with no axial torque on it the drum's absolute
  // spin omega_d + n . omega stays (its inertia turns with the platform).
  FreeGyrostat g;
  g.I = Eigen::Vector3d(900.0, 1100.0, 1300.0);
  g.w0 = Eigen::Vector3d(0.05, 0.1, -0.04);
  g.n = Eigen::Vector3d(0.6, 0.0, 0.8);
  const RunResult r = simulate(g.make(100.0));
  const TimeSeries& s = r.series;
  ASSERT_GT(s.samples(), 900u);
  EXPECT_EQ(r.metrics.peak_tension_N, 0.0) << "the tether must stay slack";
  const std::vector<double>& w = s.body[0].angular_velocity;
  auto at = [&](size_t i) { return Eigen::Vector3d(w[3 * i], w[3 * i + 1], w[3 * i + 2]); };
  auto spin = [&](size_t i) { return s.drum_rate[i] + g.n.dot(at(i)); };
  auto energy = [&](size_t i) {
    const double wd = s.drum_rate[i];
    return 0.5 * at(i).dot(g.I.cwiseProduct(at(i))) + g.J * wd * g.n.dot(at(i)) + 0.5 * g.J * wd * wd;
  };
  double dspin = 0.0, dE = 0.0, dn = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    dspin = std::max(dspin, std::abs(spin(i) / spin(0) - 1.0));
    dE = std::max(dE, std::abs(energy(i) / energy(0) - 1.0));
    dn = std::max(dn, std::abs(g.n.dot(at(i)) - g.n.dot(at(0))));
  }
  std::printf(
      "free drum off the principal axes: omega . n moved by %.3g rad/s; absolute spin %.3g, energy %.3g "
      "relative\n",
      dn, dspin, dE);
  EXPECT_GT(dn, 1e-3) << "the test needs omega . n to change";
  EXPECT_LT(dspin, kInvariantRelTol);
  EXPECT_LT(dE, kInvariantRelTol);
}

TEST(Gyrostat, CaptureWithBothBodiesRigidKeepsTheTotalAngularMomentum) {
  // The paper's closed-loop capture (continuous PI, pay-out, slack) with a
  // tumbling target held 1 m off its centre of mass and a rigid platform
  // whose exit point is off its centre of mass and whose drum's axis is off
  // its principal axes: the motor's torque and the friction act between
  // drum and platform and must cancel in H.
  const double w = 5.0 * kPi / 180.0;
  const Case c = testing::tight_table1_case(
      {"target.inertia=[40, 55, 70]", "target.attachment=[1, 0.3, 0]",
       "target.angular_velocity=" + toml_vector({w * 0.6, w * 0.48, w * 0.64}), "platform.inertia=[900, 1100, 1300]",
       "platform.attachment=[-1, 0.4, 0.2]", "platform.attitude=[0.96, 0.0, 0.28, 0.0]", "drum.axis=[0.0, 0.6, 0.8]",
       "drum.brake=false", "controller.enabled=true", "controller.outer_gain=20", "controller.kp=0.5",
       "controller.ki=100"},
      20.0);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  ASSERT_GT(r.metrics.peak_tension_N, 10.0) << "the capture must load the tether";
  ASSERT_TRUE(r.metrics.first_slack_s.has_value()) << "the capture must slacken the tether";
  ASSERT_GT(r.metrics.deployed_length_final_m, 1.0) << "the drum must pay out (the paid-out length, m)";
  ASSERT_TRUE(r.metrics.max_platform_angular_rate_radps.has_value());
  const Eigen::Vector3d H0 = Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[0]);
  const double spin = (Eigen::Vector3d(40.0, 55.0, 70.0).cwiseProduct(Eigen::Vector3d(0.6, 0.48, 0.64) * w)).norm();
  double drift = 0.0, drum_spin = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    drift = std::max(drift, (Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[3 * i]) - H0).norm() / spin);
    drum_spin = std::max(drum_spin, std::abs(1.32e-3 * s.drum_rate[i]) / spin);
  }
  std::printf(
      "capture, both bodies rigid: angular momentum drift %.3g of the target's spin %.4g kg m^2/s; "
      "the drum's J omega_d reached %.3g of it; the platform turned at up to %.3g rad/s\n",
      drift, spin, drum_spin, *r.metrics.max_platform_angular_rate_radps);
  // The drum's spin is far above the bound, so H is kept only with it in the platform's equations.
  EXPECT_GT(drum_spin, 1e3 * kAngularMomentumRelTol);
  EXPECT_GT(*r.metrics.max_platform_angular_rate_radps, 0.0);
  EXPECT_LT(drift, kAngularMomentumRelTol);
  // The run file's platform series: its attachment is where the tether starts.
  ASSERT_EQ(s.body[0].attachment_position.size(), 3 * s.samples());
  ASSERT_EQ(s.body[0].body_axes.size(), 9 * s.samples());
  // The largest exit angle of the run covers every record's (the metric sees every step).
  ASSERT_TRUE(r.metrics.max_platform_attachment_angle_rad.has_value());
  double recorded = 0.0;
  for (double a : s.body[0].attachment_angle) recorded = std::max(recorded, a);
  EXPECT_GT(recorded, 0.0);
  EXPECT_GE(*r.metrics.max_platform_attachment_angle_rad, recorded);
}

TEST(Gyrostat, BadPlatformAndDrumKeysAreRefusedByName) {
  auto refused = [](std::vector<std::string> set, const std::string& key) {
    try {
      testing::table1_case(set);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted: " << set.front();
  };
  refused({"platform.inertia=[900, 1100, 1300]", "platform.fixed=true"}, "platform.fixed");
  refused({"platform.inertia=[900, 1100, 1300]", "drum.axis=[0, 1, 1]"}, "drum.axis");
  refused({"drum.axis=[0, 1, 0]"}, "drum.axis");
  refused({"platform.attachment=[-1, 0, 0]"}, "platform.attachment");
  refused({"platform.inertia=[100, 100, 300]"}, "platform.inertia");
  refused({"drum.initial_rate=-3"}, "drum.initial_rate");  // the table's drum is braked
}

}  // namespace
}  // namespace tethersim
