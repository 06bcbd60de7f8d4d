#!/usr/bin/env bash
# Builds tethersim with AddressSanitizer and UndefinedBehaviorSanitizer
# (g++) and runs the whole test suite under them.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${TETHERSIM_ASAN_BUILD_DIR:-$root/build-asan}"
"$root/scripts/install-deps.sh"
# Line tables only (-g1): the sanitizers' reports keep file and line, and the
# build compiles about a third faster than with full debug information. -O1,
# AddressSanitizer's recommended level: the build was most of CI's time.
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTETHERSIM_SANITIZE=ON \
      -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
      -DTETHERSIM_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" -j "$(nproc)"
cd "$build"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
ctest --output-on-failure -j "$(nproc)"
