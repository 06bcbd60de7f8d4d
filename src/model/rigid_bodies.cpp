/// Rigid bodies: the attitude kinematics and Euler's equations of the
/// platform and the target when they have an inertia (BodyParams::rigid).
#include "parts.hpp"

namespace tethersim {
namespace {

/// Quaternion kinematics q' - q (x) [0, omega] / 2 + [0, n z] (x) q / 2 = 0
/// (in orbit q turns the body frame into the Hill frame, which turns at n
/// about z; omega is inertial), and Euler's equations
/// I omega' + omega x (I omega) = tau in the body frame, tau added by the
/// parts that load the body (the tether at its attachment, the gravity
/// gradient). The inertia is principal: I = diag(inertia).
class RigidBodies final : public Part {
 public:
  RigidBodies(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    for (int b = 0; b < 2; ++b) {
      if (!L.rigid(b)) continue;
      const std::vector<int> q = L.body_columns(b, false);
      const std::vector<int> w = axes(L.body_rate(b));
      bodies_.push_back({b, a.dense(q, q), a.dense(q, w), a.dense(w, w)});
    }
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    for (const Body& bd : bodies_) {
      const Quat q = p.body_attitude(e.y, bd.body);
      const Vec3 w = p.body_rate(e.y, bd.body);
      const Vec3& I = p.body(bd.body).inertia;
      const Quat qdot = kinematics(q, w) - frame_turn(q, p.orbit_mean_motion());
      for (int k = 0; k < 4; ++k) F[L.attitude(bd.body, k)] = e.yp[L.attitude(bd.body, k)] - qdot[k];
      const Vec3 wd = Eigen::Map<const Vec3>(e.yp + L.body_rate(bd.body));
      const Vec3 euler = I.cwiseProduct(wd) + w.cross(I.cwiseProduct(w));
      for (int k = 0; k < 3; ++k) F[L.body_rate(bd.body, k)] = euler[k];
    }
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const Assembly& a = p.assembly();
    for (const Body& bd : bodies_) {
      const Quat q = p.body_attitude(e.y, bd.body);
      const Vec3 w = p.body_rate(e.y, bd.body);
      const Vec3& I = p.body(bd.body).inertia;
      // q (x) [0, w] / 2 = W(w) q / 2 = G(q) w / 2.
      Eigen::Matrix4d W;
      W << 0.0, -w[0], -w[1], -w[2],  //
          w[0], 0.0, w[2], -w[1],     //
          w[1], -w[2], 0.0, w[0],     //
          w[2], w[1], -w[0], 0.0;
      Eigen::Matrix<double, 4, 3> G;
      G << -q[1], -q[2], -q[3],  //
          q[0], -q[3], q[2],     //
          q[3], q[0], -q[1],     //
          -q[2], q[1], q[0];
      // [0, u] (x) q / 2 = L(u) q / 2 with u = n z.
      const double n = p.orbit_mean_motion();
      Eigen::Matrix4d Lz;
      Lz << 0.0, 0.0, 0.0, -n,  //
          0.0, 0.0, -n, 0.0,    //
          0.0, n, 0.0, 0.0,     //
          n, 0.0, 0.0, 0.0;
      const Eigen::Matrix4d dq = e.cj * Eigen::Matrix4d::Identity() - 0.5 * W + 0.5 * Lz;
      const Eigen::Matrix<double, 4, 3> dw = -0.5 * G;
      // d(omega x I omega)/d omega = [omega]x I - [I omega]x.
      const Mat3 de = e.cj * Mat3(I.asDiagonal()) + cross_matrix(w) * I.asDiagonal() - cross_matrix(I.cwiseProduct(w));
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) J[a.slot(bd.qq, i, j)] += dq(i, j);
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 4; ++i) J[a.slot(bd.qw, i, j)] += dw(i, j);
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) J[a.slot(bd.ww, i, j)] += de(i, j);
    }
    return 0;
  }

 private:
  struct Body {
    int body;
    Block qq, qw, ww;  ///< rows q x columns q, rows q x columns omega, rows omega x columns omega
  };
  /// q (x) [0, omega] / 2.
  static Quat kinematics(const Quat& q, const Vec3& w) {
    const Vec3 v = q.tail<3>();
    Quat d;
    d[0] = -0.5 * v.dot(w);
    d.tail<3>() = 0.5 * (q[0] * w + v.cross(w));
    return d;
  }
  /// [0, n z] (x) q / 2: the Hill frame's turn (zero in free space).
  static Quat frame_turn(const Quat& q, double n) {
    const Vec3 u(0.0, 0.0, n), v = q.tail<3>();
    Quat d;
    d[0] = -0.5 * u.dot(v);
    d.tail<3>() = 0.5 * (q[0] * u + u.cross(v));
    return d;
  }
  std::vector<Body> bodies_;
};

