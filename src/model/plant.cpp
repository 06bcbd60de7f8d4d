#include "tethersim/model/plant.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "tethersim/control/controller.hpp"
#include "tethersim/control/sensors.hpp"

namespace tethersim {
namespace {

/// A segment shorter than this fraction of its rest length has no direction:
/// the residual reports a recoverable error so IDA retries a smaller step.
constexpr double kMinLengthFraction = 1e-9;
/// Relative elongation below which a segment counts as exactly at rest length
/// when deciding its initial mode.
constexpr double kAtRestFraction = 1e-12;
/// Rounding of a chord length, in units of the larger node coordinate: the
/// difference of two coordinates and the norm of three such differences.
constexpr double kChordRoundingUlps = 8.0;
/// Below this separation (fraction of the initial deployed length) the line
/// between the bodies has no reliable direction; the initial one is used.
constexpr double kDirectionFraction = 1e-6;
/// With one segment left, it may be reeled in down to this fraction of the
/// nominal segment length before the run stops (no bead is left to absorb).
constexpr double kReelInLimitFraction = 1e-3;
/// Hysteresis of the mode switches, as a fraction of the fracture tension
/// (tension switches) or of the voltage limit: a taut segment goes slack at a
/// Kelvin force of -eps and a slack one re-tensions at +eps; a saturated
/// voltage command leaves the limit at U_max - eps. 1e-9 of 2041 N is 2 uN:
/// far below anything measured.
constexpr double kModeHysteresis = 1e-9;

}  // namespace

Plant::Plant(const Model& model, int active_segments, double segment_length)
    : model_(model),
      layout_(active_segments > 0 ? active_segments : model.tether.segments,
              StateLayout(model).controller_states()) {
  const TetherParams& tp = model_.tether;
  const int N = layout_.segments();
  EA_ = tp.EA();
  sigma_ = tp.sigma();
  orbit_n_ = model_.orbit.n();
  massive_ = tp.segments > 1;
  mu_ = massive_ ? tp.linear_density() : 0.0;
  fixed_rest_length_ = std::isnan(segment_length) ? tp.deployed_length / tp.segments : segment_length;
  min_rest_length_ = kReelInLimitFraction * fixed_rest_length_;
  const Vec3 d = model_.platform.position - model_.target.position;
  line_of_sight_ = d / d.norm();

  // Root functions: a mode and a rupture root per segment (g[s], g[N + s]),
  // then the scalar ones, each written through scalar_root_.
  for (int s = 0; s < N; ++s) roots_.push_back({RootKind::SegmentMode, s});
  for (int s = 0; s < N; ++s) roots_.push_back({RootKind::SegmentRupture, s});
  scalar_root_.fill(-1);
  for (RootKind k : {RootKind::Collision, RootKind::TetherEnd, RootKind::ReelInLimit, RootKind::SegmentSplit,
                     RootKind::SegmentMerge, RootKind::ClosestApproach})
    add_scalar_root(k);
  continuous_control_ = model_.controller.enabled && model_.controller.sample_rate_hz == 0.0;
  has_filter_ = continuous_control_ && model_.controller.kd > 0.0;
  if (continuous_control_ && std::isfinite(model_.motor.voltage_limit)) {
    add_scalar_root(RootKind::VoltageHigh);
    add_scalar_root(RootKind::VoltageLow);
  }
  build_pattern();
}

void Plant::add_scalar_root(RootKind k) {
  scalar_root_[static_cast<size_t>(k)] = static_cast<int>(roots_.size());
  roots_.push_back({k, -1});
}

void Plant::build_pattern() {
  pattern_ = SparsePattern(layout_.size());
  add_chain_entries();
  add_drum_motor_entries();
  if (continuous_control_) add_controller_entries();
  pattern_.finalize();
  if (continuous_control_) find_controller_slots();
  find_node_slots();
  find_segment_slots();
  find_drum_motor_slots();
}

void Plant::add_chain_entries() {
  const StateLayout& L = layout_;
  const int phi = L.drum_angle(), om = L.drum_rate();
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
}

void Plant::add_drum_motor_entries() {
  const int phi = layout_.drum_angle(), om = layout_.drum_rate(), I = layout_.current();
  pattern_.add(phi, phi);
  pattern_.add(phi, om);
  pattern_.add(om, om);
  pattern_.add(om, phi);
  pattern_.add(om, I);
  pattern_.add(I, I);
  pattern_.add(I, om);
}

void Plant::add_controller_entries() {
  const StateLayout& L = layout_;
  // The tension error depends on the first segment (nodes 0, 1, phi, omega)
  // and on delta v (platform and target); the PID on its own states.
  const int nodes[3] = {0, 1, L.target_node()};
  for (int n : nodes)
    for (int i = 0; i < 3; ++i) {
      ctrl_cols_.push_back(L.pos(n, i));
      ctrl_cols_.push_back(L.vel(n, i));
    }
  ctrl_cols_.push_back(L.drum_angle());
  ctrl_cols_.push_back(L.drum_rate());
  for (int k = 0; k < L.controller_states(); ++k) ctrl_cols_.push_back(L.controller(k));
  for (int r = 0; r < 1 + L.controller_states(); ++r) {
    const int row = r == 0 ? L.current() : L.controller(r - 1);
    for (int col : ctrl_cols_) pattern_.add(row, col);
  }
}

void Plant::find_controller_slots() {
  const StateLayout& L = layout_;
  ctrl_slots_.resize(static_cast<size_t>(1 + L.controller_states()));
  for (int r = 0; r < 1 + L.controller_states(); ++r) {
    const int row = r == 0 ? L.current() : L.controller(r - 1);
    for (int col : ctrl_cols_) ctrl_slots_[static_cast<size_t>(r)].push_back(pattern_.slot(row, col));
  }
}

void Plant::find_node_slots() {
  const StateLayout& L = layout_;
  node_slots_.resize(static_cast<size_t>(L.nodes()));
  for (int n = 0; n < L.nodes(); ++n)
    for (int i = 0; i < 3; ++i) {
      node_slots_[static_cast<size_t>(n)].pp[i] = pattern_.slot(L.pos(n, i), L.pos(n, i));
      node_slots_[static_cast<size_t>(n)].pv[i] = pattern_.slot(L.pos(n, i), L.vel(n, i));
      node_slots_[static_cast<size_t>(n)].vv[i] = pattern_.slot(L.vel(n, i), L.vel(n, i));
    }
  for (int n = 0; n < L.nodes(); ++n) {
    // Every node is in a segment, whose (vel, pos) and (vel, vel) blocks are full.
    int* h = node_slots_[static_cast<size_t>(n)].hill;
    h[0] = pattern_.slot(L.vel(n, 0), L.pos(n, 0));
    h[1] = pattern_.slot(L.vel(n, 0), L.vel(n, 1));
    h[2] = pattern_.slot(L.vel(n, 1), L.vel(n, 0));
    h[3] = pattern_.slot(L.vel(n, 2), L.pos(n, 2));
  }
}

void Plant::find_segment_slots() {
  const StateLayout& L = layout_;
  const int phi = L.drum_angle(), om = L.drum_rate();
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
}

void Plant::find_drum_motor_slots() {
  const int phi = layout_.drum_angle(), om = layout_.drum_rate(), I = layout_.current();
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
  if (L.segments() != model_.tether.segments)
    throw std::logic_error("Plant::initial_state: only for the case's own topology");
  y.assign(static_cast<size_t>(L.size()), 0.0);
  yp.assign(static_cast<size_t>(L.size()), 0.0);
  const int N = L.segments();
  for (int n = 0; n <= N; ++n) {
    const double f = static_cast<double>(n) / N;
    const Vec3 r = (1.0 - f) * model_.platform.position + f * model_.target.position;
    Vec3 v = (1.0 - f) * model_.platform.velocity + f * model_.target.velocity;
    if (model_.tether.beads_start_at_rest && n > 0 && n < N) v.setZero();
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
  if (continuous_control_) {
    // Integral starts at zero; the derivative filter starts at the error so
    // there is no derivative kick at t = 0.
    if (has_filter_) y[static_cast<size_t>(L.controller(1))] = control_error(y.data(), ds);
    ds.voltage_mode = voltage_mode_from_state(y.data(), ds);
  }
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
  // At rest length within the rounding of the chord: |r_b - r_a| is a
  // difference of coordinates up to the bodies' distance from the origin
  // (150 m: 7e-14 m), which at N = 20000 (7.5 mm segments) is 1e-11 of l.
  const double chord_rounding = kChordRoundingUlps * std::numeric_limits<double>::epsilon() *
                                (node_pos(y, s).lpNorm<Eigen::Infinity>() + node_pos(y, s + 1).lpNorm<Eigen::Infinity>());
  if (std::abs(k.delta) <= std::max(kAtRestFraction * l, chord_rounding) && k.delta_dot > 0.0)
    return SegmentMode::Taut;
  return SegmentMode::Slack;
}

double Plant::motor_voltage(double /*t*/, const double* y, const DiscreteState& ds) const {
  if (!model_.controller.enabled) return 0.0;  // terminals shorted
  if (!continuous_control_) return ds.held_voltage;
  if (ds.voltage_mode != 0) return ds.voltage_mode * model_.motor.voltage_limit;
  return voltage_command(y, ds);
}

double Plant::tension_reference(const double* y, const DiscreteState& ds) const {
  if (!model_.controller.enabled) return std::numeric_limits<double>::quiet_NaN();
  if (!continuous_control_) return ds.held_reference;
  return tethersim::tension_reference(model_, delta_v(y));
}

double Plant::measured_tension(const double* y, const DiscreteState& ds) const {
  if (sampled_control()) return ds.held_tension;
  // Inside the taut mode the Kelvin force is used unclamped, as in the residual.
  const double T = ds.segment[0] == SegmentMode::Taut ? kelvin_force(y, 0) : 0.0;
  return tethersim::measured_tension(model_.sensors, T, 0.0);
}

double Plant::control_error(const double* y, const DiscreteState& ds) const {
  return tethersim::tension_reference(model_, delta_v(y)) - measured_tension(y, ds);
}

double Plant::voltage_command(const double* y, const DiscreteState& ds) const {
  const ControllerParams& c = model_.controller;
  const StateLayout& L = layout_;
  const double e = control_error(y, ds);
  double u = c.kp * e + c.ki * y[L.controller(0)];
  if (has_filter_) u += c.kd * (e - y[L.controller(1)]) / c.derivative_filter;
  return u;
}

int Plant::voltage_mode_from_state(const double* y, const DiscreteState& ds) const {
  const double u = voltage_command(y, ds), lim = model_.motor.voltage_limit;
  return u > lim ? 1 : (u < -lim ? -1 : 0);
}

double Plant::node_mass(const double* y, int n) const {
  const int N = layout_.segments();
  if (!massive_) return n == 0 ? model_.platform.mass : (n == N ? model_.target.mass : 0.0);
  const double l0 = rest_length(y, 0), l = fixed_rest_length_;
  double m = 0.0;
  if (n == 0) m = model_.platform.mass + mu_ * y[layout_.drum_angle()] * model_.drum.radius;  // + wound tether
  if (n == N) m = model_.target.mass;
  // Half of each adjacent segment.
  if (n > 0) m += 0.5 * mu_ * (n == 1 ? l0 : l);
  if (n < N) m += 0.5 * mu_ * (n == 0 ? l0 : l);
  return m;
}

double Plant::node_mass_rate_phi(int n) const {
  // m_0 = m1 + mu phi R + mu l0/2, m_1 = mu (l0 + l)/2 (or m2 + mu l0/2), l0 = L0 - phi R - (N-1) l.
  if (!massive_) return 0.0;
  const double R = model_.drum.radius;
  if (n == 0) return 0.5 * mu_ * R;
  if (n == 1) return -0.5 * mu_ * R;
  return 0.0;
}

double Plant::total_mass(const double* y) const {
  double m = 0.0;
  for (int n = 0; n < layout_.nodes(); ++n) m += node_mass(y, n);
  return m;
}

Vec3 Plant::total_momentum(const double* y) const {
  Vec3 p = Vec3::Zero();
  for (int n = 0; n < layout_.nodes(); ++n) p += node_mass(y, n) * node_vel(y, n);
  return p;
}

double Plant::platform_total_mass(const double* y) const { return node_mass(y, 0); }

Vec3 Plant::orbit_acceleration(const Vec3& r, const Vec3& v) const {
  const double w = orbit_n_;
  return Vec3(2.0 * w * v[1] + 3.0 * w * w * r[0], -2.0 * w * v[0], -w * w * r[2]);
}

double Plant::jacobi_integral(const double* y, const DiscreteState& ds) const {
  const double w2 = orbit_n_ * orbit_n_;
  double E = 0.0;
  for (int n = 0; n < layout_.nodes(); ++n) {
    if (!node_free(n)) continue;
    const double m = node_mass(y, n);
    const Vec3 r = node_pos(y, n), v = node_vel(y, n);
    E += 0.5 * m * v.squaredNorm() + 0.5 * m * w2 * (r[2] * r[2] - 3.0 * r[0] * r[0]);
  }
  for (int s = 0; s < layout_.segments(); ++s) {
    if (ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
    const double l = rest_length(y, s);
    const double d = kinematics(y, s).length - l;
    E += 0.5 * EA_ / l * d * d;
  }
  const double om = y[layout_.drum_rate()];
  return E + 0.5 * model_.drum.inertia * om * om;
}

double Plant::distance(const double* y) const {
  return (node_pos(y, 0) - node_pos(y, layout_.target_node())).norm();
}

double Plant::collision_function(const double* y) const {
  const double c = model_.platform.contact_distance;
  if (c > 0.0) return distance(y) - c;
  // Point bodies meet only by passing through each other: the root is the
  // crossing of the plane normal to the initial line of sight, and in_contact
  // says whether they met there or passed at a distance.
  return (node_pos(y, 0) - node_pos(y, layout_.target_node())).dot(line_of_sight_);
}

bool Plant::in_contact(const double* y) const {
  if (model_.platform.contact_distance > 0.0) return true;  // the root is |d| = c itself
  return distance(y) <= kDirectionFraction * model_.tether.deployed_length;
}

double Plant::delta_v(const double* y) const {
  const Vec3 d = node_pos(y, 0) - node_pos(y, layout_.target_node());
  const double n = d.norm();
  // At contact the direction is undefined: fall back to the initial line of sight.
  const Vec3 u = n > kDirectionFraction * model_.tether.deployed_length ? Vec3(d / n) : line_of_sight_;
  return (node_vel(y, 0) - node_vel(y, layout_.target_node())).dot(u);
}

void Plant::consistent_derivatives(double t, const double* y, const DiscreteState& ds, double* yp) const {
  const StateLayout& L = layout_;
  const int n = L.size();
  std::fill(yp, yp + n, 0.0);
  std::vector<double> F(static_cast<size_t>(n));
  if (residual(t, y, yp, ds, F.data()) != 0)
    throw std::runtime_error("consistent_derivatives: the state is outside the model's domain");
  for (int k = 0; k < n; ++k) yp[k] = -F[static_cast<size_t>(k)];
  for (int nd = 0; nd < L.nodes(); ++nd) {
    const double m = node_free(nd) ? node_mass(y, nd) : 1.0;
    for (int i = 0; i < 3; ++i) yp[L.vel(nd, i)] /= m;
  }
  yp[L.drum_rate()] /= model_.drum.inertia;
  yp[L.current()] /= model_.motor.inductance;
}

void Plant::node_rows(const double* y, const double* yp, double* F) const {
  const StateLayout& L = layout_;
  for (int n = 0; n < L.nodes(); ++n) {
    const double m = node_free(n) ? node_mass(y, n) : 1.0;
    for (int i = 0; i < 3; ++i) {
      F[L.pos(n, i)] = yp[L.pos(n, i)] - y[L.vel(n, i)];
      F[L.vel(n, i)] = m * yp[L.vel(n, i)];
    }
    if (orbit_n_ > 0.0 && node_free(n)) {
      const Vec3 a = orbit_acceleration(node_pos(y, n), node_vel(y, n));
      for (int i = 0; i < 3; ++i) F[L.vel(n, i)] -= m * a[i];
    }
  }
  if (massive_) {
    // Mass flux through the drum: paying out moves mass mu dl0/dt from the
    // platform's wound tether into segment 0, half of which node 1 accretes.
    // That material leaves the drum at the platform's velocity, so node 1
    // feels X_1 = (mu/2) dl0/dt (v_0 - v_1); the platform loses mass at its
    // own velocity and feels nothing. Total momentum is exact (tested).
    const double mdot1 = 0.5 * mu_ * rest_length_rate(y, 0);
    for (int i = 0; i < 3; ++i) F[L.vel(1, i)] -= mdot1 * (y[L.vel(0, i)] - y[L.vel(1, i)]);
  }
}

int Plant::segment_forces(const double* y, const DiscreteState& ds, double* F, double& T0) const {
  const StateLayout& L = layout_;
  T0 = 0.0;
  for (int s = 0; s < L.segments(); ++s) {
    const double l = rest_length(y, s);
    if (!(l > 0.0)) return 1;
    const SegmentKinematics k = kinematics(y, s);
    const bool taut = ds.segment[static_cast<size_t>(s)] == SegmentMode::Taut;
    const bool thrust_here = s == 0 && node_free(0) && model_.platform.thrust != 0.0;
    // Only a segment that carries a force needs a direction: a slack one may
    // pass through zero length (two beads of a slack stretch crossing).
    if ((taut || thrust_here) && !(k.length > kMinLengthFraction * l)) return 1;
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
  return 0;
}

void Plant::drum_motor_rows(double t, const double* y, const double* yp, const DiscreteState& ds, double T0,
                            double* F) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  const MotorParams& mo = model_.motor;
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
  if (continuous_control_) {
    const ControllerParams& c = model_.controller;
    const double e = control_error(y, ds);
    double dz = e;
    if (c.anti_windup && c.ki > 0.0) dz += (U - voltage_command(y, ds)) / (c.ki * c.tracking_time());
    F[L.controller(0)] = yp[L.controller(0)] - dz;
    if (has_filter_) F[L.controller(1)] = yp[L.controller(1)] - (e - y[L.controller(1)]) / c.derivative_filter;
  }
}

int Plant::residual(double t, const double* y, const double* yp, const DiscreteState& ds, double* F) const {
  // The bodies' and beads' rows first, then the tether's forces added into
  // them, then the drum, motor and controller rows (which take the first
  // segment's tension): the order of every sum is the one of the equations.
  node_rows(y, yp, F);
  double T0 = 0.0;
  if (segment_forces(y, ds, F, T0) != 0) return 1;
  drum_motor_rows(t, y, yp, ds, T0, F);
  return 0;
}

void Plant::node_jacobian(double cj, const double* y, const double* yp, double* J) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  for (int n = 0; n < L.nodes(); ++n) {
    const NodeSlots& ns = node_slots_[static_cast<size_t>(n)];
    const double m = node_free(n) ? node_mass(y, n) : 1.0;
    for (int i = 0; i < 3; ++i) {
      J[ns.pp[i]] += cj;
      J[ns.pv[i]] -= 1.0;
      J[ns.vv[i]] += cj * m;
    }
    if (orbit_n_ > 0.0 && node_free(n)) {
      // -m_n a(r_n, v_n), and the phi-dependence of m_n (wound and paid-out tether).
      const double w = orbit_n_, mw = m * w;
      J[ns.hill[0]] -= 3.0 * mw * w;
      J[ns.hill[1]] -= 2.0 * mw;
      J[ns.hill[2]] += 2.0 * mw;
      J[ns.hill[3]] += mw * w;
      if (massive_ && n <= 1) {
        const Vec3 a = orbit_acceleration(node_pos(y, n), node_vel(y, n));
        for (int i = 0; i < 3; ++i) J[seg_slots_[0].drum_col[n][0][i]] -= node_mass_rate_phi(n) * a[i];
      }
    }
  }
  if (massive_) {
    const SegmentSlots& s0 = seg_slots_[0];
    const double R = dr.radius;
    const double mdot1 = 0.5 * mu_ * rest_length_rate(y, 0);
    for (int i = 0; i < 3; ++i) {
      // d(m_n(phi) v_n')/dphi for n = 0, 1
      if (node_free(0)) J[s0.drum_col[0][0][i]] += node_mass_rate_phi(0) * yp[L.vel(0, i)];
      J[s0.drum_col[1][0][i]] += node_mass_rate_phi(1) * yp[L.vel(1, i)];
      // -X_1 = -mdot1 (v_0 - v_1), mdot1 = -(mu/2) R omega
      J[s0.drum_col[1][1][i]] += 0.5 * mu_ * R * (y[L.vel(0, i)] - y[L.vel(1, i)]);
      J[s0.block[1][2][4 * i]] -= mdot1;  // d/dv_0, diagonal of the 3x3 block
      J[s0.block[1][3][4 * i]] += mdot1;  // d/dv_1
    }
  }
}

int Plant::segment_jacobian(const double* y, const DiscreteState& ds, double* J, TensionGradient& g0) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  for (int s = 0; s < L.segments(); ++s) {
    const SegmentSlots& ss = seg_slots_[static_cast<size_t>(s)];
    const double l = rest_length(y, s);
    if (!(l > 0.0)) return 1;
    const SegmentKinematics k = kinematics(y, s);
    const bool free_row[2] = {node_free(s), node_free(s + 1)};
    const bool taut = ds.segment[static_cast<size_t>(s)] == SegmentMode::Taut;
    const bool thrust_here = s == 0 && free_row[0] && model_.platform.thrust != 0.0;
    if ((taut || thrust_here) && !(k.length > kMinLengthFraction * l)) return 1;
    if (thrust_here) thrust_jacobian(ss, k, J);
    if (!taut) continue;
    const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
    const double T = tethersim::kelvin_force(k, kc);
    const SegmentForceJacobian fj = segment_force_jacobian(k, kc, l, T);
    if (s == 0) {
      g0.dd = fj.dT_dd;
      g0.dw = fj.dT_dw;
      g0.dphi = fj.dT_dl * (-dr.radius);
      g0.domega = fj.dT_dldot * (-dr.radius);
    }
    kelvin_jacobian(s, fj, free_row, !ds.drum_locked, J);
  }
  return 0;
}

void Plant::thrust_jacobian(const SegmentSlots& ss, const SegmentKinematics& k, double* J) const {
  // d(F e)/dd = F (I - e e^T)/|d|, d = r_1 - r_0.
  const Mat3 P = model_.platform.thrust * (Mat3::Identity() - k.e * k.e.transpose()) / k.length;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) {
      J[ss.block[0][0][3 * j + i]] -= P(i, j);
      J[ss.block[0][1][3 * j + i]] += P(i, j);
    }
}

