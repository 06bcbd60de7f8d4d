#include "tethersim/model/plant.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "parts.hpp"
#include "tethersim/control/controller.hpp"
#include "tethersim/control/sensors.hpp"

namespace tethersim {
namespace {

/// Relative elongation below which a segment counts as exactly at rest length
/// when deciding its initial mode.
constexpr double kAtRestFraction = 1e-12;
/// Rounding of a chord length, in units of the larger node coordinate: the
/// difference of two coordinates and the norm of three such differences.
constexpr double kChordRoundingUlps = 8.0;
/// With one segment left, it may be reeled in down to this fraction of the
/// nominal segment length before the run stops (no bead is left to absorb).
constexpr double kReelInLimitFraction = 1e-3;
/// Hysteresis of the mode switches, as a fraction of the fracture tension
/// (tension switches) or of the voltage limit: a taut segment goes slack at a
/// Kelvin force of -eps and a slack one re-tensions at +eps at least (see
/// segment_mode_band); a saturated voltage command leaves the limit at U_max -
/// eps. 1e-9 of 2041 N is 2 uN: far below anything measured.
constexpr double kModeHysteresis = 1e-9;

/// A segment's switching threshold in its mode [N]. Taut, it goes slack at a
/// Kelvin force of -kModeHysteresis Tf: a slack, however brief, is found where
/// the force crosses zero. Slack, it re-tensions once k delta and the Kelvin
/// force exceed the larger of that and the force of the stretch the solver
/// resolves (TetherParams::mode_resolution). A band below the integration
/// error lets the error itself re-tension a segment lying near zero force,
/// which then goes slack again: at rtol/atol 1e-5/1e-6 a 3 m segment
/// (k = 1.6e4 N/m) resolves 0.016 N against the 2 uN of the fraction, and
/// toggled every 10 us (docs/benchmarks.md). The same band on the taut side
/// would hide slacks shallower than it (tens of us long, real at rtol 1e-10).
double segment_mode_band(const TetherParams& tether, const KelvinCoefficients& kc, SegmentMode mode) {
  const double floor = kModeHysteresis * tether.fracture_tension;
  return mode == SegmentMode::Taut ? floor : std::max(floor, kc.k * tether.mode_resolution);
}

}  // namespace

Plant::Plant(const Model& model, int active_segments, double segment_length)
    : model_(model),
      layout_(active_segments > 0 ? active_segments : model.tether.segments,
              StateLayout(model).controller_states(), {model.platform.rigid(), model.target.rigid()}) {
  for (int b = 0; b < 2; ++b) {
    const BodyParams& given = b == 0 ? static_cast<const BodyParams&>(model_.platform) : model_.target;
    bodies_[static_cast<size_t>(b)] = given;
    if (!given.rigid()) continue;
    // Integrated in its principal frame: x_case = P x_principal, so R_principal = R_case P.
    const PrincipalFrame f = principal_frame(given.inertia, given.inertia_products);
    frames_[static_cast<size_t>(b)] = f;
    if (f.identity) continue;
    BodyParams& pb = bodies_[static_cast<size_t>(b)];
    pb.inertia = f.moments;
    pb.inertia_products.setZero();
    pb.attitude = quat_product(given.attitude, f.q_axes);
    pb.angular_velocity = f.axes.transpose() * given.angular_velocity;
    pb.attachment = f.axes.transpose() * given.attachment;
  }
  drum_axis_ = frames_[0].identity ? model_.drum.axis : Vec3(frames_[0].axes.transpose() * model_.drum.axis);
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
  if (model_.controller.enabled) law_ = &tethersim::control_law(model_.controller.type);
  if (continuous_control_ && std::isfinite(model_.motor.voltage_limit)) {
    add_scalar_root(RootKind::VoltageHigh);
    add_scalar_root(RootKind::VoltageLow);
  }
  if (layout_.rigid(1) && std::isfinite(model_.target.attachment_angle_limit)) add_scalar_root(RootKind::AttachmentAngle);
  if (model_.drum.stick_slip && !model_.drum.brake) add_scalar_root(RootKind::DrumFriction);
  assembly_ = Assembly(layout_.size());
  parts_ = plant_parts(*this, assembly_);
  assembly_.finalize();
}

Plant::~Plant() = default;
Plant::Plant(Plant&&) noexcept = default;

void Plant::add_scalar_root(RootKind k) {
  scalar_root_[static_cast<size_t>(k)] = static_cast<int>(roots_.size());
  roots_.push_back({k, -1});
}

void Plant::initial_state(std::vector<double>& y, std::vector<double>& yp, DiscreteState& ds) const {
  const StateLayout& L = layout_;
  if (L.segments() != model_.tether.segments)
    throw std::logic_error("Plant::initial_state: only for the case's own topology");
  y.assign(static_cast<size_t>(L.size()), 0.0);
  yp.assign(static_cast<size_t>(L.size()), 0.0);
  const int N = L.segments();
  // The bodies' centres of mass, and the beads evenly between the points
  // where the tether is held (the centres of point-mass bodies).
  const Vec3 ends[2][2] = {{model_.platform.position, model_.platform.velocity},
                           {model_.target.position, model_.target.velocity}};
  Vec3 held[2][2];
  for (int b = 0; b < 2; ++b) {
    held[b][0] = ends[b][0];
    held[b][1] = ends[b][1];
    if (!L.rigid(b)) continue;
    const Quat q = body(b).attitude / body(b).attitude.norm();
    const Vec3& w_rel = body(b).angular_velocity;  // relative to the frame of the simulation
    for (int k = 0; k < 4; ++k) y[static_cast<size_t>(L.attitude(b, k))] = q[k];
    // The state's rate is inertial.
    const Vec3 w = orbit_n_ == 0.0 ? w_rel : Vec3(w_rel + orbit_n_ * rotate_back(q, Vec3::UnitZ()));
    for (int k = 0; k < 3; ++k) y[static_cast<size_t>(L.body_rate(b, k))] = w[k];
    held[b][0] += rotate(q, body(b).attachment);
    held[b][1] += rotate(q, w_rel.cross(body(b).attachment));  // as anchor_vel
  }
  for (int n = 0; n <= N; ++n) {
    const double f = static_cast<double>(n) / N;
    const bool bead = n > 0 && n < N;
    const Vec3 r = bead ? Vec3((1.0 - f) * held[0][0] + f * held[1][0]) : ends[n == 0 ? 0 : 1][0];
    Vec3 v = bead ? Vec3((1.0 - f) * held[0][1] + f * held[1][1]) : ends[n == 0 ? 0 : 1][1];
    if (model_.tether.beads_start_at_rest && bead) v.setZero();
    for (int i = 0; i < 3; ++i) {
      y[static_cast<size_t>(L.pos(n, i))] = r[i];
      y[static_cast<size_t>(L.vel(n, i))] = model_.platform.fixed && n == 0 ? 0.0 : v[i];
    }
  }
  y[static_cast<size_t>(L.drum_angle())] =
      (model_.tether.length_total - model_.tether.deployed_length) / model_.drum.radius;
  y[static_cast<size_t>(L.drum_rate())] = model_.drum.initial_rate;
  ds.segment.assign(static_cast<size_t>(N), SegmentMode::Slack);
  ds.drum_locked = model_.drum.brake;
  for (int s = 0; s < N; ++s) ds.segment[static_cast<size_t>(s)] = mode_from_state(y.data(), s);
  if (model_.drum.stick_slip && !model_.drum.brake) {
    const double w0 = model_.drum.initial_rate;
    if (w0 == 0.0)
      stop_drum(y.data(), ds);  // the current starts at 0: stuck unless the tether's pull exceeds the friction
    else
      ds.drum_slip = w0 > 0.0 ? 1 : -1;
  }
  if (continuous_control_) {
    law_->initial_states(model_, control_signals(y.data(), ds), y.data() + L.controller(0));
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
  return segment_kinematics(anchor_pos(y, s), anchor_pos(y, s + 1), anchor_vel(y, s), anchor_vel(y, s + 1),
                            rest_length(y, s), rest_length_rate(y, s));
}

Vec3 Plant::anchor_pos(const double* y, int n) const {
  const int b = layout_.rigid_body_at(n);
  if (b < 0) return node_pos(y, n);
  return node_pos(y, n) + rotate(body_attitude(y, b), body(b).attachment);
}

Vec3 Plant::relative_rate(const double* y, int b) const {
  if (orbit_n_ == 0.0) return body_rate(y, b);
  return body_rate(y, b) - orbit_n_ * rotate_back(body_attitude(y, b), Vec3::UnitZ());
}

Vec3 Plant::anchor_vel(const double* y, int n) const {
  const int b = layout_.rigid_body_at(n);
  if (b < 0) return node_vel(y, n);
  return node_vel(y, n) + rotate(body_attitude(y, b), relative_rate(y, b).cross(body(b).attachment));
}

Vec3 Plant::anchor_acc(const double* y, const double* yp, int n) const {
  const Vec3 a = Eigen::Map<const Vec3>(yp + layout_.vel(n));
  const int b = layout_.rigid_body_at(n);
  if (b < 0) return a;
  const Vec3& r = body(b).attachment;
  const Quat q = body_attitude(y, b);
  // omega_rel = omega - n R^T z, and d(R^T z)/dt = -omega_rel x R^T z in the body frame.
  const Vec3 w = relative_rate(y, b);
  const Vec3 wd = Eigen::Map<const Vec3>(yp + layout_.body_rate(b)) + orbit_n_ * w.cross(rotate_back(q, Vec3::UnitZ()));
  return a + rotate(q, wd.cross(r) + w.cross(w.cross(r)));
}

Plant::AnchorJacobian Plant::anchor_jacobian(const double* y, int b) const {
  const Quat q = body_attitude(y, b);
  const Vec3& r = body(b).attachment;
  AnchorJacobian j{rotate_jacobian(q, r), rotate_jacobian(q, body_rate(y, b).cross(r)),
                   -rotation_matrix(q) * cross_matrix(r)};
  // In orbit V = v + R (omega x a) - n z x (R a): the frame's rotation.
  if (orbit_n_ != 0.0) j.dV_dq -= orbit_n_ * cross_matrix(Vec3::UnitZ()) * j.dP_dq;
  return j;
}

std::vector<int> Plant::segment_columns(int s) const {
  const StateLayout& L = layout_;
  std::vector<int> c = concat({axes(L.pos(s)), axes(L.pos(s + 1)), axes(L.vel(s)), axes(L.vel(s + 1))});
  for (int n : {s, s + 1})
    if (const int b = L.rigid_body_at(n); b >= 0) {
      const std::vector<int> qw = L.body_columns(b, true);
      c.insert(c.end(), qw.begin(), qw.end());
    }
  if (s == 0) {
    c.push_back(L.drum_angle());
    c.push_back(L.drum_rate());
  }
  return c;
}

Plant::SegmentGradient Plant::segment_gradient(const double* y, int s) const {
  const double l = rest_length(y, s);
  const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
  const SegmentKinematics k = kinematics(y, s);
  const double T = tethersim::kelvin_force(k, kc);
  const SegmentForceJacobian fj = tethersim::segment_force_jacobian(k, kc, l, T);
  // segment_columns(s): 12 node columns, 7 per rigid end, 2 for the drum.
  const int n = 12 + 7 * ((layout_.rigid_body_at(s) >= 0) + (layout_.rigid_body_at(s + 1) >= 0)) + (s == 0 ? 2 : 0);
  SegmentGradient g{Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, n), Eigen::RowVectorXd::Zero(n), T * k.e};
  // d = P_b - P_a, w = V_b - V_a over (r_a, r_b, v_a, v_b).
  for (int end = 0; end < 2; ++end) {
    const double sgn = end == 0 ? -1.0 : 1.0;
    g.df.block<3, 3>(0, 3 * end) = sgn * fj.df_dd;
    g.df.block<3, 3>(0, 6 + 3 * end) = sgn * fj.df_dw;
    g.dT.segment<3>(3 * end) = sgn * fj.dT_dd;
    g.dT.segment<3>(6 + 3 * end) = sgn * fj.dT_dw;
  }
  int c = 12;
  for (int end = 0; end < 2; ++end) {
    const int b = layout_.rigid_body_at(s + end);
    if (b < 0) continue;
    const double sgn = end == 0 ? -1.0 : 1.0;
    const AnchorJacobian aj = anchor_jacobian(y, b);
    g.df.block<3, 4>(0, c) = sgn * (fj.df_dd * aj.dP_dq + fj.df_dw * aj.dV_dq);
    g.df.block<3, 3>(0, c + 4) = sgn * fj.df_dw * aj.dV_dw;
    g.dT.segment<4>(c) = sgn * (fj.dT_dd * aj.dP_dq + fj.dT_dw * aj.dV_dq);
    g.dT.segment<3>(c + 4) = sgn * fj.dT_dw * aj.dV_dw;
    c += 7;
  }
  if (s == 0) {
    // l_0 = L0 - phi R - sum(others), dl_0/dt = -R omega.
    const double R = model_.drum.radius;
    g.df.col(c) = fj.df_dl * (-R);
    g.df.col(c + 1) = fj.df_dldot * (-R);
    g.dT(c) = fj.dT_dl * (-R);
    g.dT(c + 1) = fj.dT_dldot * (-R);
  }
  return g;
}

double Plant::attachment_cosine(const double* y, int b) const {
  const int n = layout_.body_node(b), next = b == 0 ? 1 : n - 1;
  const Vec3 out = rotate(body_attitude(y, b), body(b).attachment);
  const Vec3 t = anchor_pos(y, next) - anchor_pos(y, n);
  const double den = out.norm() * t.norm();
  return den > 0.0 ? out.dot(t) / den : std::numeric_limits<double>::quiet_NaN();
}

double Plant::attachment_angle(const double* y, int b) const {
  const double c = attachment_cosine(y, b);
  return std::isnan(c) ? c : std::acos(std::clamp(c, -1.0, 1.0));
}

double Plant::attachment_limit_function(const double* y, int b) const {
  // A tether of zero length (or a = 0) has no direction: no crossing there.
  const double c = attachment_cosine(y, b);
  return (std::isnan(c) ? 1.0 : c) - std::cos(body(b).attachment_angle_limit);
}

Quat Plant::case_attitude(const double* y, int b) const {
  const Quat q = body_attitude(y, b);
  const PrincipalFrame& f = principal(b);
  return f.identity ? q : quat_product(q, Quat(f.q_axes[0], -f.q_axes[1], -f.q_axes[2], -f.q_axes[3]));
}

Vec3 Plant::case_rate(const double* y, int b) const {
  const PrincipalFrame& f = principal(b);
  return f.identity ? relative_rate(y, b) : Vec3(f.axes * relative_rate(y, b));
}

Vec3 Plant::total_angular_momentum(const double* y) const {
  Vec3 H = Vec3::Zero();
  for (int n = 0; n < layout_.nodes(); ++n) H += node_pos(y, n).cross(node_mass(y, n) * node_vel(y, n));
  for (int b = 0; b < 2; ++b)
    if (layout_.rigid(b)) H += rotate(body_attitude(y, b), body(b).inertia.cwiseProduct(body_rate(y, b)));
  // A rigid platform carries the drum's spin relative to it, J omega_d n.
  if (layout_.rigid(0)) H += rotate(body_attitude(y, 0), model_.drum.inertia * y[layout_.drum_rate()] * drum_axis_);
  return H;
}

double Plant::kelvin_force(const double* y, int s) const {
  const double l = rest_length(y, s);
  return tethersim::kelvin_force(kinematics(y, s), kelvin_coefficients(EA_, sigma_, l));
}

SegmentForceJacobian Plant::segment_force_jacobian(const double* y, int s) const {
  const double l = rest_length(y, s);
  const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
  const SegmentKinematics k = kinematics(y, s);
  return tethersim::segment_force_jacobian(k, kc, l, tethersim::kelvin_force(k, kc));
}

double Plant::tension(const double* y, const DiscreteState& ds, int s) const {
  // The residual uses the smooth Kelvin force inside the taut mode; at the root
  // that ends the mode it may be a rounding error below zero. A tether never pushes.
  return ds.segment[static_cast<size_t>(s)] == SegmentMode::Taut ? std::max(0.0, kelvin_force(y, s)) : 0.0;
}

double Plant::drum_drive_torque(const double* y, const DiscreteState& ds) const {
  const DrumParams& dr = model_.drum;
  const MotorParams& mo = model_.motor;
  // As in the drum's row (drum_motor.cpp): the Kelvin force unclamped inside the taut mode.
  const double T0 = ds.segment[0] == SegmentMode::Taut ? kelvin_force(y, 0) : 0.0;
  return mo.efficiency * mo.reduction * mo.torque_constant * y[layout_.current()] -
         dr.viscous_friction * y[layout_.drum_rate()] - dr.radius * T0;
}

double Plant::drum_friction_torque() const {
  return model_.drum.coulomb_torque + model_.drum.radius * model_.drum.roller_friction;
}

double Plant::stop_drum(const double* y, DiscreteState& ds) const {
  const double tau = drum_drive_torque(y, ds);
  ds.drum_stuck = std::abs(tau) <= drum_friction_torque();
  ds.drum_locked = ds.drum_stuck;
  if (!ds.drum_stuck) ds.drum_slip = tau > 0.0 ? 1 : -1;
  return tau;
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
  return law_->reference(model_, control_signals(y, ds));
}

double Plant::measured_tension(const double* y, const DiscreteState& ds) const {
  if (sampled_control()) return ds.held_tension;
  // Inside the taut mode the Kelvin force is used unclamped, as in the residual.
  const double T = ds.segment[0] == SegmentMode::Taut ? kelvin_force(y, 0) : 0.0;
  return tethersim::measured_tension(model_.sensors, T, 0.0);
}

ControlSignals Plant::control_signals(const double* y, const DiscreteState& ds) const {
  ControlSignals s;
  s.tension = measured_tension(y, ds);
  s.delta_v = delta_v(y);
  s.deployed_length = deployed_length(y);
  s.payout_rate = -y[layout_.drum_rate()] * model_.drum.radius;  // l = L_total - phi R
  return s;
}

double Plant::voltage_command(const double* y, const DiscreteState& ds) const {
  return law_->command(model_, control_signals(y, ds), y + layout_.controller(0));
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
  for (int b = 0; b < 2; ++b)
    if (layout_.rigid(b)) {
      const Vec3 w = body_rate(y, b);
      E += 0.5 * w.dot(body(b).inertia.cwiseProduct(w));
    }
  const double om = y[layout_.drum_rate()];
  // The drum turns at omega_d relative to a rigid platform, whose inertia
  // holds it locked: the cross term J omega_d n . omega.
  if (layout_.rigid(0)) E += model_.drum.inertia * om * drum_axis_.dot(body_rate(y, 0));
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
  yp[L.current()] /= model_.motor.inductance;
  if (L.rigid(0)) gyrostat_derivatives(ds, yp);
  else yp[L.drum_rate()] /= model_.drum.inertia;
  if (L.rigid(1))
    for (int k = 0; k < 3; ++k) yp[L.body_rate(1, k)] /= body(1).inertia[k];
}

void Plant::gyrostat_derivatives(const DiscreteState& ds, double* yp) const {
  // [I, J n; J n^T, J] (omega', omega_d')^T = -F(y, 0); a locked drum's row is J omega_d' = 0.
  const StateLayout& L = layout_;
  const double J = model_.drum.inertia;
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  M.topLeftCorner<3, 3>() = body(0).inertia.asDiagonal();
  M.topRightCorner<3, 1>() = J * drum_axis_;
  if (!ds.drum_locked) M.bottomLeftCorner<1, 3>() = J * drum_axis_.transpose();
  M(3, 3) = J;
  Eigen::Vector4d b(yp[L.body_rate(0, 0)], yp[L.body_rate(0, 1)], yp[L.body_rate(0, 2)], yp[L.drum_rate()]);
  const Eigen::Vector4d x = M.partialPivLu().solve(b);
  for (int k = 0; k < 3; ++k) yp[L.body_rate(0, k)] = x[k];
  yp[L.drum_rate()] = x[3];
}

int Plant::residual(double t, const double* y, const double* yp, const DiscreteState& ds, double* F) const {
  const Evaluation e{t, 0.0, y, yp, ds};
  for (const auto& part : parts_)
    if (part->residual(*this, e, F) != 0) return 1;
  return 0;
}

int Plant::jacobian(double t, double cj, const double* y, const double* yp, const DiscreteState& ds,
                    double* J) const {
  std::fill(J, J + pattern().nnz(), 0.0);
  const Evaluation e{t, cj, y, yp, ds};
  for (const auto& part : parts_)
    if (part->jacobian(*this, e, J) != 0) return 1;
  return 0;
}

std::pair<double, double> Plant::segment_switch_function(const double* y, const double* yp, const DiscreteState& ds,
                                                        int s) const {
  const SegmentMode mode = ds.segment[static_cast<size_t>(s)];
  if (mode == SegmentMode::Broken) return {1.0, 0.0};
  const double l = rest_length(y, s), ldot = rest_length_rate(y, s);
  const double lddot = s == 0 ? -model_.drum.radius * yp[layout_.drum_rate()] : 0.0;
  const SegmentKinematics k = kinematics(y, s);
  const KelvinCoefficients kc = kelvin_coefficients(EA_, sigma_, l);
  const double epsT = segment_mode_band(model_.tether, kc, mode);
  if (!(k.length > kMinLengthFraction * l)) {
    // Two beads of a slack stretch on top of each other (a pile paid out
    // faster than it is pulled away): delta'' has no value. Such a segment is
    // a whole rest length from taut; no switch is predicted.
    const double h = tethersim::kelvin_force(k, kc);
    return {mode == SegmentMode::Taut ? h + epsT : epsT - std::min(kc.k * k.delta, h), 0.0};
  }
  const Vec3 a = anchor_acc(y, yp, s + 1) - anchor_acc(y, yp, s);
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

void Plant::segment_roots(const double* y, const DiscreteState& ds, double* g) const {
  const int N = layout_.segments();
  const double Tf = model_.tether.fracture_tension;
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
    const double epsT = segment_mode_band(model_.tether, kc, mode);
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
}

void Plant::roots(double /*t*/, const double* y, const DiscreteState& ds, double* g) const {
  const int N = layout_.segments();
  segment_roots(y, ds, g);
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
  if (scalar_root_[static_cast<size_t>(RootKind::AttachmentAngle)] >= 0)
    set(RootKind::AttachmentAngle, attachment_limit_function(y, 1));
  if (scalar_root_[static_cast<size_t>(RootKind::DrumFriction)] >= 0) {
    // Sliding in direction s: s omega falls through -rest_rate, the rate
    // the solver resolves (DrumParams::rest_rate). A band below it let the
    // integration error on a slide that starts at rest, with a drive torque
    // just past the friction's, stop the drum again and again
    // (docs/benchmarks.md, "Stick-slip's rest band"). Stuck: the drive's
    // torque reaches the friction's.
    const double tf = drum_friction_torque();
    if (ds.drum_stuck)
      set(RootKind::DrumFriction, tf * (1.0 + kModeHysteresis) - std::abs(drum_drive_torque(y, ds)));
    else if (ds.drum_locked)
      set(RootKind::DrumFriction, 1.0);  // the tether's end: locked for good
    else
      set(RootKind::DrumFriction,
          ds.drum_slip * y[layout_.drum_rate()] +
              std::max(model_.drum.rest_rate, kModeHysteresis * model_.drum.coulomb_smoothing));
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
