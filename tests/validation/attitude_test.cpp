// A rigid target (target.inertia): the torque-free body's invariants and its
// precession, the pitch oscillation of a towed body held off its centre of
// mass, and the whole system's angular momentum through a capture.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// Torque-free body over 100 spin periods at rtol = 1e-12: the rotational
/// energy and |I omega| are first integrals of Euler's equations, so only
/// IDA's global error moves them (the 1e-9).
constexpr double kInvariantRelTol = 1e-9;
/// Body-frame precession rate of an axisymmetric body against
/// (I3 - I1)/I1 omega3 (the 1e-6).
constexpr double kPrecessionRelTol = 1e-6;
/// The towed pitch oscillation against omega^2 = T d / I (the 1 %):
/// the amplitude's shift theta0^2/16 = 1.6e-4 and the tether's lateral
/// stiffness T/L against T d/I (1e-3 of it) are below it.
constexpr double kTowedRelTol = 1e-2;
/// Total angular momentum through a capture with slack and pay-out at
/// rtol = 1e-12, relative to its spin part (the 1e-9).
constexpr double kAngularMomentumRelTol = 1e-9;
/// The lumped captures below (bead releases, a bead absorbed, slack,
/// pay-out) at rtol = 1e-12, relative to the target's spin: the 1e-9.
constexpr double kLumpedAngularMomentumRelTol = 1e-9;
/// A free platform's angular momentum against its pay-out flux's moment
/// integrated by the trapezoid rule on the 1 ms records: the rule's error on
/// the smooth integrand, far below the bound, which the flux itself (4e-6 of
/// the spin) exceeds 4000 times.
constexpr double kFluxMomentRelTol = 1e-9;
/// Pitch libration in a circular orbit against n sqrt(3 (I_t - I_r)/I_n)
/// (the 1 %): the amplitude's shift theta0^2/16 = 2.5e-5.
constexpr double kLibrationRelTol = 1e-2;
/// The attachment angle where the run stops, against the limit: IDA's root
/// search ends within its root tolerance of the crossing (of the order of
/// 1e-12 s at this rate of about 0.01 rad/s), far below this.
constexpr double kLimitAngleTol = 1e-6;

using testing::toml_vector;

double rotational_energy(const TimeSeries& s, size_t i, const Eigen::Vector3d& I) {
  double E = 0.0;
  for (int k = 0; k < 3; ++k)
    E += 0.5 * I[k] * s.body[1].angular_velocity[3 * i + k] * s.body[1].angular_velocity[3 * i + k];
  return E;
}

double body_momentum(const TimeSeries& s, size_t i, const Eigen::Vector3d& I) {
  double h = 0.0;
  for (int k = 0; k < 3; ++k) h += std::pow(I[k] * s.body[1].angular_velocity[3 * i + k], 2);
  return std::sqrt(h);
}

/// The tether stays slack (bodies at rest 100 m apart on 150 m of tether):
/// the target spins free of torque.
std::vector<std::string> free_spin(const Eigen::Vector3d& I, const Eigen::Vector3d& w) {
  return {"target.inertia=" + toml_vector({I[0], I[1], I[2]}),
          "target.angular_velocity=" + toml_vector({w[0], w[1], w[2]}),
          "target.attachment=[0.5, 0.2, 0.1]",
          "target.velocity=[0, 0, 0]",
          "platform.position=[100, 0, 0]",
          "simulation.output_dt=0.1"};
}

TEST(Attitude, TorqueFreeBodyKeepsItsEnergyAndAngularMomentum) {
  const Eigen::Vector3d I(40.0, 55.0, 70.0), w0(0.3, 0.05, 1.0);
  const double period = 2.0 * kPi / w0.norm();
  const RunResult r = simulate(testing::tight_table1_case(free_spin(I, w0), 100.0 * period));
  const TimeSeries& s = r.series;
  ASSERT_GT(s.samples(), 1000u);
  EXPECT_EQ(r.metrics.peak_tension_N, 0.0) << "the tether must stay slack";
  const double E0 = rotational_energy(s, 0, I), H0 = body_momentum(s, 0, I);
  double dE = 0.0, dH = 0.0, dq = 0.0;
  for (size_t i = 0; i < s.samples(); ++i) {
    dE = std::max(dE, std::abs(rotational_energy(s, i, I) / E0 - 1.0));
    dH = std::max(dH, std::abs(body_momentum(s, i, I) / H0 - 1.0));
    Eigen::Vector3d H = Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[3 * i]);
    dq = std::max(dq, (H - Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[0])).norm() / H0);
  }
  std::printf("over 100 spin periods: energy %.3g, |I w| %.3g, inertial H %.3g relative\n", dE, dH, dq);
  EXPECT_LT(dE, kInvariantRelTol);
  EXPECT_LT(dH, kInvariantRelTol);
  // The inertial H = R I omega too: the attitude integrates consistently with the rate.
  EXPECT_LT(dq, kInvariantRelTol);
}

