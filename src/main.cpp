// tethersim command line: run, check, keys.
// Exit codes: 0 ok, 2 bad input, 1 run failure (solver, I/O).
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cerrno>
#include <cmath>
#include <functional>
#include <cstdio>
#include <exception>
#include <cstring>
#include <iostream>
#include <optional>
#include <omp.h>
#include <unistd.h>
#include <filesystem>
#include "tethersim/analysis/statistics.hpp"

#include "tethersim/campaign/campaign.hpp"
#include "tethersim/campaign/rerun.hpp"
#include "tethersim/io/report.hpp"
#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/campaign/mpi_sweep.hpp"
#include "tethersim/campaign/worst.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/analysis/linearize.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/io/xdmf.hpp"
#include "tethersim/text.hpp"
#include "tethersim/version.hpp"

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void on_signal(int) { g_cancel.store(true); }

/// Writes to stdout and flushes; a failed write (a full disk, a closed pipe)
/// is a run failure, not a silent exit 0.
void emit(const std::string& text) {
  std::cout << text;
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout))
    throw tethersim::RunError(std::string("cannot write to standard output: ") + std::strerror(errno));
}

/// RUN.h5 -> RUN.xdmf beside it.
std::string xdmf_beside(const std::string& h5) {
  std::filesystem::path p(h5);
  p.replace_extension(".xdmf");
  return p.string();
}

/// Runs case c, writing the run file `out` when given (and RUN.xdmf beside
/// it with `xdmf`), with progress on stderr every 5 s.
tethersim::RunResult run_to_file(const tethersim::Case& c, const std::string& out, bool xdmf) {
  using namespace tethersim;
  RunOptions opt;
  opt.cancel = &g_cancel;
  auto last = std::chrono::steady_clock::now();
  const auto start = last;
  opt.progress = [&](double t, double t_end) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::seconds(5)) return;
    last = now;
    const double el = std::chrono::duration<double>(now - start).count();
    std::fprintf(stderr, "tethersim: t = %.4g / %.4g s (%.0f%%), %.0f s elapsed\n", t, t_end, 100.0 * t / t_end, el);
  };
  opt.store_series = !out.empty();
  // The series go to the file's in-memory image as the run produces them.
  std::optional<RunFileWriter> writer;
  if (!out.empty()) {
    const double expected = expected_stored_values(c.solver.t_end, c.solver.output_dt, c.model.tether.segments > 1,
                                                   static_cast<int>(c.model.tether.segments));
    opt.series_sink = &writer.emplace(out, &g_cancel, expected);
    opt.series_block_values = RunFileWriter::block_values(expected);
  }
  RunResult r = simulate(c, opt);
  if (writer) {
    try {
      writer->finish(c, r);
    } catch (const RunError& e) {
      throw RunError(std::string(e.what()) + " (after the run ended at t = " + std::to_string(r.metrics.t_final_s) +
                     " s, " + std::to_string(r.counters.steps) + " steps)");
    }
    std::cerr << "tethersim: wrote " << printable(out) << "\n";
    if (xdmf) {
      write_xdmf(out, xdmf_beside(out), 1, &g_cancel);
      std::cerr << "tethersim: wrote " << printable(xdmf_beside(out)) << " (open it in ParaView)\n";
    }
  }
  return r;
}

int cmd_run(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out, bool json,
            bool xdmf) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (xdmf && out.empty()) throw InputError("--xdmf writes beside the run file: give -o RUN.h5");
  if (xdmf && c.model.tether.segments < 2)
    throw InputError("--xdmf: a single-spring run (tether.segments = 1) has no beads for ParaView to draw");
  if (!out.empty()) check_output_path(out, {case_path});
  if (xdmf) check_output_path(xdmf_beside(out), {case_path, out});
  const RunResult r = run_to_file(c, out, xdmf);
  std::cerr << run_summary_text(c, r);
  if (json) emit(run_summary_json(c, r).dump(2) + "\n");
  return 0;
}

int cmd_linearize(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out,
                  bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (!out.empty()) check_output_path(out, {case_path});
  const nlohmann::json j = linearize_json(c);
  const bool finite = j["finite"].get<bool>();
  const bool agrees = j["jacobian_check"]["agrees"].get<bool>();
  if (!out.empty() && finite) {
    write_bode_file(out, c, transfer_function(linear_model(c.model)), &g_cancel);
    std::cerr << "tethersim: wrote " << printable(out) << "\n";
  }
  std::cerr << linearize_text(j);
  if (json) emit(j.dump(2) + "\n");
  if (!finite) throw RunError("the linear model is not finite (NaN or infinity in A, B, C or W(s))" +
                              std::string(out.empty() ? "" : "; no Bode file written"));
  if (!agrees) {
    const bool at_rest = j["operating_point"]["drum_rate_rad_s"].get<double>() == 0.0;
    throw RunError("A disagrees with the Jacobian of the nonlinear residual (jacobian_check)" +
                   std::string(at_rest ? ": the drum is at rest at this operating point (delta v = 0), where the "
                                         "Coulomb friction's regularisation tanh(omega/omega_s) has a slope "
                                         "1/omega_s that eq. 11's constant sgn(omega) leaves out"
                                       : ""));
  }
  return 0;
}

struct WorstArgs {
  std::string campaign, metric, arm, case_out, out;
  bool minimize = false, json = false, quiet = false;
  double sigmas = 3.0, xtol = 1e-3;
  int max_evaluations = 200, threads = 0;
};

