// The command line under hostile use: outputs that are not regular files,
// full disks, signals, long names, unwritable stdout, huge case files,
// linearisations that are not finite or not trustworthy.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/campaign/mpi_sweep.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace fs = std::filesystem;

namespace {

using tethersim::testing::CliResult;
using tethersim::testing::slurp;

fs::path work_dir() { return tethersim::testing::scratch_dir("hostile"); }

/// Runs the binary with `args`; stdout goes to `stdout_to` unless empty.
CliResult cli(const std::string& args, const std::string& stdout_to = "") {
  return tethersim::testing::run_cli(args, work_dir(), stdout_to);
}

bool no_temp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return false;
  return true;
}

const std::string kOpenLoop = tethersim::testing::source_path("cases/paper_open_loop.toml");
const std::string kClosedLoop = tethersim::testing::source_path("cases/paper_closed_loop.toml");

TEST(HostileCli, OutputOntoAFifoOrASymlinkIsRefusedAndLeftAlone) {
  const fs::path fifo = work_dir() / "fifo";
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  CliResult r = cli("run " + kOpenLoop + " -o " + fifo.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));

  const fs::path target = work_dir() / "linked-target", link = work_dir() / "link.h5";
  { std::ofstream(target) << "linked"; }
  fs::remove(link);
  fs::create_symlink(target, link);
  r = cli("linearize " + kOpenLoop + " --set drum.brake=false -o " + link.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_EQ(slurp(target), "linked");
}

TEST(HostileCli, OutputOntoTheCaseFileIsRefused) {
  const fs::path c = work_dir() / "self.toml";
  fs::copy_file(kOpenLoop, c, fs::copy_options::overwrite_existing);
  const std::string before = slurp(c);
  const CliResult r = cli("run " + c.string() + " -o " + c.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("input file"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(c), before);
}

TEST(HostileCli, OutputUnderAPlainFileSaysItIsNotADirectory) {
  const fs::path f = work_dir() / "plainfile";
  { std::ofstream(f) << "x"; }
  const CliResult r = cli("run " + kOpenLoop + " -o " + (f / "x.h5").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("is not a directory"), std::string::npos) << r.err;
}

TEST(HostileCli, FullDiskExitsOneKeepingTheExistingOutputAndNoTempFile) {
  // A 192 KiB tmpfs holds less than the 700 KB run file.
  const fs::path mnt = work_dir() / "small";
  fs::create_directories(mnt);
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=192k") != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root): " << std::strerror(errno);
  const fs::path out = mnt / "run.h5";
  { std::ofstream(out) << "previous"; }
  const CliResult r = cli("run " + kClosedLoop + " -o " + out.string());
  const CliResult lin = cli("linearize " + kClosedLoop + " -o " + (mnt / "bode.h5").string() + " --set simulation.t_end=1");
  const std::string kept = slurp(out);
  const bool clean = no_temp_files(mnt);
  const bool bode_absent = !fs::exists(mnt / "bode.h5");
  ::umount(mnt.c_str());
  EXPECT_EQ(r.code, 1) << r.err;  // not a crash (139)
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_EQ(kept, "previous");
  EXPECT_TRUE(clean);
  // The Bode file is small (about 40 KB): it may fit; if it did not, exit 1.
  EXPECT_TRUE(lin.code == 0 || (lin.code == 1 && bode_absent)) << lin.err;
}

TEST(HostileCli, CancelBeforeTheRenameKeepsTheExistingOutput) {
  const fs::path out = work_dir() / "cancel.h5";
  { std::ofstream(out) << "previous"; }
  const tethersim::Case c = tethersim::testing::table1_case({}, 1.0);
  const tethersim::RunResult r = tethersim::simulate(c);
  std::atomic<bool> cancel{true};
  EXPECT_THROW(tethersim::write_run_file(out.string(), c, r, &cancel), tethersim::RunError);
  EXPECT_EQ(slurp(out), "previous");
  EXPECT_TRUE(no_temp_files(work_dir()));
}

TEST(HostileCli, HangupStopsTheRunLikeTerminate) {
  const fs::path out = work_dir() / "hup.h5";
  fs::remove(out);
  const std::string cmd = "( " + std::string(TETHERSIM_BINARY) + " run " + kClosedLoop +
                          " --set controller.sample_rate_hz=200 --set simulation.t_end=1e4 --set simulation.output_dt=1 -o " +
                          out.string() + " 2>/dev/null & pid=$!; sleep 1; kill -HUP $pid; wait $pid; echo $? )";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[64] = {0};
  ASSERT_NE(std::fgets(buf, sizeof buf, p), nullptr);
  ::pclose(p);
  EXPECT_EQ(std::atoi(buf), 1);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(no_temp_files(work_dir()));
}

TEST(HostileCli, LongOutputNamesWorkUpToTheLimitAndFailBeforeTheRunPastIt) {
  const std::string name250(247, 'a');
  const fs::path ok = work_dir() / (name250 + ".h5");  // 250 bytes: the temp name must be cut to fit
  const CliResult r = cli("run " + kOpenLoop + " --set simulation.t_end=1 -o " + ok.string());
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(ok));
  fs::remove(ok);
  const fs::path bad = work_dir() / (std::string(260, 'b') + ".h5");
  const CliResult b = cli("run " + kOpenLoop + " -o " + bad.string());
  EXPECT_EQ(b.code, 2) << b.err;
  EXPECT_NE(b.err.find("longer than"), std::string::npos) << b.err;
  EXPECT_EQ(b.err.find("peak tension"), std::string::npos) << "the run must not start: " << b.err;
}

