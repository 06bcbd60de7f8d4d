// The sweep: OpenMP over samples, checkpoints, resume, statistics and the
// campaign HDF5 file.
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <limits>
#include <map>

#include "io/hdf5_io.hpp"
#include "tethersim/campaign/campaign.hpp"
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

/// Everything the sweep has for its range: rows per (sample, model).
struct Table {
  Table(const Campaign& c, long long b, long long e)
      : begin(b), end(e), rows(static_cast<size_t>(e - b), std::vector<SampleResult>(c.arms.size())),
        done(static_cast<size_t>(e - b), 0) {}
  long long begin, end;
  std::vector<std::vector<SampleResult>> rows;  ///< [sample - begin][arm]
  std::vector<unsigned char> done;
  size_t size() const { return done.size(); }
  /// Samples per outcome, [arm][outcome].
  std::vector<std::vector<long long>> outcome_counts() const {
    std::vector<std::vector<long long>> k(rows.empty() ? 0 : rows.front().size(), std::vector<long long>(kOutcomes, 0));
    for (const auto& row : rows)
      for (size_t m = 0; m < row.size(); ++m) ++k[m][static_cast<size_t>(row[m].outcome)];
    return k;
  }
};

/// The dispersed and gridded inputs of a table's samples (input_names()
/// order), drawn once for the checkpoints, the file and its statistics.
struct Inputs {
  std::vector<long long> grid_point;        ///< (n)
  std::vector<std::vector<double>> values;  ///< [input][sample]
};

Inputs draw_inputs(const Campaign& c, const Table& t) {
  const size_t n = t.size();
  Inputs in;
  in.grid_point.resize(n);
  in.values.assign(c.input_names().size(), std::vector<double>(n));
  for (size_t i = 0; i < n; ++i) {
    const Draw d = draw_sample(c, t.begin + static_cast<long long>(i));
    in.grid_point[i] = d.grid_point;
    for (size_t k = 0; k < in.values.size(); ++k) in.values[k][i] = d.inputs[k];
  }
  return in;
}

/// "a,b,c" of name(x) for every x: the form of every name-list attribute of the file.
template <class Range, class Name>
std::string comma_list(const Range& r, Name name) {
  std::string s;
  for (const auto& x : r) s += std::string(s.empty() ? "" : ",") + name(x);
  return s;
}

std::string outcome_names() {
  std::vector<Outcome> all;
  for (int k = 0; k < kOutcomes; ++k) all.push_back(static_cast<Outcome>(k));
  return comma_list(all, outcome_name);
}

void write_samples(hid_t file, const Campaign& c, const Table& t, const Inputs& inputs) {
  const size_t n = t.size();
  Handle g = group(file, "samples");
  std::vector<long long> index(n), done(n);
  for (size_t i = 0; i < n; ++i) {
    index[i] = t.begin + static_cast<long long>(i);
    done[i] = t.done[i];
  }
  int_dataset(g.get(), "index", index, "-");
  int_dataset(g.get(), "done", done, "1: finished");
  const std::vector<std::string> names = c.input_names();
  if (!c.grid.empty()) int_dataset(g.get(), "grid_point", inputs.grid_point, "-");
  {
    Handle in = group(g.get(), "inputs");
    for (size_t k = 0; k < names.size(); ++k) {
      std::string unit = "-";
      const std::string key = names[k].substr(0, names[k].find('['));
      if (const KeySpec* spec = find_key(key)) unit = spec->unit;
      dataset(in.get(), names[k].c_str(), {n}, inputs.values[k], unit);
    }
  }
  for (size_t m = 0; m < c.arms.size(); ++m) {
    Handle mg = group(g.get(), c.arms[m].name.c_str());
    std::vector<long long> status(n), outcome(n);
    std::vector<std::string> message(n);
    for (size_t i = 0; i < n; ++i) {
      const SampleResult& r = t.rows[i][m];
      status[i] = t.done[i] ? static_cast<long long>(r.status) : -1;
      outcome[i] = t.done[i] ? static_cast<long long>(r.outcome) : -1;
      message[i] = t.done[i] ? r.message : "";
    }
    int_dataset(mg.get(), "status", status, "0 ok, 1 invalid input, 2 solver failure, 3 budget exceeded, -1 not run");
    string_dataset(mg.get(), "message", message);
    int_dataset(mg.get(), "outcome", outcome, "-");
    {
      Handle ds(H5Dopen2(mg.get(), "outcome", H5P_DEFAULT), H5Dclose, "opening outcome");
      string_attribute(ds.get(), "names", outcome_names());
    }
    const auto& fields = metric_fields();
    for (size_t k = 0; k < fields.size(); ++k) {
      std::vector<double> v(n, kNaN);
      for (size_t i = 0; i < n; ++i)
        if (t.done[i]) v[i] = t.rows[i][m].metrics[k];
      dataset(mg.get(), fields[k].name, {n}, v, fields[k].unit);
    }
  }
}

