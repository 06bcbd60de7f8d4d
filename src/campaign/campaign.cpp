// Campaign files, sample draws and single sample runs (the sweep itself and
// its file are in campaign_sweep.cpp).
#include "tethersim/campaign/campaign.hpp"

#include <Random123/boxmuller.hpp>
#include <Random123/philox.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include "campaign/loss.hpp"
#include "tethersim/analysis/sobol.hpp"
#include "io/strict_toml.hpp"

#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Most samples a campaign may hold (grid points x repeats).
constexpr long long kMaxCampaignSamples = 10'000'000;
constexpr size_t kMaxVariants = 16;
/// Draws of a truncated normal before the sample counts as an invalid draw.
constexpr int kMaxTruncationAttempts = 10000;

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

/// Two independent 64-bit words for (seed, sample, key, attempt).
std::pair<uint64_t, uint64_t> philox(uint64_t seed, uint64_t sample, uint64_t key_hash, uint32_t attempt) {
  r123::Philox4x32 gen;
  const r123::Philox4x32::key_type key = {{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)}};
  const r123::Philox4x32::ctr_type ctr = {{static_cast<uint32_t>(sample), static_cast<uint32_t>(sample >> 32),
                                           static_cast<uint32_t>(key_hash) ^ attempt,
                                           static_cast<uint32_t>(key_hash >> 32)}};
  const auto r = gen(ctr, key);
  return {(static_cast<uint64_t>(r[0]) << 32) | r[1], (static_cast<uint64_t>(r[2]) << 32) | r[3]};
}

double uniform01(uint64_t u) { return (static_cast<double>(u >> 11) + 0.5) * 0x1.0p-53; }  // in (0, 1)

using strict_toml::fail;
using strict_toml::only_keys;

/// Splits "target.velocity[1]" into the case key and the component.
std::pair<std::string, int> split_component(const std::string& key) {
  const auto b = key.find('[');
  if (b == std::string::npos) return {key, -1};
  if (key.size() != b + 3 || key[b + 2] != ']' || key[b + 1] < '0' || key[b + 1] > '2') return {key, -2};
  return {key.substr(0, b), key[b + 1] - '0'};
}

/// Validates a dispersed or gridded key against the case schema.
const KeySpec& check_key(const std::string& origin, const std::string& where, const std::string& key,
                         std::string& case_key, int& component) {
  auto [ck, comp] = split_component(key);
  if (comp == -2) fail(origin, where, "'" + printable(key) + "': a component is written key[0], key[1] or key[2]");
  const KeySpec* spec = find_key(ck);
  if (!spec) fail(origin, where, "'" + printable(ck) + "' is not a case key (see tethersim keys)");
  if (spec->kind == KeyKind::Bool) fail(origin, where, "'" + ck + "' is a boolean: it cannot be dispersed");
  if (spec->kind == KeyKind::Inertia)
    fail(origin, where, "'" + ck + "' is an inertia tensor: it cannot be dispersed (set it per variant)");
  if (spec->kind == KeyKind::Choice)
    fail(origin, where, "'" + ck + "' is a choice of names: it cannot be dispersed (set it per variant)");
  if (spec->kind == KeyKind::Vector4)
    fail(origin, where, "'" + ck + "' is a quaternion: its components cannot be dispersed one by one (set it per variant)");
  if (spec->kind == KeyKind::Vector3 && comp < 0)
    fail(origin, where, "'" + ck + "' is a vector: disperse one component, e.g. " + ck + "[0]");
  if (spec->kind != KeyKind::Vector3 && comp >= 0) fail(origin, where, "'" + ck + "' is not a vector key");
  case_key = ck;
  component = comp;
  return *spec;
}

/// The base value of a vector key in the base case.
Vec3 base_vector(const Campaign& c, const std::string& case_key) {
  const Case base = c.parsed_case->with(c.case_set);
  const toml::table t = toml::parse(base.toml);
  const auto dot = case_key.find('.');
  const toml::array* a = nullptr;
  if (const toml::table* s = t.get_as<toml::table>(case_key.substr(0, dot))) a = s->get_as<toml::array>(case_key.substr(dot + 1));
  Vec3 v = Vec3::Zero();
  if (a && a->size() == 3)
    for (int j = 0; j < 3; ++j) {
      const toml::node& n = *a->get(static_cast<size_t>(j));
      v[j] = n.is_integer() ? static_cast<double>(n.as_integer()->get()) : n.as_floating_point()->get();
    }
  else if (const KeySpec* k = find_key(case_key); k && k->default_value)
    v = std::get<Vec3>(*k->default_value);
  return v;
}

}  // namespace

const char* model_name(TetherModel m) { return m == TetherModel::SingleSpring ? "single_spring" : "lumped"; }

const char* outcome_name(Outcome o) {
  switch (o) {
    case Outcome::Captured: return "captured";
    case Outcome::SlackAfterCapture: return "slack_after_capture";
    case Outcome::Collision: return "collision";
    case Outcome::Rupture: return "rupture";
    case Outcome::NotSettled: return "not_settled";
    case Outcome::Failed: return "failed";
    case Outcome::InvalidDraw: return "invalid_draw";
    case Outcome::AttachmentLost: return "attachment_lost";
    case Outcome::TetherEnd: return "tether_end";
    case Outcome::LongSlack: return "slack_longer_than";
    case Outcome::LowTension: return "min_tension_below";
  }
  return "unknown";
}

