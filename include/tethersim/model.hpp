#pragma once
/// @file model.hpp
/// The physical model of the space-tethered combination (paper §2, Table 1),
/// built once from a case and never changed by a run, and the integrator
/// options, kept apart from the physics.
///
/// Defaults are the case schema's (`tethersim keys`, src/io/case_schema.cpp):
/// a case read from a file gets every default from there. An initializer
/// below equals the schema's default where the key has one, and is a
/// placeholder where the key is required.
#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <string>

namespace tethersim {

using Vec3 = Eigen::Vector3d;

/// A point-mass body (paper assumption 2).
struct BodyParams {
  double mass = 0.0;                  ///< dry mass [kg]
  Vec3 position = Vec3::Zero();       ///< initial position [m]
  Vec3 velocity = Vec3::Zero();       ///< initial velocity [m/s]
  /// The inertia tensor's diagonal [Ixx, Iyy, Izz] about the centre of mass,
  /// in the body frame [kg m^2]; zero: a point mass (no attitude).
  Vec3 inertia = Vec3::Zero();
  /// The tensor's off-diagonal entries [Ixy, Ixz, Iyz], so that
  /// I = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]] [kg m^2]; zero:
  /// the body axes are principal. (A tensor entry: Ixy = -sum m x y.)
  Vec3 inertia_products = Vec3::Zero();
  /// Initial attitude, the unit quaternion [w, x, y, z] from the body frame to the inertial one [-].
  Eigen::Vector4d attitude = Eigen::Vector4d(1.0, 0.0, 0.0, 0.0);
  /// Initial angular velocity, body frame, relative to the frame of the
  /// simulation (the Hill frame in orbit) [rad/s].
  Vec3 angular_velocity = Vec3::Zero();
  /// Where the tether is held, from the centre of mass, body frame [m]
  /// (the platform's: the tether's exit point).
  Vec3 attachment = Vec3::Zero();
  /// Largest angle between the tether and the attachment's outward
  /// direction before the hull is in the way: the run ends there (the
  /// capture is lost) [rad]; NaN: no limit.
  double attachment_angle_limit = std::numeric_limits<double>::quiet_NaN();

  bool rigid() const { return inertia.maxCoeff() > 0.0; }  ///< a rigid body with attitude
};

/// The platform: a body that may carry thrust or be held fixed.
struct PlatformParams : BodyParams {
  double thrust = 0.0;                ///< thrust F along the tether, away from the target [N] (eq. 1)
  bool fixed = false;                 ///< infinite mass: the platform does not move
  double contact_distance = 0.0;      ///< separation at which platform and target collide [m]
};

/// The tether: Kelvin law per segment (eq. 8-9).
struct TetherParams {
  int segments = 1;                   ///< number of Kelvin segments N (1 = the paper's massless spring)
  double length_total = 0.0;          ///< total tether length L0 [m]
  double deployed_length = 0.0;       ///< initial unstretched length off the drum L0 - xi0 [m]
  double radius = 0.0;                ///< tether radius [m]
  double density = 1440.0;            ///< tether material density rho [kg/m^3]
  double youngs_modulus = 0.0;        ///< elastic modulus E [Pa]
  double damping = 0.0;               ///< damping coefficient c at the initial deployed length [N/(m/s)]
  double fracture_tension = 0.0;      ///< tension at which the tether breaks [N]
  /// Initial bead velocities: false interpolates linearly between the end
  /// bodies (a uniformly stretching tether), true starts the beads at rest.
  bool beads_start_at_rest = false;
  /// Elongation below which the solver does not resolve a segment's stretch
  /// [m]: a slack segment re-tensions only past k times it, so the
  /// integration error cannot toggle its mode. Not a case key: a run sets it
  /// to the absolute tolerance IDA applies to the beads' positions
  /// (simulation.atol). 0: a slack segment re-tensions past 1e-9 of the
  /// fracture tension alone, the threshold at which a taut one goes slack.
  double mode_resolution = 0.0;

