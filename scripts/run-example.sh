#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds tethersim and runs the main job:
# the paper's closed-loop case (Fig. 4), writing HDF5 and a plot.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
out="${1:-$root/results}"
mkdir -p "$out"
case_file="$root/cases/paper_closed_loop.toml"
name="$(basename "$case_file" .toml)"
"${TETHERSIM_BUILD_DIR:-$root/build}/tethersim" run "$case_file" -o "$out/$name.h5" --json > "$out/$name.json"
/usr/bin/python3 "$root/scripts/plot_run.py" "$out/$name.h5" -o "$out/$name.png"
echo "run-example: wrote $out/$name.h5, $out/$name.json and $out/$name.png"
