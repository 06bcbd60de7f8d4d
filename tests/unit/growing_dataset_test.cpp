// The run file's growing datasets: rows gathered into whole chunks, deflated
// by any thread and written with HDF5's direct chunk write, read back through
// HDF5's own filter pipeline exactly as they were appended.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "io/hdf5_io.hpp"

namespace tethersim::h5 {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A block of `rows` rows of `width` x comps values (comps = 1: a row of
/// `width`, the per-segment series; 3: of `width` vectors, the per-bead ones),
/// value (t, b, k) = t 1000 + b 10 + k.
struct Block {
  hsize_t rows, width;
};

std::vector<double> block_values(hsize_t first_row, const Block& b, hsize_t comps) {
  std::vector<double> v;
  for (hsize_t t = 0; t < b.rows; ++t)
    for (hsize_t i = 0; i < b.width; ++i)
      for (hsize_t k = 0; k < comps; ++k) v.push_back(static_cast<double>((first_row + t) * 1000 + i * 10 + k));
  return v;
}

std::vector<double> read_all(hid_t ds, hsize_t n) {
  std::vector<double> v(n);
  check(H5Dread(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "reading");
  return v;
}

/// Works the queue's chunks on two threads, as RunFileWriter's end does.
void work_on_two_threads(ChunkQueue& q) {
  std::thread other([&] { q.work_until_closed(); });
  q.work_until_closed();
  other.join();
}

// Blocks of uneven rows (one row, more than a chunk, a chunk's remainder),
// widening mid-chunk from 2 to 7 per-bead vectors or per-segment values
// (four chunks across) and one narrower block: every cell reads back as
// appended, NaN where no block wrote, through the deflate filter HDF5 itself
// applies on reading.
TEST(GrowingDataset, UnevenAndWideningBlocksReadBackAsAppended) {
  const std::vector<Block> blocks = {{50, 2}, {700, 2}, {1, 4}, {333, 4}, {1200, 7}, {5, 3}, {17, 7}};
  for (const hsize_t comps : {3, 1}) {
    SCOPED_TRACE(comps == 3 ? "rows of vectors" : "rows of values");
    CoreFile file;
    ChunkQueue q;
    auto shape = [&](hsize_t rows, hsize_t width) {
      std::vector<hsize_t> d = {rows, width};
      if (comps == 3) d.push_back(3);
      return d;
    };
    hsize_t total = 0, widest = 0;
    {
      const std::vector<hsize_t> first = shape(0, 2), row0(first.begin() + 1, first.end());
      GrowingDataset d(file.get(), "x", row0, 50, "m", kNaN, q);
      for (const Block& b : blocks) {
        d.append(shape(b.rows, b.width), block_values(total, b, comps));
        total += b.rows;
        widest = std::max(widest, b.width);
      }
      d.flush();
      q.close();
      work_on_two_threads(q);
    }
    std::vector<double> expected(total * widest * comps, kNaN);
    hsize_t t0 = 0;
    for (const Block& b : blocks) {
      const std::vector<double> v = block_values(t0, b, comps);
      const hsize_t w = b.width * comps;
      for (hsize_t t = 0; t < b.rows; ++t)
        std::copy(v.begin() + static_cast<long>(t * w), v.begin() + static_cast<long>((t + 1) * w),
                  expected.begin() + static_cast<long>((t0 + t) * widest * comps));
      t0 += b.rows;
    }
    Handle ds(H5Dopen2(file.get(), "x", H5P_DEFAULT), H5Dclose, "opening x");
    ASSERT_EQ(dataset_dims(file.get(), "x"), shape(total, widest));
    const std::vector<double> got = read_all(ds.get(), expected.size());
    for (size_t i = 0; i < got.size(); ++i) {
      if (std::isnan(expected[i]))
        ASSERT_TRUE(std::isnan(got[i])) << "cell " << i << " holds " << got[i];
      else
        ASSERT_EQ(got[i], expected[i]) << "cell " << i;
    }
    // Several chunks along time and across the row, deflated.
    Handle dcpl(H5Dget_create_plist(ds.get()), H5Pclose, "plist");
    hsize_t chunk[3];
    ASSERT_EQ(H5Pget_chunk(dcpl.get(), 3, chunk), comps == 3 ? 3 : 2);
    EXPECT_LT(chunk[0], total);
    EXPECT_LT(chunk[1], widest);
    unsigned flags = 0, config = 0;
    size_t nelmts = 0;
    char name[16];
    EXPECT_EQ(H5Pget_filter2(dcpl.get(), 0, &flags, &nelmts, nullptr, sizeof name, name, &config), H5Z_FILTER_DEFLATE);
  }
}

// Doubles of random bits do not deflate: such a chunk is stored as it is,
// with the filter marked skipped, and reads back bit for bit.
TEST(GrowingDataset, ChunksDeflateCannotShrinkAreStoredRaw) {
  CoreFile file;
  ChunkQueue q;
  std::mt19937_64 bits(20261216);
  const hsize_t rows = 8192;  // one whole chunk (the hint below) of random bits
  std::vector<double> v(rows);
  for (double& x : v) {
    do {
      const uint64_t u = bits();
      std::memcpy(&x, &u, sizeof x);
    } while (std::isnan(x));
  }
  {
    GrowingDataset d(file.get(), "noise", {}, rows, "-", 0.0, q);
    d.append({rows}, v);
    d.flush();
    q.close();
    q.work_until_closed();
  }
  Handle ds(H5Dopen2(file.get(), "noise", H5P_DEFAULT), H5Dclose, "opening noise");
  const std::vector<double> got = read_all(ds.get(), rows);
  EXPECT_EQ(std::memcmp(got.data(), v.data(), rows * sizeof(double)), 0);
  unsigned mask = 0;
  hsize_t offset[1];
  haddr_t addr = 0;
  hsize_t size = 0;
  Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
  ASSERT_GE(H5Dget_chunk_info(ds.get(), space.get(), 0, offset, &mask, &addr, &size), 0);
  EXPECT_EQ(mask, 1u) << "the deflate filter is marked skipped";
  EXPECT_EQ(size, rows * sizeof(double)) << "a raw chunk keeps its size";
}

}  // namespace
}  // namespace tethersim::h5
