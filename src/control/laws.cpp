/// The table of control laws behind `controller.type`: a law's factory is
/// declared and listed here, and nowhere else (include/tethersim/control/law.hpp).
#include <stdexcept>

#include "tethersim/control/law.hpp"

namespace tethersim {

const ControlLaw& double_loop_law();   // double_loop.cpp
const ControlLaw& payout_brake_law();  // payout_brake.cpp

namespace {

/// Every law, the default (`controller.type`'s) first.
const std::vector<const ControlLaw*>& laws() {
  static const std::vector<const ControlLaw*> all{&double_loop_law(), &payout_brake_law()};
  return all;
}

}  // namespace

const ControlLaw& control_law(const std::string& type) {
  for (const ControlLaw* l : laws())
    if (type == l->name()) return *l;
  std::string known;
  for (const ControlLaw* l : laws()) known += std::string(known.empty() ? "" : ", ") + "\"" + l->name() + "\"";
  throw std::invalid_argument("unknown controller.type; expected one of " + known);
}

std::vector<std::string> control_law_names() {
  std::vector<std::string> out;
  for (const ControlLaw* l : laws()) out.emplace_back(l->name());
  return out;
}

}  // namespace tethersim
