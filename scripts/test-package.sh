#!/usr/bin/env bash
# Builds the Debian package, installs it with dpkg -i, runs the main job from
# /usr/bin on a shipped case (HDF5 and its plot), reads the man page, and
# removes the package again, checking that nothing of it is left. Needs root.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
[[ $(id -u) -eq 0 ]] || { echo "test-package: needs root (dpkg -i)" >&2; exit 2; }
fail() { echo "test-package: $*" >&2; exit 1; }
deb="$("$root/scripts/package.sh")"
echo "test-package: $(basename "$deb"): $(dpkg-deb -f "$deb" Depends)"
dpkg-deb -f "$deb" Depends | grep -q libsundials-ida || fail "Depends lacks SUNDIALS"
if dpkg-query -W -f='${Status}' tethersim 2>/dev/null | grep -q "install ok installed"; then dpkg -r tethersim >/dev/null; fi
dpkg -i "$deb" >/dev/null
work="$(mktemp -d)"
trap 'rm -rf "$work"; dpkg -r tethersim >/dev/null 2>&1 || true' EXIT
cd "$work"
[[ "$(command -v tethersim)" == /usr/bin/tethersim ]] || fail "tethersim is not /usr/bin/tethersim"
tethersim --version
tethersim run /usr/share/tethersim/cases/paper_closed_loop.toml -o run.h5 --json > run.json
/usr/share/tethersim/scripts/plot_run.py run.h5 -o run.png
[[ -s run.h5 && -s run.png ]] || fail "the main job wrote no file"
if dpkg -L tethersim | grep -q 'dist-packages/tethersim.*\.so$'; then
  /usr/bin/python3 -c "import tethersim; tethersim.run(tethersim.read_case('/usr/share/tethersim/cases/paper_closed_loop.toml', {'simulation.t_end': 1.0}))" ||
    fail "import tethersim from /usr/bin/python3"
fi
MANWIDTH=100 man tethersim 2>/dev/null | grep -q "tethersim sweep" || fail "man tethersim shows no page"
[[ -f /usr/share/bash-completion/completions/tethersim ]] || fail "no bash completion"
dpkg -r tethersim >/dev/null
[[ ! -e /usr/bin/tethersim && ! -e /usr/share/tethersim && ! -e /usr/share/man/man1/tethersim.1.gz ]] &&
  ! compgen -G "/usr/lib/python3/dist-packages/tethersim*" > /dev/null ||
  fail "files left after dpkg -r"
echo "test-package: installed, ran the main job from /usr/bin, read man tethersim, removed cleanly"
