#include <cstdio>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "tethersim/analysis/linearize.hpp"
#include "tethersim/control/controller.hpp"
#include "tethersim/control/sensors.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

template <typename Derived>
nlohmann::json matrix_json(const Eigen::MatrixBase<Derived>& M) {
  nlohmann::json rows = nlohmann::json::array();
  for (int i = 0; i < M.rows(); ++i) {
    nlohmann::json r = nlohmann::json::array();
    for (int j = 0; j < M.cols(); ++j) r.push_back(M(i, j));
    rows.push_back(r);
  }
  return rows;
}

nlohmann::json rational_json(const Rational& r) { return {{"num", r.num}, {"den", r.den}, {"dc_gain", r.dc_gain()}}; }

nlohmann::json complex_list(const std::vector<std::complex<double>>& z) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& v : z) a.push_back({v.real(), v.imag()});
  return a;
}

/// Whether every number in j is finite (nlohmann keeps a NaN, and prints it as null).
bool all_finite(const nlohmann::json& j) {
  if (j.is_number_float()) return std::isfinite(j.get<double>());
  if (j.is_structured())
    for (const auto& v : j)
      if (!all_finite(v)) return false;
  return true;
}

}  // namespace

namespace {

/// Poles this close to the unit circle (relative) are on it: an integrator
/// the loop does not close, such as the free relative motion with the outer
/// loop open, or the deployed length's offset for a law that reads its
/// differences.
constexpr double kUnitCircleTol = 1e-9;

const char* sampled_stability(double radius) {
  if (radius > 1.0 + kUnitCircleTol) return "unstable";
  return radius < 1.0 - kUnitCircleTol ? "stable" : "marginal";
}

/// A number, or null where it is not finite (no crossing, a deadbeat pole).
nlohmann::json finite_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

/// A pole set's loop at its control steps: z-plane poles, their continuous
/// equivalents, and the loop's margins broken at U_s.
nlohmann::json sampled_json(const LinearPlant& p, const DiscreteController& k, double period, int delay) {
  const SampledLoop L = close_sampled_loop(p, k, period, delay);
  const std::vector<std::complex<double>> z = sampled_poles(L);
  nlohmann::json s_eq = nlohmann::json::array(), damping = nlohmann::json::array(), freq = nlohmann::json::array();
  for (const auto& zi : z) {
    const PoleEquivalent e = pole_equivalent(zi, period);
    s_eq.push_back(std::isfinite(e.s.real()) ? nlohmann::json{e.s.real(), e.s.imag()} : nlohmann::json(nullptr));
    damping.push_back(e.damping);
    freq.push_back(e.frequency_hz);
  }
  const LoopMargins m = loop_margins(L);
  const double radius = z.empty() ? 0.0 : std::abs(z.front());
  return {{"period_s", period},
          {"delay_samples", delay},
          {"poles_z", complex_list(z)},
          {"spectral_radius", radius},
          {"stability", sampled_stability(radius)},
          {"poles_s_equivalent", s_eq},
          {"damping", damping},
          {"frequency_hz", freq},
          {"gain_margin", finite_or_null(m.gain_margin)},
          {"gain_margin_dB", finite_or_null(20.0 * std::log10(m.gain_margin))},
          {"phase_crossover_hz", finite_or_null(m.phase_crossover_hz)},
          {"phase_margin_deg", finite_or_null(m.phase_margin_deg)},
          {"gain_crossover_hz", finite_or_null(m.gain_crossover_hz)},
          {"form", "zero-order hold at period_s, delta v delayed delay_samples steps; stability marginal: a pole on "
                   "the unit circle (an integrator the loop leaves open); margins of L(z) = -c (zI - A)^-1 b broken "
                   "at U_s, the phase margin 180 deg - |arg L| (null: no crossing)"}};
}

/// One of the law's loops: its parameters, each pole set's poles (and with
/// sampled control its poles at the control steps) and the noise gain of
/// its sampled loop (null without sampling, and without a stationary variance).
nlohmann::json loop_json(const Model& model, const LinearPlant& p, const LoopReport& r) {
  nlohmann::json t = nlohmann::json::object();
  for (const LoopReport::Parameter& q : r.parameters) t[q.key] = q.value;
  for (const LoopReport::PoleSet& ps : r.pole_sets) {
    t[ps.key] = complex_list(loop_poles(ps.loop));
    if (ps.sampled) {
      // The vision's latency in whole control steps, as the sensor rounds it.
      const double period = 1.0 / model.controller.sample_rate_hz;
      const int delay = VisionSensor(model.sensors, period).delay_samples();
      t[ps.key + "_sampled"] = sampled_json(p, *ps.sampled, period, delay);
    }
  }
  if (r.noise_set >= 0) {
    const double gain = loop_noise_gain(r.pole_sets[static_cast<size_t>(r.noise_set)].loop, r.sample_period);
    t["noise_gain"] = std::isfinite(gain) ? nlohmann::json(gain) : nlohmann::json(nullptr);
  } else {
    t["noise_gain"] = nullptr;
  }
  return t;
}

/// How the text report shows a loop: its heading and each pole set's caption.
nlohmann::json loop_layout_json(const LoopReport& r) {
  nlohmann::json parameters = nlohmann::json::array(), sets = nlohmann::json::array();
  for (const LoopReport::Parameter& q : r.parameters)
    if (!q.unit.empty()) parameters.push_back({{"key", q.key}, {"label", q.label}, {"unit", q.unit}});
  for (const LoopReport::PoleSet& ps : r.pole_sets) sets.push_back({{"key", ps.key}, {"caption", ps.caption}});
  return {{"key", r.key}, {"title", r.title}, {"parameters", parameters}, {"pole_sets", sets}};
}

nlohmann::json rank_json(const RankReport& r) {
  return nlohmann::json{{"rank", r.rank},
                        {"singular_values_equilibrated", r.singular_values},
                        {"singular_values_raw", r.raw_singular_values},
                        {"tolerance", r.tolerance},
                        {"method", "SVD after row/column max-norm equilibration; sigma > max(m,n) eps sigma_max"}};
}

/// W(s) (eq. 14) and its decoupler, into j.
void transfer_json(const LinearModel& lm, nlohmann::json& j) {
  const auto W = transfer_function(lm);
  nlohmann::json tf = nlohmann::json::array();
  for (int r = 0; r < 2; ++r) tf.push_back({rational_json(W[r][0]), rational_json(W[r][1])});
  j["transfer_function"] = tf;
  const Decoupler d = decoupler(W);
  nlohmann::json K = nlohmann::json::array();
  for (int r = 0; r < 2; ++r) K.push_back({rational_json(d.K[r][0]), rational_json(d.K[r][1])});
  j["decoupler"] = {{"K", K},
                    {"diagonal", rational_json(d.diagonal)},
                    {"form", "K(s) = adj W(s) in series at the input: W K = det(W) I"}};
}

/// The analytic A against the plant's finite-difference Jacobian, and
/// whether everything in j so far is finite.
void jacobian_check_json(const Case& c, const LinearModel& lm, nlohmann::json& j) {
  const Eigen::Matrix4d An = numerical_state_matrix(c.model);
  double worst = 0.0;
  const double scale = lm.A.cwiseAbs().maxCoeff();
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b)
      worst = std::max(worst, std::abs(An(a, b) - lm.A(a, b)) / std::max(std::abs(lm.A(a, b)), 1e-9 * scale));
  // A NaN anywhere fails the check (std::max would drop a NaN difference).
  const bool finite = lm.A.allFinite() && lm.B.allFinite() && lm.C.allFinite() && An.allFinite() &&
                      std::isfinite(worst) && all_finite(j);
  j["finite"] = finite;
  j["jacobian_check"] = {{"A_numerical", matrix_json(An)},
                         {"max_relative_difference", finite ? nlohmann::json(worst) : nlohmann::json(nullptr)},
                         {"tolerance", kLinearizationCheckTol},
                         {"agrees", finite && worst <= kLinearizationCheckTol}};
}

