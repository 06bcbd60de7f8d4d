#include "tethersim/analysis/linearize.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "tethersim/errors.hpp"
#include "tethersim/model/plant.hpp"

namespace tethersim {

std::complex<double> poly_eval(const std::vector<double>& p, std::complex<double> s) {
  std::complex<double> v = 0.0;
  for (double c : p) v = v * s + c;
  return v;
}

std::vector<double> poly_mul(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.empty() || b.empty()) return {};
  std::vector<double> r(a.size() + b.size() - 1, 0.0);
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

std::vector<double> poly_sub(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::max(a.size(), b.size());
  std::vector<double> r(n, 0.0);
  for (size_t i = 0; i < a.size(); ++i) r[n - a.size() + i] += a[i];
  for (size_t i = 0; i < b.size(); ++i) r[n - b.size() + i] -= b[i];
  return r;
}

std::complex<double> Rational::operator()(std::complex<double> s) const { return poly_eval(num, s) / poly_eval(den, s); }

double Rational::dc_gain() const {
  const double d = den.empty() ? 0.0 : den.back();
  const double n = num.empty() ? 0.0 : num.back();
  if (d == 0.0) return n == 0.0 ? std::numeric_limits<double>::quiet_NaN() : std::copysign(INFINITY, n);
  return n / d;
}

LinearModel linear_model(const Model& m) {
  const TetherParams& t = m.tether;
  const DrumParams& d = m.drum;
  const MotorParams& mo = m.motor;
  if (m.platform.fixed) throw InputError("linearize: platform.fixed = true has no finite m1 for eq. 11");
  LinearModel lm;
  lm.k = t.EA() / t.deployed_length;  // eq. 9 at the case's deployed length
  lm.c = t.damping;                   // c = sigma k there
  const double m1 = m.platform.mass, m2 = m.target.mass;
  const double M = (m1 + m2) / (m1 * m2);
  const double R = d.radius, J = d.inertia, b = d.viscous_friction;
  const double iKe = mo.reduction * mo.torque_constant, eta = mo.efficiency;
  const double k = lm.k, c = lm.c;
  lm.A << -c * (M + R * R / J), -b * R / J, -k * (M + R * R / J), iKe * eta * R / J,  //
      -c * R / J, -b / J, -k * R / J, iKe * eta / J,                                 //
      1.0, 0.0, 0.0, 0.0,                                                           //
      0.0, -iKe / mo.inductance, 0.0, -mo.resistance / mo.inductance;
  lm.B << 1.0 / m1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0 / mo.inductance;
  lm.C << 1.0, -R, 0.0, 0.0, c, 0.0, k, 0.0;
  const double dv0 = (m.platform.velocity - m.target.velocity)
                         .dot((m.platform.position - m.target.position).normalized());
  lm.drum_rate = -std::abs(dv0) / R;
  lm.friction_sign = lm.drum_rate < 0.0 ? -1.0 : 1.0;
  lm.current_offset = lm.friction_sign * (d.coulomb_torque + R * d.roller_friction) / (eta * iKe);
  lm.voltage_offset = mo.resistance * lm.current_offset;
  return lm;
}


LinearPlant linear_plant(const LinearModel& lm) {
  LinearPlant p;
  p.A = lm.A;
  p.b = lm.B.col(1);
  p.delta_v = lm.C.row(0);
  p.tension = lm.C.row(1);
  p.payout_rate = Eigen::RowVector4d(0.0, lm.C(0, 1), 0.0, 0.0);  // C's delta v row is [1, -R, 0, 0]
  return p;
}

std::vector<std::complex<double>> tension_loop_poles(const LinearModel& lm, const LoopGains& k) {
  return loop_poles(close_double_loop(linear_plant(lm), k));
}

double tension_noise_gain(const LinearModel& lm, const LoopGains& k, double sample_period) {
  return loop_noise_gain(close_double_loop(linear_plant(lm), k), sample_period);
}

std::vector<std::complex<double>> loop_poles(const ClosedLoop& L) {
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(L.M).eigenvalues();
  std::vector<std::complex<double>> out(ev.data(), ev.data() + ev.size());
  std::sort(out.begin(), out.end(), [](auto x, auto y) { return std::abs(x) < std::abs(y); });
  return out;
}

double loop_noise_gain(const ClosedLoop& L, double sample_period) {
  const Eigen::Index n = L.M.rows();
  // Without asymptotic stability (a pole on or right of the imaginary axis,
  // as K_Tp = 0 leaves the free relative motion's) there is no stationary
  // variance to give.
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(L.M).eigenvalues();
  const double scale = std::max(1.0, ev.cwiseAbs().maxCoeff());
  if (!ev.allFinite() || ev.real().maxCoeff() >= -1e-12 * scale) return std::numeric_limits<double>::quiet_NaN();
  // Stationary covariance P of x' = M x + g w, w white of spectral density
  // Ts (a held sample sequence of unit variance, below its Nyquist rate):
  // M P + P M^T + Ts g g^T = 0, solved as (I (x) M + M (x) I) vec P = -vec Q.
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n * n, n * n);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < n; ++j) {
      K.block(i * n, j * n, n, n) += I(i, j) * L.M;
      K.block(i * n, j * n, n, n) += L.M(i, j) * I;
    }
  const Eigen::MatrixXd Q = sample_period * L.g * L.g.transpose();
  const Eigen::VectorXd p = K.fullPivLu().solve(-Eigen::Map<const Eigen::VectorXd>(Q.data(), n * n));
  const Eigen::MatrixXd P = Eigen::Map<const Eigen::MatrixXd>(p.data(), n, n);
  return std::sqrt(std::max(0.0, (L.f * P * L.f.transpose())(0, 0)));
}

