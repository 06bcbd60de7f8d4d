#pragma once
/// @file plant.hpp
/// The space-tethered combination as one DAE in residual form
/// F(t, y, y') = 0 (paper eq. 1-9, generalised to N lumped segments in 3-D).
///
/// Bodies and beads (node n, mass m_n, net tether force f_n):
/// @f[ \dot r_n - v_n = 0,\qquad m_n \dot v_n - f_n = 0 @f]
/// with the platform also pushed by the thrust F along the tether (eq. 1).
/// Drum and motor (eq. 3, 4, 7), with F_{Tl} = F_T + f_c\,\mathrm{sgn}(\omega):
/// @f[ \dot\varphi - \omega = 0,\qquad
///     J\dot\omega + b\omega - \eta i K_e I_a + (\tau_c + R f_c)\,s(\omega) + R F_T = 0 @f]
/// @f[ L_a \dot I_a - U + i K_e \omega + r_a I_a = 0 @f]
/// where s(omega) = tanh(omega/omega_s) regularises sgn(omega) (drum.coulomb_smoothing),
/// and phi measures the tether wound on the drum, xi = phi R (eq. 5): paying
/// out turns phi down. The deployed unstretched length is L0 - phi R; the
/// first segment (at the drum) absorbs the pay-out, the others keep their
/// rest length l. N = 1 is the paper's massless spring. For N > 1 the tether
/// has mass: the platform carries the wound tether and half of segment 0,
/// node 1 accretes paid-out mass with the momentum flux
/// (mu/2) dl0/dt (v_0 - v_1), and the simulation releases beads at the drum
/// when segment 0 reaches split_length() and absorbs one at l/2, and coarsens
/// a tether paid out to twice its count (a new Plant for each topology; the
/// state maps are in topology.hpp).
///
/// The Plant is built once from the Model and never changes: threads share
/// it. Everything a run changes lives in a DiscreteState owned by the caller.
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <utility>
#include <vector>

#include "tethersim/control/law.hpp"
#include "tethersim/model/assembly.hpp"
#include "tethersim/model/kelvin.hpp"
#include "tethersim/model/rotation.hpp"
#include "tethersim/model.hpp"
#include "tethersim/model/sparse_pattern.hpp"
#include "tethersim/model/state_layout.hpp"

