#!/usr/bin/python3
"""Plot a tethersim run file: the panels of the paper's Fig. 3/4.

Usage: /usr/bin/python3 scripts/plot_run.py RUN.h5 -o FIG.png [--window T0:T1]
       /usr/bin/python3 scripts/plot_run.py CAMPAIGN.h5 --sample I [--arm ARM] -o FIG.png

Reads the HDF5 file alone: a run file, or a kept run of a campaign file
(/runs/I/ARM; `tethersim rerun CAMPAIGN.h5 --sample I -o RUN.h5` writes any
other). Panels: positions; velocities and delta v; tension with slack
intervals shaded (at the drum and at the target: every slack, however
short, is drawn at least a line wide); a zoom on the capture, the first
six wave transits L/c, where the peaks and the target-end slack of a
lumped tether happen; deployed length; motor voltage and current. For a
lumped tether (N > 1) a space-time map of segment tension is added.
--window T0:T1 plots that time span only [s].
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


def die(message):
    """A refused input: its reason on stderr, exit status 2."""
    print(message, file=sys.stderr)
    raise SystemExit(2)


def shade_slack(ax, t, tension, colour):
    """Slack stretches as spans with an edge, so one of a few ms still shows."""
    for a, b in slack_intervals(t, tension):
        ax.axvspan(a, b, facecolor=colour, alpha=0.15, edgecolor=colour, lw=0.8)


def wave_transit(case):
    """L/c: the deployed tether's length over its wave speed sqrt(E/rho) [s]."""
    te = case.get("tether", {})
    try:
        return te["deployed_length"] / np.sqrt(te["youngs_modulus"] / te["density"])
    except (KeyError, ZeroDivisionError, TypeError):
        return float("nan")


def open_run(path, sample, arm):
    """The run's HDF5 group: the file itself, or a campaign file's kept run."""
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        die(f"plot_run: cannot open {path}: {e}")
    if sample is None:
        if "time" not in f:
            kept = "campaign" in f.attrs
            f.close()
            die(f"plot_run: {path} is " + ("a campaign file: give --sample I (and --arm ARM) for a kept run"
                                                        if kept else "not a tethersim run file (no /time)"))
        return f, f
    if "campaign" not in f.attrs:
        f.close()
        die(f"plot_run: --sample: {path} is not a campaign file")
    arms = text_attr(f, "arms").split(",")
    arm = arm or arms[0]
    if arm not in arms:
        f.close()
        die(f"plot_run: --arm {arm}: {path} has the arms {', '.join(arms)}")
    key = f"runs/{sample}/{arm}"
    if key not in f:
        kept = sorted(f"{i}/{a}" for i in f.get("runs", {}) for a in f["runs"][i])
        f.close()
        die(f"plot_run: {path} keeps no run {key} (kept: {', '.join(kept[:12]) or 'none'}"
                         f"{', ...' if len(kept) > 12 else ''}); tethersim rerun {path} --sample {sample} --arm {arm}"
                         " -o RUN.h5 writes it")
    return f, f[key]