/// Settings of the case that eq. 11 has no place for.
nlohmann::json ignored_settings(const Case& c) {
  nlohmann::json ignored = nlohmann::json::array();
  if (c.model.tether.segments > 1)
    ignored.push_back("tether.segments = " + std::to_string(c.model.tether.segments) +
                      ": eq. 11 is the massless single spring (N = 1)");
  if (c.model.drum.brake) ignored.push_back("drum.brake = true: eq. 11 has a free drum");
  if (c.model.orbit.enabled) {
    // Along the line of sight the gravity gradient adds at most the stiffness
    // 3 n^2 m_r (radial line of sight) to the tether's k = EA/l; Coriolis acts
    // across the line, which eq. 11 does not have.
    const Model& m = c.model;
    const double n = m.orbit.n(), mr = m.platform.mass * m.target.mass / (m.platform.mass + m.target.mass);
    const double ratio = 3.0 * n * n * mr / (m.tether.EA() / m.tether.deployed_length);
    char text[320];
    std::snprintf(text, sizeof text,
                  "orbit.enabled = true: along the line of sight the gravity gradient adds at most 3 n^2 m_r = %.3g N/m "
                  "to k = EA/l, %.2g of it; the Coriolis coupling is across the line, outside eq. 11",
                  3.0 * n * n * mr, ratio);
    ignored.push_back(text);
  }
  return ignored;
}

}  // namespace