/// `worst --json`: the worst case, its inputs with their bounds, and every run of the search.
nlohmann::json worst_json(const WorstArgs& a, const tethersim::WorstResult& r) {
  using namespace tethersim;
  nlohmann::json inputs = nlohmann::json::object(), history = nlohmann::json::array();
  for (const WorstInput& w : r.inputs)
    inputs[w.name] = {{"value", w.value}, {"lo", w.lo}, {"hi", w.hi}, {"bound", w.bound}, {"searched", w.searched}};
  for (const WorstEvaluation& e : r.history)
    history.push_back({{"inputs", e.inputs},
                       {"value", std::isfinite(e.value) ? nlohmann::json(e.value) : nlohmann::json(nullptr)},
                       {"status", run_status_name(e.status)},
                       {"corner", e.corner}});
  return {{"campaign", a.campaign}, {"arm", r.arm},           {"metric", r.metric},
          {"units", r.unit},        {"minimize", r.minimize}, {"value", r.value},
          {"inputs", inputs},       {"runs", r.history.size()}, {"corners", r.corners},
          {"failures", r.failures}, {"local_search", r.local}, {"case_file", a.case_out},
          {"run_file", a.out},      {"history", history}};
}

/// check_output_path for an output given by `flag` rather than -o: its
/// refusal names the flag.
void check_output_flag(const char* flag, const std::string& path, const std::vector<std::string>& inputs) {
  try {
    tethersim::check_output_path(path, inputs);
  } catch (const tethersim::InputError& e) {  // its message names -o
    const std::string m = e.what();
    throw tethersim::InputError(flag + (m.rfind("-o", 0) == 0 ? m.substr(2) : ": " + m));
  }
}

/// worst: the corners and a local search; the worst draw as a case file,
/// run again into a run file.
int cmd_worst(WorstArgs a) {
  using namespace tethersim;
  const Campaign c = read_campaign(a.campaign);
  const std::string stem = std::filesystem::path(a.campaign).stem().string() + "_worst";
  if (a.case_out.empty()) a.case_out = stem + ".toml";
  if (a.out.empty()) a.out = stem + ".h5";
  check_output_flag("--case-output", a.case_out, {a.campaign, c.case_path});
  check_output_path(a.out, {a.campaign, c.case_path, a.case_out});
  WorstOptions o;
  o.metric = a.metric;
  o.minimize = a.minimize;
  o.arm = a.arm;
  o.sigmas = a.sigmas;
  o.max_evaluations = a.max_evaluations;
  o.xtol = a.xtol;
  o.threads = a.threads > 0 ? a.threads : omp_get_max_threads();
  o.cancel = &g_cancel;
  if (!a.quiet)
    o.progress = [](int done, int budget, double worst) {
      std::fprintf(stderr, "tethersim worst: %d runs (at most %d), worst so far %.6g\n", done, budget, worst);
    };
  const WorstResult r = find_worst(c, o);
  std::string head = "# The worst case of " + a.campaign + " (tethersim worst): " + (r.minimize ? "least " : "largest ") +
                     r.metric + " = " + number_text(r.value) + " " + r.unit + " on arm " + r.arm + "\n";
  for (const WorstInput& w : r.inputs)
    head += "#   " + w.name + " = " + number_text(w.value) + " in [" + number_text(w.lo) + ", " + number_text(w.hi) +
            "] (" + w.bound + ")\n";
  write_text_file(a.case_out, head + r.worst_case.toml, &g_cancel);
  if (!a.quiet) std::cerr << "tethersim: wrote " << printable(a.case_out) << "\n";
  // The case file alone reproduces the worst run: read it back and run it.
  const Case again = read_case(a.case_out);
  const RunResult run = run_to_file(again, a.out, false);
  const double v = metric_fields()[r.field].get(run);
  if (!(v == r.value))
    throw RunError("the worst case's case file gives " + r.metric + " = " + number_text(v) + " where its search run gave " +
                   number_text(r.value) + ": the case file does not reproduce the run");
  if (!a.quiet)
    std::fprintf(stderr, "tethersim worst: %s = %.6g %s (%s) after %zu runs (%d corners, %d failed); %s\n",
                 r.metric.c_str(), r.value, r.unit.c_str(), r.minimize ? "least" : "largest", r.history.size(),
                 r.corners, r.failures, r.local.c_str());
  if (a.json) emit(worst_json(a, r).dump(2) + "\n");
  return 0;
}

struct ReportArgs {
  std::string campaign, out;
};

/// report: a campaign file as one self-contained HTML page.
int cmd_report(const ReportArgs& a) {
  using namespace tethersim;
  const std::string out = a.out.empty() ? std::filesystem::path(a.campaign).stem().string() + ".html" : a.out;
  check_output_path(out, {a.campaign});
  write_text_file(out, campaign_report_html(a.campaign), &g_cancel);
  std::cerr << "tethersim: wrote " << printable(out) << " (one file: open it in a browser, or print it to PDF)\n";
  return 0;
}

struct RerunArgs {
  std::string campaign, out, case_out, arm;
  long long sample = -1;
  bool json = false;
};

