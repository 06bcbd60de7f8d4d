// HDF5 round trip: what the writer stores is what the run computed, every
// dataset carries units, and the stored case re-reads to the same model.
#include "tethersim/io/run_writer.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <sys/stat.h>

#include <filesystem>
#include <cmath>
#include <cstring>
#include <set>

#include "support/cli.hpp"
#include "support/test_cases.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/version.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

std::string read_string_attr(hid_t obj, const char* name) {
  const hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
  EXPECT_GE(a, 0) << name;
  if (a < 0) return "";
  const hid_t t = H5Aget_type(a);
  std::string s(H5Tget_size(t), '\0');
  H5Aread(a, t, s.data());
  H5Tclose(t);
  H5Aclose(a);
  return std::string(s.c_str());
}

std::vector<double> read_doubles(hid_t file, const char* path) {
  const hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  EXPECT_GE(d, 0) << path;
  const hid_t sp = H5Dget_space(d);
  std::vector<double> v(static_cast<size_t>(H5Sget_simple_extent_npoints(sp)));
  H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(sp);
  H5Dclose(d);
  return v;
}

herr_t collect(hid_t, const char* name, const H5O_info_t* info, void* data) {
  if (info->type == H5O_TYPE_DATASET) static_cast<std::vector<std::string>*>(data)->push_back(name);
  return 0;
}

fs::path temp_dir() { return testing::scratch_dir("test"); }