nlohmann::json linearize_json(const Case& c) {
  const LinearModel lm = linear_model(c.model);
  nlohmann::json j;
  j["case"] = c.name;
  j["state"] = {"delta_dot [m/s]", "phi_dot [rad/s]", "delta [m]", "i_a [A]"};
  j["inputs"] = {"F [N]", "U_s [V]"};
  j["outputs"] = {"delta_v [m/s]", "F_T [N]"};
  j["A"] = matrix_json(lm.A);
  j["B"] = matrix_json(lm.B);
  j["C"] = matrix_json(lm.C);
  j["operating_point"] = {{"k_N_per_m", lm.k}, {"c_N_s_per_m", lm.c}, {"drum_rate_rad_s", lm.drum_rate},
                          {"friction_sign", lm.friction_sign}, {"current_offset_A", lm.current_offset},
                          {"voltage_offset_V", lm.voltage_offset},
                          {"friction_offset_formula", "i_a = I_a - s (tau_c + R f_c)/(eta i K_e), s = sgn(phi_dot)"}};
  Eigen::EigenSolver<Eigen::Matrix4d> es(lm.A);
  std::vector<std::complex<double>> poles;
  for (int i = 0; i < 4; ++i) poles.push_back(es.eigenvalues()[i]);
  j["poles"] = complex_list(poles);
  j["transmission_zeros"] = complex_list(transmission_zeros(lm));
  if (c.model.controller.enabled) {
    // The law's loops, each under its key, and how the text shows them.
    nlohmann::json layout = nlohmann::json::array();
    const LinearPlant plant = linear_plant(lm);
    for (const LoopReport& r : control_law(c.model.controller.type).linear_loops(c.model, plant)) {
      j[r.key] = loop_json(c.model, plant, r);
      layout.push_back(loop_layout_json(r));
    }
    j["controller"] = {{"type", c.model.controller.type}, {"loops", layout}};
  }
  const RankReport rc = numerical_rank(controllability_matrix(lm));
  const RankReport ro = numerical_rank(observability_matrix(lm));
  j["controllability_rank"] = rc.rank;
  j["observability_rank"] = ro.rank;
  j["controllability"] = rank_json(rc);
  j["observability"] = rank_json(ro);
  transfer_json(lm, j);
  jacobian_check_json(c, lm, j);
  j["ignored_settings"] = ignored_settings(c);
  return j;
}

