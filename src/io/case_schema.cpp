#include "tethersim/io/case_schema.hpp"
#include "tethersim/control/law.hpp"
#include "tethersim/text.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

namespace tethersim {
namespace {


std::string fmt(double x) { return number_text(x); }

std::string value_text(const KeyValue& v) {
  if (auto d = std::get_if<double>(&v)) return fmt(*d);
  if (auto i = std::get_if<long long>(&v)) return std::to_string(*i);
  if (auto b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  if (auto x = std::get_if<Vec3>(&v)) return "[" + fmt((*x)[0]) + ", " + fmt((*x)[1]) + ", " + fmt((*x)[2]) + "]";
  if (auto n = std::get_if<std::string>(&v)) return "\"" + printable(*n) + "\"";
  if (auto t = std::get_if<Vec6>(&v)) {
    const int n = t->tail<3>().isZero(0.0) ? 3 : 6;  // a diagonal tensor as its 3 numbers
    std::string out = "[";
    for (int j = 0; j < n; ++j) out += (j ? ", " : "") + fmt((*t)[j]);
    return out + "]";
  }
  const Vec4& q = std::get<Vec4>(v);
  return "[" + fmt(q[0]) + ", " + fmt(q[1]) + ", " + fmt(q[2]) + ", " + fmt(q[3]) + "]";
}

// Builders keep the table below readable.
KeySpec real(std::string path, std::string unit, double lo, double hi, bool lo_open, bool hi_open,
             std::optional<double> def, std::string doc, std::function<void(Case&, double)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Real;
  k.unit = std::move(unit);
  k.lo = lo;
  k.hi = hi;
  k.lo_open = lo_open;
  k.hi_open = hi_open;
  if (def) k.default_value = KeyValue{*def};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<double>(v)); };
  return k;
}

/// A key with no default that may be left out: its field keeps its "unset"
/// value (no voltage limit, the shared absolute tolerance, no orbit radius).
KeySpec may_be_absent(KeySpec k) {
  k.optional_unset = true;
  return k;
}

KeySpec positive(std::string path, std::string unit, double hi, std::optional<double> def,
                 std::string doc, std::function<void(Case&, double)> set) {
  return real(std::move(path), std::move(unit), 0.0, hi, true, false, def, std::move(doc),
              std::move(set));
}

KeySpec nonnegative(std::string path, std::string unit, double hi, std::optional<double> def,
                    std::string doc, std::function<void(Case&, double)> set) {
  return real(std::move(path), std::move(unit), 0.0, hi, false, false, def, std::move(doc),
              std::move(set));
}

KeySpec integer(std::string path, long long lo, long long hi, std::optional<long long> def,
                std::string doc, std::function<void(Case&, long long)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Integer;
  k.unit = "-";
  k.lo = static_cast<double>(lo);
  k.hi = static_cast<double>(hi);
  k.ilo = lo;
  k.ihi = hi;
  if (def) k.default_value = KeyValue{*def};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<long long>(v)); };
  return k;
}

KeySpec boolean(std::string path, std::optional<bool> def, std::string doc,
                std::function<void(Case&, bool)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Bool;
  k.unit = "-";
  if (def) k.default_value = KeyValue{*def};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<bool>(v)); };
  return k;
}

KeySpec vector3(std::string path, std::string unit, double bound, std::string doc,
                std::function<void(Case&, const Vec3&)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Vector3;
  k.unit = std::move(unit);
  k.lo = -bound;
  k.hi = bound;
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<Vec3>(v)); };
  return k;
}

KeySpec vector3(std::string path, std::string unit, double bound, Vec3 def, std::string doc,
                std::function<void(Case&, const Vec3&)> set) {
  KeySpec k = vector3(std::move(path), std::move(unit), bound, std::move(doc), std::move(set));
  k.default_value = KeyValue{def};
  return k;
}

