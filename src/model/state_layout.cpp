#include "tethersim/model/state_layout.hpp"

#include <stdexcept>

#include "tethersim/control/law.hpp"
#include "tethersim/model.hpp"

namespace tethersim {

StateLayout::StateLayout(int segments, int controller_states, std::array<bool, 2> rigid)
    : segments_(segments), controller_states_(controller_states), rigid_(rigid) {
  if (segments < 1) throw std::invalid_argument("StateLayout: segments must be >= 1");
  if (controller_states < 0) throw std::invalid_argument("StateLayout: negative controller states");
}

StateLayout::StateLayout(const Model& model)
    : StateLayout(model.tether.segments,
                  // Continuous control carries the law's states; sampled
                  // control holds them outside the DAE.
                  model.controller.enabled && model.controller.sample_rate_hz == 0.0
                      ? control_law(model.controller.type).states(model.controller)
                      : 0,
                  {model.platform.rigid(), model.target.rigid()}) {}

std::vector<double> StateLayout::differential_id() const {
  // Every state of this model is differential: positions, velocities, drum,
  // current, controller integrators and the bodies' attitudes and rates all
  // carry a time derivative.
  return std::vector<double>(static_cast<size_t>(size()), 1.0);
}

}  // namespace tethersim
