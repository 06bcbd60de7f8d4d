#pragma once
/// @file hold_response.hpp
/// The drum and motor's linear response to the zero-order-held voltage of
/// sampled control, taken out of what IDA integrates.
///
/// At every control step t_k the held voltage U jumps. In the armature
/// equation L dI/dt = U - r I - n K_t omega the jump starts a transient of
/// L/r = 0.13 ms, and through the drum's inertia and the tether's damping
/// (R^2 c, the fastest of the drum's terms) it puts kinks in I and omega.
/// IDA's error test then cuts its order and step at every t_k and builds
/// them back over tens of steps per 5 ms hold (docs/benchmarks.md, the
/// realistic sample).
///
/// The state IDA integrates is written y = y_r + u(t), with u the exact
/// solution of the drum and motor rows of the DAE linearised at the start of
/// an epoch (the last restart of IDA):
/// @f[ M \dot u = -G u + b (U(t) - U_0), \qquad u(t_0) = 0, @f]
/// where G = dF/dy and M = dF/dy' on the block {phi, omega, I} (the bodies
/// and beads held), and b = dF/dU picks the armature row. The substitution
/// is exact for any u: IDA solves F(t, y_r + u, y_r' + u') = 0, so the
/// answer is the DAE's own whatever the linearisation; what the choice of u
/// buys is smoothness: u carries every jump of U and its fast response, and
/// y_r sees only the residual nonlinearity, a smooth function of the state.
/// u is continuous at t_k (only its input jumps), so IDA is never restarted
/// at a control step.
///
/// u is propagated in the eigenbasis of A = -M^-1 G: q = V^-1 u, each mode
/// exactly q_i(s) = e^{lambda_i s} q_i(0) + s phi_1(lambda_i s) beta_i dU.
#include <Eigen/Core>
#include <complex>
#include <limits>
#include <vector>

namespace tethersim {

class Plant;
struct DiscreteState;

class HoldResponse {
 public:
  /// Linearises the drum and motor block of `p` at (t0, y, y') and starts an
  /// epoch with u(t0) = 0 and U_0 = `U0` (NaN: the held voltage). With the
  /// drum locked, or a block whose eigenvectors are near-dependent, a smaller
  /// block ({omega, I}, then {I}) is used.
  /// `beads` > 0 (simulation.hold_beads): the block also holds the first
  /// `beads` beads of a lumped tether (their positions and velocities), so
  /// that u carries the chain's response next to the drum too.
  void start(const Plant& p, double t0, const double* y, const double* yp, const DiscreteState& ds, int beads = 0,
             double U0 = std::numeric_limits<double>::quiet_NaN());
  /// Switches the response off (u = 0): continuous control, or no epoch.
  void clear() {
    n_ = 0;
    cache_valid_ = false;
  }
  /// A new held voltage U from t on. u stays continuous at t.
  void hold(double t, double U);
  /// Right after start() at a restart: u takes over the block's fast modes
  /// (Re lambda < -kFastModeRate) from y' = `yp`, the DAE's consistent
  /// derivative at t0, so that y_r' has no component along them. A fast
  /// transient under way at t0 (the armature's, after the drum sticks) then
  /// decays in u, in closed form, instead of in what IDA integrates. To first
  /// order in the slow forcing's rate over lambda, which this leaves in y_r.
  void take_fast_modes(const double* yp);
  /// y += u(t) and, when yp is not null, yp += u'(t), on the block's entries.
  void add(double t, double* y, double* yp) const;
  /// y -= u(t), yp -= u'(t): from the DAE's state to IDA's.
  void subtract(double t, double* y, double* yp) const;
  bool active() const { return n_ > 0; }
  /// The block's size (0 when inactive).
  int size() const { return n_; }

 private:
  using cplx = std::complex<double>;
  /// Modal coordinates at t, s = t - t_k.
  void modes(double s, std::vector<cplx>& q) const;
  /// u(t) and u'(t) into the cache.
  void evaluate(double t) const;
  /// Takes x' = A x + b dU on `index` as the epoch's block, unless its
  /// eigenvectors are near-dependent. Whether it did.
  bool adopt(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, const std::vector<int>& index);
  /// The block {phi, omega, I} and the first `beads` beads; whether usable.
  bool with_beads(const Plant& p, const std::vector<double>& G, const std::vector<double>& GM, int beads);

  int n_ = 0;                        ///< block size
  std::vector<int> index_;           ///< state indices of the block
  std::vector<cplx> lambda_;         ///< eigenvalues of A [1/s]
  Eigen::MatrixXcd V_;               ///< eigenvectors (columns)
  std::vector<cplx> beta_;           ///< V^-1 M^-1 b [state units per V s]
  std::vector<cplx> q0_;             ///< modal coordinates at t_k
  double tk_ = 0.0;                  ///< start of the current hold [s]
  double dU_ = 0.0;                  ///< U - U_0 over the current hold [V]
  double U0_ = 0.0;                  ///< held voltage at the epoch's start [V]
  // u and u' at the last t add() was called with (one run, one thread).
  mutable std::vector<cplx> q_;      ///< modal coordinates, scratch
  mutable bool cache_valid_ = false;
  mutable double cache_t_ = 0.0;
  mutable std::vector<double> cache_u_, cache_ud_;
};

}  // namespace tethersim
