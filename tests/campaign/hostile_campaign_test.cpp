// Campaigns, checkpoints, shards and sidecars under hostile use: files that
// name each other, edited checkpoints and shards, FIFOs, kill -9, full disks
// during the last write, sizes that grow with the sample count, and the
// messages of what is refused.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/hdf5_io.hpp"
#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/errors.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

using testing::CliResult;
using testing::slurp;

fs::path work_dir() { return testing::scratch_dir("hostile_campaign"); }

/// The children whose peak memory is measured keep no freed memory for
/// AddressSanitizer's quarantine (in a sanitizer build; ignored otherwise):
/// their memory is the program's, not the sanitizer's.
[[maybe_unused]] const bool kSmallQuarantine = [] {
  const char* was = std::getenv("ASAN_OPTIONS");
  const std::string opts = std::string(was ? was : "") + (was && *was ? ":" : "") + "quarantine_size_mb=1";
  return ::setenv("ASAN_OPTIONS", opts.c_str(), 1) == 0;
}();

CliResult cli(const std::string& args, const std::string& stdout_to = "") {
  return testing::run_cli(args, work_dir(), stdout_to);
}

const std::string kClosedLoop = testing::source_path("cases/paper_closed_loop.toml");

/// A campaign on the shipped closed-loop case: `samples` draws of the
/// target's mass, short runs of the single spring.
std::string campaign_file(const std::string& name, int samples, const std::string& extra = "",
                          const std::string& models = "[\"single_spring\"]") {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << "[campaign]\ncase = \"" << kClosedLoop << "\"\nsamples = " << samples
                   << "\nseed = 5\nmodels = " << models << "\nlumped_segments = 4\n" << extra
                   << "set = [\"simulation.t_end=0.5\"]\n[[dispersion]]\nkey = \"target.mass\"\n"
                      "distribution = \"uniform\"\nmin = 80.0\nmax = 120.0\n";
  return p.string();
}

bool no_temp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp-") != std::string::npos) return false;
  return true;
}

/// The checkpoint's rows, read with the project's own scan.
CheckpointScan scan_file(const std::string& path, const Campaign& c, long long begin, long long end,
                         std::vector<CheckpointRow>* rows = nullptr) {
  const std::string bytes = slurp(path);
  const CheckpointHeader h = checkpoint_header_of(c, begin, end);
  return scan_checkpoint(
      [&](uint64_t at, void* buf, size_t n) {
        if (at + n > bytes.size()) return false;
        std::memcpy(buf, bytes.data() + at, n);
        return true;
      },
      bytes.size(), path, h, [&](CheckpointRow&& r, uint64_t) {
        if (rows) rows->push_back(std::move(r));
      });
}

/// A checkpoint of campaign c made of `rows` (a sweep's own records, edited).
void write_checkpoint(const std::string& path, const Campaign& c, const std::vector<CheckpointRow>& rows) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << encode_checkpoint_header(checkpoint_header_of(c, 0, c.total_samples()));
  for (const CheckpointRow& r : rows) out << encode_checkpoint_row(r);
}

/// Sets the campaign file's simulation.t_end (the helper's is 0.5 s).
void set_t_end(const std::string& file, const std::string& t_end) {
  std::string text = slurp(file);
  text.replace(text.find("simulation.t_end=0.5"), 20, "simulation.t_end=" + t_end);
  std::ofstream(file) << text;
}

/// Starts `tethersim sweep FILE -o OUT --quiet --threads N` in the background.
pid_t spawn_sweep(const std::string& file, const fs::path& out, const char* threads) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl(TETHERSIM_BINARY, TETHERSIM_BINARY, "sweep", file.c_str(), "-o", out.c_str(), "--quiet", "--threads",
            threads, static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

/// Writes value v into element i of an integer or double dataset of an HDF5 file (as h5py would).
template <class T>
void poke(const std::string& file, const std::string& dataset, hsize_t i, T v) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  ASSERT_GE(d, 0) << dataset;
  const hid_t s = H5Dget_space(d);
  H5Sselect_elements(s, H5S_SELECT_SET, 1, &i);
  const hsize_t one = 1;
  const hid_t m = H5Screate_simple(1, &one, nullptr);
  const hid_t type = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_LLONG;
  EXPECT_GE(H5Dwrite(d, type, m, s, H5P_DEFAULT, &v), 0);
  H5Sclose(m);
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
}

