#pragma once
/// @file parts.hpp
/// The parts the Plant is assembled from, and their order.
///
/// A part owns some rows of the residual F(t, y, y') and the Jacobian entries
/// of its terms. It declares its blocks on the Assembly when it is built, and
/// at each evaluation adds its terms into F and its derivatives into the
/// slots of its blocks. Parts hold no state: a run's state is y, y' and the
/// DiscreteState, passed in every call with the Plant's derived quantities.
///
/// The order of plant_parts() is the order of every sum in F and J: a row
/// set by one part (the nodes' inertia, the drum and motor) and then added to
/// by the ones after it, so a part moves in the list only with a change of
/// results in the last bits.
///
/// Adding a part: its class and factory in its own file under src/model/,
/// its factory declared here and placed in plant_parts(), its parameters in
/// model.hpp and their keys in io/case_schema.cpp.
#include <memory>
#include <vector>

#include "tethersim/model/assembly.hpp"
#include "tethersim/model/plant.hpp"

namespace tethersim {

/// A segment shorter than this fraction of its rest length has no direction:
/// the residual reports a recoverable error so IDA retries a smaller step.
inline constexpr double kMinLengthFraction = 1e-9;
/// Below this separation (fraction of the initial deployed length) the line
/// between the bodies has no reliable direction; the initial one is used.
inline constexpr double kDirectionFraction = 1e-6;

/// What one evaluation sees.
struct Evaluation {
  double t;
  double cj;             ///< IDA's coefficient of dF/dy' (Jacobian only; 0 for the residual)
  const double* y;
  const double* yp;
  const DiscreteState& ds;
};

class Part {
 public:
  virtual ~Part() = default;
  /// Adds (or, for the part that owns a row first, sets) its terms of F.
  /// Returns 0, or > 0 when the state is outside its domain.
  virtual int residual(const Plant& p, const Evaluation& e, double* F) const = 0;
  /// Adds its terms of dF/dy + cj dF/dy' into the assembly's slots.
  virtual int jacobian(const Plant& p, const Evaluation& e, double* J) const = 0;
};

using PartPtr = std::unique_ptr<Part>;

// Each factory declares the part's blocks on `a` and returns it, or null
// when the case has no such part.
PartPtr make_node_inertia(const Plant& p, Assembly& a);    ///< r' - v and m v' (nodes.cpp)
PartPtr make_rigid_bodies(const Plant& p, Assembly& a);    ///< attitude and Euler's equations (rigid_bodies.cpp)
PartPtr make_orbit_load(const Plant& p, Assembly& a);      ///< the Hill-frame terms (loads.cpp)
PartPtr make_payout_flux(const Plant& p, Assembly& a);     ///< paid-out mass into node 1 (nodes.cpp)
PartPtr make_thrust(const Plant& p, Assembly& a);          ///< the platform's thrust along the tether (loads.cpp)
PartPtr make_kelvin_chain(const Plant& p, Assembly& a);    ///< the tether's segments (kelvin_chain.cpp)
PartPtr make_drum_motor(const Plant& p, Assembly& a);      ///< drum, motor, armature (drum_motor.cpp)
PartPtr make_drum_in_platform(const Plant& p, Assembly& a);  ///< a rigid platform's drum: a gyrostat (rigid_bodies.cpp)
PartPtr make_continuous_control(const Plant& p, Assembly& a);  ///< the control law's rows (continuous_control.cpp)

/// The plant's parts in the order of every sum.
inline std::vector<PartPtr> plant_parts(const Plant& p, Assembly& a) {
  std::vector<PartPtr> parts;
  for (auto make : {make_node_inertia, make_rigid_bodies, make_orbit_load, make_payout_flux, make_thrust, make_kelvin_chain,
                    make_drum_motor, make_drum_in_platform, make_continuous_control})
    if (PartPtr part = make(p, a)) parts.push_back(std::move(part));
  return parts;
}

}  // namespace tethersim
