#include "tethersim/io/case_reader.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <sys/stat.h>
#include <cerrno>
#include <cstring>

#include "io/strict_toml.hpp"

#include "tethersim/control/law.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/model/rotation.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

/// A name a choice takes bare on the command line: letters, digits, _ and -.
bool is_bare_name(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char ch) {
    return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-';
  });
}

using strict_toml::fail;
using strict_toml::type_name;

/// Where each key's value came from: the case file, or the --set that gave it.
class Origins {
 public:
  explicit Origins(std::string file) : file_(std::move(file)) {}
  void set(const std::string& key, const std::string& text) { overrides_[key] = "--set '" + printable(text) + "'"; }
  const std::string& of(const std::string& key) const {
    const auto it = overrides_.find(key);
    return it == overrides_.end() ? file_ : it->second;
  }
  const std::string& file() const { return file_; }
  /// Of two keys a check relates, the one an override gave (else `a`).
  std::string blame(const std::string& a, const std::string& b) const {
    return overrides_.count(b) && !overrides_.count(a) ? b : a;
  }

 private:
  std::string file_;
  std::map<std::string, std::string> overrides_;
};

// Converts a TOML node to the key's kind, or throws naming the key.
KeyValue convert(const KeySpec& spec, const toml::node& n, const std::string& origin) {
  const std::string wrong = "expected " + spec.expectation() + ", got " + type_name(n);
  auto number = [&](const toml::node& x) -> double {
    if (auto f = x.as_floating_point()) return f->get();
    if (auto i = x.as_integer()) return static_cast<double>(i->get());
    fail(origin, spec.path, "expected " + spec.expectation() + ", got an array holding " + type_name(x));
  };
  switch (spec.kind) {
    case KeyKind::Bool:
      if (auto b = n.as_boolean()) return b->get();
      fail(origin, spec.path, wrong);
    case KeyKind::Integer:
      if (auto i = n.as_integer()) return static_cast<long long>(i->get());
      fail(origin, spec.path, wrong);
    case KeyKind::Real:
      if (!n.is_number()) fail(origin, spec.path, wrong);
      return number(n);
    case KeyKind::Vector3:
    case KeyKind::Vector4: {
      const size_t size = spec.kind == KeyKind::Vector3 ? 3 : 4;
      auto a = n.as_array();
      if (!a || a->size() != size) fail(origin, spec.path, wrong + (a ? " of " + std::to_string(a->size()) : std::string()));
      Vec4 v = Vec4::Zero();
      for (size_t j = 0; j < size; ++j) v[static_cast<int>(j)] = number(*a->get(j));
      if (size == 3) return Vec3(v.head<3>());
      return v;
    }
    case KeyKind::Choice:
      if (auto t = n.as_string()) return std::string(t->get());
      fail(origin, spec.path, wrong);
    case KeyKind::Inertia: {
      auto a = n.as_array();
      if (!a || (a->size() != 3 && a->size() != 6))
        fail(origin, spec.path, wrong + (a ? " of " + std::to_string(a->size()) : std::string()));
      Vec6 v = Vec6::Zero();
      for (size_t j = 0; j < a->size(); ++j) v[static_cast<int>(j)] = number(*a->get(j));
      return v;
    }
  }
  fail(origin, spec.path, wrong);
}

std::string list_keys(const std::string& section) {
  std::string out;
  for (const KeySpec& k : case_schema())
    if (k.path.rfind(section + ".", 0) == 0) out += (out.empty() ? "" : ", ") + k.path.substr(section.size() + 1);
  return out;
}

std::string list_sections() {
  std::string out;
  for (const std::string& s : case_sections()) out += (out.empty() ? "" : ", ") + s;
  return out;
}

}  // namespace

std::string override_key(const std::string& text) {
  std::string key = text.substr(0, text.find('='));
  while (!key.empty() && std::isspace(static_cast<unsigned char>(key.back()))) key.pop_back();
  size_t lead = 0;
  while (lead < key.size() && std::isspace(static_cast<unsigned char>(key[lead]))) ++lead;
  return key.substr(lead);
}

