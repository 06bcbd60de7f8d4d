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
# A missing file is a clear error, exit 2.
if /usr/bin/python3 "$root/scripts/plot_run.py" "$work/missing.h5" -o "$work/x.png" 2>/dev/null; then
  echo "missing input accepted"; exit 1
fi
echo "plot_test: ok"
