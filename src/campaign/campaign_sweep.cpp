// The sweep: OpenMP over samples, checkpoints, resume, statistics and the
// campaign HDF5 file.
#include <fcntl.h>
#include <omp.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <tuple>
#include <cstring>
#include <cstdio>

#include "campaign/journal.hpp"
#include "io/hdf5_io.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/analysis/sobol.hpp"
#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/analysis/statistics.hpp"
#include "tethersim/text.hpp"
#include "tethersim/version.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

using namespace h5;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Bootstrap resamples of a Sobol design's rows for the indices' intervals.
constexpr int kSobolBootstrap = 1000;

template <class Range, class Name>
std::string comma_list(const Range& r, Name name) {
  std::string s;
  for (const auto& x : r) s += std::string(s.empty() ? "" : ",") + name(x);
  return s;
}



/// The outcomes `loss` counts lost, in code order (the campaign file's
/// /statistics/ARM/loss lost_outcomes: what plot scripts count).
std::vector<Outcome> lost_outcomes(const LossCriterion& loss) {
  std::vector<Outcome> out;
  for (Outcome o : loss.outcomes())
    if (loss.lost(o)) out.push_back(o);
  return out;
}

/// The samples of a sweep's range as the sweep holds them: where each
/// finished sample's record is in the checkpoint (0: not finished; the
/// header is at 0), and the counts the statistics need. Memory: 8 bytes a
/// sample.
struct Progress {
  Progress(const Campaign& c, long long b, long long e)
      : begin(b), end(e), offset(static_cast<size_t>(e - b), 0),
        counts(c.arms.size(), std::vector<long long>(kOutcomes, 0)), message_width(c.arms.size(), 1) {}
  size_t size() const { return offset.size(); }
  bool finished(long long i) const { return offset[static_cast<size_t>(i - begin)] != 0; }
  void add(const CheckpointRow& r, uint64_t at) {
    offset[static_cast<size_t>(r.index - begin)] = at;
    ++done;
    for (size_t m = 0; m < r.arms.size(); ++m) {
      ++counts[m][static_cast<size_t>(r.arms[m].outcome)];
      failures += r.arms[m].status != RunStatus::Ok;
      message_width[m] = std::max(message_width[m], r.arms[m].message.size());
    }
  }
  long long begin, end;
  std::vector<uint64_t> offset;
  std::vector<std::vector<long long>> counts;  ///< [arm][outcome]
  std::vector<size_t> message_width;           ///< the longest message per arm (at least 1)
  long long done = 0, failures = 0;
};

constexpr hsize_t kSlabRows = 1u << 16;

void interrupted_check(const std::atomic<bool>* cancel) {
  if (cancel && cancel->load()) throw InterruptedError("interrupted while writing the campaign file");
}

}  // namespace

std::string outcome_names() {
  std::vector<Outcome> all;
  for (int k = 0; k < kOutcomes; ++k) all.push_back(static_cast<Outcome>(k));
  return comma_list(all, outcome_name);
}

void write_kept_run(hid_t runs, long long sample, const std::string& arm, const Case& k, const RunResult& r) {
  const std::string idx = std::to_string(sample);
  if (!exists(runs, idx)) {
    Handle created = group(runs, idx.c_str());
  }
  Handle ig(H5Gopen2(runs, idx.c_str(), H5P_DEFAULT), H5Gclose, "opening runs/" + idx);
  Handle mg = group(ig.get(), arm.c_str());
  write_run_group(mg.get(), k, r, 1);
}

void write_campaign_root(hid_t file, const Campaign& c, long long begin, long long end) {
  string_attribute(file, "tethersim_version", version());
  string_attribute(file, "campaign", c.toml);
  string_attribute(file, "campaign_hash", c.hash());
  string_attribute(file, "case", c.case_text);
  string_attribute(file, "campaign_path", c.path);
  number_attribute(file, "samples", c.samples);
  number_attribute(file, "seed", static_cast<long long>(c.seed));
  number_attribute(file, "samples_total", c.total_samples());
  number_attribute(file, "range_begin", begin);
  number_attribute(file, "range_end", end);
  number_attribute(file, "complete", 1LL);
  string_attribute(file, "models", comma_list(c.models, model_name));
  string_attribute(file, "arms", comma_list(c.arms, [](const Arm& a) { return a.name; }));
  if (!c.variants.empty()) string_attribute(file, "variants", comma_list(c.variants, [](const Variant& v) { return v.name; }));
}

Interval loss_of(const std::vector<long long>& counts, const LossCriterion& loss) {
  long long lost = 0, ran = 0;
  for (int o = 0; o < kOutcomes; ++o) {
    const Outcome x = static_cast<Outcome>(o);
    if (x == Outcome::Failed || x == Outcome::InvalidDraw) continue;
    ran += counts[static_cast<size_t>(o)];
    if (loss.lost(x)) lost += counts[static_cast<size_t>(o)];
  }
  return wilson(static_cast<size_t>(lost), static_cast<size_t>(ran));
}

long long runs_ended(const std::vector<long long>& counts) {
  return std::accumulate(counts.begin(), counts.end(), 0LL) - counts[static_cast<size_t>(Outcome::Failed)] -
         counts[static_cast<size_t>(Outcome::InvalidDraw)];
}

namespace {

/// Statistics from the columns of /samples, read back one or two at a time
/// (memory: a few columns of the range and a bit a sample per arm, never every row).
/// The statistics group of a campaign file, from its sample columns: the
/// metrics of the runs that reached their end (NaN elsewhere), per arm.
class StatisticsWriter {
 public:
  StatisticsWriter(hid_t file, const Campaign& c, size_t n, const std::atomic<bool>* cancel)
      : file_(file), c_(c), n_(n), cancel_(cancel), ended_(c.arms.size()) {
    // Which runs of each arm reached their end, read once (a bit a sample and arm).
    for (size_t m = 0; m < c.arms.size(); ++m) {
      const std::vector<long long> status = column_ints("samples/" + c.arms[m].name + "/status");
      ended_[m].resize(n);
      for (size_t i = 0; i < n; ++i) ended_[m][i] = status[i] == static_cast<long long>(RunStatus::Ok);
    }
  }

