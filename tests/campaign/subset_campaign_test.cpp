// Campaigns of method "subset" on the undamped braked spring, whose loss
// has a closed form: the peak tension is |v0| sqrt(k mu) exactly (the
// drum held by its brake, no damping), so with v0 ~ N(-2, 0.2) m/s and the
// fracture tension S, rupture is v0 <= -S / sqrt(k mu) and
// P(loss) = Phi((2 - S / sqrt(k mu)) / 0.2).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "io/hdf5_io.hpp"
#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/analysis/statistics.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

namespace fs = std::filesystem;

fs::path work_dir() { return testing::scratch_dir("subset_campaign"); }

/// sqrt(k mu) of the shipped open-loop case: the peak per m/s of closing speed [N/(m/s)].
double peak_per_speed() {
  const Case base = parse_case(read_input_file(testing::source_path("cases/paper_open_loop.toml"), "case"),
                               testing::source_path("cases/paper_open_loop.toml"));
  const double m1 = base.model.platform.mass, m2 = base.model.target.mass;
  return std::sqrt(base.model.tether.EA() / base.model.tether.deployed_length * m1 * m2 / (m1 + m2));
}

/// A braked-spring campaign whose loss (rupture) has probability Phi(-beta).
std::string braked_campaign(const std::string& name, double beta, const std::string& method_lines, int seed = 11) {
  const double fracture = peak_per_speed() * (2.0 + 0.2 * beta);
  const fs::path p = work_dir() / name;
  std::ofstream(p) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n"
                   << method_lines << "seed = " << seed << R"(
models = ["single_spring"]
loss = ["rupture"]
set = ["tether.damping=0", "simulation.t_end=1.5", "controller.enabled=false", "drum.brake=true",
       "tether.fracture_tension=)" << number_text(fracture) << R"("]
[[dispersion]]
key = "target.velocity[0]"
distribution = "normal"
mean = -2.0
std = 0.2
[[dispersion]]
key = "drum.viscous_friction"
distribution = "uniform"
min = 6.2e-5
max = 11.6e-5
)";
  return p.string();
}

SweepOptions options(const std::string& out) {
  SweepOptions o;
  o.output = out;
  o.threads = 2;
  return o;
}

double attr(hid_t f, const std::string& obj, const char* name) {
  double v = 0.0;
  h5::Handle a(H5Aopen_by_name(f, obj.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose, name);
  H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v);
  return v;
}

// The issue's check on a tethersim case: P ~ 1e-2, where plain Monte Carlo
// is feasible too. Both hold the closed form in their 95 % intervals and
// agree within the two intervals' combined width.
TEST(CampaignSubset, AgreesWithPlainMonteCarloAndTheClosedFormAtOnePercent) {
  const double beta = 2.3263478740408408;  // Phi(-beta) = 0.01
  const double p = normal_cdf(-beta);
  const Campaign sus = read_campaign(braked_campaign("sus1.toml", beta, "samples = 500\nmethod = \"subset\"\n"));
  const SweepSummary s = run_sweep(sus, options((work_dir() / "sus1.h5").string()));
  ASSERT_EQ(s.rare.size(), 1u);
  const SubsetResult& r = s.rare[0];
  const Campaign mc = read_campaign(braked_campaign("mc1.toml", beta, "samples = 4000\n"));
  const SweepSummary m = run_sweep(mc, options((work_dir() / "mc1.h5").string()));
  const Interval w = loss_of(m.counts[0], mc.loss);
  std::printf("P = %.4g: subset %.4g [%.4g, %.4g] c.o.v. %.3f in %lld runs; plain %.4g [%.4g, %.4g] in 4000\n", p,
              r.probability, r.lo, r.hi, r.cov, r.evaluations, w.p, w.lo, w.hi);
  EXPECT_TRUE(r.reached);
  EXPECT_LE(r.lo, p);
  EXPECT_GE(r.hi, p);
  EXPECT_LE(w.lo, p);
  EXPECT_GE(w.hi, p);
  EXPECT_LE(std::abs(r.probability - w.p), std::hypot(r.hi - r.lo, w.hi - w.lo) / 2.0);
  EXPECT_LT(r.evaluations, 1000);  // two levels of 500, the second's seeds run already
}