void Plant::kelvin_jacobian(int s, const SegmentForceJacobian& fj, const bool free_row[2], bool drum_free,
                            double* J) const {
  const SegmentSlots& ss = seg_slots_[static_cast<size_t>(s)];
  const double R = model_.drum.radius;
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
        J[ss.drum_col[r][0][i]] += row_sign[r] * fj.df_dl[i] * (-R);
        J[ss.drum_col[r][1][i]] += row_sign[r] * fj.df_dldot[i] * (-R);
      }
    }
  }
  if (s == 0 && drum_free) {
    for (int c = 0; c < 2; ++c)
      for (int j = 0; j < 3; ++j) {
        J[ss.drum_row[c][j]] += R * col_sign[c] * fj.dT_dd[j];
        J[ss.drum_row[2 + c][j]] += R * col_sign[c] * fj.dT_dw[j];
      }
    J[slot_omega_phi_] += R * fj.dT_dl * (-R);
    J[slot_omega_omega_] += R * fj.dT_dldot * (-R);
  }
}

void Plant::drum_motor_jacobian(double cj, const double* y, const DiscreteState& ds, double* J) const {
  const StateLayout& L = layout_;
  const DrumParams& dr = model_.drum;
  const MotorParams& mo = model_.motor;
  const bool drum_free = !ds.drum_locked;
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
}