KeySpec vector4(std::string path, std::string unit, double bound, std::optional<Vec4> def, std::string doc,
                std::function<void(Case&, const Vec4&)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Vector4;
  k.unit = std::move(unit);
  k.lo = -bound;
  k.hi = bound;
  if (def) k.default_value = KeyValue{*def};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<Vec4>(v)); };
  return k;
}

/// An inertia tensor: [Ixx, Iyy, Izz] or [Ixx, Iyy, Izz, Ixy, Ixz, Iyz].
KeySpec inertia(std::string path, double bound, std::string doc, std::function<void(Case&, const Vec6&)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Inertia;
  k.unit = "kg m^2";
  k.lo = -bound;
  k.hi = bound;
  k.default_value = KeyValue{Vec6(Vec6::Zero())};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<Vec6>(v)); };
  return k;
}

/// One of a list of names (a string in the case file).
KeySpec choice(std::string path, std::vector<std::string> names, std::string def, std::string doc,
               std::function<void(Case&, const std::string&)> set) {
  KeySpec k;
  k.path = std::move(path);
  k.kind = KeyKind::Choice;
  k.unit = "-";
  k.choices = std::move(names);
  k.default_value = KeyValue{std::move(def)};
  k.doc = std::move(doc);
  k.assign = [set](Case& c, const KeyValue& v) { set(c, std::get<std::string>(v)); };
  return k;
}

/// "\"a\", \"b\"" of a Choice key's names.
std::string choice_list(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "\"" : ", \"") + n + "\"";
  return out;
}

/// controller.type's doc: every law with its summary.
std::string law_list() {
  std::string out = "the control law; a key of another law is refused:";
  for (const std::string& n : control_law_names())
    out += std::string(out.back() == ':' ? " " : "; ") + "\"" + n + "\", " + control_law(n).summary();
  return out;
}

/// Marks the keys [controller].`leaves` as the law `law`'s.
void of_law(std::vector<KeySpec>& s, const std::string& law, const std::vector<std::string>& leaves) {
  for (const std::string& leaf : leaves)
    for (KeySpec& k : s)
      if (k.path == "controller." + leaf) k.law = law;
}

/// A body's attitude keys: `name`.inertia, .attitude, .angular_velocity and
/// .attachment (`held`: what the attachment is on this body).
void rigid_body_keys(std::vector<KeySpec>& s, const std::string& name, const std::string& held,
                     BodyParams& (*body)(Case&)) {
  s.push_back(inertia(name + ".inertia", 1e12,
                      "inertia tensor about the centre of mass, body frame: [Ixx, Iyy, Izz], or [Ixx, Iyy, Izz, "
                      "Ixy, Ixz, Iyz] with the tensor's off-diagonal entries (Ixy = -sum m x y); absent or zero: a "
                      "point mass" + std::string(name == "platform" ? " (the drum included, locked)" : ""),
                      [body](Case& c, const Vec6& v) {
                        body(c).inertia = v.head<3>();
                        body(c).inertia_products = v.tail<3>();
                      }));
  s.push_back(vector4(name + ".attitude", "-", 1.0, Vec4(1.0, 0.0, 0.0, 0.0),
                      "initial attitude, unit quaternion [w, x, y, z] from the body frame to the inertial one",
                      [body](Case& c, const Vec4& v) { body(c).attitude = v; }));
  s.push_back(vector3(name + ".angular_velocity", "rad/s", 1e3, Vec3::Zero(),
                      "initial angular velocity, body frame, relative to the frame of the simulation (the Hill frame "
                      "in orbit)",
                      [body](Case& c, const Vec3& v) { body(c).angular_velocity = v; }));
  s.push_back(vector3(name + ".attachment", "m", 1e4, Vec3::Zero(), held + ", from the centre of mass, body frame",
                      [body](Case& c, const Vec3& v) { body(c).attachment = v; }));
}

