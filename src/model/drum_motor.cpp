/// The drum (eq. 3, 5, 7) and the motor's armature (eq. 4), pulled by the
/// first segment's tension F_T.
#include <cmath>

#include "parts.hpp"

namespace tethersim {
namespace {

/// phi' - omega = 0; J omega' + b omega - eta i K_e I_a + (tau_c + R f_c) s(omega) + R F_T = 0
/// (J omega' = 0 with the drum locked or stuck); L_a I_a' - U + i K_e omega + r_a I_a = 0.
/// s(omega) is tanh(omega / w_s), or with drum.coulomb_model = "stick_slip"
/// the sliding direction DiscreteState::drum_slip, constant between events.
class DrumMotor final : public Part {
 public:
  DrumMotor(const Plant& p, Assembly& a) {
    const StateLayout& L = p.layout();
    const int phi = L.drum_angle(), om = L.drum_rate(), I = L.current();
    own_ = a.entries({{phi, phi}, {phi, om}, {om, om}, {om, phi}, {om, I}, {I, I}, {I, om}});
    pull_ = a.dense({om}, concat({axes(L.pos(0)), axes(L.pos(1)), axes(L.vel(0)), axes(L.vel(1))}));
    if (p.held_by_body(0)) held_pull_ = a.dense({om}, p.segment_columns(0));
  }

  int residual(const Plant& p, const Evaluation& e, double* F) const override {
    const StateLayout& L = p.layout();
    const DrumParams& dr = p.model().drum;
    const MotorParams& mo = p.model().motor;
    const double omega = e.y[L.drum_rate()];
    const double Ia = e.y[L.current()];
    F[L.drum_angle()] = e.yp[L.drum_angle()] - omega;
    if (e.ds.drum_locked) {
      F[L.drum_rate()] = dr.inertia * e.yp[L.drum_rate()];
    } else {
      const double T0 = e.ds.segment[0] == SegmentMode::Taut ? p.kelvin_force(e.y, 0) : 0.0;
      const double S = dr.stick_slip ? e.ds.drum_slip : std::tanh(omega / dr.coulomb_smoothing);
      F[L.drum_rate()] = dr.inertia * e.yp[L.drum_rate()] + dr.viscous_friction * omega -
                         mo.efficiency * mo.reduction * mo.torque_constant * Ia +
                         p.drum_friction_torque() * S + dr.radius * T0;
    }
    const double U = p.motor_voltage(e.t, e.y, e.ds);
    F[L.current()] = mo.inductance * e.yp[L.current()] - U + mo.reduction * mo.torque_constant * omega +
                     mo.resistance * Ia;
    return 0;
  }

  int jacobian(const Plant& p, const Evaluation& e, double* J) const override {
    const Assembly& a = p.assembly();
    const DrumParams& dr = p.model().drum;
    const MotorParams& mo = p.model().motor;
    const bool drum_free = !e.ds.drum_locked;
    if (drum_free && e.ds.segment[0] == SegmentMode::Taut) {
      if (p.held_by_body(0))
        add_held_pull(p, e.y, J);
      else
        add_pull(p, p.segment_force_jacobian(e.y, 0), J);
    }
    J[a.slot(own_, kPhiPhi)] += e.cj;
    J[a.slot(own_, kPhiOmega)] -= 1.0;
    if (drum_free) {
      const double omega = e.y[p.layout().drum_rate()];
      const double S = std::tanh(omega / dr.coulomb_smoothing);
      // Sliding under stick-slip, sgn(omega) is constant: no term.
      const double coulomb = dr.stick_slip ? 0.0 : p.drum_friction_torque() * (1.0 - S * S) / dr.coulomb_smoothing;
      J[a.slot(own_, kOmegaOmega)] += e.cj * dr.inertia + dr.viscous_friction + coulomb;
      J[a.slot(own_, kOmegaI)] -= mo.efficiency * mo.reduction * mo.torque_constant;
    } else {
      J[a.slot(own_, kOmegaOmega)] += e.cj * dr.inertia;
    }
    J[a.slot(own_, kII)] += e.cj * mo.inductance + mo.resistance;
    J[a.slot(own_, kIOmega)] += mo.reduction * mo.torque_constant;
    return 0;
  }

 private:
  enum : int { kPhiPhi, kPhiOmega, kOmegaOmega, kOmegaPhi, kOmegaI, kII, kIOmega };

  /// d(R F_T)/dy: over the first segment's nodes and, through l_0, phi and omega.
  void add_pull(const Plant& p, const SegmentForceJacobian& fj, double* J) const {
    const Assembly& a = p.assembly();
    const double R = p.model().drum.radius;
    const double col_sign[2] = {-1.0, 1.0};
    for (int c = 0; c < 2; ++c)
      for (int j = 0; j < 3; ++j) {
        J[a.slot(pull_, 0, 3 * c + j)] += R * col_sign[c] * fj.dT_dd[j];
        J[a.slot(pull_, 0, 6 + 3 * c + j)] += R * col_sign[c] * fj.dT_dw[j];
      }
    J[a.slot(own_, kOmegaPhi)] += R * fj.dT_dl * (-R);
    J[a.slot(own_, kOmegaOmega)] += R * fj.dT_dldot * (-R);
  }

  /// d(R F_T)/dy over Plant::segment_columns(0), a rigid body holding the first segment.
  void add_held_pull(const Plant& p, const double* y, double* J) const {
    const Assembly& a = p.assembly();
    const double R = p.model().drum.radius;
    const Eigen::RowVectorXd dT = p.segment_gradient(y, 0).dT;
    for (int c = 0; c < held_pull_.cols; ++c) J[a.slot(held_pull_, 0, c)] += R * dT(c);
  }

  Block own_;        ///< the entries named by the enum above
  Block pull_;       ///< row omega, columns (r_0, r_1, v_0, v_1)
  Block held_pull_;  ///< row omega, columns Plant::segment_columns(0) (a rigid body holds segment 0)
};

}  // namespace

PartPtr make_drum_motor(const Plant& p, Assembly& a) { return std::make_unique<DrumMotor>(p, a); }

}  // namespace tethersim