def parse_window(text):
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        die(f"plot_run: --window '{text}': expected T0:T1 in seconds, e.g. --window 0:2")
    if not (np.isfinite(a) and np.isfinite(b) and b > a):
        die(f"plot_run: --window '{text}': expected T0 < T1")
    return a, b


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
    ap.add_argument("run", help="tethersim run file, or a campaign file with --sample (HDF5)")
    ap.add_argument("-o", "--output", required=True, help="figure to write (PNG)")
    ap.add_argument("--sample", type=int, help="a campaign file's kept run: its sample index")
    ap.add_argument("--arm", help="with --sample: the arm (default: the campaign's first)")
    ap.add_argument("--window", help="T0:T1, the time span to plot [s]")
    args = ap.parse_args(argv)
    window = parse_window(args.window) if args.window else None
    f, g = open_run(args.run, args.sample, args.arm)
    with f:
        t = g["time"][:]
        sel = np.ones(t.size, bool) if window is None else (t >= window[0]) & (t <= window[1])
        if not sel.any():
            die(f"plot_run: --window {args.window}: the run has no record there ({t[0]:g} to {t[-1]:g} s)")
        t = t[sel]
        x1 = g["platform/position"][:, 0][sel]
        x2 = g["target/position"][:, 0][sel]
        v1 = g["platform/velocity"][:, 0][sel]
        v2 = g["target/velocity"][:, 0][sel]
        dv = g["tether/delta_v"][:][sel]
        T = g["tether/tension_drum"][:][sel]
        Tt = g["tether/tension_target"][:][sel]
        Tref = g["controller/tension_ref"][:][sel]
        L = g["tether/deployed_length"][:][sel]
        U = g["motor/voltage"][:][sel]
        I = g["motor/current"][:][sel]
        seg_T = g["tether/segments/tension"][:][sel] if "tether/segments/tension" in g else None
        # Each rigid body: its body-frame rate and the tether's angle at its attachment.
        rigid = [(b, g[f"{b}/angular_velocity"][:][sel], g[f"{b}/attachment_angle"][:][sel])
                 for b in ("platform", "target") if f"{b}/angular_velocity" in g]
        title = title_of(g)
        transit = wave_transit(tomllib.loads(text_attr(g, "case")))
    if args.sample is not None:
        title += f" (sample {args.sample}, {args.arm or 'first arm'})"
    zoom = np.isfinite(transit) and window is None and t[-1] > 12 * transit

    nrows = 5 + (seg_T is not None) + len(rigid) + zoom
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
    shade_slack(ax[2], t, T, "tab:red")
    if not np.array_equal(T, Tt):
        shade_slack(ax[2], t, Tt, "tab:purple")
    ax[2].set_ylabel("tension [N]")
    ax[2].legend(loc="best", title="shaded: slack (red drum, purple target)", fontsize=8, title_fontsize=8)
    row = 3
    if zoom:
        z = t <= 6 * transit
        ax[row].plot(t[z], T[z], ".-", ms=2, label="F_T at the mechanism")
        if not np.array_equal(T, Tt):
            ax[row].plot(t[z], Tt[z], ".-", ms=2, label="at the target", alpha=0.8)
        shade_slack(ax[row], t[z], T[z], "tab:red")
        shade_slack(ax[row], t[z], Tt[z], "tab:purple")
        ax[row].set_xlim(0, 6 * transit)
        ax[row].set_ylabel("tension [N]")
        ax[row].set_title(f"the capture: the first 6 L/c = {6 * transit * 1e3:.0f} ms (L/c = {transit * 1e3:.1f} ms, "
                          "one dot a record)", fontsize=8)
        ax[row].legend(loc="best", fontsize=8)
        row += 1
    ax[row].plot(t, L - L[0])
    ax[row].set_ylabel("paid out [m]")
    ax[row + 1].plot(t, U, label="voltage U [V]")
    axb = ax[row + 1].twinx()
    axb.plot(t, I, color="tab:orange", label="current I_a [A]")
    ax[row + 1].set_ylabel("voltage [V]")
    axb.set_ylabel("current [A]")
    lines = ax[row + 1].get_lines() + axb.get_lines()
    ax[row + 1].legend(lines, [ln.get_label() for ln in lines], loc="best")
    row += 2
    if seg_T is not None:
        ns = seg_T.shape[1]
        im = ax[row].pcolormesh(t, np.arange(ns), seg_T.T, shading="nearest", cmap="viridis")
        ax[row].set_ylabel("segment (0 = drum)")
        fig.colorbar(im, ax=ax[row], label="tension [N]")
        row += 1
    for body, w, angle in rigid:
        for k, name in enumerate("xyz"):
            ax[row].plot(t, np.degrees(w[:, k]), label=f"{body} omega_{name} (body)")
        ax[row].plot(t, np.degrees(np.linalg.norm(w, axis=1)), "k--", label="|omega|")
        ax[row].set_ylabel("rate [deg/s]")
        axb = ax[row].twinx()
        axb.plot(t, np.degrees(angle), color="tab:purple", alpha=0.7, label=f"tether angle at the {body}'s attachment")
        axb.set_ylabel("attachment angle [deg]")
        lines = ax[row].get_lines() + axb.get_lines()
        ax[row].legend(lines, [ln.get_label() for ln in lines], loc="best", fontsize=8)
        row += 1
    for a in ax:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, args.output, dpi=110)
    print(f"plot_run: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_run"))
