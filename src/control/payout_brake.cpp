/// A viscous pay-out brake: `controller.type = "payout_brake"`,
///   U = c_b dl/dt, saturated at the motor's limit,
/// with c_b = controller.brake_gain [V/(m/s)] and l the deployed length.
/// The motor resists the pay-out in proportion to its speed, the passive
/// law of the tether-deployment literature (an eddy-current brake): no
/// tension sensor, no vision, no reference. Continuous, it has no states;
/// sampled, it reads the encoder's pay-out rate (the difference of its last
/// two readings, eq. 19). Its linear form closes U_s = c_b (-R phi_dot)
/// around eq. 11.
#include <limits>

#include "tethersim/control/controller.hpp"

namespace tethersim {
namespace {

class PayoutBrakeSampled final : public SampledLaw {
 public:
  explicit PayoutBrakeSampled(const Model& m) : gain_(m.controller.brake_gain), limit_(m.motor.voltage_limit) {}
  ControlOutput update(const ControlSignals& s) override {
    return {saturate(gain_ * s.payout_rate, limit_), std::numeric_limits<double>::quiet_NaN()};
  }

 private:
  double gain_, limit_;
};

class PayoutBrake final : public ControlLaw {
 public:
  const char* name() const override { return "payout_brake"; }
  const char* summary() const override { return "a viscous pay-out brake: U = brake_gain dl/dt"; }

  void check(const Model& m, bool /*sampled*/, const CheckFailure& fail) const override {
    if (m.controller.enabled && m.controller.brake_gain <= 0.0)
      fail("controller.brake_gain", "controller.type = \"payout_brake\" needs a brake_gain > 0 [V/(m/s)]");
  }

  SignalSet reads() const override { return {false, false, true}; }
  int states(const ControllerParams&) const override { return 0; }
  void initial_states(const Model&, const ControlSignals&, double*) const override {}
  double reference(const Model&, const ControlSignals&) const override {
    return std::numeric_limits<double>::quiet_NaN();
  }
  double command(const Model& m, const ControlSignals& s, const double*) const override {
    return m.controller.brake_gain * s.payout_rate;
  }
  void residual(const Model&, const ControlSignals&, const double*, const double*, double, double*) const override {}

  void jacobian(const Model& m, const ControlJacobianInput& in, double* out) const override {
    for (int k = 0; k < in.plant_columns; ++k)
      out[k] = m.controller.brake_gain * in.d_payout_rate[static_cast<size_t>(k)];
  }

  std::unique_ptr<SampledLaw> sampled(const Model& m, double) const override {
    return std::make_unique<PayoutBrakeSampled>(m);
  }

  std::vector<LoopReport> linear_loops(const Model& m, const LinearPlant& p) const override {
    const double cb = m.controller.brake_gain;
    LoopReport r;
    r.key = "brake_loop";
    r.title = "pay-out brake";
    r.parameters = {{"brake_gain_V_per_m_s", "brake gain", "V/(m/s)", cb}};
    // x' = (A + c_b b p) x; the brake reads no tension, so noise on the
    // measured tension does not enter (g = 0).
    ClosedLoop L{p.A + cb * p.b * p.payout_rate, Eigen::VectorXd::Zero(4), p.tension};
    // Sampled: the encoder's rate (l_k - l_{k-1})/T, so w = [l_{k-1}] and
    // U_s,k = c_b (l_k - w_k)/T.
    std::optional<DiscreteController> sampled;
    if (m.controller.sample_rate_hz > 0.0) {
      const double T = 1.0 / m.controller.sample_rate_hz;
      DiscreteController k{Eigen::MatrixXd::Zero(1, 1), Eigen::MatrixXd::Zero(1, 3), Eigen::RowVectorXd::Constant(1, -cb / T),
                           Eigen::RowVectorXd::Zero(3)};
      k.B(0, 2) = 1.0;
      k.D(2) = cb / T;
      sampled = std::move(k);
    }
    r.pole_sets.push_back({"poles", "U_s = brake_gain dl/dt", std::move(L), std::move(sampled)});
    return {r};
  }
};

}  // namespace

const ControlLaw& payout_brake_law() {
  static const PayoutBrake law;
  return law;
}

}  // namespace tethersim
