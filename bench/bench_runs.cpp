// Whole-run and per-evaluation benchmarks. Run:
//   build/bench/tethersim_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// and quote medians. IDA's counters are reported beside each run.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

void report(benchmark::State& state, const RunResult& r) {
  state.counters["steps"] = static_cast<double>(r.counters.steps);
  state.counters["res_evals"] = static_cast<double>(r.counters.residual_evals);
  state.counters["jac_evals"] = static_cast<double>(r.counters.jacobian_evals);
  state.counters["err_fails"] = static_cast<double>(r.counters.error_test_fails);
}

// Times whole runs of a case (no time series stored) and reports IDA's counters.
void run_case(benchmark::State& state, const Case& c) {
  RunOptions opt;
  opt.store_series = false;
  RunResult r;
  for (auto _ : state) {
    r = simulate(c, opt);
    benchmark::DoNotOptimize(r.metrics.peak_tension_N);
  }
  report(state, r);
  state.counters["events"] = static_cast<double>(r.events.size());
  state.counters["reinits"] = static_cast<double>(r.counters.reinits);
}

// Fig. 3 to the collision (77.5 s).
void BM_PaperOpenLoop(benchmark::State& state) {
  run_case(state, read_case(testing::source_path("cases/paper_open_loop.toml")));
}
BENCHMARK(BM_PaperOpenLoop)->Unit(benchmark::kMillisecond);

// Issue benchmark: fixed platform, 150 m Table 1 Kevlar, 100 kg target
// released from rest at 1.0836 m stretch, 3 s simulated, N segments.
void BM_LumpedRelease(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const double t_end = static_cast<double>(state.range(1)) / 1000.0;
  std::vector<std::string> set = {"tether.segments=" + std::to_string(N),
                                   "simulation.t_end=" + std::to_string(t_end)};
  // Over 60 s the case's 0.01 s records of 20000 segments would exceed the
  // series' size limit, which the case reader checks whether or not a run
  // stores them; records do not change the integration.
  if (t_end > 10.0) set.push_back("simulation.output_dt=0.5");
  run_case(state, read_case(testing::source_path("cases/bench_lumped_release.toml"), set));
}
// Args: N, t_end [ms]. 3 s is the case (every segment goes slack near
// 0.87 s, one event each); 0.8 s stops before, with the tether taut throughout.
// N = 2000 and 20000 (7.5 mm segments, the largest allowed): the cost of the
// finest tether against one ten times coarser over the same 3 s, and over
// 60 s, where the finest one's slack stretch re-tensions (from 52.36 s) and
// the coarser one's does not before 78.1 s.
BENCHMARK(BM_LumpedRelease)
    ->Args({10, 3000})
    ->Args({100, 3000})
    ->Args({400, 3000})
    ->Args({1600, 3000})
    ->Args({2000, 3000})
    ->Args({20000, 3000})
    ->Args({2000, 60000})
    ->Args({20000, 60000})
    ->Args({100, 800})
    ->Args({400, 800})
    ->Unit(benchmark::kMillisecond);

// A slack tether snapping taut segment by segment (cases/bench_snap_taut.toml,
// 3 s), N segments: each re-tension is an event and an IDA restart, so the
// restarts grow with N (the reinits counter).
void BM_SnapTaut(benchmark::State& state) {
  run_case(state, read_case(testing::source_path("cases/bench_snap_taut.toml"),
                            {"tether.segments=" + std::to_string(state.range(0))}));
}
BENCHMARK(BM_SnapTaut)->Arg(10)->Arg(100)->Arg(400)->Unit(benchmark::kMillisecond);

// Fig. 4 (40 s, continuous control), N segments.
void BM_PaperClosedLoop(benchmark::State& state) {
  run_case(state, read_case(testing::source_path("cases/paper_closed_loop.toml"),
                            {"tether.segments=" + std::to_string(state.range(0))}));
}
BENCHMARK(BM_PaperClosedLoop)->Arg(1)->Arg(50)->Unit(benchmark::kMillisecond);

// Fig. 4 (40 s) with the controller sampled at 200 Hz (zero-order hold).
void BM_PaperClosedLoop200Hz(benchmark::State& state) {
  run_case(state, read_case(testing::source_path("cases/paper_closed_loop.toml"),
                            {"tether.segments=" + std::to_string(state.range(0)), "controller.sample_rate_hz=200"}));
}
BENCHMARK(BM_PaperClosedLoop200Hz)->Arg(1)->Arg(50)->Unit(benchmark::kMillisecond)->Iterations(1);