namespace {

/// "KEY[i]=VALUE": component i of a vector key, its other components as
/// the case (or the key's default) has them.
void apply_component_override(toml::table& root, const std::string& text, const std::string& key,
                              const std::string& value, Origins& origins) {
  const std::string origin = "--set '" + printable(text) + "'";
  const size_t lb = key.find('[');
  const std::string name = key.substr(0, lb), index = key.substr(lb + 1);
  const KeySpec* spec = find_key(name);
  if (!spec || (spec->kind != KeyKind::Vector3 && spec->kind != KeyKind::Vector4))
    throw InputError(origin + ": '" + printable(name) + "' is not a vector key; KEY[i] sets one component of one");
  const size_t n = spec->kind == KeyKind::Vector3 ? 3 : 4;
  if (index.size() != 2 || index[1] != ']' || index[0] < '0' || static_cast<size_t>(index[0] - '0') >= n)
    fail(origin, name, "expected a component index in [0, " + std::to_string(n - 1) + "], as " + name + "[0]");
  const size_t i = static_cast<size_t>(index[0] - '0');
  std::optional<double> x;
  try {
    const toml::table parsed = toml::parse("v = " + value, std::string_view{"--set"});
    if (parsed.size() == 1) x = parsed.get("v")->value<double>();
  } catch (const toml::parse_error&) {
  }
  if (!x) fail(origin, name, "expected a number for component " + std::to_string(i));
  const std::string sec = name.substr(0, name.find('.')), leaf = name.substr(name.find('.') + 1);
  toml::node* s = root.get(sec);
  if (s && !s->is_table()) fail(origin, name, "section [" + sec + "] is " + type_name(*s) + " in the case, not a table");
  if (!s) root.insert(sec, toml::table{});
  toml::table& t = *root.get(sec)->as_table();
  std::vector<double> v;
  if (const toml::array* a = t.get_as<toml::array>(leaf)) {
    for (const toml::node& e : *a) v.push_back(e.value<double>().value_or(std::numeric_limits<double>::quiet_NaN()));
  } else if (spec->default_value) {
    if (const Vec3* d3 = std::get_if<Vec3>(&*spec->default_value)) v.assign(d3->data(), d3->data() + 3);
    if (const Vec4* d4 = std::get_if<Vec4>(&*spec->default_value)) v.assign(d4->data(), d4->data() + 4);
  }
  if (v.size() != n)
    fail(origin, name, "the case gives no " + std::to_string(n) + "-vector to set a component of; give the whole key");
  v[i] = *x;
  toml::array out;
  for (double e : v) out.push_back(e);
  t.insert_or_assign(leaf, std::move(out));
  origins.set(name, text);
}

// Applies one "KEY=VALUE" override to the parsed table.
void apply_override(toml::table& root, const std::string& text, Origins& origins) {
  const std::string origin = "--set '" + printable(text) + "'";
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError(origin + ": expected KEY=VALUE, e.g. --set tether.segments=64");
  const std::string key = override_key(text);
  const std::string value = text.substr(eq + 1);
  if (key.find('[') != std::string::npos) return apply_component_override(root, text, key, value, origins);
  const KeySpec* spec = find_key(key);
  if (!spec) {
    const std::string sec = key.substr(0, key.find('.'));
    std::string known = list_keys(sec);
    throw InputError(origin + ": unknown key '" + printable(key) + "'" +
                     (known.empty() ? "; sections are " + list_sections() : "; keys of [" + sec + "] are " + known));
  }
  toml::table parsed;
  try {
    // A choice may be given bare (--set controller.type=double_loop).
    const bool bare = spec->kind == KeyKind::Choice && is_bare_name(value);
    parsed = toml::parse("v = " + (bare ? toml_string(value) : value), std::string_view{"--set"});
  } catch (const toml::parse_error& e) {
    fail(origin, key, "value is not a TOML value (" + printable(e.description()) + "); expected " +
                          spec->expectation());
  }
  if (parsed.size() != 1 || !parsed.contains("v"))
    fail(origin, key, "expected a single TOML value, " + spec->expectation());
  const std::string sec = key.substr(0, key.find('.'));
  const std::string leaf = key.substr(key.find('.') + 1);
  toml::node* s = root.get(sec);
  if (s && !s->is_table())
    fail(origin, key, "section [" + sec + "] is " + type_name(*s) + " in the case, not a table");
  if (!s) root.insert(sec, toml::table{});
  toml::table& t = *root.get(sec)->as_table();
  t.insert_or_assign(leaf, *parsed.get("v"));
  origins.set(key, text);
}

/// The controller's keys against each other and the sampling they need;
/// the law checks its own.
void check_controller(const Case& c, const Origins& o) {
  const Model& m = c.model;
  auto fail = [&](const std::string& key, const std::string& what) { tethersim::fail(o.of(key), key, what); };
  const bool sampled = m.controller.sample_rate_hz > 0.0;
  if (!sampled && m.sensors.noisy())
    fail(m.sensors.tension_noise_std > 0.0 ? "sensors.tension_noise_std" : "sensors.delta_v_noise_std",
         "sensor noise needs sampled control: set controller.sample_rate_hz > 0");
  if (!sampled && m.sensors.delta_v_latency > 0.0)
    fail("sensors.delta_v_latency", "a latency needs sampled control: set controller.sample_rate_hz > 0");
  if (sampled && 1.0 / m.controller.sample_rate_hz > c.solver.t_end)
    fail("controller.sample_rate_hz", "expected at least one sample before simulation.t_end");
  if (sampled && c.solver.t_end * m.controller.sample_rate_hz > 1e9)
    fail("controller.sample_rate_hz", "more than 1e9 samples in the run");
  control_law(m.controller.type).check(m, sampled, fail);
  if (m.controller.enabled && m.drum.brake)
    fail("controller.enabled", "the controller cannot act with drum.brake = true");
  if (m.drum.brake && m.drum.initial_rate != 0.0)
    fail(o.blame("drum.initial_rate", "drum.brake"), "a braked drum starts at rest: drum.initial_rate must be 0");
  // A stuck drum turns with a rigid platform, and the torque that holds it
  // then involves the platform's angular acceleration, not modelled here.
  if (m.drum.stick_slip && m.platform.rigid())
    fail(o.blame("drum.coulomb_model", "platform.inertia"),
         "\"stick_slip\" needs a point-mass platform (platform.inertia absent)");
}

/// A body's attitude keys against each other.
void check_rigid_body(const Origins& o, const std::string& name, const BodyParams& b) {
  auto fail = [&](const std::string& key, const std::string& what) { tethersim::fail(o.of(key), key, what); };
  const std::string k = name + ".";
  const Vec3& D = b.inertia;
  if (!b.rigid()) {
    if (D.maxCoeff() > 0.0 || D.minCoeff() < 0.0 || !b.inertia_products.isZero(0.0))
      fail(k + "inertia", "a rigid body needs three positive principal moments (all zero: a point mass)");
    for (const auto& [key, set] : {std::pair{"angular_velocity", !b.angular_velocity.isZero(0.0)},
                                   {"attachment", !b.attachment.isZero(0.0)},
                                   {"attitude", b.attitude != Vec4(1.0, 0.0, 0.0, 0.0)},
                                   {"attachment_angle_limit", std::isfinite(b.attachment_angle_limit)}})
      if (set) fail(k + key, "a point-mass " + name + " has no attitude: set " + k + "inertia [kg m^2] to make it a rigid body");
    return;
  }
  // The tensor's principal moments (its diagonal when it has no products).
  const Vec3 I = principal_frame(D, b.inertia_products).moments;
  if (I.minCoeff() <= 0.0)
    fail(k + "inertia", "a rigid body needs three positive principal moments" +
                            std::string(b.inertia_products.isZero(0.0) ? "" : " (the tensor's eigenvalues are " +
                                        number_text(I[0]) + ", " + number_text(I[1]) + ", " + number_text(I[2]) + ")"));
  for (int i = 0; i < 3; ++i)
    if (I[i] > I[(i + 1) % 3] + I[(i + 2) % 3])
      fail(k + "inertia", "principal moments must satisfy the triangle inequality (I_i <= I_j + I_k) of a real body");
  if (std::isfinite(b.attachment_angle_limit) && b.attachment.isZero(0.0))
    fail(k + "attachment_angle_limit", "an attachment-angle limit needs " + k + "attachment off the centre of mass [m]");
  if (std::abs(b.attitude.norm() - 1.0) > 1e-6)
    fail(k + "attitude", "expected a unit quaternion [w, x, y, z]; its norm is " + number_text(b.attitude.norm()));
}

void cross_check(const Case& c, const Origins& o) {
  const Model& m = c.model;
  check_rigid_body(o, "platform", m.platform);
  check_rigid_body(o, "target", m.target);
  // Each failure names the source of the key it blames.
  auto fail = [&](const std::string& key, const std::string& what) { tethersim::fail(o.of(key), key, what); };
  if (m.platform.rigid() && m.platform.fixed)
    fail(o.blame("platform.fixed", "platform.inertia"),
         "a fixed platform does not turn: leave out platform.inertia, or platform.fixed");
  if (m.drum.axis != Vec3::UnitZ()) {
    if (!m.platform.rigid())
      fail("drum.axis", "the drum's axis matters only on a rigid platform: set platform.inertia [kg m^2] as well");
    if (std::abs(m.drum.axis.norm() - 1.0) > 1e-6)
      fail("drum.axis", "expected a unit vector; its norm is " + number_text(m.drum.axis.norm()));
  }
  if (m.tether.deployed_length > m.tether.length_total)
    fail(o.blame("tether.deployed_length", "tether.length_total"),
         "expected at most tether.length_total = " + std::to_string(m.tether.length_total) + " m");
  if (c.solver.output_dt > c.solver.t_end)
    fail(o.blame("simulation.output_dt", "simulation.t_end"), "expected at most simulation.t_end");
  const double sep = (m.platform.position - m.target.position).norm();
  if (!(sep > m.platform.contact_distance))
    fail(o.blame(o.blame("platform.position", "target.position"), "platform.contact_distance"),
         "the bodies start in contact: the separation of platform.position and target.position, " +
             std::to_string(sep) + " m, must exceed platform.contact_distance");
  const double samples = c.solver.t_end / c.solver.output_dt + 1.0;
  if (samples > kMaxOutputSamples)
    fail("simulation.output_dt",
         "t_end/output_dt = " + std::to_string(samples) + " samples exceeds the limit of " +
             std::to_string(static_cast<long long>(kMaxOutputSamples)));
  // The run checks again as pay-out adds segments.
  const double values = expected_stored_values(c.solver.t_end, c.solver.output_dt, m.tether.segments > 1,
                                               static_cast<int>(m.tether.segments));
  if (values > kMaxOutputValues)
    fail("simulation.output_dt",
         "the time series would hold " + number_text(values, 6) + " values (limit " +
             std::to_string(static_cast<long long>(kMaxOutputValues)) +
             "): raise output_dt or lower tether.segments");
  check_controller(c, o);
  const bool has_n = std::isfinite(m.orbit.mean_motion), has_h = std::isfinite(m.orbit.altitude);
  if (m.orbit.enabled && has_n == has_h)
    fail(has_n ? o.blame("orbit.mean_motion", "orbit.altitude") : "orbit.enabled",
         has_n ? "give orbit.mean_motion or orbit.altitude, not both"
               : "an orbit needs orbit.mean_motion [rad/s] or orbit.altitude [m]");
  // With orbit.enabled = false the other orbit keys are kept but unused, so
  // --set orbit.enabled=false compares a case with free space.
}

}  // namespace

