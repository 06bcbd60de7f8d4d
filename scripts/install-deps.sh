#!/usr/bin/env bash
# Installs tethersim's build, test and plot dependencies from Debian's
# packages, only where missing. Runs apt-get as root (or through sudo).
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libsundials-dev libsuitesparse-dev libeigen3-dev libhdf5-dev
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev librandom123-dev
  libgtest-dev libbenchmark-dev libnlopt-cxx-dev
  python3-h5py python3-numpy python3-matplotlib python3-scipy
  python3-dev pybind11-dev python3-pybind11 python3-pytest
)
if [[ "${TETHERSIM_SANITIZE_DEPS:-0}" == 1 ]]; then
  packages+=(clang-14 libclang-rt-14-dev)
fi
if [[ "${TETHERSIM_VIEW_DEPS:-0}" == 1 ]]; then
  # ParaView's pvbatch under a virtual X server, ffmpeg for MP4 animations, and
  # headless Chromium to load and screenshot an HTML report.
  packages+=(paraview python3-paraview xvfb xauth ffmpeg chromium)
fi
if [[ "${TETHERSIM_PACKAGE_DEPS:-0}" == 1 ]]; then
  packages+=(dpkg-dev file man-db)
fi
if [[ "${TETHERSIM_MPI_DEPS:-0}" == 1 ]]; then
  packages+=(openmpi-bin libopenmpi-dev)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
