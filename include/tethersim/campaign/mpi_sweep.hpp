#pragma once
/// @file mpi_sweep.hpp
/// Campaigns over MPI ranks (`mpirun -np R tethersim sweep …`, build option
/// TETHERSIM_MPI). Rank 0 holds the sample list, hands samples out one at a
/// time to whichever thread of whichever rank is idle (a slow rank never
/// holds the rest), gathers the small per-sample result rows and alone writes
/// the checkpoint and the campaign file, so no parallel HDF5 is needed and the
/// datasets are bit-identical to a one-process run. Every rank's threads run
/// pure functions of (campaign, sample index); ranks share nothing else.
///
/// A checkpoint written by any number of ranks resumes on any other number.
#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

/// Rank and size of the job this process was started in, read from the
/// launcher's environment (Open MPI's mpirun, or a PMI launcher such as
/// MPICH's or Slurm's): {0, 1} when not started as an MPI job. Works in
/// every build, so a build without MPI can refuse to run as one of many
/// copies that would all write the same file.
struct LaunchedAs {
  int rank = 0, size = 1;
};
LaunchedAs launched_as();

/// Whether this build has MPI (TETHERSIM_MPI=ON).
bool mpi_built();

/// MPI for the life of the object: MPI_Init_thread (funneled: only the
/// thread that made the session calls MPI) and MPI_Finalize. Errors return
/// codes instead of aborting, so a lost rank becomes a message. Throws
/// RunError when the build has no MPI.
class MpiSession {
 public:
  MpiSession(int* argc, char*** argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }
  /// Ends every rank's process with `code` (when a peer is lost and
  /// MPI_Finalize would wait for it forever).
  [[noreturn]] void abort(int code) const;
  /// Rank 0: tells the other ranks, waiting to start, to go (0) or to end
  /// with exit code `code` (rank 0 failed first: a missing checkpoint, a
  /// bad output path). Once only; does nothing on the other ranks.
  void release_peers(int code) const;
  /// Whether an MPI call failed (a peer is lost): finalising would hang.
  bool failed() const;

 private:
  int rank_ = 0, size_ = 1;
  mutable bool released_ = false;
};

/// Rank 0: run_sweep with the samples spread over `opt.threads` threads on
/// every rank; returns the sweep's summary. Other ranks: run what rank 0
/// hands out and return a summary with `run_now` only; they touch no file.
/// An error on rank 0 before the samples start (a missing checkpoint for
/// --resume; the caller then calls release_peers) ends the other ranks too,
/// with `SweepSummary::peer_error` set to rank 0's exit code.
SweepSummary run_sweep_mpi(const Campaign& c, const SweepOptions& opt, const MpiSession& mpi);

}  // namespace tethersim
