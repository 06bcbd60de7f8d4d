#include "tethersim/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tethersim {
namespace {

constexpr double kPi = 3.14159265358979323846;
/// A segment shorter than this fraction of its rest length has no direction:
/// the residual reports a recoverable error so IDA retries a smaller step.
constexpr double kMinLengthFraction = 1e-9;
/// Relative elongation below which a segment counts as exactly at rest length
/// when deciding its initial mode.
constexpr double kAtRestFraction = 1e-12;
/// Below this separation (fraction of the initial deployed length) the line
/// between the bodies has no reliable direction; the initial one is used.
constexpr double kDirectionFraction = 1e-6;
/// The first segment may be reeled in down to this fraction of its initial
/// rest length before the run stops (node removal is not modelled).
constexpr double kReelInLimitFraction = 1e-3;

}  // namespace

double TetherParams::area() const { return kPi * radius * radius; }

Plant::Plant(const Model& model) : model_(model), layout_(model) {
  const TetherParams& tp = model_.tether;
  const int N = tp.segments;
  EA_ = tp.EA();
  sigma_ = tp.sigma();
  fixed_rest_length_ = tp.deployed_length / N;
  min_rest_length_ = kReelInLimitFraction * fixed_rest_length_;

  // Masses: N = 1 is the paper's massless spring; for N > 1 each bead carries
  // half of each neighbouring segment and the end bodies carry the end halves
  // (the platform also carries the wound tether).
  node_mass_.assign(static_cast<size_t>(layout_.nodes()), 0.0);
  node_mass_.front() = model_.platform.mass;
  node_mass_.back() = model_.target.mass;
  if (N > 1) {
    const double mu = tp.linear_density();
    const double l = fixed_rest_length_;
    for (int n = 1; n < N; ++n) node_mass_[static_cast<size_t>(n)] = mu * l;
    node_mass_.front() += mu * (tp.length_total - tp.deployed_length) + 0.5 * mu * l;
    node_mass_.back() += 0.5 * mu * l;
  }
  const Vec3 d = model_.platform.position - model_.target.position;
  line_of_sight_ = d / d.norm();

  for (int s = 0; s < N; ++s) roots_.push_back({RootKind::SegmentElongation, s});
  for (int s = 0; s < N; ++s) roots_.push_back({RootKind::SegmentForce, s});
  for (int s = 0; s < N; ++s) roots_.push_back({RootKind::SegmentRupture, s});
  roots_.push_back({RootKind::Collision, -1});
  roots_.push_back({RootKind::TetherEnd, -1});
  roots_.push_back({RootKind::ReelInLimit, -1});
  build_pattern();
}

void Plant::build_pattern() {
  const StateLayout& L = layout_;
  pattern_ = SparsePattern(L.size());
  const int phi = L.drum_angle(), om = L.drum_rate(), I = L.current();
  for (int n = 0; n < L.nodes(); ++n)
    for (int i = 0; i < 3; ++i) {
      pattern_.add(L.pos(n, i), L.pos(n, i));
      pattern_.add(L.pos(n, i), L.vel(n, i));
      pattern_.add(L.vel(n, i), L.vel(n, i));
    }
  for (int s = 0; s < L.segments(); ++s) {
    const int nodes[2] = {s, s + 1};
    for (int a : nodes)
      for (int b : nodes) {
        pattern_.add_block(L.vel(a), L.pos(b), 3, 3);
        pattern_.add_block(L.vel(a), L.vel(b), 3, 3);
      }
    if (s == 0)
      for (int a : nodes) {
        pattern_.add_block(L.vel(a), phi, 3, 1);
        pattern_.add_block(L.vel(a), om, 3, 1);
        pattern_.add_block(om, L.pos(a), 1, 3);
        pattern_.add_block(om, L.vel(a), 1, 3);
      }
  }
  pattern_.add(phi, phi);
  pattern_.add(phi, om);
  pattern_.add(om, om);
  pattern_.add(om, phi);
  pattern_.add(om, I);
  pattern_.add(I, I);
  pattern_.add(I, om);
  pattern_.finalize();

  node_slots_.resize(static_cast<size_t>(L.nodes()));
  for (int n = 0; n < L.nodes(); ++n)
    for (int i = 0; i < 3; ++i) {
      node_slots_[static_cast<size_t>(n)].pp[i] = pattern_.slot(L.pos(n, i), L.pos(n, i));
      node_slots_[static_cast<size_t>(n)].pv[i] = pattern_.slot(L.pos(n, i), L.vel(n, i));
      node_slots_[static_cast<size_t>(n)].vv[i] = pattern_.slot(L.vel(n, i), L.vel(n, i));
    }
  seg_slots_.resize(static_cast<size_t>(L.segments()));
  for (int s = 0; s < L.segments(); ++s) {
    SegmentSlots& ss = seg_slots_[static_cast<size_t>(s)];
    const int rows[2] = {s, s + 1};
    const int cols[4] = {L.pos(s), L.pos(s + 1), L.vel(s), L.vel(s + 1)};
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 4; ++c)
        for (int j = 0; j < 3; ++j)
          for (int i = 0; i < 3; ++i) ss.block[r][c][3 * j + i] = pattern_.slot(L.vel(rows[r], i), cols[c] + j);
    if (s == 0) {
      for (int r = 0; r < 2; ++r)
        for (int i = 0; i < 3; ++i) {
          ss.drum_col[r][0][i] = pattern_.slot(L.vel(rows[r], i), phi);
          ss.drum_col[r][1][i] = pattern_.slot(L.vel(rows[r], i), om);
        }
      for (int c = 0; c < 4; ++c)
        for (int j = 0; j < 3; ++j) ss.drum_row[c][j] = pattern_.slot(om, cols[c] + j);
    }
  }
  slot_phi_phi_ = pattern_.slot(phi, phi);
  slot_phi_omega_ = pattern_.slot(phi, om);
  slot_omega_omega_ = pattern_.slot(om, om);
  slot_omega_phi_ = pattern_.slot(om, phi);
  slot_omega_I_ = pattern_.slot(om, I);
  slot_I_I_ = pattern_.slot(I, I);
  slot_I_omega_ = pattern_.slot(I, om);
}

