#include "tethersim/model/rotation.hpp"

#include <Eigen/Eigenvalues>

namespace tethersim {
namespace {

/// Q(q, x) = (w^2 - v.v) x + 2 (v.x) v + 2 w (v x x) and its derivative in q;
/// `sign` = -1 gives the conjugate's (R^T).
Eigen::Vector3d quadratic(const Quat& q, const Eigen::Vector3d& x, double sign) {
  const double w = q[0];
  const Eigen::Vector3d v = sign * q.tail<3>();
  return (w * w - v.squaredNorm()) * x + 2.0 * v.dot(x) * v + 2.0 * w * v.cross(x);
}

Mat34 quadratic_jacobian(const Quat& q, const Eigen::Vector3d& x, double sign) {
  const double w = q[0];
  const Eigen::Vector3d v = sign * q.tail<3>();
  Mat34 J;
  J.col(0) = 2.0 * w * x + 2.0 * v.cross(x);
  // d/dv = -2 x v^T + 2 v x^T + 2 (v.x) I - 2 w [x]x, times d v / d q_v = sign.
  J.rightCols<3>() = sign * (-2.0 * x * v.transpose() + 2.0 * v * x.transpose() +
                             2.0 * v.dot(x) * Eigen::Matrix3d::Identity() - 2.0 * w * cross_matrix(x));
  return J;
}

Mat34 normalised_jacobian(const Quat& q, const Eigen::Vector3d& x, double sign) {
  // d(Q/s)/dq = dQ/dq / s - Q (2 q^T) / s^2, s = |q|^2.
  const double s = q.squaredNorm();
  return quadratic_jacobian(q, x, sign) / s - quadratic(q, x, sign) * (2.0 * q.transpose()) / (s * s);
}

}  // namespace

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0;
  return m;
}

Eigen::Vector3d rotate(const Quat& q, const Eigen::Vector3d& x) { return quadratic(q, x, 1.0) / q.squaredNorm(); }

Eigen::Vector3d rotate_back(const Quat& q, const Eigen::Vector3d& x) {
  return quadratic(q, x, -1.0) / q.squaredNorm();
}

Mat34 rotate_jacobian(const Quat& q, const Eigen::Vector3d& x) { return normalised_jacobian(q, x, 1.0); }

Mat34 rotate_back_jacobian(const Quat& q, const Eigen::Vector3d& x) { return normalised_jacobian(q, x, -1.0); }

Eigen::Matrix3d rotation_matrix(const Quat& q) {
  Eigen::Matrix3d R;
  for (int j = 0; j < 3; ++j) R.col(j) = rotate(q, Eigen::Vector3d::Unit(j));
  return R;
}

Quat quat_product(const Quat& a, const Quat& b) {
  const Eigen::Vector3d va = a.tail<3>(), vb = b.tail<3>();
  Quat out;
  out[0] = a[0] * b[0] - va.dot(vb);
  out.tail<3>() = a[0] * vb + b[0] * va + va.cross(vb);
  return out;
}

Quat quat_of_matrix(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);  // Shepperd's method
  Quat out(q.w(), q.x(), q.y(), q.z());
  return out[0] < 0.0 ? Quat(-out) : out;
}

PrincipalFrame principal_frame(const Eigen::Vector3d& diagonal, const Eigen::Vector3d& products) {
  PrincipalFrame f;
  f.moments = diagonal;
  if (products.isZero(0.0)) return f;  // exactly the user's axes
  Eigen::Matrix3d I;
  I << diagonal[0], products[0], products[1], products[0], diagonal[1], products[2], products[1], products[2],
      diagonal[2];
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
  f.moments = es.eigenvalues();
  f.axes = es.eigenvectors();
  if (f.axes.determinant() < 0.0) f.axes.col(2) = -f.axes.col(2);  // a proper rotation
  f.q_axes = quat_of_matrix(f.axes);
  f.identity = false;
  return f;
}

}  // namespace tethersim
