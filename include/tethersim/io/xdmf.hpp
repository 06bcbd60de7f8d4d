#pragma once
/// @file xdmf.hpp
/// An XDMF sidecar of a run file, for ParaView: it points into the run
/// file's datasets (hyperslabs joined per time step, no copy of the data)
/// and describes, per stored time step, the tether as line cells from the
/// platform through the live beads to the target, with the segment tension
/// as cell data and the node velocity as point data, and the two bodies as
/// points.
#include <atomic>
#include <string>

namespace tethersim {

/// Writes `xdmf_path` for the run file `run_h5` (referenced by its path
/// relative to the sidecar's directory, so move the two together), every
/// `stride`-th record. The XML is streamed to a temporary file beside
/// `xdmf_path` and renamed over it when complete. InputError when `run_h5`
/// is not a regular file or not a run file; RunError on a failed write or
/// when `cancel` became true.
void write_xdmf(const std::string& run_h5, const std::string& xdmf_path, int stride = 1,
                const std::atomic<bool>* cancel = nullptr);

}  // namespace tethersim
