// The worst-case search (tethersim worst): on an undamped braked spring,
// whose worst corner is known in closed form, and on a damped one whose
// least peak is interior (the Kelvin impact's optimal damping), against
// the closed form and an exhaustive grid.
#include "tethersim/campaign/worst.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

fs::path work_dir() { return testing::scratch_dir("worst"); }

/// A campaign on the shipped closed-loop case with the drum braked and the controller off.
Campaign braked(const std::string& name, const std::string& body, const std::string& set = "") {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_closed_loop.toml") << "\"\n"
                   << "models = [\"single_spring\"]\nset = [\"simulation.t_end=1.5\", \"simulation.rtol=1e-10\", "
                      "\"simulation.atol=1e-11\", \"simulation.output_dt=0.001\", \"controller.enabled=false\", "
                      "\"drum.brake=true\""
                   << set << "]\n"
                   << body;
  return read_campaign(p.string());
}

/// sqrt(k mu) of the base case with target mass m2 [N s/m].
double impedance(const Campaign& c, double m2) {
  const Case base = parse_case(c.case_text, c.case_path, c.case_set);
  const double m1 = base.model.platform.mass;
  const double k = base.model.tether.EA() / base.model.tether.deployed_length;
  return std::sqrt(k * m1 * m2 / (m1 + m2));
}

/// The closing speed's dispersion every campaign here has [m/s].
const std::string kClosingSpeed = R"([[dispersion]]
key = "target.velocity[0]"
distribution = "uniform"
min = -2.5
max = -1.5
)";

// The peak of the sampled spring is the closed form to 1e-5 (the grid
// campaign test's tolerance: sampled at the solver's steps and 1 ms outputs).
constexpr double kPeakRel = 1e-5;

TEST(Worst, AnUndampedSpringsWorstPeakIsItsFastestHeaviestCorner) {
  // Peak = |v0| sqrt(k m1 m2/(m1 + m2)): largest at v0 = -2.5 m/s, m2 = 120 kg.
  const Campaign c = braked("corner.toml", kClosingSpeed + R"([[dispersion]]
key = "target.mass"
distribution = "truncated_normal"
mean = 100.0
std = 30.0
min = 80.0
max = 120.0
)",
                            ", \"tether.damping=0\"");
  WorstOptions o;
  o.metric = "peak_tension_N";
  o.max_evaluations = 40;
  o.threads = 2;
  const WorstResult r = find_worst(c, o);
  EXPECT_EQ(r.corners, 4);
  EXPECT_EQ(r.inputs[0].value, -2.5);
  EXPECT_EQ(r.inputs[1].value, 120.0);
  EXPECT_NEAR(r.value, 2.5 * impedance(c, 120.0), kPeakRel * r.value);
  // No run of the local search beats the corner (the peak is monotone in both).
  for (const WorstEvaluation& e : r.history) EXPECT_LE(e.value, r.value);
  // The worst case's text is a case that gives the same run.
  const RunResult again = simulate(parse_case(r.worst_case.toml, "worst.toml"));
  EXPECT_EQ(again.metrics.peak_tension_N, r.value);
}