// 1. The XDMF sidecar never takes the run file's name (nor an input's).
TEST(HostileCampaign, XdmfSidecarNamedLikeTheRunFileIsRefusedAndNothingIsReplaced) {
  const fs::path same = work_dir() / "same.xdmf";
  fs::remove(same);
  CliResult r = cli("run " + kClosedLoop + " --set simulation.t_end=0.2 --set tether.segments=4 -o " + same.string() +
                    " --xdmf");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("refusing to overwrite"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(same));
  // An existing run file is left as it was.
  const fs::path run = work_dir() / "kept.xdmf";
  ASSERT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.2 --set tether.segments=4 -o " + run.string()).code, 0);
  const std::string before = slurp(run);
  EXPECT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.2 --set tether.segments=4 -o " + run.string() +
                " --xdmf").code, 2);
  EXPECT_EQ(slurp(run), before);
}

// 2. A kept run whose re-run does not give the campaign's own series is
// absent with its reason, never an empty group; the re-run lifts the wall-time budget.
TEST(HostileCampaign, AKeptRunThatCannotBeReproducedIsAbsentWithItsReasonNeverEmpty) {
  const std::string file = campaign_file("keep.toml", 4, "keep_runs = 2\n");
  const std::string s0 = (work_dir() / "keep0.h5").string(), s1 = (work_dir() / "keep1.h5").string();
  const std::string out = (work_dir() / "keep.h5").string();
  ASSERT_EQ(cli("sweep " + file + " --range 0:2 -o " + s0 + " --quiet").code, 0);
  ASSERT_EQ(cli("sweep " + file + " --range 2:4 -o " + s1 + " --quiet").code, 0);
  // The shard's metric of sample 1 no longer what the run gives.
  poke(s0, "samples/single_spring/peak_tension_N", 1, 1.0e3);
  const CliResult r = cli("merge " + s0 + " " + s1 + " -o " + out + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("runs/1/single_spring"), std::string::npos) << r.err;
  h5::Handle f = h5::open_read(out);
  EXPECT_TRUE(h5::exists(f.get(), "runs/0/single_spring/time"));
  EXPECT_GT(h5::read_doubles(f.get(), "runs/0/single_spring/time").size(), 10u);
  EXPECT_FALSE(h5::exists(f.get(), "runs/1/single_spring"));
  EXPECT_NE(h5::read_string_attribute(f.get(), "runs", "missing").find("did not reproduce"), std::string::npos);

  // A budget that a re-run on a busy machine might exceed does not apply to it.
  const std::string tight = (work_dir() / "tight.toml").string();
  fs::copy_file(file, tight, fs::copy_options::overwrite_existing);
  set_t_end(tight, "0.5\", \"simulation.max_wall_time=1e-9");
  const Campaign ct = read_campaign(tight);
  RunResult series;
  Case kase;
  EXPECT_EQ(run_sample(ct, 0, ct.arms[0], nullptr).status, RunStatus::BudgetExceeded);
  EXPECT_EQ(run_sample(ct, 0, ct.arms[0], nullptr, &series, &kase, true).status, RunStatus::Ok);
  EXPECT_GT(series.series.samples(), 10u);
}

