#pragma once
/// @file linearize.hpp
/// The linearised model of paper §3 (eq. 10-14) and its control-system analysis.
///
/// State x = [delta_dot, phi_dot, delta, i_a], input u = [F, U_s], output
/// y = [delta_v, F_T]; x' = A x + B u, y = C x (eq. 11), with k = EA/l and
/// c = sigma k at the case's deployed length, M = (m1 + m2)/(m1 m2):
/// @f[ A = \begin{bmatrix} -c(M + R^2/J) & -bR/J & -k(M + R^2/J) & i K_e \eta R/J \\ %
///        -cR/J & -b/J & -kR/J & i K_e \eta/J \\ 1 & 0 & 0 & 0 \\ %
///        0 & -i K_e/L_a & 0 & -r_a/L_a \end{bmatrix},\quad
///     B = \begin{bmatrix} 1/m_1 & 0 \\ 0 & 0 \\ 0 & 0 \\ 0 & 1/L_a \end{bmatrix},\quad %
///     C = \begin{bmatrix} 1 & -R & 0 & 0 \\ c & 0 & k & 0 \end{bmatrix} @f]
/// Friction offset (eq. 10). Eq. 7 subtracts tau_c + R f_c from the drum
/// torque, so i_a = I_a - s (tau_c + R f_c)/(eta i K_e) and
/// U_s = U - r_a s (tau_c + R f_c)/(eta i K_e), with s = sgn(phi_dot) at the
/// operating point. The paper prints (tau_c - R f_c): a sign slip.
#include <Eigen/Dense>
#include <complex>
#include <vector>

#include "tethersim/control/controller.hpp"
#include "tethersim/control/law.hpp"
#include "tethersim/model.hpp"

