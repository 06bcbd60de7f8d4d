#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds tethersim and runs the whole test
# suite through ctest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
cd "${TETHERSIM_BUILD_DIR:-$root/build}"
ctest --output-on-failure -j "$(nproc)"