namespace tethersim {

enum class SegmentMode : uint8_t { Slack = 0, Taut = 1, Broken = 2 };

/// The discrete part of the state, switched only at events.
struct DiscreteState {
  std::vector<SegmentMode> segment;   ///< per segment
  bool drum_locked = false;           ///< brake on, tether end reached, or held by static friction
  /// drum.coulomb_model = "stick_slip": the drum is held by its Coulomb
  /// friction (drum_locked is set too, and released by an event)...
  bool drum_stuck = false;
  /// ...or slides with sgn(omega) = drum_slip (+1 or -1) in eq. 7.
  int drum_slip = 1;
  int voltage_mode = 0;               ///< continuous control: -1, +1 saturated at -+U_max, 0 linear
  // Sampled-data control: what the zero-order hold holds until the next sample.
  double held_voltage = 0.0;          ///< U [V]
  double held_reference = 0.0;        ///< F_Tref [N]
  double held_tension = 0.0;          ///< measured F_T [N]
  double held_delta_v = 0.0;          ///< measured delta v [m/s]
  /// Lumped tether: beads the next release at the drum puts out at once
  /// (segment 0 splits at (release_beads + 1) l; see Plant::split_length).
  int release_beads = 1;
};

/// What the root functions mean, in order (see Plant::roots). Every root
/// function is written so that the event it marks is a falling zero crossing,
/// and is strictly positive when its mode begins (a small hysteresis), so IDA
/// never starts a mode on a zero of its own switching function.
enum class RootKind {
  SegmentMode,
  SegmentRupture,
  Collision,
  TetherEnd,
  ReelInLimit,
  SegmentSplit,
  SegmentMerge,
  ClosestApproach,  ///< platform.contact_distance > 0: d.(v_1 - v_2) rising through 0
  VoltageHigh,
  VoltageLow,
  AttachmentAngle,  ///< target.attachment_angle_limit: the tether's angle at the attachment rising through it
  DrumFriction,     ///< stick-slip: a sliding drum comes to rest, or a stuck one's torque reaches the friction
  Count  ///< the number of kinds: a new kind goes before it
};

inline constexpr int kRootKindCount = static_cast<int>(RootKind::Count);

struct RootInfo {
  RootKind kind;
  int segment;  ///< segment index, -1 when not a segment root
};

/// Node activation at the drum: segment 0 (at the drum) lives between
/// kMergeFactor and kSplitFactor times the nominal segment length l while
/// one bead at a time is released. A faster pay-out releases m beads at once,
/// when segment 0 reaches (m + kSplitFactor - 1) l, with m chosen at each
/// release so the next one is at least kMinReleaseInterval away at the
/// pay-out rate of that instant: segment 0 then lives in
/// [kMergeFactor l, (m + 1) l) with m = ceil(V kMinReleaseInterval / l).
inline constexpr double kSplitFactor = 2.0;
inline constexpr double kMergeFactor = 0.5;
/// Shortest interval between releases at a steady pay-out rate [s]: at most
/// 100 topology changes (each a new plant, a KLU analysis and an IDA restart)
/// per simulated second however fast the drum pays out.
inline constexpr double kMinReleaseInterval = 0.01;
/// A lumped tether paid out to kCoarsenFactor times the case's segment count
/// is coarsened: every other bead is absorbed by its neighbours and the
/// segments take twice the length, so it keeps between N and about 2N
/// segments of the case however far the drum pays out.
inline constexpr int kCoarsenFactor = 2;
/// Most segments a lumped tether may activate by paying out.
inline constexpr int kMaxActiveSegments = 40000;

class Part;

/// The plant is assembled from parts (src/model/parts.hpp: the nodes'
/// inertia, the orbit's and the thrust's loads, the pay-out's mass flux, the
/// Kelvin chain, the drum and motor, continuous control), each owning its
/// terms of F and their Jacobian blocks on one Assembly.
class Plant {
 public:
  /// `active_segments`: the current topology of a lumped tether (segments
  /// released or absorbed at the drum); -1 for the case's own.
  /// `segment_length`: rest length of segments 1..N-1 [m]; NaN for the
  /// case's deployed_length / segments (a coarsened tether has a multiple).
  explicit Plant(const Model& model, int active_segments = -1,
                 double segment_length = std::numeric_limits<double>::quiet_NaN());
  ~Plant();
  Plant(Plant&&) noexcept;
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  const Model& model() const { return model_; }
  const StateLayout& layout() const { return layout_; }
  const Assembly& assembly() const { return assembly_; }
  const SparsePattern& pattern() const { return assembly_.pattern(); }
  int size() const { return layout_.size(); }

  /// Initial state from the case: the tether straight between the bodies,
  /// beads evenly spaced with linearly interpolated velocities. y' is left
  /// for IDACalcIC (set to zero here).
  void initial_state(std::vector<double>& y, std::vector<double>& yp, DiscreteState& ds) const;

  /// F(t, y, y'). Returns 0, or > 0 (recoverable) when the state is outside
  /// the model's domain (a segment of zero length).
  int residual(double t, const double* y, const double* yp, const DiscreteState& ds, double* F) const;

  /// Values of dF/dy + cj dF/dy' in the slots of pattern().
  int jacobian(double t, double cj, const double* y, const double* yp, const DiscreteState& ds,
               double* values) const;

  /// The y' that makes F(t, y, y') = 0 for the given y. Every residual row
  /// holds one derivative, weighted by a mass, inertia, inductance or 1, so
  /// y' = -F(t, y, 0) / diag(dF/dy') exactly: after an event this replaces
  /// IDACalcIC's Newton iteration.
  void consistent_derivatives(double t, const double* y, const DiscreteState& ds, double* yp) const;