namespace tethersim {

/// A rational function num(s)/den(s), coefficients highest power first.
struct Rational {
  std::vector<double> num;
  std::vector<double> den;
  std::complex<double> operator()(std::complex<double> s) const;
  double dc_gain() const;  ///< num(0)/den(0); inf when den(0) = 0
};

/// Polynomial helpers (coefficients highest power first).
std::vector<double> poly_mul(const std::vector<double>& a, const std::vector<double>& b);
std::vector<double> poly_sub(const std::vector<double>& a, const std::vector<double>& b);
std::complex<double> poly_eval(const std::vector<double>& p, std::complex<double> s);

struct RankReport {
  int rank = 0;
  std::vector<double> singular_values;         ///< of the equilibrated matrix
  std::vector<double> raw_singular_values;     ///< of the matrix as built
  double tolerance = 0.0;                      ///< threshold on the equilibrated singular values
};

struct LinearModel {
  Eigen::Matrix4d A;
  Eigen::Matrix<double, 4, 2> B;
  Eigen::Matrix<double, 2, 4> C;
  double k = 0.0, c = 0.0;                 ///< stiffness [N/m], damping [N/(m/s)] at the operating point
  double friction_sign = 1.0;              ///< s = sgn(phi_dot) at the operating point
  double current_offset = 0.0;             ///< I_a - i_a [A] (eq. 10, corrected sign)
  double voltage_offset = 0.0;             ///< U - U_s [V]
  double drum_rate = 0.0;                  ///< operating phi_dot [rad/s]
};

/// A, B, C of eq. 11 from the case parameters. The operating point pays out
/// tether at the case's initial relative speed: phi_dot = -|delta_v0|/R.
LinearModel linear_model(const Model& m);

/// Controllability (eq. 13) and observability (eq. 14) matrices.
Eigen::Matrix<double, 4, 8> controllability_matrix(const LinearModel& lm);
Eigen::Matrix<double, 8, 4> observability_matrix(const LinearModel& lm);

/// Rank by SVD after row and column equilibration (which leaves the rank
/// unchanged): singular values above max(rows, cols) * eps * sigma_max count.
RankReport numerical_rank(const Eigen::MatrixXd& M);

/// W(s) = C (sI - A)^-1 B as rational entries sharing den = det(sI - A)
/// (Faddeev-LeVerrier).
std::vector<std::vector<Rational>> transfer_function(const LinearModel& lm);

/// Transmission zeros: finite generalised eigenvalues of the Rosenbrock pencil.
std::vector<std::complex<double>> transmission_zeros(const LinearModel& lm);

/// Feed-forward decoupler K(s) = adj W(s): W K = det(W) I is diagonal.
struct Decoupler {
  std::vector<std::vector<Rational>> K;  ///< 2x2
  Rational diagonal;                     ///< each diagonal entry of W K
};
Decoupler decoupler(const std::vector<std::vector<Rational>>& W);

/// The plant of eq. 11 as a law sees it: the input U_s's column of B and the
/// rows of delta v, F_T and the pay-out rate dl/dt = -R phi_dot.
LinearPlant linear_plant(const LinearModel& lm);

/// Eigenvalues of a closed loop, by increasing modulus [1/s].
std::vector<std::complex<double>> loop_poles(const ClosedLoop& L);

/// Standard deviation of the tether's tension F_T per unit standard
/// deviation of white noise on the measured tension, sampled and held at
/// sample_period [s] (its spectral density sample_period below the Nyquist
/// rate), through a closed loop: its stationary covariance, from its
/// Lyapunov equation. NaN when the loop is not asymptotically stable (no
/// stationary variance).
double loop_noise_gain(const ClosedLoop& L, double sample_period);

/// A sampled law around eq. 11 at its control steps: the plant under a
/// zero-order hold of period T (x_{k+1} = Phi x_k + Gamma U_s,k, exact for
/// the linear plant; with l' = dl/dt as a fifth state when the law reads the
/// deployed length), the vision's latency as `delay` registers on delta v
/// (delta v measured at step k is delta v_{k-delay}), and the law's
/// DiscreteController. Broken at U_s: s_{k+1} = A s_k + b v_k, U_s,k = c s_k;
/// closed, v = U_s.
struct SampledLoop {
  double period = 0.0;
  int delay = 0;
  Eigen::MatrixXd A;
  Eigen::VectorXd b;
  Eigen::RowVectorXd c;
  Eigen::MatrixXd closed() const { return A + b * c; }
};
SampledLoop close_sampled_loop(const LinearPlant& p, const DiscreteController& k, double period, int delay);

/// The closed loop's z-plane poles, by decreasing modulus.
std::vector<std::complex<double>> sampled_poles(const SampledLoop& L);

/// A z-plane pole as the continuous one it samples: s = ln(z)/T [1/s], its
/// damping ratio -Re s/|s| and damped frequency |Im s|/(2 pi) [Hz]; s is
/// -inf (damping 1) for z = 0, a deadbeat pole.
struct PoleEquivalent {
  std::complex<double> s;
  double damping = 1.0, frequency_hz = 0.0;
};
PoleEquivalent pole_equivalent(std::complex<double> z, double period);

/// Classical margins of a sampled loop from the loop gain
/// L(e^{jwT}) = -c (zI - A)^-1 b over 0 < w <= pi/T (negative feedback:
/// the closed loop's poles are the zeros of 1 + L): the gain margin
/// 1/|L| at the phase crossover where it is least (L real and negative:
/// the factor on the law's output that puts a pole on the unit circle) and
/// the phase margin 180 deg - |arg L|, arg L in (-180, 180] deg, at the gain
/// crossover (|L| = 1) where it is least (the phase change that puts L on
/// -1). NaN where the loop has no such crossing (an infinite margin).
struct LoopMargins {
  double gain_margin = 0.0;          ///< [-]
  double phase_crossover_hz = 0.0;   ///< [Hz]
  double phase_margin_deg = 0.0;     ///< [deg]
  double gain_crossover_hz = 0.0;    ///< [Hz]
};
LoopMargins loop_margins(const SampledLoop& L);
/// The loop gain L(e^{jwT}) at w = 2 pi f.
std::complex<double> loop_gain(const SampledLoop& L, double frequency_hz);

/// Poles of the double loop closed around eq. 11 [1/s]: the continuous PID
/// U_s = kp e + ki z + kd (e - e_f)/tau_d on e = F_T,ref - F_T, with z' = e
/// and the derivative's filter state e_f' = (e - e_f)/tau_d, and
/// F_T,ref = K_Tp delta v (eq. 16, F held at 0). With the outer loop open
/// one pole is the free relative motion's 0; closed, it is eq. 17's
/// -lambda, moved by the inner loop's lag. Six poles with kd > 0, five without.
std::vector<std::complex<double>> tension_loop_poles(const LinearModel& lm, const LoopGains& k);

/// loop_noise_gain of the double loop.
double tension_noise_gain(const LinearModel& lm, const LoopGains& k, double sample_period);

/// A of the nonlinear N = 1 DAE at the operating point, by central
/// differences, reduced to x = [delta_dot, phi_dot, delta, i_a].
Eigen::Matrix4d numerical_state_matrix(const Model& m);

}  // namespace tethersim
