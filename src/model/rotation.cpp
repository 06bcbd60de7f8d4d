#include "tethersim/model/rotation.hpp"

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

}  // namespace tethersim