long long Campaign::grid_points() const {
  long long n = 1;
  for (const GridAxis& g : grid) n *= static_cast<long long>(g.values.size());
  return n;
}

long long Campaign::total_samples() const {
  switch (design) {
    case Design::Sobol: return samples * (static_cast<long long>(dispersions.size()) + 2);
    case Design::Subset:
      return samples + (max_levels - 1) * (samples - std::llround(static_cast<double>(samples) * level_probability));
    case Design::MonteCarlo: break;
  }
  return grid_points() * samples;
}

std::vector<std::string> Campaign::input_names() const {
  std::vector<std::string> v;
  for (const Dispersion& d : dispersions) v.push_back(d.key);
  for (const GridAxis& g : grid) v.push_back(g.key);
  return v;
}

std::string Campaign::hash(bool with_samples) const {
  std::string s = toml + '\x1f' + case_text + '\x1f' + (with_samples ? std::to_string(samples) : "") + '\x1f' +
                  TETHERSIM_VERSION;
  for (const std::string& o : case_set) s += '\x1f' + o;
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(fnv1a(s)));
  return b;
}

bool is_campaign_file(const std::string& path) {
  try {
    const toml::table t = toml::parse(read_input_file(path, "file"), std::string_view{path});
    return t.contains("campaign");
  } catch (...) {
    return false;
  }
}

Campaign read_campaign(const std::string& path, long long samples_override) {
  return parse_campaign(read_input_file(path, "campaign file"), path, samples_override);
}

/// Refuses overrides the sweep would override in turn, so they would be
/// silently ignored: a dispersed or gridded key (the draw sets it),
/// tether.segments (the models set it) and sensors.seed (drawn per sample
/// from the campaign's seed unless dispersed). Keys as the case reader reads
/// them (spaces around the key trimmed).
static void refuse_overridden_keys(const std::string& origin, const std::string& where,
                                   const std::vector<std::string>& set, const std::set<std::string>& drawn) {
  for (const std::string& o : set) {
    const std::string key = override_key(o);
    const std::string base = key.substr(0, key.find('['));
    std::string why;
    if (base == "tether.segments") why = "set by the models (lumped_segments for \"lumped\", 1 for \"single_spring\")";
    for (const std::string& d : drawn)
      if (d == key || d.substr(0, d.find('[')) == base) why = "dispersed or gridded: the draw would override it";
    if (why.empty() && base == "sensors.seed")
      why = "drawn for every sample from [campaign] seed and the sample index; disperse it to choose it";
    if (!why.empty())
      fail(origin, where, "'" + printable(key) + "' is " + why + ": it would be ignored (an override must not "
                          "change the draws)");
  }
}

/// [[variant]] tables: a name and overrides of the base case that neither
/// a dispersion nor a grid axis sets (a variant must not change the draws).
static void parse_variants(const toml::table& root, const std::string& origin, Campaign& c, const std::set<std::string>& drawn) {
  const toml::node* n = root.get("variant");
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a || a->empty()) fail(origin, "variant", "expected [[variant]] tables");
  if (a->size() > kMaxVariants)
    fail(origin, "variant", "at most " + std::to_string(kMaxVariants) + " variants, got " + std::to_string(a->size()));
  int idx = 0;
  for (const toml::node& e : *a) {
    const std::string where = "variant[" + std::to_string(idx++) + "]";
    const toml::table* t = e.as_table();
    if (!t) fail(origin, where, "expected a table");
    only_keys(*t, origin, where, campaign_table_keys("variant"));
    Variant v;
    const auto* name = t->get_as<std::string>("name");
    if (!name) fail(origin, where + ".name", "missing; expected a name such as \"paper\"");
    v.name = name->get();
    const bool ok = !v.name.empty() && v.name.size() <= 32 &&
                    std::all_of(v.name.begin(), v.name.end(), [](unsigned char ch) {
                      return std::isalnum(ch) || ch == '_' || ch == '-';
                    });
    if (!ok) fail(origin, where + ".name", "expected 1 to 32 letters, digits, '_' or '-', got '" + printable(v.name) + "'");
    for (const Variant& w : c.variants)
      if (w.name == v.name) fail(origin, where + ".name", "'" + v.name + "' names two variants");
    if (const toml::node* sn = t->get("set")) {
      v.set = strict_toml::strings(*sn, origin, where + ".set", "\"KEY=VALUE\" strings");
      refuse_overridden_keys(origin, where + ".set", v.set, drawn);
    }
    std::vector<std::string> all = c.case_set;
    all.insert(all.end(), v.set.begin(), v.set.end());
    try {
      c.parsed_case->with(all);  // the variant's base case must be valid
    } catch (const InputError& err) {
      throw InputError(origin + ": key '" + where + ".set': " + err.what());
    }
    c.variants.push_back(std::move(v));
  }
}