TEST(Worst, ADampedSpringsLeastPeakIsInteriorAndTheSearchFindsTheExhaustiveGridsBest) {
  // A Kelvin impact: F = k x + c x' after hitting at speed v peaks at
  // v sqrt(k mu) g(zeta), zeta = c/(2 sqrt(k mu)), least near zeta = 0.26
  // (high damping adds c v at once, low damping lets the spring ring up).
  // So the least peak over c in [10, 300] N s/m and v0 in [-2.5, -1.5] m/s
  // is interior in c and at the slow corner in v0.
  const std::string body = R"([[dispersion]]
key = "tether.damping"
distribution = "uniform"
min = 10.0
max = 300.0
)" + kClosingSpeed;
  const Campaign c = braked("interior.toml", body);
  WorstOptions o;
  o.metric = "peak_tension_N";
  o.minimize = true;
  o.max_evaluations = 60;
  o.xtol = 1e-4;
  const WorstResult r = find_worst(c, o);
  EXPECT_EQ(r.inputs[1].value, -1.5);
  const double c_found = r.inputs[0].value;
  EXPECT_GT(c_found, 10.0);
  EXPECT_LT(c_found, 300.0);
  // The closed form: g(zeta) = max over t of x/x_scale + 2 zeta x'/v (omega = 1), by brute force in time and zeta.
  const double z_imp = impedance(c, c.parsed_case->with(c.case_set).model.target.mass);
  auto g = [](double zeta) {
    const double wd = std::sqrt(1.0 - zeta * zeta);
    double best = 0.0;
    for (int i = 0; i <= 40000; ++i) {
      const double t = 1e-4 * i;
      const double e = std::exp(-zeta * t), x = e * std::sin(wd * t) / wd;
      const double xd = e * (std::cos(wd * t) - zeta * std::sin(wd * t) / wd);
      best = std::max(best, x + 2.0 * zeta * xd);
    }
    return best;
  };
  // Golden-section search on zeta in [0.1, 0.45] (g is unimodal there) to 1e-7.
  double a = 0.10, b = 0.45;
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  while (b - a > 1e-7) {
    const double x1 = b - phi * (b - a), x2 = a + phi * (b - a);
    (g(x1) < g(x2) ? b : a) = g(x1) < g(x2) ? x2 : x1;
  }
  const double zeta_min = 0.5 * (a + b), g_min = g(zeta_min);
  std::printf("least peak %.6g N at c = %.5g N s/m; closed form %.6g N at c = %.5g N s/m\n", r.value, c_found,
              1.5 * z_imp * g_min, 2.0 * zeta_min * z_imp);
  EXPECT_NEAR(r.value, 1.5 * z_imp * g_min, 1e-4 * r.value);
  // The optimum is flat (quadratic): a 1e-4 value tolerance places c to ~1 %.
  EXPECT_NEAR(c_found, 2.0 * zeta_min * z_imp, 0.03 * c_found);
  // The exhaustive grid over the same box: the search is at least as good as
  // every grid point, and within the grid's resolution of its best.
  const Campaign grid = braked("interior_grid.toml", R"([[grid]]
key = "tether.damping"
linspace = [10.0, 300.0, 30]
[[grid]]
key = "target.velocity[0]"
linspace = [-2.5, -1.5, 3]
)");
  double grid_best = INFINITY, grid_c = 0.0;
  for (long long i = 0; i < grid.total_samples(); ++i) {
    const SampleResult s = run_sample(grid, i, grid.arms[0], nullptr);
    ASSERT_EQ(s.status, RunStatus::Ok) << s.message;
    if (s.metrics[0] < grid_best) grid_best = s.metrics[0], grid_c = draw_sample(grid, i).inputs[0];
  }
  EXPECT_LE(r.value, grid_best * (1.0 + 1e-12));
  EXPECT_NEAR(c_found, grid_c, 10.0);  // the grid's spacing, 290/29 N s/m
}

TEST(Worst, BadRequestsAreInputErrors) {
  const Campaign c = braked("bad.toml", R"([[dispersion]]
key = "target.mass"
distribution = "normal"
mean = 100.0
std = 5.0
)");
  WorstOptions o;
  o.metric = "peak_tension";
  EXPECT_THROW(find_worst(c, o), InputError);
  o.metric = "peak_tension_N";
  o.arm = "lumped";
  EXPECT_THROW(find_worst(c, o), InputError);
  o.arm.clear();
  o.max_evaluations = 1;  // 2 corners
  EXPECT_THROW(find_worst(c, o), InputError);
  const Campaign none = braked("none.toml", "");
  o.max_evaluations = 10;
  EXPECT_THROW(find_worst(none, o), InputError);
  // Normal bounds at mean -+ sigmas std.
  o.sigmas = 2.0;
  const WorstResult r = find_worst(c, o);
  EXPECT_EQ(r.inputs[0].lo, 90.0);
  EXPECT_EQ(r.inputs[0].hi, 110.0);
}

TEST(Worst, TheCommandWritesTheWorstCaseAndItsRunFile) {
  const fs::path p = work_dir() / "cli_worst.toml";
  std::ofstream(p) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_closed_loop.toml") << "\"\n"
                   << R"(models = ["single_spring"]
set = ["simulation.t_end=1", "drum.brake=true", "controller.enabled=false"]
)" << kClosingSpeed;
  const fs::path case_out = work_dir() / "w.toml", run_out = work_dir() / "w.h5";
  const testing::CliResult r = testing::run_cli("worst " + p.string() + " --metric peak_tension_target_N --json -o " +
                                                    run_out.string() + " --case-output " + case_out.string(),
                                                work_dir());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["inputs"]["target.velocity[0]"]["value"], -2.5);
  EXPECT_TRUE(fs::exists(run_out));
  // The case file runs to the same metric.
  const RunResult again = simulate(read_case(case_out.string()));
  EXPECT_EQ(again.metrics.peak_tension_target_N, j["value"].get<double>());
  // A metric that is not one is exit 2 naming the known ones.
  const testing::CliResult bad = testing::run_cli("worst " + p.string() + " --metric peak", work_dir());
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("peak_tension_target_N"), std::string::npos) << bad.err;
}

}  // namespace
}  // namespace tethersim