namespace {

/// The case of a parsed TOML table (taken by value: the overrides go into it).
Case case_of(toml::table root, const std::string& origin, const std::vector<std::string>& overrides);

/// An override that changes controller.type (a --set, a campaign's variant)
/// leaves the file's keys of the other laws unused: they leave the case (and
/// its /case text), where a key of another law given with the law is refused.
void drop_other_laws_keys(toml::table& root, const Origins& origins) {
  if (origins.of("controller.type") == origins.file()) return;
  toml::table* t = root.get_as<toml::table>("controller");
  const toml::node* type = t ? t->get("type") : nullptr;
  if (!type || !type->is_string()) return;  // read_keys names the wrong kind
  const std::string law = *type->value<std::string>();
  for (const KeySpec& k : case_schema())
    if (!k.law.empty() && k.law != law && origins.of(k.path) == origins.file())
      t->erase(k.path.substr(k.path.find('.') + 1));
}

/// Applies `overrides` to `root`, recording their origins, then refuses an
/// unknown section or key: a typo must never fall back to a default.
void apply_overrides(toml::table& root, const std::string& shown, const std::vector<std::string>& overrides,
                     Origins& origins) {
  for (const std::string& o : overrides) apply_override(root, o, origins);
  drop_other_laws_keys(root, origins);
  const std::vector<std::string> sections = case_sections();
  for (auto&& [sec_key, sec_node] : root) {
    const std::string sec(sec_key.str());
    if (std::find(sections.begin(), sections.end(), sec) == sections.end())
      throw InputError(shown + ": unknown section or key '" + printable(sec) + "'; sections are " + list_sections());
    const toml::table* t = sec_node.as_table();
    if (!t) fail(shown, sec, "expected a table [" + printable(sec) + "], got " + type_name(sec_node));
    for (auto&& [k, node] : *t) {
      const std::string path = sec + "." + std::string(k.str());
      if (!find_key(path))
        throw InputError(shown + ": unknown key '" + printable(path) + "'; keys of [" + printable(sec) + "] are " +
                         list_keys(sec));
      (void)node;
    }
  }
}

/// A case with nothing read yet but its name, from its file's.
Case named_case(const std::string& origin) {
  Case c;
  c.source_path = origin;
  c.name = std::filesystem::path(origin).stem().string();
  return c;
}

/// Refuses a key of another control law than the case's (controller.type
/// comes before every law's key in the schema, so it is assigned).
void check_law_key(const KeySpec& spec, const Case& c, const std::string& origin) {
  if (!spec.law.empty() && spec.law != c.model.controller.type)
    fail(origin, spec.path,
         "a key of controller.type = \"" + spec.law + "\", not of this case's \"" +
             c.model.controller.type + "\"");
}

/// Reads every schema key of `root` into `c` (its default when absent),
/// converted and range-checked, in schema order; `values`, when given,
/// receives each key's value (nullopt: absent with no default).
void read_keys(const toml::table& root, const std::string& shown, const Origins& origins, Case& c,
               std::vector<std::optional<KeyValue>>* values) {
  for (const KeySpec& spec : case_schema()) {
    const std::string sec = spec.path.substr(0, spec.path.find('.'));
    const std::string leaf = spec.path.substr(spec.path.find('.') + 1);
    const toml::node* n = nullptr;
    if (const toml::table* t = root.get_as<toml::table>(sec)) n = t->get(leaf);
    std::optional<KeyValue> v;
    if (n) {
      v = convert(spec, *n, origins.of(spec.path));
      const std::string err = spec.range_error(*v);
      if (!err.empty()) fail(origins.of(spec.path), spec.path, err);
      check_law_key(spec, c, origins.of(spec.path));
    } else if (spec.required()) {
      fail(shown, spec.path, "missing; expected " + spec.expectation());
    } else {
      v = spec.default_value;
    }
    if (v) spec.assign(c, *v);
    if (values) values->push_back(v);
  }
}

/// Whether `v` holds the alternative a key of `spec`'s kind takes.
bool same_kind(const KeySpec& spec, const KeyValue& v) {
  switch (spec.kind) {
    case KeyKind::Real: return std::holds_alternative<double>(v);
    case KeyKind::Integer: return std::holds_alternative<long long>(v);
    case KeyKind::Bool: return std::holds_alternative<bool>(v);
    case KeyKind::Vector3: return std::holds_alternative<Vec3>(v);
    case KeyKind::Vector4: return std::holds_alternative<Vec4>(v);
    case KeyKind::Choice: return std::holds_alternative<std::string>(v);
    case KeyKind::Inertia: return std::holds_alternative<Vec6>(v);
  }
  return false;
}

std::vector<std::string> joined(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

}  // namespace

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (const char ch : s) {
    const unsigned char u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", u);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

std::string setting_text(const KeySetting& s) {
  std::string v;
  if (const double* d = std::get_if<double>(&s.value)) v = exact_number_text(*d);
  else if (const long long* i = std::get_if<long long>(&s.value)) v = std::to_string(*i);
  else if (const bool* b = std::get_if<bool>(&s.value)) v = *b ? "true" : "false";
  else if (const std::string* n = std::get_if<std::string>(&s.value))
    v = toml_string(*n);
  else if (const Vec6* t = std::get_if<Vec6>(&s.value)) {
    v = "[";
    for (int j = 0; j < 6; ++j) v += (j ? ", " : "") + exact_number_text((*t)[j]);
    v += "]";
  }
  else if (const Vec3* x = std::get_if<Vec3>(&s.value))
    v = "[" + exact_number_text((*x)[0]) + ", " + exact_number_text((*x)[1]) + ", " + exact_number_text((*x)[2]) + "]";
  else {
    const Vec4& q = std::get<Vec4>(s.value);
    v = "[" + exact_number_text(q[0]) + ", " + exact_number_text(q[1]) + ", " + exact_number_text(q[2]) + ", " +
        exact_number_text(q[3]) + "]";
  }
  return s.key + "=" + v;
}

Case parse_case(const std::string& toml_text, const std::string& origin,
                const std::vector<std::string>& overrides) {
  return case_of(strict_toml::parse(toml_text, origin), origin, overrides);
}

struct ParsedCase::Impl {
  toml::table root;                ///< the file's table
  std::string origin;
  std::vector<std::string> fixed;  ///< overrides applied before every with()'s
  /// root with `fixed`, read key by key (schema order); empty when that fails.
  std::vector<std::optional<KeyValue>> values;

  Impl(toml::table r, std::string o, std::vector<std::string> f)
      : root(std::move(r)), origin(std::move(o)), fixed(std::move(f)) {
    try {
      toml::table t = root;
      Origins origins(printable(origin));
      apply_overrides(t, printable(origin), fixed, origins);
      Case c = named_case(origin);
      read_keys(t, printable(origin), origins, c, &values);
    } catch (const InputError&) {
      values.clear();  // with_settings() takes the text path, which gives the message
    }
  }
};

ParsedCase::ParsedCase(const std::string& toml_text, const std::string& origin)
    : impl_(std::make_shared<const Impl>(strict_toml::parse(toml_text, origin), origin, std::vector<std::string>{})) {}

Case ParsedCase::with(const std::vector<std::string>& overrides) const {
  return case_of(impl_->root, impl_->origin, joined(impl_->fixed, overrides));
}

ParsedCase ParsedCase::overridden(const std::vector<std::string>& fixed) const {
  ParsedCase p = *this;
  p.impl_ = std::make_shared<const Impl>(impl_->root, impl_->origin, joined(impl_->fixed, fixed));
  return p;
}

Case ParsedCase::with_settings(const std::vector<KeySetting>& settings) const {
  const Impl& m = *impl_;
  const std::vector<KeySpec>& schema = case_schema();
  std::vector<const KeySetting*> given(schema.size(), nullptr);
  bool typed = !m.values.empty();
  for (const KeySetting& s : settings) {
    const KeySpec* spec = find_key(s.key);
    if (!spec || !same_kind(*spec, s.value)) {
      typed = false;
      break;
    }
    given[static_cast<size_t>(spec - schema.data())] = &s;  // a later setting of a key wins, as a later --set
  }
  if (!typed) {
    std::vector<std::string> texts;
    for (const KeySetting& s : settings) texts.push_back(setting_text(s));
    Case c = with(texts);
    c.toml.clear();
    return c;
  }
  const std::string shown = printable(m.origin);
  Origins origins(shown);
  for (const std::string& f : m.fixed) origins.set(override_key(f), f);
  for (const KeySetting& s : settings) origins.set(s.key, setting_text(s));
  Case c = named_case(m.origin);
  for (size_t k = 0; k < schema.size(); ++k) {
    const KeySpec& spec = schema[k];
    if (given[k]) {
      const std::string err = spec.range_error(given[k]->value);
      if (!err.empty()) fail(origins.of(spec.path), spec.path, err);
      check_law_key(spec, c, origins.of(spec.path));
      spec.assign(c, given[k]->value);
    } else if (m.values[k]) {
      spec.assign(c, *m.values[k]);
    }
  }
  cross_check(c, origins);
  return c;
}

namespace {

Case case_of(toml::table root, const std::string& origin, const std::vector<std::string>& overrides) {
  const std::string shown = printable(origin);
  Origins origins(shown);
  apply_overrides(root, shown, overrides, origins);
  Case c = named_case(origin);
  read_keys(root, shown, origins, c, nullptr);
  cross_check(c, origins);
  std::ostringstream text;
  text << root;
  c.toml = text.str();
  return c;
}

}  // namespace

long long check_input_regular_file(const std::string& path, const std::string& what) {
  const std::string shown = printable(path);
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) throw InputError(shown + ": no such " + what);
    throw InputError(shown + ": cannot open the " + what + ": " + std::strerror(errno));
  }
  if (!S_ISREG(st.st_mode))
    throw InputError(shown + ": the " + what + " is " +
                     (S_ISFIFO(st.st_mode)   ? "a FIFO"
                      : S_ISDIR(st.st_mode)  ? "a directory"
                      : S_ISSOCK(st.st_mode) ? "a socket"
                                             : "a device node") +
                     ", not a regular file; refusing to open it");
  return static_cast<long long>(st.st_size);
}

