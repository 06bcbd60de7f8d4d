/// @file report.cpp
/// The HTML report of a campaign file (report.hpp): read with the HDF5 C
/// API, written as one page with inline SVG figures and no external resource.
#include "tethersim/io/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <vector>

#include "io/hdf5_io.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/text.hpp"
#include "tethersim/version.hpp"

namespace tethersim {
namespace {

using namespace h5;

/// Rows of failed and lost samples listed per arm; the rest are counted.
constexpr size_t kListedSamples = 100;

/// The metrics the quantile table and the histograms show.
const char* const kReportMetrics[] = {"peak_tension_N",         "peak_tension_target_N", "settling_time_s",
                                      "deployed_length_final_m", "min_tension_capture_window_N", "longest_slack_s",
                                      "max_motor_voltage_V"};

/// Text as HTML: the markup characters escaped, control characters but
/// newline and tab left out (a file's text is shown, never interpreted).
std::string esc(const std::string& s) {
  std::string o;
  for (char ch : s) switch (ch) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default:
        if (static_cast<unsigned char>(ch) >= 0x20 || ch == '\n' || ch == '\t') o += ch;
    }
  return o;
}

std::string num(double v, int digits = 4) {
  if (!std::isfinite(v)) return std::isnan(v) ? "–" : (v > 0 ? "∞" : "−∞");
  char b[64];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string x; std::getline(in, x, sep);) out.push_back(x);
  return out;
}

double attr_double(hid_t f, const std::string& obj, const char* name) {
  if (H5Aexists_by_name(f, obj.c_str(), name, H5P_DEFAULT) <= 0) return std::nan("");
  double v = std::nan("");
  Handle a(H5Aopen_by_name(f, obj.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, name);
  check(H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v), std::string("reading attribute ") + name);
  return v;
}

/// An attribute as text, whatever its type ("" when absent).
std::string attr_text(hid_t f, const std::string& obj, const char* name) {
  if (H5Aexists_by_name(f, obj.c_str(), name, H5P_DEFAULT) <= 0) return "";
  H5T_class_t cls = H5T_NO_CLASS;
  {
    Handle a(H5Aopen_by_name(f, obj.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, name);
    Handle t(H5Aget_type(a.get()), H5Tclose, "H5Aget_type");
    cls = H5Tget_class(t.get());
  }
  if (cls == H5T_STRING) return read_string_attribute(f, obj, name);
  if (cls == H5T_INTEGER) return std::to_string(read_int_attribute(f, obj, name));
  return num(attr_double(f, obj, name), 17);
}

std::vector<std::string> members(hid_t f, const std::string& group) {
  std::vector<std::string> out;
  if (!exists(f, group)) return out;
  Handle g(H5Gopen2(f, group.c_str(), H5P_DEFAULT), H5Gclose, "opening " + group);
  H5G_info_t info{};
  check(H5Gget_info(g.get(), &info), "H5Gget_info");
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    const ssize_t n = H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, k, nullptr, 0, H5P_DEFAULT);
    std::string name(static_cast<size_t>(std::max<ssize_t>(n, 0)), '\0');
    H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, k, name.data(), name.size() + 1, H5P_DEFAULT);
    out.push_back(name);
  }
  return out;
}

/// A horizontal bar chart with 95 % interval whiskers, values in [0, xmax].
std::string svg_bars(const std::vector<std::string>& labels, const std::vector<double>& p,
                     const std::vector<double>& lo, const std::vector<double>& hi, const std::string& axis, double xmax) {
  const int row = 26, left = 230, width = 640, h = row * static_cast<int>(labels.size()) + 40;
  std::ostringstream s;
  s << "<svg role=\"img\" viewBox=\"0 0 " << left + width + 70 << " " << h << "\" class=\"figure\">";
  auto x = [&](double v) { return left + width * std::clamp(v / xmax, 0.0, 1.0); };
  for (size_t k = 0; k < labels.size(); ++k) {
    const int y = 10 + row * static_cast<int>(k);
    s << "<text x=\"" << left - 8 << "\" y=\"" << y + 15 << "\" text-anchor=\"end\">" << esc(labels[k]) << "</text>";
    if (std::isfinite(p[k]))
      s << "<rect x=\"" << left << "\" y=\"" << y + 3 << "\" width=\"" << x(p[k]) - left
        << "\" height=\"16\" class=\"bar\"/>";
    if (std::isfinite(lo[k]) && std::isfinite(hi[k]))
      s << "<line x1=\"" << x(lo[k]) << "\" x2=\"" << x(hi[k]) << "\" y1=\"" << y + 11 << "\" y2=\"" << y + 11
        << "\" class=\"ci\"/>";
    s << "<text x=\"" << x(std::isfinite(hi[k]) ? hi[k] : p[k]) + 6 << "\" y=\"" << y + 15 << "\">" << num(p[k], 3)
      << "</text>";
  }
  for (int t = 0; t <= 4; ++t)
    s << "<text x=\"" << left + width * t / 4 << "\" y=\"" << h - 6 << "\" text-anchor=\"middle\" class=\"tick\">"
      << num(xmax * t / 4, 3) << "</text>";
  s << "<text x=\"" << left + width / 2 << "\" y=\"" << h - 20 << "\" text-anchor=\"middle\" class=\"tick\">" << esc(axis)
    << "</text></svg>";
  return s.str();
}

