#include "tethersim/numerics/hold_response.hpp"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "tethersim/model/plant.hpp"

namespace tethersim {
namespace {

/// Largest condition number of the eigenvector matrix accepted: beyond it the
/// block is close to defective and the modal sum loses digits (1e8 leaves
/// about 8 of double's 16 for u, which is itself a correction to y).
constexpr double kMaxEigenvectorCondition = 1e8;

/// Modes decaying faster than this [1/s] are what take_fast_modes moves into
/// u: e^-5 within a 5 ms hold. The armature's (r_a/L = 7.7e3 1/s in the
/// paper's motor) is one; the drum and tether's (-65 +- 134j 1/s in the Fig. 4
/// case) are not, and a slack drum's phi mode (lambda = 0) must not be.
constexpr double kFastModeRate = 1e3;

/// phi_1(z) = (e^z - 1) / z, by its series where the quotient cancels.
std::complex<double> phi1(std::complex<double> z) {
  if (std::abs(z) < 0.5) {
    // 14 terms: the next, 0.5^14 / 15!, is below 1e-16.
    std::complex<double> sum = 1.0, term = 1.0;
    for (int k = 2; k <= 15; ++k) {
      term *= z / static_cast<double>(k);
      sum += term;
    }
    return sum;
  }
  return (std::exp(z) - 1.0) / z;
}

/// dF_row/dy_col + cj dF_row/dy'_col from the plant's sparse Jacobian values.
double entry(const Plant& p, const std::vector<double>& values, int row, int col) {
  const auto& cp = p.pattern().col_ptr();
  const auto& ri = p.pattern().row_index();
  for (int64_t k = cp[static_cast<size_t>(col)]; k < cp[static_cast<size_t>(col) + 1]; ++k)
    if (ri[static_cast<size_t>(k)] == row) return values[static_cast<size_t>(k)];
  return 0.0;
}

}  // namespace

bool HoldResponse::adopt(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, const std::vector<int>& index) {
  const int n = static_cast<int>(index.size());
  if (!A.allFinite() || !b.allFinite()) return false;
  Eigen::EigenSolver<Eigen::MatrixXd> es(A);
  if (es.info() != Eigen::Success) return false;
  const Eigen::MatrixXcd V = es.eigenvectors();
  Eigen::JacobiSVD<Eigen::MatrixXcd> svd(V);
  const auto sv = svd.singularValues();
  if (!(sv(n - 1) > 0.0) || sv(0) / sv(n - 1) > kMaxEigenvectorCondition) return false;
  const Eigen::VectorXcd beta = V.partialPivLu().solve(b.cast<std::complex<double>>());
  n_ = n;
  index_ = index;
  V_ = V;
  lambda_.resize(static_cast<size_t>(n));
  beta_.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    lambda_[static_cast<size_t>(i)] = es.eigenvalues()(i);
    beta_[static_cast<size_t>(i)] = beta(i);
  }
  q0_.assign(static_cast<size_t>(n), cplx(0.0));
  q_.resize(static_cast<size_t>(n));
  cache_u_.resize(static_cast<size_t>(n));
  cache_ud_.resize(static_cast<size_t>(n));
  return true;
}

void HoldResponse::start(const Plant& p, double t0, const double* y, const double* yp, const DiscreteState& ds,
                         int beads, double U0) {
  n_ = 0;
  cache_valid_ = false;
  tk_ = t0;
  dU_ = 0.0;
  U0_ = std::isnan(U0) ? ds.held_voltage : U0;
  const StateLayout& L = p.layout();
  std::vector<double> G(p.pattern().row_index().size()), GM(G.size());
  p.jacobian(t0, 0.0, y, yp, ds, G.data());
  p.jacobian(t0, 1.0, y, yp, ds, GM.data());
  if (!ds.drum_locked && beads > 0 && L.beads() > 0 && with_beads(p, G, GM, std::min(beads, L.beads()))) return;
  const std::array<int, 3> full{L.drum_angle(), L.drum_rate(), L.current()};
  // Blocks from the largest down: {phi, omega, I}, {omega, I}, {I}.
  for (int first = ds.drum_locked ? 2 : 0; first < 3; ++first) {
    const int n = 3 - first;
    Eigen::MatrixXd A(n, n);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
    bool ok = true;
    for (int i = 0; i < n; ++i) {
      const int r = full[static_cast<size_t>(first + i)];
      const double m = entry(p, GM, r, r) - entry(p, G, r, r);
      if (!(m > 0.0)) ok = false;
      for (int j = 0; j < n; ++j) {
        const int c = full[static_cast<size_t>(first + j)];
        if (i != j && entry(p, GM, r, c) != entry(p, G, r, c)) ok = false;  // M must be diagonal
        A(i, j) = -entry(p, G, r, c) / m;
      }
      if (r == L.current()) b(i) = 1.0 / m;  // dF_I/dU = -1
    }
    if (ok && adopt(A, b, std::vector<int>(full.begin() + first, full.end()))) return;
  }
}