TEST(Attitude, AxisymmetricBodyPrecessesAtTheEulerRate) {
  const Eigen::Vector3d I(50.0, 50.0, 80.0), w0(0.2, 0.0, 1.0);
  const double rate = (I[2] - I[0]) / I[0] * w0[2];  // body-frame precession [rad/s]
  const double t_end = 100.0;
  const RunResult r = simulate(testing::tight_table1_case(free_spin(I, w0), t_end));
  const TimeSeries& s = r.series;
  // The transverse rate (wx, wy) turns at +rate in the body frame
  // (I1 wx' = (I1 - I3) w3 wy, I1 wy' = (I3 - I1) w3 wx); unwrap its phase.
  double phase = 0.0, prev = std::atan2(s.body[1].angular_velocity[1], s.body[1].angular_velocity[0]);
  for (size_t i = 1; i < s.samples(); ++i) {
    const double a = std::atan2(s.body[1].angular_velocity[3 * i + 1], s.body[1].angular_velocity[3 * i]);
    phase += std::remainder(a - prev, 2.0 * kPi);
    prev = a;
  }
  const double measured = phase / (s.time.back() - s.time.front());
  std::printf("precession %.15g rad/s against %.15g rad/s\n", measured, rate);
  EXPECT_NEAR(measured / rate, 1.0, kPrecessionRelTol) << "measured " << measured << " rad/s, expected " << rate;
}

TEST(Attitude, TowedBodyHeldOffItsCentreOfMassPitchesAtSqrtTdOverI) {
  // The platform's thrust F tows the target on L = 1000 m at the steady
  // tension T = m2 F/(m1 + m2) = 10 N; the tether is held d = 1 m ahead of
  // the target's centre of mass, which starts 0.05 rad off the tether.
  const double m1 = 2000.0, m2 = 100.0, F = 210.0, T = m2 * F / (m1 + m2), d = 1.0, Izz = 10.0, L = 1000.0;
  const double EA = 62.0e9 * kPi * 0.0005 * 0.0005;
  const double theta0 = 0.05;
  const double omega = std::sqrt(T * d / Izz);
  const double t_end = 6.0 * 2.0 * kPi / omega;
  const Case c = testing::tight_table1_case(
      {"target.inertia=[8, 9, 10]", "target.attachment=[1, 0, 0]",
       "target.attitude=" + toml_vector({std::cos(theta0 / 2), 0.0, 0.0, std::sin(theta0 / 2)}),
       "target.velocity=[0, 0, 0]", "platform.position=" + toml_vector({L + d, 0.0, 0.0}),
       "platform.thrust=" + std::to_string(F), "tether.length_total=2000",
       // The tether at its steady stretch T/k, k = EA/L.
       "tether.deployed_length=" + std::to_string(L / (1.0 + T / EA)), "tether.damping=0", "simulation.output_dt=0.01",
       "simulation.rtol=1e-10", "simulation.atol=1e-12"},
      t_end);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  // Pitch about z from the quaternion; its upward zero crossings give the period.
  std::vector<double> up;
  for (size_t i = 1; i < s.samples(); ++i) {
    auto pitch = [&](size_t j) { return 2.0 * std::atan2(s.body[1].attitude[4 * j + 3], s.body[1].attitude[4 * j]); };
    const double a = pitch(i - 1), b = pitch(i);
    if (a < 0.0 && b >= 0.0) up.push_back(s.time[i - 1] + (s.time[i] - s.time[i - 1]) * (-a) / (b - a));
  }
  ASSERT_GE(up.size(), 4u);
  const double period = (up.back() - up.front()) / static_cast<double>(up.size() - 1);
  std::printf("towed pitch: period %.6g s against %.6g s\n", period, 2.0 * kPi / omega);
  EXPECT_NEAR(2.0 * kPi / period / omega, 1.0, kTowedRelTol) << "period " << period << " s";
}

