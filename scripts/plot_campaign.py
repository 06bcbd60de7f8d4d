#!/usr/bin/python3
"""Plots of a tethersim campaign file (tethersim sweep).

    /usr/bin/python3 scripts/plot_campaign.py CAMPAIGN.h5 -o DIR [--arm ARM]

Writes into DIR:
  histograms.png   per metric, one outlined histogram per arm on shared bins,
                   each arm's p99 marked
  outcomes.png     outcome probabilities per arm with 95 % Wilson intervals,
                   and the loss of the capture (the campaign's criterion)
  scatter.png      each input against the peak tension of one arm (--arm,
                   default the last), coloured by outcome
  breakdown.png    (grids with lumped and single_spring) relative difference
                   lumped vs single spring of peak tension (anywhere, at the
                   target), settling time and paid-out length over the first
                   two grid axes, outcome disagreement outlined
  sobol.png        (method = "sobol") first-order and total Sobol indices with
                   their bootstrap 95 % intervals, per arm, of the loss and of
                   the target-end peak tension
  rare.png         (method = "subset", the only figure of such a file) each
                   level's performance against its index, the thresholds, and
                   P(loss) with its 95 % interval per arm
"""
import argparse
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from atomic_output import run_main, save_figure  # noqa: E402

METRICS = [
    ("peak_tension_N", "peak tension, any segment [N]"),
    ("peak_tension_drum_N", "peak drum-end tension F_T [N]"),
    ("peak_tension_target_N", "peak target-end tension [N]"),
    ("settling_time_s", "settling time (|dv| < 1 % of dv0) [s]"),
    ("deployed_length_final_m", "tether paid out [m]"),
    ("max_motor_voltage_V", "max |U| [V]"),
]
COLOURS = ["tab:green", "tab:orange", "tab:red", "tab:purple", "tab:olive", "tab:gray", "black"]


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("campaign", help="campaign HDF5 file")
    ap.add_argument("-o", "--output", required=True, help="directory for the PNG files")
    ap.add_argument("--arm", help="the arm of the scatter plot (default: the last)")
    a = ap.parse_args()
    try:
        f = h5py.File(a.campaign, "r")
    except OSError as e:
        sys.exit(f"plot_campaign: cannot read {a.campaign}: {e}")
    if "rare" in f:
        os.makedirs(a.output, exist_ok=True)
        plot_rare(f, a.output, os.path.basename(a.campaign))
        print(f"plot_campaign: wrote {a.output}")
        return
    if "samples" not in f or "statistics" not in f:
        sys.exit(f"plot_campaign: {a.campaign} is not a complete campaign file (no /samples or /statistics)")
    os.makedirs(a.output, exist_ok=True)
    # The arms: MODEL, or VARIANT.MODEL in a campaign with [[variant]] tables.
    models = text(f.attrs["arms"] if "arms" in f.attrs else f.attrs["models"]).split(",")
    s = f["samples"]
    names = text(s[models[0]]["outcome"].attrs["names"]).split(",")
    inputs = list(s["inputs"].keys()) if "inputs" in s else []
    if "sensitivity" in f["statistics"]:  # the campaign's own order: grid axes slowest first
        inputs = text(f["statistics/sensitivity"].attrs["inputs"]).split(",")
    title = os.path.basename(a.campaign)

    # Histograms: every arm on the same bins, outlined, its p99 marked.
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for ax, (m, label) in zip(axes.flat, METRICS):
        values = {model: s[model][m][:][np.isfinite(s[model][m][:])] for model in models}
        every = np.concatenate([v for v in values.values() if v.size] or [np.zeros(0)])
        if every.size:
            bins = np.histogram_bin_edges(every, bins=min(40, max(5, every.size // (5 * len(models)))))
            for j, model in enumerate(models):
                v = values[model]
                if not v.size:
                    continue
                colour = f"C{j}"
                ax.hist(v, bins=bins, histtype="step", lw=1.4, color=colour, label=f"{model} (n = {v.size})")
                ax.axvline(np.percentile(v, 99), color=colour, ls="--", lw=1.0)
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, title="dashed: p99", title_fontsize=7)
    fig.suptitle(f"{title}: metrics per arm")
    fig.tight_layout()
    save_figure(fig, os.path.join(a.output, "histograms.png"), dpi=110)
    plt.close(fig)

    # Outcome probabilities with Wilson intervals, and the loss of the capture.
    fig, ax = plt.subplots(figsize=(11, 4.5))
    width = 0.8 / len(models)
    bars = names + ["lost"]
    x = np.arange(len(bars))
    criterion = ""
    for j, model in enumerate(models):
        t = f["statistics"][model]["outcomes"][:]
        p, lo, hi = list(t[:, 0]), list(t[:, 1]), list(t[:, 2])
        if "loss" in f["statistics"][model]:
            loss = f["statistics"][model]["loss"]
            p.append(loss[0]), lo.append(loss[1]), hi.append(loss[2])
            criterion = text(loss.attrs.get("criterion", ""))
        else:
            p.append(np.nan), lo.append(np.nan), hi.append(np.nan)
        p, lo, hi = np.array(p), np.array(lo), np.array(hi)
        ax.bar(x + (j - (len(models) - 1) / 2) * width, p, width,
               yerr=[np.clip(p - lo, 0, None), np.clip(hi - p, 0, None)], capsize=3, label=model)
    ax.axvline(len(names) - 0.5, color="0.5", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(bars, rotation=20)
    ax.set_ylabel("probability (95 % Wilson interval)")
    ax.set_ylim(0, 1)
    ax.legend()
    ax.set_title(f"{title}: outcomes of {s['index'].shape[0]} samples; lost: {criterion}", fontsize=9)
    fig.tight_layout()
    save_figure(fig, os.path.join(a.output, "outcomes.png"), dpi=110)
    plt.close(fig)

    # Inputs against the peak tension, coloured by outcome.
    if inputs:
        n = len(inputs)
        cols = min(4, n)
        rows = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.0 * rows), squeeze=False)
        model = a.arm or models[-1]
        if model not in models:
            sys.exit(f"plot_campaign: --arm {model}: the file has the arms {', '.join(models)}")
        oc = s[model]["outcome"][:]
        peak = s[model]["peak_tension_N"][:]
        for ax, key in zip(axes.flat, inputs):
            xv = s["inputs"][key][:]
            for k, name in enumerate(names):
                sel = oc == k
                if sel.any():
                    ax.scatter(xv[sel], peak[sel], s=9, color=COLOURS[k % len(COLOURS)], label=name)
            unit = text(s["inputs"][key].attrs.get("units", "-"))
            ax.set_xlabel(f"{key} [{unit}]")
            ax.set_ylabel(f"peak tension [N] ({model})")
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"{title}: inputs against the peak tension, coloured by outcome")
        fig.tight_layout()
        save_figure(fig, os.path.join(a.output, "scatter.png"), dpi=110)
        plt.close(fig)

    # Breakdown map over the first two grid axes (later axes: one row each value).
    # The models' arms of the first variant (or of the campaign without variants).
    lum_arm = next((m for m in models if m.split(".")[-1] == "lumped"), None)
    one_arm = lum_arm[: -len("lumped")] + "single_spring" if lum_arm else None
    if "grid_point" in s and lum_arm and one_arm in models and len(inputs) >= 2:
        grid_keys = [k for k in inputs if np.unique(s["inputs"][k][:]).size > 1][-3:]
        if len(grid_keys) >= 2:
            kx, ky = grid_keys[0], grid_keys[1]
            kz = grid_keys[2] if len(grid_keys) > 2 else None
            X, Y = s["inputs"][kx][:], s["inputs"][ky][:]
            Z = s["inputs"][kz][:] if kz else np.zeros_like(X)
            xs, ys, zs = np.unique(X), np.unique(Y), np.unique(Z)
            panels = [("peak_tension_N", "peak tension"), ("peak_tension_target_N", "target-end peak"),
                      ("settling_time_s", "settling time"), ("deployed_length_final_m", "paid out")]
            fig, axes = plt.subplots(len(zs), len(panels), figsize=(4.2 * len(panels), 3.6 * len(zs)),
                                     squeeze=False)
            disagree = s[lum_arm]["outcome"][:] != s[one_arm]["outcome"][:]
            for r, zv in enumerate(zs):
                for cidx, (m, label) in enumerate(panels):
                    ax = axes[r, cidx]
                    lum, one = s[lum_arm][m][:], s[one_arm][m][:]
                    with np.errstate(divide="ignore", invalid="ignore"):
                        rel = (lum - one) / np.abs(one)
                    img = np.full((ys.size, xs.size), np.nan)
                    dis = np.zeros((ys.size, xs.size))
                    for i in range(X.size):
                        if Z[i] != zv:
                            continue
                        ix, iy = np.searchsorted(xs, X[i]), np.searchsorted(ys, Y[i])
                        img[iy, ix] = rel[i]
                        dis[iy, ix] = disagree[i]
                    cmap = matplotlib.colormaps["RdBu_r"].copy()
                    cmap.set_bad("0.8")  # no value: a run failed, or the metric has none (never settled)
                    # In percent, as the cells' labels, to the panel's largest |difference|
                    # (at least 1 %): linear up to 100 %, beyond it a symmetric log scale,
                    # linear within ±10 %; said on the colour bar.
                    pct = 100.0 * img
                    finite = np.abs(pct[np.isfinite(pct)])
                    span = max(1.0, float(finite.max())) if finite.size else 1.0
                    if span > 100.0:
                        norm = matplotlib.colors.SymLogNorm(linthresh=10.0, vmin=-span, vmax=span, base=10)
                        scale = "symmetric log, linear within ±10 %"
                    else:
                        norm = matplotlib.colors.Normalize(vmin=-span, vmax=span)
                        scale = "linear"
                    im = ax.pcolormesh(np.arange(xs.size + 1), np.arange(ys.size + 1), np.ma.masked_invalid(pct),
                                       cmap=cmap, norm=norm, shading="flat")
                    for iy in range(ys.size):
                        for ix in range(xs.size):
                            if dis[iy, ix]:
                                ax.add_patch(plt.Rectangle((ix, iy), 1, 1, fill=False, ec="black", lw=2))
                            if np.isfinite(img[iy, ix]):
                                ax.text(ix + 0.5, iy + 0.5, f"{100 * img[iy, ix]:.0f}", ha="center",
                                        va="center", fontsize=7)
                    ax.set_xticks(np.arange(xs.size) + 0.5)
                    ax.set_xticklabels([f"{v:.3g}" for v in xs], fontsize=7, rotation=45)
                    ax.set_yticks(np.arange(ys.size) + 0.5)
                    ax.set_yticklabels([f"{v:.3g}" for v in ys], fontsize=7)
                    ax.set_xlabel(kx)
                    ax.set_ylabel(ky)
                    ax.set_title(f"{label}: (lumped - single)/single [%]" + (f"\n{kz} = {zv:.3g}" if kz else ""),
                                 fontsize=8)
                    cb = fig.colorbar(im, ax=ax, fraction=0.046)
                    cb.set_label(f"[%], {scale}", fontsize=7)
            fig.suptitle(f"{title}: where the single spring breaks down ({lum_arm} against {one_arm}; outlined: the "
                         "models disagree on the outcome)")
            fig.tight_layout()
            save_figure(fig, os.path.join(a.output, "breakdown.png"), dpi=110)
            plt.close(fig)
    if "sobol" in f["statistics"]:
        plot_sobol(f, a.output, title)
    print(f"plot_campaign: wrote {a.output}")