// 3. Every value read back from a checkpoint or a shard is checked.
TEST(HostileCampaign, EditedCheckpointAndShardValuesAreRefusedNamingTheFileAndField) {
  const std::string file = campaign_file("trust.toml", 6, "", "[\"single_spring\", \"lumped\"]");
  const Campaign c = read_campaign(file);
  const std::string out = (work_dir() / "trust.h5").string();
  const std::string partial = out + ".partial";
  // The rows of a finished sweep of the campaign, as a checkpoint holds them.
  const std::string shard = (work_dir() / "trust_shard.h5").string();
  ASSERT_EQ(cli("sweep " + file + " --range 0:6 -o " + shard + " --quiet").code, 0);
  std::vector<CheckpointRow> rows;
  {
    h5::Handle f = h5::open_read(shard);
    const auto& fields = metric_fields();
    for (long long i = 0; i < 3; ++i) {
      CheckpointRow r;
      r.index = i;
      r.inputs = {h5::read_doubles(f.get(), "samples/inputs/target.mass")[static_cast<size_t>(i)]};
      for (const Arm& a : c.arms) {
        SampleResult s;
        const std::string g = "samples/" + a.name + "/";
        s.status = static_cast<RunStatus>(h5::read_ints(f.get(), g + "status")[static_cast<size_t>(i)]);
        s.outcome = static_cast<Outcome>(h5::read_ints(f.get(), g + "outcome")[static_cast<size_t>(i)]);
        for (const auto& fd : fields) s.metrics.push_back(h5::read_doubles(f.get(), g + fd.name)[static_cast<size_t>(i)]);
        r.arms.push_back(s);
      }
      rows.push_back(r);
    }
  }
  struct Edit {
    const char* what;
    int status, outcome;
    const char* expect;
  };
  for (const Edit& e : {Edit{"outcome 1e8", 0, 100000000, "outcome 100000000"}, Edit{"outcome -7", 0, -7, "outcome -7"},
                        Edit{"status 77", 77, 0, "status 77"},
                        Edit{"failed with status ok", 0, static_cast<int>(Outcome::Failed), "cannot go with status"}}) {
    std::vector<CheckpointRow> bad = rows;
    bad[1].arms[1].status = static_cast<RunStatus>(e.status);
    bad[1].arms[1].outcome = static_cast<Outcome>(e.outcome);
    write_checkpoint(partial, c, bad);
    const CliResult r = cli("sweep " + file + " -o " + out + " --resume --quiet");
    EXPECT_EQ(r.code, 2) << e.what << ": " << r.err;
    EXPECT_NE(r.err.find(e.expect), std::string::npos) << e.what << ": " << r.err;
    EXPECT_NE(r.err.find("trust.h5.partial"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
  }
  // A record damaged in the middle (whole records after it) is refused; a
  // record cut short at the end is dropped and its sample runs again.
  write_checkpoint(partial, c, rows);
  std::string bytes = slurp(partial);
  {
    std::string damaged = bytes;
    damaged[bytes.size() - 3 * encode_checkpoint_row(rows[2]).size() / 2] ^= 0x55;
    std::ofstream(partial, std::ios::binary | std::ios::trunc) << damaged;
    const CliResult r = cli("sweep " + file + " -o " + out + " --resume --quiet");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("CRC-32"), std::string::npos) << r.err;
  }
  std::ofstream(partial, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() - 5);
  CliResult r = cli("sweep " + file + " -o " + out + " --resume --quiet");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("cut short"), std::string::npos) << r.err;
  // Not a checkpoint at all (truncated to its first bytes): bad input, exit 2.
  std::ofstream(partial, std::ios::binary | std::ios::trunc) << bytes.substr(0, 6);
  r = cli("sweep " + file + " -o " + out + " --resume --quiet");
  EXPECT_EQ(r.code, 2) << r.err;
  fs::remove(partial);

  // Shards: the same edits with HDF5, as h5py would make them.
  for (const auto& [dataset, value, expect] :
       {std::tuple{"samples/lumped/outcome", 100000000LL, "outcome"}, {"samples/lumped/outcome", -7LL, "outcome"},
        {"samples/lumped/status", 77LL, "status"}, {"samples/index", 9LL, "samples/index"},
        {"samples/done", 0LL, "samples/done"}}) {
    const std::string s0 = (work_dir() / "edited.h5").string();
    fs::copy_file(shard, s0, fs::copy_options::overwrite_existing);
    poke(s0, dataset, 2, value);
    r = cli("merge " + s0 + " -o " + (work_dir() / "merged.h5").string() + " --quiet");
    EXPECT_EQ(r.code, 2) << dataset << " = " << value << ": " << r.err;
    EXPECT_NE(r.err.find(expect), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("edited.h5"), std::string::npos) << r.err;
  }
  EXPECT_TRUE(no_temp_files(work_dir()));
}