std::vector<KeySpec> build_schema() {
  std::vector<KeySpec> s;
  // [simulation]
  s.push_back(positive("simulation.t_end", "s", 1e7, std::nullopt, "final time",
                       [](Case& c, double v) { c.solver.t_end = v; }));
  s.push_back(positive("simulation.output_dt", "s", 1e7, 0.01, "interval of the stored time series",
                       [](Case& c, double v) { c.solver.output_dt = v; }));
  s.push_back(real("simulation.rtol", "-", 1e-14, 1e-2, false, false, 1e-8,
                   "IDA relative tolerance", [](Case& c, double v) { c.solver.rtol = v; }));
  s.push_back(real("simulation.atol", "state units", 1e-16, 1.0, false, false, 1e-9,
                   "IDA absolute tolerance (m, m/s, rad, rad/s, A)",
                   [](Case& c, double v) { c.solver.atol = v; }));
  s.push_back(may_be_absent(real("simulation.atol_current", "A", 1e-16, 1e3, false, false, std::nullopt,
                                 "absolute tolerance of the armature current I_a (absent: simulation.atol)",
                                 [](Case& c, double v) { c.solver.atol_current = v; })));
  s.push_back(may_be_absent(real("simulation.atol_drum", "rad/s", 1e-16, 1e3, false, false, std::nullopt,
                                 "absolute tolerance of the drum rate omega (absent: simulation.atol)",
                                 [](Case& c, double v) { c.solver.atol_drum = v; })));
  s.push_back(boolean("simulation.hold_response", true,
                      "sampled control: take the drum and motor's linear response to each held voltage out of what "
                      "IDA integrates (exact; the same answer in fewer steps)",
                      [](Case& c, bool v) { c.solver.hold_response = v; }));
  s.push_back(integer("simulation.hold_beads", 0, kMaxHoldBeads, 0,
                      "with simulation.hold_response, a lumped tether's first beads whose linear response to the "
                      "held voltage is taken out of what IDA integrates too (0: the drum and motor only)",
                      [](Case& c, long long v) { c.solver.hold_beads = static_cast<int>(v); }));
  s.push_back(integer("simulation.max_steps", 100, 1'000'000'000, 5'000'000,
                      "internal IDA steps allowed in one run",
                      [](Case& c, long long v) { c.solver.max_steps = static_cast<long>(v); }));
  s.push_back(positive("simulation.max_wall_time", "s", 1e6, 3600.0,
                       "wall-clock limit of one run: past it the run fails",
                       [](Case& c, double v) { c.solver.max_wall_s = v; }));
  // [platform]
  s.push_back(positive("platform.mass", "kg", 1e9, std::nullopt, "platform dry mass m1",
                       [](Case& c, double v) { c.model.platform.mass = v; }));
  s.push_back(vector3("platform.position", "m", 1e9, "initial position x1",
                      [](Case& c, const Vec3& v) { c.model.platform.position = v; }));
  s.push_back(vector3("platform.velocity", "m/s", 1e5, "initial velocity v1",
                      [](Case& c, const Vec3& v) { c.model.platform.velocity = v; }));
  s.push_back(real("platform.thrust", "N", -1e7, 1e7, false, false, 0.0,
                   "thrust F along the tether, away from the target (eq. 1)",
                   [](Case& c, double v) { c.model.platform.thrust = v; }));
  s.push_back(boolean("platform.fixed", false, "infinite mass: the platform never moves",
                      [](Case& c, bool v) { c.model.platform.fixed = v; }));
  s.push_back(nonnegative("platform.contact_distance", "m", 1e6, 0.0,
                          "distance between the bodies at which they collide (0: point bodies, colliding where they meet)",
                          [](Case& c, double v) { c.model.platform.contact_distance = v; }));
  rigid_body_keys(s, "platform", "the tether's exit point (where it leaves the drum)",
                  [](Case& c) -> BodyParams& { return c.model.platform; });
  // [target]
  s.push_back(positive("target.mass", "kg", 1e9, std::nullopt, "target mass m2",
                       [](Case& c, double v) { c.model.target.mass = v; }));
  s.push_back(vector3("target.position", "m", 1e9, "initial position x2",
                      [](Case& c, const Vec3& v) { c.model.target.position = v; }));
  s.push_back(vector3("target.velocity", "m/s", 1e5, "initial velocity v2",
                      [](Case& c, const Vec3& v) { c.model.target.velocity = v; }));
  rigid_body_keys(s, "target", "where the tether is held", [](Case& c) -> BodyParams& { return c.model.target; });
  s.push_back(may_be_absent(real("target.attachment_angle_limit", "rad", 0.0, 3.14159265358979323846, true, false,
                                 std::nullopt,
                                 "largest angle of the tether from the attachment's outward direction (the hull in the "
                                 "way): the run ends there, the capture lost (absent: no limit)",
                                 [](Case& c, double v) { c.model.target.attachment_angle_limit = v; })));
  // [tether]
  s.push_back(integer("tether.segments", 1, kMaxSegments, 1,
                      "Kelvin segments N (1 = the paper's massless spring)",
                      [](Case& c, long long v) { c.model.tether.segments = static_cast<int>(v); }));
  s.push_back(positive("tether.length_total", "m", 1e8, std::nullopt, "total tether length L0",
                       [](Case& c, double v) { c.model.tether.length_total = v; }));
  s.push_back(positive("tether.deployed_length", "m", 1e8, std::nullopt,
                       "initial unstretched length off the drum, L0 - xi0",
                       [](Case& c, double v) { c.model.tether.deployed_length = v; }));
  s.push_back(positive("tether.radius", "m", 1.0, std::nullopt, "tether radius r (A = pi r^2)",
                       [](Case& c, double v) { c.model.tether.radius = v; }));
  s.push_back(positive("tether.density", "kg/m^3", 1e5, 1440.0,
                       "material density rho (bead masses; unused for N = 1)",
                       [](Case& c, double v) { c.model.tether.density = v; }));
  s.push_back(positive("tether.youngs_modulus", "Pa", 1e13, std::nullopt, "elastic modulus E",
                       [](Case& c, double v) { c.model.tether.youngs_modulus = v; }));
  s.push_back(nonnegative("tether.damping", "N/(m/s)", 1e9, std::nullopt,
                          "Kelvin damping c at the initial deployed length (sigma = c/k, eq. 9)",
                          [](Case& c, double v) { c.model.tether.damping = v; }));
  s.push_back(positive("tether.fracture_tension", "N", 1e10, std::nullopt,
                       "tension at which the tether breaks",
                       [](Case& c, double v) { c.model.tether.fracture_tension = v; }));
  s.push_back(boolean("tether.beads_start_at_rest", false,
                      "N > 1: beads start at rest instead of moving with a uniformly stretching tether",
                      [](Case& c, bool v) { c.model.tether.beads_start_at_rest = v; }));
  // [drum]
  s.push_back(positive("drum.radius", "m", 100.0, std::nullopt, "drum radius R",
                       [](Case& c, double v) { c.model.drum.radius = v; }));
  s.push_back(positive("drum.inertia", "kg m^2", 1e6, std::nullopt, "drum moment of inertia J",
                       [](Case& c, double v) { c.model.drum.inertia = v; }));
  s.push_back(nonnegative("drum.viscous_friction", "N m/(rad/s)", 1e6, std::nullopt,
                          "viscous friction b",
                          [](Case& c, double v) { c.model.drum.viscous_friction = v; }));
  s.push_back(nonnegative("drum.coulomb_torque", "N m", 1e6, std::nullopt,
                          "Coulomb friction torque tau_c",
                          [](Case& c, double v) { c.model.drum.coulomb_torque = v; }));
  s.push_back(nonnegative("drum.roller_friction", "N", 1e6, std::nullopt,
                          "guide-roller friction f_c (eq. 4)",
                          [](Case& c, double v) { c.model.drum.roller_friction = v; }));
  s.push_back(boolean("drum.brake", false, "the brake locks the drum for the whole run",
                      [](Case& c, bool v) { c.model.drum.brake = v; }));
  s.push_back(positive("drum.coulomb_smoothing", "rad/s", 1e3, 1e-3,
                       "drum rate scale of the Coulomb regularisation sgn(w) ~ tanh(w/w_s)",
                       [](Case& c, double v) { c.model.drum.coulomb_smoothing = v; }));
  s.push_back(choice("drum.coulomb_model", {"smooth", "stick_slip"}, "smooth",
                     "eq. 7's sgn(w): \"smooth\" tanh(w/w_s); \"stick_slip\" exact, the drum held by its friction "
                     "at rest (events drum_stuck, drum_sliding)",
                     [](Case& c, const std::string& v) { c.model.drum.stick_slip = v == "stick_slip"; }));
  s.push_back(real("drum.initial_rate", "rad/s", -1e4, 1e4, false, false, 0.0,
                   "initial drum rate relative to the platform (negative pays out: the drum angle measures the "
                   "wound tether)",
                   [](Case& c, double v) { c.model.drum.initial_rate = v; }));
  s.push_back(vector3("drum.axis", "-", 1.0, Vec3::UnitZ(),
                      "unit vector of the drum's axis in the platform's body frame (a rigid platform: its Euler "
                      "equations carry the drum's angular momentum J (omega_drum + axis . omega) about it)",
                      [](Case& c, const Vec3& v) { c.model.drum.axis = v; }));
  // [motor]
  s.push_back(positive("motor.torque_constant", "N m/A", 1e3, std::nullopt,
                       "torque constant K_e (= back-EMF constant, V/(rad/s))",
                       [](Case& c, double v) { c.model.motor.torque_constant = v; }));
  s.push_back(positive("motor.inductance", "H", 1e3, std::nullopt, "armature inductance L_a",
                       [](Case& c, double v) { c.model.motor.inductance = v; }));
  s.push_back(positive("motor.resistance", "ohm", 1e6, std::nullopt, "armature resistance r_a",
                       [](Case& c, double v) { c.model.motor.resistance = v; }));
  s.push_back(positive("motor.reduction", "-", 1e5, std::nullopt, "reduction ratio i",
                       [](Case& c, double v) { c.model.motor.reduction = v; }));
  s.push_back(real("motor.efficiency", "-", 0.0, 1.0, true, false, std::nullopt,
                   "reducer efficiency eta", [](Case& c, double v) { c.model.motor.efficiency = v; }));
  s.push_back(may_be_absent(positive("motor.voltage_limit", "V", 1e6, std::nullopt,
                                     "limit on the magnitude of the armature voltage U (absent: unlimited)",
                                     [](Case& c, double v) { c.model.motor.voltage_limit = v; })));
  // [controller]
  s.push_back(boolean("controller.enabled", false,
                      "tension control by controller.type's law (false: U = 0, terminals shorted)",
                      [](Case& c, bool v) { c.model.controller.enabled = v; }));
  s.push_back(choice("controller.type", control_law_names(), control_law_names().front(), law_list(),
                     [](Case& c, const std::string& v) { c.model.controller.type = v; }));
  s.push_back(nonnegative("controller.outer_gain", "N/(m/s)", 1e9, 0.0, "outer-loop gain K_Tp (eq. 16)",
                          [](Case& c, double v) { c.model.controller.outer_gain = v; }));
  s.push_back(nonnegative("controller.kp", "V/N", 1e6, 0.0, "inner PID proportional gain",
                          [](Case& c, double v) { c.model.controller.kp = v; }));
  s.push_back(nonnegative("controller.ki", "V/(N s)", 1e9, 0.0, "inner PID integral gain",
                          [](Case& c, double v) { c.model.controller.ki = v; }));
  s.push_back(nonnegative("controller.kd", "V s/N", 1e3, 0.0, "inner PID derivative gain",
                          [](Case& c, double v) { c.model.controller.kd = v; }));
  s.push_back(nonnegative("controller.sample_rate_hz", "Hz", 1e6, 0.0,
                          "sampled-data rate with zero-order hold (0: continuous)",
                          [](Case& c, double v) { c.model.controller.sample_rate_hz = v; }));
  s.push_back(positive("controller.derivative_filter", "s", 1e3, 1e-3,
                       "time constant tau_d of the filtered derivative",
                       [](Case& c, double v) { c.model.controller.derivative_filter = v; }));
  s.push_back(boolean("controller.anti_windup", true, "back-calculation anti-windup at the voltage limit",
                      [](Case& c, bool v) { c.model.controller.anti_windup = v; }));
  s.push_back(nonnegative("controller.antiwindup_time", "s", 1e3, 0.0,
                          "anti-windup tracking time T_t (0: kp/ki, or 1 s when kp = 0)",
                          [](Case& c, double v) { c.model.controller.antiwindup_time = v; }));
  s.push_back(nonnegative("controller.slack_threshold", "N", 1e6, 0.0,
                          "slack guard, sampled control: hold the integral while the measured tension is below "
                          "this (0: off, the paper's controller)",
                          [](Case& c, double v) { c.model.controller.slack_threshold = v; }));
  s.push_back(nonnegative("controller.slack_hysteresis", "N", 1e6, 0.0,
                          "slack guard: the integral resumes above slack_threshold plus this",
                          [](Case& c, double v) { c.model.controller.slack_hysteresis = v; }));
  s.push_back(nonnegative("controller.tension_floor", "N", 1e6, 0.0,
                          "sampled control: pretension floor of the tension reference, at most K_m F (0: off)",
                          [](Case& c, double v) { c.model.controller.tension_floor = v; }));
  s.push_back(nonnegative("controller.reference_filter", "s", 1e3, 0.0,
                          "sampled control: time constant of a first-order low-pass on the tension reference (0: off)",
                          [](Case& c, double v) { c.model.controller.reference_filter = v; }));
  s.push_back(nonnegative("controller.reference_rate_limit", "N/s", 1e9, 0.0,
                          "sampled control: limit on the rate of the tension reference (0: off)",
                          [](Case& c, double v) { c.model.controller.reference_rate_limit = v; }));
  s.push_back(nonnegative("controller.schedule_length", "m", 1e6, 0.0,
                          "sampled control: the PID gains are those at this deployed length and scale with the "
                          "measured deployed length l as l/schedule_length (0: off)",
                          [](Case& c, double v) { c.model.controller.schedule_length = v; }));
  s.push_back(nonnegative("controller.hold_tension", "N", 1e6, 0.0,
                          "sampled control: once the shaped tension reference has risen above this and fallen back "
                          "below it, the PID gains are scaled by hold_gain (0: off)",
                          [](Case& c, double v) { c.model.controller.hold_tension = v; }));
  s.push_back(real("controller.hold_gain", "-", 0.0, 1.0, true, false, 1.0,
                   "sampled control: factor on the PID gains in the hold phase (see hold_tension)",
                   [](Case& c, double v) { c.model.controller.hold_gain = v; }));
  s.push_back(nonnegative("controller.brake_gain", "V/(m/s)", 1e6, 0.0,
                          "the voltage per pay-out speed, U = brake_gain dl/dt",
                          [](Case& c, double v) { c.model.controller.brake_gain = v; }));
  // Each law's keys.
  of_law(s, "double_loop",
         {"outer_gain", "kp", "ki", "kd", "derivative_filter", "anti_windup", "antiwindup_time", "slack_threshold",
          "slack_hysteresis", "tension_floor", "reference_filter", "reference_rate_limit", "schedule_length",
          "hold_tension", "hold_gain"});
  of_law(s, "payout_brake", {"brake_gain"});
  // [sensors]
  s.push_back(real("sensors.tension_wrap_angle", "rad", 0.0, 2.0 * 3.14159265358979323846, true, true,
                   3.14159265358979323846, "wrap angle alpha over the tension roller, F_N = 2T sin(alpha/2) (eq. 18)",
                   [](Case& c, double v) { c.model.sensors.tension_wrap_angle = v; }));
  s.push_back(nonnegative("sensors.tension_noise_std", "N", 1e6, 0.0,
                          "white noise on the roller normal force F_N (sampled control only)",
                          [](Case& c, double v) { c.model.sensors.tension_noise_std = v; }));
  s.push_back(real("sensors.tension_bias", "N", -1e6, 1e6, false, false, 0.0, "bias b of the normal force F_N: the tension reads b/(2 sin(alpha/2)) high, b/2 at alpha = pi",
                   [](Case& c, double v) { c.model.sensors.tension_bias = v; }));
  s.push_back(nonnegative("sensors.encoder_roller_radius", "m", 10.0, 0.0,
                          "length-encoder roller radius r, l = n r (eq. 19); 0: ideal",
                          [](Case& c, double v) { c.model.sensors.encoder_roller_radius = v; }));
  s.push_back(integer("sensors.encoder_counts", 0, 1'000'000'000, 0,
                      "quadrature counts per roller revolution; 0: ideal",
                      [](Case& c, long long v) { c.model.sensors.encoder_counts = v; }));
  s.push_back(nonnegative("sensors.delta_v_noise_std", "m/s", 1e3, 0.0,
                          "vision delta-v white noise (sampled control only)",
                          [](Case& c, double v) { c.model.sensors.delta_v_noise_std = v; }));
  s.push_back(nonnegative("sensors.delta_v_latency", "s", 1e3, 0.0,
                          "vision latency, rounded to whole samples (sampled control only)",
                          [](Case& c, double v) { c.model.sensors.delta_v_latency = v; }));
  s.push_back(integer("sensors.seed", 0, 9'000'000'000'000'000'000LL, 1, "noise seed (Philox key)",
                      [](Case& c, long long v) { c.model.sensors.seed = v; }));
  // [orbit]
  s.push_back(boolean("orbit.enabled", false,
                      "Hill/Clohessy-Wiltshire frame of a circular orbit (x radial, y along-track, z normal); "
                      "false: free space",
                      [](Case& c, bool v) { c.model.orbit.enabled = v; }));
  s.push_back(may_be_absent(positive("orbit.mean_motion", "rad/s", 1e-2, std::nullopt,
                                     "mean motion n of the reference orbit (or orbit.altitude, not both)",
                                     [](Case& c, double v) { c.model.orbit.mean_motion = v; })));
  s.push_back(may_be_absent(real("orbit.altitude", "m", 1e5, 1e9, false, false, std::nullopt,
                                 "altitude of the circular orbit above the Earth's equatorial radius 6378137 m, "
                                 "n = sqrt(mu/(R+h)^3) with mu = 3.986004418e14 m^3/s^2 (or orbit.mean_motion)",
                                 [](Case& c, double v) { c.model.orbit.altitude = v; })));
  // [metrics]
  s.push_back(may_be_absent(nonnegative("metrics.capture_window", "s", 1e7, std::nullopt,
                                        "end of the capture window of min_tension_capture_window_N (absent: the "
                                        "tether's wave round trip 2 L/c, c = sqrt(E/rho), plus the settling time)",
                                        [](Case& c, double v) { c.metrics.capture_window = v; })));
  return s;
}

}  // namespace

