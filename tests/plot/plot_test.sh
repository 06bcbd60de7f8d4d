#!/usr/bin/env bash
# The plot script draws a run file into a PNG: single spring and lumped tether.
set -euo pipefail
bin="$1"; root="$2"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT
"$bin" run "$root/cases/paper_closed_loop.toml" --set simulation.t_end=2 -o "$work/cl.h5" 2>/dev/null
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/cl.h5" -o "$work/cl.png"
"$bin" run "$root/cases/paper_open_loop.toml" --set simulation.t_end=2 --set tether.segments=4 -o "$work/lumped.h5" 2>/dev/null
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/lumped.h5" -o "$work/lumped.png"
for f in "$work/cl.png" "$work/lumped.png"; do
  # PNG signature and a non-trivial size
  [[ "$(head -c 8 "$f" | od -An -tx1 | tr -d ' \n')" == "89504e470d0a1a0a" ]] || { echo "not a PNG: $f"; exit 1; }
  (( $(stat -c %s "$f") > 20000 )) || { echo "PNG too small: $f"; exit 1; }
done
# A time window, and a kept run straight from a campaign file.
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/cl.h5" -o "$work/window.png" --window 0:0.5
cat > "$work/c.toml" <<TOML
[campaign]
case = "$root/cases/paper_closed_loop.toml"
samples = 2
models = ["single_spring", "lumped"]
lumped_segments = 4
keep = ["first:1"]
set = ["simulation.t_end=1"]
TOML
"$bin" sweep "$work/c.toml" -o "$work/c.h5" --threads 2 --quiet
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/c.h5" --sample 0 --arm lumped -o "$work/kept.png"
for f in "$work/window.png" "$work/kept.png"; do
  (( $(stat -c %s "$f") > 20000 )) || { echo "PNG too small: $f"; exit 1; }
done
# A sample the file does not keep, a campaign file without --sample, a bad
# window: exit 2 with the way on.
set +e
/usr/bin/python3 "$root/scripts/plot_run.py" "$work/c.h5" --sample 1 -o "$work/x.png" 2>"$work/err"; rc=$?
set -e
(( rc == 2 )) && grep -q "tethersim rerun" "$work/err" || { echo "unkept sample: rc $rc, $(cat "$work/err")"; exit 1; }
for bad in "$work/c.h5" "$work/cl.h5 --window 2:1" "$work/cl.h5 --window 50:60"; do
  set +e
  /usr/bin/python3 "$root/scripts/plot_run.py" $bad -o "$work/x.png" 2>/dev/null; rc=$?
  set -e
  (( rc == 2 )) || { echo "accepted or not exit 2 ($rc): $bad"; exit 1; }
done
# A missing file is a clear error, exit 2.
if /usr/bin/python3 "$root/scripts/plot_run.py" "$work/missing.h5" -o "$work/x.png" 2>/dev/null; then
  echo "missing input accepted"; exit 1
fi
# A figure is written whole or not at all: a device node is refused (exit 2)
# and left alone, a failed write (a bad input) leaves the previous figure as
# it was, and no temporary stays beside it.
if /usr/bin/python3 "$root/scripts/plot_run.py" "$work/cl.h5" -o /dev/full 2>"$work/err"; then
  echo "a device node accepted as the figure"; exit 1
fi
grep -q "not a regular file" "$work/err" || { echo "no reason given: $(cat "$work/err")"; exit 1; }
[[ -c /dev/full ]] || { echo "/dev/full replaced"; exit 1; }
cp "$work/cl.png" "$work/before.png"
printf 'not hdf5' > "$work/bad.h5"
if /usr/bin/python3 "$root/scripts/plot_run.py" "$work/bad.h5" -o "$work/cl.png" 2>/dev/null; then
  echo "a bad run file accepted"; exit 1
fi
cmp -s "$work/cl.png" "$work/before.png" || { echo "the previous figure was changed by a failed plot"; exit 1; }
# A write that fails inside savefig (an unknown format) removes its temporary
# and keeps the previous figure.
if PYTHONPATH="$root/scripts" /usr/bin/python3 - "$work/cl.png" <<'PY' 2>/dev/null
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from atomic_output import save_figure
save_figure(plt.figure(), sys.argv[1], format="no-such-format")
PY
then
  echo "a failed savefig reported success"; exit 1
fi
cmp -s "$work/cl.png" "$work/before.png" || { echo "the previous figure was changed by a failed write"; exit 1; }
if ls -A "$work" | grep -q '^\.'; then echo "temporaries left: $(ls -A "$work")"; exit 1; fi
echo "plot_test: ok"
