#!/usr/bin/env bash
# The tumbling-campaign plot: its figure and table from a small campaign on
# cases/capture_tumbling.toml, and a clear refusal of a campaign that does
# not disperse the tumble.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
cat > "$work/t.toml" <<TOML
[campaign]
case = "$root/cases/capture_tumbling.toml"
samples = 3
seed = 7
models = ["single_spring"]
set = ["simulation.t_end=3", "target.attachment_angle_limit=0.2"]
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
key = "target.attachment[1]"
distribution = "uniform"
min = -0.5
max = 0.5
TOML
"$bin" sweep "$work/t.toml" -o "$work/t.h5" --threads 2 --quiet
/usr/bin/python3 "$root/scripts/plot_tumbling.py" "$work/t.h5" -o "$work/t.png" > "$work/table.md"
[[ "$(head -c 8 "$work/t.png" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] || { echo "not a PNG"; exit 1; }
(( $(stat -c %s "$work/t.png") > 20000 )) || { echo "PNG too small"; exit 1; }
grep -q "^| single_spring | 3 | " "$work/table.md" || { echo "no table row:"; cat "$work/table.md"; exit 1; }
# A campaign without the tumble's draws is refused with exit 2, naming what is missing.
cat > "$work/p.toml" <<TOML
[campaign]
case = "$root/cases/capture_tumbling.toml"
samples = 2
seed = 7
models = ["single_spring"]
set = ["simulation.t_end=1"]
[[dispersion]]
key = "target.attachment[1]"
distribution = "uniform"
min = -0.5
max = 0.5
TOML
"$bin" sweep "$work/p.toml" -o "$work/p.h5" --threads 2 --quiet
set +e
/usr/bin/python3 "$root/scripts/plot_tumbling.py" "$work/p.h5" -o "$work/p.png" 2> "$work/err" >/dev/null
code=$?
set -e
(( code == 2 )) && grep -q "target.angular_velocity" "$work/err" || { echo "expected exit 2 naming the draws, got $code"; cat "$work/err"; exit 1; }
[[ ! -e "$work/p.png" ]] || { echo "a figure was written for a refused input"; exit 1; }
echo "plot_tumbling_test: ok"
