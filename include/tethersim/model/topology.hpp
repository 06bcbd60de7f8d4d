#pragma once
/// @file topology.hpp
/// Maps of a lumped tether's state between topologies: beads released or
/// absorbed at the drum, and the coarsening of a paid-out tether. Each is a
/// pure function of the two plants and the state, exact in mass and linear
/// momentum (README "Model", lumped tether at the drum).
#include <vector>

#include "tethersim/model/plant.hpp"

namespace tethersim {

/// The state of `from` on `to`, whose tether has k >= 1 more segments (k
/// beads released from segment 0) or one fewer (bead 1 absorbed). `taut`:
/// segment 0 is taut, so the released beads keep its strain rate.
std::vector<double> retopologise(const Plant& from, const Plant& to, const double* y, bool taut);

/// The nodes of `from` a coarsening keeps (platform first, target last).
std::vector<int> coarsened_nodes(const Plant& from, const double* y);

/// The state of `from` on `to`, whose nodes are `kept` (node indices of
/// `from`): removed beads go to their kept neighbours with their momentum.
std::vector<double> remove_beads(const Plant& from, const Plant& to, const double* y, const std::vector<int>& kept);

}  // namespace tethersim
