// libFuzzer target: merging a shard whose values were edited, as h5py
// would edit them.
//
// A real shard is made once (a 4-sample campaign of both models). Each
// input is a list of 16-byte edits: a target byte (a dataset or a root
// attribute), an element byte and 8 bytes of value; they are written into
// a copy of the shard and the copy is merged. Any outcome but a campaign
// file or an InputError (exit 2 at the command line) is a bug.
#include <hdf5.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tethersim/campaign/campaign.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/run_writer.hpp"

namespace fs = std::filesystem;

namespace {

fs::path g_dir;
std::string g_shard;

const char* const kInts[] = {"samples/index", "samples/done", "samples/single_spring/status",
                             "samples/single_spring/outcome", "samples/lumped/status", "samples/lumped/outcome"};
const char* const kDoubles[] = {"samples/inputs/target.mass", "samples/lumped/peak_tension_N",
                                "samples/single_spring/final_delta_v_mps"};
const char* const kAttributes[] = {"range_begin", "range_end", "samples_total", "complete", "samples"};

void poke(hid_t f, const char* name, hid_t type, hsize_t i, const void* v) {
  const hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
  if (d < 0) return;
  const hid_t s = H5Dget_space(d);
  const hssize_t n = H5Sget_simple_extent_npoints(s);
  if (n > 0) {
    i %= static_cast<hsize_t>(n);
    H5Sselect_elements(s, H5S_SELECT_SET, 1, &i);
    const hsize_t one = 1;
    const hid_t m = H5Screate_simple(1, &one, nullptr);
    H5Dwrite(d, type, m, s, H5P_DEFAULT, v);
    H5Sclose(m);
  }
  H5Sclose(s);
  H5Dclose(d);
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  using namespace tethersim;
  prepare_hdf5();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  g_dir = fs::temp_directory_path() / ("tethersim_shard_fuzz_" + std::to_string(::getpid()));
  fs::create_directories(g_dir);
  const fs::path camp = g_dir / "c.toml";
  std::ofstream(camp) << "[campaign]\ncase = \"" TETHERSIM_SOURCE_DIR "/cases/paper_closed_loop.toml\"\n"
                      << "samples = 4\nseed = 9\nmodels = [\"single_spring\", \"lumped\"]\nlumped_segments = 2\n"
                      << "set = [\"simulation.t_end=0.05\"]\n[[dispersion]]\nkey = \"target.mass\"\n"
                      << "distribution = \"uniform\"\nmin = 90.0\nmax = 110.0\n";
  const Campaign c = read_campaign(camp.string());
  SweepOptions opt;
  opt.output = (g_dir / "shard.h5").string();
  run_sweep(c, opt);
  g_shard = opt.output;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tethersim;
  if (size > 16 * 64) return 0;
  const std::string copy = (g_dir / "edited.h5").string(), out = (g_dir / "merged.h5").string();
  fs::copy_file(g_shard, copy, fs::copy_options::overwrite_existing);
  {
    const hid_t f = H5Fopen(copy.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    if (f < 0) std::abort();
    for (size_t at = 0; at + 16 <= size; at += 16) {
      const uint8_t target = data[at], element = data[at + 1];
      long long iv;
      double dv;
      std::memcpy(&iv, data + at + 8, 8);
      std::memcpy(&dv, data + at + 8, 8);
      const size_t ni = sizeof kInts / sizeof *kInts, nd = sizeof kDoubles / sizeof *kDoubles;
      if (target < ni) {
        poke(f, kInts[target], H5T_NATIVE_LLONG, element, &iv);
      } else if (target < ni + nd) {
        poke(f, kDoubles[target - ni], H5T_NATIVE_DOUBLE, element, &dv);
      } else {
        const char* name = kAttributes[(target - ni - nd) % (sizeof kAttributes / sizeof *kAttributes)];
        const hid_t a = H5Aopen(f, name, H5P_DEFAULT);
        if (a >= 0) {
          H5Awrite(a, H5T_NATIVE_LLONG, &iv);
          H5Aclose(a);
        }
      }
    }
    H5Fclose(f);
  }
  try {
    merge_shards({copy}, out);
  } catch (const InputError&) {
    // expected for an edited shard
  }
  return 0;
}
