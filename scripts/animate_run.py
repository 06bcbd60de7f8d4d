#!/usr/bin/python3
"""Animates a lumped-tether run file: the tether in 3-D coloured by segment
tension, beside the drum- and target-end tensions with a time cursor.
Writes MP4 through ffmpeg, or a GIF (Pillow) when ffmpeg is missing or the
output ends in .gif.
   scripts/animate_run.py RUN.h5 -o RUN.mp4 [--frames 150] [--fps 25]"""
import argparse
import os
import shutil
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402,F401  (registers 3-D axes)
from atomic_output import replaced, run_main  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--fps", type=int, default=25)
    a = ap.parse_args()
    with h5py.File(a.run, "r") as f:
        if "tether/segments/count" not in f:
            sys.exit(f"animate_run: {a.run}: a single-spring run (N = 1) has no beads to draw; run with tether.segments > 1")
        t = f["time"][()]
        rp, rt = f["platform/position"][()], f["target/position"][()]
        nodes = f["tether/nodes/position"][()]
        tension = f["tether/segments/tension"][()]
        count = f["tether/segments/count"][()].astype(int)
        Td, Tt = f["tether/tension_drum"][()], f["tether/tension_target"][()]
    frames = np.unique(np.linspace(0, len(t) - 1, min(a.frames, len(t))).astype(int))
    out = a.output
    use_gif = out.endswith(".gif") or shutil.which("ffmpeg") is None
    if use_gif and not out.endswith(".gif"):
        out = os.path.splitext(out)[0] + ".gif"
        print(f"animate_run: no ffmpeg, writing a GIF: {out}", file=sys.stderr)

    def points(i):
        n = count[i]
        return np.vstack([rp[i], nodes[i, : n - 1], rt[i]])

    allp = np.vstack([points(i) for i in frames])
    lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
    span = max(np.max(hi - lo), 1e-9)
    mid = 0.5 * (lo + hi)
    tmax = max(float(np.nanmax(tension)), 1e-12)
    norm = plt.Normalize(0.0, tmax)
    fig = plt.figure(figsize=(11, 4.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    axT = fig.add_subplot(1, 2, 2)
    axT.plot(t, Td, label="drum end")
    axT.plot(t, Tt, label="target end")
    axT.set(xlabel="t [s]", ylabel="tension [N]")
    axT.grid(True, alpha=0.3)
    axT.legend(fontsize=8)
    cursor = axT.axvline(t[0], color="k", lw=1)
    lines = Line3DCollection([], cmap="viridis", norm=norm, linewidths=2.5)
    ax3.add_collection3d(lines)
    bodies = ax3.scatter([rp[0, 0], rt[0, 0]], [rp[0, 1], rt[0, 1]], [rp[0, 2], rt[0, 2]],
                         c=["tab:blue", "tab:red"], s=40)
    for k, setlim in enumerate((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim)):
        setlim(mid[k] - 0.55 * span, mid[k] + 0.55 * span)
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap="viridis"), ax=ax3, shrink=0.6, label="segment tension [N]")
    title = ax3.set_title("")

    def draw(i):
        p = points(i)
        lines.set_segments(np.stack([p[:-1], p[1:]], axis=1))
        lines.set_array(tension[i, : count[i]])
        bodies._offsets3d = ([rp[i, 0], rt[i, 0]], [rp[i, 1], rt[i, 1]], [rp[i, 2], rt[i, 2]])
        cursor.set_xdata([t[i], t[i]])
        title.set_text(f"t = {t[i]:.3f} s, {count[i]} segments")
        return lines, cursor, title

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    writer = animation.PillowWriter(fps=a.fps) if use_gif else animation.FFMpegWriter(fps=a.fps, bitrate=1800)
    with replaced(out) as tmp:
        anim.save(tmp, writer=writer, dpi=90)
    print(f"animate_run: wrote {out} ({len(frames)} frames)")


if __name__ == "__main__":
    sys.exit(run_main(main, "animate_run"))