SOBOL_PANELS = [("loss", "loss of the capture (1 lost, 0 kept)"),
                ("peak_tension_target_N", "peak target-end tension")]


def plot_sobol(f, out, title):
    """First-order and total indices with their intervals, an arm a row."""
    sg = f["statistics/sobol"]
    arms = list(sg.keys())
    inputs = text(sg.attrs["inputs"]).split(",")
    fig, axes = plt.subplots(len(arms), len(SOBOL_PANELS), figsize=(6.5 * len(SOBOL_PANELS), 0.5 * len(inputs) * len(arms) + 1.5),
                             squeeze=False)
    y = np.arange(len(inputs))
    for r, arm in enumerate(arms):
        for c, (name, label) in enumerate(SOBOL_PANELS):
            ax = axes[r, c]
            if name not in sg[arm]:
                ax.axis("off")
                continue
            for k, (kind, colour, dy) in enumerate([("first", "tab:blue", -0.18), ("total", "tab:red", 0.18)]):
                t = sg[arm][name][kind][:]
                err = [np.clip(t[:, 0] - t[:, 1], 0, None), np.clip(t[:, 2] - t[:, 0], 0, None)]
                ax.barh(y + dy, t[:, 0], 0.36, xerr=err, color=colour, capsize=2,
                        label="first order S_i" if kind == "first" else "total S_Ti")
            ax.set_yticks(y)
            ax.set_yticklabels(inputs, fontsize=8)
            ax.invert_yaxis()
            ax.axvline(0.0, color="0.5", lw=0.8)
            ax.set_xlim(-0.1, 1.05)
            ax.set_xlabel("Sobol index [-] (bootstrap 95 % interval)")
            ax.set_title(f"{arm}: {label}", fontsize=9)
            ax.legend(fontsize=7, loc="lower right")
    rows = text(sg.attrs.get("rows", "")) if "rows" in sg.attrs else ""
    fig.suptitle(f"{title}: what drives the loss and the peak (Saltelli design{', ' + rows + ' rows' if rows else ''})")
    fig.tight_layout()
    save_figure(fig, os.path.join(out, "sobol.png"), dpi=110)
    plt.close(fig)