namespace {

/// The keys dispersed or gridded so far: each at most once.
struct KeyClaims {
  std::string origin;
  std::set<std::string> keys;
  void claim(const std::string& where, const std::string& key) {
    if (!keys.insert(key).second) fail(origin, where, "'" + printable(key) + "' is dispersed or gridded twice");
  }
  /// The `key` of table t at `where` (`missing`: the message without it),
  /// checked against the case schema and claimed; whether it is an Integer key.
  bool read_key(const toml::table& t, const std::string& where, const char* missing, std::string& key,
                std::string& case_key, int& component) {
    const auto* k = t.get_as<std::string>("key");
    if (!k) fail(origin, where + ".key", missing);
    key = k->get();
    const KeySpec& spec = check_key(origin, where + ".key", key, case_key, component);
    claim(where + ".key", key);
    return spec.kind == KeyKind::Integer;
  }
};

/// A dispersion's distribution and its parameters, checked so that no draw is infinite.
void parse_distribution(const toml::table& t, const std::string& origin, const std::string& where, Dispersion& d) {
  const auto* dist = t.get_as<std::string>("distribution");
  const std::string dn = dist ? dist->get() : "";
  if (dn == "normal" || dn == "truncated_normal") {
    d.distribution = dn == "normal" ? Distribution::Normal : Distribution::TruncatedNormal;
    d.mean = strict_toml::number(t, origin, where, "mean");
    d.std = strict_toml::number(t, origin, where, "std");
    if (!(d.std > 0.0)) fail(origin, where + ".std", "expected a number > 0");
    if (!std::isfinite(std::abs(d.mean) + 8.3 * d.std))
      fail(origin, where + ".std", "mean + 8.3 std overflows a double (draws would be infinite)");
    if (d.distribution == Distribution::TruncatedNormal) {
      d.min = strict_toml::number(t, origin, where, "min");
      d.max = strict_toml::number(t, origin, where, "max");
      if (!(d.min < d.max)) fail(origin, where + ".max", "expected max > min");
      // Resampling must accept often enough: at least 1e-3 of the mass inside.
      const double pin = 0.5 * (std::erf((d.max - d.mean) / (d.std * std::sqrt(2.0))) -
                                std::erf((d.min - d.mean) / (d.std * std::sqrt(2.0))));
      if (!(pin >= 1e-3))
        fail(origin, where, "[min, max] holds " + exact_number_text(pin) + " of the normal's mass (at least 1e-3 needed)");
    }
  } else if (dn == "uniform") {
    d.distribution = Distribution::Uniform;
    d.min = strict_toml::number(t, origin, where, "min");
    d.max = strict_toml::number(t, origin, where, "max");
    if (!(d.min < d.max)) fail(origin, where + ".max", "expected max > min");
    if (!std::isfinite(d.max - d.min))
      fail(origin, where + ".max", "max - min overflows a double (every draw would be infinite)");
  } else if (dn == "lognormal") {
    d.distribution = Distribution::Lognormal;
    d.mu = strict_toml::number(t, origin, where, "mu");
    d.sigma = strict_toml::number(t, origin, where, "sigma");
    if (!(d.sigma > 0.0)) fail(origin, where + ".sigma", "expected a number > 0 (std of ln X)");
    // Draws reach mu + 8.3 sigma (a 53-bit uniform's extreme normal quantile).
    if (!std::isfinite(std::exp(d.mu + 8.3 * d.sigma)))
      fail(origin, where + ".sigma", "exp(mu + 8.3 sigma) overflows a double (draws would be infinite)");
  } else if (dn == "choice") {
    d.distribution = Distribution::Choice;
    d.values = strict_toml::numbers(t, origin, where, "values");
    if (d.values.empty()) fail(origin, where + ".values", "expected a non-empty array");
  } else {
    fail(origin, where + ".distribution",
         "expected normal, truncated_normal, uniform, lognormal or choice, got '" + printable(dn) + "'");
  }
}

Dispersion parse_dispersion(const toml::table& t, const std::string& origin, const std::string& where,
                            KeyClaims& claims) {
  only_keys(t, origin, where, campaign_table_keys("dispersion"));
  Dispersion d;
  d.integer = claims.read_key(t, where, "missing; expected a case key such as \"target.mass\"", d.key, d.case_key,
                              d.component);
  try {
    parse_distribution(t, origin, where, d);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + " (the dispersion of " + d.key + ")");
  }
  return d;
}

/// A grid axis's values: `values`, or `linspace`/`logspace` = [first, last, n].
std::vector<double> grid_values(const toml::table& t, const std::string& origin, const std::string& where) {
  std::vector<double> values;
  const int given = t.contains("values") + t.contains("linspace") + t.contains("logspace");
  if (given != 1) fail(origin, where, "expected exactly one of values, linspace = [a, b, n], logspace = [a, b, n]");
  if (t.contains("values")) {
    values = strict_toml::numbers(t, origin, where, "values");
  } else {
    const bool lg = t.contains("logspace");
    const std::vector<double> p = strict_toml::numbers(t, origin, where, lg ? "logspace" : "linspace");
    const std::string w = where + (lg ? ".logspace" : ".linspace");
    if (p.size() != 3 || p[2] < 1 || p[2] != std::floor(p[2]) || p[2] > 100000)
      fail(origin, w, "expected [first, last, n] with n a whole number in [1, 100000]");
    if (lg && !(p[0] > 0.0 && p[1] > 0.0)) fail(origin, w, "expected positive first and last values");
    const int m = static_cast<int>(p[2]);
    for (int j = 0; j < m; ++j) {
      const double f = m == 1 ? 0.0 : static_cast<double>(j) / (m - 1);
      values.push_back(lg ? std::exp(std::log(p[0]) + f * (std::log(p[1]) - std::log(p[0])))
                            : p[0] + f * (p[1] - p[0]));
    }
  }
  if (values.empty()) fail(origin, where + ".values", "expected a non-empty array");
  return values;
}