TEST(HostileCli, UnwritableStdoutIsARunFailure) {
  EXPECT_EQ(cli("keys", "/dev/full").code, 1);
  EXPECT_EQ(cli("run " + kOpenLoop + " --set simulation.t_end=1 --json", "/dev/full").code, 1);
  EXPECT_EQ(cli("linearize " + kClosedLoop + " --json", "/dev/full").code, 1);
  EXPECT_EQ(cli("check " + kOpenLoop + " --json", "/dev/full").code, 1);
}

TEST(HostileCli, HugeCaseFileIsRefusedFromItsSizeAlone) {
  const fs::path big = work_dir() / "big.toml";
  { std::ofstream(big) << "x"; }
  fs::resize_file(big, 3ull << 30);  // sparse: 3 GiB that take no space
  const CliResult r = cli("check " + big.string());
  fs::remove(big);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("3221225472 bytes, larger than 16 MiB"), std::string::npos) << r.err;
}

TEST(HostileCli, SymlinkLoopIsReportedAsSuch) {
  const fs::path a = work_dir() / "loop_a", b = work_dir() / "loop_b";
  fs::remove(a);
  fs::remove(b);
  fs::create_symlink(b, a);
  fs::create_symlink(a, b);
  const CliResult r = cli("check " + a.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("symbolic links"), std::string::npos) << r.err;
}

TEST(HostileCli, EscapeSequencesFromTheCommandLineAreNotEchoedRaw) {
  const CliResult r = cli("check " + kOpenLoop + " --set \"$(printf 'x\\033[31mred=1')\"");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.find('\x1b'), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("\\x1B[31m"), std::string::npos) << r.err;
}

TEST(HostileCli, CheckRefusesACaseThatCannotStart) {
  const CliResult r = cli("check " + kOpenLoop + " --set platform.mass=1e-9 --set target.mass=1e-9");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("cannot start"), std::string::npos) << r.err;
  const CliResult run = cli("run " + kOpenLoop + " --set platform.mass=1e-9 --set target.mass=1e-9");
  EXPECT_EQ(run.code, 1);
  EXPECT_NE(run.err.find("at t = 0 s"), std::string::npos) << run.err;
}

TEST(HostileCli, LinearizeFailsOnNaNAndOnADisagreeingCheckAndNamesIgnoredSettings) {
  CliResult r = cli("linearize " + kClosedLoop + " --set motor.inductance=1e-300 --json");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out)["jacobian_check"]["agrees"].get<bool>());
  r = cli("linearize " + kClosedLoop + " --set 'target.velocity=[0,0,0]'");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("disagrees"), std::string::npos) << r.err;
  r = cli("linearize " + kClosedLoop + " --set tether.segments=5 --json");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("ignored tether.segments"), std::string::npos) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["ignored_settings"].size(), 1u);
}

}  // namespace

namespace {

/// Sets an environment variable for the life of the object.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const char* value) : name_(name) { ::setenv(name, value, 1); }
  ~ScopedEnv() { ::unsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
};

}  // namespace

// mpirun -np 2 of a build without MPI: two copies would each run the whole
// campaign into the same file. Each refuses (rank 0 says why), nothing is written.
TEST(HostileCli, SweepAsOneOfManyMpiRanksWithoutMpiIsRefused) {
  if (tethersim::mpi_built()) GTEST_SKIP() << "an MPI build runs the ranks (tests/mpi)";
  const fs::path out = work_dir() / "ranks.h5";
  const std::string args =
      "sweep " + tethersim::testing::source_path("cases/mc_robustness.toml") + " --samples 1 -o " + out.string();
  const ScopedEnv size("OMPI_COMM_WORLD_SIZE", "2");
  for (const char* rank : {"0", "1"}) {
    const ScopedEnv r("OMPI_COMM_WORLD_RANK", rank);
    const CliResult res = cli(args);
    EXPECT_EQ(res.code, 2) << res.err;
    if (std::string(rank) == "0")
      EXPECT_NE(res.err.find("built without MPI"), std::string::npos) << res.err;
    else
      EXPECT_EQ(res.err, "") << "only rank 0 speaks";
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(out.string() + ".partial"));
  }
}

// The XDMF sidecar refuses what it cannot describe, and never writes over its input.
TEST(HostileCli, XdmfRefusesMissingAndSingleSpringFilesAndItsOwnInput) {
  const fs::path dir = work_dir();
  CliResult r = cli("xdmf " + (dir / "missing.h5").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no such run file"), std::string::npos) << r.err;
  const fs::path single = dir / "single.h5";
  ASSERT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.5 -o " + single.string()).code, 0);
  r = cli("xdmf " + single.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("single-spring run"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "single.xdmf"));
  const fs::path lumped = dir / "lumped.h5";
  ASSERT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.5 --set tether.segments=4 -o " + lumped.string() +
                " --xdmf").code, 0);
  EXPECT_TRUE(fs::exists(dir / "lumped.xdmf"));
  const auto size = fs::file_size(lumped);
  r = cli("xdmf " + lumped.string() + " -o " + lumped.string());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(fs::file_size(lumped), size);
  EXPECT_EQ(cli("xdmf " + lumped.string() + " -o /dev/null").code, 2);
  EXPECT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.5 --xdmf").code, 2);
}