Eigen::Matrix<double, 4, 8> controllability_matrix(const LinearModel& lm) {
  Eigen::Matrix<double, 4, 8> M;
  Eigen::Matrix<double, 4, 2> blk = lm.B;
  for (int k = 0; k < 4; ++k) {
    M.block<4, 2>(0, 2 * k) = blk;
    blk = lm.A * blk;
  }
  return M;
}

Eigen::Matrix<double, 8, 4> observability_matrix(const LinearModel& lm) {
  Eigen::Matrix<double, 8, 4> N;
  Eigen::Matrix<double, 2, 4> blk = lm.C;
  for (int k = 0; k < 4; ++k) {
    N.block<2, 4>(2 * k, 0) = blk;
    blk = blk * lm.A;
  }
  return N;
}

RankReport numerical_rank(const Eigen::MatrixXd& M0) {
  RankReport r;
  Eigen::JacobiSVD<Eigen::MatrixXd> raw(M0);
  for (int i = 0; i < raw.singularValues().size(); ++i) r.raw_singular_values.push_back(raw.singularValues()[i]);
  // Equilibrate: alternately scale rows and columns to unit max-norm. A
  // diagonal scaling on either side is a change of units and keeps the rank.
  Eigen::MatrixXd M = M0;
  for (int sweep = 0; sweep < 20; ++sweep) {
    for (int i = 0; i < M.rows(); ++i) {
      const double n = M.row(i).cwiseAbs().maxCoeff();
      if (n > 0.0) M.row(i) /= n;
    }
    for (int j = 0; j < M.cols(); ++j) {
      const double n = M.col(j).cwiseAbs().maxCoeff();
      if (n > 0.0) M.col(j) /= n;
    }
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M);
  const auto& s = svd.singularValues();
  r.tolerance = static_cast<double>(std::max(M.rows(), M.cols())) * std::numeric_limits<double>::epsilon() *
                (s.size() ? s[0] : 0.0);
  for (int i = 0; i < s.size(); ++i) {
    r.singular_values.push_back(s[i]);
    if (s[i] > r.tolerance) ++r.rank;
  }
  return r;
}

