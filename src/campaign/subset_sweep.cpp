/// @file subset_sweep.cpp
/// A campaign of method "subset": subset simulation (analysis/subset.hpp) of
/// the loss of the capture, one chain of levels per arm, over the runs'
/// performance (performance()).
///
/// A point's run is its dispersion values (dispersion_at_normal) with the
/// sensor-noise seed of sample `source` (draw_at): its own id at the first
/// level, so every arm's first level runs the same draws, as a plain
/// campaign's arms do. The noise is then an input of the chain too: a
/// candidate keeps its state's source with probability noise_hold, else
/// takes its own id's (a fresh draw), and a rejected candidate leaves the
/// state's in place; the proposal is symmetric under the noise's uniform
/// prior, so the step stays a valid Metropolis step.
///
/// The runs go into the checkpoint as they finish (record index arm x
/// total_samples() + id, one arm a record, the inputs the point's u, the
/// grid_point field its source). A
/// resume runs the algorithm again and takes every run it has from the
/// checkpoint: the levels are a function of the runs alone.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>

#include "campaign/journal.hpp"
#include "io/hdf5_io.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/version.hpp"

namespace tethersim {
namespace {

using namespace h5;

constexpr const char* kRareMethod =
    "subset simulation (Au & Beck 2001): level 0 plain draws in the standard-normal space of the dispersions "
    "(x = F^-1(Phi(u))), each next level N p0 modified-Metropolis chains in conditional-sampling form (candidate "
    "0.8 u + 0.6 z) within "
    "performance <= b_j, b_j midway between the N p0-th and the next performance; stops when N p0 points are lost; "
    "P = p0^(m-1) N_lost / N; c.o.v. sqrt(sum_j (1 - p_j)/(N p_j) (1 + gamma_j)), the levels taken as uncorrelated; "
    "95 % interval lognormal; a candidate keeps its state's sensor noise with probability noise_hold, else draws "
    "it afresh";

/// The runs a subset sweep has: from the checkpoint, then as they finish.
struct RunStore {
  std::map<long long, CheckpointRow> rows;
  long long done = 0, failures = 0;
  void add(const CheckpointRow& r, uint64_t) {
    done += rows.count(r.index) == 0;
    failures += r.arms[0].status != RunStatus::Ok;
    rows[r.index] = r;
  }
};

/// Interrupted mid-batch: what finished is in the checkpoint.
struct Interrupted {};

SubsetValue value_of(const SampleResult& s, const LossCriterion& loss) {
  if (s.status != RunStatus::Ok) return {std::numeric_limits<double>::quiet_NaN(), false};
  return {s.performance, loss.lost(s.outcome)};
}

/// Runs the batch's points of arm `a` the store lacks, on the threads, each
/// into the journal as it finishes.
class ArmEvaluator {
 public:
  ArmEvaluator(const Campaign& c, const SweepOptions& opt, size_t a, RunStore& store, Journal& journal,
               std::function<void()> progress)
      : c_(c), opt_(opt), a_(a), store_(store), journal_(journal), progress_(std::move(progress)) {}

  void operator()(const std::vector<long long>& ids, const std::vector<long long>& sources,
                  const std::vector<std::vector<double>>& u, std::vector<SubsetValue>& out) {
    std::vector<size_t> todo;
    for (size_t k = 0; k < ids.size(); ++k) {
      auto it = store_.rows.find(index(ids[k]));
      if (it == store_.rows.end()) {
        todo.push_back(k);
        continue;
      }
      if (it->second.inputs != u[k] || it->second.grid_point != sources[k])
        throw InputError("'" + printable(journal_.path()) + "': the record of run " + std::to_string(ids[k]) + " of arm " +
                         c_.arms[a_].name + " holds another point than this campaign asks for there");
      out[k] = value_of(it->second.arms[0], c_.loss);
    }
    std::atomic<bool> interrupted{false};
    std::exception_ptr error;
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::max(1, opt_.threads))
    for (long long j = 0; j < static_cast<long long>(todo.size()); ++j) {
      if (interrupted.load() || (opt_.cancel && opt_.cancel->load())) continue;
      const size_t k = todo[static_cast<size_t>(j)];
      const SampleResult s = run_draw(c_, draw_at_normal(c_, sources[k], u[k]), c_.arms[a_], opt_.cancel);
      if (s.status == RunStatus::Interrupted) {
        interrupted = true;
        continue;
      }
#pragma omp critical(tethersim_subset_results)
      {
        try {
          CheckpointRow row{index(ids[k]), sources[k], u[k], {s}};  // a subset record's grid_point: its noise source
          store_.add(row, journal_.append(row));
          out[k] = value_of(s, c_.loss);
          progress_();
        } catch (...) {
          if (!error) error = std::current_exception();
          interrupted = true;
        }
      }
    }
    if (error) std::rethrow_exception(error);
    if (interrupted.load() || (opt_.cancel && opt_.cancel->load())) throw Interrupted{};
  }