  /// Value and time derivative of segment s's mode-switching root function
  /// (see roots()), from y and a consistent y'.
  std::pair<double, double> segment_switch_function(const double* y, const double* yp, const DiscreteState& ds,
                                                    int s) const;

  int num_roots() const { return static_cast<int>(roots_.size()); }
  const RootInfo& root_info(int i) const { return roots_[static_cast<size_t>(i)]; }
  void roots(double t, const double* y, const DiscreteState& ds, double* g) const;
  /// The mode and rupture roots of every segment, g[s] and g[N + s] (see roots()).
  void segment_roots(const double* y, const DiscreteState& ds, double* g) const;

  // ---- derived quantities (pure functions of y and the discrete state) ----
  double rest_length(const double* y, int segment) const;          ///< [m]
  double rest_length_rate(const double* y, int segment) const;     ///< [m/s]
  double deployed_length(const double* y) const;                   ///< L0 - phi R [m]
  SegmentKinematics kinematics(const double* y, int segment) const;
  double kelvin_force(const double* y, int segment) const;         ///< k delta + c delta_dot [N]
  /// Derivatives of a taut segment's force (its Kelvin force as the tension).
  SegmentForceJacobian segment_force_jacobian(const double* y, int segment) const;
  double tension(const double* y, const DiscreteState& ds, int segment) const;  ///< [N]
  /// The drum's torques but its Coulomb friction (eq. 7): eta i K_e I_a - b omega - R F_T [N m].
  double drum_drive_torque(const double* y, const DiscreteState& ds) const;
  /// Eq. 7's Coulomb friction at the drum, tau_c + R f_c [N m].
  double drum_friction_torque() const;
  /// drum.coulomb_model = "stick_slip", the drum at rest in y: stuck while
  /// |drum_drive_torque| < drum_friction_torque, else sliding towards it.
  /// Returns the drive torque it decided on [N m].
  double stop_drum(const double* y, DiscreteState& ds) const;
  double motor_voltage(double t, const double* y, const DiscreteState& ds) const;  ///< U [V]
  /// F_Tref of eq. 16 [N]; NaN without the controller.
  double tension_reference(const double* y, const DiscreteState& ds) const;
  /// Tension the controller sees: the sensor of eq. 18 on F_T (continuous: bias only) [N].
  double measured_tension(const double* y, const DiscreteState& ds) const;
  /// What the law reads (continuous control): the measured tension, delta v,
  /// the deployed length and its rate, exact.
  ControlSignals control_signals(const double* y, const DiscreteState& ds) const;
  /// Continuous control: the law's command before the motor's limit [V].
  double voltage_command(const double* y, const DiscreteState& ds) const;
  bool continuous_control() const { return continuous_control_; }
  bool sampled_control() const { return model_.controller.enabled && !continuous_control_; }
  /// The controller's law (controller.type); nullptr when the controller is off.
  const ControlLaw* control_law() const { return law_; }
  /// Voltage-saturation mode from the state (continuous control).
  int voltage_mode_from_state(const double* y, const DiscreteState& ds) const;
  /// Mass of node n: the end bodies carry the half segments next to them and
  /// the platform the wound tether; beads carry half of each neighbour [kg].
  double node_mass(const double* y, int node) const;
  double node_mass_rate_phi(int node) const;  ///< d m_n / d phi [kg/rad]
  /// Platform mass including the wound tether (N > 1) [kg].
  double platform_total_mass(const double* y) const;
  double total_mass(const double* y) const;      ///< [kg]
  Vec3 total_momentum(const double* y) const;    ///< [kg m/s]
  /// Hill-frame acceleration of a free node at (r, v) besides the tether's
  /// force: (2n v_y + 3n^2 x, -2n v_x, -n^2 z); zero in free space [m/s^2].
  Vec3 orbit_acceleration(const Vec3& r, const Vec3& v) const;
  /// The Jacobi-type integral of the Hill problem for the whole system:
  /// kinetic energy in the rotating frame, plus the effective potential
  /// sum m_n (n^2 z^2 - 3 n^2 x^2)/2, plus the tether's elastic energy, plus
  /// the drum's and the rigid bodies' rotational kinetic energy. Conserved without damping, friction, motor
  /// and pay-out (drum braked); in free space the total energy [J].
  double jacobi_integral(const double* y, const DiscreteState& ds) const;
  double orbit_mean_motion() const { return orbit_n_; }  ///< n [rad/s], 0 in free space
  double nominal_segment_length() const { return fixed_rest_length_; }  ///< [m]
  /// Rest length of segment 0 at which it splits, releasing ds.release_beads beads [m].
  double split_length(const DiscreteState& ds) const {
    return (ds.release_beads + kSplitFactor - 1.0) * fixed_rest_length_;
  }
  /// Beads to release at once next, for a pay-out rate dl0/dt from state y
  /// (one for reel-in or a pay-out slower than l / kMinReleaseInterval).
  int release_beads_for(const double* y) const;
  bool massive() const { return massive_; }
  double linear_density() const { return mu_; }  ///< of a lumped tether, 0 for N = 1 [kg/m]
  Vec3 node_pos(const double* y, int n) const { return Eigen::Map<const Vec3>(y + layout_.pos(n)); }  ///< [m]
  Vec3 node_vel(const double* y, int n) const { return Eigen::Map<const Vec3>(y + layout_.vel(n)); }  ///< [m/s]
  /// Whether node n moves (a fixed platform does not).
  bool node_free(int n) const { return !(n == 0 && model_.platform.fixed); }