GridAxis parse_grid_axis(const toml::table& t, const std::string& origin, const std::string& where,
                         KeyClaims& claims) {
  only_keys(t, origin, where, campaign_table_keys("grid"));
  GridAxis g;
  g.integer = claims.read_key(t, where, "missing; expected a case key", g.key, g.case_key, g.component);
  try {
    g.values = grid_values(t, origin, where);
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + " (the grid axis of " + g.key + ")");
  }
  if (const toml::node* ln = t.get("link")) {
    for (const std::string& key : strict_toml::strings(*ln, origin, where + ".link", "case keys")) {
      LinkedKey lk;
      lk.key = key;
      const KeySpec& ls = check_key(origin, where + ".link", lk.key, lk.case_key, lk.component);
      lk.integer = ls.kind == KeyKind::Integer;
      claims.claim(where + ".link", lk.key);
      g.links.push_back(lk);
    }
  }
  return g;
}

/// The [[name]] tables of `root` (none when absent), each as `one` parses it.
template <class T, class F>
void parse_tables(const toml::table& root, const std::string& origin, const char* name, std::vector<T>& out, F one) {
  const toml::node* n = root.get(name);
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) fail(origin, name, std::string("expected [[") + name + "]] tables");
  int idx = 0;
  for (const toml::node& e : *a) {
    const std::string where = std::string(name) + "[" + std::to_string(idx++) + "]";
    const toml::table* t = e.as_table();
    if (!t) fail(origin, where, "expected a table");
    out.push_back(one(*t, where));
  }
}

std::vector<TetherModel> parse_models(const toml::table& cam, const std::string& origin) {
  const toml::node* n = cam.get("models");
  if (!n) return {TetherModel::SingleSpring, TetherModel::Lumped};
  std::vector<TetherModel> models;
  const toml::array* a = n->as_array();
  if (!a || a->empty()) fail(origin, "campaign.models", "expected a non-empty array of \"single_spring\", \"lumped\"");
  for (const toml::node& e : *a) {
    const std::string m = e.is_string() ? e.as_string()->get() : "";
    TetherModel mm;
    if (m == "single_spring") mm = TetherModel::SingleSpring;
    else if (m == "lumped") mm = TetherModel::Lumped;
    else fail(origin, "campaign.models", "expected \"single_spring\" or \"lumped\", got '" + printable(m) + "'");
    for (TetherModel x : models)
      if (x == mm) fail(origin, "campaign.models", "'" + m + "' listed twice");
    models.push_back(mm);
  }
  return models;
}

/// One [campaign] keep entry: "first:K", "lost", "outcome:NAME", "worst:METRIC:K", "least:METRIC:K".
KeepRule parse_keep_rule(const std::string& text, const std::string& origin, const std::string& where) {
  KeepRule r;
  r.text = text;
  const auto count = [&](const std::string& n) {
    char* end = nullptr;
    const long long k = std::strtoll(n.c_str(), &end, 10);
    if (n.empty() || *end != '\0' || k < 1 || k > 100000)
      fail(origin, where, "'" + printable(text) + "': expected a count in [1, 100000] after the last ':'");
    return k;
  };
  const size_t a = text.find(':'), b = a == std::string::npos ? a : text.find(':', a + 1);
  const std::string head = text.substr(0, a);
  if (text == "lost") {
    r.kind = KeepRule::Kind::Lost;
  } else if (head == "first" && b == std::string::npos && a != std::string::npos) {
    r.kind = KeepRule::Kind::First;
    r.count = count(text.substr(a + 1));
  } else if (head == "outcome" && b == std::string::npos && a != std::string::npos) {
    r.kind = KeepRule::Kind::Outcome;
    const std::string name = text.substr(a + 1);
    int k = 0;
    while (k < kOutcomes && name != outcome_name(static_cast<Outcome>(k))) ++k;
    if (k == kOutcomes) {
      std::string names;
      for (int o = 0; o < kOutcomes; ++o) names += std::string(o ? ", " : "") + outcome_name(static_cast<Outcome>(o));
      fail(origin, where, "'" + printable(text) + "': unknown outcome; expected one of " + names);
    }
    r.outcome = static_cast<Outcome>(k);
  } else if ((head == "worst" || head == "least") && b != std::string::npos) {
    r.kind = head == "worst" ? KeepRule::Kind::Worst : KeepRule::Kind::Least;
    const std::string metric = text.substr(a + 1, b - a - 1);
    const auto& f = metric_fields();
    r.field = f.size();
    for (size_t q = 0; q < f.size(); ++q)
      if (metric == f[q].name) r.field = q;
    if (r.field == f.size())
      fail(origin, where, "'" + printable(text) + "': unknown metric '" + printable(metric) + "' (a run --json number)");
    r.count = count(text.substr(b + 1));
  } else {
    fail(origin, where, "'" + printable(text) + "': expected \"first:K\", \"lost\", \"outcome:NAME\", "
                        "\"worst:METRIC:K\" or \"least:METRIC:K\"");
  }
  return r;
}

