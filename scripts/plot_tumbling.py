#!/usr/bin/python3
"""Plot a tumbling-target campaign: does the tension loop damp the tumble?

Usage: /usr/bin/python3 scripts/plot_tumbling.py CAMPAIGN.h5 -o FIG.png

Reads a campaign file of `tethersim sweep` whose target is a rigid body
(cases/mc_tumbling.toml) and whose draws include target.angular_velocity[0..2].
Left: the target's rate at the end against its initial rate, per arm (below
the diagonal the tumble was damped); lost captures are crossed. Right: the
largest tether angle at the attachment against the attachment's lever arm
off body x, with the hull's limit. Prints a Markdown table per arm: the loss,
the outcomes, the median ratio of final to initial rate and how many runs
ended tumbling faster than they began.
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
from campaign_outcomes import lost_outcomes  # noqa: E402


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def read(f):
    inputs = f["samples/inputs"]
    need = [f"target.angular_velocity[{k}]" for k in range(3)]
    missing = [n for n in need if n not in inputs]
    if missing:
        raise ValueError(f"the campaign does not disperse {', '.join(missing)}: not a tumbling campaign")
    w0 = np.linalg.norm(np.stack([inputs[n][:] for n in need], axis=1), axis=1)
    lever = np.zeros_like(w0)
    for k in (1, 2):
        name = f"target.attachment[{k}]"
        if name in inputs:
            lever = np.hypot(lever, inputs[name][:])
    arms = {}
    for arm in f["samples"]:
        g = f["samples"][arm]
        if not isinstance(g, h5py.Group) or arm == "inputs" or "final_target_angular_rate_radps" not in g:
            continue
        names = text(g["outcome"].attrs["names"]).split(",")
        arms[arm] = {
            "w_end": g["final_target_angular_rate_radps"][:],
            "angle": g["max_attachment_angle_rad"][:],
            "outcome": [names[o] for o in g["outcome"][:]],
            "status": g["status"][:],
            "lost_outcomes": lost_outcomes(f, arm),
        }
    limit = None
    case = tomllib.loads(text(f.attrs["case"])) if "case" in f.attrs else {}
    for s in tomllib.loads(text(f.attrs["campaign"])).get("campaign", {}).get("set", []) if "campaign" in f.attrs else []:
        if s.startswith("target.attachment_angle_limit="):
            limit = float(s.split("=", 1)[1])
    if limit is None:
        limit = case.get("target", {}).get("attachment_angle_limit")
    return w0, lever, arms, limit


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", help="campaign file of tethersim sweep (HDF5)")
    ap.add_argument("-o", "--output", required=True, help="figure to write (PNG)")
    args = ap.parse_args(argv)
    try:
        f = h5py.File(args.campaign, "r")
    except OSError as e:
        print(f"plot_tumbling: cannot open {args.campaign}: {e}", file=sys.stderr)
        return 2
    with f:
        try:
            w0, lever, arms, limit = read(f)
        except (KeyError, ValueError) as e:
            print(f"plot_tumbling: {args.campaign}: {e}", file=sys.stderr)
            return 2
    if not arms:
        print(f"plot_tumbling: {args.campaign}: no arm has a rigid target's metrics", file=sys.stderr)
        return 2
    fig, ax = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    top = np.degrees(w0.max()) * 1.1 if w0.size else 1.0
    ax[0].plot([0, top], [0, top], "k:", lw=1, label="final = initial")
    print("| arm | runs | lost | outcomes | median final/initial rate | faster at the end |")
    print("|---|---|---|---|---|---|")
    for i, (arm, a) in enumerate(sorted(arms.items())):
        ok = a["status"] == 0
        lost = np.array([o in a["lost_outcomes"] for o in a["outcome"]]) & ok
        color = f"C{i}"
        ax[0].scatter(np.degrees(w0[ok & ~lost]), np.degrees(a["w_end"][ok & ~lost]), s=14, color=color, label=arm)
        ax[0].scatter(np.degrees(w0[lost]), np.degrees(a["w_end"][lost]), s=30, color=color, marker="x")
        ax[1].scatter(lever[ok & ~lost], np.degrees(a["angle"][ok & ~lost]), s=14, color=color, label=arm)
        ax[1].scatter(lever[lost], np.degrees(a["angle"][lost]), s=30, color=color, marker="x")
        spinning = ok & (w0 > 0)
        ratio = a["w_end"][spinning] / w0[spinning]
        counts = {}
        for o, s in zip(a["outcome"], ok):
            if s:
                counts[o] = counts.get(o, 0) + 1
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        med = f"{np.median(ratio):.3f}" if ratio.size else "-"
        print(f"| {arm} | {int(ok.sum())} | {int(lost.sum())} | {outcomes} | {med} | {int((ratio > 1).sum())} |")
    ax[0].set_xlabel("initial tumble rate [deg/s]")
    ax[0].set_ylabel("tumble rate at the end [deg/s]")
    ax[0].set_title("below the diagonal: damped (x: capture lost)", fontsize=10)
    ax[0].legend(loc="upper left", fontsize=8)
    if limit is not None:
        ax[1].axhline(np.degrees(limit), color="tab:red", lw=1, ls="--", label="hull limit")
    ax[1].set_xlabel("attachment's lever arm off body x [m]")
    ax[1].set_ylabel("largest tether angle at the attachment [deg]")
    ax[1].legend(loc="best", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    save_figure(fig, args.output, dpi=110)
    print(f"plot_tumbling: wrote {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_tumbling"))