  // ---- rigid bodies (StateLayout::rigid: body 0 the platform, 1 the target) ----
  /// Body b as the plant integrates it: in its principal frame (the case's
  /// body frame when that is principal), so its inertia is diagonal.
  const BodyParams& body(int b) const { return bodies_[static_cast<size_t>(b)]; }
  /// The drum's axis in a rigid platform's principal frame (drum.axis, turned) [-].
  const Vec3& drum_axis() const { return drum_axis_; }
  /// Body b's principal frame in the case's body frame.
  const PrincipalFrame& principal(int b) const { return frames_[static_cast<size_t>(b)]; }
  /// Body b's attitude [w, x, y, z] of the case's body frame, of the state's norm [-].
  Quat case_attitude(const double* y, int b) const;
  /// Body b's angular velocity relative to the frame of the simulation, in
  /// the case's body frame [rad/s].
  Vec3 case_rate(const double* y, int b) const;
  Quat body_attitude(const double* y, int b) const { return Eigen::Map<const Quat>(y + layout_.attitude(b)); }
  /// The state's rate: inertial, in the body frame [rad/s].
  Vec3 body_rate(const double* y, int b) const { return Eigen::Map<const Vec3>(y + layout_.body_rate(b)); }
  /// The rate relative to the frame of the simulation, body frame: in orbit
  /// omega - n R^T z (the Hill frame turns at n about z), else omega [rad/s].
  Vec3 relative_rate(const double* y, int b) const;
  /// Where the tether holds node n [m]: the node itself, or a rigid body's
  /// attachment point r + R(q) a.
  Vec3 anchor_pos(const double* y, int n) const;
  /// Its velocity v + R(q) (omega x a) [m/s].
  Vec3 anchor_vel(const double* y, int n) const;
  /// Its acceleration v' + R(q) (omega' x a + omega x (omega x a)), from y and y' [m/s^2].
  Vec3 anchor_acc(const double* y, const double* yp, int n) const;
  /// Derivatives of a rigid body's anchor in its attitude and rate (in r
  /// and v they are the identity).
  struct AnchorJacobian {
    Mat34 dP_dq;  ///< d(R a)/dq [m]
    Mat34 dV_dq;  ///< d(R (omega x a))/dq [m/s]
    Mat3 dV_dw;   ///< d(R (omega x a))/d omega = -R [a]x [m]
  };
  AnchorJacobian anchor_jacobian(const double* y, int b) const;
  /// Whether a rigid body holds an end of segment s.
  bool held_by_body(int s) const {
    return layout_.rigid_body_at(s) >= 0 || layout_.rigid_body_at(s + 1) >= 0;
  }
  /// The state columns a segment's force depends on: r_a, r_b, v_a, v_b,
  /// then (q, omega) of each rigid end, then (phi, omega_drum) for segment 0.
  std::vector<int> segment_columns(int s) const;
  /// A taut segment's force f = T e (the pull on node a) and its tension,
  /// differentiated over segment_columns(s).
  struct SegmentGradient {
    Eigen::Matrix<double, 3, Eigen::Dynamic> df;  ///< d f / dy
    Eigen::RowVectorXd dT;                        ///< d T / dy
    Vec3 force;                                   ///< f = T e itself [N]
  };
  SegmentGradient segment_gradient(const double* y, int s) const;
  /// Angular momentum about the origin [kg m^2/s]: the nodes' r x m v and
  /// the rigid bodies' spin R I omega.
  Vec3 total_angular_momentum(const double* y) const;
  /// Angle between the tether leaving rigid body b's attachment and the
  /// attachment's outward direction R a/|a| [rad]; NaN for a = 0.
  double attachment_angle(const double* y, int b) const;
  /// The cosine of attachment_angle(); NaN for a = 0 or a tether of zero length.
  double attachment_cosine(const double* y, int b) const;
  /// cos(angle) - cos(limit) at body b's attachment: falls through 0 as the
  /// angle rises through body(b).attachment_angle_limit.
  double attachment_limit_function(const double* y, int b) const;
  /// Unit vector of the initial line of sight, from the target to the platform.
  const Vec3& line_of_sight() const { return line_of_sight_; }
  /// Distance |r_platform - r_target| [m].
  double distance(const double* y) const;
  /// Root function of the collision (falling crossing) [m]: with
  /// platform.contact_distance c > 0 the 3-D distance minus c; with c = 0
  /// (point bodies) the separation along the initial line of sight, whose
  /// zero is a collision only where in_contact() holds.
  double collision_function(const double* y) const;
  /// At a zero of collision_function(): whether the bodies touch. For c = 0,
  /// whether they are within 1e-6 of the deployed length of each other (the
  /// scale below which the line between them has no reliable direction).
  bool in_contact(const double* y) const;
  /// Relative velocity (v_platform - v_target) along the current line of sight [m/s].
  double delta_v(const double* y) const;
  /// Mode of a segment from its state, used at start and after events.
  SegmentMode mode_from_state(const double* y, int segment) const;