// The realistic sample: cases/mc_robustness.toml's fixed settings (30 s,
// 200 Hz, the 12 V limit, 0.2 N and 0.01 m/s sensor noise) on the Fig. 4
// case, N segments; reports IDA steps per 5 ms hold, re-initialisations
// and events besides the counters. The goal is 10 steps per hold at every N.
void BM_RealisticSample(benchmark::State& state) {
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=" + std::to_string(state.range(0)), "controller.sample_rate_hz=200",
                            "motor.voltage_limit=12", "sensors.tension_noise_std=0.2",
                            "sensors.delta_v_noise_std=0.01", "simulation.t_end=30",
                            state.range(1) ? "drum.coulomb_model=\"stick_slip\"" : "drum.coulomb_model=\"smooth\"",
                            "simulation.hold_beads=" + std::to_string(state.range(2))});
  RunOptions opt;
  opt.store_series = false;
  RunResult r;
  for (auto _ : state) {
    r = simulate(c, opt);
    benchmark::DoNotOptimize(r.metrics.peak_tension_N);
  }
  report(state, r);
  const double holds = c.solver.t_end * c.model.controller.sample_rate_hz;
  state.counters["steps_per_hold"] = static_cast<double>(r.counters.steps) / holds;
  state.counters["reinits"] = static_cast<double>(r.counters.reinits);
  state.counters["events"] = static_cast<double>(r.events.size());
}
// Second argument: 0 the case's drum.coulomb_model = "smooth", 1 "stick_slip";
// third: simulation.hold_beads.
BENCHMARK(BM_RealisticSample)
    ->ArgsProduct({{1, 10, 50}, {0, 1}, {0}})
    ->Args({10, 1, 2})
    ->Args({50, 1, 2})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

// Runs the sweep once per iteration and reports samples per second of its
// own wall time; the campaign file is removed at the end.
void time_sweep(benchmark::State& state, const Campaign& c, const SweepOptions& opt) {
  double wall = 0.0;
  long long samples = 0;
  for (auto _ : state) {
    const SweepSummary s = run_sweep(c, opt);
    wall += s.wall_time_s;
    samples += s.run_now;
  }
  std::filesystem::remove(opt.output);
  state.counters["samples_per_s"] = wall > 0.0 ? static_cast<double>(samples) / wall : 0.0;
}

