#include "tethersim/model/topology.hpp"

#include <stdexcept>

#include <Eigen/QR>

namespace tethersim {
namespace {

/// The states after the nodes (drum, motor, controller) are the same in
/// every topology: copied from layout A's y to layout B's z.
void copy_drum_and_controller(const StateLayout& A, const StateLayout& B, const double* y, std::vector<double>& z) {
  for (int q = A.drum_angle(); q < A.size(); ++q) z[static_cast<size_t>(q - A.drum_angle() + B.drum_angle())] = y[q];
}

/// Gives z (a state of `to`) the angular momentum H0 again after a change
/// of topology, by the velocity change of least kinetic energy that keeps the
/// momentum: a rigid rotation w x (r - c) of every node about the centre of
/// mass c (about a fixed platform's centre, which absorbs momentum), the
/// rigid bodies' rates turned with it, w = I_c^-1 (H0 - H(z)). A rigid
/// rotation changes no distance's rate, so no segment's strain rate or
/// tension changes. What it removes: the new nodes' trapezoid masses
/// integrate r x v, quadratic along a segment, differently from the old
/// ones, a jump of order m_0 |d x (v_1 - v_0)| / 6 at a release (segment 0's
/// mass m_0 and chord d), and a merge or a coarsening moves mass off a bent
/// tether. In orbit H is no invariant of the Hill frame: nothing is done.
void restore_angular_momentum(const Plant& to, const Vec3& H0, std::vector<double>& z) {
  if (to.orbit_mean_motion() != 0.0) return;
  const StateLayout& B = to.layout();
  const Vec3 dH = H0 - to.total_angular_momentum(z.data());
  if (dH.isZero(0.0)) return;  // motion along one line: nothing to turn (and no bit of z changes)
  const bool fixed = to.model().platform.fixed;
  Vec3 c = to.node_pos(z.data(), 0);
  if (!fixed) {
    Vec3 mr = Vec3::Zero();
    double m = 0.0;
    for (int n = 0; n < B.nodes(); ++n) {
      mr += to.node_mass(z.data(), n) * to.node_pos(z.data(), n);
      m += to.node_mass(z.data(), n);
    }
    c = mr / m;
  }
  Mat3 I = Mat3::Zero();
  for (int n = fixed ? 1 : 0; n < B.nodes(); ++n) {
    const Vec3 r = to.node_pos(z.data(), n) - c;
    I += to.node_mass(z.data(), n) * (r.squaredNorm() * Mat3::Identity() - r * r.transpose());
  }
  for (int b = 0; b < 2; ++b)
    if (B.rigid(b)) {
      const Mat3 R = rotation_matrix(to.body_attitude(z.data(), b));
      I += R * to.body(b).inertia.asDiagonal() * R.transpose();
    }
  // Singular only for point masses on one line, whose H has no part off it.
  const Vec3 w = I.completeOrthogonalDecomposition().solve(dH);
  for (int n = fixed ? 1 : 0; n < B.nodes(); ++n) {
    const Vec3 dv = w.cross(to.node_pos(z.data(), n) - c);
    for (int i = 0; i < 3; ++i) z[static_cast<size_t>(B.vel(n, i))] += dv[i];
  }
  for (int b = 0; b < 2; ++b)
    if (B.rigid(b)) {
      const Vec3 dw = rotate_back(to.body_attitude(z.data(), b), w);
      for (int i = 0; i < 3; ++i) z[static_cast<size_t>(B.body_rate(b, i))] += dw[i];
    }
}

}  // namespace

/// Maps the state of `from` to a topology with k more segments (k beads
/// released at the drum) or one fewer (bead 1 absorbed), conserving mass
/// and linear momentum exactly, and in free space the angular momentum
/// (restore_angular_momentum).
///
/// Split: segment 0 of rest length l0 becomes l0 - k l (drum side) and k
/// segments of l; the new beads sit on the segment's line at the same strain,
/// at s_j = l0 - k l + (j - 1) l from the drum (fraction f_j = s_j / l0), so
/// every new segment has the old one's strain. Their velocities are
/// v_0 + f_j (v_1 - v_0) + (1 - f_j) dl0/dt e: the linear interpolation plus
/// the pay-out still to come between the bead and the drum, which gives each
/// new segment the old one's strain rate (e.(v_b - v_a) - dl/dt over l), so
/// the tension of every segment is continuous across the release. Linear
/// interpolation alone would conserve momentum (the new nodes' trapezoid
/// masses integrate a velocity linear in s exactly) but leave the drum
/// segment with the strain rate -(1 - f) dl0/dt / (l0 - l): a tension drop of
/// sigma EA dl0/dt / (2l) at every release (9.5 N of 27 N at Fig. 4's first
/// release with 50 segments, 18 kN and a rupture at 10000). The pay-out
/// term's momentum, sum_j m_j (1 - f_j) dl0/dt e, is taken from the platform,
/// which pushes the tether out (on average mu V^2 / 2 at a steady rate V):
/// mass and momentum stay exact. A fixed platform keeps its zero velocity.
/// A slack segment 0 (`taut` false) has no tension to keep: linear only.
/// Merge: bead 1 (mass mu (l0 + l)/2) goes mu l/2 to the platform and mu l0/2
/// to its outer neighbour, each an inelastic, momentum-conserving accretion.
std::vector<double> retopologise(const Plant& from, const Plant& to, const double* y, bool taut) {
  const StateLayout& A = from.layout();
  const StateLayout& B = to.layout();
  std::vector<double> z(static_cast<size_t>(B.size()), 0.0);
  auto put = [&](int dst, const Vec3& v) {
    for (int i = 0; i < 3; ++i) z[static_cast<size_t>(dst + i)] = v[i];
  };
  auto get = [&](int src) { return Vec3(y[src], y[src + 1], y[src + 2]); };
  const double l = from.nominal_segment_length();
  const double l0 = from.rest_length(y, 0);
  const int k = B.segments() - A.segments();
  // Drum, motor and controller first: the new node masses depend on phi.
  copy_drum_and_controller(A, B, y, z);
  if (k >= 1) {
    // Segment 0 runs between the points where the tether is held: the
    // platform's exit point (its centre for a point mass) and node 1.
    const Vec3 r0 = from.anchor_pos(y, 0), r1 = from.anchor_pos(y, 1);
    const Vec3 v0 = from.anchor_vel(y, 0), v1 = from.anchor_vel(y, 1);
    const double chord = (r1 - r0).norm();
    // A slack segment 0 carries no tension to keep (and may have no
    // direction, a pile at the drum): its beads take the linear velocity.
    const Vec3 e = taut && chord > 0.0 ? Vec3((r1 - r0) / chord) : Vec3::Zero();
    const double ldot = from.rest_length_rate(y, 0);
    put(B.pos(0), get(A.pos(0)));
    for (int n = 1; n <= A.target_node(); ++n) {
      put(B.pos(n + k), get(A.pos(n)));
      put(B.vel(n + k), get(A.vel(n)));
    }
    Vec3 pushed = Vec3::Zero();  // momentum the pay-out term adds to the new beads
    for (int j = 1; j <= k; ++j) {
      // fraction of segment 0 from the drum end
      const double f = ((l0 - k * l) + (j - 1) * l) / l0;
      put(B.pos(j), (1 - f) * r0 + f * r1);
      const Vec3 paid = (1 - f) * ldot * e;
      put(B.vel(j), (1 - f) * v0 + f * v1 + paid);
      pushed += to.node_mass(z.data(), j) * paid;
    }
    const bool fixed = from.model().platform.fixed;
    const Vec3 vp = get(A.vel(0));
    put(B.vel(0), fixed ? vp : Vec3(vp - pushed / to.node_mass(z.data(), 0)));
  } else if (B.segments() == A.segments() - 1) {
    const double m0 = from.node_mass(y, 0), m2 = from.node_mass(y, 2);
    const double mu = from.model().tether.linear_density();
    const double to0 = 0.5 * mu * l, to2 = 0.5 * mu * l0;
    const Vec3 v0 = get(A.vel(0)), v1 = get(A.vel(1)), v2 = get(A.vel(2));
    put(B.pos(0), get(A.pos(0)));
    const bool fixed = from.model().platform.fixed;
    put(B.vel(0), fixed ? v0 : Vec3((m0 * v0 + to0 * v1) / (m0 + to0)));
    put(B.pos(1), get(A.pos(2)));
    put(B.vel(1), (m2 * v2 + to2 * v1) / (m2 + to2));
    for (int n = 3; n <= A.target_node(); ++n) {
      put(B.pos(n - 1), get(A.pos(n)));
      put(B.vel(n - 1), get(A.vel(n)));
    }
  } else {
    throw std::logic_error("retopologise: a merge removes one segment at a time");
  }
  restore_angular_momentum(to, from.total_angular_momentum(y), z);
  return z;
}

/// The nodes a coarsening keeps (see kCoarsenFactor): the drum, the beads at
/// even multiples of l from the target, and the target. Done right after a
/// release, when segment 0 is about l long: with bead 1 at an odd multiple
/// it goes and segment 0 becomes about 2l = l'; at an even one bead 1 and 2
/// go and it becomes about 3l = 1.5 l', inside [l'/2, 2l') either way.
std::vector<int> coarsened_nodes(const Plant& from, const double* y) {
  const int N = from.layout().segments();
  const double l = from.nominal_segment_length();
  std::vector<int> kept{0};
  for (int n = 1; n < N; ++n) {
    if ((N - n) % 2 != 0) continue;
    if (n == 1 && from.rest_length(y, 0) < 1.5 * l) continue;
    kept.push_back(n);
  }
  kept.push_back(N);
  return kept;
}

/// Maps the state of `from` to `to`, whose nodes are `kept` (node indices of
/// `from`, increasing, first the platform, last the target). Each removed bead
/// at rest-length coordinate xi in [0, S] of the stretch between kept nodes a
/// and b goes (1 - xi/S) of its mass to a and xi/S to b, with its momentum:
/// the trapezoid masses of the fine nodes integrate these hat weights
/// exactly, so a and b end with the masses of `to` (half of each adjacent
/// coarse segment) and mass and momentum are exact, and in free space the
/// angular momentum (restore_angular_momentum). Positions are kept; a fixed
/// platform keeps its zero velocity.
std::vector<double> remove_beads(const Plant& from, const Plant& to, const double* y, const std::vector<int>& kept) {
  const StateLayout& A = from.layout();
  const StateLayout& B = to.layout();
  std::vector<double> z(static_cast<size_t>(B.size()), 0.0);
  auto get = [&](int src) { return Vec3(y[src], y[src + 1], y[src + 2]); };
  const size_t K = kept.size();
  std::vector<double> dm(K, 0.0);
  std::vector<Vec3> dp(K, Vec3::Zero());
  for (size_t i = 0; i + 1 < K; ++i) {
    double S = 0.0;
    for (int s = kept[i]; s < kept[i + 1]; ++s) S += from.rest_length(y, s);
    double xi = 0.0;
    for (int r = kept[i] + 1; r < kept[i + 1]; ++r) {
      xi += from.rest_length(y, r - 1);
      const double m = from.node_mass(y, r), w = 1.0 - xi / S;
      const Vec3 v = get(A.vel(r));
      dm[i] += w * m;
      dp[i] += w * m * v;
      dm[i + 1] += (1.0 - w) * m;
      dp[i + 1] += (1.0 - w) * m * v;
    }
  }
  const bool fixed = from.model().platform.fixed;
  for (size_t i = 0; i < K; ++i) {
    const int n = kept[i], dst = static_cast<int>(i);
    const double m = from.node_mass(y, n);
    const Vec3 v = get(A.vel(n));
    const Vec3 w = (i == 0 && fixed) ? v : Vec3((m * v + dp[i]) / (m + dm[i]));
    for (int a = 0; a < 3; ++a) {
      z[static_cast<size_t>(B.pos(dst, a))] = y[A.pos(n, a)];
      z[static_cast<size_t>(B.vel(dst, a))] = w[a];
    }
  }
  copy_drum_and_controller(A, B, y, z);
  restore_angular_momentum(to, from.total_angular_momentum(y), z);
  return z;
}

}  // namespace tethersim
