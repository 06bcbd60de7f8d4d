#!/usr/bin/env bash
# Every campaign plot script on one campaign with variants, a grid and
# failed runs (a step budget of 100 for some draws): plot_campaign.py,
# plot_controllers.py, plot_tumbling.py, and plot_run.py on a kept run.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cat > "$work/c.toml" <<TOML
[campaign]
case = "$root/cases/capture_tumbling.toml"
samples = 3
seed = 11
models = ["single_spring", "lumped"]
lumped_segments = 4
keep = ["first:6", "lost"]
set = ["simulation.t_end=2"]
[[variant]]
name = "paper"
[[variant]]
name = "slow"
set = ["controller.outer_gain=10"]
[[dispersion]]
key = "target.angular_velocity[0]"
distribution = "uniform"
min = -0.1
max = 0.1
[[dispersion]]
key = "target.angular_velocity[1]"
distribution = "uniform"
min = -0.1
max = 0.1
[[dispersion]]
key = "target.angular_velocity[2]"
distribution = "uniform"
min = -0.1
max = 0.1
[[dispersion]]
key = "simulation.max_steps"
distribution = "choice"
values = [100, 5000000]
[[grid]]
key = "target.mass"
values = [80.0, 120.0]
TOML
"$bin" sweep "$work/c.toml" -o "$work/c.h5" --threads 2 --quiet
/usr/bin/python3 - "$work/c.h5" <<'PY'
import sys, h5py
f = h5py.File(sys.argv[1])
assert any((f[f"samples/{a}/status"][:] != 0).any() for a in f.attrs["arms"].decode().split(",")), "no failed run"
assert "grid_point" in f["samples"] and "variants" in f.attrs
PY
png() { [[ "$(head -c 8 "$1" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] && (( $(stat -c %s "$1") > 20000 )) ||
          { echo "not a PNG or too small: $1"; exit 1; }; }
/usr/bin/python3 "$root/scripts/plot_campaign.py" "$work/c.h5" -o "$work/campaign" --arm slow.lumped
for f in histograms outcomes scatter breakdown; do png "$work/campaign/$f.png"; done
/usr/bin/python3 "$root/scripts/plot_controllers.py" "$work/c.h5" -o "$work/controllers.png" > "$work/controllers.md"
png "$work/controllers.png"
(( $(grep -c '^| c |' "$work/controllers.md") == 4 )) || { cat "$work/controllers.md"; echo "controllers table"; exit 1; }
/usr/bin/python3 "$root/scripts/plot_tumbling.py" "$work/c.h5" -o "$work/tumbling.png" > "$work/tumbling.md"
png "$work/tumbling.png"
# The first kept run of a variant's lumped arm (sample 0 may have failed: a failed run keeps no series).
read -r sample arm < <(/usr/bin/python3 - "$work/c.h5" <<'PY'
import sys, h5py
f = h5py.File(sys.argv[1])
print(*min((int(i), a) for i in f["runs"] for a in f["runs"][i] if a == "slow.lumped"))
PY
)
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/c.h5" --sample "$sample" --arm "$arm" -o "$work/run.png"
png "$work/run.png"
echo "plot_every_script_test: ok"
