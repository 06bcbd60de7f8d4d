/// The paper's double closed loop (eq. 15-17, Fig. 2) as a law:
/// `controller.type = "double_loop"`. Continuous: the PID's integral z and
/// (kd > 0) the derivative's filter state e_f are DAE states. Sampled: the
/// DiscretePid with the reference's shaping, the hold phase and the gain
/// schedule (controller.hpp). Linear: the loops closed around eq. 11.

#include "tethersim/control/controller.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

/// e = F_Tref - F_T,meas [N].
double tension_error(const Model& m, const ControlSignals& s) { return tension_reference(m, s.delta_v) - s.tension; }

class DoubleLoopSampled final : public SampledLaw {
 public:
  DoubleLoopSampled(const Model& m, double period)
      : m_(m), pid_(m.controller, m.motor.voltage_limit, period), shaper_(m.controller, period), hold_(m.controller) {}

  ControlOutput update(const ControlSignals& s) override {
    ControlOutput out;
    out.reference = shaper_.update(tension_reference(m_, s.delta_v), s.tension);
    const double h = hold_.update(out.reference);
    if (hold_.began()) pid_.rescale_integral_for_gain(h);
    // The scheduled gains use the encoder's deployed length (eq. 19).
    out.voltage = pid_.update(out.reference - s.tension, s.tension, scheduled_gains(m_, s.deployed_length).scaled(h));
    return out;
  }

 private:
  const Model& m_;
  DiscretePid pid_;
  ReferenceShaper shaper_;
  HoldPhase hold_;
};

class DoubleLoop final : public ControlLaw {
 public:
  const char* name() const override { return "double_loop"; }
  const char* summary() const override {
    return "the paper's double loop: F_Tref = K_Tp delta v + K_m F (eq. 16), a PID on F_Tref - F_T";
  }

  void check(const Model& m, bool sampled, const CheckFailure& fail) const override;

  SignalSet reads() const override { return {true, true, false}; }
  int states(const ControllerParams& c) const override { return 1 + (c.kd > 0.0 ? 1 : 0); }

  void initial_states(const Model& m, const ControlSignals& s, double* x) const override {
    // The integral starts at zero; the derivative's filter at the error, so
    // that there is no derivative kick at t = 0.
    x[0] = 0.0;
    if (m.controller.kd > 0.0) x[1] = tension_error(m, s);
  }

  double reference(const Model& m, const ControlSignals& s) const override { return tension_reference(m, s.delta_v); }

  double command(const Model& m, const ControlSignals& s, const double* x) const override {
    const ControllerParams& c = m.controller;
    const double e = tension_error(m, s);
    double u = c.kp * e + c.ki * x[0];
    if (c.kd > 0.0) u += c.kd * (e - x[1]) / c.derivative_filter;
    return u;
  }

  /// z' - e - (U - U_cmd)/(ki T_t) (back-calculation anti-windup) and
  /// e_f' - (e - e_f)/tau_d.
  void residual(const Model& m, const ControlSignals& s, const double* x, const double* xp, double U,
                double* F) const override {
    const ControllerParams& c = m.controller;
    const double err = tension_error(m, s);
    double dz = err;
    if (c.anti_windup && c.ki > 0.0) dz += (U - command(m, s, x)) / (c.ki * c.tracking_time());
    F[0] = xp[0] - dz;
    if (c.kd > 0.0) F[1] = xp[1] - (err - x[1]) / c.derivative_filter;
  }

  void jacobian(const Model& m, const ControlJacobianInput& in, double* out) const override;

  std::unique_ptr<SampledLaw> sampled(const Model& m, double period) const override {
    return std::make_unique<DoubleLoopSampled>(m, period);
  }

  std::vector<LoopReport> linear_loops(const Model& m, const LinearPlant& p) const override;

 private:
  /// The loop with the gains the sampled controller uses at the case's
  /// deployed length (unless controller.schedule_length is set), times `factor`.
  static LoopReport loop(const Model& m, const LinearPlant& p, double factor);
};