/// rerun: one sample of a campaign file run again, checked against its row.
int cmd_rerun(const RerunArgs& a) {
  using namespace tethersim;
  if (!a.out.empty()) check_output_path(a.out, {a.campaign});
  if (!a.case_out.empty()) {
    check_output_flag("--export-case", a.case_out, {a.campaign, a.out});
  }
  const Rerun r = rerun_sample(a.campaign, a.sample, a.arm, &g_cancel);
  const std::string what = "sample " + std::to_string(a.sample) + " of arm " + r.campaign.arms[r.arm].name + " of " +
                           printable(a.campaign);
  const bool ok = r.again.status == RunStatus::Ok;
  if (!a.case_out.empty()) {
    if (r.again.status == RunStatus::InvalidInput)
      throw InputError(what + " is an invalid draw (" + r.again.message + "): it has no case to write");
    write_text_file(a.case_out, "# " + what + " (tethersim rerun): its draw applied to the campaign's base case\n" +
                                     r.kase.toml, &g_cancel);
    std::cerr << "tethersim: wrote " << printable(a.case_out) << " (tethersim run reads it)\n";
  }
  if (!a.out.empty() && ok) {
    write_run_file(a.out, r.kase, r.series, &g_cancel);
    std::cerr << "tethersim: wrote " << printable(a.out) << "\n";
  }
  if (!r.same_version)
    std::cerr << "tethersim: warning: " << printable(a.campaign) << " was written by another tethersim version or "
              << "campaign hash; the run need not reproduce it\n";
  std::cerr << what << ": " << outcome_name(r.again.outcome) << (ok ? "" : " (" + printable(r.again.message, 300) + ")");
  if (r.differences.empty()) {
    std::cerr << "; reproduced bit for bit (status, outcome, " << (r.campaign.design == Design::Subset ? "" : "message, ")
              << metric_fields().size() << " metrics and the performance as the file's row)\n";
  } else {
    std::cerr << "; NOT reproduced, " << r.differences.size() << " difference(s) from the file's row:\n";
    for (const std::string& d : r.differences) std::cerr << "  " << d << "\n";
  }
  if (!a.out.empty() && !ok) std::cerr << "tethersim: the run did not reach its end, as recorded: no run file written\n";
  if (a.json) {
    nlohmann::json m;
    for (size_t q = 0; q < metric_fields().size(); ++q) m[metric_fields()[q].name] = r.again.metrics[q];
    emit(nlohmann::json{{"campaign", a.campaign}, {"sample", a.sample}, {"arm", r.campaign.arms[r.arm].name},
                        {"status", static_cast<int>(r.again.status)}, {"outcome", outcome_name(r.again.outcome)},
                        {"message", r.again.message}, {"reproduced", r.differences.empty()},
                        {"differences", r.differences}, {"performance", r.again.performance}, {"metrics", m},
                        {"run_file", ok ? a.out : std::string()}, {"case_file", a.case_out}}
             .dump(2) + "\n");
  }
  return r.differences.empty() ? 0 : 1;
}

struct SweepArgs {
  std::string campaign, out, range;
  long long samples = 0;
  int threads = 0;
  bool resume = false, force = false, quiet = false, json = false;
  double checkpoint_s = 5.0;
};

/// The sample range of `--range START:END`, checked against the campaign's size.
void parse_range(const std::string& range, long long total, tethersim::SweepOptions& opt) {
  using tethersim::InputError;
  using tethersim::printable;
  const auto colon = range.find(':');
  try {
    size_t p1 = 0, p2 = 0;
    if (colon == std::string::npos) throw std::invalid_argument("no colon");
    opt.range_begin = std::stoll(range.substr(0, colon), &p1);
    opt.range_end = std::stoll(range.substr(colon + 1), &p2);
    if (p1 != colon || p2 != range.size() - colon - 1) throw std::invalid_argument("trailing text");
  } catch (const std::exception&) {
    throw InputError("--range '" + printable(range) + "': expected START:END, e.g. --range 0:100");
  }
  if (opt.range_begin < 0 || opt.range_end <= opt.range_begin || opt.range_end > total)
    throw InputError("--range '" + printable(range) + "': expected 0 <= START < END <= " + std::to_string(total) +
                     " samples");
}

/// The sweep's progress on stderr: a bar redrawn every 0.5 s on a terminal,
/// a line every 30 s otherwise; the rate counts the samples run now.
std::function<void(long long, long long, long long, double)> progress_printer() {
  const bool tty = ::isatty(2) == 1;
  return [tty, last = -1e300, before = -1LL](long long done, long long total, long long failures, double el) mutable {
    if (before < 0) before = done - 1;
    const double every = tty ? 0.5 : 30.0;
    if (el - last < every && done < total) return;
    last = el;
    const double rate = el > 0.0 ? (done - before) / el : 0.0;
    const double eta = rate > 0.0 ? (total - done) / rate : 0.0;
    if (tty) {
      const int width = 30, fill = total ? static_cast<int>(width * done / total) : width;
      std::fprintf(stderr, "\r[%s%s] %lld/%lld  %.2f samples/s  ETA %.0f s  %lld failed runs ",
                   std::string(static_cast<size_t>(fill), '#').c_str(),
                   std::string(static_cast<size_t>(width - fill), '.').c_str(), done, total, rate, eta, failures);
      if (done == total) std::fprintf(stderr, "\n");
    } else {
      std::fprintf(stderr, "tethersim sweep: %lld/%lld samples, %.2f samples/s, ETA %.0f s, %lld failed runs\n", done,
                   total, rate, eta, failures);
    }
  };
}

/// The samples run now per second of the sweep's wall time (0 before any time passed).
double samples_per_s(const tethersim::SweepSummary& s) {
  return s.wall_time_s > 0.0 ? s.run_now / s.wall_time_s : 0.0;
}

/// A percentile with its distribution-free 95 % interval, or null and why.
nlohmann::json percentile_json(double value, const tethersim::QuantileInterval& q, const char* name) {
  nlohmann::json p = {{"value", std::isfinite(value) ? nlohmann::json(value) : nlohmann::json(nullptr)}};
  if (q.available) {
    p["ci95"] = {q.lo, q.hi};
    p["coverage"] = q.coverage;
  } else {
    p["ci95"] = nullptr;
    p["reason"] = std::string("a 95 % interval of ") + name + " needs at least " + std::to_string(q.min_count) +
                  " finite values";
  }
  return p;
}

/// Every metric of an arm: count, mean, and p01/p50/p99 with their intervals.
nlohmann::json metrics_json(const std::vector<tethersim::Summary>& arm) {
  const auto& f = tethersim::metric_fields();
  nlohmann::json out = nlohmann::json::object();
  for (size_t k = 0; k < f.size() && k < arm.size(); ++k) {
    const tethersim::Summary& s = arm[k];
    out[f[k].name] = {{"units", f[k].unit},
                      {"count", s.count},
                      {"mean", std::isfinite(s.mean) ? nlohmann::json(s.mean) : nlohmann::json(nullptr)},
                      {"p01", percentile_json(s.p01, s.p01_ci95, "p01")},
                      {"p50", percentile_json(s.p50, s.p50_ci95, "p50")},
                      {"p99", percentile_json(s.p99, s.p99_ci95, "p99")}};
  }
  return out;
}