// A campaign on `threads` threads: cases/mc_robustness.toml cut to 8 samples
// of 5 s (both models); reports samples per second.
void BM_Sweep(benchmark::State& state) {
  Campaign c = read_campaign(testing::source_path("cases/mc_robustness.toml"), 8);
  c.case_set.push_back("simulation.t_end=5");
  SweepOptions opt;
  opt.force = true;  // a checkpoint left by an interrupted benchmark is discarded
  opt.threads = static_cast<int>(state.range(0));
  opt.output = (std::filesystem::temp_directory_path() / ("tethersim_bench_sweep_" + std::to_string(opt.threads) + ".h5")).string();
  time_sweep(state, c, opt);
}
BENCHMARK(BM_Sweep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

// The campaign machinery of one sample without its runs: the draw, and per
// arm (cases/mc_robustness.toml: both models) its overrides applied to the
// base case, the case validated, and (first argument 1) the plant built
// (check_start). Second argument: 0 parses the base case's text for every
// arm; 1 applies the overrides as text to the table parsed once; 2 sets the
// draw's typed values on the arm's base case read once (sample_case, what
// the sweep does). The goal is 1 ms a sample.
void BM_SampleOverhead(benchmark::State& state) {
  const Campaign c = read_campaign(testing::source_path("cases/mc_robustness.toml"), 1000);
  long long i = 0;
  for (auto _ : state) {
    for (const Arm& arm : c.arms) {
      const Case k = state.range(1) == 2   ? sample_case(c, i, arm, false)
                     : state.range(1) == 1 ? c.parsed_case->with(sample_overrides(c, i, arm))
                                           : parse_case(c.case_text, c.case_path, sample_overrides(c, i, arm));
      if (state.range(0)) check_start(k);
      benchmark::DoNotOptimize(k.model.target.mass);
    }
    i = (i + 1) % c.total_samples();
  }
}
BENCHMARK(BM_SampleOverhead)
    ->Args({0, 0})
    ->Args({0, 1})
    ->Args({0, 2})
    ->Args({1, 1})
    ->Args({1, 2})
    ->Unit(benchmark::kMicrosecond);

// A fixed slice of bench/mc_realistic.toml (the realistic campaign with 50
// lumped segments): samples 0 and 1, both models, on 2 threads.
void BM_SweepRealistic(benchmark::State& state) {
  const Campaign c = read_campaign(testing::source_path("bench/mc_realistic.toml"));
  SweepOptions opt;
  opt.force = true;
  opt.threads = 2;
  opt.range_begin = 0;
  opt.range_end = 2;
  opt.output = (std::filesystem::temp_directory_path() / "tethersim_bench_realistic.h5").string();
  time_sweep(state, c, opt);
}
BENCHMARK(BM_SweepRealistic)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

// One residual and one Jacobian evaluation for N segments: cost per step is O(N).
void BM_Jacobian(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const Case c = testing::table1_case({"tether.segments=" + std::to_string(N), "drum.brake=false"});
  const Plant p(c.model);
  std::vector<double> y, yp, F(static_cast<size_t>(p.size())), J(static_cast<size_t>(p.pattern().nnz()));
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  for (auto& m : ds.segment) m = SegmentMode::Taut;
  for (auto _ : state) {
    p.residual(0.0, y.data(), yp.data(), ds, F.data());
    p.jacobian(0.0, 100.0, y.data(), yp.data(), ds, J.data());
    benchmark::DoNotOptimize(J.data());
  }
  state.SetComplexityN(N);
}
BENCHMARK(BM_Jacobian)->Arg(1)->Arg(10)->Arg(100)->Arg(1000)->Complexity(benchmark::oN);

// One residual evaluation for N segments.
void BM_Residual(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const Case c = testing::table1_case({"tether.segments=" + std::to_string(N), "drum.brake=false"});
  const Plant p(c.model);
  std::vector<double> y, yp, F(static_cast<size_t>(p.size()));
  DiscreteState ds;
  p.initial_state(y, yp, ds);
  for (auto& m : ds.segment) m = SegmentMode::Taut;
  for (auto _ : state) {
    p.residual(0.0, y.data(), yp.data(), ds, F.data());
    benchmark::DoNotOptimize(F.data());
  }
  state.SetComplexityN(N);
}
BENCHMARK(BM_Residual)->Arg(1)->Arg(10)->Arg(100)->Arg(1000)->Complexity(benchmark::oN);

// Runs the tethersim program with `args` and returns its stdout (stderr
// discarded); throws unless it exits 0.
std::string spawn_tethersim(const std::vector<std::string>& args) {
  std::vector<char*> argv{const_cast<char*>(TETHERSIM_BINARY)};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  int out[2];
  if (::pipe(out) != 0) throw std::runtime_error("pipe failed");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, out[1], 1);
  posix_spawn_file_actions_addclose(&fa, out[0]);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int err = posix_spawn(&pid, TETHERSIM_BINARY, &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(out[1]);
  std::string text;
  char buf[4096];
  for (ssize_t n; err == 0 && (n = ::read(out[0], buf, sizeof buf)) > 0;) text.append(buf, static_cast<size_t>(n));
  ::close(out[0]);
  int status = 0;
  if (err != 0 || ::waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(std::string("tethersim ") + args.front() + " failed");
  return text;
}

// The whole process as a user waits for it: `tethersim check` on the Fig. 4
// case (Arg 0: start-up, reading and checking a case), and `tethersim run -o`
// on the lumped release, N = 100 (Arg 1), with the run's own solver wall time
// (its JSON wall_time_s) as solver_ms and the process over it as vs_solver.
void BM_Process(benchmark::State& state) {
  const bool run = state.range(0) == 1;
  const std::string out =
      (std::filesystem::temp_directory_path() / ("tethersim_bench_process_" + std::to_string(::getpid()) + ".h5"))
          .string();
  const std::vector<std::string> args =
      run ? std::vector<std::string>{"run", testing::source_path("cases/bench_lumped_release.toml"), "-o", out,
                                     "--json"}
          : std::vector<std::string>{"check", testing::source_path("cases/paper_closed_loop.toml")};
  double solver = 0.0, process = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::string text = spawn_tethersim(args);
    process += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (run) solver += nlohmann::json::parse(text).at("wall_time_s").get<double>();
  }
  std::filesystem::remove(out);
  if (run && solver > 0.0) {
    const double n = static_cast<double>(state.iterations());
    state.counters["solver_ms"] = 1e3 * solver / n;
    state.counters["vs_solver"] = process / solver;
  }
}
BENCHMARK(BM_Process)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace tethersim

BENCHMARK_MAIN();