// 4. The checkpoint's name is checked against the inputs like the output's.
TEST(HostileCampaign, ACheckpointNamedLikeAnInputIsRefusedAndTheInputKept) {
  const std::string file = campaign_file("camp.partial", 2);
  const std::string before = slurp(file);
  const CliResult r = cli("sweep " + file + " -o " + (work_dir() / "camp").string() + " --quiet");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(slurp(file), before);
  // The base case named X.partial and -o X.
  const fs::path kase = work_dir() / "base.h5.partial";
  fs::copy_file(kClosedLoop, kase, fs::copy_options::overwrite_existing);
  const fs::path camp = work_dir() / "on_partial.toml";
  std::ofstream(camp) << "[campaign]\ncase = \"" << kase.string() << "\"\nsamples = 1\nmodels = [\"single_spring\"]\n";
  const std::string case_before = slurp(kase);
  EXPECT_EQ(cli("sweep " + camp.string() + " -o " + (work_dir() / "base.h5").string() + " --quiet").code, 2);
  EXPECT_EQ(slurp(kase), case_before);
}

// 5. FIFOs are refused before anything opens them: nothing waits for a writer.
TEST(HostileCampaign, AFifoAsCheckpointShardOrRunFileIsRefusedAtOnce) {
  const std::string file = campaign_file("fifo.toml", 2);
  const fs::path out = work_dir() / "fifo.h5";
  const fs::path fifo = work_dir() / "fifo.h5.partial", plain = work_dir() / "plain_fifo";
  fs::remove(fifo);
  fs::remove(plain);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  ASSERT_EQ(::mkfifo(plain.c_str(), 0644), 0);
  const auto t0 = std::chrono::steady_clock::now();
  // timeout(1) ends what would block; 124 is its exit when it had to.
  CliResult r = cli("sweep " + file + " -o " + out.string() + " --resume --quiet");
  EXPECT_EQ(r.code, 2) << r.err;
  r = testing::run_cli("merge " + plain.string() + " -o " + (work_dir() / "m.h5").string(), work_dir());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("FIFO"), std::string::npos) << r.err;
  r = cli("xdmf " + plain.string() + " -o " + (work_dir() / "x.xdmf").string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("FIFO"), std::string::npos) << r.err;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 30.0)
      << "an open() of a FIFO waited for a writer";
}

// 7. The sweep's memory and its checkpoint grow with the samples finished,
// not with the campaign's size; a signal ends a ten-million-sample sweep at once.
TEST(HostileCampaign, TenMillionSamplesStartAtOnceStopOnASignalAndCheckpointOnlyWhatFinished) {
  const std::string file = campaign_file("huge.toml", 10000000);
  const fs::path out = work_dir() / "huge.h5";
  fs::remove(out.string() + ".partial");
  const pid_t pid = spawn_sweep(file, out, "2");
  ASSERT_GE(pid, 0);
  ::sleep(3);
  const auto t0 = std::chrono::steady_clock::now();
  ::kill(pid, SIGINT);
  int status = 0;
  struct rusage ru {};
  ASSERT_EQ(::wait4(pid, &status, 0, &ru), pid);
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  // Before: 2.4 GB and 46 s before the first sample, 30-74 s to act on SIGINT.
  // Now 16 bytes a sample of the range (record offsets, the list to run):
  // 160 MB, and a signal ends the runs under way (0.5 s runs here).
  EXPECT_LT(ru.ru_maxrss, 600L * 1024) << "peak resident set in KiB";
  EXPECT_LT(stop_s, 10.0);
  const Campaign c = read_campaign(file);
  std::vector<CheckpointRow> rows;
  const CheckpointScan scan = scan_file(out.string() + ".partial", c, 0, 10000000, &rows);
  ASSERT_GT(scan.rows, 0);
  EXPECT_FALSE(scan.torn_tail);
  // The checkpoint holds the finished rows, each one record, nothing for the rest.
  EXPECT_EQ(fs::file_size(out.string() + ".partial"), scan.good_bytes);
  EXPECT_LT(static_cast<double>(scan.good_bytes) / static_cast<double>(scan.rows), 1024.0);
  // What a checkpoint holds, asked of the command line.
  const CliResult r = cli("check " + out.string() + ".partial --json", (work_dir() / "check.json").string());
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(slurp(work_dir() / "check.json"));
  EXPECT_EQ(j["samples_done"].get<long long>(), scan.rows);
  EXPECT_EQ(j["range"][1].get<long long>(), 10000000);
  fs::remove(out.string() + ".partial");
}