std::string KeySpec::expectation() const {
  switch (kind) {
    case KeyKind::Bool:
      return "a boolean (true or false)";
    case KeyKind::Integer:
      return "an integer in [" + std::to_string(ilo) + ", " + std::to_string(ihi) + "]";
    case KeyKind::Real:
      return "a finite number in " + std::string(lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) +
             (hi_open ? ")" : "]") + " " + unit;
    case KeyKind::Vector3:
      return "an array of 3 finite numbers, each in [" + fmt(lo) + ", " + fmt(hi) + "] " + unit;
    case KeyKind::Vector4:
      return "an array of 4 finite numbers, each in [" + fmt(lo) + ", " + fmt(hi) + "] " + unit;
    case KeyKind::Choice:
      return "one of " + choice_list(choices);
    case KeyKind::Inertia:
      return "an array of 3 or 6 finite numbers, each in [" + fmt(lo) + ", " + fmt(hi) + "] " + unit;
  }
  return "";
}

std::string KeySpec::range_error(const KeyValue& v) const {
  auto out_of_range = [&](double x) {
    if (!std::isfinite(x)) return true;
    if (x < lo || (lo_open && x == lo)) return true;
    if (x > hi || (hi_open && x == hi)) return true;
    return false;
  };
  bool bad = false;
  if (auto d = std::get_if<double>(&v)) bad = out_of_range(*d);
  if (auto i = std::get_if<long long>(&v)) bad = *i < ilo || *i > ihi;  // as integers, never through a double
  if (auto x = std::get_if<Vec3>(&v))
    for (int j = 0; j < 3; ++j) bad = bad || out_of_range((*x)[j]);
  if (auto x = std::get_if<Vec4>(&v))
    for (int j = 0; j < 4; ++j) bad = bad || out_of_range((*x)[j]);
  if (auto n = std::get_if<std::string>(&v)) bad = std::find(choices.begin(), choices.end(), *n) == choices.end();
  if (auto x = std::get_if<Vec6>(&v))
    for (int j = 0; j < 6; ++j) bad = bad || out_of_range((*x)[j]);
  if (!bad) return "";
  return "expected " + expectation() + ", got " + value_text(v);
}