  /// Summaries of every metric of arm m (returned), its outcome probabilities and its loss.
  std::vector<Summary> write_arm(hid_t st, size_t m, const std::vector<long long>& counts) const {
    const auto& fields = metric_fields();
    const Campaign& c = c_;
    const size_t n = n_;
    Handle mg = group(st, c.arms[m].name.c_str());
    std::vector<Summary> out;
    for (size_t k = 0; k < fields.size(); ++k) {
      const Summary s = summarize(metric(m, k));
      Handle g = group(mg.get(), fields[k].name);
      number_attribute(g.get(), "count", static_cast<long long>(s.count));
      for (auto [name, v] : {std::pair{"mean", s.mean}, {"std", s.std}, {"min", s.min}, {"max", s.max},
                             {"p01", s.p01}, {"p50", s.p50}, {"p99", s.p99}})
        number_attribute(g.get(), name, v);
      // Distribution-free 95 % intervals (NaN where the count is too small for one).
      for (auto [name, q] : {std::pair{"p01", &s.p01_ci95}, {"p50", &s.p50_ci95}, {"p99", &s.p99_ci95}}) {
        number_attribute(g.get(), (std::string(name) + "_ci95_lo").c_str(), q->lo);
        number_attribute(g.get(), (std::string(name) + "_ci95_hi").c_str(), q->hi);
      }
      string_attribute(g.get(), "units", fields[k].unit);
      out.push_back(s);
    }
    std::vector<double> table;
    for (int o = 0; o < kOutcomes; ++o) {
      const Interval w = wilson(static_cast<size_t>(counts[static_cast<size_t>(o)]), n);
      table.insert(table.end(), {w.p, w.lo, w.hi});
    }
    dataset(mg.get(), "outcomes", {static_cast<hsize_t>(kOutcomes), 3}, table,
            "probability, 95 % Wilson interval low, high");
    Handle ds(H5Dopen2(mg.get(), "outcomes", H5P_DEFAULT), H5Dclose, "opening outcomes");
    string_attribute(ds.get(), "rows", outcome_names());
    int_dataset(mg.get(), "outcome_counts", counts, "samples");
    const Interval w = loss_of(counts, c.loss);
    dataset(mg.get(), "loss", {3}, {w.p, w.lo, w.hi}, "probability, 95 % Wilson interval low, high");
    Handle ls(H5Dopen2(mg.get(), "loss", H5P_DEFAULT), H5Dclose, "opening loss");
    string_attribute(ls.get(), "definition", c.loss.definition());
    string_attribute(ls.get(), "criterion", c.loss.text());
    string_attribute(ls.get(), "lost_outcomes", comma_list(lost_outcomes(c.loss), outcome_name));
    number_attribute(ls.get(), "runs", runs_ended(counts));
    string_attribute(mg.get(), "quantile_ci95", kQuantileIntervalMethod);
    return out;
  }

  /// Each variant against the first: the loss difference and the metrics' means over the pairs.
  void write_variants(hid_t st, const std::vector<VariantComparison>& comps) const {
    const auto& fields = metric_fields();
    Handle vg = group(st, "variants");
    string_attribute(vg.get(), "definition",
                     "each variant against the first on the samples where both runs reached their end (status 0): "
                     "loss = the campaign's criterion " + c_.loss.text() + "; difference = variant - reference, 95 % "
                     "interval by Newcombe's method 10, exact McNemar p; per metric the means over the pairs where "
                     "both values are finite");
    for (const VariantComparison& v : comps) {
      Handle g = group(vg.get(), v.name.c_str());
      number_attribute(g.get(), "pairs", static_cast<long long>(v.loss.n));
      number_attribute(g.get(), "loss_reference", v.loss.pa);
      number_attribute(g.get(), "loss_variant", v.loss.pb);
      number_attribute(g.get(), "loss_difference", v.loss.difference);
      number_attribute(g.get(), "loss_difference_lo", v.loss.lo);
      number_attribute(g.get(), "loss_difference_hi", v.loss.hi);
      number_attribute(g.get(), "lost_reference_only", static_cast<long long>(v.loss.only_a));
      number_attribute(g.get(), "lost_variant_only", static_cast<long long>(v.loss.only_b));
      number_attribute(g.get(), "mcnemar_p", v.loss.mcnemar_p);
      for (size_t k = 0; k < fields.size(); ++k) {
        Handle mg = group(g.get(), fields[k].name);
        number_attribute(mg.get(), "mean_reference", v.mean_a[k]);
        number_attribute(mg.get(), "mean_variant", v.mean_b[k]);
        string_attribute(mg.get(), "units", fields[k].unit);
      }
    }
  }

  /// A Sobol design's indices per arm, for every metric and the loss
  /// (1 lost, 0 kept): first-order and total, each (inputs, 3) of estimate
  /// and bootstrap 95 % interval. A design row with a failed run or an unset
  /// value is left out of that metric's indices.
  void write_sobol(hid_t st) const {
    const auto& fields = metric_fields();
    const Campaign& c = c_;
    const int d = static_cast<int>(c.dispersions.size());
    const hsize_t hd = static_cast<hsize_t>(d);
    Handle sg = group(st, "sobol");
    string_attribute(sg.get(), "inputs", comma_list(c.dispersions, [](const Dispersion& x) { return x.key; }));
    string_attribute(sg.get(), "method",
                     "Saltelli design of campaign.samples rows (the R_2d sequence, seeded shift), Jansen's estimators "
                     "of the first-order and total indices, 95 % bootstrap percentile intervals over the rows (" +
                         std::to_string(kSobolBootstrap) + " resamples); rows with a failed run or an unset value left out");
    auto put = [&](hid_t g, const SobolIndices& s) {
      std::vector<double> first, total;
      for (int i = 0; i < d; ++i) {
        const SobolIndex &a = s.first[static_cast<size_t>(i)], &b = s.total[static_cast<size_t>(i)];
        first.insert(first.end(), {a.value, a.lo, a.hi});
        total.insert(total.end(), {b.value, b.lo, b.hi});
      }
      dataset(g, "first", {hd, 3}, first, "estimate, 95 % low, high");
      dataset(g, "total", {hd, 3}, total, "estimate, 95 % low, high");
      number_attribute(g, "rows", static_cast<long long>(s.rows));
      number_attribute(g, "variance", s.variance);
    };
    for (size_t m = 0; m < c.arms.size(); ++m) {
      Handle ag = group(sg.get(), c.arms[m].name.c_str());
      for (size_t k = 0; k < fields.size(); ++k) {
        Handle g = group(ag.get(), fields[k].name);
        put(g.get(), sobol_indices(metric(m, k), d, kSobolBootstrap, c.seed));
      }
      const std::vector<long long> outcome = column_ints("samples/" + c.arms[m].name + "/outcome");
      std::vector<double> lost(n_, kNaN);
      for (size_t i = 0; i < n_; ++i)
        if (ended_[m][i]) lost[i] = c.loss.lost(static_cast<Outcome>(outcome[i])) ? 1.0 : 0.0;
      Handle g = group(ag.get(), "loss");
      put(g.get(), sobol_indices(lost, d, kSobolBootstrap, c.seed));
    }
  }

