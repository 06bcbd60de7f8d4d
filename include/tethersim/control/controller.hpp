#pragma once
/// @file controller.hpp
/// Double closed-loop tension control (paper §4, eq. 15-17, Fig. 2).
///
/// Outer loop, on the velocity difference:
/// @f[ F_{Tref} = K_{Tp}\,\Delta v + K_m F,\qquad K_m = \frac{m_2}{m_1 + m_2} \quad (16) @f]
/// which, with perfect tension tracking, gives
/// @f[ \dot{\Delta v} = -\frac{m_1 + m_2}{m_1 m_2} K_{Tp}\,\Delta v \quad (17). @f]
/// Inner loop: a PID on e = F_Tref - F_T gives the armature voltage
/// @f[ U_{cmd} = k_p e + k_i z + k_d \dot e_f,\qquad U = \mathrm{sat}(U_{cmd}) @f]
/// with a first-order filtered derivative e_f (time constant tau_d) and
/// back-calculation anti-windup (tracking time T_t):
/// @f[ \dot z = e + \frac{U - U_{cmd}}{k_i T_t}. @f]
/// A positive e (tension too low) raises U, so the motor brakes the pay-out harder.
///
/// The law (`controller.type = "double_loop"`, src/control/double_loop.cpp)
/// is built from the pieces below: the sampled PID, the reference's shaping,
/// the hold phase, the gain schedule and the loop closed around eq. 11.
#include "tethersim/control/law.hpp"
#include "tethersim/model.hpp"

namespace tethersim {

/// Outer loop, eq. 16 [N].
inline double tension_reference(const Model& m, double delta_v) {
  return m.controller.outer_gain * delta_v + m.K_m() * m.platform.thrust;
}

/// Symmetric saturation at +-limit (limit may be infinite).
inline double saturate(double u, double limit) { return u > limit ? limit : (u < -limit ? -limit : u); }

struct PidGains {
  double kp = 0.0, ki = 0.0, kd = 0.0;  ///< [V/N], [V/(N s)], [V s/N]
  /// Every gain times f (the gain schedule's rho, the hold phase's factor).
  PidGains scaled(double f) const { return {f * kp, f * ki, f * kd}; }
};

/// The sampled-data PID with zero-order hold: one update per sample.
/// The integral uses forward Euler, the filtered derivative backward Euler,
/// so a sample's output depends only on measurements up to that sample.
class DiscretePid {
 public:
  DiscretePid(const ControllerParams& c, double voltage_limit, double sample_period);

  /// New held voltage from the tension error e_k [N] at this sample and
  /// the measured tension [N] (the slack guard's input), with the gains
  /// `g` (gain scheduling; by default the case's).
  double update(double error, double measured_tension = 0.0);
  double update(double error, double measured_tension, const PidGains& g);
  bool slack_held() const { return slack_; }      ///< the slack guard holds the integral
  void reset();
  /// Bumpless change of every gain by `factor` from the next sample on: the
  /// integral is divided by it, so that ki z, the integral's share of the
  /// held voltage, carries over (the proportional share steps by
  /// (factor - 1) kp e, of the order of kp times the sensor noise).
  void rescale_integral_for_gain(double factor) { z_ /= factor; }

  double integral() const { return z_; }          ///< z [N s]
  double last_command() const { return u_cmd_; }  ///< U_cmd before saturation [V]

 private:
  ControllerParams c_;
  double limit_, Ts_;
  double z_ = 0.0, d_ = 0.0, e_prev_ = 0.0, u_cmd_ = 0.0;
  bool first_ = true;
  bool slack_ = false;
};

/// The tension reference of the sampled controller: eq. 16 on the measured
/// delta v, then (each off at 0) the pretension floor, a first-order
/// low-pass of time constant reference_filter and a rate limit. The filter
/// and the limit start from the tension measured at the first sample, so the
/// reference rises from where the tether is instead of stepping.
class ReferenceShaper {
 public:
  ReferenceShaper(const ControllerParams& c, double sample_period) : c_(c), Ts_(sample_period) {}
  /// The shaped reference [N] for eq. 16's value `raw` [N] at this sample.
  double update(double raw, double measured_tension);

 private:
  ControllerParams c_;
  double Ts_;
  double filtered_ = 0.0, out_ = 0.0;
  bool first_ = true;
};

/// Hold phase of the inner loop (controller.hold_tension, hold_gain). The
/// loop must be fast while the capture's transient runs: a slower drum end
/// yields to the capture's wave and the reflection slackens the tether. Once
/// the reference decays as eq. 17's e^(-lambda t), the loop only has to
/// follow it, and its bandwidth is what passes the roller's noise to the
/// tether (docs/results.md, "Beyond the paper's controller"). The phase begins when
/// the shaped reference, having risen above hold_tension, falls back below
/// it, and lasts to the end of the run.
class HoldPhase {
 public:
  explicit HoldPhase(const ControllerParams& c) : threshold_(c.hold_tension), gain_(c.hold_gain) {}
  /// The factor on the inner loop's gains at a sample whose shaped reference
  /// is `reference` [N]: 1 before the hold phase, hold_gain in it.
  double update(double reference);
  /// True at the one sample where the phase began.
  bool began() const { return began_; }

 private:
  double threshold_, gain_;
  bool armed_ = false, holding_ = false, began_ = false;
};

/// The inner loop's gains at deployed length l [m]: the case's gains times
/// rho = l / schedule_length (the case's gains when scheduling is off).
/// The tension loop's plant gain is the tether's k = EA/l (paper eq. 9), so
/// the loop gain k kp and the integral's k ki stay those of the design
/// length: from 150 m to 5 km the loop's poles stay in the band that
/// tests/validation/controller_extensions_test.cpp states, where fixed gains
/// let the slowest pair fall to half its design value (-10.9 +- 4.2j against
/// -23 1/s at 5 km).
PidGains scheduled_gains(const Model& m, double deployed_length);

/// The gains of the double closed loop for its linear form.
struct LoopGains {
  double kp = 0.0, ki = 0.0, kd = 0.0;  ///< inner PID [V/N], [V/(N s)], [V s/N]
  double derivative_filter = 1e-3;      ///< tau_d [s]
  double outer_gain = 0.0;              ///< K_Tp [N/(m/s)]; 0: the outer loop open (F_T,ref held)
};

/// The tension loop closed around eq. 11: the continuous PID
/// U_s = kp e + ki z + kd (e - e_f)/tau_d on e = F_T,ref - F_T, with z' = e
/// and the derivative's filter state e_f' = (e - e_f)/tau_d, and
/// F_T,ref = K_Tp delta v (eq. 16, F held at 0). Its state is [x, z, e_f]
/// (e_f with kd > 0 only).
ClosedLoop close_double_loop(const LinearPlant& p, const LoopGains& k);

/// The sampled double loop at its control steps (DiscretePid and the
/// reference's low-pass, period T): e_k = r_k - F_T,k with r_k = K_Tp delta v_k,
/// or with controller.reference_filter t_f its backward-Euler low-pass
/// r_k = (t_f r_{k-1} + T K_Tp delta v_k)/(t_f + T); z_{k+1} = z_k + T e_k;
/// d_k = (tau_d d_{k-1} + e_k - e_{k-1})/(tau_d + T);
/// U_s,k = kp e_k + ki z_k + kd d_k. State [z, r_{k-1}, d_{k-1}, e_{k-1}]
/// (r with the filter, d and e with kd > 0).
DiscreteController discrete_double_loop(const ControllerParams& c, const LoopGains& k, double period);

}  // namespace tethersim
