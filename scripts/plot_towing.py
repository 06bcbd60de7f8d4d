#!/usr/bin/python3
"""The towing case in orbit against the same case in free space: tension,
delta v, the tether's pitch from the along-track axis, and the pair's
centre in the Hill frame.
   scripts/plot_towing.py ORBIT.h5 FREE.h5 -o FIGURE.png"""
import argparse
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from atomic_output import run_main, save_figure  # noqa: E402


def load(path):
    with h5py.File(path, "r") as f:
        t = f["time"][()]
        rp, rt = f["platform/position"][()], f["target/position"][()]
        return dict(t=t, T=f["tether/tension_drum"][()], ref=f["controller/tension_ref"][()],
                    dv=f["tether/delta_v"][()], rp=rp, rt=rt, paid=f["tether/deployed_length"][()])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("orbit")
    ap.add_argument("free")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args()
    o, fr = load(a.orbit), load(a.free)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for d, name, style in ((o, "orbit, 500 km", "-"), (fr, "free space", "--")):
        ax[0, 0].plot(d["t"] / 60, d["T"], style, label=f"F_T, {name}")
        ax[0, 1].plot(d["t"] / 60, d["dv"], style, label=name)
        d_ = d["rp"] - d["rt"]
        pitch = np.degrees(np.arctan2(d_[:, 0], d_[:, 1]))
        ax[1, 0].plot(d["t"] / 60, pitch, style, label=name)
        c = 0.5 * (d["rp"] + d["rt"])
        ax[1, 1].plot(c[:, 1] / 1e3, c[:, 0] / 1e3, style, label=name)
    ax[0, 0].plot(o["t"] / 60, o["ref"], ":", color="k", label="F_Tref, orbit")
    ax[0, 0].set(xlabel="t [min]", ylabel="tension at the drum [N]", yscale="log", ylim=(0.1, 100))
    ax[0, 1].set(xlabel="t [min]", ylabel="delta v [m/s]")
    ax[1, 0].set(xlabel="t [min]", ylabel="tether pitch from along-track, towards radial [deg]")
    ax[1, 1].set(xlabel="y, along-track [km]", ylabel="x, radial [km]",
                 title="midpoint of platform and target (Hill frame)")
    for x in ax.flat:
        x.grid(True, alpha=0.3)
        x.legend(fontsize=8)
    fig.suptitle("cases/orbit_towing.toml: Fig. 4 capture, then 20 min of towing at F = 10 N on 1 km")
    fig.tight_layout()
    save_figure(fig, a.output, dpi=110)
    print(f"plot_towing: wrote {a.output}")


if __name__ == "__main__":
    sys.exit(run_main(main, "plot_towing"))