std::string read_input_file(const std::string& path, const std::string& what) {
  constexpr size_t kMaxInputBytes = 16u << 20;
  const std::string shown = printable(path);
  struct stat st {};
  st.st_size = static_cast<off_t>(check_input_regular_file(path, what));
  // The size first: a huge file is refused before any of it is read.
  if (static_cast<unsigned long long>(st.st_size) > kMaxInputBytes)
    throw InputError(shown + ": " + what + " of " + std::to_string(st.st_size) + " bytes, larger than 16 MiB");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(shown + ": cannot open the " + what + " for reading: " + std::strerror(errno));
  // Read in chunks, at most the limit and one byte more (the file may grow after the stat).
  std::string text;
  text.reserve(static_cast<size_t>(st.st_size));
  char chunk[1 << 16];
  while (text.size() <= kMaxInputBytes && in.read(chunk, sizeof chunk).gcount() > 0)
    text.append(chunk, static_cast<size_t>(in.gcount()));
  if (in.bad()) throw InputError(shown + ": reading the " + what + " failed");
  if (text.size() > kMaxInputBytes) throw InputError(shown + ": " + what + " larger than 16 MiB");
  return text;
}

Case read_case(const std::string& path, const std::vector<std::string>& overrides) {
  return parse_case(read_input_file(path, "case file"), path, overrides);
}

}  // namespace tethersim
