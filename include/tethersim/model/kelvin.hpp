#pragma once
/// @file kelvin.hpp
/// The tension-only Kelvin segment (paper eq. 8-9) and its derivatives.
///
/// For a segment from node a to node b with unstretched length l:
/// @f[ d = r_b - r_a,\quad e = d/|d|,\quad \delta = |d| - l,\quad
///     \dot\delta = e\cdot(v_b - v_a) - \dot l @f]
/// @f[ T = k\delta + c\dot\delta \ \text{(taut)},\qquad T = 0\ \text{(slack)},
///     \qquad k = EA/l,\ c = \sigma k @f]
/// The strain rate subtracts the rate of change of the rest length, so paying
/// tether out at the speed the bodies separate leaves the tension unchanged.
/// Whether a segment is taut is a discrete mode switched by root finding; a
/// slack segment carries no force at all, elastic or damping.
#include <Eigen/Core>

namespace tethersim {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// Geometry and rates of one segment.
struct SegmentKinematics {
  Vec3 e;              ///< unit vector from a to b [-] (0 at zero length)
  Vec3 w;              ///< relative velocity v_b - v_a [m/s]
  double length;       ///< stretched length |d| [m]
  double delta;        ///< elongation |d| - l [m]
  double delta_dot;    ///< elongation rate [m/s]
};

/// Kinematics of a segment. At zero length e = 0 (only a slack segment can
/// be that short: a taut one is longer than its rest length).
SegmentKinematics segment_kinematics(const Vec3& ra, const Vec3& rb, const Vec3& va, const Vec3& vb,
                                     double rest_length, double rest_length_rate);

/// Stiffness and damping of a segment of rest length l (eq. 9).
struct KelvinCoefficients {
  double k;  ///< EA/l [N/m]
  double c;  ///< sigma k [N/(m/s)]
};

inline KelvinCoefficients kelvin_coefficients(double EA, double sigma, double rest_length) {
  const double k = EA / rest_length;
  return {k, sigma * k};
}

/// The Kelvin force k delta + c delta_dot (the tension when taut) [N].
inline double kelvin_force(const SegmentKinematics& s, const KelvinCoefficients& kc) {
  return kc.k * s.delta + kc.c * s.delta_dot;
}

/// Derivatives of the force vector f = T e (the pull on node a; node b feels -f)
/// with respect to d = r_b - r_a, w = v_b - v_a, the rest length l and its rate.
struct SegmentForceJacobian {
  Mat3 df_dd;          ///< [N/m]
  Mat3 df_dw;          ///< [N/(m/s)]
  Vec3 df_dl;          ///< [N/m]
  Vec3 df_dldot;       ///< [N/(m/s)]
  Eigen::RowVector3d dT_dd;  ///< tension gradient [N/m]
  Eigen::RowVector3d dT_dw;  ///< [N/(m/s)]
  double dT_dl;        ///< [N/m]
  double dT_dldot;     ///< [N/(m/s)]
};

/// Force derivatives of a taut segment with rest length l and tension T.
SegmentForceJacobian segment_force_jacobian(const SegmentKinematics& s, const KelvinCoefficients& kc,
                                            double rest_length, double tension);

}  // namespace tethersim
