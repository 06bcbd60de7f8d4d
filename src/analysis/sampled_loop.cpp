/// @file sampled_loop.cpp
/// A sampled law around eq. 11 at its control steps: the zero-order-hold
/// plant, the vision's delay line, the law's DiscreteController; its z-plane
/// poles and its classical margins.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unsupported/Eigen/MatrixFunctions>

#include "tethersim/analysis/linearize.hpp"

namespace tethersim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

/// Frequencies of the margin search: log-spaced from 1e-7 of the Nyquist
/// rate, where the loop's integrators dominate, to just below it (the
/// Nyquist rate itself is checked apart: L is real there).
constexpr int kGridPoints = 8000;
constexpr double kLowestFraction = 1e-7;
/// Bisection steps refining a crossing between grid points (2^-60 of a step).
constexpr int kBisections = 60;

}  // namespace

SampledLoop close_sampled_loop(const LinearPlant& p, const DiscreteController& k, double T, int delay) {
  // The deployed length is a state only when the law reads it.
  const bool length = k.B.col(2).squaredNorm() > 0.0 || k.D(2) != 0.0;
  const int nx = length ? 5 : 4, nw = static_cast<int>(k.A.rows()), n = nx + nw + delay;
  // Zero-order hold: exp([[Aa, ba], [0, 0]] T) = [[Phi, Gamma], [0, 1]].
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(nx + 1, nx + 1);
  aug.topLeftCorner<4, 4>() = p.A;
  if (length) aug.block<1, 4>(4, 0) = p.payout_rate;
  aug.block<4, 1>(0, nx) = p.b;
  const Eigen::MatrixXd E = (aug * T).exp();
  // Measurements m_k = [delta v (after the delay line), F_T, l] as rows over s.
  Eigen::MatrixXd meas = Eigen::MatrixXd::Zero(3, n);
  if (delay > 0) meas(0, nx + nw + delay - 1) = 1.0;
  else meas.block<1, 4>(0, 0) = p.delta_v;
  meas.block<1, 4>(1, 0) = p.tension;
  if (length) meas(2, 4) = 1.0;
  SampledLoop L;
  L.period = T;
  L.delay = delay;
  L.A = Eigen::MatrixXd::Zero(n, n);
  L.A.topLeftCorner(nx, nx) = E.topLeftCorner(nx, nx);
  L.A.block(nx, 0, nw, n) = k.B * meas;
  L.A.block(nx, nx, nw, nw) += k.A;
  for (int j = 0; j < delay; ++j) {
    const int row = nx + nw + j;
    if (j == 0) L.A.block(row, 0, 1, 4) = p.delta_v;
    else L.A(row, row - 1) = 1.0;
  }
  L.b = Eigen::VectorXd::Zero(n);
  L.b.head(nx) = E.topRightCorner(nx, 1);
  L.c = k.D * meas;
  L.c.segment(nx, nw) += k.C;
  return L;
}

std::vector<std::complex<double>> sampled_poles(const SampledLoop& L) {
  const Eigen::VectorXcd ev = Eigen::EigenSolver<Eigen::MatrixXd>(L.closed()).eigenvalues();
  std::vector<std::complex<double>> out(ev.data(), ev.data() + ev.size());
  std::sort(out.begin(), out.end(), [](auto x, auto y) { return std::abs(x) > std::abs(y); });
  return out;
}

PoleEquivalent pole_equivalent(std::complex<double> z, double T) {
  PoleEquivalent e;
  if (z == 0.0) {
    e.s = {-std::numeric_limits<double>::infinity(), 0.0};
    return e;
  }
  e.s = std::log(z) / T;
  const double r = std::abs(e.s);
  e.damping = r > 0.0 ? -e.s.real() / r : 1.0;
  e.frequency_hz = std::abs(e.s.imag()) / (2.0 * kPi);
  return e;
}

std::complex<double> loop_gain(const SampledLoop& L, double f) {
  const std::complex<double> z = std::polar(1.0, 2.0 * kPi * f * L.period);
  const Eigen::Index n = L.A.rows();
  const Eigen::MatrixXcd M = z * Eigen::MatrixXcd::Identity(n, n) - L.A.cast<std::complex<double>>();
  const Eigen::VectorXcd x = M.partialPivLu().solve(L.b.cast<std::complex<double>>());
  return -(L.c.cast<std::complex<double>>() * x)(0);
}

LoopMargins loop_margins(const SampledLoop& L) {
  LoopMargins m{kNaN, kNaN, kNaN, kNaN};
  const double nyquist = 0.5 / L.period;
  auto freq = [&](int i) { return nyquist * std::pow(kLowestFraction, 1.0 - static_cast<double>(i) / kGridPoints); };
  // A crossing of g between f0 and f1 (g(f0), g(f1) of opposite signs), refined.
  auto refine = [&](double f0, double f1, auto g) {
    double g0 = g(f0);
    for (int it = 0; it < kBisections; ++it) {
      const double fm = 0.5 * (f0 + f1), gm = g(fm);
      if ((gm < 0.0) == (g0 < 0.0)) f0 = fm, g0 = gm;
      else f1 = fm;
    }
    return 0.5 * (f0 + f1);
  };
  auto im = [&](double f) { return loop_gain(L, f).imag(); };
  auto mag = [&](double f) { return std::log(std::abs(loop_gain(L, f))); };
  auto phase_crossover = [&](double f) {
    const double gm = 1.0 / std::abs(loop_gain(L, f));
    if (!(gm >= m.gain_margin)) m.gain_margin = gm, m.phase_crossover_hz = f;
  };
  auto gain_crossover = [&](double f) {
    const double pm = 180.0 - std::abs(std::arg(loop_gain(L, f))) * 180.0 / kPi;
    if (!(pm >= m.phase_margin_deg)) m.phase_margin_deg = pm, m.gain_crossover_hz = f;
  };
  std::complex<double> prev = loop_gain(L, freq(0));
  for (int i = 1; i < kGridPoints; ++i) {
    const std::complex<double> now = loop_gain(L, freq(i));
    if ((prev.imag() < 0.0) != (now.imag() < 0.0)) {
      const double f = refine(freq(i - 1), freq(i), im);
      if (loop_gain(L, f).real() < 0.0) phase_crossover(f);
    }
    if ((std::abs(prev) < 1.0) != (std::abs(now) < 1.0)) gain_crossover(refine(freq(i - 1), freq(i), mag));
    prev = now;
  }
  // At the Nyquist rate z = -1 and L is real.
  if (loop_gain(L, nyquist).real() < 0.0) phase_crossover(nyquist);
  return m;
}

}  // namespace tethersim