 private:
  long long index(long long id) const { return static_cast<long long>(a_) * c_.total_samples() + id; }
  const Campaign& c_;
  const SweepOptions& opt_;
  size_t a_;
  RunStore& store_;
  Journal& journal_;
  std::function<void()> progress_;
};

SubsetOptions subset_options(const Campaign& c, size_t arm) {
  SubsetOptions o;
  o.per_level = c.samples;
  o.level_probability = c.level_probability;
  o.max_levels = c.max_levels;
  o.seed = c.seed;
  o.stream = arm;
  o.hold_source = c.noise_hold;
  return o;
}

/// /rare/<arm>: every level's points with their runs.
void write_points(hid_t rg, const Campaign& c, size_t a, const SubsetResult& r, const RunStore& store) {
  const size_t n = r.points.size(), d = c.dispersions.size();
  std::vector<long long> id(n), source(n), level(n), status(n), outcome(n), lost(n);
  std::vector<double> u(n * d), perf(n);
  std::vector<std::vector<double>> x(d, std::vector<double>(n)), metric(metric_fields().size(), std::vector<double>(n));
  for (size_t k = 0; k < n; ++k) {
    const SubsetPoint& p = r.points[k];
    const SampleResult& s = store.rows.at(static_cast<long long>(a) * c.total_samples() + p.id).arms[0];
    id[k] = p.id;
    source[k] = p.source;
    level[k] = p.level;
    status[k] = static_cast<long long>(s.status);
    outcome[k] = static_cast<long long>(s.outcome);
    lost[k] = p.value.failed;
    perf[k] = s.performance;
    const Draw dr = draw_at_normal(c, p.source, p.u);
    for (size_t q = 0; q < d; ++q) {
      u[k * d + q] = p.u[q];
      x[q][k] = dr.inputs[q];
    }
    for (size_t q = 0; q < metric.size(); ++q) metric[q][k] = s.metrics[q];
  }
  int_dataset(rg, "id", id, "-");
  int_dataset(rg, "source", source, "the run id whose sensor noise it ran with");
  int_dataset(rg, "level", level, "-");
  dataset(rg, "u", {n, d}, u, "-");
  int_dataset(rg, "status", status, "0 ok, 1 invalid input, 2 solver failure, 3 budget exceeded");
  int_dataset(rg, "outcome", outcome, "-");
  int_dataset(rg, "lost", lost, "1: the capture lost");
  dataset(rg, "performance", {n}, perf, "-");
  Handle in = group(rg, "inputs");
  const std::vector<std::string> names = c.input_names();
  for (size_t q = 0; q < d; ++q) {
    const KeySpec* spec = find_key(names[q].substr(0, names[q].find('[')));
    dataset(in.get(), names[q].c_str(), {n}, x[q], spec ? spec->unit : "-");
  }
  for (size_t q = 0; q < metric.size(); ++q)
    dataset(rg, metric_fields()[q].name, {n}, metric[q], metric_fields()[q].unit);
}

/// /statistics/rare/<arm>: P(loss), its c.o.v. and interval, the levels.
void write_rare_statistics(hid_t sg, const Campaign& c, const SubsetResult& r) {
  number_attribute(sg, "probability", r.probability);
  number_attribute(sg, "cov", r.cov);
  number_attribute(sg, "lo", r.lo);
  number_attribute(sg, "hi", r.hi);
  number_attribute(sg, "reached", static_cast<long long>(r.reached));
  number_attribute(sg, "bound", r.bound);
  number_attribute(sg, "bound_hi", r.bound_hi);
  number_attribute(sg, "runs", r.evaluations);
  number_attribute(sg, "failed_runs", r.failed_evaluations);
  number_attribute(sg, "samples_per_level", c.samples);
  number_attribute(sg, "level_probability", c.level_probability);
  string_attribute(sg, "criterion", c.loss.text());
  string_attribute(sg, "method", kRareMethod);
  const hsize_t L = r.levels.size();
  std::vector<double> b, p, cov, gamma, acc;
  std::vector<long long> runs;
  for (const SubsetLevel& l : r.levels) {
    b.push_back(l.threshold);
    p.push_back(l.conditional_probability);
    cov.push_back(l.cov);
    gamma.push_back(l.gamma);
    acc.push_back(l.acceptance);
    runs.push_back(l.evaluations);
  }
  dataset(sg, "threshold", {L}, b, "-");
  dataset(sg, "conditional_probability", {L}, p, "-");
  dataset(sg, "level_cov", {L}, cov, "-");
  dataset(sg, "gamma", {L}, gamma, "-");
  dataset(sg, "acceptance", {L}, acc, "-");
  int_dataset(sg, "runs", runs, "-");
}

/// The first keep_runs lost points of arm a (by id), run again with their
/// series into /runs/<id>/<arm> when the run reproduces its record.
void keep_lost_runs(hid_t runs, const Campaign& c, size_t a, const SubsetResult& r, const RunStore& store,
                    const std::atomic<bool>* cancel) {
  std::map<long long, const SubsetPoint*> lost;
  for (const SubsetPoint& p : r.points)
    if (p.value.failed) lost.emplace(p.id, &p);
  long long kept = 0;
  for (const auto& [id, p] : lost) {
    if (kept++ >= c.keep_runs) break;
    std::pair<Case, RunResult> s;
    const SampleResult again =
        run_draw(c, draw_at_normal(c, p->source, p->u), c.arms[a], cancel, &s.second, &s.first, true);
    if (again.status == RunStatus::Interrupted) throw InterruptedError("interrupted while running the kept runs again");
    const SampleResult& was = store.rows.at(static_cast<long long>(a) * c.total_samples() + id).arms[0];
    if (again.status != RunStatus::Ok ||
        std::memcmp(again.metrics.data(), was.metrics.data(), again.metrics.size() * sizeof(double)) != 0) {
      std::fprintf(stderr, "tethersim: warning: kept run runs/%lld/%s did not reproduce its record; left out\n", id,
                   c.arms[a].name.c_str());
      continue;
    }
    write_kept_run(runs, id, c.arms[a].name, s.first, s.second);
  }
}

CheckpointHeader subset_header(const Campaign& c) {
  CheckpointHeader h = checkpoint_header_of(c, 0, static_cast<long long>(c.arms.size()) * c.total_samples());
  h.arms = 1;  // one arm a record
  return h;
}

/// The campaign file: /rare, /statistics/rare, the kept lost runs, the root.
void write_subset_file(const Campaign& c, const SweepOptions& opt, const std::vector<SubsetResult>& results,
                       const RunStore& store) {
  DiskFile file(opt.output);
  {
    Handle rare = group(file.get(), "rare");
    Handle st = group(file.get(), "statistics");
    Handle srare = group(st.get(), "rare");
    Handle runs = group(file.get(), "runs");
    for (size_t a = 0; a < c.arms.size(); ++a) {
      Handle rg = group(rare.get(), c.arms[a].name.c_str());
      write_points(rg.get(), c, a, results[a], store);
      Handle sg = group(srare.get(), c.arms[a].name.c_str());
      write_rare_statistics(sg.get(), c, results[a]);
      keep_lost_runs(runs.get(), c, a, results[a], store, opt.cancel);
    }
    string_attribute(file.get(), "outcome_names", outcome_names());
    write_campaign_root(file.get(), c, 0, c.total_samples());
  }
  file.commit(opt.cancel);
}

/// What a subset sweep refuses: a range, MPI ranks, an output over an input.
void check_subset_options(const Campaign& c, const SweepOptions& opt, const std::string& partial) {
  if (opt.range_begin != 0 || opt.range_end >= 0)
    throw InputError("--range: a subset simulation's levels follow one another; it runs whole (on threads)");
  if (opt.distribute) throw InputError("method = \"subset\" runs on the threads of one process, not over MPI ranks");
  check_output_path(opt.output, {c.path, c.case_path});
  check_output_path(partial, {c.path, c.case_path, opt.output});
}

}  // namespace

