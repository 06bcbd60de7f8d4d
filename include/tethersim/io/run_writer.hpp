#pragma once
/// @file run_writer.hpp
/// The HDF5 run file (README, "HDF5 run file"). Only the writers in src/io
/// include HDF5 (through src/io/hdf5_io.hpp).
///
/// The file is written to a temporary file beside the target and renamed
/// over it only when complete: a failed or killed run never leaves a partial
/// file at the output path, and an existing file is replaced only by a
/// complete one.
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "tethersim/model.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/analysis/linearize.hpp"

namespace tethersim {

/// Call first in a program, before any HDF5 call: HDF5 is told not to close
/// its files at exit. A file whose close failed (a full disk under the
/// campaign file) is left half-closed, and HDF5's exit handler would crash
/// on it; the system closes every file at exit, and the temporary file of a
/// failed write is removed by its writer before that.
void prepare_hdf5();

/// Throws InputError unless `path` can take the output: its directory
/// exists and is writable, its name fits the file system, and it is absent or
/// a regular file that is none of `inputs` (never a device node, FIFO,
/// socket or symbolic link). Call before a run so bad paths fail fast.
void check_output_path(const std::string& path, const std::vector<std::string>& inputs = {});

/// Writes `text` to `path` whole or not at all: a temporary file beside it,
/// synced and renamed over it (an interrupt or a full disk leaves the old file).
void write_text_file(const std::string& path, const std::string& text, const std::atomic<bool>* cancel = nullptr);

/// One time series of a run file: its path in the file ("tether/tension_drum"),
/// its shape (time first), its values in row-major order and its unit. Views
/// point into the RunResult (which must outlive them); the padded per-bead
/// and per-segment arrays are owned. The run file and the Python module
/// both take their series from here, under the same names.
struct SeriesDataset {
  std::string path;
  std::vector<size_t> shape;
  const std::vector<double>* view = nullptr;
  std::vector<double> owned;
  std::string unit;
  const std::vector<double>& values() const { return view ? *view : owned; }
};
std::vector<SeriesDataset> series_datasets(const RunResult& r);
std::vector<SeriesDataset> series_datasets(const TimeSeries& s);

/// The run file, written as the run goes: simulate() hands it the stored
/// time series in blocks (RunOptions::series_sink), and finish() adds the
/// events, the solver's counters and the summary and puts the file in place
/// (README, "HDF5 run file"). The blocks are written and deflated on a
/// thread of the writer's own while the run goes on. The file is built in
/// memory and renamed into place only when complete; a writer destroyed
/// before finish() leaves no file and the path as it was. Memory: the
/// compressed file and two blocks.
class RunFileWriter final : public SeriesSink {
 public:
  /// `expected_values`: the values the series are expected to hold
  /// (expected_stored_values; 0 when unknown), which sizes the in-memory image's growth.
  explicit RunFileWriter(std::string path, const std::atomic<bool>* cancel = nullptr, double expected_values = 0.0);
  ~RunFileWriter() override;
  RunFileWriter(const RunFileWriter&) = delete;
  RunFileWriter& operator=(const RunFileWriter&) = delete;
  /// Takes the block's samples once the previous block is written; throws
  /// the writer's failure, which stops the run.
  void append(TimeSeries& block) override;
  /// The block size (RunOptions::series_block_values) for a run expected to
  /// store `expected_values`: about an eighth of the run, so most of it is
  /// written while the run goes on, from 16 Ki to kSinkBlockValues values.
  static double block_values(double expected_values);
  /// Appends what is left in r.series, writes the rest of the file and
  /// renames it into place; throws RunError on any HDF5 or file-system failure,
  /// and when `cancel` is set and true before the rename.
  void finish(const Case& c, const RunResult& r);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Writes the run file; throws RunError on any HDF5 or file-system failure,
/// and when `cancel` is set and true before the file is renamed into place.
void write_run_file(const std::string& path, const Case& c, const RunResult& r,
                    const std::atomic<bool>* cancel = nullptr);

/// The run file's contents under an HDF5 location (a file or a group):
/// the campaign file keeps runs under /runs/<index>/<model>. `loc` is an
/// hid_t; the series' chunks are deflated on `threads` threads.
void write_run_group(long long loc, const Case& c, const RunResult& r, int threads = 1);

/// Bode data of W(s) (`tethersim linearize -o`): /frequency (nf) rad/s,
/// /magnitude and /phase (nf, 2, 2), entry (i, j) = W_ij(j omega).
void write_bode_file(const std::string& path, const Case& c, const std::vector<std::vector<Rational>>& W,
                     const std::atomic<bool>* cancel = nullptr);

}  // namespace tethersim