void Plant::initial_state(std::vector<double>& y, std::vector<double>& yp, DiscreteState& ds) const {
  const StateLayout& L = layout_;
  y.assign(static_cast<size_t>(L.size()), 0.0);
  yp.assign(static_cast<size_t>(L.size()), 0.0);
  const int N = L.segments();
  for (int n = 0; n <= N; ++n) {
    const double f = static_cast<double>(n) / N;
    const Vec3 r = (1.0 - f) * model_.platform.position + f * model_.target.position;
    const Vec3 v = (1.0 - f) * model_.platform.velocity + f * model_.target.velocity;
    for (int i = 0; i < 3; ++i) {
      y[static_cast<size_t>(L.pos(n, i))] = r[i];
      y[static_cast<size_t>(L.vel(n, i))] = model_.platform.fixed && n == 0 ? 0.0 : v[i];
    }
  }
  y[static_cast<size_t>(L.drum_angle())] =
      (model_.tether.length_total - model_.tether.deployed_length) / model_.drum.radius;
  ds.segment.assign(static_cast<size_t>(N), SegmentMode::Slack);
  ds.drum_locked = model_.drum.brake;
  for (int s = 0; s < N; ++s) ds.segment[static_cast<size_t>(s)] = mode_from_state(y.data(), s);
}

double Plant::deployed_length(const double* y) const {
  return model_.tether.length_total - y[layout_.drum_angle()] * model_.drum.radius;
}

double Plant::rest_length(const double* y, int segment) const {
  if (segment > 0) return fixed_rest_length_;
  return deployed_length(y) - (layout_.segments() - 1) * fixed_rest_length_;
}

double Plant::rest_length_rate(const double* y, int segment) const {
  if (segment > 0) return 0.0;
  return -model_.drum.radius * y[layout_.drum_rate()];
}

SegmentKinematics Plant::kinematics(const double* y, int s) const {
  return segment_kinematics(node_pos(y, s), node_pos(y, s + 1), node_vel(y, s), node_vel(y, s + 1),
                            rest_length(y, s), rest_length_rate(y, s));
}

double Plant::kelvin_force(const double* y, int s) const {
  const double l = rest_length(y, s);
  return tethersim::kelvin_force(kinematics(y, s), kelvin_coefficients(EA_, sigma_, l));
}

double Plant::tension(const double* y, const DiscreteState& ds, int s) const {
  // The residual uses the smooth Kelvin force inside the taut mode; at the root
  // that ends the mode it may be a rounding error below zero. A tether never pushes.
  return ds.segment[static_cast<size_t>(s)] == SegmentMode::Taut ? std::max(0.0, kelvin_force(y, s)) : 0.0;
}

