#!/usr/bin/python3
"""How cost grows with N: median times of the N-parametrised benchmarks of a
benchmark JSON file (scripts/bench.sh) on log-log axes, with the O(N) line.

    /usr/bin/python3 scripts/plot_bench.py BENCH.json -o FIG.png
"""
import argparse
import json
import re
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from atomic_output import run_main, save_figure  # noqa: E402

SERIES = [  # (label, regex on the run name with N as group 1, fixed suffix)
    ("BM_LumpedRelease/N/3000 (whole run, 3 s)", r"^BM_LumpedRelease/(\d+)/3000$"),
    ("BM_Jacobian/N (residual + Jacobian)", r"^BM_Jacobian/(\d+)$"),
    ("BM_Residual/N", r"^BM_Residual/(\d+)$"),
    ("BM_PaperClosedLoop/N (40 s)", r"^BM_PaperClosedLoop/(\d+)$"),
]
SCALE = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bench")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    try:
        d = json.load(open(a.bench))
    except (OSError, ValueError) as e:
        sys.exit(f"plot_bench: cannot read {a.bench}: {e}")
    times = defaultdict(list)
    for b in d.get("benchmarks", []):
        if b.get("run_type", "iteration") == "iteration":
            times[b.get("run_name", b["name"])].append(float(b["real_time"]) * SCALE[b.get("time_unit", "ns")])
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for label, pattern in SERIES:
        pts = sorted((int(m.group(1)), float(np.median(v))) for name, v in times.items()
                     if (m := re.match(pattern, name)))
        if len(pts) < 2:
            continue
        n, t = np.array(pts).T
        line, = ax.loglog(n, t, "o-", label=label)
        ax.loglog(n, t[0] * n / n[0], ":", color=line.get_color(), lw=0.8)
    ax.set_xlabel("segments N")
    ax.set_ylabel("median time [s]")
    ctx = d.get("tethersim_context", {})
    ax.set_title(f"cost against N (dotted: O(N) from the smallest N)\n{ctx.get('commit', '')} {ctx.get('cpu', '')}",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, a.output, dpi=110)
    print(f"plot_bench: wrote {a.output}")


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_bench"))