  /// Paired differences lumped - single_spring on the same draws (arms a and b).
  void write_paired(hid_t st, size_t a, size_t b) const {
    const auto& fields = metric_fields();
    const Campaign& c = c_;
    const size_t n = n_;
    Handle pg = group(st, "paired");
    size_t disagree = 0;
    {
      const std::vector<long long> oa = column_ints("samples/" + c.arms[a].name + "/outcome");
      const std::vector<long long> ob = column_ints("samples/" + c.arms[b].name + "/outcome");
      for (size_t i = 0; i < n; ++i) disagree += oa[i] != ob[i];
    }
    number_attribute(pg.get(), "outcome_disagreement", n ? static_cast<double>(disagree) / static_cast<double>(n) : kNaN);
    string_attribute(pg.get(), "definition", "lumped - single_spring per sample; outcome_disagreement: fraction of samples whose outcomes differ");
    for (size_t k = 0; k < fields.size(); ++k) {
      std::vector<double> d = metric(b, k);
      {
        const std::vector<double> x = metric(a, k);
        for (size_t i = 0; i < n; ++i) d[i] -= x[i];
      }
      const Summary s = summarize(d);
      Handle g = group(pg.get(), fields[k].name);
      number_attribute(g.get(), "count", static_cast<long long>(s.count));
      number_attribute(g.get(), "mean", s.mean);
      number_attribute(g.get(), "p01", s.p01);
      number_attribute(g.get(), "p99", s.p99);
      string_attribute(g.get(), "units", fields[k].unit);
    }
  }

  /// Spearman rank correlation of every input with every metric, per arm.
  void write_sensitivity(hid_t st, const std::vector<std::string>& names) const {
    const auto& fields = metric_fields();
    const Campaign& c = c_;
    Handle sg = group(st, "sensitivity");
    string_attribute(sg.get(), "inputs", comma_list(names, [](const std::string& x) { return x; }));
    string_attribute(sg.get(), "metrics", comma_list(fields, [](const MetricField& f) { return f.name; }));
    for (size_t m = 0; m < c.arms.size(); ++m) {
      std::vector<double> rho(names.size() * fields.size());
      for (size_t k = 0; k < fields.size(); ++k) {
        const std::vector<double> y = metric(m, k);
        for (size_t q = 0; q < names.size(); ++q)
          rho[q * fields.size() + k] = spearman(column("samples/inputs/" + names[q]), y);
      }
      dataset(sg.get(), c.arms[m].name.c_str(), {names.size(), fields.size()}, rho,
              "Spearman rank correlation, rows: inputs, columns: metrics");
    }
  }

 private:
  std::vector<long long> column_ints(const std::string& path) const {
    std::vector<long long> v(n_);
    read_slab(file_, path, H5T_NATIVE_LLONG, 0, n_, v.data());
    return v;
  }
  std::vector<double> column(const std::string& path) const {
    std::vector<double> v(n_);
    read_slab(file_, path, H5T_NATIVE_DOUBLE, 0, n_, v.data());
    return v;
  }
  /// Metric k of arm m for the runs that reached their end; NaN elsewhere.
  std::vector<double> metric(size_t m, size_t k) const {
    interrupted_check(cancel_);
    std::vector<double> v = column("samples/" + c_.arms[m].name + "/" + metric_fields()[k].name);
    for (size_t i = 0; i < n_; ++i)
      if (!ended_[m][i]) v[i] = kNaN;
    return v;
  }

  hid_t file_;
  const Campaign& c_;
  size_t n_;
  const std::atomic<bool>* cancel_;
  std::vector<std::vector<bool>> ended_;
};

/// Writes /statistics; returns every arm's metric summaries ([arm][field]).
std::vector<std::vector<Summary>> write_statistics(hid_t file, const Campaign& c, const Progress& p,
                                                   const std::vector<VariantComparison>& comps,
                                                   const std::atomic<bool>* cancel) {
  const StatisticsWriter w(file, c, p.size(), cancel);
  Handle st = group(file, "statistics");
  std::vector<std::vector<Summary>> arms;
  for (size_t m = 0; m < c.arms.size(); ++m) arms.push_back(w.write_arm(st.get(), m, p.counts[m]));
  if (c.variants.size() >= 2) w.write_variants(st.get(), comps);
  // Paired differences lumped - single_spring on the same draws.
  const auto ss = std::find(c.models.begin(), c.models.end(), TetherModel::SingleSpring);
  const auto lu = std::find(c.models.begin(), c.models.end(), TetherModel::Lumped);
  if (ss != c.models.end() && lu != c.models.end())
    w.write_paired(st.get(), static_cast<size_t>(ss - c.models.begin()), static_cast<size_t>(lu - c.models.begin()));
  const std::vector<std::string> names = c.input_names();
  if (!names.empty()) w.write_sensitivity(st.get(), names);
  // A Sobol design's indices need all of it: not in a shard.
  if (c.design == Design::Sobol && p.begin == 0 && p.end == c.total_samples()) w.write_sobol(st.get());
  return arms;
}

/// Column buffers of one slab of samples, as the campaign file stores them.
struct Slab {
  std::vector<long long> index, done, grid_point;
  std::vector<std::vector<double>> inputs;               ///< [input][k]
  std::vector<std::vector<long long>> status, outcome;   ///< [arm][k]
  std::vector<std::vector<char>> message;                ///< [arm] fixed-width bytes
  std::vector<std::vector<std::vector<double>>> metric;  ///< [arm][field][k]
  std::vector<std::vector<double>> performance;          ///< [arm][k]

  /// Room for `cnt` rows of `inputs` inputs, and per arm its message width and `fields` metrics.
  void reset(size_t cnt, size_t n_inputs, const std::vector<size_t>& message_width, size_t fields) {
    const size_t arms = message_width.size();
    index.assign(cnt, 0);
    done.assign(cnt, 1);
    grid_point.assign(cnt, 0);
    inputs.assign(n_inputs, std::vector<double>(cnt));
    status.assign(arms, std::vector<long long>(cnt));
    outcome.assign(arms, std::vector<long long>(cnt));
    message.resize(arms);
    for (size_t m = 0; m < arms; ++m) message[m].assign(cnt * message_width[m], '\0');
    metric.assign(arms, std::vector<std::vector<double>>(fields, std::vector<double>(cnt)));
    performance.assign(arms, std::vector<double>(cnt));
  }
  /// Row k from a journal record.
  void fill(size_t k, const CheckpointRow& r, const std::vector<size_t>& message_width) {
    index[k] = r.index;
    grid_point[k] = r.grid_point;
    for (size_t q = 0; q < inputs.size(); ++q) inputs[q][k] = r.inputs[q];
    for (size_t m = 0; m < status.size(); ++m) {
      const SampleResult& a = r.arms[m];
      status[m][k] = static_cast<long long>(a.status);
      outcome[m][k] = static_cast<long long>(a.outcome);
      std::memcpy(message[m].data() + k * message_width[m], a.message.data(),
                  std::min(a.message.size(), message_width[m]));
      for (size_t q = 0; q < metric[m].size(); ++q) metric[m][q][k] = a.metrics[q];
      performance[m][k] = a.performance;
    }
  }
};

/// Paired loss and means of one variant comparison, summed in sample order.
struct VariantSums {
  std::vector<unsigned char> la, lb;
  std::vector<double> sa, sb, count;

  const LossCriterion& loss;