TEST(Attitude, FreeSpaceCaptureKeepsTheTotalAngularMomentum) {
  // The paper's closed-loop capture (continuous PID, pay-out) with the target
  // tumbling at 5 deg/s about an axis off its principal ones, held 1 m off its
  // centre of mass: slack and taut phases, the drum paying out.
  const double w = 5.0 * kPi / 180.0;
  const Case c = testing::tight_table1_case(
      {"target.inertia=[40, 55, 70]", "target.attachment=[1, 0.3, 0]",
       "target.angular_velocity=" + toml_vector({w * 0.6, w * 0.48, w * 0.64}), "drum.brake=false",
       "controller.enabled=true", "controller.outer_gain=20", "controller.kp=0.5", "controller.ki=100"},
      20.0);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  ASSERT_GT(r.metrics.peak_tension_N, 10.0) << "the capture must load the tether";
  ASSERT_TRUE(r.metrics.first_slack_s.has_value()) << "the capture must slacken the tether";
  ASSERT_GT(r.metrics.deployed_length_final_m, 1.0) << "the drum must pay out";
  const Eigen::Vector3d H0 = Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[0]);
  const double spin = (Eigen::Vector3d(40.0, 55.0, 70.0).cwiseProduct(Eigen::Vector3d(0.6, 0.48, 0.64) * w)).norm();
  double drift = 0.0;
  for (size_t i = 0; i < s.samples(); ++i)
    drift = std::max(drift, (Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[3 * i]) - H0).norm() / spin);
  std::printf("capture: angular momentum drift %.3g of the spin's %.4g kg m^2/s\n", drift, spin);
  EXPECT_LT(drift, kAngularMomentumRelTol);
}

/// The capture above on 20 lumped segments (a softer tether, E = 2 GPa, to
/// keep the axial modes slow) with the target flying off the line: the
/// controller reels in at first (a bead absorbed), the tether slackens, and
/// the drum pays out 9 m (beads released).
struct LumpedCapture {
  Case c;
  double spin;  ///< the target's |I omega| [kg m^2/s]
  explicit LumpedCapture(std::vector<std::string> extra) {
    const double w = 5.0 * kPi / 180.0;
    std::vector<std::string> set = {"tether.segments=20", "tether.youngs_modulus=2e9", "target.inertia=[40, 55, 70]",
                                    "target.attachment=[1, 0.3, 0]", "target.velocity=[-2, 0.3, 0.1]",
                                    "target.angular_velocity=" + toml_vector({w * 0.6, w * 0.48, w * 0.64}),
                                    "drum.brake=false", "controller.enabled=true", "controller.outer_gain=20",
                                    "controller.kp=0.5", "controller.ki=100"};
    set.insert(set.end(), extra.begin(), extra.end());
    c = testing::tight_table1_case(set, 20.0);
    spin = (Eigen::Vector3d(40.0, 55.0, 70.0).cwiseProduct(Eigen::Vector3d(0.6, 0.48, 0.64) * w)).norm();
  }
};

int events_of(const RunResult& r, const std::string& kind) {
  int n = 0;
  for (const auto& e : r.events) n += event_kind_name(e.kind) == kind;
  return n;
}

Eigen::Vector3d angular_momentum_at(const TimeSeries& s, size_t i) {
  return Eigen::Map<const Eigen::Vector3d>(&s.angular_momentum[3 * i]);
}

TEST(Attitude, LumpedCaptureOnAFixedPlatformKeepsTheAngularMomentumThroughBeadReleases) {
  // A fixed platform at the origin takes momentum but no moment about
  // itself, and its zero velocity carries none into the tether with the
  // paid-out mass: H about it is an invariant of the lumped model.
  const LumpedCapture lc({"platform.fixed=true", "platform.position=[0, 0, 0]", "target.position=[-150, 0, 0]"});
  const RunResult r = simulate(lc.c);
  const TimeSeries& s = r.series;
  ASSERT_GE(events_of(r, "bead_released"), 1);
  ASSERT_GE(events_of(r, "bead_absorbed"), 1);
  ASSERT_GT(r.metrics.slack_total_s, 0.0);
  ASSERT_GT(r.metrics.deployed_length_final_m, 5.0) << "the drum must pay out (the paid-out length, m)";
  double drift = 0.0;
  for (size_t i = 0; i < s.samples(); ++i)
    drift = std::max(drift, (angular_momentum_at(s, i) - angular_momentum_at(s, 0)).norm() / lc.spin);
  std::printf("lumped capture, fixed platform: %d releases, %d absorbed, angular momentum drift %.3g of the spin\n",
              events_of(r, "bead_released"), events_of(r, "bead_absorbed"), drift);
  EXPECT_LT(drift, kLumpedAngularMomentumRelTol);
}

