#!/usr/bin/env bash
# The README's walkthrough ("Your first case and your first campaign"), run
# as written: every sh block of the section, in order, in a scratch
# directory holding the source tree's build/, cases/ and scripts/.
set -euo pipefail
bin="$(realpath "$1")"; root="$(realpath "$2")"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
mkdir -p "$work/build"
ln -s "$bin" "$work/build/tethersim"
ln -s "$root/cases" "$work/cases"
ln -s "$root/scripts" "$work/scripts"
awk '/^## Your first case and your first campaign/{f=1; next} f && /^## /{exit}
     f && /^```sh/{g=1; next} g && /^```/{g=0; next} g' "$root/README.md" > "$work/walk.sh"
(( $(grep -c 'tethersim' "$work/walk.sh") >= 8 )) || { echo "the walkthrough was not found:"; cat "$work/walk.sh"; exit 1; }
(cd "$work" && bash -euo pipefail walk.sh) > "$work/out.txt" 2> "$work/err.txt" || {
  tail -30 "$work/err.txt"; echo "the walkthrough failed"; exit 1; }
for f in first.h5 first.json first.png heavier.h5 my_campaign.h5 my_campaign.html sample3.h5 sample3.toml \
         sample3.json sample3.png my_plots/outcomes.png; do
  [[ -s "$work/$f" ]] || { echo "the walkthrough did not write $f"; exit 1; }
done
grep -q "reproduced bit for bit" "$work/err.txt" || { echo "rerun did not reproduce its sample"; exit 1; }
# What the text says: the first run's peak; the heavier case took its
# overrides; the exported case alone gives the rerun's metrics.
/usr/bin/python3 - "$work" <<'PY'
import json, sys
import h5py
w = sys.argv[1]
first, heavier = json.load(open(f"{w}/first.json")), json.load(open(f"{w}/heavier.json"))
assert abs(first["peak_tension_N"] - 40.9) < 0.05, first["peak_tension_N"]
assert abs(heavier["initial_delta_v_mps"] - 1.5) < 1e-12, heavier["initial_delta_v_mps"]
alone = json.load(open(f"{w}/sample3.json"))
f = h5py.File(f"{w}/my_campaign.h5")
k = list(f["samples/index"][:]).index(3)
assert alone["peak_tension_N"] == f["samples/lumped/peak_tension_N"][k], (alone["peak_tension_N"],)
PY
echo "readme_walkthrough_test: ok"