/// [campaign] keep and keep_limit_mb; keep_runs = K is keep = ["first:K"].
void parse_keep(const toml::table& cam, const std::string& origin, Campaign& c) {
  if (const toml::node* n = cam.get("keep")) {
    if (cam.contains("keep_runs"))
      fail(origin, "campaign.keep", "give keep or keep_runs, not both (keep_runs = K is keep = [\"first:K\"])");
    const std::vector<std::string> rules = strict_toml::strings(*n, origin, "campaign.keep", "retention rules");
    for (size_t k = 0; k < rules.size(); ++k)
      c.keep.push_back(parse_keep_rule(rules[k], origin, "campaign.keep[" + std::to_string(k) + "]"));
  } else if (c.keep_runs > 0) {
    c.keep.push_back(parse_keep_rule("first:" + std::to_string(c.keep_runs), origin, "campaign.keep_runs"));
  }
  c.keep_runs = 0;
  for (const KeepRule& r : c.keep)
    if (r.kind == KeepRule::Kind::First) c.keep_runs = std::max(c.keep_runs, r.count);
  if (const toml::node* n = cam.get("keep_limit_mb")) {
    const double v = n->is_number() ? n->value<double>().value_or(kNaN) : kNaN;
    if (!(v > 0.0 && v <= 1e7)) fail(origin, "campaign.keep_limit_mb", "expected a size in (0, 1e7] MiB");
    c.keep_limit_mb = v;
  }
}

/// [campaign] level_probability and max_levels: subset simulation's only.
void parse_subset_keys(const toml::table& cam, const std::string& origin, Campaign& c) {
  const bool subset = c.design == Design::Subset;
  for (const char* k : {"level_probability", "max_levels", "noise_hold"})
    if (cam.contains(k) && !subset)
      fail(origin, std::string("campaign.") + k, "applies to method = \"subset\" only");
  if (!subset) return;
  if (const toml::node* n = cam.get("level_probability")) {
    const double p = n->is_number() ? n->value<double>().value_or(kNaN) : kNaN;
    const double inv = 1.0 / p;
    if (!(p > 0.0 && p <= 0.5) || std::abs(inv - std::round(inv)) > 1e-9)
      fail(origin, "campaign.level_probability", "expected 1/k for a whole k >= 2 (0.1, 0.2, 0.25, 0.5)");
    c.level_probability = p;
  }
  if (const toml::node* n = cam.get("max_levels")) {
    const auto* i = n->as_integer();
    if (!i || i->get() < 1 || i->get() > 30) fail(origin, "campaign.max_levels", "expected an integer in [1, 30]");
    c.max_levels = static_cast<int>(i->get());
  }
  if (const toml::node* n = cam.get("noise_hold")) {
    const double q = n->is_number() ? n->value<double>().value_or(kNaN) : kNaN;
    if (!(q >= 0.0 && q < 1.0)) fail(origin, "campaign.noise_hold", "expected a probability in [0, 1)");
    c.noise_hold = q;
  }
  const double seeds = static_cast<double>(c.samples) * c.level_probability;
  if (std::abs(seeds - std::round(seeds)) > 1e-6 || seeds < 1.0)
    fail(origin, "campaign.samples", "samples x level_probability = " + number_text(seeds) +
                                         ": a level's seeds must be a whole number >= 1 (e.g. samples = 500 with 0.1)");
}

