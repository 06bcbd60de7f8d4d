#!/usr/bin/env bash
# Builds tethersim with MPI campaigns (-DTETHERSIM_MPI=ON, Debian's Open MPI)
# in build-mpi/ (or $TETHERSIM_MPI_BUILD_DIR) and runs the whole suite
# there, the mpirun tests (label mpi) included.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TETHERSIM_MPI_DEPS=1 "$root/scripts/install-deps.sh"
build="${TETHERSIM_MPI_BUILD_DIR:-$root/build-mpi}"
TETHERSIM_BUILD_DIR="$build" "$root/scripts/build.sh" -DTETHERSIM_MPI=ON -DTETHERSIM_BUILD_BENCH=OFF -DTETHERSIM_PYTHON=OFF
cd "$build"
# mpirun refuses root unless told; CI runs as root.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
ctest --output-on-failure -j "$(nproc)"
