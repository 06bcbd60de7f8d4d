/// The tether: N Kelvin segments between consecutive nodes (kelvin.hpp).
#include "parts.hpp"

namespace tethersim {
namespace {

/// Each taut segment s pulls node s by +f and node s + 1 by -f, f = T e;
/// the residual rows carry -f and +f. Segment 0's rest length is
/// l_0 = L0 - phi R - (N - 1) l, so its force also depends on phi and omega.
class KelvinChain final : public Part {
 public:
  KelvinChain(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    for (int s = 0; s < L.segments(); ++s) {
      const std::vector<int> rows = concat({axes(L.vel(s)), axes(L.vel(s + 1))});
      blocks_.push_back(a.dense(rows, concat({axes(L.pos(s)), axes(L.pos(s + 1)), axes(L.vel(s)), axes(L.vel(s + 1))})));
      if (s == 0) drum_ = a.dense(rows, {L.drum_angle(), L.drum_rate()});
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
    }
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const StateLayout& L = p.layout();
    for (int s = 0; s < L.segments(); ++s) {
      const double l = p.rest_length(e.y, s);
      if (!(l > 0.0)) return 1;
      if (e.ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
      if (!(p.kinematics(e.y, s).length > kMinLengthFraction * l)) return 1;
      add_segment(p, s, p.segment_force_jacobian(e.y, s), J);
    }
    return 0;
  }

 private:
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

  std::vector<Block> blocks_;  ///< per segment: rows (v_a, v_b), columns (r_a, r_b, v_a, v_b)
  Block drum_;                 ///< segment 0: rows (v_0, v_1), columns (phi, omega)
};

}  // namespace

PartPtr make_kelvin_chain(const Plant& p, Assembly& a) { return std::make_unique<KelvinChain>(p, a); }

}  // namespace tethersim