// At P = Phi(-3.5) = 2.33e-4, 4000 plain samples would see about one loss;
// four levels of 500 (about 1850 runs) hold the closed form in their own
// 95 % interval in at least 8 of 10 seeds (the issue's 90 % coverage, less
// the binomial spread of ten: 9 of seeds 1-10 are measured), and every point
// lost is a run whose peak reached the fracture tension.
TEST(CampaignSubset, EstimatesATenThousandthFromAFewThousandRuns) {
  const double beta = 3.5, p = normal_cdf(-beta);
  int covered = 0;
  for (int seed = 1; seed <= 10; ++seed) {
    const Campaign c = read_campaign(braked_campaign("sus35.toml", beta, "samples = 500\nmethod = \"subset\"\n", seed));
    const std::string out = (work_dir() / ("sus35_" + std::to_string(seed) + ".h5")).string();
    const SweepSummary s = run_sweep(c, options(out));
    const SubsetResult& r = s.rare[0];
    std::printf("P = %.4g, seed %d: subset %.4g [%.4g, %.4g] c.o.v. %.3f, %zu levels, %lld runs\n", p, seed,
                r.probability, r.lo, r.hi, r.cov, r.levels.size(), r.evaluations);
    covered += r.lo <= p && p <= r.hi;
    EXPECT_LT(r.cov, 0.5);
    EXPECT_LT(r.evaluations, 2000);
    if (seed > 1) continue;
    h5::Handle f = h5::open_read(out);
    EXPECT_EQ(attr(f.get(), "statistics/rare/single_spring", "probability"), r.probability);
    const std::vector<long long> lost = h5::read_ints(f.get(), "rare/single_spring/lost");
    const std::vector<double> g = h5::read_doubles(f.get(), "rare/single_spring/performance");
    const std::vector<double> v0 = h5::read_doubles(f.get(), "rare/single_spring/inputs/target.velocity[0]");
    const std::vector<double> u = h5::read_doubles(f.get(), "rare/single_spring/u");
    const double v_star = -(2.0 + 0.2 * beta);
    for (size_t k = 0; k < lost.size(); ++k) {
      EXPECT_EQ(lost[k] == 1, g[k] <= 0.0) << k;
      // The input is the point through the normal's quantile: v0 = -2 + 0.2 u.
      EXPECT_NEAR(v0[k], -2.0 + 0.2 * u[2 * k], 1e-14) << k;
      // Lost exactly beyond the closed form's speed (the peak to 1e-5 of
      // |v0| sqrt(k mu): the solver's tolerance; the grid campaign's bound).
      if (std::abs(v0[k] - v_star) > 1e-4) EXPECT_EQ(lost[k] == 1, v0[k] < v_star) << k << " v0 " << v0[k];
    }
    // The thresholds step down to 0 (the loss), level by level.
    const std::vector<double> b = h5::read_doubles(f.get(), "statistics/rare/single_spring/threshold");
    ASSERT_EQ(b.size(), r.levels.size());
    for (size_t j = 1; j < b.size(); ++j) EXPECT_LT(b[j], b[j - 1]);
    EXPECT_EQ(b.back(), 0.0);
  }
  EXPECT_GE(covered, 8);
}

TEST(CampaignSubset, AnInterruptedSimulationResumesToTheSameResult) {
  const double beta = 3.0;
  const Campaign c = read_campaign(braked_campaign("resume.toml", beta, "samples = 200\nmethod = \"subset\"\n"));
  const SweepSummary whole = run_sweep(c, options((work_dir() / "whole.h5").string()));
  // Interrupted after 300 runs (in the second level), then resumed.
  const std::string out = (work_dir() / "resumed.h5").string();
  fs::remove(out + ".partial");
  std::atomic<bool> cancel{false};
  SweepOptions o = options(out);
  o.cancel = &cancel;
  o.progress = [&](long long done, long long, long long, double) {
    if (done >= 300) cancel = true;
  };
  const SweepSummary cut = run_sweep(c, o);
  EXPECT_TRUE(cut.interrupted);
  EXPECT_TRUE(fs::exists(out + ".partial"));
  EXPECT_FALSE(fs::exists(out));
  cancel = false;
  o.progress = nullptr;
  o.resume = true;
  const SweepSummary rest = run_sweep(c, o);
  ASSERT_FALSE(rest.interrupted);
  EXPECT_EQ(rest.rare[0].probability, whole.rare[0].probability);
  EXPECT_EQ(rest.rare[0].cov, whole.rare[0].cov);
  EXPECT_EQ(rest.run_now + cut.run_now, whole.run_now);
  EXPECT_FALSE(fs::exists(out + ".partial"));
  h5::Handle a = h5::open_read((work_dir() / "whole.h5").string()), b = h5::open_read(out);
  EXPECT_EQ(h5::read_doubles(a.get(), "rare/single_spring/peak_tension_N"),
            h5::read_doubles(b.get(), "rare/single_spring/peak_tension_N"));
}

TEST(CampaignSubset, ACampaignTheMethodCannotRunIsRefused) {
  auto refused = [](const std::string& lines, const std::string& what) {
    try {
      read_campaign(braked_campaign("bad.toml", 3.0, lines));
      ADD_FAILURE() << "accepted:\n" << lines;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  refused("samples = 105\nmethod = \"subset\"\n", "campaign.samples");  // 10.5 seeds
  refused("samples = 100\nmethod = \"subset\"\nlevel_probability = 0.3\n", "campaign.level_probability");
  refused("samples = 100\nmethod = \"subset\"\nmax_levels = 0\n", "campaign.max_levels");
  refused("samples = 100\nlevel_probability = 0.1\n", "applies to method = \"subset\" only");
  const Campaign c = read_campaign(braked_campaign("range.toml", 3.0, "samples = 100\nmethod = \"subset\"\n"));
  SweepOptions o = options((work_dir() / "range.h5").string());
  o.range_begin = 0;
  o.range_end = 50;
  EXPECT_THROW(run_sweep(c, o), InputError);
}

}  // namespace
}  // namespace tethersim