/// A subset simulation's answer for one arm (/statistics/rare/<arm>).
nlohmann::json rare_json(const tethersim::Campaign& c, const tethersim::SubsetResult& r) {
  nlohmann::json levels = nlohmann::json::array();
  for (const tethersim::SubsetLevel& l : r.levels)
    levels.push_back({{"threshold", l.threshold}, {"conditional_probability", l.conditional_probability},
                      {"cov", l.cov}, {"gamma", l.gamma}, {"runs", l.evaluations},
                      {"acceptance", std::isnan(l.acceptance) ? nlohmann::json() : nlohmann::json(l.acceptance)}});
  return {{"probability", r.probability}, {"cov", r.cov}, {"ci95", {r.lo, r.hi}}, {"reached", r.reached},
          {"bound", r.bound}, {"bound_ci95_hi", r.bound_hi}, {"runs", r.evaluations},
          {"failed_runs", r.failed_evaluations}, {"samples_per_level", c.samples},
          {"level_probability", c.level_probability}, {"criterion", c.loss.text()},
          {"definition", c.loss.definition()}, {"levels", levels}};
}

/// `sweep --json`: the outcome counts with their intervals, per arm, and the variants' comparisons.
nlohmann::json sweep_json(const SweepArgs& a, const tethersim::Campaign& c, const tethersim::SweepSummary& s,
                          const tethersim::SweepOptions& opt, const tethersim::MpiSession* mpi) {
  using namespace tethersim;
  nlohmann::json j;
  j["campaign"] = a.campaign;
  j["output"] = opt.output;
  j["samples"] = s.total;
  j["samples_run_now"] = s.run_now;
  j["wall_time_s"] = s.wall_time_s;
  j["samples_per_s"] = samples_per_s(s);
  j["threads"] = opt.threads;
  j["ranks"] = mpi ? mpi->size() : 1;
  j["quantile_ci95"] = kQuantileIntervalMethod;
  if (c.design == Design::Subset) {
    j["runs"] = s.done;
    for (size_t m = 0; m < c.arms.size(); ++m) j["models"][c.arms[m].name]["rare"] = rare_json(c, s.rare[m]);
    return j;
  }
  for (size_t m = 0; m < c.arms.size(); ++m) {
    nlohmann::json mj;
    for (Outcome o : c.loss.outcomes()) {
      const long long k = s.counts[m][static_cast<size_t>(o)];
      const Interval w = wilson(static_cast<size_t>(k), static_cast<size_t>(s.total));
      mj[outcome_name(o)] = {{"count", k}, {"probability", w.p}, {"ci95", {w.lo, w.hi}}, {"lost", c.loss.lost(o)}};
    }
    const Interval loss = loss_of(s.counts[m], c.loss);
    mj["loss"] = {{"probability", loss.p}, {"ci95", {loss.lo, loss.hi}}, {"runs", runs_ended(s.counts[m])},
                  {"criterion", c.loss.text()}, {"definition", c.loss.definition()}};
    if (m < s.metrics.size()) mj["metrics"] = metrics_json(s.metrics[m]);
    j["models"][c.arms[m].name] = mj;
  }
  for (const VariantComparison& v : s.comparisons) {
    const auto& f = metric_fields();
    nlohmann::json vj = {{"pairs", v.loss.n},
                         {"loss_reference", v.loss.pa},
                         {"loss_variant", v.loss.pb},
                         {"loss_difference", v.loss.difference},
                         {"loss_difference_ci95", {v.loss.lo, v.loss.hi}},
                         {"mcnemar_p", v.loss.mcnemar_p}};
    for (size_t k = 0; k < f.size(); ++k)
      vj["means"][f[k].name] = {{"reference", v.mean_a[k]}, {"variant", v.mean_b[k]}, {"units", f[k].unit}};
    j["variants"][v.name] = vj;
  }
  return j;
}

/// The sweep's summary on stderr: rate, outcome counts per arm, the variants' loss differences.
void print_sweep_summary(const tethersim::Campaign& c, const tethersim::SweepSummary& s,
                         const tethersim::SweepOptions& opt, const tethersim::MpiSession* mpi) {
  using namespace tethersim;
  std::fprintf(stderr,
               "tethersim sweep: %lld samples (%lld run now) in %.1f s, %.2f samples/s, %d rank(s) x %d threads; "
               "wrote %s\n",
               s.total, s.run_now, s.wall_time_s, samples_per_s(s), mpi ? mpi->size() : 1,
               opt.threads, printable(opt.output).c_str());
  if (c.design == Design::Subset) {
    for (size_t m = 0; m < c.arms.size(); ++m) {
      const SubsetResult& r = s.rare[m];
      if (r.reached)
        std::fprintf(stderr, "  %-14s P(loss) %.3g [%.3g, %.3g] (95 %%), c.o.v. %.2f; %zu levels, %lld runs\n",
                     c.arms[m].name.c_str(), r.probability, r.lo, r.hi, r.cov, r.levels.size(), r.evaluations);
      else
        std::fprintf(stderr, "  %-14s loss not reached in %zu levels: P(loss) <= %.3g (95 %% upper %.3g); %lld runs\n",
                     c.arms[m].name.c_str(), r.levels.size(), r.bound, r.bound_hi, r.evaluations);
    }
    return;
  }
  for (size_t m = 0; m < c.arms.size(); ++m) {
    std::fprintf(stderr, "  %-14s", c.arms[m].name.c_str());
    for (Outcome o : c.loss.outcomes())
      if (s.counts[m][static_cast<size_t>(o)])
        std::fprintf(stderr, " %s%s %lld", outcome_name(o), c.loss.lost(o) ? " (lost)" : "",
                     s.counts[m][static_cast<size_t>(o)]);
    const Interval loss = loss_of(s.counts[m], c.loss);
    std::fprintf(stderr, "; loss %.3f [%.3f, %.3f] (95 %%)\n", loss.p, loss.lo, loss.hi);
  }
  for (const VariantComparison& v : s.comparisons)
    std::fprintf(stderr, "  %s: loss %.3f -> %.3f, difference %+.3f [%+.3f, %+.3f] (95 %%), McNemar p = %.2g, %zu pairs\n",
                 v.name.c_str(), v.loss.pa, v.loss.pb, v.loss.difference, v.loss.lo, v.loss.hi, v.loss.mcnemar_p,
                 v.loss.n);
}

