// The version strings; the commit comes from a header written at build time.
#include "tethersim/version.hpp"

#include "tethersim_build_version.hpp"

namespace tethersim {

const char* release_version() { return TETHERSIM_VERSION; }
const char* version() { return TETHERSIM_BUILD_VERSION; }

}  // namespace tethersim
