#pragma once
/// @file xdmf.hpp
/// An XDMF sidecar of a run file, for ParaView: it points into the run
/// file's datasets (hyperslabs joined per time step, no copy of the data)
/// and describes, per stored time step, the tether as line cells from the
/// platform through the live beads to the target, with the segment tension
/// as cell data and the node velocity as point data, and the two bodies as
/// points.
#include <string>

namespace tethersim {

/// Writes `xdmf_path` for the run file `run_h5` (referenced by its file
/// name, so keep the two side by side), every `stride`-th stored sample.
/// InputError when `run_h5` is not a run file; RunError on a failed write.
void write_xdmf(const std::string& run_h5, const std::string& xdmf_path, int stride = 1);

}  // namespace tethersim
