// tethersim rerun: any sample of a campaign file run again reproduces its
// row bit for bit, whatever its status; its exported case runs alone to the
// same metrics.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

#include "io/hdf5_io.hpp"
#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/campaign/rerun.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {
namespace {

namespace fs = std::filesystem;

fs::path work_dir() { return testing::scratch_dir("rerun"); }

// The open loop (a slack at 1.7 s: every run that ends is lost), a target
// mass that is sometimes negative (an invalid draw) and a step budget that
// is sometimes 100 (a run that fails, deterministically).
constexpr const char* kBody = R"(samples = 16
seed = 3
models = ["single_spring", "lumped"]
lumped_segments = 4
set = ["simulation.t_end=3"]
[[dispersion]]
key = "target.mass"
distribution = "normal"
mean = 100.0
std = 80.0
[[dispersion]]
key = "simulation.max_steps"
distribution = "choice"
values = [100, 5000000]
)";

TEST(Rerun, EverySampleOfEveryStatusIsReproducedBitForBit) {
  const fs::path toml = work_dir() / "c.toml";
  std::ofstream(toml) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n" << kBody;
  const std::string out = (work_dir() / "c.h5").string();
  SweepOptions o;
  o.output = out;
  o.threads = 2;
  const SweepSummary s = run_sweep(read_campaign(toml.string()), o);
  // The campaign has all three: lost runs, failed runs, invalid draws.
  for (Outcome k : {Outcome::SlackAfterCapture, Outcome::Failed, Outcome::InvalidDraw})
    EXPECT_GT(s.counts[0][static_cast<size_t>(k)], 0) << outcome_name(k);
  for (const std::string arm : {"single_spring", "lumped"})
    for (long long i = 0; i < 16; ++i) {
      const Rerun r = rerun_sample(out, i, arm);
      EXPECT_TRUE(r.same_version);
      EXPECT_TRUE(r.differences.empty()) << arm << " sample " << i << ": " << r.differences.front();
      EXPECT_EQ(r.again.outcome, r.recorded.outcome);
      if (r.again.status != RunStatus::Ok) continue;
      // The exported case alone gives the same metrics.
      const Case k = parse_case(r.kase.toml, "exported.toml");
      const RunResult alone = simulate(k);
      for (size_t q = 0; q < metric_fields().size(); ++q) {
        const double a = metric_fields()[q].get(alone), b = r.again.metrics[q];
        EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << arm << " sample " << i << " " << metric_fields()[q].name;
      }
    }
  // A sample or an arm the file does not have, and a file that is no campaign file.
  EXPECT_THROW(rerun_sample(out, 16, ""), InputError);
  EXPECT_THROW(rerun_sample(out, 0, "paper.lumped"), InputError);
  EXPECT_THROW(rerun_sample(toml.string(), 0, ""), InputError);
}

TEST(Rerun, ARowThatDoesNotMatchIsSaidWithWhatDiffers) {
  const fs::path toml = work_dir() / "d.toml";
  std::ofstream(toml) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n"
                      << "samples = 2\nmodels = [\"single_spring\"]\nset = [\"simulation.t_end=2\"]\n";
  const std::string out = (work_dir() / "d.h5").string();
  SweepOptions o;
  o.output = out;
  run_sweep(read_campaign(toml.string()), o);
  {  // An edited row: its peak tension changed.
    h5::Handle f(H5Fopen(out.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose, "open");
    h5::Handle d(H5Dopen2(f.get(), "samples/single_spring/peak_tension_N", H5P_DEFAULT), H5Dclose, "open");
    const double v[2] = {1.0, 2.0};
    H5Dwrite(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v);
  }
  const Rerun r = rerun_sample(out, 1, "");
  ASSERT_EQ(r.differences.size(), 1u);
  EXPECT_NE(r.differences[0].find("peak_tension_N"), std::string::npos) << r.differences[0];
}

}  // namespace
}  // namespace tethersim