  VariantSums(size_t fields, const LossCriterion& l) : sa(fields, 0.0), sb(fields, 0.0), count(fields, 0.0), loss(l) {}
  /// One sample's pair of runs, when both reached their end.
  void add(const SampleResult& a, const SampleResult& b) {
    if (a.status != RunStatus::Ok || b.status != RunStatus::Ok) return;
    la.push_back(loss.lost(a.outcome));
    lb.push_back(loss.lost(b.outcome));
    for (size_t q = 0; q < sa.size(); ++q)
      if (std::isfinite(a.metrics[q]) && std::isfinite(b.metrics[q])) {
        sa[q] += a.metrics[q];
        sb[q] += b.metrics[q];
        count[q] += 1.0;
      }
  }
  /// The comparison's loss difference and means from the sums.
  void into(VariantComparison& v) const {
    v.loss = paired_proportions(la, lb);
    for (size_t q = 0; q < sa.size(); ++q) {
      v.mean_a.push_back(count[q] > 0 ? sa[q] / count[q] : kNaN);
      v.mean_b.push_back(count[q] > 0 ? sb[q] / count[q] : kNaN);
    }
  }
};

/// The /samples datasets of a campaign file, written a slab at a time.
class SampleDatasets {
 public:
  SampleDatasets(hid_t sg, const Campaign& c, const Progress& p) {
    const auto& fields = metric_fields();
    const hsize_t n = p.size();
    const std::string status_units = "0 ok, 1 invalid input, 2 solver failure, 3 budget exceeded";
    index_.emplace(sg, "index", H5T_NATIVE_LLONG, n, "-");
    done_.emplace(sg, "done", H5T_NATIVE_LLONG, n, "1: finished");
    if (!c.grid.empty()) grid_.emplace(sg, "grid_point", H5T_NATIVE_LLONG, n, "-");
    {
      Handle in = group(sg, "inputs");
      for (const std::string& name : c.input_names()) {
        const KeySpec* spec = find_key(name.substr(0, name.find('[')));
        input_.emplace_back(in.get(), name.c_str(), H5T_NATIVE_DOUBLE, n, spec ? spec->unit : "-");
      }
    }
    metric_.resize(c.arms.size());
    for (size_t m = 0; m < c.arms.size(); ++m) {
      Handle mg = group(sg, c.arms[m].name.c_str());
      status_.emplace_back(mg.get(), "status", H5T_NATIVE_LLONG, n, status_units);
      message_types_.push_back(string_type(p.message_width[m]));
      message_.emplace_back(mg.get(), "message", message_types_.back().get(), n, "");
      outcome_.emplace_back(mg.get(), "outcome", H5T_NATIVE_LLONG, n, "-");
      string_attribute(outcome_.back().get(), "names", outcome_names());
      for (const MetricField& f : fields) metric_[m].emplace_back(mg.get(), f.name, H5T_NATIVE_DOUBLE, n, f.unit);
      performance_.emplace_back(mg.get(), "performance", H5T_NATIVE_DOUBLE, n, "-");
      string_attribute(performance_.back().get(), "definition", kPerformanceDefinition);
      string_attribute(performance_.back().get(), "criterion", c.loss.text());
    }
  }

  void write(hsize_t s0, hsize_t cnt, const Slab& b) {
    index_->write(s0, cnt, b.index.data());
    done_->write(s0, cnt, b.done.data());
    if (grid_) grid_->write(s0, cnt, b.grid_point.data());
    for (size_t q = 0; q < input_.size(); ++q) input_[q].write(s0, cnt, b.inputs[q].data());
    for (size_t m = 0; m < status_.size(); ++m) {
      status_[m].write(s0, cnt, b.status[m].data());
      message_[m].write(s0, cnt, b.message[m].data());
      outcome_[m].write(s0, cnt, b.outcome[m].data());
      for (size_t q = 0; q < metric_[m].size(); ++q) metric_[m][q].write(s0, cnt, b.metric[m][q].data());
      performance_[m].write(s0, cnt, b.performance[m].data());
    }
  }

 private:
  std::optional<SlabDataset> index_, done_, grid_;
  std::vector<SlabDataset> input_, status_, message_, outcome_, performance_;
  std::vector<std::vector<SlabDataset>> metric_;
  std::vector<Handle> message_types_;
};

/// The campaign file of a finished range, written on disk beside `output`
/// and renamed over it when complete. Kept runs go in as they finish
/// (add_run), the samples and the statistics at the end (finish). Memory:
/// one slab of rows, then a few columns of the range (statistics).
/// What finishing a campaign file computed, for the sweep's summary.
struct FinishedStatistics {
  std::vector<VariantComparison> comparisons;
  std::vector<std::vector<Summary>> metrics;  ///< [arm][field]
};

class CampaignWriter {
 public:
  CampaignWriter(const std::string& output) : file_(output), runs_(group(file_.get(), "runs")) {}

  void add_run(long long i, const Campaign& c, size_t arm, const Case& k, const RunResult& r) {
    write_kept_run(runs_.get(), i, c.arms[arm].name, k, r);
    written_.insert({i, arm});
  }
  bool has_run(long long i, size_t arm) const { return written_.count({i, arm}) > 0; }
  /// The file's size so far [MiB].
  double megabytes() const {
    hsize_t size = 0;
    H5Fget_filesize(file_.get(), &size);
    return static_cast<double>(size) / (1024.0 * 1024.0);
  }
  void note_missing(const std::string& why) { missing_.push_back(why); }

  /// Writes /samples, /statistics and the root attributes from the journal
  /// and renames the file into place; returns the comparisons and the arms'
  /// metric summaries.
  FinishedStatistics finish(const Campaign& c, const Progress& p, const Journal& j, const std::atomic<bool>* cancel);

 private:
  DiskFile file_;
  Handle runs_;
  std::set<std::pair<long long, size_t>> written_;
  std::vector<std::string> missing_;
};


FinishedStatistics CampaignWriter::finish(const Campaign& c, const Progress& p, const Journal& j,
                                          const std::atomic<bool>* cancel) {
  const hid_t f = file_.get();
  const size_t nf = metric_fields().size(), n = p.size(), n_inputs = c.input_names().size();
  if (!missing_.empty()) {
    std::string all;
    for (const std::string& m : missing_) all += (all.empty() ? "" : "\n") + m;
    string_attribute(runs_.get(), "missing", all);
  }
  std::vector<VariantComparison> comparisons = variant_pairs(c);
  {
    // /samples, slab by slab, from the journal's records in sample order.
    Handle sg = group(f, "samples");
    SampleDatasets out(sg.get(), c, p);
    std::vector<VariantSums> sums(comparisons.size(), VariantSums(nf, c.loss));
    Slab b;
    for (hsize_t s0 = 0; s0 < n; s0 += kSlabRows) {
      interrupted_check(cancel);
      const hsize_t cnt = std::min<hsize_t>(kSlabRows, n - s0);
      b.reset(cnt, n_inputs, p.message_width, nf);
      for (hsize_t k = 0; k < cnt; ++k) {
        const uint64_t at = p.offset[s0 + k];
        if (at == 0) throw RunError("sample " + std::to_string(p.begin + static_cast<long long>(s0 + k)) + " has no record");
        const CheckpointRow r = j.row_at(at);
        b.fill(k, r, p.message_width);
        for (size_t v = 0; v < comparisons.size(); ++v)
          sums[v].add(r.arms[comparisons[v].arm_a], r.arms[comparisons[v].arm_b]);
      }
      out.write(s0, cnt, b);
    }
    for (size_t v = 0; v < comparisons.size(); ++v) sums[v].into(comparisons[v]);
  }  // every dataset and group of /samples closed
  FinishedStatistics out{comparisons, write_statistics(f, c, p, comparisons, cancel)};
  write_campaign_root(f, c, p.begin, p.end);
  runs_.close();
  file_.commit(cancel);
  return out;
}

}  // namespace

