// Whole-run and per-evaluation benchmarks. Run:
//   build/bench/tethersim_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
// and quote medians. IDA's counters are reported beside each run.
#include <benchmark/benchmark.h>

#include "support/test_cases.hpp"
#include "tethersim/case_reader.hpp"
#include "tethersim/plant.hpp"
#include "tethersim/simulation.hpp"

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
  run_case(state, read_case(testing::source_path("cases/bench_lumped_release.toml"),
                            {"tether.segments=" + std::to_string(N), "simulation.t_end=" + std::to_string(t_end)}));
}
// Args: N, t_end [ms]. 3 s is the case (every segment goes slack near
// 0.87 s, one event each); 0.8 s stops before, with the tether taut throughout.
BENCHMARK(BM_LumpedRelease)
    ->Args({100, 3000})
    ->Args({400, 3000})
    ->Args({100, 800})
    ->Args({400, 800})
    ->Unit(benchmark::kMillisecond);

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
BENCHMARK(BM_Jacobian)->RangeMultiplier(4)->Range(16, 1024)->Complexity(benchmark::oN);

}  // namespace
}  // namespace tethersim

BENCHMARK_MAIN();
