// The command line as a user meets it: exit codes, JSON on stdout only,
// nothing left at the output path when a run fails.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"

namespace fs = std::filesystem;

namespace {

using tethersim::testing::CliResult;
using tethersim::testing::slurp;

fs::path work_dir() { return tethersim::testing::scratch_dir("cli"); }

CliResult cli(const std::string& args) { return tethersim::testing::run_cli(args, work_dir()); }

const std::string kOpenLoop = tethersim::testing::source_path("cases/paper_open_loop.toml");

TEST(Cli, RunJsonPrintsOneObjectWithSpecKeys) {
  const CliResult r = cli("run " + kOpenLoop + " --set simulation.t_end=3 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);  // throws if stdout holds anything else
  for (const char* k : {"peak_tension_N", "t_peak_tension_s", "first_slack_s", "min_tension_after_first_peak_N",
                        "collision", "collision_time_s", "rupture", "final_delta_v_mps",
                        "final_target_velocity_mps", "deployed_length_final_m", "max_motor_voltage_V",
                        "max_motor_current_A", "segments", "wall_time_s", "solver"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"steps", "residual_evals", "jacobian_evals", "nonlinear_iters", "error_test_fails"})
    EXPECT_TRUE(j["solver"].contains(k)) << k;
  EXPECT_FALSE(r.err.empty());  // the human summary goes to stderr
}

TEST(Cli, CollisionIsAResultNotAFailure) {
  const CliResult r = cli("run " + kOpenLoop + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(nlohmann::json::parse(r.out)["collision"].get<bool>());
}

TEST(Cli, BadInputExitsTwoNamingTheKey) {
  CliResult r = cli("run " + kOpenLoop + " --set tether.segments=0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("tether.segments"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
  r = cli("check /nonexistent.toml");
  EXPECT_EQ(r.code, 2);
  r = cli("run " + kOpenLoop + " --bogus-flag");
  EXPECT_EQ(r.code, 2);
  r = cli("frobnicate");
  EXPECT_EQ(r.code, 2);
  r = cli("run " + kOpenLoop + " -o ''");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("-o"), std::string::npos) << r.err;
  r = cli("run /dev/null");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
  r = cli("run " + kOpenLoop + " -o /nonexistent-dir/out.h5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/nonexistent-dir"), std::string::npos);
}

TEST(Cli, InterruptedRunLeavesNoFileAndExitsOne) {
  const fs::path out = work_dir() / "interrupted.h5";
  fs::remove(out);
  // A long run, stopped by SIGTERM after it started.
  const std::string cmd = "( " + std::string(TETHERSIM_BINARY) + " run " +
                          tethersim::testing::source_path("cases/paper_closed_loop.toml") +
                          " --set controller.sample_rate_hz=200 --set simulation.t_end=1e4 --set simulation.output_dt=1 -o " +
                          out.string() + " 2>/dev/null & pid=$!; sleep 1; kill -TERM $pid; wait $pid; echo $? )";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[64] = {0};
  ASSERT_NE(std::fgets(buf, sizeof buf, p), nullptr);
  ::pclose(p);
  EXPECT_EQ(std::atoi(buf), 1);
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(work_dir()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(Cli, CheckValidatesWithoutRunning) {
  const CliResult r = cli("check " + kOpenLoop);
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST(Cli, FailedRunExitsOneAndLeavesExistingOutputUntouched) {
  const fs::path out = work_dir() / "keep.h5";
  { std::ofstream(out) << "previous contents"; }
  const CliResult r = cli("run " + kOpenLoop + " --set simulation.max_steps=100 -o " + out.string());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("max_steps"), std::string::npos) << r.err;
  // A solver failure says where: simulated time, last step and IDA's counters.
  for (const char* what : {"at t = ", "last step", "steps", "residual evaluations", "error-test failures"})
    EXPECT_NE(r.err.find(what), std::string::npos) << what << " in: " << r.err;
  EXPECT_EQ(slurp(out), "previous contents");
  for (const auto& e : fs::directory_iterator(work_dir()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
}

TEST(Cli, RunWritesTheFileWhenAsked) {
  const fs::path out = work_dir() / "run.h5";
  fs::remove(out);
  const CliResult r = cli("run " + kOpenLoop + " --set simulation.t_end=2 -o " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out));
}

}  // namespace

namespace {

TEST(Cli, LinearizeJsonAndBodeFile) {
  const fs::path out = work_dir() / "bode.h5";
  fs::remove(out);
  const CliResult r = cli("linearize " + tethersim::testing::source_path("cases/paper_closed_loop.toml") +
                          " --json -o " + out.string());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["controllability_rank"].get<int>(), 4);
  EXPECT_EQ(j["observability_rank"].get<int>(), 4);
  EXPECT_TRUE(fs::exists(out));
  EXPECT_NE(r.err.find("agrees"), std::string::npos);
  const CliResult bad = cli("linearize " + kOpenLoop + " --set platform.fixed=true");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("platform.fixed"), std::string::npos);
}

}  // namespace

// Every shipped case and campaign file passes `tethersim check`: a case file
// whose keys drift from the reader fails here, not in a user's hands.
TEST(Cli, EveryShippedCaseAndCampaignPassesCheck) {
  int files = 0;
  // The cases and campaigns users run, and the benchmarks' campaigns.
  for (const char* dir : {"cases", "bench"}) {
    for (const auto& e : fs::directory_iterator(tethersim::testing::source_path(dir))) {
      if (e.path().extension() != ".toml") continue;
      ++files;
      const CliResult r = cli("check " + e.path().string());
      EXPECT_EQ(r.code, 0) << e.path() << ": " << r.err;
    }
  }
  EXPECT_GE(files, 14);
}

TEST(Cli, CheckExplainsACampaignsLossCriterion) {
  const fs::path p = work_dir() / "loss_check.toml";
  std::ofstream(p) << "[campaign]\ncase = \"" << tethersim::testing::source_path("cases/paper_closed_loop.toml")
                   << "\"\nloss = [\"collision\", { min_tension_below = 0.2, after = 5.0 }]\n";
  const CliResult r = cli("check " + p.string() + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("the target end's tension below 0.2 N from 5 s on"), std::string::npos) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["loss"]["criterion"], R"(["collision", { min_tension_below = 0.2, after = 5 }])");
}

namespace tethersim {
namespace {

// keys --campaign: every key a campaign file takes, the table the parser
// accepts them from; a key it does not list is refused by the parser.
TEST(Cli, KeysCampaignListsEveryCampaignKeyTheParserTakes) {
  const CliResult r = cli("keys --campaign");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const CampaignKey& k : campaign_keys())
    EXPECT_NE(r.out.find("`" + k.key + "` | " + k.range.substr(0, 10)), std::string::npos) << k.table << "." << k.key;
  for (const char* table : {"campaign", "dispersion", "grid", "variant"}) EXPECT_FALSE(campaign_table_keys(table).empty());
  EXPECT_EQ(campaign_table_keys("campaign").count("keep_limit_mb"), 1u);
  EXPECT_EQ(campaign_table_keys("dispersion").count("sigma"), 1u);
}

}  // namespace
}  // namespace tethersim
