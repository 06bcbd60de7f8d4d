// tethersim rerun: any sample of a campaign file run again reproduces its
// row bit for bit, whatever its status; its exported case runs alone to the
// same metrics.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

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

namespace tethersim {
namespace {

/// The names in an HDF5 group.
std::vector<std::string> names_in(hid_t g) {
  H5G_info_t info{};
  H5Gget_info(g, &info);
  std::vector<std::string> out;
  for (hsize_t k = 0; k < info.nlinks; ++k) {
    char name[256] = {};
    H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, k, name, sizeof name, H5P_DEFAULT);
    out.push_back(name);
  }
  return out;
}

/// The "sample/arm" names under /runs of a campaign file.
std::set<std::string> kept_runs(const std::string& path) {
  std::set<std::string> out;
  h5::Handle f = h5::open_read(path);
  h5::Handle runs(H5Gopen2(f.get(), "runs", H5P_DEFAULT), H5Gclose, "runs");
  for (const std::string& i : names_in(runs.get())) {
    h5::Handle s(H5Gopen2(runs.get(), i.c_str(), H5P_DEFAULT), H5Gclose, i);
    for (const std::string& arm : names_in(s.get())) out.insert(i + "/" + arm);
  }
  return out;
}

// keep = [...]: the first samples, every lost run on the arm that lost it,
// each arm's largest peaks; nothing else; a bound that drops runs says so.
TEST(Keep, ARetentionPolicyKeepsWhatItSelectsAndABoundSaysWhatItDropped) {
  const fs::path toml = work_dir() / "keep.toml";
  const std::string keep = "keep = [\"first:1\", \"lost\", \"worst:peak_tension_N:2\"]\n";
  std::ofstream(toml) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n"
                      << keep << kBody;
  const Campaign c = read_campaign(toml.string());
  ASSERT_EQ(c.keep.size(), 3u);
  EXPECT_EQ(c.keep_runs, 1);
  const std::string out = (work_dir() / "keep.h5").string();
  SweepOptions o;
  o.output = out;
  o.threads = 2;
  run_sweep(c, o);
  // What the rules select, from the file's own rows.
  std::set<std::string> expected;
  h5::Handle f = h5::open_read(out);
  for (const std::string arm : {"single_spring", "lumped"}) {
    const std::vector<long long> status = h5::read_ints(f.get(), "samples/" + arm + "/status");
    const std::vector<long long> outcome = h5::read_ints(f.get(), "samples/" + arm + "/outcome");
    const std::vector<double> peak = h5::read_doubles(f.get(), "samples/" + arm + "/peak_tension_N");
    std::vector<std::pair<double, long long>> ok;
    for (size_t i = 0; i < status.size(); ++i) {
      if (status[i] != 0) continue;
      if (i == 0 || c.loss.lost(static_cast<Outcome>(outcome[i]))) expected.insert(std::to_string(i) + "/" + arm);
      ok.push_back({peak[i], -static_cast<long long>(i)});
    }
    std::sort(ok.rbegin(), ok.rend());
    for (size_t k = 0; k < 2 && k < ok.size(); ++k) expected.insert(std::to_string(-ok[k].second) + "/" + arm);
  }
  EXPECT_GT(expected.size(), 4u);
  EXPECT_EQ(kept_runs(out), expected);
  // keep_runs and keep together, an unknown rule, outcome and metric are refused.
  for (const auto& [line, what] : std::vector<std::pair<std::string, std::string>>{
           {"keep_runs = 2\nkeep = [\"lost\"]\n", "not both"},
           {"keep = [\"last:3\"]\n", "campaign.keep[0]"},
           {"keep = [\"outcome:crash\"]\n", "unknown outcome"},
           {"keep = [\"worst:peak:3\"]\n", "unknown metric"},
           {"keep = [\"first:0\"]\n", "count"},
           {"keep_limit_mb = 0\n", "campaign.keep_limit_mb"}}) {
    std::ofstream(toml) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n"
                        << line << kBody;
    try {
      read_campaign(toml.string());
      ADD_FAILURE() << line;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }
  // A bound of 0.05 MiB: the first runs fill it, the rest are dropped and said.
  std::ofstream(toml) << "[campaign]\ncase = \"" << testing::source_path("cases/paper_open_loop.toml") << "\"\n"
                      << keep << "keep_limit_mb = 0.05\n" << kBody;
  const std::string small = (work_dir() / "small.h5").string();
  o.output = small;
  run_sweep(read_campaign(toml.string()), o);
  EXPECT_LT(kept_runs(small).size(), expected.size());
  h5::Handle g = h5::open_read(small);
  EXPECT_NE(h5::read_string_attribute(g.get(), "runs", "missing").find("keep_limit_mb = 0.05 MiB reached"),
            std::string::npos);
}

}  // namespace
}  // namespace tethersim