  double area() const { return 3.14159265358979323846 * radius * radius; }  ///< cross-section A = pi r^2 [m^2]
  double EA() const { return youngs_modulus * area(); }          ///< axial stiffness [N]
  /// Damping parameter sigma = c/k at the initial length (eq. 9) [s].
  double sigma() const { return damping * deployed_length / EA(); }
  double linear_density() const { return density * area(); }   ///< mu = rho A [kg/m]
};

/// Drum and guide rollers (eq. 3-4).
struct DrumParams {
  double radius = 0.0;                ///< drum radius R [m]
  double inertia = 0.0;               ///< drum moment of inertia J [kg m^2]
  double viscous_friction = 0.0;      ///< viscous friction coefficient b [N m/(rad/s)]
  double coulomb_torque = 0.0;        ///< Coulomb friction torque tau_c [N m]
  double roller_friction = 0.0;       ///< guide-roller friction force f_c [N]
  bool brake = false;                 ///< electromagnetic brake locks the drum
  /// Drum rate at which the regularised Coulomb sign reaches tanh(1) = 0.76 [rad/s].
  double coulomb_smoothing = 1e-3;
  /// Eq. 7's sgn(omega) as a stuck mode and two sliding modes switched by
  /// events (drum.coulomb_model = "stick_slip"), instead of tanh(omega / w_s).
  bool stick_slip = false;
  /// Stick-slip: a sliding drum has come to rest when its rate has crossed 0
  /// by this much [rad/s]. Not a case key: a run sets it to the absolute
  /// tolerance IDA applies to omega (simulation.atol_drum, else atol), below
  /// which the integrated rate's sign is not resolved. 0: 1e-9 w_s.
  double rest_rate = 0.0;
  /// Initial drum rate relative to the platform [rad/s]; negative pays out.
  double initial_rate = 0.0;
  /// Unit vector of the drum's axis in the platform's body frame [-]; a
  /// rigid platform carries the drum's angular momentum about it (a gyrostat).
  Vec3 axis = Vec3::UnitZ();
};

/// DC servo motor and reducer (eq. 3).
struct MotorParams {
  double torque_constant = 0.0;       ///< K_e [V/(rad/s)] = [N m/A]
  double inductance = 0.0;            ///< L_a [H]
  double resistance = 0.0;            ///< r_a [ohm]
  double reduction = 1.0;             ///< reduction ratio i [-]
  double efficiency = 1.0;            ///< reducer efficiency eta [-]
  double voltage_limit = std::numeric_limits<double>::infinity();  ///< |U| limit [V]
};

/// The tension controller: its law (`type`, include/tethersim/control/law.hpp)
/// and the parameters of each law; the paper's double closed loop
/// (eq. 15-17, Fig. 2) is "double_loop".
struct ControllerParams {
  bool enabled = false;               ///< false: U = 0 (motor terminals shorted)
  std::string type = "double_loop";   ///< the law (control_law_names())
  double outer_gain = 0.0;            ///< K_Tp [N/(m/s)]
  double kp = 0.0;                    ///< proportional gain [V/N]
  double ki = 0.0;                    ///< integral gain [V/(N s)]
  double kd = 0.0;                    ///< derivative gain [V s/N]
  double sample_rate_hz = 0.0;        ///< 0: continuous control [Hz]
  double derivative_filter = 1e-3;    ///< time constant tau_d of the filtered derivative [s]
  bool anti_windup = true;            ///< back-calculation anti-windup at the voltage limit
  double antiwindup_time = 0.0;       ///< tracking time T_t [s]; 0: T_t = kp/ki (or 1 s when kp = 0)
  /// Slack guard (sampled control): the integral is held while the measured
  /// tension is below this [N], and resumes above it plus slack_hysteresis;
  /// 0: off (the paper's controller).
  double slack_threshold = 0.0;
  double slack_hysteresis = 0.0;      ///< [N]
  /// Pretension floor of the tension reference [N]; 0: off. At most K_m F:
  /// with only the tether and the thrust acting, a tension above K_m F
  /// accelerates the bodies toward each other (eq. 17 with F_T > K_m F).
  double tension_floor = 0.0;
  /// Time constant of a first-order low-pass on the tension reference [s]; 0: off.
  double reference_filter = 0.0;
  /// Limit on the rate of the tension reference [N/s]; 0: off.
  double reference_rate_limit = 0.0;
  /// Gain scheduling: kp, ki, kd are the gains at this deployed length [m]
  /// and scale with the measured deployed length l as l / schedule_length
  /// (the tension loop's plant gain is k = EA/l); 0: off.
  double schedule_length = 0.0;
  /// Hold phase: once the shaped tension reference has risen above this and
  /// fallen back below it (the capture's transient is over), the inner
  /// loop's gains are scaled by hold_gain [N]; 0: off.
  double hold_tension = 0.0;
  double hold_gain = 1.0;             ///< gain factor of the hold phase, in (0, 1]
  /// "payout_brake": U = brake_gain dl/dt [V/(m/s)].
  double brake_gain = 0.0;

