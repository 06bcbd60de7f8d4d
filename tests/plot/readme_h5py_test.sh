#!/usr/bin/env bash
# The README's h5py snippet for campaign files, run as written (its file
# name replaced) on a campaign with variants, where arms are VARIANT.MODEL.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cat > "$work/c.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 2
models = ["single_spring"]
set = ["simulation.t_end=2"]
[[variant]]
name = "paper"
[[variant]]
name = "slow"
set = ["controller.outer_gain=10"]
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 90.0
max = 110.0
TOML
"$bin" sweep "$work/c.toml" -o "$work/mc_robustness.h5" --threads 2 --quiet
awk '/^Read it with h5py:/{f=1; next} f && /^```python/{g=1; next} g && /^```/{exit} g' "$root/README.md" > "$work/snippet.py"
[[ -s "$work/snippet.py" ]] || { echo "no h5py snippet found in the README"; exit 1; }
(cd "$work" && /usr/bin/python3 snippet.py) > "$work/out.txt"
grep -q "^paper.single_spring " "$work/out.txt" && grep -q "^slow.single_spring " "$work/out.txt" || {
  echo "the snippet did not print both arms:"; cat "$work/out.txt"; exit 1; }
echo "readme_h5py_test: ok"