// 8. Kept runs go to the file as they finish, not all at the end; a sweep
// killed meanwhile leaves a temporary file that its resume removes.
TEST(HostileCampaign, KeptRunsAreStreamedToTheFileWhileTheSweepRuns) {
  const std::string file = campaign_file("stream.toml", 8, "keep_runs = 8\n", "[\"lumped\"]");
  const fs::path out = work_dir() / "stream.h5";
  // Long enough kept runs that the sweep is still running after the first ones.
  set_t_end(file, "4");
  fs::remove(out);
  fs::remove(out.string() + ".partial");
  const pid_t pid = spawn_sweep(file, out, "1");
  ASSERT_GE(pid, 0);
  // Wait for the checkpoint to hold 4 samples, then look at the temporary campaign file.
  const Campaign c = read_campaign(file);
  long long rows = 0;
  uintmax_t temp_bytes = 0;
  for (int k = 0; k < 600 && rows < 4; ++k) {
    ::usleep(50000);
    try {
      rows = scan_file(out.string() + ".partial", c, 0, 8).rows;
    } catch (const InputError&) {
    }
    for (const auto& e : fs::directory_iterator(work_dir()))
      if (e.path().filename().string().rfind(".stream.h5.tmp-", 0) == 0) temp_bytes = fs::file_size(e.path());
  }
  // Killed there: the temporary campaign file is left, and the resumed sweep removes it.
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_GE(rows, 4);
  // 3 or more kept lumped runs of 4 s at 100 Hz are in it (about 50 KB each, deflated).
  EXPECT_GT(temp_bytes, 100000u) << "the kept runs are not in the file while the sweep runs";
  EXPECT_FALSE(no_temp_files(work_dir()));
  const CliResult r = cli("sweep " + file + " -o " + out.string() + " --resume");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("removed 1 temporary file"), std::string::npos) << r.err;
  EXPECT_TRUE(no_temp_files(work_dir()));
  h5::Handle f = h5::open_read(out.string());
  for (int i = 0; i < 8; ++i) EXPECT_TRUE(h5::exists(f.get(), "runs/" + std::to_string(i) + "/lumped/time")) << i;
}