bool HoldResponse::with_beads(const Plant& p, const std::vector<double>& G, const std::vector<double>& GM,
                              int beads) {
  const StateLayout& L = p.layout();
  std::vector<int> index{L.drum_angle(), L.drum_rate(), L.current()};
  for (int k = 1; k <= beads; ++k) {
    for (int a = 0; a < 3; ++a) index.push_back(L.pos(k, a));
    for (int a = 0; a < 3; ++a) index.push_back(L.vel(k, a));
  }
  const int n = static_cast<int>(index.size());
  // M dy_b' + G dy_b = e_I dU on the block (the rest of the state held):
  // M is taken whole and solved, not assumed diagonal as on the drum's block.
  Eigen::MatrixXd Gb(n, n), Mb(n, n);
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double g = entry(p, G, index[static_cast<size_t>(i)], index[static_cast<size_t>(j)]);
      Gb(i, j) = g;
      Mb(i, j) = entry(p, GM, index[static_cast<size_t>(i)], index[static_cast<size_t>(j)]) - g;
    }
    if (index[static_cast<size_t>(i)] == L.current()) e(i) = 1.0;  // dF_I/dU = -1
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(Mb);
  if (!lu.isInvertible()) return false;
  return adopt(-lu.solve(Gb), lu.solve(e), index);
}

void HoldResponse::modes(double s, std::vector<cplx>& q) const {
  for (int i = 0; i < n_; ++i) {
    const cplx z = lambda_[static_cast<size_t>(i)] * s;
    q[static_cast<size_t>(i)] = std::exp(z) * q0_[static_cast<size_t>(i)] +
                                s * phi1(z) * beta_[static_cast<size_t>(i)] * dU_;
  }
}

void HoldResponse::hold(double t, double U) {
  if (n_ == 0) return;
  cache_valid_ = false;
  modes(t - tk_, q_);
  q0_.swap(q_);  // q_ is scratch
  tk_ = t;
  dU_ = U - U0_;
}

void HoldResponse::take_fast_modes(const double* yp) {
  if (n_ == 0) return;
  Eigen::VectorXcd d(n_);
  for (int i = 0; i < n_; ++i) d(i) = yp[index_[static_cast<size_t>(i)]];
  const Eigen::VectorXcd w = V_.partialPivLu().solve(d);  // y' in the modes
  for (int i = 0; i < n_; ++i) {
    const cplx l = lambda_[static_cast<size_t>(i)];
    q0_[static_cast<size_t>(i)] = l.real() < -kFastModeRate ? w(i) / l : cplx(0.0);
  }
  cache_valid_ = false;
}

void HoldResponse::subtract(double t, double* y, double* yp) const {
  if (n_ == 0) return;
  evaluate(t);
  for (int i = 0; i < n_; ++i) {
    y[index_[static_cast<size_t>(i)]] -= cache_u_[static_cast<size_t>(i)];
    yp[index_[static_cast<size_t>(i)]] -= cache_ud_[static_cast<size_t>(i)];
  }
}

void HoldResponse::evaluate(double t) const {
  // IDA evaluates the residual, the Jacobian and the roots at the same t
  // several times (Newton iterations, root checks): u(t) is computed once.
  if (!(t == cache_t_ && cache_valid_)) {
    modes(t - tk_, q_);
    const std::vector<cplx>& q = q_;
    for (int i = 0; i < n_; ++i) {
      cplx u = 0.0, ud = 0.0;
      for (int j = 0; j < n_; ++j) {
        const cplx v = V_(i, j);
        u += v * q[static_cast<size_t>(j)];
        ud += v * (lambda_[static_cast<size_t>(j)] * q[static_cast<size_t>(j)] + beta_[static_cast<size_t>(j)] * dU_);
      }
      cache_u_[static_cast<size_t>(i)] = u.real();
      cache_ud_[static_cast<size_t>(i)] = ud.real();
    }
    cache_t_ = t;
    cache_valid_ = true;
  }
}

void HoldResponse::add(double t, double* y, double* yp) const {
  if (n_ == 0) return;
  evaluate(t);
  for (int i = 0; i < n_; ++i) {
    y[index_[static_cast<size_t>(i)]] += cache_u_[static_cast<size_t>(i)];
    if (yp) yp[index_[static_cast<size_t>(i)]] += cache_ud_[static_cast<size_t>(i)];
  }
}

}  // namespace tethersim
