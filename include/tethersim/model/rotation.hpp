#pragma once
/// @file rotation.hpp
/// Rotations by a quaternion q = [w, x, y, z] (scalar first, body to
/// inertial), with their derivatives in q.
///
/// The rotation of x is written R(q) x = Q(q, x) / |q|^2 with the quadratic
/// Q(q, x) = (w^2 - v.v) x + 2 (v.x) v + 2 w (v x x), v = [x, y, z]: a proper
/// rotation for every q != 0, so the attitude is q/|q| and a q whose norm has
/// drifted by the integration error still rotates exactly. The kinematics
/// q' = q (x) [0, omega] / 2 keeps |q| constant (d|q|^2/dt = 0).
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace tethersim {

using Quat = Eigen::Vector4d;  ///< [w, x, y, z]
using Mat34 = Eigen::Matrix<double, 3, 4>;

/// R(q) x, body to inertial.
Eigen::Vector3d rotate(const Quat& q, const Eigen::Vector3d& x);
/// R(q)^T x, inertial to body.
Eigen::Vector3d rotate_back(const Quat& q, const Eigen::Vector3d& x);
/// d(R(q) x)/dq at fixed x.
Mat34 rotate_jacobian(const Quat& q, const Eigen::Vector3d& x);
/// d(R(q)^T x)/dq at fixed x.
Mat34 rotate_back_jacobian(const Quat& q, const Eigen::Vector3d& x);
/// The matrix R(q).
Eigen::Matrix3d rotation_matrix(const Quat& q);
/// [a]x: the cross-product matrix, [a]x b = a x b.
Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& a);
/// The product a (x) b: R(a (x) b) = R(a) R(b).
Quat quat_product(const Quat& a, const Quat& b);
/// The unit quaternion of a proper rotation matrix (w >= 0).
Quat quat_of_matrix(const Eigen::Matrix3d& R);

/// A body's principal frame. The case gives the inertia tensor in a body
/// frame of the user's; the plant integrates the body in the frame of its
/// principal axes, where the tensor is diagonal. axes (P) has the principal
/// axes as columns, in the user's body frame (x_user = P x_principal, a
/// proper rotation), and q_axes is its quaternion.
struct PrincipalFrame {
  Eigen::Vector3d moments = Eigen::Vector3d::Zero();  ///< principal moments [kg m^2]
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Quat q_axes = Quat(1.0, 0.0, 0.0, 0.0);
  bool identity = true;  ///< the user's axes are principal (no products of inertia): nothing is turned
};
/// The principal frame of the tensor with diagonal `diagonal` and
/// off-diagonal entries `products` = [Ixy, Ixz, Iyz].
PrincipalFrame principal_frame(const Eigen::Vector3d& diagonal, const Eigen::Vector3d& products);

}  // namespace tethersim