/// `mpi`: this process is one rank of an MPI job; rank 0 alone checks and
/// writes files and speaks on stderr and stdout.
int cmd_sweep(const SweepArgs& a, const tethersim::MpiSession* mpi) {
  using namespace tethersim;
  const Campaign c = read_campaign(a.campaign, a.samples);
  if (mpi && c.design == Design::Subset)
    throw InputError("'" + printable(a.campaign) + "': method = \"subset\" runs on the threads of one process (its "
                     "levels follow one another); run it without mpirun");
  const bool worker = mpi && mpi->rank() != 0;
  SweepOptions opt;
  opt.output = a.out.empty() ? std::filesystem::path(a.campaign).stem().string() + ".h5" : a.out;
  if (!worker) {
    check_output_path(opt.output, {a.campaign, c.case_path});
    // The checkpoint is written over too: it must be none of the inputs either.
    check_output_path(opt.output + ".partial", {a.campaign, c.case_path, opt.output});
  }
  if (!std::isfinite(a.checkpoint_s))
    throw InputError("--checkpoint-interval: expected a finite number of seconds in [0, 86400]");
  if (a.resume && a.force) throw InputError("--resume and --force: choose one (continue the checkpoint, or discard it)");
  opt.threads = a.threads > 0 ? a.threads : omp_get_max_threads();
  opt.resume = a.resume;
  opt.force = a.force;
  opt.cancel = &g_cancel;
  opt.checkpoint_interval_s = a.checkpoint_s;
  if (!a.range.empty()) parse_range(a.range, c.total_samples(), opt);
  if (!a.quiet) opt.progress = progress_printer();
  if (worker) {
    const SweepSummary s = run_sweep_mpi(c, opt, *mpi);
    return s.peer_error ? s.peer_error : (s.interrupted ? 1 : 0);
  }
  const SweepSummary s = mpi ? run_sweep_mpi(c, opt, *mpi) : run_sweep(c, opt);
  if (s.interrupted) {
    const std::string why = s.interruption.empty() ? "interrupted" : "interrupted (" + s.interruption + ")";
    const std::string msg = why + " after " + std::to_string(s.done) + " of " + std::to_string(s.total) +
                            " samples; the checkpoint '" + printable(opt.output) + ".partial' resumes with --resume" +
                            (mpi ? " (on any number of ranks)" : "");
    if (mpi && !s.interruption.empty()) {
      // A lost rank: MPI_Finalize would wait for it forever.
      std::cerr << "tethersim: run failed: " << msg << "\n";
      mpi->abort(1);
    }
    throw RunError(msg);
  }
  if (!a.quiet) print_sweep_summary(c, s, opt, mpi);
  if (a.json) emit(sweep_json(a, c, s, opt, mpi).dump(2) + "\n");
  return 0;
}

int cmd_merge(const std::vector<std::string>& shards, const std::string& out, bool quiet, bool json) {
  using namespace tethersim;
  if (out.empty()) throw InputError("merge: -o OUT.h5 is required");
  check_output_path(out, shards);
  const SweepSummary s = merge_shards(shards, out, &g_cancel);
  if (!quiet)
    std::fprintf(stderr, "tethersim merge: %zu shards, %lld samples in %.1f s; wrote %s\n", shards.size(), s.total,
                 s.wall_time_s, printable(out).c_str());
  if (json) emit(nlohmann::json{{"output", out}, {"shards", shards.size()}, {"samples", s.total},
                                {"wall_time_s", s.wall_time_s}}.dump(2) + "\n");
  return 0;
}

/// How many samples a campaign runs, in words, for `check`.
std::string design_text(const tethersim::Campaign& cam) {
  using namespace tethersim;
  return
      cam.design == Design::Subset
          ? "subset simulation, " + std::to_string(cam.samples) + " runs a level, level probability " +
              number_text(cam.level_probability) + ", at most " + std::to_string(cam.max_levels) + " levels (" +
              std::to_string(cam.total_samples()) + " runs at most a model)"
      : cam.design == Design::Sobol
          ? std::to_string(cam.total_samples()) + " samples (a Sobol design of " + std::to_string(cam.samples) +
              " rows x " + std::to_string(cam.dispersions.size() + 2) + " runs)"
          : std::to_string(cam.total_samples()) + " samples (" + std::to_string(cam.grid_points()) +
              " grid points x " + std::to_string(cam.samples) + ")";
}