/// The [campaign] table's own keys (the base case's path, not its text).
void parse_campaign_table(const toml::table& root, const std::string& path, long long samples_override, Campaign& c) {
  const std::string origin = printable(path);
  const toml::table* cam = root.get_as<toml::table>("campaign");
  if (!cam)
    throw InputError(origin + ": not a campaign file: no [campaign] table (a case file runs with tethersim run)");
  only_keys(root, origin, "", {"campaign", "dispersion", "grid", "variant"});
  only_keys(*cam, origin, "campaign", campaign_table_keys("campaign"));
  auto integer = [&](const char* name, long long lo, long long hi, long long def) {
    const toml::node* n = cam->get(name);
    if (!n) return def;
    const auto* i = n->as_integer();
    if (!i || i->get() < lo || i->get() > hi)
      fail(origin, std::string("campaign.") + name,
           "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return static_cast<long long>(i->get());
  };
  const auto* case_node = cam->get_as<std::string>("case");
  if (!case_node) fail(origin, "campaign.case", "missing; expected the base case file, relative to this file");
  const fs::path cp = fs::path(case_node->get()).is_absolute() ? fs::path(case_node->get())
                                                               : fs::path(path).parent_path() / case_node->get();
  c.case_path = cp.lexically_normal().string();
  c.samples = samples_override > 0 ? samples_override : integer("samples", 1, kMaxCampaignSamples, 1);
  c.seed = static_cast<uint64_t>(integer("seed", 0, std::numeric_limits<long long>::max(), 1));
  c.lumped_segments = static_cast<int>(integer("lumped_segments", 2, kMaxSegments, 50));
  c.keep_runs = integer("keep_runs", 0, 1000, 0);
  parse_keep(*cam, origin, c);
  if (const toml::node* n = cam->get("settle_fraction")) {
    const double v = n->is_number() ? n->value<double>().value_or(kNaN) : kNaN;
    if (!(v > 0.0 && v <= 1.0)) fail(origin, "campaign.settle_fraction", "expected a number in (0, 1]");
    c.settle_fraction = v;
  }
  if (const toml::node* n = cam->get("loss")) c.loss = parse_loss_criterion(*n, origin);
  if (const toml::node* n = cam->get("method")) {
    const auto* m = n->as_string();
    if (!m || (m->get() != "monte_carlo" && m->get() != "sobol" && m->get() != "subset"))
      fail(origin, "campaign.method", "expected \"monte_carlo\", \"sobol\" or \"subset\"");
    c.design = m->get() == "sobol" ? Design::Sobol : m->get() == "subset" ? Design::Subset : Design::MonteCarlo;
  }
  parse_subset_keys(*cam, origin, c);
  if (const toml::node* n = cam->get("set")) c.case_set = strict_toml::strings(*n, origin, "campaign.set", "\"KEY=VALUE\" strings");
  c.models = parse_models(*cam, origin);
}

/// The base case's text, parsed once, valid alone and with [campaign] set.
void load_base_case(Campaign& c, const std::string& origin, const std::string* case_text) {
  try {
    c.case_text = case_text ? *case_text : read_input_file(c.case_path, "case file");
    c.parsed_case.emplace(c.case_text, c.case_path);
    c.parsed_case->with({});  // the base case itself must be valid
  } catch (const InputError& e) {
    throw InputError(origin + ": key 'campaign.case': " + e.what());
  }
  try {
    c.parsed_case->with(c.case_set);  // and with [campaign] set
  } catch (const InputError& e) {
    throw InputError(origin + ": key 'campaign.set': " + e.what());
  }
}

/// Every variant under every model, variants outermost, each with its base case read once.
void build_arms(Campaign& c) {
  for (int v = 0; v < std::max<int>(1, static_cast<int>(c.variants.size())); ++v)
    for (TetherModel m : c.models) {
      Arm a;
      a.model = m;
      a.variant = c.variants.empty() ? -1 : v;
      a.name = c.variants.empty() ? model_name(m) : c.variants[static_cast<size_t>(v)].name + "." + model_name(m);
      a.base_overrides = arm_overrides(c, a);
      a.base = c.parsed_case->overridden(a.base_overrides);
      c.arms.push_back(a);
    }
}

}  // namespace

Campaign parse_campaign(const std::string& text, const std::string& path, long long samples_override,
                        const std::string* case_text) {
  Campaign c;
  c.path = path;
  c.toml = text;
  const std::string origin = printable(path);
  const toml::table root = strict_toml::parse(c.toml, path);
  parse_campaign_table(root, path, samples_override, c);
  load_base_case(c, origin, case_text);
  KeyClaims claims{origin, {}};
  parse_tables(root, origin, "dispersion", c.dispersions, [&](const toml::table& t, const std::string& where) {
    return parse_dispersion(t, origin, where, claims);
  });
  parse_tables(root, origin, "grid", c.grid, [&](const toml::table& t, const std::string& where) {
    return parse_grid_axis(t, origin, where, claims);
  });
  for (const Dispersion& d : c.dispersions)
    if (d.component >= 0) c.base_vectors[d.case_key] = base_vector(c, d.case_key);
  for (const GridAxis& g : c.grid) {
    if (g.component >= 0) c.base_vectors[g.case_key] = base_vector(c, g.case_key);
    for (const LinkedKey& l : g.links)
      if (l.component >= 0) c.base_vectors[l.case_key] = base_vector(c, l.case_key);
  }
  // Keys the models set themselves.
  if (claims.keys.count("tether.segments")) fail(origin, "dispersion", "tether.segments is set by the models");
  refuse_overridden_keys(origin, "campaign.set", c.case_set, claims.keys);
  parse_variants(root, origin, c, claims.keys);
  build_arms(c);
  if (c.design == Design::Sobol && !c.grid.empty())
    fail(origin, "grid", "method = \"sobol\" draws the dispersions from its design; a grid axis has no place in it");
  if (c.design == Design::Sobol && c.dispersions.size() < 2)
    fail(origin, "campaign.method", "method = \"sobol\" needs at least two [[dispersion]] inputs to apportion the "
                                    "variance among");
  if (c.design == Design::Subset && !c.grid.empty())
    fail(origin, "grid", "method = \"subset\" draws the dispersions in its chains; a grid axis has no place in it");
  if (c.design == Design::Subset && c.dispersions.empty())
    fail(origin, "campaign.method", "method = \"subset\" needs at least one [[dispersion]] input");
  double total = static_cast<double>(c.samples);  // in double: the product of the axes may overflow an integer
  for (const GridAxis& g : c.grid) total *= static_cast<double>(g.values.size());
  if (c.design == Design::Sobol) total *= static_cast<double>(c.dispersions.size() + 2);
  if (c.design == Design::Subset) total *= 1.0 + (c.max_levels - 1) * (1.0 - c.level_probability);
  if (total > static_cast<double>(kMaxCampaignSamples))
    fail(origin, "campaign.samples", "grid points x samples = " + exact_number_text(total) + " exceeds the limit of " +
                                         std::to_string(kMaxCampaignSamples));
  return c;
}

