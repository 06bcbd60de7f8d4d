#include "tethersim/model/kelvin.hpp"

namespace tethersim {

SegmentKinematics segment_kinematics(const Vec3& ra, const Vec3& rb, const Vec3& va, const Vec3& vb,
                                     double rest_length, double rest_length_rate) {
  SegmentKinematics s;
  const Vec3 d = rb - ra;
  s.length = d.norm();
  // Two nodes of a slack stretch may pass through each other: a segment of
  // zero length has no direction and, being slack, needs none.
  s.e = s.length > 0.0 ? Vec3(d / s.length) : Vec3::Zero();
  s.w = vb - va;
  s.delta = s.length - rest_length;
  s.delta_dot = s.e.dot(s.w) - rest_length_rate;
  return s;
}

SegmentForceJacobian segment_force_jacobian(const SegmentKinematics& s, const KelvinCoefficients& kc,
                                            double rest_length, double tension) {
  SegmentForceJacobian j;
  // de/dd = (I - e e^T)/|d|
  const Mat3 P = (Mat3::Identity() - s.e * s.e.transpose()) / s.length;
  j.dT_dd = kc.k * s.e.transpose() + kc.c * s.w.transpose() * P;
  j.dT_dw = kc.c * s.e.transpose();
  // k = EA/l and c = sigma EA/l both scale as 1/l.
  j.dT_dl = -(kc.k * s.delta + kc.c * s.delta_dot) / rest_length - kc.k;
  j.dT_dldot = -kc.c;
  j.df_dd = s.e * j.dT_dd + tension * P;
  j.df_dw = s.e * j.dT_dw;
  j.df_dl = s.e * j.dT_dl;
  j.df_dldot = s.e * j.dT_dldot;
  return j;
}

}  // namespace tethersim