int cmd_check(const std::string& case_path, const std::vector<std::string>& sets, bool json) {
  using namespace tethersim;
  if (is_checkpoint_file(case_path)) {
    if (!sets.empty()) throw InputError("--set applies to cases, not to a checkpoint");
    const CheckpointSummary s = summarize_checkpoint_file(case_path);
    const long long n = s.header.end - s.header.begin;
    std::cerr << printable(case_path) << ": valid checkpoint of samples " << s.header.begin << ":" << s.header.end
              << " (campaign_hash " << printable(s.header.campaign_hash) << "), " << s.rows << " of " << n
              << " finished" << (s.torn_tail ? "; a last record cut short (its sample runs again)" : "") << "\n";
    if (json)
      emit(nlohmann::json{{"valid", true}, {"checkpoint", case_path}, {"campaign_hash", s.header.campaign_hash},
                          {"range", {s.header.begin, s.header.end}}, {"samples_done", s.rows},
                          {"torn_tail", s.torn_tail}}.dump() + "\n");
    return 0;
  }
  if (is_campaign_file(case_path)) {
    if (!sets.empty()) throw InputError("--set applies to cases; a campaign sets its case with [campaign] set");
    const Campaign cam = read_campaign(case_path);
    // The draws are cases too: a campaign none of whose first draws makes a
    // valid case would record nothing but invalid_draw.
    const long long probe = std::min<long long>(cam.total_samples(), 64);
    std::string first_error;
    long long valid = 0;
    for (long long i = 0; i < probe; ++i)
      for (const Arm& arm : cam.arms) {
        try {
          sample_case(cam, i, arm, false);
          ++valid;
        } catch (const InputError& e) {
          if (first_error.empty()) first_error = "sample " + std::to_string(i) + ", " + arm.name + ": " + e.what();
        }
      }
    if (valid == 0)
      throw InputError(printable(case_path) + ": every one of the first " + std::to_string(probe) +
                       " draws is an invalid case (" + first_error + ")");
    const std::string design = design_text(cam);
    std::cerr << printable(case_path) << ": valid campaign, " << design << ", " << cam.models.size() << " model(s)"
              << (cam.variants.empty() ? std::string() : " x " + std::to_string(cam.variants.size()) + " variants")
              << "\n  loss = " << cam.loss.text() << "\n  " << cam.loss.definition() << "\n";
    if (json)
      emit(nlohmann::json{{"valid", true}, {"campaign", case_path}, {"samples", cam.total_samples()},
                          {"loss", {{"criterion", cam.loss.text()}, {"definition", cam.loss.definition()}}}}
               .dump() +
           "\n");
    return 0;
  }
  const Case c = read_case(case_path, sets);
  // What check accepts starts: the plant, its initial state and IDA's
  // consistent initial conditions are built as a run builds them.
  try {
    check_start(c);
  } catch (const RunError& e) {
    throw InputError(printable(case_path) + ": the case cannot start: " + e.what());
  }
  std::cerr << printable(case_path) << ": valid case, " << c.model.tether.segments << " segment(s), t_end = " << c.solver.t_end
            << " s\n";
  if (json) emit(nlohmann::json{{"valid", true}, {"case", c.name}}.dump() + "\n");
  return 0;
}

}  // namespace

/// Prints what ended a command and returns the exit status: 2 for bad input,
/// 1 for a run failure. On MPI rank r > 0 bad input is left to rank 0 (every
/// rank reads the same files) and a failure names the rank.
static int exit_status_of(std::exception_ptr p, int rank = 0) {
  const std::string where = rank > 0 ? " on rank " + std::to_string(rank) : "";
  try {
    std::rethrow_exception(p);
  } catch (const tethersim::InputError& e) {
    if (rank == 0) std::cerr << "tethersim: error: " << tethersim::printable(e.what(), 4000) << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "tethersim: run failed" << where << ": " << tethersim::printable(e.what(), 4000) << "\n";
  } catch (...) {
    std::cerr << "tethersim: run failed" << where << ": an unknown error\n";
  }
  return 1;
}