  double sigma() const { return sigma_; }
  double EA() const { return EA_; }

 private:
  Model model_;
  StateLayout layout_;
  Assembly assembly_;
  std::vector<std::unique_ptr<Part>> parts_;  ///< in the order of plant_parts()
  double EA_ = 0.0, sigma_ = 0.0;
  double fixed_rest_length_ = 0.0;       ///< rest length of segments 1..N-1 [m]
  double min_rest_length_ = 0.0;         ///< reel-in limit of the first segment [m]
  bool massive_ = false;                 ///< N > 1: the tether has mass
  double mu_ = 0.0;                      ///< linear density of a massive tether [kg/m]
  Vec3 line_of_sight_;
  std::vector<RootInfo> roots_;
  /// Where each scalar (non-segment) root sits in roots_, -1 when absent:
  /// roots() writes through it, so the order of the list is stated once.
  std::array<int, kRootKindCount> scalar_root_;
  void add_scalar_root(RootKind k);
  /// consistent_derivatives() of a rigid platform's rates and its drum's, coupled (a gyrostat).
  void gyrostat_derivatives(const DiscreteState& ds, double* yp) const;
  double orbit_n_ = 0.0;                 ///< mean motion of the Hill frame; 0 in free space [rad/s]
  std::array<BodyParams, 2> bodies_;      ///< the bodies in their principal frames (body())
  std::array<PrincipalFrame, 2> frames_;
  Vec3 drum_axis_ = Vec3::UnitZ();        ///< drum_axis()
  bool continuous_control_ = false;
  const ControlLaw* law_ = nullptr;       ///< controller.type's law; nullptr with the controller off
};

}  // namespace tethersim