  /// Tracking time actually used [s].
  double tracking_time() const {
    if (antiwindup_time > 0.0) return antiwindup_time;
    return kp > 0.0 && ki > 0.0 ? kp / ki : 1.0;
  }
};

/// Sensors of paper §6. Every modelled effect defaults to zero: an ideal sensor.
struct SensorParams {
  /// Wrap angle alpha of the tether over the measuring roller, F_N = 2 T sin(alpha/2) (eq. 18) [rad].
  double tension_wrap_angle = 3.14159265358979323846;
  double tension_noise_std = 0.0;     ///< white noise on the normal force F_N [N]
  double tension_bias = 0.0;          ///< bias of the normal force F_N [N]
  double encoder_roller_radius = 0.0; ///< length-encoder roller radius r (eq. 19); 0: ideal [m]
  long long encoder_counts = 0;       ///< quadrature counts per roller revolution; 0: ideal [-]
  double delta_v_noise_std = 0.0;     ///< vision delta-v noise [m/s]
  double delta_v_latency = 0.0;       ///< vision latency [s] (whole controller samples)
  long long seed = 1;                 ///< noise seed (Philox key)

  bool noisy() const { return tension_noise_std > 0.0 || delta_v_noise_std > 0.0; }
};

/// Integrator options, apart from the physical model.
struct SolverOptions {
  double t_end = 0.0;                 ///< final time [s]
  double output_dt = 0.01;            ///< output interval [s]
  double rtol = 1e-8;                 ///< IDA relative tolerance [-]
  double atol = 1e-9;                 ///< IDA absolute tolerance [state units]
  /// Absolute tolerance of the armature current [A]; NaN: atol.
  double atol_current = std::numeric_limits<double>::quiet_NaN();
  /// Absolute tolerance of the drum rate [rad/s]; NaN: atol. (The angle keeps atol:
  /// it sets the stretch of the first segment.)
  double atol_drum = std::numeric_limits<double>::quiet_NaN();
  /// Sampled control: integrate y - u(t), with u the drum and motor's exact
  /// linear response to the held voltage (hold_response.hpp). Off: IDA
  /// integrates y itself and resolves every voltage jump.
  bool hold_response = true;
  /// Beads next to the drum whose response u carries too (lumped tether).
  int hold_beads = 0;
  long max_steps = 5'000'000;         ///< total internal steps allowed in one run [-]
  double max_wall_s = 3600.0;         ///< wall-clock limit of one run [s]
};

/// The circular reference orbit of the Hill (Clohessy-Wiltshire) frame:
/// origin on the orbit, x radial (away from the Earth), y along-track
/// (the direction of motion), z along the orbit normal. Every node obeys
/// @f[ \ddot x - 2n\dot y - 3n^2 x = f_x/m,\quad \ddot y + 2n\dot x = f_y/m,\quad
///     \ddot z + n^2 z = f_z/m. @f]
struct OrbitParams {
  bool enabled = false;               ///< false: free space (the paper's assumption)
  double mean_motion = std::numeric_limits<double>::quiet_NaN();  ///< n [rad/s], or NaN when altitude is given
  double altitude = std::numeric_limits<double>::quiet_NaN();     ///< above the Earth's equatorial radius [m]
  static constexpr double kEarthMu = 3.986004418e14;      ///< GM of the Earth [m^3/s^2] (WGS 84)
  static constexpr double kEarthRadius = 6378137.0;        ///< equatorial radius [m] (WGS 84)
  /// n [rad/s]: the given one, or sqrt(mu / (R + h)^3); 0 when disabled.
  double n() const {
    if (!enabled) return 0.0;
    if (std::isfinite(mean_motion)) return mean_motion;
    const double a = kEarthRadius + altitude;
    return std::sqrt(kEarthMu / (a * a * a));
  }
};

/// The physical model. Read-only once built: every thread may share one.
struct Model {
  PlatformParams platform;
  BodyParams target;
  TetherParams tether;
  DrumParams drum;
  MotorParams motor;
  ControllerParams controller;
  SensorParams sensors;
  OrbitParams orbit;

  /// Thrust compensation K_m = m2/(m1 + m2) (eq. 15-16); 0 for a fixed platform.
  double K_m() const { return platform.fixed ? 0.0 : target.mass / (platform.mass + target.mass); }
};

/// A validated case: the model, the solver options and the provenance.
/// What the run metrics measure over ([metrics]).
struct MetricOptions {
  /// End of the capture window [s]; NaN: 2 L/c plus the settling time (RunMetrics::capture_window_s).
  double capture_window = std::numeric_limits<double>::quiet_NaN();
};

struct Case {
  std::string name;                   ///< file stem
  std::string source_path;            ///< file the case was read from
  std::string toml;                   ///< the full case after overrides, as TOML
  Model model;
  SolverOptions solver;
  MetricOptions metrics;
};

}  // namespace tethersim
