#!/usr/bin/python3
"""A gain study from Python: the outer-loop gain K_Tp from 5 to 40 N/(m/s)
on the Fig. 4 case, with the single spring (N = 1) and a lumped tether
(N = 20): peak tension and paid-out length against K_Tp, one figure.
   PYTHONPATH=build/python examples/gain_study.py [-o gain_study.png]"""
import argparse
import os
from concurrent.futures import ThreadPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import tethersim  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CASE = os.path.join(HERE, "..", "cases", "paper_closed_loop.toml")


def one(args):
    gain, segments = args
    case = tethersim.read_case(CASE, {"controller.outer_gain": gain, "tether.segments": segments})
    m = tethersim.run(case)["metrics"]
    return m["peak_tension_drum_N"], m["peak_tension_target_N"], m["deployed_length_final_m"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="gain_study.png")
    a = ap.parse_args()
    gains = np.linspace(5.0, 40.0, 8)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    with ThreadPoolExecutor(2) as pool:  # runs release the GIL: both cores work
        for segments, style in ((1, "o-"), (20, "s--")):
            res = np.array(list(pool.map(one, [(g, segments) for g in gains])))
            name = "single spring" if segments == 1 else f"lumped, N = {segments}"
            ax1.plot(gains, res[:, 0], style, label=f"{name}, drum end")
            if segments > 1:
                ax1.plot(gains, res[:, 1], style, mfc="none", label=f"{name}, target end")
            ax2.plot(gains, res[:, 2], style, label=name)
    ax1.set(xlabel="K_Tp [N/(m/s)]", ylabel="peak tension [N]")
    ax2.set(xlabel="K_Tp [N/(m/s)]", ylabel="paid-out length at 40 s [m]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Fig. 4 case: the outer-loop gain trades peak tension for paid-out length")
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print(f"gain_study: wrote {a.output}")


if __name__ == "__main__":
    main()