/// Outlined histograms of one metric, an arm a colour, on shared bins.
std::string svg_histogram(const std::vector<std::string>& arms, const std::vector<std::vector<double>>& v,
                          const std::string& axis) {
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& x : v)
    for (double y : x)
      if (std::isfinite(y)) lo = std::min(lo, y), hi = std::max(hi, y);
  if (!(hi >= lo)) return "<p>No finite values.</p>";
  if (hi == lo) hi = lo + 1.0;
  const int bins = 30, W = 900, H = 220, left = 50;
  std::vector<std::vector<int>> counts(v.size(), std::vector<int>(bins, 0));
  int top = 1;
  for (size_t a = 0; a < v.size(); ++a)
    for (double y : v[a])
      if (std::isfinite(y)) top = std::max(top, ++counts[a][std::min(bins - 1, static_cast<int>((y - lo) / (hi - lo) * bins))]);
  std::ostringstream s;
  s << "<svg role=\"img\" viewBox=\"0 0 " << left + W + 40 << " " << H + 60 << "\" class=\"figure\">";
  for (size_t a = 0; a < v.size(); ++a) {
    s << "<polyline class=\"arm" << a % 6 << "\" points=\"";
    for (int b = 0; b < bins; ++b) {
      const double y = H - static_cast<double>(H) * counts[a][b] / top + 10;
      s << left + W * b / bins << "," << y << " " << left + W * (b + 1) / bins << "," << y << " ";
    }
    s << "\"/><text x=\"" << W - 200 << "\" y=\"" << 24 + 16 * a << "\" class=\"arm" << a % 6 << " legend\">"
      << esc(arms[a]) << "</text>";
  }
  s << "<text x=\"" << left << "\" y=\"" << H + 28 << "\" class=\"tick\">" << num(lo) << "</text><text x=\"" << left + W
    << "\" y=\"" << H + 28 << "\" text-anchor=\"end\" class=\"tick\">" << num(hi) << "</text><text x=\"" << left + W / 2
    << "\" y=\"" << H + 48 << "\" text-anchor=\"middle\" class=\"tick\">" << esc(axis) << " (samples per bin, at most "
    << top << ")</text></svg>";
  return s.str();
}

struct Report {
  hid_t f;
  std::string shown;
  std::vector<std::string> arms;
  bool subset = false;
  std::ostringstream o;

  void provenance(const std::string& path) {
    o << "<section id=\"provenance\"><h2>Provenance</h2><table>";
    for (const char* a : {"tethersim_version", "campaign_path", "campaign_hash", "seed", "samples", "samples_total",
                          "models", "arms", "variants"}) {
      const std::string v = attr_text(f, ".", a);
      if (!v.empty()) o << "<tr><th>" << a << "</th><td>" << esc(v) << "</td></tr>";
    }
    o << "<tr><th>file</th><td>" << esc(path) << "</td></tr><tr><th>report by</th><td>tethersim " << esc(version())
      << "</td></tr></table></section>";
  }