std::vector<VariantComparison> variant_pairs(const Campaign& c) {
  std::vector<VariantComparison> out;
  const size_t models = c.models.size();
  for (size_t v = 1; v < c.variants.size(); ++v)
    for (size_t m = 0; m < models; ++m) {
      VariantComparison r;
      r.arm_a = m;
      r.arm_b = v * models + m;
      r.name = c.variants[v].name + "_vs_" + c.variants[0].name + "." + model_name(c.models[m]);
      out.push_back(std::move(r));
    }
  return out;
}

std::vector<VariantComparison> compare_variants(const Campaign& c, const std::vector<std::vector<SampleResult>>& rows) {
  std::vector<VariantComparison> out = variant_pairs(c);
  for (VariantComparison& r : out) {
    VariantSums sums(metric_fields().size(), c.loss);
    for (const auto& row : rows) sums.add(row[r.arm_a], row[r.arm_b]);
    sums.into(r);
  }
  return out;
}

SampleResult run_sample(const Campaign& c, long long i, const Arm& arm, const std::atomic<bool>* cancel,
                        RunResult* series, Case* case_out, bool lift_wall_time) {
  return run_draw(c, draw_sample(c, i), arm, cancel, series, case_out, lift_wall_time);
}

SampleResult run_draw(const Campaign& c, const Draw& d, const Arm& arm, const std::atomic<bool>* cancel,
                      RunResult* series, Case* case_out, bool lift_wall_time) {
  SampleResult s;
  s.metrics.assign(metric_fields().size(), kNaN);
  Case kase;
  try {
    kase = draw_case(c, d, arm, series != nullptr || case_out != nullptr);
  } catch (const InputError& e) {
    s.status = RunStatus::InvalidInput;
    s.outcome = Outcome::InvalidDraw;
    s.message = e.what();
    return s;
  } catch (const std::exception& e) {
    s.status = RunStatus::InvalidInput;
    s.outcome = Outcome::InvalidDraw;
    s.message = e.what();
    return s;
  }
  if (lift_wall_time) kase.solver.max_wall_s = std::numeric_limits<double>::infinity();
  RunOptions opt;
  opt.cancel = cancel;
  opt.store_series = series != nullptr;
  RunAttempt a = try_simulate(kase, opt);
  s.status = a.status;
  s.message = a.message;
  if (a.status != RunStatus::Ok) {
    s.outcome = a.status == RunStatus::InvalidInput ? Outcome::InvalidDraw : Outcome::Failed;
    return s;
  }
  s.outcome = classify(a.result, c.loss, c.settle_fraction);
  s.performance = performance(a.result, kase, c.loss, c.settle_fraction);
  for (size_t k = 0; k < metric_fields().size(); ++k) s.metrics[k] = metric_fields()[k].get(a.result);
  if (series) *series = std::move(a.result);
  if (case_out) *case_out = std::move(kase);
  return s;
}

bool run_sample_row(const Campaign& c, long long i, const std::atomic<bool>* cancel, bool keep, FinishedSample& out) {
  out.index = i;
  out.row.assign(c.arms.size(), SampleResult{});
  out.series.clear();
  if (keep) out.series.resize(c.arms.size());
  for (size_t m = 0; m < c.arms.size(); ++m) {
    out.row[m] = run_sample(c, i, c.arms[m], cancel, keep ? &out.series[m].second : nullptr,
                            keep ? &out.series[m].first : nullptr);
    if (out.row[m].status == RunStatus::Interrupted) return false;
  }
  return true;
}

namespace {

/// The default distributor: OpenMP threads of this process, one sample at a time.
Distributed run_on_threads(const Campaign& c, const std::vector<long long>& todo, int threads,
                           const std::atomic<bool>* cancel, const std::atomic<bool>& stop,
                           const std::function<void(FinishedSample&&)>& finished) {
  std::atomic<bool> interrupted{false};
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::max(1, threads))
  for (long long j = 0; j < static_cast<long long>(todo.size()); ++j) {
    if (interrupted.load() || stop.load() || (cancel && cancel->load())) continue;
    const long long i = todo[static_cast<size_t>(j)];
    FinishedSample f;
    if (!run_sample_row(c, i, cancel, i < c.keep_runs, f)) {
      interrupted = true;
      continue;
    }
#pragma omp critical(tethersim_sweep_results)
    finished(std::move(f));
  }
  return {interrupted.load(), ""};
}

}  // namespace

