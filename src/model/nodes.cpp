/// The nodes (bodies and beads): their kinematic and inertial rows, and the
/// momentum the paid-out tether brings into node 1.
#include "parts.hpp"

namespace tethersim {
namespace {

/// r_n' - v_n = 0 and m_n v_n' (the forces are added by the parts after it).
/// A fixed platform keeps v_0' = 0. On a lumped tether m_0 and m_1 depend on
/// phi (the wound and paid-out tether).
class NodeInertia final : public Part {
 public:
  NodeInertia(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    for (int n = 0; n < L.nodes(); ++n) {
      std::vector<std::pair<int, int>> rc;
      for (int i = 0; i < 3; ++i) {
        rc.emplace_back(L.pos(n, i), L.pos(n, i));
        rc.emplace_back(L.pos(n, i), L.vel(n, i));
        rc.emplace_back(L.vel(n, i), L.vel(n, i));
      }
      own_.push_back(a.entries(rc));
    }
    if (p.massive())
      for (int n = 0; n < 2; ++n) mass_rate_.push_back(a.dense(axes(L.vel(n)), {L.drum_angle()}));
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    for (int n = 0; n < L.nodes(); ++n) {
      const double m = p.node_free(n) ? p.node_mass(e.y, n) : 1.0;
      for (int i = 0; i < 3; ++i) {
        F[L.pos(n, i)] = e.yp[L.pos(n, i)] - e.y[L.vel(n, i)];
        F[L.vel(n, i)] = m * e.yp[L.vel(n, i)];
      }
    }
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const StateLayout& L = p.layout();
    const Assembly& a = p.assembly();
    for (int n = 0; n < L.nodes(); ++n) {
      const Block& b = own_[static_cast<size_t>(n)];
      const double m = p.node_free(n) ? p.node_mass(e.y, n) : 1.0;
      for (int i = 0; i < 3; ++i) {
        J[a.slot(b, 3 * i)] += e.cj;
        J[a.slot(b, 3 * i + 1)] -= 1.0;
        J[a.slot(b, 3 * i + 2)] += e.cj * m;
      }
    }
    if (!mass_rate_.empty())
      for (int i = 0; i < 3; ++i) {
        // d(m_n(phi) v_n')/dphi for n = 0, 1
        if (p.node_free(0)) J[a.slot(mass_rate_[0], i)] += p.node_mass_rate_phi(0) * e.yp[L.vel(0, i)];
        J[a.slot(mass_rate_[1], i)] += p.node_mass_rate_phi(1) * e.yp[L.vel(1, i)];
      }
    return 0;
  }

 private:
  std::vector<Block> own_;        ///< per node: (pos, pos), (pos, vel), (vel, vel) per axis
  std::vector<Block> mass_rate_;  ///< lumped tether, nodes 0 and 1: (vel, phi)
};

/// Mass flux through the drum: paying out moves mass mu dl0/dt from the
/// platform's wound tether into segment 0, half of which node 1 accretes.
/// That material leaves the drum at the platform's velocity, so node 1 feels
/// X_1 = (mu/2) dl0/dt (v_0 - v_1); the platform loses mass at its own
/// velocity and feels nothing. Total momentum is exact (tested).
class PayoutFlux final : public Part {
 public:
  PayoutFlux(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    omega_ = a.dense(axes(L.vel(1)), {L.drum_rate()});
    v0_ = a.entries({{L.vel(1, 0), L.vel(0, 0)}, {L.vel(1, 1), L.vel(0, 1)}, {L.vel(1, 2), L.vel(0, 2)}});
    v1_ = a.entries({{L.vel(1, 0), L.vel(1, 0)}, {L.vel(1, 1), L.vel(1, 1)}, {L.vel(1, 2), L.vel(1, 2)}});
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    const double mdot1 = 0.5 * p.linear_density() * p.rest_length_rate(e.y, 0);
    for (int i = 0; i < 3; ++i) F[L.vel(1, i)] -= mdot1 * (e.y[L.vel(0, i)] - e.y[L.vel(1, i)]);
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const StateLayout& L = p.layout();
    const Assembly& a = p.assembly();
    const double mu = p.linear_density(), R = p.model().drum.radius;
    const double mdot1 = 0.5 * mu * p.rest_length_rate(e.y, 0);
    for (int i = 0; i < 3; ++i) {
      // -X_1 = -mdot1 (v_0 - v_1), mdot1 = -(mu/2) R omega
      J[a.slot(omega_, i)] += 0.5 * mu * R * (e.y[L.vel(0, i)] - e.y[L.vel(1, i)]);
      J[a.slot(v0_, i)] -= mdot1;
      J[a.slot(v1_, i)] += mdot1;
    }
    return 0;
  }

 private:
  Block omega_, v0_, v1_;  ///< node 1's velocity rows: (omega), (v_0) and (v_1) diagonals
};

}  // namespace

PartPtr make_node_inertia(const Plant& p, Assembly& a) { return std::make_unique<NodeInertia>(p, a); }

PartPtr make_payout_flux(const Plant& p, Assembly& a) {
  return p.massive() ? std::make_unique<PayoutFlux>(p, a) : nullptr;
}

}  // namespace tethersim