namespace {

/// The value at cumulative probability u in (0, 1) of a dispersion (a Sobol design's input).
double quantile(const Dispersion& d, double u) {
  switch (d.distribution) {
    case Distribution::Normal: return d.mean + d.std * normal_quantile(u);
    case Distribution::TruncatedNormal: {
      const double a = normal_cdf((d.min - d.mean) / d.std), b = normal_cdf((d.max - d.mean) / d.std);
      return std::clamp(d.mean + d.std * normal_quantile(a + u * (b - a)), d.min, d.max);
    }
    case Distribution::Uniform: return d.min + u * (d.max - d.min);
    case Distribution::Lognormal: return std::exp(d.mu + d.sigma * normal_quantile(u));
    case Distribution::Choice:
      return d.values[std::min(d.values.size() - 1, static_cast<size_t>(u * static_cast<double>(d.values.size())))];
  }
  return kNaN;
}

}  // namespace

double dispersion_at_normal(const Dispersion& d, double u) {
  switch (d.distribution) {
    case Distribution::Normal: return d.mean + d.std * u;
    case Distribution::Lognormal: return std::exp(d.mu + d.sigma * u);
    default: return quantile(d, std::clamp(normal_cdf(u), 0.0, std::nextafter(1.0, 0.0)));
  }
}

namespace {

/// Dispersion ds's value for sample ui: Philox counters (seed, sample, key
/// hash, attempt), so a draw depends on nothing else.
double draw_value(const Campaign& c, const Dispersion& ds, uint64_t ui) {
  const uint64_t kh = fnv1a(ds.key);
  double v = kNaN;
  switch (ds.distribution) {
    case Distribution::Normal: {
      const auto [a, b] = philox(c.seed, ui, kh, 0);
      v = ds.mean + ds.std * r123::boxmuller(a, b).x;
      break;
    }
    case Distribution::TruncatedNormal:
      // Resampled, never clamped: the next attempt is a fresh counter.
      for (uint32_t k = 0; k < static_cast<uint32_t>(kMaxTruncationAttempts); ++k) {
        const auto [a, b] = philox(c.seed, ui, kh, k);
        const double x = ds.mean + ds.std * r123::boxmuller(a, b).x;
        if (x >= ds.min && x <= ds.max) {
          v = x;
          break;
        }
      }
      break;
    case Distribution::Uniform:
      v = ds.min + (ds.max - ds.min) * uniform01(philox(c.seed, ui, kh, 0).first);
      break;
    case Distribution::Lognormal: {
      const auto [a, b] = philox(c.seed, ui, kh, 0);
      v = std::exp(ds.mu + ds.sigma * r123::boxmuller(a, b).x);
      break;
    }
    case Distribution::Choice: {
      const double u = uniform01(philox(c.seed, ui, kh, 0).first);
      v = ds.values[std::min(ds.values.size() - 1, static_cast<size_t>(u * static_cast<double>(ds.values.size())))];
      break;
    }
  }
  return v;
}

/// The case keys a draw sets, a vector key's components gathered on its base value.
struct DrawnKeys {
  const Campaign& c;
  std::map<std::string, Vec3> vectors;
  std::map<std::string, double> scalars;
  std::map<std::string, bool> integer_key;

  void put(const std::string& case_key, int comp, bool integer, double v) {
    if (comp >= 0) {
      auto it = vectors.find(case_key);
      if (it == vectors.end()) it = vectors.emplace(case_key, c.base_vectors.at(case_key)).first;
      it->second[comp] = v;
    } else {
      scalars[case_key] = integer ? std::round(v) : v;
      integer_key[case_key] = integer;
    }
  }
};

}  // namespace

Draw draw_sample(const Campaign& c, long long i) {
  std::vector<double> inputs;
  if (c.design == Design::Sobol) {
    const long long w = static_cast<long long>(c.dispersions.size()) + 2;
    const std::vector<double> u = saltelli_point(i, static_cast<int>(w - 2), c.seed);
    for (size_t k = 0; k < c.dispersions.size(); ++k) inputs.push_back(quantile(c.dispersions[k], u[k]));
    // The sensor noise is one more input of the design: a's (the row's first
    // run's seed) in a and in every ab_i, b's in b.
    const long long noise_run = i - i % w + (i % w == 1 ? 1 : 0);
    Draw d = draw_at(c, noise_run, std::move(inputs));
    d.grid_point = 0;
    return d;
  }
  for (const Dispersion& ds : c.dispersions) inputs.push_back(draw_value(c, ds, static_cast<uint64_t>(i)));
  long long g = i / c.samples;
  std::vector<double> grid_values(c.grid.size());
  for (size_t a = c.grid.size(); a-- > 0;) {  // the last axis varies fastest
    const long long n = static_cast<long long>(c.grid[a].values.size());
    grid_values[a] = c.grid[a].values[static_cast<size_t>(g % n)];
    g /= n;
  }
  inputs.insert(inputs.end(), grid_values.begin(), grid_values.end());
  return draw_at(c, i, std::move(inputs));
}