  void purpose() {
    const std::string toml = attr_text(f, ".", "campaign");
    // The file's leading comment, its paragraphs (split at empty comment lines) as paragraphs.
    std::vector<std::string> paragraphs(1);
    for (const std::string& line : split(toml, '\n')) {
      if (line.rfind("#", 0) != 0) break;
      const std::string text = line.substr(std::min<size_t>(2, line.size()));
      if (text.find_first_not_of(' ') == std::string::npos) {
        if (!paragraphs.back().empty()) paragraphs.emplace_back();
      } else {
        paragraphs.back() += (paragraphs.back().empty() ? "" : " ") + text;
      }
    }
    o << "<section id=\"purpose\"><h2>Purpose</h2>";
    for (const std::string& p : paragraphs)
      if (!p.empty()) o << "<p class=\"purpose\">" << esc(p) << "</p>";
    o << "<details><summary>The campaign file</summary><pre>" << esc(toml)
      << "</pre></details><details><summary>The base case</summary><pre>" << esc(attr_text(f, ".", "case"))
      << "</pre></details></section>";
  }

  void outcomes() {
    o << "<section id=\"outcomes\"><h2>Outcomes</h2>";
    const std::vector<std::string> names = split(attr_text(f, "statistics/" + arms[0] + "/outcomes", "rows"), ',');
    o << "<div class=\"wide\"><table><tr><th>outcome</th>";
    for (const std::string& a : arms) o << "<th>" << esc(a) << "</th>";
    o << "</tr>";
    std::vector<std::vector<long long>> count(arms.size(), std::vector<long long>(names.size(), 0));
    std::vector<std::vector<double>> t(arms.size());
    for (size_t a = 0; a < arms.size(); ++a) {
      for (long long oc : read_ints(f, "samples/" + arms[a] + "/outcome"))
        if (oc >= 0 && static_cast<size_t>(oc) < names.size()) ++count[a][static_cast<size_t>(oc)];
      t[a] = read_doubles(f, "statistics/" + arms[a] + "/outcomes");
    }
    for (size_t k = 0; k < names.size(); ++k) {
      bool any = false;
      for (size_t a = 0; a < arms.size(); ++a) any |= count[a][k] > 0;
      if (!any) continue;
      o << "<tr><td>" << esc(names[k]) << "</td>";
      for (size_t a = 0; a < arms.size(); ++a)
        o << "<td>" << num(t[a][3 * k], 3) << " [" << num(t[a][3 * k + 1], 3) << ", " << num(t[a][3 * k + 2], 3)
          << "] <span class=\"n\">(" << count[a][k] << ")</span></td>";
      o << "</tr>";
    }
    std::vector<double> p, lo, hi;
    o << "<tr class=\"loss\"><td>capture lost</td>";
    for (const std::string& a : arms) {
      const std::vector<double> l = read_doubles(f, "statistics/" + a + "/loss");
      p.push_back(l[0]), lo.push_back(l[1]), hi.push_back(l[2]);
      o << "<td>" << num(l[0], 3) << " [" << num(l[1], 3) << ", " << num(l[2], 3) << "]</td>";
    }
    const std::string loss = "statistics/" + arms[0] + "/loss";
    o << "</tr></table></div><p>Probability [95 % Wilson interval] (count). Loss criterion <code>"
      << esc(attr_text(f, loss, "criterion")) << "</code>: " << esc(attr_text(f, loss, "definition")) << ".</p>";
    o << svg_bars(arms, p, lo, hi, "P(capture lost), 95 % Wilson interval", 1.0) << "</section>";
  }

  void metrics() {
    o << "<section id=\"metrics\"><h2>Metric quantiles</h2><div class=\"wide\"><table><tr><th>metric</th><th>arm</th>"
         "<th>mean</th><th>p01 [95 %]</th><th>p50 [95 %]</th><th>p99 [95 %]</th><th>max</th></tr>";
    for (const char* m : kReportMetrics)
      for (const std::string& a : arms) {
        const std::string g = "statistics/" + a + "/" + m;
        if (!exists(f, g)) continue;
        auto q = [&](const char* k) {
          const std::string lo = std::string(k) + "_ci95_lo", hi = std::string(k) + "_ci95_hi";
          return num(attr_double(f, g, k)) + " [" + num(attr_double(f, g, lo.c_str())) + ", " +
                 num(attr_double(f, g, hi.c_str())) + "]";
        };
        o << "<tr><td>" << m << " [" << esc(attr_text(f, g, "units")) << "]</td><td>" << esc(a) << "</td><td>"
          << num(attr_double(f, g, "mean")) << "</td><td>" << q("p01") << "</td><td>" << q("p50") << "</td><td>"
          << q("p99") << "</td><td>" << num(attr_double(f, g, "max")) << "</td></tr>";
      }
    o << "</table></div>";
    for (const char* m : {"peak_tension_target_N", "settling_time_s"}) {
      std::vector<std::vector<double>> v;
      for (const std::string& a : arms) v.push_back(read_doubles(f, "samples/" + a + "/" + m));
      o << "<h3>" << m << "</h3>" << svg_histogram(arms, v, m);
    }
    o << "</section>";
  }