int Plant::jacobian(double /*t*/, double cj, const double* y, const double* yp, const DiscreteState& ds,
                    double* J) const {
  // In the residual's order: the nodes' rows, the segments' blocks (which
  // give the first segment's tension gradient), the drum and motor, the PID.
  std::fill(J, J + pattern_.nnz(), 0.0);
  node_jacobian(cj, y, yp, J);
  TensionGradient g0;
  if (segment_jacobian(y, ds, J, g0) != 0) return 1;
  drum_motor_jacobian(cj, y, ds, J);
  if (continuous_control_) controller_jacobian(cj, y, ds, g0.dd, g0.dw, g0.dphi, g0.domega, J);
  return 0;
}

void Plant::controller_jacobian(double cj, const double* y, const DiscreteState& ds,
                                const Eigen::RowVector3d& dT0_dd, const Eigen::RowVector3d& dT0_dw,
                                double dT0_dphi, double dT0_domega, double* J) const {
  const StateLayout& L = layout_;
  const ControllerParams& c = model_.controller;
  const int ncols = static_cast<int>(ctrl_cols_.size());
  // de/dy over ctrl_cols_ (order: node 0, node 1, target; each pos x,vel x,pos y,...; then phi, omega, states).
  std::array<double, 22> ge{};
  auto at = [&](int node_slot, int i, bool vel) -> double& {
    return ge[static_cast<size_t>(6 * node_slot + 2 * i + (vel ? 1 : 0))];
  };
  // e = K_Tp delta_v - T_0 (the sensor's bias is a constant).
  for (int i = 0; i < 3; ++i) {
    at(0, i, false) += dT0_dd[i];   // d = r_1 - r_0
    at(1, i, false) -= dT0_dd[i];
    at(0, i, true) += dT0_dw[i];
    at(1, i, true) -= dT0_dw[i];
  }
  ge[18] -= dT0_dphi;
  ge[19] -= dT0_domega;
  const Vec3 d = node_pos(y, 0) - node_pos(y, L.target_node());
  const double n = d.norm();
  const double K = c.outer_gain;
  if (n > kDirectionFraction * model_.tether.deployed_length) {
    const Vec3 u = d / n;
    const Vec3 w = node_vel(y, 0) - node_vel(y, L.target_node());
    const Vec3 dr = (w - u * u.dot(w)) / n;  // d(w.u)/dr_0
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) += K * u[i];
      at(2, i, true) -= K * u[i];
      at(0, i, false) += K * dr[i];
      at(2, i, false) -= K * dr[i];
    }
  } else {
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) += K * line_of_sight_[i];
      at(2, i, true) -= K * line_of_sight_[i];
    }
  }
  // dU_cmd/dy
  const double kd_tau = has_filter_ ? c.kd / c.derivative_filter : 0.0;
  std::array<double, 22> gu{};
  for (int k = 0; k < ncols; ++k) gu[static_cast<size_t>(k)] = (c.kp + kd_tau) * ge[static_cast<size_t>(k)];
  gu[20] += c.ki;
  if (has_filter_) gu[21] -= kd_tau;
  const bool linear = ds.voltage_mode == 0;
  const bool aw = c.anti_windup && c.ki > 0.0;
  const double aw_gain = aw ? 1.0 / (c.ki * c.tracking_time()) : 0.0;
  const auto& sI = ctrl_slots_[0];
  const auto& sz = ctrl_slots_[1];
  for (int k = 0; k < ncols; ++k) {
    const double dU = linear ? gu[static_cast<size_t>(k)] : 0.0;
    J[sI[static_cast<size_t>(k)]] -= dU;
    // z row: z' - e - aw (U - U_cmd)
    J[sz[static_cast<size_t>(k)]] -= ge[static_cast<size_t>(k)] + aw_gain * (dU - gu[static_cast<size_t>(k)]);
    if (has_filter_) J[ctrl_slots_[2][static_cast<size_t>(k)]] -= ge[static_cast<size_t>(k)] / c.derivative_filter;
  }
  J[sz[20]] += cj;
  if (has_filter_) J[ctrl_slots_[2][21]] += cj + 1.0 / c.derivative_filter;
}