void DoubleLoop::check(const Model& m, bool sampled, const CheckFailure& fail) const {
  const ControllerParams& c = m.controller;
  if (c.enabled && c.kp == 0.0 && c.ki == 0.0 && c.kd == 0.0)
    fail("controller.kp", "the controller is enabled but kp, ki and kd are all zero");
  for (auto [key, v] : {std::pair{"controller.slack_threshold", c.slack_threshold},
                        {"controller.tension_floor", c.tension_floor},
                        {"controller.reference_filter", c.reference_filter},
                        {"controller.reference_rate_limit", c.reference_rate_limit},
                        {"controller.schedule_length", c.schedule_length},
                        {"controller.hold_tension", c.hold_tension},
                        {"controller.slack_hysteresis", c.slack_hysteresis}})
    if (v > 0.0 && !sampled)
      fail(key, "this controller extension needs sampled control: set controller.sample_rate_hz > 0");
  if (c.slack_hysteresis > 0.0 && c.slack_threshold <= 0.0)
    fail("controller.slack_hysteresis", "a hysteresis of the slack guard needs controller.slack_threshold > 0 [N]");
  if (c.hold_gain != 1.0 && c.hold_tension <= 0.0)
    fail("controller.hold_gain", "a hold-phase gain needs controller.hold_tension > 0 [N] to begin the phase");
  // The floor's bound: m1 m2/(m1 + m2) d(delta v)/dt = K_m F - F_T (eq. 17
  // before the outer loop), so a held tension above K_m F closes the bodies.
  const double KmF = m.K_m() * m.platform.thrust;
  if (c.tension_floor > KmF)
    fail("controller.tension_floor",
         "a pretension floor of " + number_text(c.tension_floor) + " N exceeds K_m F = " + number_text(KmF) +
             " N (m2/(m1+m2) times platform.thrust): a held tension above K_m F accelerates the bodies toward "
             "each other (eq. 17)");
}

void DoubleLoop::jacobian(const Model& m, const ControlJacobianInput& in, double* out) const {
  const ControllerParams& c = m.controller;
  const int P = in.plant_columns, cols = P + states(c);
  const bool filter = c.kd > 0.0;
  const int kIntegral = P, kFilter = P + 1;
  // de/dy = K_Tp d(delta v)/dy - dF_T,meas/dy (the sensor's bias is a constant).
  std::vector<double> ge(static_cast<size_t>(cols), 0.0);
  for (int k = 0; k < P; ++k)
    ge[static_cast<size_t>(k)] = -in.d_tension[static_cast<size_t>(k)] + c.outer_gain * in.d_delta_v[static_cast<size_t>(k)];
  // dU_cmd/dy
  const double kd_tau = filter ? c.kd / c.derivative_filter : 0.0;
  double* gu = out;
  for (int k = 0; k < cols; ++k) gu[k] = (c.kp + kd_tau) * ge[static_cast<size_t>(k)];
  gu[kIntegral] += c.ki;
  if (filter) gu[kFilter] -= kd_tau;
  const bool aw = c.anti_windup && c.ki > 0.0;
  const double aw_gain = aw ? 1.0 / (c.ki * c.tracking_time()) : 0.0;
  double* z = out + cols;
  double* f = out + 2 * cols;
  for (int k = 0; k < cols; ++k) {
    const double dU = in.saturated ? 0.0 : gu[k];
    z[k] = -(ge[static_cast<size_t>(k)] + aw_gain * (dU - gu[k]));  // z' - e - aw (U - U_cmd)
    if (filter) f[k] = -(ge[static_cast<size_t>(k)] / c.derivative_filter);
  }
  z[kIntegral] += in.cj;
  if (filter) f[kFilter] += in.cj + 1.0 / c.derivative_filter;
}