namespace {

/// Every command's arguments, as the command line gives them.
struct Args {
  std::string case_path, out;
  std::vector<std::string> sets;
  bool json = false, run_xdmf = false, keys_campaign = false;
  std::string xdmf_in, xdmf_out;
  int xdmf_stride = 1;
  std::vector<std::string> shards;
  std::string merge_out;
  bool merge_quiet = false;
  SweepArgs sw;
  WorstArgs worst;
  RerunArgs rerun;
  ReportArgs report;
};

/// The subcommands, and the -o options whose presence with an empty path is an error.
struct Commands {
  CLI::App *run = nullptr, *xdmf = nullptr, *lin = nullptr, *check = nullptr, *keys = nullptr, *merge = nullptr,
           *sweep = nullptr, *worst = nullptr, *rerun = nullptr, *report = nullptr;
  CLI::Option *run_out = nullptr, *lin_out = nullptr, *sweep_out = nullptr, *worst_out = nullptr, *worst_case = nullptr,
              *rerun_out = nullptr, *rerun_case = nullptr, *report_out = nullptr;
};

/// run, xdmf, linearize, check and keys: the commands on one case.
void add_case_commands(CLI::App& app, Args& a, Commands& k) {
  k.run = app.add_subcommand("run", "simulate a case; write HDF5 with -o");
  k.run->add_option("case", a.case_path, "case file (TOML)")->required();
  k.run_out = k.run->add_option("-o,--output", a.out, "HDF5 run file to write");
  k.run->add_option("--set", a.sets, "override a case key: KEY=VALUE (TOML value)")->take_all();
  k.run->add_flag("--json", a.json, "print the run summary as one JSON object on stdout");
  k.run->add_flag("--xdmf", a.run_xdmf, "also write RUN.xdmf beside the run file, for ParaView (tether.segments > 1)");

  k.xdmf = app.add_subcommand("xdmf", "write the XDMF sidecar of a run file, for ParaView (no copy of the data)");
  k.xdmf->add_option("run", a.xdmf_in, "run file (HDF5, tether.segments > 1)")->required();
  k.xdmf->add_option("-o,--output", a.xdmf_out, "XDMF file (default: RUN.xdmf beside the run file)");
  k.xdmf->add_option("--stride", a.xdmf_stride, "every K-th record (default 1)")->check(CLI::Range(1, 1000000));

  k.lin = app.add_subcommand("linearize", "linearised model, controllability, observability, W(s) (paper §3)");
  k.lin->add_option("case", a.case_path, "case file (TOML)")->required();
  k.lin_out = k.lin->add_option("-o,--output", a.out, "HDF5 file for the Bode data of W(s)");
  k.lin->add_option("--set", a.sets, "override a case key: KEY=VALUE")->take_all();
  k.lin->add_flag("--json", a.json, "print the analysis as one JSON object on stdout");

  k.check = app.add_subcommand("check", "validate a case, run nothing");
  k.check->add_option("case", a.case_path, "case or campaign file (TOML), or a sweep's checkpoint OUT.h5.partial")->required();
  k.check->add_option("--set", a.sets, "override a case key: KEY=VALUE")->take_all();
  k.check->add_flag("--json", a.json, "print {\"valid\": true} on success");

  k.keys = app.add_subcommand("keys", "print the case-key reference as a Markdown table");
  k.keys->add_flag("--campaign", a.keys_campaign, "the campaign-file keys instead, with their meaning and range");
}

/// merge and sweep: the commands on a campaign.
void add_campaign_commands(CLI::App& app, Args& a, Commands& k) {
  k.merge = app.add_subcommand("merge", "join sweep --range shards of one campaign into one campaign file");
  k.merge->add_option("shards", a.shards, "shard files (any order)")->required();
  k.merge->add_option("-o,--output", a.merge_out, "campaign HDF5 file to write")->required();
  k.merge->add_flag("--quiet", a.merge_quiet, "no summary on stderr");
  k.merge->add_flag("--json", a.json, "print a JSON summary on stdout");

  k.sweep = app.add_subcommand("sweep", "run a Monte Carlo / grid campaign over OpenMP threads (and MPI ranks under mpirun, MPI build) into HDF5");
  k.sweep->add_option("campaign", a.sw.campaign, "campaign file (TOML)")->required();
  k.sweep_out = k.sweep->add_option("-o,--output", a.sw.out, "campaign HDF5 file (default: CAMPAIGN stem .h5)");
  k.sweep->add_option("--samples", a.sw.samples, "Monte Carlo repeats per grid point (replaces [campaign] samples)")
      ->check(CLI::Range(1LL, 10000000LL));
  k.sweep->add_option("--threads", a.sw.threads, "OpenMP threads (default: all cores)")->check(CLI::Range(1, 1024));
  k.sweep->add_flag("--resume", a.sw.resume, "continue from OUT.h5.partial without redoing finished samples");
  k.sweep->add_flag("--force", a.sw.force, "start anew over an existing checkpoint OUT.h5.partial, discarding it");
  k.sweep->add_flag("--quiet", a.sw.quiet, "no progress or summary on stderr");
  k.sweep->add_flag("--json", a.sw.json, "print outcome counts and probabilities as one JSON object on stdout");
  k.sweep->add_option("--range", a.sw.range, "run samples START:END only (a shard)");
  k.sweep->add_option("--checkpoint-interval", a.sw.checkpoint_s,
                      "seconds between syncs of the checkpoint OUT.h5.partial to disk; every finished sample is "
                      "appended to it at once (default 5)")
      ->check(CLI::Range(0.0, 86400.0));

  k.rerun = app.add_subcommand("rerun", "run one sample of a campaign file again, checked bit for bit against its row; "
                                        "write its run file and its case file");
  k.rerun->add_option("campaign", a.rerun.campaign, "campaign HDF5 file (tethersim sweep)")->required();
  k.rerun->add_option("--sample", a.rerun.sample, "the sample's index (a subset file: the run id, /rare/ARM/id)")
      ->required()
      ->check(CLI::Range(0LL, std::numeric_limits<long long>::max()));
  k.rerun->add_option("--arm", a.rerun.arm, "the arm (default: the campaign's first)");
  k.rerun_out = k.rerun->add_option("-o,--output", a.rerun.out, "run file to write (HDF5)");
  k.rerun_case = k.rerun->add_option("--export-case", a.rerun.case_out, "case file of the sample's draw (TOML, for tethersim run)");
  k.rerun->add_flag("--json", a.rerun.json, "print the run's status, outcome and metrics and whether they match, as JSON");

  k.report = app.add_subcommand("report", "a campaign file as one self-contained HTML report (figures inline, "
                                          "prints to PDF): outcomes, quantiles, comparisons, sensitivities, the "
                                          "failed and lost samples with their rerun commands, provenance");
  k.report->add_option("campaign", a.report.campaign, "campaign HDF5 file (tethersim sweep)")->required();
  k.report_out = k.report->add_option("-o,--output", a.report.out, "HTML file to write (default: CAMPAIGN stem .html)");

  k.worst = app.add_subcommand("worst", "the worst case of a campaign's inputs for one metric: the corners of their bounds, "
                                        "then a bounded local search; writes its case file and run file");
  k.worst->add_option("campaign", a.worst.campaign, "campaign file (TOML)")->required();
  k.worst->add_option("--metric", a.worst.metric, "the metric to make worst (a run --json number, e.g. peak_tension_target_N)")
      ->required();
  k.worst->add_flag("--minimize", a.worst.minimize, "the least value is the worst (a safety factor, a separation)");
  k.worst->add_option("--arm", a.worst.arm, "the arm whose runs count (default: the campaign's first)");
  k.worst->add_option("--sigmas", a.worst.sigmas, "normal and lognormal dispersions are bounded at mean -+ this many std (default 3)")
      ->check(CLI::Range(0.1, 10.0));
  k.worst->add_option("--max-evaluations", a.worst.max_evaluations, "runs in all, corners included (default 200)")
      ->check(CLI::Range(1, 100000));
  k.worst->add_option("--xtol", a.worst.xtol, "the local search stops at steps below this fraction of each input's range (default 1e-3)")
      ->check(CLI::Range(1e-9, 0.5));
  k.worst->add_option("--threads", a.worst.threads, "OpenMP threads for the corners (default: all cores)")->check(CLI::Range(1, 1024));
  k.worst_case = k.worst->add_option("--case-output", a.worst.case_out, "case file of the worst draw (default: CAMPAIGN stem _worst.toml)");
  k.worst_out = k.worst->add_option("-o,--output", a.worst.out, "run file of the worst case (default: CAMPAIGN stem _worst.h5)");
  k.worst->add_flag("--quiet", a.worst.quiet, "no progress or summary on stderr");
  k.worst->add_flag("--json", a.worst.json, "print the worst case and every run of the search as one JSON object on stdout");
}

/// Help and the version on a stdout that cannot take them (a full disk,
/// /dev/full, a closed pipe) fail, as every other output does.
int printed(int code) {
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) {
    std::cerr << "tethersim: cannot write to standard output: " << std::strerror(errno) << "\n";
    return 1;
  }
  return code;
}