std::pair<double, double> Plant::segment_switch_function(const double* y, const double* yp, const DiscreteState& ds,
                                                        int s) const {
  const SegmentMode mode = ds.segment[static_cast<size_t>(s)];
  if (mode == SegmentMode::Broken) return {1.0, 0.0};
  const double epsT = kModeHysteresis * model_.tether.fracture_tension;
  const double l = rest_length(y, s), ldot = rest_length_rate(y, s);
  const double lddot = s == 0 ? -model_.drum.radius * yp[layout_.drum_rate()] : 0.0;
  const SegmentKinematics k = kinematics(y, s);
  const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
  if (!(k.length > kMinLengthFraction * l)) {
    // Two beads of a slack stretch on top of each other (a pile paid out
    // faster than it is pulled away): delta'' has no value. Such a segment is
    // a whole rest length from taut; no switch is predicted.
    const double h = tethersim::kelvin_force(k, kc);
    return {mode == SegmentMode::Taut ? h + epsT : epsT - std::min(kc.k * k.delta, h), 0.0};
  }
  const Vec3 a = Eigen::Map<const Vec3>(yp + layout_.vel(s + 1)) - Eigen::Map<const Vec3>(yp + layout_.vel(s));
  // delta'' = e.(a_b - a_a) + (|w|^2 - (e.w)^2)/|d| - l''
  const double ew = k.e.dot(k.w);
  const double delta_ddot = k.e.dot(a) + (k.w.squaredNorm() - ew * ew) / k.length - lddot;
  // k and c scale as 1/l: k' = -k l'/l, c' = -c l'/l.
  const double kdot = -kc.k * ldot / l, cdot = -kc.c * ldot / l;
  const double h = kc.k * k.delta + kc.c * k.delta_dot;
  const double hdot = kdot * k.delta + kc.k * k.delta_dot + cdot * k.delta_dot + kc.c * delta_ddot;
  if (mode == SegmentMode::Taut) return {h + epsT, hdot};
  const double kd = kc.k * k.delta, kd_dot = kdot * k.delta + kc.k * k.delta_dot;
  return kd < h ? std::make_pair(epsT - kd, -kd_dot) : std::make_pair(epsT - h, -hdot);
}

