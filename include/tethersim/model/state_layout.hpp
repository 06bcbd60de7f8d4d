#pragma once
/// @file state_layout.hpp
/// Every offset into the DAE state y. No index arithmetic anywhere else.
///
/// Node n = 0 is the platform (the tether's exit point rides with it), nodes
/// 1..N-1 are the tether beads, node N is the target. Each node holds its
/// position and velocity (6 entries, contiguous, so the Jacobian is block
/// banded in the node index). The drum angle phi, drum rate omega and armature
/// current I_a follow, then the controller states when the controller is on,
/// then for each rigid body (platform, target; model.hpp's BodyParams::rigid)
/// its attitude quaternion q = [w, x, y, z] and body-frame angular velocity.
#include <array>
#include <cstddef>
#include <vector>

namespace tethersim {

struct Model;

class StateLayout {
 public:
  StateLayout() = default;
  /// Layout for N segments; `controller_states` extra differential states;
  /// `rigid`: whether the platform (0) and the target (1) carry attitude.
  StateLayout(int segments, int controller_states, std::array<bool, 2> rigid = {false, false});
  explicit StateLayout(const Model& model);

  int segments() const { return segments_; }
  int nodes() const { return segments_ + 1; }        ///< platform, beads, target
  int beads() const { return segments_ - 1; }
  int platform_node() const { return 0; }
  int target_node() const { return segments_; }

  int pos(int node, int axis = 0) const { return 6 * node + axis; }      ///< r_node [m]
  int vel(int node, int axis = 0) const { return 6 * node + 3 + axis; }  ///< v_node [m/s]
  int drum_angle() const { return 6 * nodes(); }                        ///< phi [rad]
  int drum_rate() const { return 6 * nodes() + 1; }                     ///< omega [rad/s]
  int current() const { return 6 * nodes() + 2; }                      ///< I_a [A]
  int controller(int k) const { return 6 * nodes() + 3 + k; }           ///< controller state k
  int controller_states() const { return controller_states_; }
  /// Body 0 is the platform (node 0), body 1 the target (node N).
  bool rigid(int body) const { return rigid_[static_cast<std::size_t>(body)]; }
  int body_node(int body) const { return body == 0 ? 0 : segments_; }
  /// The rigid body at node n, or -1 (a bead, or a point-mass body).
  int rigid_body_at(int node) const {
    if (node == 0 && rigid_[0]) return 0;
    if (node == segments_ && rigid_[1]) return 1;
    return -1;
  }
  int attitude(int body, int k = 0) const { return body_base(body) + k; }      ///< q_k [-]
  int body_rate(int body, int k = 0) const { return body_base(body) + 4 + k; }  ///< omega_k, body frame [rad/s]
  /// The four attitude indices of a rigid body, then (with_rate) its three rates.
  std::vector<int> body_columns(int body, bool with_rate) const {
    std::vector<int> c;
    for (int k = 0; k < (with_rate ? 7 : 4); ++k) c.push_back(attitude(body, 0) + k);
    return c;
  }
  int size() const { return 6 * nodes() + 3 + controller_states_ + 7 * ((rigid_[0] ? 1 : 0) + (rigid_[1] ? 1 : 0)); }

  /// IDA's id vector: 1 for a differential component, 0 for an algebraic one.
  std::vector<double> differential_id() const;

 private:
  int body_base(int body) const {
    return 6 * nodes() + 3 + controller_states_ + (body == 1 && rigid_[0] ? 7 : 0);
  }
  int segments_ = 1;
  int controller_states_ = 0;
  std::array<bool, 2> rigid_{false, false};
};

}  // namespace tethersim