LoopReport DoubleLoop::loop(const Model& m, const LinearPlant& p, double factor) {
  const ControllerParams& cp = m.controller;
  const PidGains g = scheduled_gains(m, m.tether.deployed_length).scaled(factor);
  LoopGains k{g.kp, g.ki, g.kd, cp.derivative_filter, 0.0};
  LoopReport r;
  r.key = "tension_loop";
  r.title = "tension-loop";
  r.parameters = {{"kp_V_per_N", "PID kp", "V/N", k.kp},
                  {"ki_V_per_N_s", "ki", "V/(N s)", k.ki},
                  {"kd_V_s_per_N", "kd", "V s/N", k.kd}};
  const bool sampled = cp.sample_rate_hz > 0.0;
  const double T = sampled ? 1.0 / cp.sample_rate_hz : 0.0;
  auto discrete = [&]() { return sampled ? std::optional(discrete_double_loop(cp, k, T)) : std::nullopt; };
  r.pole_sets.push_back({"poles", "outer loop open", close_double_loop(p, k), discrete()});
  k.outer_gain = cp.outer_gain;
  r.pole_sets.push_back(
      {"double_loop_poles", "with the outer loop closed (eq. 16)", close_double_loop(p, k), discrete()});
  // White noise on the measured tension reaches the tether through the
  // closed loops; only sampled control has a control period to give it.
  if (sampled) {
    r.noise_set = 1;
    r.sample_period = T;
  }
  return r;
}

std::vector<LoopReport> DoubleLoop::linear_loops(const Model& m, const LinearPlant& p) const {
  std::vector<LoopReport> out{loop(m, p, 1.0)};
  // With controller.hold_tension set, the hold phase's loop too.
  const ControllerParams& cp = m.controller;
  if (cp.hold_tension > 0.0) {
    LoopReport h = loop(m, p, cp.hold_gain);
    h.key = "hold_phase";
    h.title = "hold phase (below " + number_text(cp.hold_tension) + " N, gains x " + number_text(cp.hold_gain) + ")";
    h.parameters.push_back({"hold_tension_N", "", "", cp.hold_tension});
    h.parameters.push_back({"hold_gain", "", "", cp.hold_gain});
    out.push_back(std::move(h));
  }
  return out;
}

}  // namespace

ClosedLoop close_double_loop(const LinearPlant& p, const LoopGains& k) {
  // x' = A x + b U_s, F_T = c1 x, delta v = c0 x; the error
  // e = K_Tp delta v - (F_T + n) = -ce x - n with ce = c1 - K_Tp c0, and
  // U_s = kp e + ki z + (kd/tau)(e - e_f), z' = e, e_f' = (e - e_f)/tau.
  const int n = k.kd > 0.0 ? 6 : 5;
  const Eigen::Vector4d b = p.b;
  const Eigen::RowVector4d ce = p.tension - k.outer_gain * p.delta_v;
  const double kde = k.kd > 0.0 ? k.kd / k.derivative_filter : 0.0;
  ClosedLoop L{Eigen::MatrixXd::Zero(n, n), Eigen::VectorXd::Zero(n), Eigen::RowVectorXd::Zero(n)};
  L.M.topLeftCorner<4, 4>() = p.A - (k.kp + kde) * b * ce;
  L.M.block<4, 1>(0, 4) = k.ki * b;
  L.M.block<1, 4>(4, 0) = -ce;
  L.g.head<4>() = -(k.kp + kde) * b;
  L.g(4) = -1.0;
  if (n == 6) {
    L.M.block<4, 1>(0, 5) = -kde * b;
    L.M.block<1, 4>(5, 0) = -ce / k.derivative_filter;
    L.M(5, 5) = -1.0 / k.derivative_filter;
    L.g(5) = -1.0 / k.derivative_filter;
  }
  L.f.head<4>() = p.tension;
  return L;
}

const ControlLaw& double_loop_law() {
  static const DoubleLoop law;
  return law;
}

}  // namespace tethersim