int Plant::release_beads_for(const double* y) const {
  const double V = rest_length_rate(y, 0);
  const double m = std::ceil(V * kMinReleaseInterval / fixed_rest_length_);
  const int room = kMaxActiveSegments - layout_.segments();
  if (!(m > 1.0)) return 1;  // reel-in, slow pay-out, or NaN
  return static_cast<int>(std::min<double>(m, std::max(room, 1)));
}

void Plant::roots(double /*t*/, const double* y, const DiscreteState& ds, double* g) const {
  const int N = layout_.segments();
  const double Tf = model_.tether.fracture_tension;
  const double epsT = kModeHysteresis * Tf;
  for (int s = 0; s < N; ++s) {
    const SegmentMode mode = ds.segment[static_cast<size_t>(s)];
    if (mode == SegmentMode::Broken) {
      g[s] = g[N + s] = 1.0;
      continue;
    }
    const double l = rest_length(y, s);
    const SegmentKinematics k = kinematics(y, s);
    const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
    const double h = tethersim::kelvin_force(k, kc);
    if (mode == SegmentMode::Taut) {
      // Taut until the Kelvin force reaches zero: with it positive, delta = 0
      // can only be crossed upward (h = c delta_dot there), so h alone decides.
      g[s] = h + epsT;
      g[N + s] = Tf - h;
    } else {
      // Slack until both delta > 0 and the Kelvin force > 0: min(k delta, h) > eps.
      // The band [-eps, eps] also keeps rounding noise on a segment lying at
      // exactly its rest length (k delta ~ 1e-10 N) from switching it.
      g[s] = epsT - std::min(kc.k * k.delta, h);
      g[N + s] = Tf;
    }
  }
  auto set = [&](RootKind k, double v) {
    const int at = scalar_root_[static_cast<size_t>(k)];
    if (at >= 0) g[at] = v;
  };
  set(RootKind::Collision, collision_function(y));
  set(RootKind::TetherEnd, ds.drum_locked ? 1.0 : y[layout_.drum_angle()] * model_.drum.radius);
  const double l0 = rest_length(y, 0), l = fixed_rest_length_;
  // Reel-in stops the run once no bead is left to remove.
  set(RootKind::ReelInLimit, N == 1 ? l0 - min_rest_length_ : 1.0);
  // Node activation at the drum (lumped tether only): segment 0 lives in
  // [l/2, split_length): there it releases ds.release_beads beads; at l/2 it
  // merges with segment 1, whose inner bead is absorbed.
  set(RootKind::SegmentSplit,
      massive_ && N + ds.release_beads <= kMaxActiveSegments ? split_length(ds) - l0 : 1.0);
  set(RootKind::SegmentMerge, massive_ && N > 1 ? l0 - kMergeFactor * l : 1.0);
  // Closest approach of the bodies (d.w rising through 0) with a contact
  // distance: IDA sees |d| - c change sign only between step ends, and a long
  // step of free flight can pass the whole contact interval. This function
  // changes sign there, and IDA's search onto its zero finds |d| - c < 0.
  if (model_.platform.contact_distance > 0.0) {
    const Vec3 d = node_pos(y, 0) - node_pos(y, N), w = node_vel(y, 0) - node_vel(y, N);
    set(RootKind::ClosestApproach, -d.dot(w));
  } else {
    set(RootKind::ClosestApproach, 1.0);
  }
  if (scalar_root_[static_cast<size_t>(RootKind::VoltageHigh)] >= 0) {
    const double u = voltage_command(y, ds), lim = model_.motor.voltage_limit;
    const double epsU = kModeHysteresis * lim;
    // Linear: leave at +-U_max. Saturated: return once U_cmd is eps inside the limit.
    set(RootKind::VoltageHigh, ds.voltage_mode == 0 ? lim - u : (ds.voltage_mode > 0 ? u - lim + epsU : 1.0));
    set(RootKind::VoltageLow, ds.voltage_mode == 0 ? u + lim : (ds.voltage_mode < 0 ? -lim + epsU - u : 1.0));
  }
}

}  // namespace tethersim
