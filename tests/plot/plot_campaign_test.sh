#!/usr/bin/env bash
# The campaign plot script draws every figure of a small grid + Monte Carlo
# campaign with both models.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cat > "$work/c.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 2
seed = 5
models = ["single_spring", "lumped"]
lumped_segments = 4
set = ["simulation.t_end=3"]
[[dispersion]]
key = "target.velocity[1]"
distribution = "normal"
mean = 0.0
std = 0.1
[[grid]]
key = "target.mass"
values = [50.0, 100.0, 200.0]
[[grid]]
key = "controller.outer_gain"
values = [10.0, 20.0]
TOML
"$bin" sweep "$work/c.toml" -o "$work/c.h5" --threads 2 --quiet
/usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/c.h5" -o "$work/plots"
for f in histograms outcomes scatter breakdown; do
  p="$work/plots/$f.png"
  [[ "$(head -c 8 "$p" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] || { echo "not a PNG: $p"; exit 1; }
  (( $(stat -c %s "$p") > 20000 )) || { echo "PNG too small: $p"; exit 1; }
done
# Variants, a grid and failed runs (a step budget of 100 for some draws),
# the scatter of a chosen arm.
cat > "$work/v.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 3
seed = 2
models = ["single_spring", "lumped"]
lumped_segments = 4
set = ["simulation.t_end=2"]
[[variant]]
name = "paper"
[[variant]]
name = "slow"
set = ["controller.outer_gain=10"]
[[dispersion]]
key = "simulation.max_steps"
distribution = "choice"
values = [100, 5000000]
[[grid]]
key = "target.mass"
values = [50.0, 100.0]
[[grid]]
key = "tether.damping"
values = [0.6, 1.2]
TOML
"$bin" sweep "$work/v.toml" -o "$work/v.h5" --threads 2 --quiet
/usr/bin/python3 - "$work/v.h5" <<'PY'
import sys, h5py
f = h5py.File(sys.argv[1])
assert (f["samples/paper.lumped/status"][:] != 0).any(), "no failed run: the test needs one"
PY
/usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/v.h5" -o "$work/vplots" --arm slow.single_spring
for f in histograms outcomes scatter breakdown; do
  (( $(stat -c %s "$work/vplots/$f.png") > 20000 )) || { echo "PNG too small: $f"; exit 1; }
done
if /usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/v.h5" -o "$work/x" --arm nosuch 2>/dev/null; then
  echo "an unknown --arm accepted"; exit 1
fi
# A Sobol design draws its indices too, and a subset simulation its levels.
braked='set = ["tether.damping=0", "simulation.t_end=1.5", "controller.enabled=false", "drum.brake=true", "tether.fracture_tension=420"]
[[dispersion]]
key = "target.velocity[0]"
distribution = "normal"
mean = -2.0
std = 0.2
[[dispersion]]
key = "target.mass"
distribution = "uniform"
min = 90.0
max = 110.0'
printf '[campaign]\ncase = "%s"\nmethod = "sobol"\nsamples = 16\nmodels = ["single_spring"]\nloss = ["rupture"]\n%s\n' \
  "$root/cases/paper_open_loop.toml" "$braked" > "$work/sobol.toml"
printf '[campaign]\ncase = "%s"\nmethod = "subset"\nsamples = 100\nmodels = ["single_spring"]\nloss = ["rupture"]\n%s\n' \
  "$root/cases/paper_open_loop.toml" "$braked" > "$work/subset.toml"
"$bin" sweep "$work/sobol.toml" -o "$work/sobol.h5" --threads 2 --quiet
"$bin" sweep "$work/subset.toml" -o "$work/subset.h5" --threads 2 --quiet
/usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/sobol.h5" -o "$work/sobol"
/usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/subset.h5" -o "$work/subset"
for p in "$work/sobol/sobol.png" "$work/subset/rare.png"; do
  [[ "$(head -c 8 "$p" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] || { echo "not a PNG: $p"; exit 1; }
  (( $(stat -c %s "$p") > 20000 )) || { echo "PNG too small: $p"; exit 1; }
done
if /usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/missing.h5" -o "$work/x" 2>/dev/null; then
  echo "missing input accepted"; exit 1
fi
echo "plot_campaign_test: ok"
