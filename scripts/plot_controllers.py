#!/usr/bin/python3
"""Compare the variants of one or two campaign files (tethersim sweep with
[[variant]] tables, e.g. cases/mc_controllers.toml and
cases/mc_controllers_nominal.toml): a figure with the probability of losing
the capture per variant and model (95 % Wilson intervals) and the kept run
0's target-end tension per variant, and a Markdown table on stdout.

A run is causal: the same draws run to a shorter t_end lose the capture
exactly when their loss (first slack after capture, collision or rupture)
came by then. The third panel and --horizons use that to show P(lost) as a
function of the horizon T <= t_end, and the loss whose slack began before
delta v settled (the capture's course, not its end) with its paired test.

usage: /usr/bin/python3 scripts/plot_controllers.py FIRST.h5 [SECOND.h5] -o OUT.png [--horizons 20,25,30]
                                                    [--labels "sensor faults,nominal sensors"]

Each file is labelled by its campaign's name (the campaign file's stem) or
by --labels. The last panel draws a kept run of the first file: the first
kept sample that some variant lost, else the first kept one; its tension on
a log axis, slack drawn at 1 mN and shaded.
"""
import argparse
import os
import sys

import h5py
import numpy as np
from atomic_output import run_main, save_figure  # noqa: E402
from campaign_outcomes import lost_codes, lost_outcomes  # noqa: E402


def wilson(k, n, z=1.959963984540054):
    """Wilson score interval of k successes in n (as the campaign's statistics)."""
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, 0.0 if k == 0 else max(0.0, c - h), 1.0 if k == n else min(1.0, c + h)


def mcnemar_exact(a, b):
    """Two-sided exact McNemar p of paired boolean outcomes a, b."""
    from scipy.stats import binomtest

    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(b & ~a))
    m = only_a + only_b
    return 1.0 if m == 0 else binomtest(min(only_a, only_b), m, 0.5).pvalue


def text(v):
    return v.decode() if isinstance(v, bytes) else str(v)


def fail(msg):
    print(f"plot_controllers.py: {msg}", file=sys.stderr)
    sys.exit(2)