namespace {


/// The (sample, arm) pairs the keep rules select in [begin, end), in the
/// rules' order, each once: one pass over the journal's records.
std::vector<std::pair<long long, size_t>> kept_pairs(const Campaign& c, const Progress& p, const Journal& j) {
  using Kind = KeepRule::Kind;
  const size_t arms = c.arms.size();
  std::vector<std::vector<std::pair<long long, size_t>>> by_rule(c.keep.size());
  // worst / least: per rule and arm the K best (value, sample), as a heap whose top is the one to drop.
  std::vector<std::vector<std::vector<std::pair<double, long long>>>> top(c.keep.size(),
                                                                          std::vector<std::vector<std::pair<double, long long>>>(arms));
  const bool scan = std::any_of(c.keep.begin(), c.keep.end(), [](const KeepRule& r) { return r.kind != Kind::First; });
  for (long long i = p.begin; scan && i < p.end; ++i) {
    const CheckpointRow row = j.row_at(p.offset[static_cast<size_t>(i - p.begin)]);
    for (size_t r = 0; r < c.keep.size(); ++r) {
      const KeepRule& k = c.keep[r];
      for (size_t m = 0; m < arms; ++m) {
        const SampleResult& a = row.arms[m];
        if (a.status != RunStatus::Ok) continue;  // no series to keep: `tethersim rerun` reproduces it
        if ((k.kind == Kind::Lost && c.loss.lost(a.outcome)) || (k.kind == Kind::Outcome && a.outcome == k.outcome))
          by_rule[r].push_back({i, m});
        if (k.kind != Kind::Worst && k.kind != Kind::Least) continue;
        const double v = k.kind == Kind::Worst ? a.metrics[k.field] : -a.metrics[k.field];
        if (!std::isfinite(v)) continue;
        auto& h = top[r][m];  // min-heap on v: the top is the least of the K largest
        auto cmp = [](const std::pair<double, long long>& x, const std::pair<double, long long>& y) { return x > y; };
        h.push_back({v, -i});  // ties: the earlier sample kept
        std::push_heap(h.begin(), h.end(), cmp);
        if (static_cast<long long>(h.size()) > k.count) {
          std::pop_heap(h.begin(), h.end(), cmp);
          h.pop_back();
        }
      }
    }
  }
  std::vector<std::pair<long long, size_t>> out;
  std::set<std::pair<long long, size_t>> seen;
  auto add = [&](long long i, size_t m) {
    if (seen.insert({i, m}).second) out.push_back({i, m});
  };
  for (size_t r = 0; r < c.keep.size(); ++r) {
    const KeepRule& k = c.keep[r];
    if (k.kind == Kind::First)
      for (long long i = p.begin; i < std::min(p.end, k.count); ++i)
        for (size_t m = 0; m < arms; ++m) add(i, m);
    for (const auto& [i, m] : by_rule[r]) add(i, m);
    for (size_t m = 0; m < arms; ++m) {
      auto h = top[r][m];
      std::sort(h.begin(), h.end(), std::greater<>());
      for (const auto& [v, negi] : h) add(-negi, m);
    }
  }
  return out;
}

/// The kept runs (kept_pairs) not written yet (samples finished before a
/// resume, in shards, or selected only now that every sample ran): run
/// again, a run being a pure function of its case, with the wall-time
/// budget lifted (a busy machine must not lose a series the campaign has),
/// and written only when the re-run reproduces the campaign's own metrics;
/// otherwise the run is absent and the reason is in /runs@missing and on
/// stderr. Runs past keep_limit_mb of file are dropped, and said.
void replay_kept_runs(const Campaign& c, const Progress& p, const Journal& j, CampaignWriter& w,
                      const std::atomic<bool>* cancel) {
  long long dropped = 0;
  std::string first_dropped;
  for (const auto& [i, m] : kept_pairs(c, p, j)) {
    if (w.has_run(i, m)) continue;
    const CheckpointRow row = j.row_at(p.offset[static_cast<size_t>(i - p.begin)]);
    if (row.arms[m].status != RunStatus::Ok) continue;
    const std::string name = "runs/" + std::to_string(i) + "/" + c.arms[m].name;
    if (w.megabytes() > c.keep_limit_mb) {
      if (dropped++ == 0) first_dropped = name;
      continue;
    }
    std::pair<Case, RunResult> s;
    const SampleResult again = run_sample(c, i, c.arms[m], cancel, &s.second, &s.first, true);
    if (again.status == RunStatus::Interrupted) throw InterruptedError("interrupted while running the kept runs again");
    std::string why;
    if (again.status != RunStatus::Ok)
      why = "the run again failed: " + again.message;
    else if (std::memcmp(again.metrics.data(), row.arms[m].metrics.data(), again.metrics.size() * sizeof(double)) != 0)
      why = "the run again did not reproduce the campaign's metrics (another build or machine?)";
    if (why.empty()) {
      w.add_run(i, c, m, s.first, s.second);
    } else {
      const std::string note = name + ": " + why;
      std::fprintf(stderr, "tethersim: warning: kept run %s\n", printable(note).c_str());
      w.note_missing(note);
    }
  }
  if (dropped > 0) {
    const std::string note = "keep_limit_mb = " + number_text(c.keep_limit_mb) + " MiB reached: " +
                             std::to_string(dropped) + " kept run(s) dropped, from " + first_dropped +
                             " on (tethersim rerun writes any of them)";
    std::fprintf(stderr, "tethersim sweep: %s\n", printable(note).c_str());
    w.note_missing(note);
  }
}

/// Rethrows a failure of the last phase with what the checkpoint holds.
[[noreturn]] void final_write_failed(const std::exception& e, const Journal& j, const Progress& p) {
  throw RunError(std::string(e.what()) + "; the checkpoint '" + printable(j.path()) + "' holds " +
                 std::to_string(p.done) + " of " + std::to_string(p.size()) +
                 " samples: sweep --resume writes the campaign file from it");
}

}  // namespace

namespace {

/// What becomes of every finished sample, on the thread that collects them:
/// its row into the checkpoint and the progress, its kept runs into the
/// campaign file, the checkpoint synced at its interval. An error (a full
/// disk) is kept and stops the sweep: the samples running finish, no new
/// ones start.
class SampleSink {
 public:
  SampleSink(const Campaign& c, const SweepOptions& opt, Progress& p, Journal& journal,
             std::optional<CampaignWriter>& out, std::function<double()> elapsed)
      : c_(c), opt_(opt), p_(p), journal_(journal), out_(out), elapsed_(std::move(elapsed)) {}

  void operator()(FinishedSample&& f) {
    if (error) return;
    try {
      CheckpointRow row;
      const Draw d = draw_sample(c_, f.index);
      row.index = f.index;
      row.grid_point = d.grid_point;
      row.inputs = d.inputs;
      row.arms = std::move(f.row);
      p_.add(row, journal_.append(row));
      for (size_t m = 0; m < f.series.size() && out_; ++m)
        if (row.arms[m].status == RunStatus::Ok) out_->add_run(f.index, c_, m, f.series[m].first, f.series[m].second);
      f.series.clear();
      const double now = elapsed_();
      if (opt_.progress) opt_.progress(p_.done, static_cast<long long>(p_.size()), p_.failures, now);
      if (now - last_sync_ >= opt_.checkpoint_interval_s) {
        journal_.sync();
        last_sync_ = now;
      }
    } catch (...) {
      error = std::current_exception();
      stop = true;
    }
  }

  std::atomic<bool> stop{false};
  std::exception_ptr error;

 private:
  const Campaign& c_;
  const SweepOptions& opt_;
  Progress& p_;
  Journal& journal_;
  std::optional<CampaignWriter>& out_;
  std::function<double()> elapsed_;
  double last_sync_ = 0.0;
};

/// Runs `todo` on the threads (or the distributor) into `sink`; an error of
/// either names the checkpoint that keeps what finished.
Distributed run_samples(const Campaign& c, const SweepOptions& opt, const std::vector<long long>& todo,
                        SampleSink& sink, Journal& journal, const Progress& p, const std::string& partial) {
  const std::function<void(FinishedSample&&)> finished = [&sink](FinishedSample&& f) { sink(std::move(f)); };
  Distributed d;
  try {
    d = opt.distribute ? opt.distribute(todo, sink.stop, finished)
                       : run_on_threads(c, todo, opt.threads, opt.cancel, sink.stop, finished);
  } catch (const std::exception& e) {
    // A distributor that fails (a lost MPI rank) keeps what finished.
    try {
      journal.sync();
    } catch (const std::exception&) {
    }
    throw RunError(std::string(e.what()) + "; " + std::to_string(p.done) + " of " + std::to_string(p.size()) +
                   " samples are in the checkpoint '" + printable(partial) + "', which resumes with --resume");
  }
  if (sink.error) {
    try {
      std::rethrow_exception(sink.error);
    } catch (const std::exception& e) {
      throw RunError(std::string(e.what()) + "; the checkpoint '" + printable(partial) + "' holds " +
                     std::to_string(p.done) + " of " + std::to_string(p.size()) + " samples and resumes with --resume");
    }
  }
  return d;
}

}  // namespace

