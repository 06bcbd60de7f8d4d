/// The tether: N Kelvin segments between consecutive nodes (kelvin.hpp).
#include <map>

#include "parts.hpp"

namespace tethersim {
namespace {

/// Each taut segment s pulls node s by +f and node s + 1 by -f, f = T e;
/// the residual rows carry -f and +f. Segment 0's rest length is
/// l_0 = L0 - phi R - (N - 1) l, so its force also depends on phi and omega.
/// A segment held by a rigid body pulls at the body's attachment point a
/// (Plant::anchor_pos), and the pull is also a torque a x R^T(pull) in the
/// body's rate rows.
class KelvinChain final : public Part {
 public:
  KelvinChain(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    for (int s = 0; s < L.segments(); ++s) {
      const std::vector<int> rows = concat({axes(L.vel(s)), axes(L.vel(s + 1))});
      blocks_.push_back(a.dense(rows, concat({axes(L.pos(s)), axes(L.pos(s + 1)), axes(L.vel(s)), axes(L.vel(s + 1))})));
      if (s == 0) drum_ = a.dense(rows, {L.drum_angle(), L.drum_rate()});
    }
    for (int s : {0, L.segments() - 1}) {
      if (!p.held_by_body(s) || held_.count(s)) continue;
      Held h;
      const std::vector<int> cols = p.segment_columns(s);
      h.all = a.dense(concat({axes(L.vel(s)), axes(L.vel(s + 1))}), cols);
      for (int end = 0; end < 2; ++end) {
        const int b = L.rigid_body_at(s + end);
        if (b >= 0) h.torque[end] = a.dense(axes(L.body_rate(b)), cols);
      }
      held_[s] = h;
    }
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    for (int s = 0; s < L.segments(); ++s) {
      const double l = p.rest_length(e.y, s);
      if (!(l > 0.0)) return 1;
      if (e.ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
      const SegmentKinematics k = p.kinematics(e.y, s);
      // Only a segment that carries a force needs a direction: a slack one
      // may pass through zero length (two beads of a slack stretch crossing).
      if (!(k.length > kMinLengthFraction * l)) return 1;
      const double T = kelvin_force(k, kelvin_coefficients(p.EA(), p.sigma(), l));
      for (int i = 0; i < 3; ++i) {
        if (p.node_free(s)) F[L.vel(s, i)] -= T * k.e[i];
        F[L.vel(s + 1, i)] += T * k.e[i];
      }
      if (p.held_by_body(s)) add_torques(p, e.y, s, T * k.e, F);
    }
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const StateLayout& L = p.layout();
    for (int s = 0; s < L.segments(); ++s) {
      const double l = p.rest_length(e.y, s);
      if (!(l > 0.0)) return 1;
      if (e.ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
      const SegmentKinematics k = p.kinematics(e.y, s);
      if (!(k.length > kMinLengthFraction * l)) return 1;
      const auto h = held_.find(s);
      if (h != held_.end()) {
        add_held_segment(p, e.y, s, h->second, J);
        continue;
      }
      // Plant::segment_force_jacobian's arithmetic, on the kinematics at hand.
      const KelvinCoefficients kc = kelvin_coefficients(p.EA(), p.sigma(), l);
      add_segment(p, s, segment_force_jacobian(k, kc, l, kelvin_force(k, kc)), J);
    }
    return 0;
  }

 private:
  /// Blocks of a segment held by a rigid body, over Plant::segment_columns.
  struct Held {
    Block all;        ///< rows (v_a, v_b)
    Block torque[2];  ///< the rate rows of a rigid end a, b
  };

  /// The torque residual a x R^T(rho) of each rigid end, rho = -f at end a and +f at end b.
  static void add_torques(const Plant& p, const double* y, int s, const Vec3& f, double* F) {
    const StateLayout& L = p.layout();
    for (int end = 0; end < 2; ++end) {
      const int b = L.rigid_body_at(s + end);
      if (b < 0) continue;
      const Vec3 rho = end == 0 ? Vec3(-f) : f;
      const Vec3 tau = p.body(b).attachment.cross(rotate_back(p.body_attitude(y, b), rho));
      for (int i = 0; i < 3; ++i) F[L.body_rate(b, i)] += tau[i];
    }
  }

  /// Taut segment s's force into its free nodes' rows; segment 0's also into
  /// the drum's columns.
  void add_segment(const Plant& p, int s, const SegmentForceJacobian& fj, double* J) const {
    const Assembly& a = p.assembly();
    const Block& b = blocks_[static_cast<size_t>(s)];
    const double R = p.model().drum.radius;
    // Node a's rows carry -f, node b's +f; d = r_b - r_a, w = v_b - v_a.
    const double row_sign[2] = {-1.0, 1.0};
    const double col_sign[2] = {-1.0, 1.0};  // d/dr_a = -d/dd, d/dr_b = +d/dd
    for (int r = 0; r < 2; ++r) {
      if (!p.node_free(s + r)) continue;
      for (int c = 0; c < 2; ++c) {
        const double sgn = row_sign[r] * col_sign[c];
        for (int j = 0; j < 3; ++j)
          for (int i = 0; i < 3; ++i) {
            J[a.slot(b, 3 * r + i, 3 * c + j)] += sgn * fj.df_dd(i, j);
            J[a.slot(b, 3 * r + i, 6 + 3 * c + j)] += sgn * fj.df_dw(i, j);
          }
      }
      if (s == 0)
        // l_0 = L0 - phi R - sum(others), dl_0/dt = -R omega.
        for (int i = 0; i < 3; ++i) {
          J[a.slot(drum_, 3 * r + i, 0)] += row_sign[r] * fj.df_dl[i] * (-R);
          J[a.slot(drum_, 3 * r + i, 1)] += row_sign[r] * fj.df_dldot[i] * (-R);
        }
    }
  }

  /// A segment held by a rigid body: its force over every column it depends
  /// on, into the nodes' rows and as a torque into the bodies' rate rows.
  void add_held_segment(const Plant& p, const double* y, int s, const Held& h, double* J) const {
    const Assembly& a = p.assembly();
    const StateLayout& L = p.layout();
    const Plant::SegmentGradient g = p.segment_gradient(y, s);
    const int n = static_cast<int>(g.df.cols());
    for (int r = 0; r < 2; ++r) {
      if (!p.node_free(s + r)) continue;
      const double sgn = r == 0 ? -1.0 : 1.0;
      for (int c = 0; c < n; ++c)
        for (int i = 0; i < 3; ++i) J[a.slot(h.all, 3 * r + i, c)] += sgn * g.df(i, c);
    }
    int qcol = 12;  // the first rigid end's attitude column in segment_columns
    for (int end = 0; end < 2; ++end) {
      const int b = L.rigid_body_at(s + end);
      if (b < 0) continue;
      const double sgn = end == 0 ? -1.0 : 1.0;
      const Quat q = p.body_attitude(y, b);
      const Mat3 A = cross_matrix(p.body(b).attachment);
      // d(a x R^T rho)/dy = [a]x R^T d rho/dy, and [a]x dR^T/dq rho on the body's own q.
      Eigen::Matrix<double, 3, Eigen::Dynamic> G = sgn * (A * rotation_matrix(q).transpose() * g.df);
      G.block<3, 4>(0, qcol) += A * rotate_back_jacobian(q, sgn * g.force);
      for (int c = 0; c < n; ++c)
        for (int i = 0; i < 3; ++i) J[a.slot(h.torque[end], i, c)] += G(i, c);
      qcol += 7;
    }
  }

  std::vector<Block> blocks_;  ///< per segment: rows (v_a, v_b), columns (r_a, r_b, v_a, v_b)
  Block drum_;                 ///< segment 0: rows (v_0, v_1), columns (phi, omega)
  std::map<int, Held> held_;   ///< the segments a rigid body holds
};

}  // namespace

PartPtr make_kelvin_chain(const Plant& p, Assembly& a) { return std::make_unique<KelvinChain>(p, a); }

}  // namespace tethersim
