/// Continuous control (controller.sample_rate_hz = 0): the law's states as
/// DAE rows, and its voltage in the armature's row. The law
/// (include/tethersim/control/law.hpp) writes its rows and their
/// derivatives; this part hands it the signals and their derivatives.
#include <array>

#include "parts.hpp"

namespace tethersim {
namespace {

/// Rows: the armature's (U = U_cmd while the voltage is not saturated) and
/// the law's states'.
class ContinuousControl final : public Part {
 public:
  ContinuousControl(const Plant& p, Assembly& a) : law_(*p.control_law()) {
    const StateLayout& L = p.layout();
    // The signals depend on the first segment (nodes 0, 1, phi, omega) and
    // on delta v (platform and target); the law on its own states.
    std::vector<int> cols;
    for (int n : {0, 1, L.target_node()})
      for (int i = 0; i < 3; ++i) {
        cols.push_back(L.pos(n, i));
        cols.push_back(L.vel(n, i));
      }
    cols.push_back(L.drum_angle());
    cols.push_back(L.drum_rate());
    // A rigid body holding the first segment: its attitude and rate, in the
    // order of Plant::segment_columns(0).
    for (int n : {0, 1})
      if (const int b = L.rigid_body_at(n); b >= 0) {
        const std::vector<int> qw = L.body_columns(b, true);
        cols.insert(cols.end(), qw.begin(), qw.end());
      }
    plant_columns_ = static_cast<int>(cols.size());
    std::vector<int> rows{L.current()};
    for (int k = 0; k < L.controller_states(); ++k) {
      cols.push_back(L.controller(k));
      rows.push_back(L.controller(k));
    }
    block_ = a.dense(rows, cols);
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const int x = p.layout().controller(0);
    law_.residual(p.model(), p.control_signals(e.y, e.ds), e.y + x, e.yp + x, p.motor_voltage(e.t, e.y, e.ds), F + x);
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override;

 private:
  /// Columns of block_: 6 per node (0, 1, target) interleaved (pos x, vel x,
  /// pos y, ...), phi, omega, (with a rigid body holding the first segment)
  /// its q and omega, then the law's states.
  static constexpr int kPhi = 18, kOmega = 19;
  using Gradient = std::vector<double>;
  Gradient tension_gradient(const Plant& p, const Evaluation& e) const;
  Gradient delta_v_gradient(const Plant& p, const Evaluation& e) const;
  const ControlLaw& law_;
  Block block_;  ///< rows (I_a, the law's states), columns as above
  int plant_columns_ = 0;
};

/// d(measured tension)/dy: the Kelvin force of the taut first segment (the
/// sensor's bias is a constant).
ContinuousControl::Gradient ContinuousControl::tension_gradient(const Plant& p, const Evaluation& e) const {
  Gradient g(static_cast<size_t>(plant_columns_), 0.0);
  if (e.ds.segment[0] != SegmentMode::Taut) return g;
  auto at = [&](int node_slot, int i, bool vel) -> double& {
    return g[static_cast<size_t>(6 * node_slot + 2 * i + (vel ? 1 : 0))];
  };
  const SegmentForceJacobian fj = p.segment_force_jacobian(e.y, 0);
  const double R = p.model().drum.radius;
  for (int i = 0; i < 3; ++i) {
    at(0, i, false) = -fj.dT_dd[i];  // d = r_1 - r_0
    at(1, i, false) = fj.dT_dd[i];
    at(0, i, true) = -fj.dT_dw[i];
    at(1, i, true) = fj.dT_dw[i];
  }
  g[kPhi] = fj.dT_dl * (-R);
  g[kOmega] = fj.dT_dldot * (-R);
  if (p.held_by_body(0)) {
    const Eigen::RowVectorXd dT = p.segment_gradient(e.y, 0).dT;
    for (int c = 12; c < dT.size() - 2; ++c) g[static_cast<size_t>(kOmega + 1 + c - 12)] = dT(c);
  }
  return g;
}

/// d(delta v)/dy, delta v = (v_0 - v_t) . u along the line of sight u.
ContinuousControl::Gradient ContinuousControl::delta_v_gradient(const Plant& p, const Evaluation& e) const {
  const StateLayout& L = p.layout();
  Gradient g(static_cast<size_t>(plant_columns_), 0.0);
  auto at = [&](int node_slot, int i, bool vel) -> double& {
    return g[static_cast<size_t>(6 * node_slot + 2 * i + (vel ? 1 : 0))];
  };
  const Vec3 d = p.node_pos(e.y, 0) - p.node_pos(e.y, L.target_node());
  const double n = d.norm();
  if (n > kDirectionFraction * p.model().tether.deployed_length) {
    const Vec3 u = d / n;
    const Vec3 w = p.node_vel(e.y, 0) - p.node_vel(e.y, L.target_node());
    const Vec3 dr = (w - u * u.dot(w)) / n;  // d(w.u)/dr_0
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) = u[i];
      at(2, i, true) = -u[i];
      at(0, i, false) = dr[i];
      at(2, i, false) = -dr[i];
    }
  } else {
    for (int i = 0; i < 3; ++i) {
      at(0, i, true) = p.line_of_sight()[i];
      at(2, i, true) = -p.line_of_sight()[i];
    }
  }
  return g;
}

int ContinuousControl::jacobian(const Plant& p, const Evaluation& e, double* J) const {
  const Assembly& a = p.assembly();
  const SignalSet reads = law_.reads();
  const Gradient none;
  const Gradient dT = reads.tension ? tension_gradient(p, e) : none;
  const Gradient dv = reads.delta_v ? delta_v_gradient(p, e) : none;
  Gradient dl;
  if (reads.payout_rate) {
    dl.assign(static_cast<size_t>(plant_columns_), 0.0);
    dl[kOmega] = -p.model().drum.radius;  // l' = -R omega
  }
  const int x = p.layout().controller(0);
  const bool saturated = e.ds.voltage_mode != 0;
  const ControlJacobianInput in{e.y + x, e.cj, saturated, plant_columns_, dT, dv, dl};
  std::vector<double> out(static_cast<size_t>(block_.rows * block_.cols), 0.0);
  law_.jacobian(p.model(), in, out.data());
  // The armature's row: L_a I' + r_a I + K_e i omega - U = 0.
  for (int k = 0; k < block_.cols; ++k) J[a.slot(block_, 0, k)] -= saturated ? 0.0 : out[static_cast<size_t>(k)];
  for (int r = 1; r < block_.rows; ++r)
    for (int k = 0; k < block_.cols; ++k) J[a.slot(block_, r, k)] += out[static_cast<size_t>(r * block_.cols + k)];
  return 0;
}

}  // namespace

PartPtr make_continuous_control(const Plant& p, Assembly& a) {
  return p.continuous_control() ? std::make_unique<ContinuousControl>(p, a) : nullptr;
}

}  // namespace tethersim
