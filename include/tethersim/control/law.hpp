#pragma once
/// @file law.hpp
/// A tension controller behind `controller.type`: one object that owns the
/// law's three forms.
///
/// - Continuous control (`controller.sample_rate_hz = 0`): the law's states
///   x are DAE states, x' = f(s, x, U), and its command U_cmd(s, x) is the
///   armature voltage while the motor's limit is not reached. The plant's
///   part (src/model/continuous_control.cpp) hands it the signals s and
///   their derivatives; the law returns its rows and their derivatives.
/// - Sampled control: one update per control step from the measured
///   signals, whose voltage the zero-order hold keeps (numerics/simulation).
/// - Its linear form, for `tethersim linearize`: the loops it closes around
///   the linearised plant of eq. 11.
///
/// A law holds no run state (the sampled form does, one per run), so every
/// thread shares one. Adding a law: its class in its own file under
/// src/control/, its factory in src/control/laws.cpp, its parameters in
/// model.hpp's ControllerParams and their keys in io/case_schema.cpp.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "tethersim/model.hpp"

namespace tethersim {

/// What a law reads of the plant at an instant.
struct ControlSignals {
  double tension = 0.0;          ///< measured tension at the drum (eq. 18) [N]
  double delta_v = 0.0;          ///< relative velocity along the line of sight (measured when sampled) [m/s]
  double deployed_length = 0.0;  ///< the encoder's deployed length (eq. 19; exact when continuous) [m]
  double payout_rate = 0.0;      ///< dl/dt: exact when continuous, the encoder's difference when sampled [m/s]
};

/// The signals a law reads, so that continuous control differentiates only those.
struct SignalSet {
  bool tension = false, delta_v = false, payout_rate = false;
};

/// Continuous control's Jacobian: what the law differentiates. The law's
/// block has the plant's columns first (`plant_columns` of them, in the
/// part's order) and its own states after them. The laws so far are linear
/// in the signals, so the signals' values are not computed here; a law whose
/// derivatives depend on them adds them.
struct ControlJacobianInput {
  const double* x;             ///< the law's states
  double cj;                   ///< IDA's coefficient of dF/dy'
  bool saturated;              ///< the applied voltage is at the motor's limit (dU/dy = 0)
  int plant_columns;
  /// ds/dy over the plant's columns (empty for a signal the law does not read).
  const std::vector<double>& d_tension;
  const std::vector<double>& d_delta_v;
  const std::vector<double>& d_payout_rate;
};

/// The sampled form's output at one control step.
struct ControlOutput {
  double voltage = 0.0;    ///< held armature voltage, saturated [V]
  double reference = 0.0;  ///< tension reference [N]; NaN when the law has none
};

/// The sampled form: one per run, updated once per control step.
class SampledLaw {
 public:
  virtual ~SampledLaw() = default;
  virtual ControlOutput update(const ControlSignals& measured) = 0;
};

/// The plant of eq. 11 as a law sees it: x' = A x + b U_s with
/// x = [delta_dot, phi_dot, delta, i_a], and the rows giving its signals.
struct LinearPlant {
  Eigen::Matrix4d A;
  Eigen::Vector4d b;
  Eigen::RowVector4d delta_v, tension, payout_rate;
};

/// A loop closed around the linear plant: x' = M x + g n, with n white noise
/// on the measured tension, and F_T = f x.
struct ClosedLoop {
  Eigen::MatrixXd M;
  Eigen::VectorXd g;
  Eigen::RowVectorXd f;
};

/// A sampled law's linear form at its control steps t_k = k T: with the
/// measurements m_k = [delta v, F_T, l] at t_k (l the deployed length),
/// w_{k+1} = A w_k + B m_k and U_s,k = C w_k + D m_k, held over [t_k, t_k + T).
/// Saturation, the slack guard and the rate limit are off (small signals).
struct DiscreteController {
  Eigen::MatrixXd A, B;     ///< (nw x nw), (nw x 3)
  Eigen::RowVectorXd C, D;  ///< (nw), (3)
};

/// What `linearize` reports of one of a law's loops.
struct LoopReport {
  struct Parameter {
    std::string key;    ///< JSON key, with its unit ("kp_V_per_N")
    std::string label;  ///< in the text report's heading ("PID kp")
    std::string unit;   ///< in the text report ("V/N"); empty: not in the heading
    double value;
  };
  struct PoleSet {
    std::string key;      ///< JSON key ("poles")
    std::string caption;  ///< text ("outer loop open")
    ClosedLoop loop;
    /// Sampled control: the law at its control steps (period 1/sample_rate_hz).
    std::optional<DiscreteController> sampled;
  };
  std::string key;    ///< JSON key ("tension_loop")
  std::string title;  ///< text heading ("tension-loop")
  std::vector<Parameter> parameters;
  std::vector<PoleSet> pole_sets;
  int noise_set = -1;          ///< the pole set whose noise gain is reported; -1: none
  double sample_period = 0.0;  ///< of the noise (sampled control) [s]; 0: no noise gain
};

/// A refusal of the law's check: the key to blame and why.
using CheckFailure = std::function<void(const std::string& key, const std::string& why)>;

class ControlLaw {
 public:
  virtual ~ControlLaw() = default;
  virtual const char* name() const = 0;      ///< its `controller.type`
  virtual const char* summary() const = 0;   ///< one line for `tethersim keys` and the README

  /// Its keys against each other and against the sampling (`sampled`):
  /// calls `fail` on the first refusal.
  virtual void check(const Model& m, bool sampled, const CheckFailure& fail) const = 0;

  // ---- continuous control ----
  virtual SignalSet reads() const = 0;
  virtual int states(const ControllerParams& c) const = 0;
  /// Consistent initial states at t = 0.
  virtual void initial_states(const Model& m, const ControlSignals& s, double* x) const = 0;
  /// The tension reference [N]; NaN when the law has none.
  virtual double reference(const Model& m, const ControlSignals& s) const = 0;
  /// The command before the motor's limit [V].
  virtual double command(const Model& m, const ControlSignals& s, const double* x) const = 0;
  /// The states' rows F_k = x'_k - f_k(s, x, U), U the applied voltage [V].
  virtual void residual(const Model& m, const ControlSignals& s, const double* x, const double* xp, double U,
                        double* F) const = 0;
  /// Row-major (1 + states) x (plant_columns + states) into `out` (zeroed by
  /// the caller): row 0 is dU_cmd/dy, the rows after it dF_k/dy + cj dF_k/dy'
  /// with the applied voltage's dU/dy (0 when saturated).
  virtual void jacobian(const Model& m, const ControlJacobianInput& in, double* out) const = 0;

  // ---- sampled control ----
  virtual std::unique_ptr<SampledLaw> sampled(const Model& m, double period) const = 0;

  // ---- linear form ----
  /// The loops `linearize` reports; none when the law has no linear form.
  virtual std::vector<LoopReport> linear_loops(const Model& m, const LinearPlant& p) const = 0;
};

/// The law of a `controller.type`; throws std::invalid_argument naming the
/// known ones for any other.
const ControlLaw& control_law(const std::string& type);
/// Every known `controller.type`, the default first.
std::vector<std::string> control_law_names();

}  // namespace tethersim