SweepSummary run_subset_sweep(const Campaign& c, const SweepOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  auto elapsed = [wall0] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count(); };
  const std::string partial = partial_path(opt.output);
  check_subset_options(c, opt, partial);
  RunStore store;
  Journal journal(partial, subset_header(c), opt.resume, opt.force, store, opt.cancel);
  if (const int stale = remove_stale_temporaries(opt.output))
    std::fprintf(stderr, "tethersim sweep: removed %d temporary file(s) of '%s' left by a killed sweep\n", stale,
                 printable(opt.output).c_str());
  SweepSummary sum;
  sum.total = static_cast<long long>(c.arms.size()) * c.total_samples();
  const long long before = store.done;
  double last_sync = 0.0;
  auto progress = [&] {
    const double now = elapsed();
    if (opt.progress) opt.progress(store.done, sum.total, store.failures, now);
    if (now - last_sync >= opt.checkpoint_interval_s) {
      journal.sync();
      last_sync = now;
    }
  };
  std::vector<SubsetResult> results;
  try {
    for (size_t a = 0; a < c.arms.size(); ++a) {
      ArmEvaluator eval(c, opt, a, store, journal, progress);
      results.push_back(subset_simulation(static_cast<int>(c.dispersions.size()), subset_options(c, a), std::ref(eval)));
    }
  } catch (const Interrupted&) {
    journal.sync();
    sum.done = store.done;
    sum.run_now = store.done - before;
    sum.interrupted = true;
    sum.wall_time_s = elapsed();
    return sum;
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    journal.sync();
    throw RunError(std::string(e.what()) + "; the checkpoint '" + printable(partial) + "' holds " +
                   std::to_string(store.done) + " runs and resumes with --resume");
  }
  journal.sync();
  try {
    write_subset_file(c, opt, results, store);
  } catch (const std::exception& e) {
    throw RunError(std::string(e.what()) + "; the checkpoint '" + printable(partial) + "' holds every run (" +
                   std::to_string(store.done) + "): sweep --resume writes the campaign file from it");
  }
  journal.remove();
  for (SubsetResult& r : results) r.points.clear();
  sum.rare = std::move(results);
  sum.done = store.done;
  sum.run_now = store.done - before;
  sum.wall_time_s = elapsed();
  return sum;
}

}  // namespace tethersim