void write_root(hid_t file, const Campaign& c, const Table& t, bool complete) {
  string_attribute(file, "tethersim_version", version());
  string_attribute(file, "campaign", c.toml);
  string_attribute(file, "campaign_hash", c.hash());
  string_attribute(file, "case", c.case_text);
  string_attribute(file, "campaign_path", c.path);
  number_attribute(file, "samples", c.samples);
  number_attribute(file, "seed", static_cast<long long>(c.seed));
  number_attribute(file, "samples_total", c.total_samples());
  number_attribute(file, "range_begin", t.begin);
  number_attribute(file, "range_end", t.end);
  number_attribute(file, "complete", static_cast<long long>(complete));
  string_attribute(file, "models", comma_list(c.models, model_name));
  string_attribute(file, "arms", comma_list(c.arms, [](const Arm& a) { return a.name; }));
  if (!c.variants.empty()) string_attribute(file, "variants", comma_list(c.variants, [](const Variant& v) { return v.name; }));
}

/// `sum`: the table's outcome counts and variant comparisons (computed once,
/// for the file and for the caller's summary).
void write_statistics(hid_t file, const Campaign& c, const Table& t, const Inputs& inputs, const SweepSummary& sum) {
  const auto& fields = metric_fields();
  const size_t n = t.size();
  Handle st = group(file, "statistics");
  auto metric = [&](size_t m, size_t k) {
    std::vector<double> v(n, kNaN);
    for (size_t i = 0; i < n; ++i)
      if (t.rows[i][m].status == RunStatus::Ok) v[i] = t.rows[i][m].metrics[k];
    return v;
  };
  const std::vector<std::vector<long long>>& counts_all = sum.counts;
  for (size_t m = 0; m < c.arms.size(); ++m) {
    Handle mg = group(st.get(), c.arms[m].name.c_str());
    for (size_t k = 0; k < fields.size(); ++k) {
      const Summary s = summarize(metric(m, k));
      Handle g = group(mg.get(), fields[k].name);
      number_attribute(g.get(), "count", static_cast<long long>(s.count));
      for (auto [name, v] : {std::pair{"mean", s.mean}, {"std", s.std}, {"min", s.min}, {"max", s.max},
                             {"p01", s.p01}, {"p50", s.p50}, {"p99", s.p99}})
        number_attribute(g.get(), name, v);
      string_attribute(g.get(), "units", fields[k].unit);
    }
    const std::vector<long long>& counts = counts_all[m];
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
    size_t lost = 0;
    for (size_t i = 0; i < n; ++i) lost += capture_lost(t.rows[i][m].outcome);
    const Interval w = wilson(lost, n);
    dataset(mg.get(), "loss", {3}, {w.p, w.lo, w.hi}, "probability, 95 % Wilson interval low, high");
    Handle ls(H5Dopen2(mg.get(), "loss", H5P_DEFAULT), H5Dclose, "opening loss");
    string_attribute(ls.get(), "definition", "capture lost: slack_after_capture (all tether paid out included), collision or rupture");
  }
  if (c.variants.size() >= 2) {
    Handle vg = group(st.get(), "variants");
    string_attribute(vg.get(), "definition",
                     "each variant against the first on the samples where both ran: loss = slack_after_capture, "
                     "collision or rupture; difference = variant - reference, 95 % interval by Newcombe's method 10, "
                     "exact McNemar p; per metric the means over the pairs where both values are finite");
    for (const VariantComparison& v : sum.comparisons) {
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
  // Paired differences lumped - single_spring on the same draws.
  const auto ss = std::find(c.models.begin(), c.models.end(), TetherModel::SingleSpring);
  const auto lu = std::find(c.models.begin(), c.models.end(), TetherModel::Lumped);
  if (ss != c.models.end() && lu != c.models.end()) {
    const size_t a = static_cast<size_t>(ss - c.models.begin()), b = static_cast<size_t>(lu - c.models.begin());
    Handle pg = group(st.get(), "paired");
    size_t disagree = 0;
    for (size_t i = 0; i < n; ++i) disagree += t.rows[i][a].outcome != t.rows[i][b].outcome;
    number_attribute(pg.get(), "outcome_disagreement", n ? static_cast<double>(disagree) / static_cast<double>(n) : kNaN);
    string_attribute(pg.get(), "definition", "lumped - single_spring per sample; outcome_disagreement: fraction of samples whose outcomes differ");
    for (size_t k = 0; k < fields.size(); ++k) {
      const std::vector<double> x = metric(a, k), y = metric(b, k);
      std::vector<double> d(n);
      for (size_t i = 0; i < n; ++i) d[i] = y[i] - x[i];
      const Summary s = summarize(d);
      Handle g = group(pg.get(), fields[k].name);
      number_attribute(g.get(), "count", static_cast<long long>(s.count));
      number_attribute(g.get(), "mean", s.mean);
      number_attribute(g.get(), "p01", s.p01);
      number_attribute(g.get(), "p99", s.p99);
      string_attribute(g.get(), "units", fields[k].unit);
    }
  }
  // Spearman rank correlation of every input with every metric.
  const std::vector<std::string> names = c.input_names();
  if (!names.empty()) {
    Handle sg = group(st.get(), "sensitivity");
    string_attribute(sg.get(), "inputs", comma_list(names, [](const std::string& x) { return x; }));
    string_attribute(sg.get(), "metrics", comma_list(fields, [](const MetricField& f) { return f.name; }));
    for (size_t m = 0; m < c.arms.size(); ++m) {
      std::vector<double> rho;
      for (size_t q = 0; q < names.size(); ++q)
        for (size_t k = 0; k < fields.size(); ++k) rho.push_back(spearman(inputs.values[q], metric(m, k)));
      dataset(sg.get(), c.arms[m].name.c_str(), {names.size(), fields.size()}, rho,
              "Spearman rank correlation, rows: inputs, columns: metrics");
    }
  }
}

std::string partial_path(const std::string& out) { return out + ".partial"; }

void load_checkpoint(const std::string& path, const Campaign& c, Table& t) {
  Handle f = open_read(path);
  if (read_string_attribute(f.get(), ".", "campaign_hash") != c.hash())
    throw InputError(printable(path) + ": checkpoint of a different campaign (campaign_hash differs); "
                     "remove it or run without --resume");
  const std::vector<long long> index = read_ints(f.get(), "samples/index");
  const std::vector<long long> done = read_ints(f.get(), "samples/done");
  if (index.size() != done.size()) throw InputError(printable(path) + ": damaged checkpoint (index and done differ)");
  const auto& fields = metric_fields();
  for (size_t m = 0; m < c.arms.size(); ++m) {
    const std::string g = "samples/" + c.arms[m].name + "/";
    const auto status = read_ints(f.get(), g + "status");
    const auto outcome = read_ints(f.get(), g + "outcome");
    const auto message = read_strings(f.get(), g + "message");
    std::vector<std::vector<double>> metrics;
    for (const auto& fd : fields) metrics.push_back(read_doubles(f.get(), g + fd.name));
    for (size_t j = 0; j < index.size(); ++j) {
      if (!done[j] || index[j] < t.begin || index[j] >= t.end) continue;
      SampleResult& r = t.rows[static_cast<size_t>(index[j] - t.begin)][m];
      r.status = static_cast<RunStatus>(status.at(j));
      r.outcome = static_cast<Outcome>(outcome.at(j));
      r.message = message.at(j);
      r.metrics.resize(fields.size());
      for (size_t k = 0; k < fields.size(); ++k) r.metrics[k] = metrics[k].at(j);
    }
  }
  for (size_t j = 0; j < index.size(); ++j)
    if (done[j] && index[j] >= t.begin && index[j] < t.end) t.done[static_cast<size_t>(index[j] - t.begin)] = 1;
}

using KeptRuns = std::map<std::pair<long long, size_t>, std::pair<Case, RunResult>>;

/// The complete campaign file of table t. Kept runs of samples finished
/// elsewhere (before a resume, in another shard) are run again: a run is a
/// pure function of its case, so the series are the same.
void write_final(const Campaign& c, const Table& t, const Inputs& inputs, const SweepSummary& sum, KeptRuns& kept,
                 const std::string& output, const std::atomic<bool>* cancel, int threads) {
  for (long long i = t.begin; i < std::min(t.end, c.keep_runs); ++i)
    for (size_t m = 0; m < c.arms.size(); ++m)
      if (!kept.count({i, m}) && t.rows[static_cast<size_t>(i - t.begin)][m].status == RunStatus::Ok) {
        std::pair<Case, RunResult> s;
        run_sample(c, i, c.arms[m], cancel, &s.second, &s.first);
        kept[{i, m}] = std::move(s);
      }
  write_atomically(output, cancel, [&](hid_t f) {
    write_root(f, c, t, true);
    write_samples(f, c, t, inputs);
    write_statistics(f, c, t, inputs, sum);
    Handle runs = group(f, "runs");
    for (const auto& [key, s] : kept) {
      const std::string idx = std::to_string(key.first);
      if (!exists(runs.get(), idx)) {
        Handle created = group(runs.get(), idx.c_str());
      }
      Handle ig(H5Gopen2(runs.get(), idx.c_str(), H5P_DEFAULT), H5Gclose, "opening runs/" + idx);
      Handle mg = group(ig.get(), c.arms[key.second].name.c_str());
      write_run_group(mg.get(), s.first, s.second, threads);
    }
  });
}

}  // namespace

Outcome classify(const RunResult& r, double settle_fraction) {
  const RunMetrics& m = r.metrics;
  if (m.rupture) return Outcome::Rupture;
  if (m.collision) return Outcome::Collision;
  bool all_paid_out = false;
  for (const Event& e : r.events) all_paid_out |= e.kind == EventKind::TetherEnd;
  if (m.first_slack_s || all_paid_out) return Outcome::SlackAfterCapture;
  if (std::abs(m.final_delta_v_mps) > settle_fraction * std::abs(m.initial_delta_v_mps)) return Outcome::NotSettled;
  return Outcome::Captured;
}

std::vector<VariantComparison> compare_variants(const Campaign& c, const std::vector<std::vector<SampleResult>>& rows) {
  std::vector<VariantComparison> out;
  const size_t models = c.models.size(), fields = metric_fields().size();
  for (size_t v = 1; v < c.variants.size(); ++v)
    for (size_t m = 0; m < models; ++m) {
      VariantComparison r;
      r.arm_a = m;
      r.arm_b = v * models + m;
      r.name = c.variants[v].name + "_vs_" + c.variants[0].name + "." + model_name(c.models[m]);
      std::vector<unsigned char> la, lb;
      std::vector<double> sa(fields, 0.0), sb(fields, 0.0), count(fields, 0.0);
      for (const auto& row : rows) {
        const SampleResult &a = row[r.arm_a], &b = row[r.arm_b];
        if (a.status != RunStatus::Ok || b.status != RunStatus::Ok) continue;
        la.push_back(capture_lost(a.outcome));
        lb.push_back(capture_lost(b.outcome));
        for (size_t k = 0; k < fields; ++k)
          if (std::isfinite(a.metrics[k]) && std::isfinite(b.metrics[k])) {
            sa[k] += a.metrics[k];
            sb[k] += b.metrics[k];
            count[k] += 1.0;
          }
      }
      r.loss = paired_proportions(la, lb);
      for (size_t k = 0; k < fields; ++k) {
        r.mean_a.push_back(count[k] > 0 ? sa[k] / count[k] : kNaN);
        r.mean_b.push_back(count[k] > 0 ? sb[k] / count[k] : kNaN);
      }
      out.push_back(std::move(r));
    }
  return out;
}

std::vector<std::string> sample_overrides(const Campaign& c, long long i, const Arm& a) {
  std::vector<std::string> set = c.case_set;
  if (a.variant >= 0) {
    const std::vector<std::string>& v = c.variants.at(static_cast<size_t>(a.variant)).set;
    set.insert(set.end(), v.begin(), v.end());
  }
  const Draw d = draw_sample(c, i);
  set.insert(set.end(), d.overrides.begin(), d.overrides.end());
  set.push_back("tether.segments=" + std::to_string(a.model == TetherModel::Lumped ? c.lumped_segments : 1));
  return set;
}

SampleResult run_sample(const Campaign& c, long long i, const Arm& arm, const std::atomic<bool>* cancel,
                        RunResult* series, Case* case_out) {
  SampleResult s;
  s.metrics.assign(metric_fields().size(), kNaN);
  const std::vector<std::string> set = sample_overrides(c, i, arm);
  Case kase;
  try {
    kase = parse_case(c.case_text, c.case_path, set);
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
  s.outcome = classify(a.result, c.settle_fraction);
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

SweepSummary run_sweep(const Campaign& c, const SweepOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  const long long total = c.total_samples();
  const long long begin = std::clamp(opt.range_begin, 0LL, total);
  Table t(c, begin, opt.range_end < 0 ? total : std::clamp(opt.range_end, begin, total));
  const size_t n = t.size();
  const Inputs inputs = draw_inputs(c, t);
  const std::string partial = partial_path(opt.output);
  if (opt.resume) {
    std::error_code ec;
    if (!fs::exists(partial, ec))
      throw InputError("--resume: no checkpoint '" + printable(partial) + "' to resume (it is removed when a campaign completes)");
    load_checkpoint(partial, c, t);
  }
  SweepSummary sum;
  sum.total = static_cast<long long>(n);
  std::vector<long long> todo;
  for (size_t i = 0; i < n; ++i)
    if (!t.done[i]) todo.push_back(t.begin + static_cast<long long>(i));
  long long done = static_cast<long long>(n - todo.size()), failures = 0;
  for (size_t i = 0; i < n; ++i)
    if (t.done[i])
      for (const SampleResult& r : t.rows[i]) failures += r.status != RunStatus::Ok;

  // Kept time series: the first keep_runs samples, when run in this process.
  KeptRuns kept;
  double last_checkpoint = 0.0;
  auto checkpoint = [&] {
    write_atomically(partial, nullptr, [&](hid_t f) {
      write_root(f, c, t, false);
      write_samples(f, c, t, inputs);
    });
  };
  if (!todo.empty()) checkpoint();  // a resumable file from the start

  // A checkpoint that cannot be written (a full disk) stops the sweep: the
  // samples running finish, no new ones start, and the error is reported.
  std::atomic<bool> stop{false};
  std::exception_ptr sink_error;
  auto finished = [&](FinishedSample&& f) {
    if (sink_error) return;
    try {
      const size_t k = static_cast<size_t>(f.index - t.begin);
      t.rows[k] = std::move(f.row);
      t.done[k] = 1;
      ++done;
      for (size_t m = 0; m < c.arms.size(); ++m) {
        failures += t.rows[k][m].status != RunStatus::Ok;
        if (m < f.series.size() && t.rows[k][m].status == RunStatus::Ok) kept[{f.index, m}] = std::move(f.series[m]);
      }
      const double now = elapsed();
      if (opt.progress) opt.progress(done, static_cast<long long>(n), failures, now);
      if (now - last_checkpoint >= opt.checkpoint_interval_s) {
        checkpoint();
        last_checkpoint = now;
      }
    } catch (...) {
      sink_error = std::current_exception();
      stop = true;
    }
  };
  Distributed d;
  try {
    d = opt.distribute ? opt.distribute(todo, stop, finished)
                       : run_on_threads(c, todo, opt.threads, opt.cancel, stop, finished);
  } catch (const std::exception& e) {
    // A distributor that fails (a lost MPI rank) keeps what finished.
    try {
      checkpoint();
    } catch (const std::exception&) {
      throw RunError(std::string(e.what()) + "; the checkpoint could not be written either");
    }
    throw RunError(std::string(e.what()) + "; " + std::to_string(done) + " of " + std::to_string(n) +
                   " samples are in the checkpoint '" + printable(partial) + "', which resumes with --resume");
  }
  if (sink_error) std::rethrow_exception(sink_error);
  const bool interrupted = d.interrupted || (opt.cancel && opt.cancel->load());
  sum.done = done;
  sum.run_now = done - static_cast<long long>(n - todo.size());
  sum.interrupted = interrupted;
  sum.interruption = d.note;
  sum.counts.assign(c.arms.size(), std::vector<long long>(kOutcomes, 0));
  if (interrupted) {
    checkpoint();
    sum.wall_time_s = elapsed();
    return sum;
  }
  sum.counts = t.outcome_counts();
  sum.comparisons = compare_variants(c, t.rows);
  write_final(c, t, inputs, sum, kept, opt.output, opt.cancel, std::max(1, opt.threads));
  std::error_code ec;
  fs::remove(partial, ec);
  sum.wall_time_s = elapsed();
  return sum;
}

SweepSummary merge_shards(const std::vector<std::string>& shards, const std::string& output,
                          const std::atomic<bool>* cancel) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (shards.empty()) throw InputError("merge: no shard files given");
  struct Shard {
    std::string path, hash;
    long long begin, end;
  };
  std::vector<Shard> list;
  std::string campaign_text, case_text, campaign_path;
  long long total = 0, samples = 0;
  for (const std::string& p : shards) {
    Shard s{p, "", 0, 0};
    try {
      Handle f = open_read(p);
      s.hash = read_string_attribute(f.get(), ".", "campaign_hash");
      if (read_int_attribute(f.get(), ".", "complete") != 1)
        throw InputError(printable(p) + ": not a complete shard (a checkpoint? finish it with sweep --resume)");
      s.begin = read_int_attribute(f.get(), ".", "range_begin");
      s.end = read_int_attribute(f.get(), ".", "range_end");
      if (list.empty()) {
        campaign_text = read_string_attribute(f.get(), ".", "campaign");
        case_text = read_string_attribute(f.get(), ".", "case");
        campaign_path = read_string_attribute(f.get(), ".", "campaign_path");
        total = read_int_attribute(f.get(), ".", "samples_total");
        samples = read_int_attribute(f.get(), ".", "samples");
      }
    } catch (const RunError& e) {
      throw InputError(printable(p) + ": not a campaign shard (" + e.what() + ")");
    }
    if (!list.empty() && s.hash != list.front().hash)
      throw InputError("merge: '" + printable(p) + "' belongs to another campaign than '" + printable(list.front().path) +
                       "' (campaign_hash " + s.hash + " against " + list.front().hash + ")");
    list.push_back(s);
  }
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
  const Campaign c = parse_campaign(campaign_text, campaign_path, samples, &case_text);
  if (c.hash() != list.front().hash)
    throw InputError("merge: the campaign stored in the shards does not reproduce their campaign_hash (another version?)");
  Table t(c, 0, total);
  for (const Shard& s : list) load_checkpoint(s.path, c, t);
  for (size_t i = 0; i < t.size(); ++i)
    if (!t.done[i]) throw InputError("merge: sample " + std::to_string(i) + " is not finished in its shard");
  KeptRuns kept;
  SweepSummary sum;
  sum.total = sum.done = total;
  sum.counts = t.outcome_counts();
  sum.comparisons = compare_variants(c, t.rows);
  write_final(c, t, draw_inputs(c, t), sum, kept, output, cancel, 1);
  sum.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return sum;
}

}  // namespace tethersim