/// Parses the command line; the exit status when that ends the process
/// (help, the version, an unknown command, a bad option).
std::optional<int> parse_command_line(CLI::App& app, int argc, char** argv) {
  if (argc > 1 && argv[1][0] != '-') {
    const std::string word = argv[1];
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) known |= sub->check_name(word);
    if (!known) {
      std::string names;
      for (const CLI::App* sub : app.get_subcommands({})) names += (names.empty() ? "" : ", ") + sub->get_name();
      std::cerr << "tethersim: unknown command '" << tethersim::printable(word, 200) << "' (expected one of " << names
                << ")\n(see tethersim --help)\n";
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return printed(app.exit(e));
  } catch (const CLI::CallForAllHelp& e) {
    return printed(app.exit(e));
  } catch (const CLI::CallForVersion& e) {
    return printed(app.exit(e));
  } catch (const CLI::ParseError& e) {
    std::cerr << "tethersim: " << tethersim::printable(e.what(), 2000) << "\n(see tethersim --help)\n";
    return 2;
  }
  return std::nullopt;
}

int cmd_xdmf(const Args& a) {
  const std::string target = a.xdmf_out.empty() ? xdmf_beside(a.xdmf_in) : a.xdmf_out;
  tethersim::check_input_regular_file(a.xdmf_in, "run file");
  tethersim::check_output_path(target, {a.xdmf_in});
  tethersim::write_xdmf(a.xdmf_in, target, a.xdmf_stride, &g_cancel);
  std::cerr << "tethersim: wrote " << tethersim::printable(target) << " (open it in ParaView)\n";
  return 0;
}

/// sweep, alone or as one rank of an MPI job.
int launch_sweep(const SweepArgs& sw, int* argc, char*** argv) {
  const tethersim::LaunchedAs job = tethersim::launched_as();
  if (job.size == 1) return cmd_sweep(sw, nullptr);
  if (!tethersim::mpi_built()) {
    // Every copy would run the whole campaign into the same file.
    if (job.rank == 0)
      std::cerr << "tethersim: error: started as " << job.size << " MPI ranks, but this tethersim was built "
                << "without MPI; rebuild with cmake -DTETHERSIM_MPI=ON, or split the campaign with "
                << "sweep --range and merge\n";
    return 2;
  }
  const tethersim::MpiSession mpi(argc, argv);
  int code = 0;
  try {
    code = cmd_sweep(sw, &mpi);
  } catch (...) {
    code = exit_status_of(std::current_exception(), mpi.rank());
  }
  if (code != 0) {
    try {
      mpi.release_peers(code);
    } catch (const std::exception&) {
      mpi.abort(code);
    }
    if (mpi.failed()) mpi.abort(code);  // a lost peer: MPI_Finalize would wait for it
  }
  return code;
}

/// The parsed command, run.
int dispatch(const Commands& k, const Args& a, int* argc, char*** argv) {
  if ((k.run_out->count() > 0 || k.lin_out->count() > 0) && a.out.empty())
    throw tethersim::InputError("-o: empty output path (expected a file path, e.g. -o run.h5)");
  if ((k.sweep_out->count() > 0 && a.sw.out.empty()) || (k.worst_out->count() > 0 && a.worst.out.empty()) ||
      (k.worst_case->count() > 0 && a.worst.case_out.empty()) || (k.rerun_out->count() > 0 && a.rerun.out.empty()) ||
      (k.report_out->count() > 0 && a.report.out.empty()))
    throw tethersim::InputError("-o: empty output path (expected a file path, e.g. -o run.h5)");
  if (k.rerun_case->count() > 0 && a.rerun.case_out.empty())
    throw tethersim::InputError("--export-case: empty output path (expected a file path, e.g. --export-case sample.toml)");
  if (*k.run) return cmd_run(a.case_path, a.sets, a.out, a.json, a.run_xdmf);
  if (*k.xdmf) return cmd_xdmf(a);
  if (*k.check) return cmd_check(a.case_path, a.sets, a.json);
  if (*k.sweep) return launch_sweep(a.sw, argc, argv);
  if (*k.merge) return cmd_merge(a.shards, a.merge_out, a.merge_quiet, a.json);
  if (*k.worst) return cmd_worst(a.worst);
  if (*k.rerun) return cmd_rerun(a.rerun);
  if (*k.report) return cmd_report(a.report);
  if (*k.lin) return cmd_linearize(a.case_path, a.sets, a.out, a.json);
  if (*k.keys) {
    emit(a.keys_campaign ? tethersim::campaign_keys_markdown() : tethersim::schema_markdown());
    return 0;
  }
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  // From the start: an interrupt ends a run with exit 1 and no output file.
  // A closed terminal (SIGHUP) is an interrupt too.
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGHUP, on_signal);
  tethersim::prepare_hdf5();
  tethersim::process_umask();  // read once, before anything could run in threads
  CLI::App app{"tethersim: anti-impact tension control of a space-tethered combination"};
  app.require_subcommand(1);
  app.set_version_flag("--version", tethersim::version());
  app.footer(
      "Exit status: 0 ok (a collision or a rupture is a result, not a failure); 2 bad input (the message names the "
      "file or flag, the key and what was expected); 1 run failure (solver, I/O, step or wall-time budget, "
      "interrupt).\nCase keys: tethersim keys. Examples of cases and campaigns: the cases folder "
      "(/usr/share/tethersim/cases when installed).");
  Args a;
  Commands k;
  add_case_commands(app, a, k);
  add_campaign_commands(app, a, k);
  if (const std::optional<int> code = parse_command_line(app, argc, argv)) return *code;
  try {
    return dispatch(k, a, &argc, &argv);
  } catch (...) {
    return exit_status_of(std::current_exception());
  }
}
