/// Continuous control (controller.sample_rate_hz = 0): the PID of eq. 17 on
/// the tension error e = F_Tref - F_T,meas as DAE rows, and its voltage in the
/// armature's row.
#include <array>

#include "parts.hpp"

namespace tethersim {
namespace {

/// Rows: z' - e - aw (U - U_cmd) (the integral, with back-calculation
/// anti-windup), x_d' - (e - x_d)/tau_d (the derivative filter, kd > 0); and
/// U = U_cmd(e, z, x_d) in the armature row while the voltage is not saturated.
class ContinuousPid final : public Part {
 public:
  ContinuousPid(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    // The tension error depends on the first segment (nodes 0, 1, phi,
    // omega) and on delta v (platform and target); the PID on its own states.
    std::vector<int> cols;
    for (int n : {0, 1, L.target_node()})
      for (int i = 0; i < 3; ++i) {
        cols.push_back(L.pos(n, i));
        cols.push_back(L.vel(n, i));
      }
    cols.push_back(L.drum_angle());
    cols.push_back(L.drum_rate());
    for (int k = 0; k < L.controller_states(); ++k) cols.push_back(L.controller(k));
    // A rigid body holding the first segment: its attitude and rate, in the
    // order of Plant::segment_columns(0).
    for (int n : {0, 1})
      if (const int b = L.rigid_body_at(n); b >= 0) {
        const std::vector<int> qw = L.body_columns(b, true);
        cols.insert(cols.end(), qw.begin(), qw.end());
      }
    std::vector<int> rows{L.current()};
    for (int k = 0; k < L.controller_states(); ++k) rows.push_back(L.controller(k));
    block_ = a.dense(rows, cols);
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    const ControllerParams& c = p.model().controller;
    const double err = p.control_error(e.y, e.ds);
    const double U = p.motor_voltage(e.t, e.y, e.ds);
    double dz = err;
    if (c.anti_windup && c.ki > 0.0) dz += (U - p.voltage_command(e.y, e.ds)) / (c.ki * c.tracking_time());
    F[L.controller(0)] = e.yp[L.controller(0)] - dz;
    if (p.has_derivative_filter())
      F[L.controller(1)] = e.yp[L.controller(1)] - (err - e.y[L.controller(1)]) / c.derivative_filter;
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override;

 private:
  /// Columns of block_: 6 per node (0, 1, target) interleaved (pos x, vel x, pos y, ...), then phi, omega, the states.
  /// (then, with a rigid body holding the first segment, its q and omega).
  static constexpr int kPhi = 18, kOmega = 19, kIntegral = 20, kFilter = 21;
  using Gradient = std::vector<double>;
  /// de/dy over the block's columns.
  Gradient error_gradient(const Plant& p, const Evaluation& e) const;
  Block block_;  ///< rows (I_a, z, x_d), columns as above
};

ContinuousPid::Gradient ContinuousPid::error_gradient(const Plant& p, const Evaluation& e) const {
  const StateLayout& L = p.layout();
  Gradient ge(static_cast<size_t>(block_.cols), 0.0);
  auto at = [&](int node_slot, int i, bool vel) -> double& {
    return ge[static_cast<size_t>(6 * node_slot + 2 * i + (vel ? 1 : 0))];
  };
  // e = K_Tp delta_v - T_0 (the sensor's bias is a constant).
  if (e.ds.segment[0] == SegmentMode::Taut) {
    const SegmentForceJacobian fj = p.segment_force_jacobian(e.y, 0);
    const double R = p.model().drum.radius;
    for (int i = 0; i < 3; ++i) {
      at(0, i, false) += fj.dT_dd[i];  // d = r_1 - r_0
      at(1, i, false) -= fj.dT_dd[i];
      at(0, i, true) += fj.dT_dw[i];
      at(1, i, true) -= fj.dT_dw[i];
    }
    ge[kPhi] -= fj.dT_dl * (-R);
    ge[kOmega] -= fj.dT_dldot * (-R);
    if (p.held_by_body(0)) {
      const Eigen::RowVectorXd dT = p.segment_gradient(e.y, 0).dT;
      const int first = 20 + L.controller_states();  // after phi, omega and the states
      for (int c = 12; c < dT.size() - 2; ++c) ge[static_cast<size_t>(first + c - 12)] -= dT(c);
    }
  }
  const Vec3 d = p.node_pos(e.y, 0) - p.node_pos(e.y, L.target_node());
  const double n = d.norm();
  const double K = p.model().controller.outer_gain;
  if (n > kDirectionFraction * p.model().tether.deployed_length) {
    const Vec3 u = d / n;
    const Vec3 w = p.node_vel(e.y, 0) - p.node_vel(e.y, L.target_node());
    const Vec3 dr = (w - u * u.dot(w)) / n;  // d(w.u)/dr_0
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) += K * u[i];
      at(2, i, true) -= K * u[i];
      at(0, i, false) += K * dr[i];
      at(2, i, false) -= K * dr[i];
    }
  } else {
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) += K * p.line_of_sight()[i];
      at(2, i, true) -= K * p.line_of_sight()[i];
    }
  }
  return ge;
}

int ContinuousPid::jacobian(const Plant& p, const Evaluation& e, double* J) const {
  const ControllerParams& c = p.model().controller;
  const Assembly& a = p.assembly();
  const bool filter = p.has_derivative_filter();
  const Gradient ge = error_gradient(p, e);
  // dU_cmd/dy
  const double kd_tau = filter ? c.kd / c.derivative_filter : 0.0;
  Gradient gu(ge.size(), 0.0);
  for (int k = 0; k < block_.cols; ++k) gu[static_cast<size_t>(k)] = (c.kp + kd_tau) * ge[static_cast<size_t>(k)];
  gu[kIntegral] += c.ki;
  if (filter) gu[kFilter] -= kd_tau;
  const bool linear = e.ds.voltage_mode == 0;
  const bool aw = c.anti_windup && c.ki > 0.0;
  const double aw_gain = aw ? 1.0 / (c.ki * c.tracking_time()) : 0.0;
  for (int k = 0; k < block_.cols; ++k) {
    const double dU = linear ? gu[static_cast<size_t>(k)] : 0.0;
    J[a.slot(block_, 0, k)] -= dU;
    // z row: z' - e - aw (U - U_cmd)
    J[a.slot(block_, 1, k)] -= ge[static_cast<size_t>(k)] + aw_gain * (dU - gu[static_cast<size_t>(k)]);
    if (filter) J[a.slot(block_, 2, k)] -= ge[static_cast<size_t>(k)] / c.derivative_filter;
  }
  J[a.slot(block_, 1, kIntegral)] += e.cj;
  if (filter) J[a.slot(block_, 2, kFilter)] += e.cj + 1.0 / c.derivative_filter;
  return 0;
}

}  // namespace

PartPtr make_continuous_pid(const Plant& p, Assembly& a) {
  return p.continuous_control() ? std::make_unique<ContinuousPid>(p, a) : nullptr;
}

}  // namespace tethersim