TEST(Attitude, LumpedCaptureOnAFreePlatformChangesItsAngularMomentumByThePayoutFluxOnly) {
  // Node 1 accretes the paid-out mass (mu/2) dl0/dt from the platform with
  // the platform's velocity: mass moves from r_0 to r_1 with momentum, so
  // dH/dt = (mu/2) dl0/dt (r_1 - r_0) x v_0. No momentum flux along one
  // line could keep H in every inertial frame (a boost u adds
  // (mu/2) dl0/dt (r_1 - r_0) x u); the model keeps the momentum. The
  // drift must be that integral and nothing else.
  const LumpedCapture lc({"simulation.t_end=12", "simulation.output_dt=0.001", "simulation.rtol=1e-11",
                          "simulation.atol=1e-12"});
  const RunResult r = simulate(lc.c);
  const TimeSeries& s = r.series;
  ASSERT_GE(events_of(r, "bead_released"), 1);
  const double mu = lc.c.model.tether.linear_density(), R = lc.c.model.drum.radius;
  Eigen::Vector3d flux = Eigen::Vector3d::Zero(), prev = Eigen::Vector3d::Zero();
  double drift = 0.0, residual = 0.0;
  size_t bead = 0;  // node 1's row in the ragged node_position
  for (size_t i = 0; i < s.samples(); ++i) {
    const Eigen::Map<const Eigen::Vector3d> r0(&s.platform_position[3 * i]), v0(&s.platform_velocity[3 * i]),
        r1(&s.node_position[3 * bead]);
    const Eigen::Vector3d g = 0.5 * mu * (-R * s.drum_rate[i]) * (r1 - r0).cross(v0);
    if (i > 0) flux += 0.5 * (g + prev) * (s.time[i] - s.time[i - 1]);
    prev = g;
    bead += static_cast<size_t>(s.segment_count[i] - 1);
    const Eigen::Vector3d dH = angular_momentum_at(s, i) - angular_momentum_at(s, 0);
    drift = std::max(drift, dH.norm() / lc.spin);
    residual = std::max(residual, (dH - flux).norm() / lc.spin);
  }
  std::printf("lumped capture, free platform: angular momentum drift %.3g of the spin, %.3g without the pay-out "
              "flux's moment\n",
              drift, residual);
  EXPECT_GT(drift, 1e3 * kFluxMomentRelTol) << "the flux must move H measurably";
  EXPECT_LT(residual, kFluxMomentRelTol);
}

