/// @file rerun.cpp
/// A campaign file's sample run again, checked against its row (rerun.hpp).
#include "tethersim/campaign/rerun.hpp"

#include <cmath>
#include <cstring>

#include "io/hdf5_io.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

using namespace h5;

long long int_at(hid_t f, const std::string& path, hsize_t k) {
  long long v = 0;
  read_slab(f, path, H5T_NATIVE_LLONG, k, 1, &v);
  return v;
}

double double_at(hid_t f, const std::string& path, hsize_t k) {
  double v = 0.0;
  read_slab(f, path, H5T_NATIVE_DOUBLE, k, 1, &v);
  return v;
}

std::string string_at(hid_t f, const std::string& path, hsize_t k) {
  Handle ds(H5Dopen2(f, path.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + path);
  Handle t(H5Dget_type(ds.get()), H5Tclose, "H5Dget_type");
  const size_t width = H5Tget_size(t.get());
  if (H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0 || width == 0 || width > (1u << 24))
    throw RunError("dataset " + path + " is not of fixed-length strings");
  std::vector<char> buf(width);
  Handle mt = string_type(width);
  read_slab(f, path, mt.get(), k, 1, buf.data());
  return std::string(buf.data(), strnlen(buf.data(), width));
}

/// The row of `sample` in an index dataset (sample indices, or a subset file's run ids).
hsize_t row_of(hid_t f, const std::string& index_path, long long sample, const std::string& shown) {
  const std::vector<long long> index = read_ints(f, index_path);
  for (size_t k = 0; k < index.size(); ++k)
    if (index[k] == sample) return k;
  throw InputError(shown + ": no sample " + std::to_string(sample) + " in " + index_path + " (it holds " +
                   (index.empty() ? std::string("none") : std::to_string(index.size()) + ", " +
                                                             std::to_string(index.front()) + " first") + ")");
}

/// The recorded row of arm `a` at row k of group `g` (/samples/<arm> or /rare/<arm>).
SampleResult recorded_row(hid_t f, const std::string& g, hsize_t k, bool with_message) {
  SampleResult s;
  s.status = static_cast<RunStatus>(int_at(f, g + "/status", k));
  s.outcome = static_cast<Outcome>(int_at(f, g + "/outcome", k));
  if (with_message) s.message = string_at(f, g + "/message", k);
  for (const MetricField& m : metric_fields()) s.metrics.push_back(double_at(f, g + "/" + m.name, k));
  s.performance = exists(f, g + "/performance") ? double_at(f, g + "/performance", k) : std::nan("");
  return s;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

std::vector<std::string> differences(const SampleResult& was, const SampleResult& now, bool with_message) {
  std::vector<std::string> d;
  if (was.status != now.status)
    d.push_back("status " + std::to_string(static_cast<int>(now.status)) + " against " +
                std::to_string(static_cast<int>(was.status)));
  if (was.outcome != now.outcome)
    d.push_back(std::string("outcome ") + outcome_name(now.outcome) + " against " + outcome_name(was.outcome));
  if (with_message && was.message != now.message.substr(0, was.message.size()))
    d.push_back("message '" + printable(now.message, 200) + "' against '" + printable(was.message, 200) + "'");
  for (size_t q = 0; q < metric_fields().size(); ++q)
    if (!same_bits(was.metrics[q], now.metrics[q]))
      d.push_back(std::string("metric ") + metric_fields()[q].name + ": " + exact_number_text(now.metrics[q]) +
                  " against " + exact_number_text(was.metrics[q]));
  if (!same_bits(was.performance, now.performance))
    d.push_back("performance " + exact_number_text(now.performance) + " against " + exact_number_text(was.performance));
  return d;
}

}  // namespace

Campaign campaign_of_file(const std::string& path) {
  check_input_regular_file(path, "campaign file");
  Handle f = open_read(path);
  const std::string shown = printable(path);
  for (const char* a : {"campaign", "case", "campaign_path", "samples", "complete"})
    if (H5Aexists(f.get(), a) <= 0)
      throw InputError(shown + ": not a campaign file (no root attribute '" + a + "'; a run file or another file?)");
  if (read_int_attribute(f.get(), ".", "complete") != 1) throw InputError(shown + ": an incomplete campaign file");
  const std::string text = read_string_attribute(f.get(), ".", "campaign");
  const std::string case_text = read_string_attribute(f.get(), ".", "case");
  return parse_campaign(text, read_string_attribute(f.get(), ".", "campaign_path"),
                        read_int_attribute(f.get(), ".", "samples"), &case_text);
}

Rerun rerun_sample(const std::string& path, long long sample, const std::string& arm, const std::atomic<bool>* cancel) {
  Rerun r;
  r.campaign = campaign_of_file(path);
  const Campaign& c = r.campaign;
  const std::string shown = printable(path);
  r.arm = c.arms.size();
  for (size_t a = 0; a < c.arms.size(); ++a)
    if (arm.empty() || c.arms[a].name == arm) {
      r.arm = a;
      break;
    }
  if (r.arm == c.arms.size()) {
    std::string names;
    for (const Arm& a : c.arms) names += (names.empty() ? "" : ", ") + a.name;
    throw InputError("--arm '" + printable(arm) + "': " + shown + " has the arms " + names);
  }
  r.sample = sample;
  Handle f = open_read(path);
  r.same_version = read_string_attribute(f.get(), ".", "campaign_hash") == c.hash();
  const std::string name = c.arms[r.arm].name;
  const bool subset = c.design == Design::Subset;
  if (subset) {
    const std::string g = "rare/" + name;
    const hsize_t k = row_of(f.get(), g + "/id", sample, shown);
    const std::vector<hsize_t> dims = dataset_dims(f.get(), g + "/u");
    std::vector<double> u(c.dispersions.size());
    if (dims.size() != 2 || dims[1] != u.size()) throw InputError(shown + ": " + g + "/u is not (points, inputs)");
    {
      Handle ds(H5Dopen2(f.get(), (g + "/u").c_str(), H5P_DEFAULT), H5Dclose, "opening " + g + "/u");
      Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
      const hsize_t start[2] = {k, 0}, count[2] = {1, u.size()};
      check(H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), "selecting " + g + "/u");
      Handle mem(H5Screate_simple(2, count, nullptr), H5Sclose, "H5Screate_simple");
      check(H5Dread(ds.get(), H5T_NATIVE_DOUBLE, mem.get(), space.get(), H5P_DEFAULT, u.data()), "reading " + g + "/u");
    }
    const long long source = exists(f.get(), g + "/source") ? int_at(f.get(), g + "/source", k) : sample;
    r.draw = draw_at_normal(c, source, u);
    r.recorded = recorded_row(f.get(), g, k, false);
  } else {
    const hsize_t k = row_of(f.get(), "samples/index", sample, shown);
    r.draw = draw_sample(c, sample);
    r.recorded = recorded_row(f.get(), "samples/" + name, k, true);
  }
  f.close();
  r.again = run_draw(c, r.draw, c.arms[r.arm], cancel, &r.series, &r.kase, true);
  if (r.again.status == RunStatus::Interrupted) throw InterruptedError("interrupted while running the sample again");
  if (r.again.status != RunStatus::Ok && r.again.status != RunStatus::InvalidInput)
    r.kase = draw_case(c, r.draw, c.arms[r.arm], true);  // a failed run's case, to run it alone
  r.differences = differences(r.recorded, r.again, !subset);
  return r;
}

}  // namespace tethersim