std::vector<std::vector<Rational>> transfer_function(const LinearModel& lm) {
  // Faddeev-LeVerrier: adj(sI - A) = sum_{k=1..n} M_k s^(n-k), det(sI - A) = sum c_k s^k.
  const int n = 4;
  std::vector<double> den(n + 1, 0.0);
  den[0] = 1.0;
  std::vector<Eigen::Matrix4d> Mk;
  Eigen::Matrix4d Mprev = Eigen::Matrix4d::Zero();
  double cprev = 1.0;
  for (int k = 1; k <= n; ++k) {
    const Eigen::Matrix4d Mcur = lm.A * Mprev + cprev * Eigen::Matrix4d::Identity();
    const double ck = -(lm.A * Mcur).trace() / k;
    Mk.push_back(Mcur);
    den[static_cast<size_t>(k)] = ck;
    Mprev = Mcur;
    cprev = ck;
  }
  std::vector<std::vector<Rational>> W(2, std::vector<Rational>(2));
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) {
      std::vector<double> num;
      for (int k = 0; k < n; ++k) num.push_back((lm.C * Mk[static_cast<size_t>(k)] * lm.B)(i, j));
      // Drop exact leading zeros (structural), keep the rest as computed.
      size_t first = 0;
      while (first + 1 < num.size() && num[first] == 0.0) ++first;
      W[i][j].num.assign(num.begin() + static_cast<long>(first), num.end());
      W[i][j].den = den;
    }
  return W;
}

std::vector<std::complex<double>> transmission_zeros(const LinearModel& lm) {
  // det [[sI - A, -B], [C, 0]] = 0: the pencil (P, Q) with P = [[A, B], [C, 0]], Q = diag(I, 0).
  Eigen::Matrix<double, 6, 6> P = Eigen::Matrix<double, 6, 6>::Zero(), Q = Eigen::Matrix<double, 6, 6>::Zero();
  P.block<4, 4>(0, 0) = lm.A;
  P.block<4, 2>(0, 4) = lm.B;
  P.block<2, 4>(4, 0) = lm.C;
  Q.block<4, 4>(0, 0) = Eigen::Matrix4d::Identity();
  Eigen::GeneralizedEigenSolver<Eigen::MatrixXd> ges(P, Q);
  std::vector<std::complex<double>> z;
  const auto& alpha = ges.alphas();
  const auto& beta = ges.betas();
  const double scale = P.cwiseAbs().maxCoeff();
  for (int i = 0; i < alpha.size(); ++i)
    if (std::abs(beta[i]) > 1e-12 * std::abs(alpha[i]) && std::abs(beta[i]) > 1e-300)
      if (std::abs(alpha[i] / beta[i]) < 1e12 * scale) z.push_back(alpha[i] / beta[i]);
  return z;
}

Decoupler decoupler(const std::vector<std::vector<Rational>>& W) {
  Decoupler d;
  d.K.assign(2, std::vector<Rational>(2));
  auto neg = [](std::vector<double> p) {
    for (double& c : p) c = -c;
    return p;
  };
  d.K[0][0] = {W[1][1].num, W[1][1].den};
  d.K[0][1] = {neg(W[0][1].num), W[0][1].den};
  d.K[1][0] = {neg(W[1][0].num), W[1][0].den};
  d.K[1][1] = {W[0][0].num, W[0][0].den};
  d.diagonal.num = poly_sub(poly_mul(W[0][0].num, W[1][1].num), poly_mul(W[0][1].num, W[1][0].num));
  d.diagonal.den = poly_mul(W[0][0].den, W[0][0].den);
  return d;
}

namespace {

/// The N = 1 plant along x, drum free, at the operating point of
/// linear_model(), seen through eq. 11's state x = [delta_dot, phi_dot,
/// delta, i_a]: the target at rest at the origin (the centre-of-mass motion
/// decouples).
class ReducedPlant {
 public:
  explicit ReducedPlant(const Model& m0)
      : m_(reduced(m0)), lm_(linear_model(m0)), plant_(m_), L_(plant_.layout()), n_(L_.size()) {
    plant_.initial_state(y0_, yp0_, ds_);
    ds_.segment[0] = SegmentMode::Taut;
    ds_.drum_locked = false;
  }

