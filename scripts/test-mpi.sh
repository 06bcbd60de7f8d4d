#!/usr/bin/env bash
# Builds tethersim with MPI campaigns (-DTETHERSIM_MPI=ON, Debian's Open MPI)
# in build-mpi/ (or $TETHERSIM_MPI_BUILD_DIR) and runs the mpirun tests
# (label mpi) on it. Only the binary is built: those tests drive it through
# mpirun (tests/mpi/mpi_test.sh), and the rest of the suite runs in the plain
# and sanitizer builds.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TETHERSIM_MPI_DEPS=1 "$root/scripts/install-deps.sh"
build="${TETHERSIM_MPI_BUILD_DIR:-$root/build-mpi}"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release -DTETHERSIM_MPI=ON -DTETHERSIM_BUILD_BENCH=OFF \
      -DTETHERSIM_PYTHON=OFF >/dev/null
cmake --build "$build" -j "$(nproc)" --target tethersim
cd "$build"
# mpirun refuses root unless told; CI runs as root.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
ctest --output-on-failure -j "$(nproc)" -L mpi
