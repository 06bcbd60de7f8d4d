#!/usr/bin/python3
"""Compare the variants of one or two campaign files (tethersim sweep with
[[variant]] tables, e.g. cases/mc_controllers.toml and
cases/mc_controllers_nominal.toml): a figure with the probability of losing
the capture per variant and model (95 % Wilson intervals) and the kept run
0's target-end tension per variant, and a Markdown table on stdout.

usage: /usr/bin/python3 scripts/plot_controllers.py FAULTS.h5 [NOMINAL.h5] -o OUT.png
"""
import argparse
import sys

import h5py
import numpy as np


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

    def lost_after_settling(self, variant, model):
        """Losses by a slack that began after Delta v had settled (the tension
        then tends to K_m F, 0 without thrust), and all losses."""
        g = self.f[f"samples/{variant}.{model}"]
        o = g["outcome"][:]
        names = text(g["outcome"].attrs["names"]).split(",")
        lost = np.isin(o, [names.index(n) for n in ("slack_after_capture", "collision", "rupture")])
        fs, st = g["first_slack_s"][:], g["settling_time_s"][:]
        late = lost & (o == names.index("slack_after_capture")) & np.isfinite(fs) & np.isfinite(st) & (fs > st)
        return int(late.sum()), int(lost.sum())

    def comparison(self, variant, model):
        return self.f[f"statistics/variants/{variant}_vs_{self.variants[0]}.{model}"].attrs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("faults")
    ap.add_argument("nominal", nargs="?")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = [("sensor faults", CampaignFile(a.faults))]
    if a.nominal:
        files.append(("nominal sensors", CampaignFile(a.nominal)))
    F = files[0][1]
    ref = F.variants[0]

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.8))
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

    # The kept run 0 of the faults file, lumped when there is one.
    model = "lumped" if "lumped" in F.models else F.models[0]
    drawn = 0
    for v in F.variants:
        g = f"runs/0/{v}.{model}"
        if g not in F.f:
            continue
        t = F.f[g]["time"][:]
        ax2.plot(t, F.f[g]["tether/tension_target"][:], lw=0.8, label=f"{v}: target end")
        drawn += 1
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("tension [N]")
    if drawn:
        ax2.set_yscale("symlog", linthresh=1.0)
        ax2.set_title(f"sample 0 of the sensor-fault draws, {model}")
        ax2.legend()
    else:
        ax2.set_title("no kept runs (campaign keep_runs = 0)")
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)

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
    print(f"plot_controllers.py: wrote {a.output}", file=sys.stderr)


if __name__ == "__main__":
    main()
