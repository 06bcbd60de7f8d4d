#pragma once
/// @file run_writer.hpp
/// The HDF5 run file of SPEC.md. Only run_writer.cpp includes HDF5.
///
/// The file is written to a temporary file beside the target and renamed
/// over it only when complete: a failed or killed run never leaves a partial
/// file at the output path, and an existing file is replaced only by a
/// complete one.
#include <string>

#include "tethersim/model.hpp"
#include "tethersim/simulation.hpp"
#include "tethersim/linearize.hpp"

namespace tethersim {

/// Throws InputError when the output's directory does not exist or is not
/// writable; call before a run so bad paths fail fast.
void check_output_path(const std::string& path);

/// Writes the run file; throws RunError on any HDF5 or file-system failure.
void write_run_file(const std::string& path, const Case& c, const RunResult& r);

/// Bode data of W(s) (`tethersim linearize -o`): /frequency (nf) rad/s,
/// /magnitude and /phase (nf, 2, 2), entry (i, j) = W_ij(j omega).
void write_bode_file(const std::string& path, const Case& c, const std::vector<std::vector<Rational>>& W);

}  // namespace tethersim