namespace {

void complex_list_text(std::ostream& o, const nlohmann::json& list) {
  for (const auto& p : list) o << "  " << p[0].get<double>() << (p[1].get<double>() >= 0 ? "+" : "") << p[1].get<double>() << "j";
}

void matrix_text(std::ostream& o, const char* name, const nlohmann::json& M) {
  o << name << " =\n";
  for (const auto& r : M) {
    o << "  ";
    for (const auto& v : r) o << std::setw(14) << v.get<double>();
    o << "\n";
  }
}

/// A pole set at its control steps: z-plane poles, the least-damped
/// oscillation and the margins.
void sampled_text(std::ostream& o, const nlohmann::json& sj) {
  o << "\n    sampled at " << 1.0 / sj["period_s"].get<double>() << " Hz (zero-order hold, delta v delayed "
    << sj["delay_samples"].get<int>() << " steps): " << sj["stability"].get<std::string>()
    << ", largest |z| " << sj["spectral_radius"].get<double>() << "\n    z:";
  complex_list_text(o, sj["poles_z"]);
  // The least-damped oscillatory pole: what a step response rings at.
  int worst = -1;
  for (size_t i = 0; i < sj["damping"].size(); ++i)
    if (sj["frequency_hz"][i].get<double>() > 0.0 &&
        (worst < 0 || sj["damping"][i].get<double>() < sj["damping"][static_cast<size_t>(worst)].get<double>()))
      worst = static_cast<int>(i);
  if (worst >= 0)
    o << "\n    least-damped oscillation " << sj["frequency_hz"][static_cast<size_t>(worst)].get<double>()
      << " Hz, damping " << sj["damping"][static_cast<size_t>(worst)].get<double>();
  auto num = [&](const char* k) { return sj[k].is_number() ? sj[k].get<double>() : std::nan(""); };
  o << "\n    gain margin ";
  if (sj["gain_margin"].is_number())
    o << num("gain_margin") << " (" << num("gain_margin_dB") << " dB) at " << num("phase_crossover_hz") << " Hz";
  else
    o << "infinite";
  o << ", phase margin ";
  if (sj["phase_margin_deg"].is_number())
    o << num("phase_margin_deg") << " deg at " << num("gain_crossover_hz") << " Hz";
  else
    o << "infinite";
}

/// A loop of the law, as the layout `lay` (loop_layout_json) says.
void loop_text(std::ostream& o, const nlohmann::json& tl, const nlohmann::json& lay) {
  o << "\n" << lay["title"].get<std::string>() << " poles (";
  for (const auto& q : lay["parameters"])
    o << q["label"].get<std::string>() << " " << tl[q["key"].get<std::string>()].get<double>() << " "
      << q["unit"].get<std::string>() << (&q == &lay["parameters"].back() ? "" : ", ");
  bool first = true;
  for (const auto& ps : lay["pole_sets"]) {
    if (first)
      o << (lay["parameters"].empty() ? "" : "; ") << ps["caption"].get<std::string>() << ") [1/s]:";
    else
      o << "\n  " << ps["caption"].get<std::string>() << " [1/s]:";
    complex_list_text(o, tl[ps["key"].get<std::string>()]);
    const std::string sk = ps["key"].get<std::string>() + "_sampled";
    if (tl.contains(sk)) sampled_text(o, tl[sk]);
    first = false;
  }
  if (tl["noise_gain"].is_number())
    o << "\n  tension noise per unit of white noise on the measured tension: " << tl["noise_gain"].get<double>();
}

/// The ranks and singular values, W(s) and the decoupler.
void structure_text(std::ostream& o, const nlohmann::json& j) {
  o << "\ncontrollability rank " << j["controllability_rank"].get<int>() << ", observability rank "
    << j["observability_rank"].get<int>() << " (SVD of the equilibrated matrices; tolerance "
    << j["controllability"]["tolerance"].get<double>() << ")\n";
  o << "  controllability singular values:";
  for (const auto& s : j["controllability"]["singular_values_equilibrated"]) o << " " << s.get<double>();
  o << "\n  observability singular values:";
  for (const auto& s : j["observability"]["singular_values_equilibrated"]) o << " " << s.get<double>();
  o << "\nW(s) = C (sI - A)^-1 B, den = [";
  for (const auto& c : j["transfer_function"][0][0]["den"]) o << " " << c.get<double>();
  o << " ]\n";
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) {
      const auto& e = j["transfer_function"][r][c];
      o << "  W" << r + 1 << c + 1 << " num = [";
      for (const auto& v : e["num"]) o << " " << v.get<double>();
      o << " ], DC gain " << e["dc_gain"].get<double>() << "\n";
    }
  o << "decoupler: K(s) = adj W(s) in series at the input, W K = det(W) I\n";
}

}  // namespace

std::string linearize_text(const nlohmann::json& j) {
  std::ostringstream o;
  o << std::setprecision(6);
  o << "linearised model of " << j["case"].get<std::string>() << " (paper eq. 11)\n";
  o << "  x = [delta_dot, phi_dot, delta, i_a], u = [F, U_s], y = [delta_v, F_T]\n";
  const auto& op = j["operating_point"];
  o << "  k = " << op["k_N_per_m"].get<double>() << " N/m, c = " << op["c_N_s_per_m"].get<double>()
    << " N/(m/s), phi_dot = " << op["drum_rate_rad_s"].get<double>() << " rad/s\n";
  o << "  friction offset (eq. 10, corrected sign): I_a - i_a = " << op["current_offset_A"].get<double>()
    << " A, U - U_s = " << op["voltage_offset_V"].get<double>() << " V\n";
  matrix_text(o, "A", j["A"]);
  matrix_text(o, "B", j["B"]);
  matrix_text(o, "C", j["C"]);
  o << "poles:";
  complex_list_text(o, j["poles"]);
  o << "\ntransmission zeros:";
  complex_list_text(o, j["transmission_zeros"]);
  if (j.contains("controller"))
    for (const auto& lay : j["controller"]["loops"]) loop_text(o, j[lay["key"].get<std::string>()], lay);
  structure_text(o, j);
  const auto& chk = j["jacobian_check"];
  o << "check: A vs central differences of the nonlinear residual: max relative difference ";
  if (chk["max_relative_difference"].is_number())
    o << chk["max_relative_difference"].get<double>();
  else
    o << "not finite";
  o << (chk["agrees"].get<bool>() ? " (agrees" : " (DISAGREES") << ", tolerance " << chk["tolerance"].get<double>()
    << ")\n";
  for (const auto& n : j["ignored_settings"]) o << "note: ignored " << n.get<std::string>() << "\n";
  return o.str();
}

}  // namespace tethersim