/// The drum in a rigid platform (a gyrostat). The platform's inertia holds
/// the drum locked; the drum turns at omega_d relative to it about the unit
/// axis n (body frame), so the pair's angular momentum is
/// H = I omega + J omega_d n. Euler's equations of the platform gain
/// J omega_d' n + omega x (J omega_d n), and the free drum's row (J omega_d'
/// + ... = 0, drum_motor.cpp) gains J n . omega': its inertia turns with the
/// platform. The motor's torque and the friction act between drum and
/// platform and cancel in H; the tether's pull R F_T on the drum is part of
/// the torque a x R^T f at the exit point (kelvin_chain.cpp).
class DrumInPlatform final : public Part {
 public:
  DrumInPlatform(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    const std::vector<int> w = axes(L.body_rate(0));
    w_drum_ = a.dense(w, {L.drum_rate()});
    w_w_ = a.dense(w, w);
    drum_w_ = a.dense({L.drum_rate()}, w);
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    const double J = p.model().drum.inertia;
    const Vec3& n = p.drum_axis();
    const Vec3 w = p.body_rate(e.y, 0), wd = Eigen::Map<const Vec3>(e.yp + L.body_rate(0));
    const Vec3 gyro = J * e.yp[L.drum_rate()] * n + w.cross(J * e.y[L.drum_rate()] * n);
    for (int k = 0; k < 3; ++k) F[L.body_rate(0, k)] += gyro[k];
    if (!e.ds.drum_locked) F[L.drum_rate()] += J * n.dot(wd);
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const Assembly& a = p.assembly();
    const double Jd = p.model().drum.inertia;
    const Vec3& n = p.drum_axis();
    const Vec3 w = p.body_rate(e.y, 0);
    const Vec3 d_drum = e.cj * Jd * n + Jd * w.cross(n);
    // d(omega x h)/d omega = -[h]x, h = J omega_d n.
    const Mat3 d_w = -cross_matrix(Jd * e.y[p.layout().drum_rate()] * n);
    for (int i = 0; i < 3; ++i) {
      J[a.slot(w_drum_, i)] += d_drum[i];
      for (int j = 0; j < 3; ++j) J[a.slot(w_w_, i, j)] += d_w(i, j);
      if (!e.ds.drum_locked) J[a.slot(drum_w_, 0, i)] += e.cj * Jd * n[i];
    }
    return 0;
  }

 private:
  Block w_drum_;  ///< the platform's rate rows, column omega_d
  Block w_w_;     ///< the platform's rate rows and columns
  Block drum_w_;  ///< the drum's row, the platform's rate columns (explicit zeros with the drum locked)
};

}  // namespace

PartPtr make_drum_in_platform(const Plant& p, Assembly& a) {
  return p.layout().rigid(0) ? std::make_unique<DrumInPlatform>(p, a) : nullptr;
}

PartPtr make_rigid_bodies(const Plant& p, Assembly& a) {
  const bool any = p.layout().rigid(0) || p.layout().rigid(1);
  return any ? std::make_unique<RigidBodies>(p, a) : nullptr;
}

}  // namespace tethersim
