#!/usr/bin/python3
"""Plot a tethersim run file: the panels of the paper's Fig. 3/4.

Usage: /usr/bin/python3 scripts/plot_run.py RUN.h5 -o FIG.png

Reads the HDF5 file alone. Panels: positions; velocities and delta v;
tension with slack intervals shaded; deployed length; motor voltage and
current. For a lumped tether (N > 1) a space-time map of segment tension
is added.
"""
import argparse
import sys
import tomllib

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from atomic_output import run_main, save_figure  # noqa: E402


def slack_intervals(t, tension):
    """(start, end) pairs where the tension is exactly zero."""
    slack = tension == 0.0
    out, start = [], None
    for i, s in enumerate(slack):
        if s and start is None:
            start = t[i]
        if not s and start is not None:
            out.append((start, t[i]))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


def text_attr(obj, name, default=""):
    v = obj.attrs.get(name, default)
    return v.decode() if isinstance(v, bytes) else str(v)


def title_of(f):
    case = tomllib.loads(text_attr(f, "case"))
    name = text_attr(f, "case_name", "run")
    p, tg, te = case.get("platform", {}), case.get("target", {}), case.get("tether", {})
    ctl = case.get("controller", {})
    parts = [
        f"m1 = {p.get('mass', float('nan')):g} kg",
        f"m2 = {tg.get('mass', float('nan')):g} kg",
        f"v2 = {tg.get('velocity', [float('nan')])[0]:g} m/s",
        f"N = {te.get('segments', 1)}",
    ]
    if ctl.get("enabled", False):
        parts.append(f"K_Tp = {ctl.get('outer_gain', 0):g} N/(m/s)")
    else:
        parts.append("no control" + (", drum braked" if case.get("drum", {}).get("brake") else ""))
    return f"{name}: " + ", ".join(parts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="tethersim run file (HDF5)")
    ap.add_argument("-o", "--output", required=True, help="figure to write (PNG)")
    args = ap.parse_args(argv)
    try:
        f = h5py.File(args.run, "r")
    except OSError as e:
        print(f"plot_run: cannot open {args.run}: {e}", file=sys.stderr)
        return 2
    with f:
        t = f["time"][:]
        x1 = f["platform/position"][:, 0]
        x2 = f["target/position"][:, 0]
        v1 = f["platform/velocity"][:, 0]
        v2 = f["target/velocity"][:, 0]
        dv = f["tether/delta_v"][:]
        T = f["tether/tension_drum"][:]
        Tt = f["tether/tension_target"][:]
        Tref = f["controller/tension_ref"][:]
        L = f["tether/deployed_length"][:]
        U = f["motor/voltage"][:]
        I = f["motor/current"][:]
        seg_T = f["tether/segments/tension"][:] if "tether/segments/tension" in f else None
        # A rigid target: its body-frame rate and the tether's angle at its attachment.
        w = f["target/angular_velocity"][:] if "target/angular_velocity" in f else None
        angle = f["target/attachment_angle"][:] if w is not None else None
        title = title_of(f)

    nrows = 5 + (seg_T is not None) + (w is not None)
    fig, ax = plt.subplots(nrows, 1, figsize=(9, 2.3 * nrows), sharex=False, constrained_layout=True)
    ax[0].plot(t, x1, label="platform x1")
    ax[0].plot(t, x2, label="target x2")
    ax[0].set_ylabel("position [m]")
    ax[0].legend(loc="best")
    ax[1].plot(t, v1, label="platform v1")
    ax[1].plot(t, v2, label="target v2")
    ax[1].plot(t, dv, "k--", label="delta v")
    ax[1].set_ylabel("velocity [m/s]")
    ax[1].legend(loc="best")
    ax[2].plot(t, T, label="F_T at the mechanism")
    if not np.array_equal(T, Tt):
        ax[2].plot(t, Tt, label="at the target", alpha=0.7)
    if np.isfinite(Tref).any():
        ax[2].plot(t, Tref, "k:", label="F_Tref")
    for a, b in slack_intervals(t, T):
        ax[2].axvspan(a, b, color="tab:red", alpha=0.12, lw=0)
    ax[2].set_ylabel("tension [N]")
    ax[2].legend(loc="best", title="shaded: slack")
    ax[3].plot(t, L - L[0])
    ax[3].set_ylabel("paid out [m]")
    ax[4].plot(t, U, label="voltage U [V]")
    ax4b = ax[4].twinx()
    ax4b.plot(t, I, color="tab:orange", label="current I_a [A]")
    ax[4].set_ylabel("voltage [V]")
    ax4b.set_ylabel("current [A]")
    lines = ax[4].get_lines() + ax4b.get_lines()
    ax[4].legend(lines, [ln.get_label() for ln in lines], loc="best")
    row = 5
    if seg_T is not None:
        ns = seg_T.shape[1]
        im = ax[row].pcolormesh(t, np.arange(ns), seg_T.T, shading="nearest", cmap="viridis")
        ax[row].set_ylabel("segment (0 = drum)")
        fig.colorbar(im, ax=ax[row], label="tension [N]")
        row += 1
    if w is not None:
        for k, name in enumerate("xyz"):
            ax[row].plot(t, np.degrees(w[:, k]), label=f"target omega_{name} (body)")
        ax[row].plot(t, np.degrees(np.linalg.norm(w, axis=1)), "k--", label="|omega|")
        ax[row].set_ylabel("rate [deg/s]")
        axb = ax[row].twinx()
        axb.plot(t, np.degrees(angle), color="tab:purple", alpha=0.7, label="tether angle at the attachment")
        axb.set_ylabel("attachment angle [deg]")
        lines = ax[row].get_lines() + axb.get_lines()
        ax[row].legend(lines, [ln.get_label() for ln in lines], loc="best", fontsize=8)
    for a in ax:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, args.output, dpi=110)
    print(f"plot_run: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_run"))