SweepSummary run_sweep(const Campaign& c, const SweepOptions& opt) {
  if (c.design == Design::Subset) return run_subset_sweep(c, opt);
  const auto wall0 = std::chrono::steady_clock::now();
  auto elapsed = [wall0] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  const long long total = c.total_samples();
  const long long begin = std::clamp(opt.range_begin, 0LL, total);
  const long long end = opt.range_end < 0 ? total : std::clamp(opt.range_end, begin, total);
  if (!(opt.checkpoint_interval_s >= 0.0))
    throw InputError("--checkpoint-interval: expected a number of seconds >= 0");
  const std::string partial = partial_path(opt.output);
  check_output_path(opt.output, {c.path, c.case_path});
  check_output_path(partial, {c.path, c.case_path, opt.output});
  Progress p(c, begin, end);
  Journal journal(partial, checkpoint_header_of(c, begin, end), opt.resume, opt.force, p, opt.cancel);
  // The campaign file of a sweep killed while it was being written, left
  // under its temporary name: this sweep, holding the lock, writes it anew.
  if (const int stale = remove_stale_temporaries(opt.output))
    std::fprintf(stderr, "tethersim sweep: removed %d temporary file(s) of '%s' left by a killed sweep\n", stale,
                 printable(opt.output).c_str());
  SweepSummary sum;
  sum.total = static_cast<long long>(p.size());
  std::vector<long long> todo;
  for (long long i = begin; i < end; ++i)
    if (!p.finished(i)) todo.push_back(i);
  const long long done_before = p.done;

  // The campaign file is begun when a kept run is to be written into it.
  std::optional<CampaignWriter> out;
  const bool keeps_now = !todo.empty() && todo.front() < c.keep_runs;
  if (keeps_now) out.emplace(opt.output);
  SampleSink sink(c, opt, p, journal, out, elapsed);
  const Distributed d = run_samples(c, opt, todo, sink, journal, p, partial);
  const bool interrupted = d.interrupted || (opt.cancel && opt.cancel->load());
  sum.done = p.done;
  sum.run_now = p.done - done_before;
  sum.interrupted = interrupted;
  sum.interruption = d.note;
  sum.counts = p.counts;
  journal.sync();
  if (interrupted) {
    sum.wall_time_s = elapsed();
    return sum;
  }
  try {
    if (!out) out.emplace(opt.output);
    replay_kept_runs(c, p, journal, *out, opt.cancel);
    FinishedStatistics fs = out->finish(c, p, journal, opt.cancel);
    sum.comparisons = std::move(fs.comparisons);
    sum.metrics = std::move(fs.metrics);
  } catch (const std::exception& e) {
    final_write_failed(e, journal, p);
  }
  journal.remove();
  sum.wall_time_s = elapsed();
  return sum;
}

