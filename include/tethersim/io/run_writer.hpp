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
#include <string>
#include <vector>

#include "tethersim/model.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/analysis/linearize.hpp"

namespace tethersim {

/// Throws InputError unless `path` can take the output: its directory
/// exists and is writable, its name fits the file system, and it is absent or
/// a regular file that is none of `inputs` (never a device node, FIFO,
/// socket or symbolic link). Call before a run so bad paths fail fast.
void check_output_path(const std::string& path, const std::vector<std::string>& inputs = {});

/// Writes the run file; throws RunError on any HDF5 or file-system failure,
/// and when `cancel` is set and true before the file is renamed into place.
void write_run_file(const std::string& path, const Case& c, const RunResult& r,
                    const std::atomic<bool>* cancel = nullptr);

/// The run file's contents under an HDF5 location (a file or a group):
/// the campaign file keeps runs under /runs/<index>/<model>. `loc` is an hid_t.
void write_run_group(long long loc, const Case& c, const RunResult& r);

/// Bode data of W(s) (`tethersim linearize -o`): /frequency (nf) rad/s,
/// /magnitude and /phase (nf, 2, 2), entry (i, j) = W_ij(j omega).
void write_bode_file(const std::string& path, const Case& c, const std::vector<std::vector<Rational>>& W,
                     const std::atomic<bool>* cancel = nullptr);

}  // namespace tethersim