  void comparisons() {
    const std::vector<std::string> variants = members(f, "statistics/variants");
    const std::vector<std::string> paired = members(f, "statistics/paired");
    if (variants.empty() && paired.empty()) return;
    o << "<section id=\"comparisons\"><h2>Comparisons</h2>";
    if (!variants.empty()) {
      o << "<h3>Variants (paired, on the same draws)</h3><div class=\"wide\"><table><tr><th>comparison</th><th>pairs</th>"
           "<th>loss, reference</th><th>loss, variant</th><th>difference [95 %]</th><th>McNemar p</th></tr>";
      for (const std::string& v : variants) {
        const std::string g = "statistics/variants/" + v;
        o << "<tr><td>" << esc(v) << "</td><td>" << num(attr_double(f, g, "pairs"), 8) << "</td><td>"
          << num(attr_double(f, g, "loss_reference"), 3) << "</td><td>" << num(attr_double(f, g, "loss_variant"), 3)
          << "</td><td>" << num(attr_double(f, g, "loss_difference"), 3) << " ["
          << num(attr_double(f, g, "loss_difference_lo"), 3) << ", " << num(attr_double(f, g, "loss_difference_hi"), 3)
          << "]</td><td>" << num(attr_double(f, g, "mcnemar_p"), 2) << "</td></tr>";
      }
      o << "</table></div>";
    }
    if (!paired.empty()) {
      o << "<h3>Models: lumped − single spring, per sample</h3><div class=\"wide\"><table><tr><th>metric</th><th>count"
           "</th><th>mean</th><th>p01</th><th>p99</th></tr>";
      for (const char* m : kReportMetrics) {
        const std::string g = "statistics/paired/" + std::string(m);
        if (!exists(f, g)) continue;
        o << "<tr><td>" << m << "</td><td>" << num(attr_double(f, g, "count"), 8) << "</td><td>"
          << num(attr_double(f, g, "mean")) << "</td><td>" << num(attr_double(f, g, "p01")) << "</td><td>"
          << num(attr_double(f, g, "p99")) << "</td></tr>";
      }
      o << "</table></div>";
    }
    o << "</section>";
  }

  void sensitivity() {
    if (!exists(f, "statistics/sensitivity") && !exists(f, "statistics/sobol")) return;
    o << "<section id=\"sensitivity\"><h2>Sensitivities</h2>";
    if (exists(f, "statistics/sensitivity")) {
      const std::vector<std::string> in = split(attr_text(f, "statistics/sensitivity", "inputs"), ',');
      const std::vector<std::string> mt = split(attr_text(f, "statistics/sensitivity", "metrics"), ',');
      const std::vector<const char*> shown_m = {"peak_tension_target_N", "settling_time_s", "deployed_length_final_m"};
      for (const std::string& a : arms) {
        const std::string g = "statistics/sensitivity/" + a;
        if (!exists(f, g)) continue;
        const std::vector<double> r = read_doubles(f, g);
        o << "<h3>Spearman ρ, " << esc(a) << "</h3><div class=\"wide\"><table><tr><th>input</th>";
        for (const char* m : shown_m) o << "<th>" << m << "</th>";
        o << "</tr>";
        for (size_t i = 0; i < in.size(); ++i) {
          o << "<tr><td>" << esc(in[i]) << "</td>";
          for (const char* m : shown_m) {
            const size_t j = static_cast<size_t>(std::find(mt.begin(), mt.end(), m) - mt.begin());
            o << "<td>" << (j < mt.size() && i * mt.size() + j < r.size() ? num(r[i * mt.size() + j], 2) : "–") << "</td>";
          }
          o << "</tr>";
        }
        o << "</table></div>";
      }
    }
    sobol();
    o << "</section>";
  }