SegmentMode Plant::mode_from_state(const double* y, int s) const {
  const double l = rest_length(y, s);
  const SegmentKinematics k = kinematics(y, s);
  const double h = tethersim::kelvin_force(k, kelvin_coefficients(EA_, sigma_, l));
  if (k.delta > 0.0 && h > 0.0) return SegmentMode::Taut;
  if (std::abs(k.delta) <= kAtRestFraction * l && k.delta_dot > 0.0) return SegmentMode::Taut;
  return SegmentMode::Slack;
}

double Plant::motor_voltage(double /*t*/, const double* /*y*/, const DiscreteState& /*ds*/) const {
  // Without the controller the armature terminals are shorted.
  return 0.0;
}

double Plant::platform_total_mass(const double* /*y*/) const { return node_mass_.front(); }

double Plant::separation(const double* y) const {
  return (node_pos(y, 0) - node_pos(y, layout_.target_node())).dot(line_of_sight_);
}

double Plant::delta_v(const double* y) const {
  const Vec3 d = node_pos(y, 0) - node_pos(y, layout_.target_node());
  const double n = d.norm();
  // At contact the direction is undefined: fall back to the initial line of sight.
  const Vec3 u = n > kDirectionFraction * model_.tether.deployed_length ? Vec3(d / n) : line_of_sight_;
  return (node_vel(y, 0) - node_vel(y, layout_.target_node())).dot(u);
}

int Plant::residual(double t, const double* y, const double* yp, const DiscreteState& ds, double* F) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  const MotorParams& mo = model_.motor;
  for (int n = 0; n < L.nodes(); ++n) {
    const double m = node_free(n) ? node_mass_[static_cast<size_t>(n)] : 1.0;
    for (int i = 0; i < 3; ++i) {
      F[L.pos(n, i)] = yp[L.pos(n, i)] - y[L.vel(n, i)];
      F[L.vel(n, i)] = m * yp[L.vel(n, i)];
    }
  }
  double T0 = 0.0;
  for (int s = 0; s < L.segments(); ++s) {
    const double l = rest_length(y, s);
    if (!(l > 0.0)) return 1;
    const SegmentKinematics k = kinematics(y, s);
    if (!(k.length > kMinLengthFraction * l)) return 1;
    const bool taut = ds.segment[static_cast<size_t>(s)] == SegmentMode::Taut;
    const double T = taut ? tethersim::kelvin_force(k, kelvin_coefficients(EA_, sigma_, l)) : 0.0;
    if (s == 0) {
      T0 = T;
      if (node_free(0) && model_.platform.thrust != 0.0)
        for (int i = 0; i < 3; ++i) F[L.vel(0, i)] += model_.platform.thrust * k.e[i];
    }
    if (!taut) continue;
    for (int i = 0; i < 3; ++i) {
      if (node_free(s)) F[L.vel(s, i)] -= T * k.e[i];
      F[L.vel(s + 1, i)] += T * k.e[i];
    }
  }
  const double omega = y[L.drum_rate()];
  const double Ia = y[L.current()];
  F[L.drum_angle()] = yp[L.drum_angle()] - omega;
  if (ds.drum_locked) {
    F[L.drum_rate()] = dr.inertia * yp[L.drum_rate()];
  } else {
    const double S = std::tanh(omega / dr.coulomb_smoothing);
    F[L.drum_rate()] = dr.inertia * yp[L.drum_rate()] + dr.viscous_friction * omega -
                       mo.efficiency * mo.reduction * mo.torque_constant * Ia +
                       (dr.coulomb_torque + dr.radius * dr.roller_friction) * S + dr.radius * T0;
  }
  const double U = motor_voltage(t, y, ds);
  F[L.current()] = mo.inductance * yp[L.current()] - U + mo.reduction * mo.torque_constant * omega +
                   mo.resistance * Ia;
  return 0;
}

