#include "io/strict_toml.hpp"

#include <cmath>
#include <limits>

#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace tethersim::strict_toml {

toml::table parse(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(text, std::string_view{origin});
  } catch (const toml::parse_error& e) {
    const auto& where = e.source().begin;
    throw InputError(printable(origin) + ":" + std::to_string(where.line) + ":" + std::to_string(where.column) +
                     ": TOML syntax error: " + printable(e.description()));
  }
}

std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    default: return "a date or time";
  }
}

void fail(const std::string& origin, const std::string& key, const std::string& what) {
  throw InputError(origin + ": key '" + printable(key) + "': " + what);
}

void only_keys(const toml::table& t, const std::string& origin, const std::string& where,
               const std::set<std::string>& allowed) {
  for (auto&& [k, v] : t) {
    (void)v;
    if (!allowed.count(std::string(k.str()))) {
      std::string list;
      for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw InputError(origin + ": unknown key '" + printable((where.empty() ? "" : where + ".") + std::string(k.str())) +
                       "'; keys are " + list);
    }
  }
}

namespace {

double finite_or_nan(const toml::node& n) {
  if (auto f = n.as_floating_point()) return std::isfinite(f->get()) ? f->get() : std::numeric_limits<double>::quiet_NaN();
  if (auto i = n.as_integer()) return static_cast<double>(i->get());
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

double number(const toml::table& t, const std::string& origin, const std::string& where, const char* name) {
  const toml::node* n = t.get(name);
  if (!n) fail(origin, where + "." + name, "missing; expected a finite number");
  const double v = finite_or_nan(*n);
  if (!std::isfinite(v)) fail(origin, where + "." + name, "expected a finite number");
  return v;
}

std::vector<double> numbers(const toml::table& t, const std::string& origin, const std::string& where,
                            const char* name) {
  const toml::array* a = t.get_as<toml::array>(name);
  if (!a) fail(origin, where + "." + name, "expected an array of finite numbers");
  std::vector<double> v;
  for (const toml::node& n : *a) {
    const double x = finite_or_nan(n);
    if (!std::isfinite(x)) fail(origin, where + "." + name, "expected an array of finite numbers");
    v.push_back(x);
  }
  return v;
}

std::vector<std::string> strings(const toml::node& n, const std::string& origin, const std::string& key,
                                 const std::string& what) {
  const toml::array* a = n.as_array();
  if (!a) fail(origin, key, "expected an array of " + what);
  std::vector<std::string> v;
  for (const toml::node& e : *a) {
    if (!e.is_string()) fail(origin, key, "expected an array of " + what);
    v.push_back(e.as_string()->get());
  }
  return v;
}

}  // namespace tethersim::strict_toml