def plot_rare(f, out, title):
    """A subset simulation: each level's performance by run, the thresholds, P(loss)."""
    arms = list(f["rare"].keys())
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    ax = axes[0]
    for j, arm in enumerate(arms):
        g = f["rare"][arm]
        perf, level, lost = g["performance"][:], g["level"][:], g["lost"][:] == 1
        for lv in np.unique(level):
            sel = level == lv
            ax.scatter(np.nonzero(sel)[0], perf[sel], s=4, color=COLOURS[int(lv) % len(COLOURS)],
                       label=f"{arm}: level {lv}" if len(arms) == 1 else None)
        ax.scatter(np.nonzero(lost)[0], perf[lost], s=14, facecolors="none", edgecolors="black",
                   label=f"{arm}: lost" if j == 0 else None)
        st = f["statistics/rare"][arm]
        for b in st["threshold"][:-1]:
            ax.axhline(b, color="0.4", lw=0.7, ls="--")
    ax.axhline(0.0, color="black", lw=1.0)
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xlabel("point (level by level)")
    ax.set_ylabel("performance (the criterion's margin) [-]; dashed: thresholds")
    ax.legend(fontsize=7, markerscale=2)
    ax = axes[1]
    for j, arm in enumerate(arms):
        st = f["statistics/rare"][arm]
        p = np.cumprod(st["conditional_probability"][:])
        ax.plot(np.arange(p.size), p, "o-", label=f"{arm}: P(next domain), level by level")
        pr, lo, hi = st.attrs["probability"], st.attrs["lo"], st.attrs["hi"]
        if st.attrs["reached"]:
            ax.errorbar([p.size - 1 + 0.1 * (j + 1)], [pr], yerr=[[pr - lo], [hi - pr]], fmt="s", capsize=4,
                        color="black", label=f"{arm}: P(loss) = {pr:.3g} [{lo:.3g}, {hi:.3g}] (95 %)")
        else:
            ax.plot([p.size - 1], [st.attrs["bound_hi"]], "v", color="black",
                    label=f"{arm}: not reached, P(loss) <= {st.attrs['bound_hi']:.3g} (95 %)")
    ax.set_yscale("log")
    ax.set_xlabel("level")
    ax.set_ylabel("probability")
    ax.legend(fontsize=7)
    fig.suptitle(f"{title}: subset simulation of the loss")
    fig.tight_layout()
    save_figure(fig, os.path.join(out, "rare.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_campaign"))