TEST(Attitude, FullInertiaTensorIsItsPrincipalBodyTurned) {
  // One body, given twice: in its principal frame, and in a body frame
  // turned by P from it (x_case = P x_principal), where its tensor
  // P diag(I) P^T has off-diagonal entries and the attitude, rate and
  // attachment are the turned ones. Through the tumbling capture the
  // frame-free quantities (the attachment's path, the tension, the total
  // angular momentum) must agree, and the rate must be the turned one.
  const double w = 5.0 * kPi / 180.0;
  const Eigen::Vector3d I(40.0, 55.0, 70.0), w_pr = Eigen::Vector3d(0.6, 0.48, 0.64) * w, a_pr(1.0, 0.3, 0.0);
  const Eigen::Quaterniond q_pr(Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.0, 1.0, 1.0).normalized()));
  const Eigen::Matrix3d P = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, 2.0, 3.0).normalized()).toRotationMatrix();
  const Eigen::Matrix3d T = P * I.asDiagonal() * P.transpose();
  const Eigen::Quaterniond q_case = q_pr * Eigen::Quaterniond(P).conjugate();  // R_case = R_pr P^T
  const Eigen::Vector3d w_case = P * w_pr, a_case = P * a_pr;
  const std::vector<std::string> common = {"drum.brake=false", "controller.enabled=true", "controller.outer_gain=20",
                                           "controller.kp=0.5", "controller.ki=100"};
  auto with = [&](std::vector<std::string> body) {
    body.insert(body.end(), common.begin(), common.end());
    return simulate(testing::tight_table1_case(body, 10.0));
  };
  const RunResult pr = with({"target.inertia=" + toml_vector({I[0], I[1], I[2]}),
                             "target.attitude=" + toml_vector({q_pr.w(), q_pr.x(), q_pr.y(), q_pr.z()}),
                             "target.angular_velocity=" + toml_vector({w_pr[0], w_pr[1], w_pr[2]}),
                             "target.attachment=" + toml_vector({a_pr[0], a_pr[1], a_pr[2]})});
  const RunResult tu = with({"target.inertia=" + toml_vector({T(0, 0), T(1, 1), T(2, 2), T(0, 1), T(0, 2), T(1, 2)}),
                             "target.attitude=" + toml_vector({q_case.w(), q_case.x(), q_case.y(), q_case.z()}),
                             "target.angular_velocity=" + toml_vector({w_case[0], w_case[1], w_case[2]}),
                             "target.attachment=" + toml_vector({a_case[0], a_case[1], a_case[2]})});
  ASSERT_EQ(pr.series.samples(), tu.series.samples());
  // Both integrate the same principal body; they differ only by the rounding
  // of P (1e-16) amplified through IDA's error control at rtol = 1e-12.
  constexpr double kTurnedFrameTol = 1e-8;
  double d_path = 0.0, d_tension = 0.0, d_H = 0.0, d_rate = 0.0;
  for (size_t i = 0; i < pr.series.samples(); ++i) {
    const Eigen::Map<const Eigen::Vector3d> xa(&pr.series.body[1].attachment_position[3 * i]),
        xb(&tu.series.body[1].attachment_position[3 * i]), Ha(&pr.series.angular_momentum[3 * i]),
        Hb(&tu.series.angular_momentum[3 * i]), wa(&pr.series.body[1].angular_velocity[3 * i]),
        wb(&tu.series.body[1].angular_velocity[3 * i]);
    d_path = std::max(d_path, (xa - xb).norm());
    d_tension = std::max(d_tension, std::abs(pr.series.tension_target[i] - tu.series.tension_target[i]));
    d_H = std::max(d_H, (Ha - Hb).norm() / Ha.norm());
    d_rate = std::max(d_rate, (P * wa - wb).norm() / w);
  }
  std::printf("turned frame: attachment path %.3g m, tension %.3g N, H %.3g, rate %.3g (relative)\n", d_path, d_tension,
              d_H, d_rate);
  ASSERT_GT(pr.metrics.peak_tension_N, 10.0);
  EXPECT_LT(d_path, kTurnedFrameTol * 150.0);
  EXPECT_LT(d_tension, kTurnedFrameTol * pr.metrics.peak_tension_N);
  EXPECT_LT(d_H, kTurnedFrameTol);
  EXPECT_LT(d_rate, kTurnedFrameTol);
  // The case's attitude is the turned one: R_case = R_pr P^T.
  const size_t last = pr.series.samples() - 1;
  const Eigen::Quaterniond qa(pr.series.body[1].attitude[4 * last], pr.series.body[1].attitude[4 * last + 1],
                              pr.series.body[1].attitude[4 * last + 2], pr.series.body[1].attitude[4 * last + 3]);
  const Eigen::Quaterniond qb(tu.series.body[1].attitude[4 * last], tu.series.body[1].attitude[4 * last + 1],
                              tu.series.body[1].attitude[4 * last + 2], tu.series.body[1].attitude[4 * last + 3]);
  EXPECT_LT((qa.toRotationMatrix() * P.transpose() - qb.toRotationMatrix()).norm(), kTurnedFrameTol);
}