  void sobol() {
    if (!exists(f, "statistics/sobol")) return;
    const std::vector<std::string> in = split(attr_text(f, "statistics/sobol", "inputs"), ',');
    for (const std::string& a : members(f, "statistics/sobol"))
      for (const char* what : {"loss", "peak_tension_target_N"}) {
        const std::string g = "statistics/sobol/" + a + "/" + what;
        if (!exists(f, g)) continue;
        const std::vector<double> t = read_doubles(f, g + "/total"), s1 = read_doubles(f, g + "/first");
        std::vector<double> p, lo, hi;
        o << "<h3>Sobol indices of " << what << ", " << esc(a) << "</h3><div class=\"wide\"><table><tr><th>input</th>"
             "<th>first order [95 %]</th><th>total [95 %]</th></tr>";
        for (size_t i = 0; i < in.size() && 3 * i + 2 < t.size(); ++i) {
          o << "<tr><td>" << esc(in[i]) << "</td><td>" << num(s1[3 * i], 3) << " [" << num(s1[3 * i + 1], 3) << ", "
            << num(s1[3 * i + 2], 3) << "]</td><td>" << num(t[3 * i], 3) << " [" << num(t[3 * i + 1], 3) << ", "
            << num(t[3 * i + 2], 3) << "]</td></tr>";
          p.push_back(t[3 * i]), lo.push_back(t[3 * i + 1]), hi.push_back(t[3 * i + 2]);
        }
        o << "</table></div>" << svg_bars(in, p, lo, hi, "total index S_Ti, bootstrap 95 %", 1.0);
      }
  }

  /// One arm's failed and lost samples: rows of `group`, sample indices
  /// `index`, `lost` per row.
  void sample_list(const std::string& arm, const std::string& group, const std::vector<long long>& index,
                   const std::vector<bool>& lost) {
    const std::vector<long long> status = read_ints(f, group + "/status"), outcome = read_ints(f, group + "/outcome");
    const std::vector<std::string> msg = exists(f, group + "/message") ? read_strings(f, group + "/message")
                                                                        : std::vector<std::string>();
    std::vector<size_t> rows;
    std::map<long long, bool> seen;
    for (size_t k = 0; k < status.size(); ++k)
      if ((status[k] != 0 || lost[k]) && !seen[index[k]]) rows.push_back(k), seen[index[k]] = true;
    o << "<h3>" << esc(arm) << ": " << rows.size() << " failed or lost</h3>";
    if (rows.empty()) return;
    o << "<div class=\"wide\"><table class=\"samples\"><tr><th>sample</th><th>outcome</th><th>message</th><th>run it "
         "again</th></tr>";
    for (size_t r = 0; r < std::min(rows.size(), kListedSamples); ++r) {
      const size_t k = rows[r];
      const bool known = outcome[k] >= 0 && outcome[k] < kOutcomes;
      o << "<tr class=\"sample\"><td>" << index[k] << "</td><td>"
        << (known ? outcome_name(static_cast<Outcome>(outcome[k])) : "?") << "</td><td>"
        << esc(k < msg.size() ? msg[k].substr(0, 200) : "") << "</td><td><code class=\"rerun\">tethersim rerun "
        << esc(shown) << " --sample " << index[k] << " --arm " << esc(arm) << " -o " << esc(arm) << "-" << index[k]
        << ".h5</code></td></tr>";
    }
    o << "</table></div>";
    if (rows.size() > kListedSamples)
      o << "<p>and " << rows.size() - kListedSamples << " more (the file's <code>" << esc(group)
        << "</code> lists them).</p>";
  }

  void samples() {
    o << "<section id=\"samples\"><h2>Failed and lost samples</h2><p>Each command reruns the sample from the "
         "campaign and base case this file holds, checks it against the file's row bit for bit, and writes its run file "
         "(add <code>--export-case CASE.toml</code> for its case).</p>";
    for (const std::string& a : arms) {
      const std::string group = subset ? "rare/" + a : "samples/" + a;
      std::vector<bool> lost;
      if (subset) {
        for (long long l : read_ints(f, group + "/lost")) lost.push_back(l == 1);
      } else {
        const std::vector<std::string> names = split(attr_text(f, "statistics/" + a + "/loss", "lost_outcomes"), ',');
        for (long long oc : read_ints(f, group + "/outcome"))
          lost.push_back(oc >= 0 && oc < kOutcomes &&
                         std::find(names.begin(), names.end(), outcome_name(static_cast<Outcome>(oc))) != names.end());
      }
      sample_list(a, group, read_ints(f, subset ? group + "/id" : "samples/index"), lost);
    }
    o << "</section>";
  }