// 9, 10. The sidecar is streamed to a unique temporary file: a link planted
// at a fixed temporary name is never followed, and its memory does not grow
// with the XML.
TEST(HostileCampaign, XdmfIsStreamedAndNeverFollowsAPlantedLink) {
  const fs::path run = work_dir() / "long.h5";
  ASSERT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=20 --set simulation.output_dt=0.001 "
                "--set tether.segments=4 -o " + run.string()).code, 0);
  const fs::path target = work_dir() / "victim", link = work_dir() / "long.xdmf.tmp";
  std::ofstream(target) << "victim";
  fs::remove(link);
  fs::create_symlink(target, link);
  // Peak memory of `xdmf` at stride 4 and at stride 1, which writes 4 times the XML.
  auto peak_kib = [&](const char* stride, const fs::path& side) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::execl(TETHERSIM_BINARY, TETHERSIM_BINARY, "xdmf", run.c_str(), "--stride", stride, "-o", side.c_str(),
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    int status = 0;
    struct rusage ru {};
    if (pid < 0 || ::wait4(pid, &status, 0, &ru) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1L;
    return static_cast<long>(ru.ru_maxrss);
  };
  const long quarter = peak_kib("4", work_dir() / "quarter.xdmf");
  const long whole = peak_kib("1", work_dir() / "long.xdmf");
  ASSERT_GT(quarter, 0);
  ASSERT_GT(whole, 0);
  EXPECT_EQ(slurp(target), "victim");
  EXPECT_TRUE(fs::is_symlink(link));
  const uintmax_t size = fs::file_size(work_dir() / "long.xdmf");
  EXPECT_GT(size, 40u << 20) << "a sidecar large enough to tell a streamed writer from one that holds the XML";
  // Held whole (and copied once, as before), the extra 3/4 of the XML would
  // add 1.5 times the sidecar's size; streamed, the peak does not grow with it.
  EXPECT_LT(static_cast<double>(whole - quarter) * 1024.0, static_cast<double>(size) / 8.0)
      << "peak resident set " << whole << " KiB at stride 1, " << quarter << " KiB at stride 4";
  EXPECT_TRUE(no_temp_files(work_dir()));
}

// 12. A full disk during the last write keeps every finished sample in the
// checkpoint and says so; the checkpoint finishes the campaign elsewhere. A
// disk that fills while kept runs stream in ends the sweep the same way.
TEST(HostileCampaign, AFullDiskAtTheLastWriteKeepsTheCheckpointWholeAndSaysWhatItHolds) {
  const fs::path mnt = work_dir() / "small";
  fs::create_directories(mnt);
  // The checkpoint of 24 samples takes about 10 KB, their campaign file 36 KB of blocks on tmpfs (HDF5 leaves holes in its 140 KB).
  if (::mount("tmpfs", mnt.c_str(), "tmpfs", 0, "size=24k") != 0)
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root): " << std::strerror(errno);
  const std::string file = campaign_file("full.toml", 24, "", "[\"single_spring\", \"lumped\"]");
  const fs::path out = mnt / "full.h5";
  const CliResult r = cli("sweep " + file + " -o " + out.string() + " --quiet");
  const bool has_partial = fs::exists(out.string() + ".partial");
  const fs::path moved = work_dir() / "moved.h5", whole = work_dir() / "whole.h5";
  fs::remove(moved);
  if (has_partial) fs::copy_file(out.string() + ".partial", moved.string() + ".partial", fs::copy_options::overwrite_existing);
  const bool clean_last = no_temp_files(mnt);
  const bool no_output = !fs::exists(out);
  fs::remove(out.string() + ".partial");
  // Kept runs that fill the disk while the sweep runs.
  const std::string keeps = campaign_file("full_keep.toml", 24, "keep_runs = 4\n", "[\"lumped\"]");
  const CliResult k = cli("sweep " + keeps + " -o " + (mnt / "keep.h5").string() + " --quiet");
  const bool clean_keep = no_temp_files(mnt);
  ::umount(mnt.c_str());
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("No space left on device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("holds 24 of 24 samples"), std::string::npos) << r.err;
  EXPECT_TRUE(has_partial);
  EXPECT_TRUE(clean_last);
  EXPECT_TRUE(no_output);
  EXPECT_EQ(k.code, 1) << k.err;  // not a crash (139) in HDF5's exit handler
  EXPECT_NE(k.err.find("resumes with --resume"), std::string::npos) << k.err;
  EXPECT_TRUE(clean_keep);
  // Resumed where there is room: nothing runs again, and the file is the uninterrupted one's.
  const CliResult resumed = cli("sweep " + file + " -o " + moved.string() + " --resume --json", (work_dir() / "j").string());
  EXPECT_EQ(resumed.code, 0) << resumed.err;
  EXPECT_EQ(nlohmann::json::parse(slurp(work_dir() / "j"))["samples_run_now"].get<long long>(), 0);
  fs::remove(whole);
  ASSERT_EQ(cli("sweep " + file + " -o " + whole.string() + " --quiet").code, 0);
  h5::Handle a = h5::open_read(moved.string()), b = h5::open_read(whole.string());
  EXPECT_EQ(h5::read_doubles(a.get(), "samples/lumped/peak_tension_N"),
            h5::read_doubles(b.get(), "samples/lumped/peak_tension_N"));
  EXPECT_EQ(h5::read_ints(a.get(), "samples/single_spring/outcome"), h5::read_ints(b.get(), "samples/single_spring/outcome"));
}