TEST(Attitude, InertiaTensorIsCheckedOnItsEigenvalues) {
  auto refusal = [](const std::string& inertia) {
    try {
      testing::tight_table1_case({"target.inertia=" + inertia, "target.attachment=[1, 0, 0]"}, 1.0);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  // Positive diagonal, but not positive definite: eigenvalues 40 - 50 < 0.
  EXPECT_NE(refusal("[40, 40, 70, 50, 0, 0]").find("the tensor's eigenvalues are -10"), std::string::npos);
  // Positive definite, eigenvalues 10, 10, 100: no real body (10 + 10 < 100).
  EXPECT_NE(refusal("[10, 55, 55, 0, 0, 45]").find("triangle inequality"), std::string::npos);
  EXPECT_NE(refusal("[10, 55]").find("3 or 6 finite numbers"), std::string::npos);
  EXPECT_EQ(refusal("[40, 55, 70, 1, 2, 3]"), "");
}

TEST(Attitude, AttachmentAngleLimitEndsTheRunAndLosesTheCapture) {
  // capture_tumbling.toml's tether reaches 16.8 deg at its attachment by 40 s;
  // a hull that allows 10 deg ends the run where the angle crosses it.
  const double limit = 10.0 * kPi / 180.0;
  const Case c = read_case(testing::source_path("cases/capture_tumbling.toml"),
                           {"target.attachment_angle_limit=" + std::to_string(limit)});
  const RunResult r = simulate(c);
  ASSERT_EQ(r.end_reason, EndReason::AttachmentLimit);
  ASSERT_FALSE(r.events.empty());
  EXPECT_EQ(r.events.back().kind, EventKind::AttachmentLimit);
  EXPECT_LT(r.metrics.t_final_s, 40.0);
  EXPECT_NEAR(*r.metrics.max_attachment_angle_rad, std::stod(std::to_string(limit)), kLimitAngleTol);
  EXPECT_EQ(classify(r, default_loss_criterion(), 0.01), Outcome::AttachmentLost);
  EXPECT_TRUE(default_loss_criterion().lost(Outcome::AttachmentLost));
  // Without the limit the same run goes on to t_end.
  EXPECT_EQ(simulate(read_case(testing::source_path("cases/capture_tumbling.toml"))).end_reason, EndReason::TEnd);
}

TEST(Attitude, RigidBodyInOrbitLibratesInPitchAtTheGravityGradientRate) {
  // The target alone at the Hill frame's origin (the platform 100 m
  // along-track, both at rest: an equilibrium; the tether slack), its axes on
  // the frame's, x radial with the least moment, pitched 0.02 rad about the
  // orbit normal z: I_z theta'' = -3 n^2 (I_y - I_x) theta.
  const double n = 1e-2, theta0 = 0.02;
  const Eigen::Vector3d I(10.0, 20.0, 25.0);
  const double omega = n * std::sqrt(3.0 * (I[1] - I[0]) / I[2]);
  const double t_end = 3.0 * 2.0 * kPi / omega;
  const Case c = testing::tight_table1_case(
      {"target.inertia=" + toml_vector({I[0], I[1], I[2]}),
       "target.attitude=" + toml_vector({std::cos(theta0 / 2), 0.0, 0.0, std::sin(theta0 / 2)}),
       "target.attachment=[0.5, 0, 0]", "target.velocity=[0, 0, 0]", "platform.position=[0, 100, 0]",
       "orbit.enabled=true", "orbit.mean_motion=" + std::to_string(n), "simulation.output_dt=0.5",
       "simulation.rtol=1e-10", "simulation.atol=1e-12"},
      t_end);
  const RunResult r = simulate(c);
  const TimeSeries& s = r.series;
  EXPECT_EQ(r.metrics.peak_tension_N, 0.0) << "the tether must stay slack";
  std::vector<double> up;
  auto pitch = [&](size_t j) { return 2.0 * std::atan2(s.body[1].attitude[4 * j + 3], s.body[1].attitude[4 * j]); };
  for (size_t i = 1; i < s.samples(); ++i) {
    const double a = pitch(i - 1), b = pitch(i);
    if (a < 0.0 && b >= 0.0) up.push_back(s.time[i - 1] + (s.time[i] - s.time[i - 1]) * (-a) / (b - a));
  }
  ASSERT_GE(up.size(), 2u);
  const double period = (up.back() - up.front()) / static_cast<double>(up.size() - 1);
  std::printf("libration: period %.6g s against %.6g s\n", period, 2.0 * kPi / omega);
  EXPECT_NEAR(2.0 * kPi / period / omega, 1.0, kLibrationRelTol);
}

}  // namespace
}  // namespace tethersim