int Plant::jacobian(double /*t*/, double cj, const double* y, const double* /*yp*/, const DiscreteState& ds,
                    double* J) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  const MotorParams& mo = model_.motor;
  std::fill(J, J + pattern_.nnz(), 0.0);
  for (int n = 0; n < L.nodes(); ++n) {
    const NodeSlots& ns = node_slots_[static_cast<size_t>(n)];
    const double m = node_free(n) ? node_mass_[static_cast<size_t>(n)] : 1.0;
    for (int i = 0; i < 3; ++i) {
      J[ns.pp[i]] += cj;
      J[ns.pv[i]] -= 1.0;
      J[ns.vv[i]] += cj * m;
    }
  }
  const bool drum_free = !ds.drum_locked;
  for (int s = 0; s < L.segments(); ++s) {
    const SegmentSlots& ss = seg_slots_[static_cast<size_t>(s)];
    const double l = rest_length(y, s);
    if (!(l > 0.0)) return 1;
    const SegmentKinematics k = kinematics(y, s);
    if (!(k.length > kMinLengthFraction * l)) return 1;
    const bool free_row[2] = {node_free(s), node_free(s + 1)};
    if (s == 0 && free_row[0] && model_.platform.thrust != 0.0) {
      // d(F e)/dd = F (I - e e^T)/|d|, d = r_1 - r_0; the residual carries +F e.
      const Mat3 P = model_.platform.thrust * (Mat3::Identity() - k.e * k.e.transpose()) / k.length;
      for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) {
          J[ss.block[0][0][3 * j + i]] -= P(i, j);
          J[ss.block[0][1][3 * j + i]] += P(i, j);
        }
    }
    if (ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
    const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
    const double T = tethersim::kelvin_force(k, kc);
    const SegmentForceJacobian fj = segment_force_jacobian(k, kc, l, T);
    // Residual rows: node a carries -f, node b carries +f; d = r_b - r_a, w = v_b - v_a.
    const double row_sign[2] = {-1.0, 1.0};
    const double col_sign[2] = {-1.0, 1.0};  // d/dr_a = -d/dd, d/dr_b = +d/dd
    for (int r = 0; r < 2; ++r) {
      if (!free_row[r]) continue;
      for (int c = 0; c < 2; ++c) {
        const double sgn = row_sign[r] * col_sign[c];
        for (int j = 0; j < 3; ++j)
          for (int i = 0; i < 3; ++i) {
            J[ss.block[r][c][3 * j + i]] += sgn * fj.df_dd(i, j);
            J[ss.block[r][2 + c][3 * j + i]] += sgn * fj.df_dw(i, j);
          }
      }
      if (s == 0) {
        // l_0 = L0 - phi R - sum(others), dl_0/dt = -R omega.
        for (int i = 0; i < 3; ++i) {
          J[ss.drum_col[r][0][i]] += row_sign[r] * fj.df_dl[i] * (-dr.radius);
          J[ss.drum_col[r][1][i]] += row_sign[r] * fj.df_dldot[i] * (-dr.radius);
        }
      }
    }
    if (s == 0 && drum_free) {
      for (int c = 0; c < 2; ++c)
        for (int j = 0; j < 3; ++j) {
          J[ss.drum_row[c][j]] += dr.radius * col_sign[c] * fj.dT_dd[j];
          J[ss.drum_row[2 + c][j]] += dr.radius * col_sign[c] * fj.dT_dw[j];
        }
      J[slot_omega_phi_] += dr.radius * fj.dT_dl * (-dr.radius);
      J[slot_omega_omega_] += dr.radius * fj.dT_dldot * (-dr.radius);
    }
  }
  J[slot_phi_phi_] += cj;
  J[slot_phi_omega_] -= 1.0;
  if (drum_free) {
    const double omega = y[L.drum_rate()];
    const double S = std::tanh(omega / dr.coulomb_smoothing);
    J[slot_omega_omega_] += cj * dr.inertia + dr.viscous_friction +
                            (dr.coulomb_torque + dr.radius * dr.roller_friction) * (1.0 - S * S) /
                                dr.coulomb_smoothing;
    J[slot_omega_I_] -= mo.efficiency * mo.reduction * mo.torque_constant;
  } else {
    J[slot_omega_omega_] += cj * dr.inertia;
  }
  J[slot_I_I_] += cj * mo.inductance + mo.resistance;
  J[slot_I_omega_] += mo.reduction * mo.torque_constant;
  return 0;
}

void Plant::roots(double /*t*/, const double* y, const DiscreteState& ds, double* g) const {
  const int N = layout_.segments();
  const double Tf = model_.tether.fracture_tension;
  for (int s = 0; s < N; ++s) {
    const SegmentMode mode = ds.segment[static_cast<size_t>(s)];
    if (mode == SegmentMode::Broken) {
      g[s] = g[N + s] = g[2 * N + s] = 1.0;
      continue;
    }
    const double l = rest_length(y, s);
    const SegmentKinematics k = kinematics(y, s);
    const double h = tethersim::kelvin_force(k, kelvin_coefficients(EA_, sigma_, l));
    g[s] = k.delta;
    g[N + s] = h;
    g[2 * N + s] = mode == SegmentMode::Taut ? Tf - h : Tf;
  }
  g[3 * N] = separation(y) - model_.platform.contact_distance;
  g[3 * N + 1] = ds.drum_locked ? 1.0 : y[layout_.drum_angle()] * model_.drum.radius;
  g[3 * N + 2] = rest_length(y, 0) - min_rest_length_;
}

}  // namespace tethersim