  void rare() {
    o << "<section id=\"rare\"><h2>Rare events: subset simulation</h2><div class=\"wide\"><table><tr><th>arm</th><th>"
         "P(loss) [95 %]</th><th>c.o.v.</th><th>reached</th><th>bound (95 % upper)</th><th>runs</th><th>levels</th></tr>";
    for (const std::string& a : arms) {
      const std::string g = "statistics/rare/" + a;
      o << "<tr><td>" << esc(a) << "</td><td>" << num(attr_double(f, g, "probability"), 3) << " ["
        << num(attr_double(f, g, "lo"), 3) << ", " << num(attr_double(f, g, "hi"), 3) << "]</td><td>"
        << num(attr_double(f, g, "cov"), 3) << "</td><td>" << (attr_double(f, g, "reached") == 1 ? "yes" : "no")
        << "</td><td>" << num(attr_double(f, g, "bound"), 3) << " (" << num(attr_double(f, g, "bound_hi"), 3)
        << ")</td><td>" << num(attr_double(f, g, "runs"), 8) << "</td><td>" << read_doubles(f, g + "/threshold").size()
        << "</td></tr>";
    }
    o << "</table></div><p>Criterion <code>" << esc(attr_text(f, "statistics/rare/" + arms[0], "criterion"))
      << "</code>; " << esc(attr_text(f, "statistics/rare/" + arms[0], "method")) << ".</p></section>";
  }
};

constexpr const char* kStyle =
    "body{font:15px/1.45 system-ui,sans-serif;color:#1b1b1b;max-width:1180px;margin:0 auto;padding:16px 24px}"
    "h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:2px;margin-top:1.6em}"
    "table{border-collapse:collapse;font-size:13px;margin:.5em 0}td,th{border:1px solid #ddd;padding:3px 7px;"
    "text-align:left;vertical-align:top}th{background:#f3f3f3}tr.loss td{font-weight:600}.n{color:#666}"
    ".wide{overflow-x:auto;max-width:100%}pre{white-space:pre-wrap;word-break:break-word;background:#f7f7f7;"
    "padding:8px;font-size:12px}code{font-size:12px;word-break:break-all}"
    "svg.figure{width:100%;max-width:1000px;height:auto;font:12px sans-serif}.bar{fill:#4c78a8}"
    ".ci{stroke:#111;stroke-width:2}.tick{fill:#444}polyline{fill:none;stroke-width:1.6}"
    ".arm0{stroke:#1f77b4;fill:#1f77b4}.arm1{stroke:#ff7f0e;fill:#ff7f0e}.arm2{stroke:#2ca02c;fill:#2ca02c}"
    ".arm3{stroke:#d62728;fill:#d62728}.arm4{stroke:#9467bd;fill:#9467bd}.arm5{stroke:#8c564b;fill:#8c564b}"
    "polyline.arm0,polyline.arm1,polyline.arm2,polyline.arm3,polyline.arm4,polyline.arm5{fill:none}"
    "text.legend{stroke:none}@media print{body{max-width:none;padding:0}details{display:block}"
    "details>*{display:block}h2{break-after:avoid}table,svg{break-inside:avoid}.wide{overflow:visible}}";

}  // namespace

std::string campaign_report_html(const std::string& path, const std::string& shown) {
  check_input_regular_file(path, "campaign file");
  Handle file = open_read(path);
  const hid_t f = file.get();
  if (H5Aexists(f, "campaign") <= 0 || H5Aexists(f, "arms") <= 0)
    throw InputError("'" + printable(path) + "': not a campaign file (no campaign or arms attribute)");
  Report r{f, shown.empty() ? path : shown, split(read_string_attribute(f, ".", "arms"), ','), exists(f, "rare"), {}};
  const std::string name = attr_text(f, ".", "campaign_path");
  r.o << "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" "
         "content=\"width=device-width\"><title>tethersim campaign report: "
      << esc(name) << "</title><style>" << kStyle << "</style></head><body><h1>Campaign report: " << esc(name)
      << "</h1>";
  r.purpose();
  if (r.subset) {
    r.rare();
  } else {
    r.outcomes();
    r.metrics();
    r.comparisons();
    r.sensitivity();
  }
  r.samples();
  r.provenance(path);
  // The page measures itself once laid out (read by a headless browser's DOM dump).
  r.o << "<script>addEventListener('load',function(){var d=document.documentElement;document.body.dataset.scrollWidth="
         "d.scrollWidth;document.body.dataset.ready='1';});</script></body></html>\n";
  return r.o.str();
}

}  // namespace tethersim