namespace {

/// The rows of a complete shard, read in slabs and checked like a
/// checkpoint's records; `row` takes each.
/// The fixed width of every arm's message strings in a shard.
std::vector<size_t> message_widths(hid_t f, const Campaign& c) {
  std::vector<size_t> width(c.arms.size());
  for (size_t m = 0; m < c.arms.size(); ++m) {
    const std::string ds = "samples/" + c.arms[m].name + "/message";
    Handle h(H5Dopen2(f, ds.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + ds);
    Handle t(H5Dget_type(h.get()), H5Tclose, "H5Dget_type");
    if (H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0)
      throw RunError("dataset " + ds + " is not of fixed-length strings");
    width[m] = H5Tget_size(t.get());
    if (width[m] == 0 || width[m] > kMaxMessageBytes) throw RunError("dataset " + ds + " has strings of a bad width");
  }
  return width;
}

/// Rows s0 .. s0 + cnt of a shard with their index, grid point and inputs,
/// each checked against the shard's range and the campaign's grid.
std::vector<CheckpointRow> read_slab_rows(hid_t f, const std::string& path, const Campaign& c, long long begin,
                                          hsize_t s0, hsize_t cnt) {
  const std::vector<std::string> names = c.input_names();
  std::vector<long long> index(cnt), done(cnt), grid(cnt, 0);
  read_slab(f, "samples/index", H5T_NATIVE_LLONG, s0, cnt, index.data());
  read_slab(f, "samples/done", H5T_NATIVE_LLONG, s0, cnt, done.data());
  if (!c.grid.empty()) read_slab(f, "samples/grid_point", H5T_NATIVE_LLONG, s0, cnt, grid.data());
  std::vector<std::vector<double>> inputs(names.size(), std::vector<double>(cnt));
  for (size_t q = 0; q < names.size(); ++q)
    read_slab(f, "samples/inputs/" + names[q], H5T_NATIVE_DOUBLE, s0, cnt, inputs[q].data());
  std::vector<CheckpointRow> rows(cnt);
  for (hsize_t k = 0; k < cnt; ++k) {
    const long long expect = begin + static_cast<long long>(s0 + k);
    if (index[k] != expect)
      throw InputError(printable(path) + ": samples/index[" + std::to_string(s0 + k) + "] = " +
                       std::to_string(index[k]) + " where the shard's range gives " + std::to_string(expect));
    if (done[k] != 1)
      throw InputError(printable(path) + ": samples/done[" + std::to_string(s0 + k) + "] = " +
                       std::to_string(done[k]) + " (a finished shard has 1 everywhere)");
    const long long points = c.grid_points();
    if (grid[k] < 0 || grid[k] >= points)
      throw InputError(printable(path) + ": samples/grid_point[" + std::to_string(s0 + k) + "] = " +
                       std::to_string(grid[k]) + " is not a grid point (0-" + std::to_string(points - 1) + ")");
    rows[k].index = index[k];
    rows[k].grid_point = grid[k];
    rows[k].inputs.resize(names.size());
    for (size_t q = 0; q < names.size(); ++q) rows[k].inputs[q] = inputs[q][k];
    rows[k].arms.resize(c.arms.size());
  }
  return rows;
}

/// Arm m's results of rows s0 .. s0 + cnt, each checked as a checkpoint's.
void read_slab_arm(hid_t f, const std::string& path, const Campaign& c, size_t m, size_t width, hsize_t s0,
                   std::vector<CheckpointRow>& rows) {
  const auto& fields = metric_fields();
  const size_t nf = fields.size();
  const hsize_t cnt = rows.size();
  const std::string g = "samples/" + c.arms[m].name + "/";
  std::vector<long long> status(cnt), outcome(cnt);
  read_slab(f, g + "status", H5T_NATIVE_LLONG, s0, cnt, status.data());
  read_slab(f, g + "outcome", H5T_NATIVE_LLONG, s0, cnt, outcome.data());
  std::vector<char> text(cnt * width);
  {
    Handle t = string_type(width);
    read_slab(f, g + "message", t.get(), s0, cnt, text.data());
  }
  std::vector<std::vector<double>> metrics(nf, std::vector<double>(cnt));
  for (size_t q = 0; q < nf; ++q) read_slab(f, g + fields[q].name, H5T_NATIVE_DOUBLE, s0, cnt, metrics[q].data());
  std::vector<double> perf(cnt);
  read_slab(f, g + "performance", H5T_NATIVE_DOUBLE, s0, cnt, perf.data());
  for (hsize_t k = 0; k < cnt; ++k) {
    const std::string where = printable(path) + ": " + g + "[" + std::to_string(s0 + k) + "]";
    for (auto [name, v, hi] : {std::tuple{"status", status[k], 3LL}, {"outcome", outcome[k], kOutcomes - 1LL}})
      if (v < 0 || v > hi)
        throw InputError(where + ": " + name + " " + std::to_string(v) + " is outside 0-" + std::to_string(hi));
    SampleResult& r = rows[k].arms[m];
    r.status = static_cast<RunStatus>(status[k]);
    r.outcome = static_cast<Outcome>(outcome[k]);
    const char* s = text.data() + k * width;
    r.message.assign(s, strnlen(s, width));
    r.metrics.resize(nf);
    for (size_t q = 0; q < nf; ++q) r.metrics[q] = metrics[q][k];
    r.performance = perf[k];
    check_sample_result(r, nf, where);
  }
}

void read_shard_rows(hid_t f, const std::string& path, const Campaign& c, long long begin, long long end,
                     const std::function<void(CheckpointRow&&)>& row) {
  const hsize_t n = static_cast<hsize_t>(end - begin);
  const std::vector<size_t> width = message_widths(f, c);
  for (hsize_t s0 = 0; s0 < n; s0 += kSlabRows) {
    const hsize_t cnt = std::min<hsize_t>(kSlabRows, n - s0);
    std::vector<CheckpointRow> rows = read_slab_rows(f, path, c, begin, s0, cnt);
    for (size_t m = 0; m < c.arms.size(); ++m) read_slab_arm(f, path, c, m, width[m], s0, rows);
    for (CheckpointRow& r : rows) row(std::move(r));
  }
}

/// One shard of a merge, as its root attributes describe it.
struct Shard {
  std::string path, hash;
  long long begin, end;
};

/// What the first shard says of the campaign all must belong to.
struct ShardCampaign {
  std::string campaign_text, case_text, campaign_path;
  long long total = 0, samples = 0;
};

/// Shard p's range and hash, checked complete and a range of the campaign
/// (read from it when `first`).
Shard read_shard_header(const std::string& p, bool first, ShardCampaign& sc) {
  Shard s{p, "", 0, 0};
  try {
    Handle f = open_read(p);
    s.hash = read_string_attribute(f.get(), ".", "campaign_hash");
    if (read_int_attribute(f.get(), ".", "complete") != 1)
      throw InputError(printable(p) + ": not a complete shard (a checkpoint? finish it with sweep --resume)");
    s.begin = read_int_attribute(f.get(), ".", "range_begin");
    s.end = read_int_attribute(f.get(), ".", "range_end");
    const long long t = read_int_attribute(f.get(), ".", "samples_total");
    if (first) {
      sc.campaign_text = read_string_attribute(f.get(), ".", "campaign");
      sc.case_text = read_string_attribute(f.get(), ".", "case");
      sc.campaign_path = read_string_attribute(f.get(), ".", "campaign_path");
      sc.total = t;
      sc.samples = read_int_attribute(f.get(), ".", "samples");
    }
    if (t != sc.total || s.begin < 0 || s.end <= s.begin || s.end > sc.total)
      throw InputError(printable(p) + ": range_begin " + std::to_string(s.begin) + ", range_end " +
                       std::to_string(s.end) + " and samples_total " + std::to_string(t) +
                       " are not a range of the campaign's " + std::to_string(sc.total) + " samples");
  } catch (const RunError& e) {
    throw InputError(printable(p) + ": not a campaign shard (" + e.what() + ")");
  }
  return s;
}

/// Sorts the shards by range and refuses an overlap or a gap.
void check_shard_cover(std::vector<Shard>& list, long long total) {
  std::sort(list.begin(), list.end(), [](const Shard& a, const Shard& b) { return a.begin < b.begin; });
  long long next = 0;
  for (size_t k = 0; k < list.size(); ++k) {
    const Shard& s = list[k];
    if (s.begin < next)
      throw InputError("merge: '" + printable(s.path) + "' (samples " + std::to_string(s.begin) + ":" +
                       std::to_string(s.end) + ") overlaps '" + printable(list[k - 1].path) + "' (samples " +
                       std::to_string(list[k - 1].begin) + ":" + std::to_string(list[k - 1].end) + ")");
    if (s.begin > next)
      throw InputError("merge: samples " + std::to_string(next) + ":" + std::to_string(s.begin) +
                       " are in no shard");
    next = s.end;
  }
  if (next != total) throw InputError("merge: samples " + std::to_string(next) + ":" + std::to_string(total) + " are in no shard");
}

}  // namespace

SweepSummary merge_shards(const std::vector<std::string>& shards, const std::string& output,
                          const std::atomic<bool>* cancel) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (shards.empty()) throw InputError("merge: no shard files given");
  std::vector<Shard> list;
  ShardCampaign sc;
  for (const std::string& p : shards) {
    const Shard s = read_shard_header(p, list.empty(), sc);
    if (!list.empty() && s.hash != list.front().hash)
      throw InputError("merge: '" + printable(p) + "' belongs to another campaign than '" + printable(list.front().path) +
                       "' (campaign_hash " + printable(s.hash) + " against " + printable(list.front().hash) + ")");
    list.push_back(s);
  }
  const long long total = sc.total;
  check_shard_cover(list, total);
  const Campaign c = parse_campaign(sc.campaign_text, sc.campaign_path, sc.samples, &sc.case_text);
  if (c.hash() != list.front().hash)
    throw InputError("merge: the campaign stored in the shards does not reproduce their campaign_hash (another version?)");
  // The shards' rows go through a journal of their own beside the output,
  // checked like a checkpoint's, removed at the end.
  Progress p(c, 0, total);
  AtomicFile scratch_name(output);  // removed when it goes out of scope, after the journal closes
  Journal journal(scratch_name.temp_path(), checkpoint_header_of(c, 0, total), false, true, p);
  for (const Shard& s : list) {
    interrupted_check(cancel);
    try {
      Handle f = open_read(s.path);
      read_shard_rows(f.get(), s.path, c, s.begin, s.end, [&](CheckpointRow&& r) { p.add(r, journal.append(r)); });
    } catch (const RunError& e) {
      throw InputError(printable(s.path) + ": not a campaign shard of this campaign (" + e.what() + ")");
    }
  }
  SweepSummary sum;
  sum.total = sum.done = total;
  sum.counts = p.counts;
  CampaignWriter w(output);
  replay_kept_runs(c, p, journal, w, cancel);
  FinishedStatistics fs = w.finish(c, p, journal, cancel);
  sum.comparisons = std::move(fs.comparisons);
  sum.metrics = std::move(fs.metrics);
  sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return sum;
}

}  // namespace tethersim