TEST(RunWriter, RoundTrip) {
  for (int N : {1, 4}) {
    const Case c = testing::table1_case({"tether.segments=" + std::to_string(N)}, 2.0);
    const RunResult r = simulate(c);
    const fs::path out = temp_dir() / ("run" + std::to_string(N) + ".h5");
    write_run_file(out.string(), c, r);
    ASSERT_TRUE(fs::exists(out));
    // Created with the mode a plain create would give (0666 less the umask).
    const mode_t mask = ::umask(0);
    ::umask(mask);
    EXPECT_EQ(static_cast<unsigned>(fs::status(out).permissions()) & 0777u, 0666u & ~static_cast<unsigned>(mask));
    // No temporary file is left beside it.
    for (const auto& e : fs::directory_iterator(out.parent_path()))
      EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();

    const hid_t f = H5Fopen(out.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    EXPECT_EQ(read_string_attr(f, "tethersim_version"), tethersim::version());
    const Case back = parse_case(read_string_attr(f, "case"), "stored.toml");
    EXPECT_EQ(back.model.tether.segments, N);
    EXPECT_DOUBLE_EQ(back.model.target.velocity.x(), c.model.target.velocity.x());

    EXPECT_EQ(read_doubles(f, "/time"), r.series.time);
    EXPECT_EQ(read_doubles(f, "/tether/tension_drum"), r.series.tension_drum);
    EXPECT_EQ(read_doubles(f, "/target/velocity"), r.series.target_velocity);
    EXPECT_EQ(H5Lexists(f, "/tether/nodes", H5P_DEFAULT) > 0, N > 1);
    if (N > 1) {
      EXPECT_EQ(read_doubles(f, "/tether/nodes/position").size(), r.series.samples() * (N - 1) * 3);
      EXPECT_EQ(read_doubles(f, "/tether/segments/tension"), r.series.segment_tension);
    }

    std::vector<std::string> names;
    H5Ovisit2(f, H5_INDEX_NAME, H5_ITER_NATIVE, collect, &names, H5O_INFO_BASIC);
    const std::set<std::string> required = {"time", "platform/position", "platform/velocity", "platform/mass",
                                            "target/position", "target/velocity", "tether/tension_drum",
                                            "tether/tension_target", "tether/deployed_length", "drum/angle",
                                            "drum/rate", "motor/current", "motor/voltage",
                                            "controller/tension_ref", "events"};
    for (const auto& req : required)
      EXPECT_NE(std::find(names.begin(), names.end(), req), names.end()) << req;
    for (const auto& n : names) {
      const hid_t d = H5Dopen2(f, n.c_str(), H5P_DEFAULT);
      EXPECT_GT(H5Aexists(d, "units"), 0) << n << " has no units attribute";
      H5Dclose(d);
    }
    const hid_t g = H5Gopen2(f, "/solver", H5P_DEFAULT);
    EXPECT_GT(H5Aexists(g, "steps"), 0);
    H5Gclose(g);
    H5Fclose(f);
  }
}

TEST(RunWriter, ReleasedBeadsArePaddedWithNaNAndCounted) {
  // Closed loop with 20 segments: 7.5 m of pay-out releases a bead near 6 s.
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=20", "simulation.t_end=10", "simulation.output_dt=0.1"});
  const RunResult r = simulate(c);
  ASSERT_GT(r.segments_final, 20);
  const fs::path out = temp_dir() / "released.h5";
  write_run_file(out.string(), c, r);
  const hid_t f = H5Fopen(out.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const std::vector<double> count = read_doubles(f, "/tether/segments/count");
  const std::vector<double> T = read_doubles(f, "/tether/segments/tension");
  const std::vector<double> pos = read_doubles(f, "/tether/nodes/position");
  const size_t nt = count.size(), ns = T.size() / nt, nb = pos.size() / nt / 3;
  EXPECT_EQ(ns, static_cast<size_t>(r.segments_final));
  EXPECT_EQ(nb, ns - 1);
  EXPECT_EQ(count.front(), 20.0);
  EXPECT_EQ(count.back(), static_cast<double>(r.segments_final));
  // Live slots hold numbers, the rest NaN.
  for (size_t i = 0; i < nt; ++i)
    for (size_t k = 0; k < ns; ++k) EXPECT_EQ(std::isnan(T[i * ns + k]), k >= static_cast<size_t>(count[i])) << i << " " << k;
  H5Fclose(f);
}

TEST(RunWriter, BadOutputPathIsInputError) {
  EXPECT_THROW(check_output_path("/nonexistent-dir/x.h5"), InputError);
  EXPECT_THROW(check_output_path(temp_dir().string()), InputError);
  EXPECT_THROW(check_output_path(""), InputError);
  EXPECT_NO_THROW(check_output_path((temp_dir() / "ok.h5").string()));
}

// The run file written as the run goes (RunFileWriter as the series sink,
// blocks of 5 000 values: 10 blocks here, with beads released between them
// so the padded per-bead datasets widen) holds, dataset for dataset and bit
// for bit, what the writer stores from the whole in-memory series.
TEST(RunWriter, StreamedInBlocksEqualsTheWholeSeries) {
  const Case c = read_case(testing::source_path("cases/paper_closed_loop.toml"),
                           {"tether.segments=50", "simulation.t_end=12", "simulation.output_dt=0.1"});
  const fs::path whole = temp_dir() / "whole.h5", streamed = temp_dir() / "streamed.h5";
  const RunResult r = simulate(c);
  ASSERT_GT(r.series.segments, 50) << "the case must release beads";
  write_run_file(whole.string(), c, r);
  RunOptions opt;
  opt.series_block_values = 5000.0;
  RunFileWriter writer(streamed.string());
  opt.series_sink = &writer;
  const RunResult rs = simulate(c, opt);
  EXPECT_LT(rs.series.samples(), r.series.samples()) << "blocks went to the sink";
  writer.finish(c, rs);
  const hid_t a = H5Fopen(whole.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t b = H5Fopen(streamed.string().c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  std::vector<std::string> names_a, names_b;
  H5Ovisit(a, H5_INDEX_NAME, H5_ITER_NATIVE, collect, &names_a);
  H5Ovisit(b, H5_INDEX_NAME, H5_ITER_NATIVE, collect, &names_b);
  EXPECT_EQ(names_a, names_b);
  for (const std::string& n : names_a) {
    if (n == "events") continue;  // a compound table, not doubles
    const hid_t da = H5Dopen2(a, n.c_str(), H5P_DEFAULT), db = H5Dopen2(b, n.c_str(), H5P_DEFAULT);
    const hid_t sa = H5Dget_space(da), sb = H5Dget_space(db);
    std::vector<hsize_t> dims_a(static_cast<size_t>(H5Sget_simple_extent_ndims(sa))),
        dims_b(static_cast<size_t>(H5Sget_simple_extent_ndims(sb)));
    H5Sget_simple_extent_dims(sa, dims_a.data(), nullptr);
    H5Sget_simple_extent_dims(sb, dims_b.data(), nullptr);
    EXPECT_EQ(dims_a, dims_b) << n;
    H5Sclose(sa);
    H5Sclose(sb);
    H5Dclose(da);
    H5Dclose(db);
    const std::vector<double> va = read_doubles(a, n.c_str()), vb = read_doubles(b, n.c_str());
    ASSERT_EQ(va.size(), vb.size()) << n;
    EXPECT_EQ(std::memcmp(va.data(), vb.data(), va.size() * sizeof(double)), 0) << n << " differs";
    const hid_t units_of = H5Dopen2(b, n.c_str(), H5P_DEFAULT);
    EXPECT_FALSE(read_string_attr(units_of, "units").empty()) << n;
    H5Dclose(units_of);
  }
  H5Fclose(a);
  H5Fclose(b);
}

TEST(RunWriter, AWriterDestroyedBeforeFinishLeavesNoFile) {
  const fs::path out = temp_dir() / "abandoned.h5";
  fs::remove(out);
  {
    RunOptions opt;
    opt.series_block_values = 100.0;
    RunFileWriter writer(out.string());
    opt.series_sink = &writer;
    simulate(testing::table1_case({}, 2.0), opt);
  }
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(out.parent_path()))
    EXPECT_EQ(e.path().filename().string().find("abandoned"), std::string::npos) << e.path();
}

}  // namespace
}  // namespace tethersim