Draw draw_at_normal(const Campaign& c, long long i, const std::vector<double>& u) {
  std::vector<double> x(u.size());
  for (size_t k = 0; k < u.size(); ++k) x[k] = dispersion_at_normal(c.dispersions[k], u[k]);
  return draw_at(c, i, std::move(x));
}

Draw draw_at(const Campaign& c, long long i, std::vector<double> inputs) {
  Draw d;
  const uint64_t ui = static_cast<uint64_t>(i);
  d.grid_point = i / c.samples;
  DrawnKeys keys{c, {}, {}, {}};
  for (size_t k = 0; k < c.dispersions.size(); ++k) {
    const Dispersion& ds = c.dispersions[k];
    if (ds.integer) inputs[k] = std::round(inputs[k]);
    keys.put(ds.case_key, ds.component, ds.integer, inputs[k]);
  }
  for (size_t a = 0; a < c.grid.size(); ++a) {
    double& v = inputs[c.dispersions.size() + a];
    if (c.grid[a].integer) v = std::round(v);
    keys.put(c.grid[a].case_key, c.grid[a].component, c.grid[a].integer, v);
    for (const LinkedKey& l : c.grid[a].links) keys.put(l.case_key, l.component, l.integer, v);
  }
  d.inputs = std::move(inputs);
  // A sample's sensor noise: its own seed from (seed, i), unless dispersed.
  if (!keys.scalars.count("sensors.seed")) {
    const uint64_t s = philox(c.seed, ui, fnv1a("sensors.seed"), 0).first >> 2;  // < 2^62 < 9e18
    d.settings.push_back({"sensors.seed", static_cast<long long>(s)});
  }
  for (const auto& [k, v] : keys.scalars) {
    if (keys.integer_key[k] && std::isfinite(v))
      d.settings.push_back({k, static_cast<long long>(v)});
    else
      d.settings.push_back({k, v});  // nan: the case reader refuses it (an invalid draw)
  }
  for (const auto& [k, v] : keys.vectors) d.settings.push_back({k, v});
  return d;
}

std::vector<std::string> arm_overrides(const Campaign& c, const Arm& a) {
  std::vector<std::string> set = c.case_set;
  if (a.variant >= 0) {
    const std::vector<std::string>& v = c.variants.at(static_cast<size_t>(a.variant)).set;
    set.insert(set.end(), v.begin(), v.end());
  }
  set.push_back("tether.segments=" + std::to_string(a.model == TetherModel::Lumped ? c.lumped_segments : 1));
  return set;
}

std::vector<std::string> sample_overrides(const Campaign& c, long long i, const Arm& a) {
  return draw_overrides(c, draw_sample(c, i), a);
}

std::vector<std::string> draw_overrides(const Campaign& c, const Draw& d, const Arm& a) {
  std::vector<std::string> set = arm_overrides(c, a);
  const std::string segments = set.back();
  set.pop_back();
  for (const KeySetting& s : d.settings) set.push_back(setting_text(s));
  set.push_back(segments);
  return set;
}

Case sample_case(const Campaign& c, long long i, const Arm& a, bool with_text) {
  return draw_case(c, draw_sample(c, i), a, with_text);
}

Case draw_case(const Campaign& c, const Draw& d, const Arm& a, bool with_text) {
  if (!with_text && a.base && a.base_overrides == arm_overrides(c, a)) return a.base->with_settings(d.settings);
  const std::vector<std::string> set = draw_overrides(c, d, a);
  return c.parsed_case ? c.parsed_case->with(set) : parse_case(c.case_text, c.case_path, set);
}

const std::vector<MetricField>& metric_fields() {
  // The run's metrics (NaN where unset), with the event records after
  // t_final_s where the campaign files have always had them.
  static const std::vector<MetricField> fields = [] {
    std::vector<MetricField> all;
    for (const RunMetricField& f : run_metric_fields()) {
      all.push_back({f.name, f.unit, [get = f.get](const RunResult& r) { return get(r).value_or(kNaN); }});
      if (std::string(f.name) == "t_final_s")
        all.push_back({"events", "-", [](const RunResult& r) { return static_cast<double>(r.events.size()); }});
    }
    return all;
  }();
  static const std::vector<MetricField> with_counters = [] {
    std::vector<MetricField> all = fields;
    for (const SolverCounterField& f : kSolverCounterFields)
      if (f.summarised)
        all.push_back({f.name, "-", [m = f.member](const RunResult& r) { return static_cast<double>(r.counters.*m); }});
    return all;
  }();
  return with_counters;
}

}  // namespace tethersim