class CampaignFile:
    def __init__(self, path):
        try:
            self.f = h5py.File(path, "r")
        except OSError as e:
            fail(f"{path}: cannot open as HDF5 ({e})")
        if "variants" not in self.f.attrs or "statistics" not in self.f:
            fail(f"{path}: not a finished campaign file with [[variant]] tables")
        self.path = path
        self.variants = text(self.f.attrs["variants"]).split(",")
        self.models = text(self.f.attrs["models"]).split(",")
        self.n = int(self.f.attrs["samples_total"])

    def loss(self, variant, model):
        return self.f[f"statistics/{variant}.{model}/loss"][:]

    def mean(self, variant, model, metric):
        return float(self.f[f"statistics/{variant}.{model}/{metric}"].attrs["mean"])

    def losses(self, variant, model):
        """Per sample: lost, lost by a slack that began after Delta v had
        settled (the tension then tends to K_m F, 0 without thrust), and the
        time of the loss (first slack, collision or rupture, the run's end at
        the attachment's limit; inf if kept)."""
        g = self.f[f"samples/{variant}.{model}"]
        o = g["outcome"][:]
        names = text(g["outcome"].attrs["names"]).split(",")
        lost = np.isin(o, lost_codes(names, lost_outcomes(self.f, f"{variant}.{model}")))
        fs, st = g["first_slack_s"][:], g["settling_time_s"][:]
        late = lost & (o == names.index("slack_after_capture")) & np.isfinite(fs) & np.isfinite(st) & (fs > st)
        at_hull = o == names.index("attachment_lost") if "attachment_lost" in names else np.zeros(o.shape, bool)
        times = np.vstack([fs, g["collision_time_s"][:], g["rupture_time_s"][:],
                           np.where(at_hull, g["t_final_s"][:], np.nan)])
        with np.errstate(invalid="ignore"):
            when = np.where(lost, np.nanmin(np.where(np.isfinite(times), times, np.inf), axis=0), np.inf)
        return lost, late, when

    def lost_after_settling(self, variant, model):
        """Losses by a slack that began after Delta v had settled, and all losses."""
        lost, late, _ = self.losses(variant, model)
        return int(late.sum()), int(lost.sum())

    def t_end(self):
        return float(np.nanmax(self.f[f"samples/{self.variants[0]}.{self.models[0]}/t_final_s"][:]))

    def comparison(self, variant, model):
        return self.f[f"statistics/variants/{variant}_vs_{self.variants[0]}.{model}"].attrs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("faults")
    ap.add_argument("nominal", nargs="?")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--horizons", help="comma-separated horizons T [s] for a second table: P(lost by T)")
    ap.add_argument("--labels", help="comma-separated names of the files in the figure and tables "
                                     "(default: each campaign file's stem)")
    a = ap.parse_args()
    horizons = []
    if a.horizons:
        try:
            horizons = [float(x) for x in a.horizons.split(",")]
        except ValueError:
            fail(f"--horizons: expected comma-separated times in s, got '{a.horizons}'")
        if not horizons or any(not np.isfinite(h) or h < 0 for h in horizons):
            fail(f"--horizons: expected times >= 0 s, got '{a.horizons}'")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = [a.faults] + ([a.nominal] if a.nominal else [])
    cfs = [CampaignFile(p) for p in paths]
    if a.labels:
        labels = [x.strip() for x in a.labels.split(",")]
        if len(labels) != len(cfs) or not all(labels):
            fail(f"--labels: expected {len(cfs)} comma-separated names, got '{a.labels}'")
    else:
        labels = [os.path.splitext(os.path.basename(text(cf.f.attrs.get("campaign_path", cf.path))))[0] for cf in cfs]
    files = list(zip(labels, cfs))
    F = files[0][1]
    ref = F.variants[0]

    fig, (ax, ax3, ax2) = plt.subplots(1, 3, figsize=(19, 4.8))
    groups = [(label, cf, m) for label, cf in files for m in F.models]
    width = 0.8 / len(F.variants)
    x = np.arange(len(groups))
    for j, v in enumerate(F.variants):
        p, lo, hi = [], [], []
        for _, cf, m in groups:
            w = cf.loss(v, m)
            p.append(w[0]), lo.append(w[1]), hi.append(w[2])
        p, lo, hi = map(np.array, (p, lo, hi))
        xs = x + (j - (len(F.variants) - 1) / 2) * width
        ax.bar(xs, p, width, yerr=[np.clip(p - lo, 0, None), np.clip(hi - p, 0, None)], capsize=3, label=v,
               color=f"C{j}")
        # The part of the loss that began after delta v had settled.
        late = np.array([cf.lost_after_settling(v, m)[0] / cf.n for _, cf, m in groups])
        ax.bar(xs, late, width, fill=False, hatch="//", edgecolor="0.15", linewidth=0,
               label="slack after settling" if j == len(F.variants) - 1 else None)
    ax.set_xticks(x)
    ax.set_xticklabels([f"{label}\n{m}" for label, _, m in groups])
    ax.set_ylabel("P(capture lost) [-]")
    ax.set_ylim(0, 1.25)
    ax.set_title(f"loss of the capture, {F.n} paired draws per file (95 % Wilson)")
    ax.legend(loc="upper center", ncol=3)

    # P(lost by T) on the sensor-fault draws: the same runs stopped at T.
    t_end = F.t_end()
    T = np.linspace(0.0, t_end, 601)
    for j, v in enumerate(F.variants):
        for m, style in zip(F.models, ("-", "--", ":")):
            when = F.losses(v, m)[2]
            ax3.step(T, [np.mean(when <= t) for t in T], style, where="post", color=f"C{j}", label=f"{v}, {m}")
    ax3.set_xlabel("horizon T [s] (the runs' t_end = %g s)" % t_end)
    ax3.set_ylabel("P(capture lost by T) [-]")
    ax3.set_ylim(0, 1.05)
    ax3.set_title(f"{files[0][0]}: loss against the horizon")
    ax3.legend(loc="upper left")

    # A kept run of the first file, lumped when there is one: the first kept
    # sample some variant lost, else the first kept.
    model = "lumped" if "lumped" in F.models else F.models[0]
    kept = sorted(int(i) for i in F.f["runs"]) if "runs" in F.f else []
    kept = [i for i in kept if all(f"runs/{i}/{v}.{model}" in F.f for v in F.variants)]
    lost_any = np.zeros(F.n, bool)
    for v in F.variants:
        lost_any |= F.losses(v, model)[0]
    chosen = next((i for i in kept if lost_any[i]), kept[0] if kept else None)
    floor = 1e-3  # N: where a slack (0 N) is drawn on the log axis
    if chosen is not None:
        for j, v in enumerate(F.variants):
            g = F.f[f"runs/{chosen}/{v}.{model}"]
            t, T = g["time"][:], g["tether/tension_target"][:]
            ax2.plot(t, np.maximum(T, floor), lw=0.8, color=f"C{j}", label=f"{v}: target end")
            slack = T <= 0.0
            edges = np.flatnonzero(np.diff(np.concatenate([[0], slack.astype(int), [0]])))
            for a0, a1 in zip(edges[::2], edges[1::2]):
                ax2.axvspan(t[a0], t[min(a1, t.size - 1)], facecolor=f"C{j}", alpha=0.15, edgecolor=f"C{j}", lw=0.6)
        ax2.set_yscale("log")
        ax2.set_ylim(floor / 2, None)
        state = "lost by " + ", ".join(v for v in F.variants if F.losses(v, model)[0][chosen]) if lost_any[chosen] else "kept by every variant"
        ax2.set_title(f"{files[0][0]}: sample {chosen}, {model} ({state})", fontsize=9)
        ax2.legend(title="slack drawn at 1 mN, shaded", fontsize=8, title_fontsize=8)
    else:
        ax2.set_title("no kept runs (campaign keep)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("tension [N] (log)")
    fig.tight_layout()
    save_figure(fig, a.output, dpi=110)

    # The table.
    print("| draws | model | variant | P(lost) [95 %] | lost after settling | paired difference vs " + ref +
          " [95 %] | McNemar p | peak tension [N] | paid out [m] | settling time [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, cf in files:
        for m in cf.models:
            for v in cf.variants:
                w = cf.loss(v, m)
                if v == ref:
                    diff, pval = "", ""
                else:
                    c = cf.comparison(v, m)
                    diff = f"{c['loss_difference']:+.3f} [{c['loss_difference_lo']:+.3f}, {c['loss_difference_hi']:+.3f}]"
                    pval = f"{c['mcnemar_p']:.2g}"
                late, lost = cf.lost_after_settling(v, m)
                cells = [label, m, v, f"{w[0]:.3f} [{w[1]:.3f}, {w[2]:.3f}]", f"{late} of {lost}", diff, pval]
                for metric in ("peak_tension_N", "deployed_length_final_m", "settling_time_s"):
                    mean = cf.mean(v, m, metric)
                    r = mean / cf.mean(ref, m, metric) - 1.0
                    cells.append(f"{mean:.2f}" + ("" if v == ref else f" ({r:+.1%})"))
                print("| " + " | ".join(cells) + " |")
    if horizons:
        # P(lost by T), and the loss that began before delta v settled with
        # its paired difference against the reference variant (exact McNemar).
        print()
        print("| draws | model | variant | " + " | ".join(f"P(lost by {h:g} s)" for h in horizons) +
              " | lost before settling [95 %] | McNemar p |")
        print("|---|---|---|" + "---|" * len(horizons) + "---|---|")
        for label, cf in files:
            if max(horizons) > cf.t_end() * (1 + 1e-9):
                fail(f"--horizons: {max(horizons):g} s is past {cf.path}'s t_end of {cf.t_end():g} s")
            for m in cf.models:
                ref_lost, ref_late, ref_when = cf.losses(ref, m)
                for v in cf.variants:
                    lost, late, when = cf.losses(v, m)
                    cells = [label, m, v]
                    for h in horizons:
                        p, p_ref = np.mean(when <= h), np.mean(ref_when <= h)
                        ratio = "" if v == ref or p_ref == 0 else f" ({p / p_ref:.2f} x)"
                        cells.append(f"{p:.3f}{ratio}")
                    early = lost & ~late
                    w = wilson(int(early.sum()), cf.n)
                    cells.append(f"{w[0]:.3f} [{w[1]:.3f}, {w[2]:.3f}]")
                    cells.append("" if v == ref else f"{mcnemar_exact(ref_lost & ~ref_late, early):.2g}")
                    print("| " + " | ".join(cells) + " |")
    print(f"plot_controllers.py: wrote {a.output}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_controllers"))