// 13. An output whose checkpoint name is too long fails before any sample runs.
TEST(HostileCampaign, AnOutputWhoseCheckpointNameIsTooLongFailsUpFront) {
  const std::string file = campaign_file("long.toml", 2);
  const fs::path out = work_dir() / (std::string(250, 'c') + ".h5");  // 253 bytes; .partial makes 261
  const CliResult r = cli("sweep " + file + " -o " + out.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("longer than"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("samples/s"), std::string::npos) << "no sample may run: " << r.err;
}

// 15. Messages.
TEST(HostileCampaign, MessagesNameWhatIsWrongAndExitCodesSayWho) {
  CliResult r = cli("merge " + (work_dir() / "no_such_shard.h5").string() + " -o " + (work_dir() / "m.h5").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no such"), std::string::npos) << r.err;
  r = cli("bogus");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown command 'bogus'"), std::string::npos) << r.err;
  const std::string file = campaign_file("nan.toml", 2);
  r = cli("sweep " + file + " -o " + (work_dir() / "nan.h5").string() + " --checkpoint-interval nan");
  EXPECT_EQ(r.code, 2) << r.err;
  r = cli("check " + kClosedLoop + " --set controller.slack_hysteresis=0.5");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("slack_hysteresis"), std::string::npos) << r.err;
  const fs::path wide = work_dir() / "wide.toml";
  std::ofstream(wide) << "[campaign]\ncase = \"" << kClosedLoop << "\"\nsamples = 2\n[[dispersion]]\nkey = "
                      << "\"target.mass\"\ndistribution = \"uniform\"\nmin = -1.7e308\nmax = 1.7e308\n";
  r = cli("check " + wide.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("overflows"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("(the dispersion of target.mass)"), std::string::npos) << r.err;  // the key, not only dispersion[0]
  const fs::path backwards = work_dir() / "backwards.toml";
  std::ofstream(backwards) << "[campaign]\ncase = \"" << kClosedLoop << "\"\nsamples = 2\n[[grid]]\nkey = "
                           << "\"target.velocity[0]\"\nlinspace = [1.0, 2.0, 0]\n";
  r = cli("check " + backwards.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("(the grid axis of target.velocity[0])"), std::string::npos) << r.err;
  const fs::path invalid = work_dir() / "invalid.toml";
  std::ofstream(invalid) << "[campaign]\ncase = \"" << kClosedLoop << "\"\nsamples = 4\n[[dispersion]]\nkey = "
                         << "\"target.mass\"\ndistribution = \"uniform\"\nmin = -20.0\nmax = -10.0\n";
  r = cli("check " + invalid.string());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("invalid case"), std::string::npos) << r.err;
  EXPECT_EQ(cli("--help", "/dev/full").code, 1);
  EXPECT_EQ(cli("--version", "/dev/full").code, 1);
  // [campaign] set of what the sweep sets itself.
  for (const char* set : {"tether.segments=8", "sensors.seed=3", "target.mass=90"}) {
    const fs::path p = work_dir() / "ignored.toml";
    std::ofstream(p) << "[campaign]\ncase = \"" << kClosedLoop << "\"\nsamples = 2\nset = [\"" << set
                     << "\"]\n[[dispersion]]\nkey = \"target.mass\"\ndistribution = \"uniform\"\nmin = 80.0\n"
                        "max = 120.0\n";
    r = cli("check " + p.string());
    EXPECT_EQ(r.code, 2) << set << ": " << r.err;
    EXPECT_NE(r.err.find("campaign.set"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("ignored"), std::string::npos) << r.err;
  }
}

// 15. The sidecar of a run file with XML's special characters in its name,
// written into another directory, is well-formed and resolves.
TEST(HostileCampaign, XdmfOfAnOddlyNamedRunElsewhereIsWellFormedAndResolves) {
  const fs::path run = work_dir() / "a&b<c>.h5", other = work_dir() / "other";
  fs::create_directories(other);
  ASSERT_EQ(cli("run " + kClosedLoop + " --set simulation.t_end=0.2 --set tether.segments=4 -o '" + run.string() + "'").code, 0);
  const fs::path side = other / "x.xdmf";
  ASSERT_EQ(cli("xdmf '" + run.string() + "' -o " + side.string()).code, 0);
  const std::string xml = slurp(side);
  EXPECT_NE(xml.find(">../a&amp;b&lt;c&gt;.h5:/platform/position<"), std::string::npos) << xml.substr(0, 2000);
  EXPECT_EQ(xml.find("a&b"), std::string::npos);
  // Well-formed to an XML parser.
  const std::string py = "/usr/bin/python3 -c \"import sys, xml.dom.minidom as m; m.parse(sys.argv[1])\" " + side.string();
  EXPECT_EQ(std::system(py.c_str()), 0);
}

// 16. One definition of the loss; a checkpoint is never discarded silently;
// two sweeps never write one output.
TEST(HostileCampaign, TheLossLeavesFailedRunsOutAndCheckpointsAreNeverDiscardedSilently) {
  std::vector<long long> counts(kOutcomes, 0);
  counts[static_cast<size_t>(Outcome::Captured)] = 6;
  counts[static_cast<size_t>(Outcome::SlackAfterCapture)] = 3;
  counts[static_cast<size_t>(Outcome::Collision)] = 1;
  counts[static_cast<size_t>(Outcome::Failed)] = 5;
  counts[static_cast<size_t>(Outcome::InvalidDraw)] = 2;
  EXPECT_EQ(runs_ended(counts), 10);
  EXPECT_DOUBLE_EQ(loss_of(counts, default_loss_criterion()).p, 0.4);  // 4 of 10 that ran, where 4 of 17 would be 0.235

  // A million samples (a sample of 2 s takes milliseconds): the sweep is
  // still running when the second sweeps are tried, however fast or loaded
  // the host (200 samples finished first once under ctest -j2).
  const std::string file = campaign_file("lock.toml", 1000000);
  set_t_end(file, "2");
  const fs::path out = work_dir() / "lock.h5";
  fs::remove(out);
  fs::remove(out.string() + ".partial");
  const pid_t pid = spawn_sweep(file, out, "1");
  ASSERT_GE(pid, 0);
  for (int k = 0; k < 1500 && !fs::exists(out.string() + ".partial"); ++k) ::usleep(20000);
  ASSERT_TRUE(fs::exists(out.string() + ".partial")) << "the background sweep wrote no checkpoint in 30 s";
  ::usleep(300000);
  // A second sweep on the same output: without --resume it would discard the checkpoint; with it, it is locked.
  CliResult r = cli("sweep " + file + " -o " + out.string() + " --quiet");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("--force"), std::string::npos) << r.err;
  r = cli("sweep " + file + " -o " + out.string() + " --quiet --resume");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("another sweep"), std::string::npos) << r.err;
  r = cli("sweep " + file + " -o " + out.string() + " --quiet --force");
  EXPECT_EQ(r.code, 2) << r.err;
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(out.string() + ".partial"));
  // A resume with another --samples says which count the checkpoint has and
  // how to go on, and never suggests removing it.
  r = cli("sweep " + file + " -o " + out.string() + " --quiet --resume --samples 150");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("samples = 1000000, where this sweep has 150: resume it with --samples 1000000"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find("remove"), std::string::npos) << r.err;
  // --force starts anew over it (a short campaign of the same output).
  r = cli("sweep " + campaign_file("lock.toml", 2) + " -o " + out.string() + " --quiet --force");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(fs::exists(out.string() + ".partial"));
}

}  // namespace
}  // namespace tethersim