  const LinearModel& linear() const { return lm_; }

  /// x'(x): y' from the residual, F = M y' - f(y) with M diagonal, then x' = T y'.
  Eigen::Vector4d xdot(const Eigen::Vector4d& x) const {
    const std::vector<double> y = y_of(x);
    const size_t n = static_cast<size_t>(n_);
    std::vector<double> zero(n, 0.0), F(n), Fe(n), yp(n);
    plant_.residual(0.0, y.data(), zero.data(), ds_, F.data());
    for (size_t i = 0; i < n; ++i) {
      std::vector<double> e = zero;
      e[i] = 1.0;
      plant_.residual(0.0, y.data(), e.data(), ds_, Fe.data());
      const double Mii = Fe[i] - F[i];
      yp[i] = -F[i] / Mii;
    }
    const double R = m_.drum.radius;
    auto at = [&](int k) { return yp[static_cast<size_t>(k)]; };
    Eigen::Vector4d d;
    d[0] = at(L_.vel(0)) - at(L_.vel(1)) + R * at(L_.drum_rate());
    d[1] = at(L_.drum_rate());
    d[2] = at(L_.pos(0)) - at(L_.pos(1)) + R * at(L_.drum_angle());
    d[3] = at(L_.current());
    return d;
  }

 private:
  static Model reduced(const Model& m0) {
    Model m = m0;
    m.tether.segments = 1;
    m.drum.brake = false;
    m.controller.enabled = false;
    m.platform.thrust = 0.0;
    m.platform.fixed = false;
    m.platform.position = Vec3(m0.tether.deployed_length, 0, 0);
    m.target.position = Vec3::Zero();
    return m;
  }

  std::vector<double> y_of(const Eigen::Vector4d& x) const {
    std::vector<double> y = y0_;
    const double R = m_.drum.radius, L0 = m_.tether.length_total;
    const double phi = y0_[static_cast<size_t>(L_.drum_angle())];
    const double omega = x[1];
    y[static_cast<size_t>(L_.pos(0))] = x[2] + L0 - phi * R;  // x1 - x2 = L0 - phi R + delta
    y[static_cast<size_t>(L_.vel(0))] = x[0] - R * omega;     // v1 - v2 = delta_dot - R phi_dot
    y[static_cast<size_t>(L_.pos(1))] = 0.0;
    y[static_cast<size_t>(L_.vel(1))] = 0.0;
    y[static_cast<size_t>(L_.drum_rate())] = omega;
    y[static_cast<size_t>(L_.current())] = x[3] + lm_.current_offset;
    return y;
  }

  Model m_;
  LinearModel lm_;
  Plant plant_;
  const StateLayout& L_;
  int n_;
  std::vector<double> y0_, yp0_;
  DiscreteState ds_;
};

}  // namespace

Eigen::Matrix4d numerical_state_matrix(const Model& m0) {
  const ReducedPlant p(m0);
  // Operating point: taut at rest length with no strain rate, paying out at lm.drum_rate.
  const double drum_rate = p.linear().drum_rate;
  const Eigen::Vector4d x0(0.0, drum_rate, 0.0, 0.0);
  Eigen::Matrix4d An;
  // The reduced map is affine in x except for the regularised Coulomb sign,
  // flat away from omega = 0: differences as large as 1e-3 of each state's
  // scale carry no truncation error and keep rounding (eps |x'| / h, with
  // |x'| ~ 3e4 A/s in the current row) near 1e-9.
  const double scale[4] = {1.0, std::max(1.0, std::abs(drum_rate)), 0.1, 1.0};
  for (int j = 0; j < 4; ++j) {
    const double h = 1e-3 * scale[j];
    Eigen::Vector4d xp = x0, xm = x0;
    xp[j] += h;
    xm[j] -= h;
    An.col(j) = (p.xdot(xp) - p.xdot(xm)) / (2 * h);
  }
  return An;
}

}  // namespace tethersim
