#pragma once
/// @file time_series.hpp
/// Appending one output sample of a run to its TimeSeries.
#include "tethersim/model/plant.hpp"
#include "tethersim/numerics/simulation.hpp"

namespace tethersim {

/// Appends the state y at time t (plant p, discrete state ds) to s;
/// `L_dep0` is the deployed length at t = 0 (the encoder's zero) [m].
void record_sample(const Plant& p, double t, const double* y, const DiscreteState& ds, double L_dep0, TimeSeries& s);

}  // namespace tethersim
