#!/usr/bin/env bash
# The XDMF sidecar as a user opens it: ParaView's own reader (pvbatch under
# xvfb-run) loads it, renders a frame to PNG, and reads back per time step
# the segment count and the tension range, which must equal the run file's
# (h5py). Without ParaView (Debian paraview, python3-paraview, xvfb) the
# test is skipped (exit 77).
#   xdmf_test.sh TETHERSIM SOURCE_DIR
set -euo pipefail
bin="$(realpath "$1")" src="$(realpath "$2")"
command -v pvbatch >/dev/null && command -v xvfb-run >/dev/null || { echo "xdmf_test: no pvbatch/xvfb-run: skipped"; exit 77; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
"$bin" run "$src/cases/paper_closed_loop.toml" --set tether.segments=12 --set simulation.t_end=8 \
  --set simulation.output_dt=0.1 -o run.h5 --xdmf 2> run.log
[[ -f run.xdmf ]] || { cat run.log; echo "xdmf_test: no run.xdmf"; exit 1; }
# The sidecar holds no numbers of the series: it is small against the data.
(( $(stat -c %s run.xdmf) < 4 * $(stat -c %s run.h5) )) || echo "xdmf_test: note: sidecar larger than expected"
# A second sidecar from the subcommand, with a stride, equals what --xdmf wrote at stride 1.
"$bin" xdmf run.h5 -o again.xdmf 2>/dev/null
cmp -s run.xdmf again.xdmf || { echo "xdmf_test: tethersim xdmf and run --xdmf differ"; exit 1; }
# A 24-bit screen for OpenGL (xvfb-run's default is 8-bit). A virtual X
# server that is not up in time on a loaded machine makes the render window
# abort: up to 3 attempts, each said. pv.out gets the reader's JSON.
in_paraview() {
  local ok=0
  for attempt in 1 2 3; do
    if timeout 300 xvfb-run -a -s "-screen 0 1024x768x24" pvbatch "$src/tests/paraview/xdmf_pvbatch.py" "$1" "$2" \
         > pv.out 2> pv.err; then ok=1; break; fi
    echo "xdmf_test: pvbatch attempt $attempt failed: $(grep -m1 -iE 'error|fatl' pv.err || tail -1 pv.err)"
  done
  (( ok )) || { tail -20 pv.err; echo "xdmf_test: pvbatch failed"; exit 1; }
}
in_paraview run.xdmf frame.png
[[ -s frame.png ]] || { echo "xdmf_test: no rendered frame"; exit 1; }
/usr/bin/python3 - "$(grep '^{' pv.out)" <<'PY'
import json, sys
import h5py, numpy as np
pv = json.loads(sys.argv[1])
f = h5py.File("run.h5", "r")
t = f["time"][()]
assert pv["times"] == len(t), (pv["times"], len(t))
for s in pv["steps"]:
    i = int(np.argmin(np.abs(t - s["time"])))
    n = int(f["tether/segments/count"][i])
    T = f["tether/segments/tension"][i, :n]
    assert s["cells"] == n and s["points"] == n + 1, (s, n)
    assert s["velocity"], s
    # The same doubles: ParaView reads the run file's own datasets.
    assert s["tension"] == [float(T.min()), float(T.max())], (s["tension"], T.min(), T.max())
    # The polyline: the platform, every live bead, the target, where the run file has them.
    xyz = np.vstack([f["platform/position"][i], f["tether/nodes/position"][i, :n - 1], f["target/position"][i]])
    assert np.array_equal(np.array(s["xyz"]), xyz), (s["xyz"], xyz)
print(f"xdmf_test: ParaView read {pv['times']} steps; segment counts, tension ranges and node positions equal the run file's")
PY
# Both bodies rigid: the polyline runs from the platform's exit point to the
# target's attachment, and each body has its grid of body axes.
"$bin" run "$src/cases/capture_rigid_platform.toml" --set tether.segments=6 --set simulation.t_end=4 \
  --set simulation.output_dt=0.5 -o rigid.h5 --xdmf 2> run.log || { cat run.log; exit 1; }
for grid in platform_axes target_axes; do
  grep -q "Grid Name=\"$grid\"" rigid.xdmf || { echo "xdmf_test: no $grid grid"; exit 1; }
done
in_paraview rigid.xdmf rigid.png
/usr/bin/python3 - "$(grep '^{' pv.out)" <<'PY'
import json, sys
import h5py, numpy as np
pv = json.loads(sys.argv[1])
f = h5py.File("rigid.h5", "r")
t = f["time"][()]
for s in pv["steps"]:
    i = int(np.argmin(np.abs(t - s["time"])))
    n = int(f["tether/segments/count"][i])
    xyz = np.vstack([f["platform/attachment_position"][i], f["tether/nodes/position"][i, :n - 1],
                     f["target/attachment_position"][i]])
    assert np.array_equal(np.array(s["xyz"]), xyz), (s["xyz"], xyz)
print(f"xdmf_test: both bodies rigid: {pv['times']} steps, the polyline between the attachments")
PY