const std::vector<KeySpec>& case_schema() {
  static const std::vector<KeySpec> schema = build_schema();
  return schema;
}

const KeySpec* find_key(const std::string& path) {
  for (const KeySpec& k : case_schema())
    if (k.path == path) return &k;
  return nullptr;
}

std::vector<std::string> case_sections() {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const KeySpec& k : case_schema()) {
    std::string sec = k.path.substr(0, k.path.find('.'));
    if (seen.insert(sec).second) out.push_back(sec);
  }
  return out;
}

std::string schema_markdown() {
  std::ostringstream o;
  o << "| key | unit | range | default | meaning |\n|---|---|---|---|---|\n";
  for (const KeySpec& k : case_schema()) {
    std::string range;
    switch (k.kind) {
      case KeyKind::Bool: range = "true, false"; break;
      case KeyKind::Integer: range = "[" + fmt(k.lo) + ", " + fmt(k.hi) + "]"; break;
      case KeyKind::Real:
        range = std::string(k.lo_open ? "(" : "[") + fmt(k.lo) + ", " + fmt(k.hi) + (k.hi_open ? ")" : "]");
        break;
      case KeyKind::Vector3: range = "3 numbers in [" + fmt(k.lo) + ", " + fmt(k.hi) + "]"; break;
      case KeyKind::Vector4: range = "4 numbers in [" + fmt(k.lo) + ", " + fmt(k.hi) + "]"; break;
      case KeyKind::Choice: range = choice_list(k.choices); break;
      case KeyKind::Inertia: range = "3 or 6 numbers in [" + fmt(k.lo) + ", " + fmt(k.hi) + "]"; break;
    }
    std::string def = k.default_value ? value_text(*k.default_value)
                                      : (k.optional_unset ? "unset" : "**required**");
    o << "| `" << k.path << "` | " << k.unit << " | " << range << " | " << def << " | "
      << (k.law.empty() ? "" : "(" + k.law + ") ") << k.doc << " |\n";
  }
  return o.str();
}

}  // namespace tethersim
