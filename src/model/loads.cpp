/// External loads on the nodes: the Hill frame's terms in orbit and the
/// platform's thrust along the tether.
#include "parts.hpp"

namespace tethersim {
namespace {

/// -m_n a(r_n, v_n) on every free node, with a the Hill-frame acceleration
/// (Plant::orbit_acceleration); on a lumped tether m_0 and m_1 depend on phi.
/// On a rigid body the gravity-gradient torque 3 n^2 c x (I c), c = R^T x the
/// radial direction in the body frame (the body near the Hill frame's origin).
class OrbitLoad final : public Part {
 public:
  OrbitLoad(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    for (int n = 0; n < L.nodes(); ++n) {
      hill_.push_back(a.entries({{L.vel(n, 0), L.pos(n, 0)},
                                 {L.vel(n, 0), L.vel(n, 1)},
                                 {L.vel(n, 1), L.vel(n, 0)},
                                 {L.vel(n, 2), L.pos(n, 2)}}));
    }
    if (p.massive())
      for (int n = 0; n < 2; ++n) mass_rate_.push_back(a.dense(axes(L.vel(n)), {L.drum_angle()}));
    for (int b = 0; b < 2; ++b)
      if (L.rigid(b))
        gradient_.push_back({b, a.dense(axes(L.body_rate(b)), L.body_columns(b, false))});
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    for (int n = 0; n < L.nodes(); ++n) {
      if (!p.node_free(n)) continue;
      const double m = p.node_mass(e.y, n);
      const Vec3 acc = p.orbit_acceleration(p.node_pos(e.y, n), p.node_vel(e.y, n));
      for (int i = 0; i < 3; ++i) F[L.vel(n, i)] -= m * acc[i];
    }
    const double w2 = p.orbit_mean_motion() * p.orbit_mean_motion();
    for (const Gradient& g : gradient_) {
      const Vec3 c = rotate_back(p.body_attitude(e.y, g.body), Vec3::UnitX());
      const Vec3 tau = 3.0 * w2 * c.cross(p.body(g.body).inertia.cwiseProduct(c));
      for (int i = 0; i < 3; ++i) F[L.body_rate(g.body, i)] -= tau[i];
    }
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const StateLayout& L = p.layout();
    const Assembly& a = p.assembly();
    const double w = p.orbit_mean_motion();
    for (int n = 0; n < L.nodes(); ++n) {
      if (!p.node_free(n)) continue;
      const Block& h = hill_[static_cast<size_t>(n)];
      const double mw = p.node_mass(e.y, n) * w;
      // (v_x, x), (v_x, v_y), (v_y, v_x), (v_z, z)
      J[a.slot(h, 0)] -= 3.0 * mw * w;
      J[a.slot(h, 1)] -= 2.0 * mw;
      J[a.slot(h, 2)] += 2.0 * mw;
      J[a.slot(h, 3)] += mw * w;
      if (n < static_cast<int>(mass_rate_.size())) {
        const Vec3 acc = p.orbit_acceleration(p.node_pos(e.y, n), p.node_vel(e.y, n));
        for (int i = 0; i < 3; ++i)
          J[a.slot(mass_rate_[static_cast<size_t>(n)], i)] -= p.node_mass_rate_phi(n) * acc[i];
      }
    }
    for (const Gradient& g : gradient_) {
      const Quat q = p.body_attitude(e.y, g.body);
      const Vec3& I = p.body(g.body).inertia;
      const Vec3 c = rotate_back(q, Vec3::UnitX());
      // d(c x I c)/dc = [c]x I - [I c]x, dc/dq = d(R^T x)/dq.
      const Mat34 G = -3.0 * w * w * (cross_matrix(c) * I.asDiagonal() - cross_matrix(I.cwiseProduct(c))) *
                      rotate_back_jacobian(q, Vec3::UnitX());
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 3; ++i) J[a.slot(g.block, i, j)] += G(i, j);
    }
    return 0;
  }

 private:
  struct Gradient {
    int body;
    Block block;  ///< rows omega, columns q of a rigid body
  };
  std::vector<Gradient> gradient_;
  std::vector<Block> hill_;       ///< per node: (v_x, x), (v_x, v_y), (v_y, v_x), (v_z, z)
  std::vector<Block> mass_rate_;  ///< lumped tether, nodes 0 and 1: (vel, phi)
};

/// The platform's thrust F along the first segment, e = (r_1 - r_0)/|r_1 - r_0|.
class Thrust final : public Part {
 public:
  Thrust(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    block_ = a.dense(axes(L.vel(0)), concat({axes(L.pos(0)), axes(L.pos(1))}));
    for (int end = 0; end < 2; ++end) {
      const int b = L.rigid_body_at(end);
      if (b >= 0) attitude_[end] = a.dense(axes(L.vel(0)), L.body_columns(b, false));
    }
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const SegmentKinematics k = p.kinematics(e.y, 0);
    if (!(k.length > kMinLengthFraction * p.rest_length(e.y, 0))) return 1;
    const double thrust = p.model().platform.thrust;
    for (int i = 0; i < 3; ++i) F[p.layout().vel(0, i)] += thrust * k.e[i];
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const SegmentKinematics k = p.kinematics(e.y, 0);
    if (!(k.length > kMinLengthFraction * p.rest_length(e.y, 0))) return 1;
    const Assembly& a = p.assembly();
    // d(F e)/dd = F (I - e e^T)/|d|, d = r_1 - r_0.
    const Mat3 P = p.model().platform.thrust * (Mat3::Identity() - k.e * k.e.transpose()) / k.length;
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) {
        J[a.slot(block_, i, j)] -= P(i, j);
        J[a.slot(block_, i, 3 + j)] += P(i, j);
      }
    // A rigid body holding the first segment moves its end with its attitude.
    for (int end = 0; end < 2; ++end) {
      const int b = p.layout().rigid_body_at(end);
      if (b < 0) continue;
      const Mat34 G = (end == 0 ? -1.0 : 1.0) * P * p.anchor_jacobian(e.y, b).dP_dq;
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 3; ++i) J[a.slot(attitude_[end], i, j)] += G(i, j);
    }
    return 0;
  }

 private:
  Block block_;        ///< rows v_0, columns (r_0, r_1)
  Block attitude_[2];  ///< rows v_0, columns q of a rigid body at node 0 or 1
};

}  // namespace

PartPtr make_orbit_load(const Plant& p, Assembly& a) {
  return p.orbit_mean_motion() > 0.0 ? std::make_unique<OrbitLoad>(p, a) : nullptr;
}

PartPtr make_thrust(const Plant& p, Assembly& a) {
  const bool on = p.node_free(0) && p.model().platform.thrust != 0.0;
  return on ? std::make_unique<Thrust>(p, a) : nullptr;
}

}  // namespace tethersim
