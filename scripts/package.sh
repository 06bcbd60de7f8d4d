#!/usr/bin/env bash
# Builds the Debian package of tethersim: configures and builds build/ (or
# $TETHERSIM_BUILD_DIR) and runs CPack's DEB generator there. Prints the
# path of the .deb. Needs dpkg-dev (dpkg-shlibdeps), installed if missing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${TETHERSIM_BUILD_DIR:-$root/build}"
TETHERSIM_PACKAGE_DEPS=1 "$root/scripts/install-deps.sh" >&2
"$root/scripts/build.sh" >&2
cd "$build"
rm -f tethersim_*.deb
cpack -G DEB >&2
ls "$build"/tethersim_*.deb
